//! `jphmm power`: the power of each comparison under the paper's χ² and
//! under the mixed model, by simulating studies (see `docs/analysis.md`).

use jphmm::analyse;
use jphmm::analyse::power::{self, Design, PowerRow, Scenario, SimulationOptions};
use jphmm::experiment::Experiment;
use std::fmt::Write;
use std::path::PathBuf;

/// Arguments of `jphmm power`.
#[derive(Debug, clap::Args)]
pub struct PowerArgs {
    /// The experiment file: its recorded trials per subject, comparisons,
    /// subjects and pool size are the design (e.g. `experiments/bmvc2003.toml`).
    #[arg(long)]
    pub experiment: PathBuf,
    /// Take each comparison's effect and random-effect SDs from the mixed
    /// model fitted to these results (a pilot's or real sessions).
    #[arg(long, value_name = "DIR")]
    pub from: Option<PathBuf>,
    /// What is simulated.
    #[command(flatten)]
    pub simulation: SimulationOptions,
    /// Also draw power against subjects (one line per pool size) to this PNG file.
    #[arg(long, value_name = "FILE.png")]
    pub plot: Option<PathBuf>,
    /// Print one JSON object (design, scenarios, rows) instead of text.
    #[arg(long)]
    pub json: bool,
}

fn text(
    experiment: &Experiment,
    d: &Design,
    scenarios: &[Scenario],
    rows: &[PowerRow],
    notes: &[String],
) -> String {
    let mut o = String::new();
    let _ = writeln!(
        o,
        "Power of experiment {} ({} recorded trials per subject over {} comparisons): \
         {} simulated studies per cell, significant when p < {} (seed {}).",
        experiment.name, d.trials_per_subject, d.comparisons, d.simulations, d.alpha, d.seed
    );
    for s in scenarios {
        let _ = writeln!(
            o,
            "  {}: {:.1}% JPHMM (log-odds {:.3}); SD subject {:.3}, JPHMM stimulus {:.3}, comparison stimulus {:.3}",
            s.label,
            s.percent(),
            s.log_odds,
            s.sd[0],
            s.sd[1],
            s.sd[2]
        );
    }
    for n in notes {
        let _ = writeln!(o, "note: {n}");
    }
    o.push('\n');
    let headers = [
        "Comparison",
        "% JPHMM",
        "subjects",
        "stimuli",
        "trials",
        "power χ²",
        "95% MC",
        "power mixed",
        "95% MC",
        "singular",
    ];
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|r| {
            vec![
                r.label.clone(),
                format!("{:.1}", r.percent),
                r.subjects.to_string(),
                r.stimuli.to_string(),
                format!("{:.0}", r.mean_trials),
                format!("{:.0}%", 100.0 * r.power_chi2),
                format!(
                    "{:.0}–{:.0}",
                    100.0 * r.power_chi2_low,
                    100.0 * r.power_chi2_high
                ),
                format!("{:.0}%", 100.0 * r.power_mixed),
                format!(
                    "{:.0}–{:.0}",
                    100.0 * r.power_mixed_low,
                    100.0 * r.power_mixed_high
                ),
                r.singular_fits.to_string(),
            ]
        })
        .collect();
    let mut widths: Vec<usize> = headers.iter().map(|h| h.chars().count()).collect();
    for r in &cells {
        for (i, c) in r.iter().enumerate() {
            widths[i] = widths[i].max(c.chars().count());
        }
    }
    let line = |cells: Vec<String>| {
        let mut s = String::new();
        for (i, c) in cells.iter().enumerate() {
            let pad = " ".repeat(widths[i] - c.chars().count());
            if i == 0 {
                let _ = write!(s, "{c}{pad}");
            } else {
                let _ = write!(s, "  {pad}{c}");
            }
        }
        s.trim_end().to_string() + "\n"
    };
    o += &line(headers.iter().map(|s| s.to_string()).collect());
    o += &line(widths.iter().map(|&n| "-".repeat(n)).collect());
    for r in cells {
        o += &line(r);
    }
    let _ = writeln!(
        o,
        "\ntrials: mean trials of the comparison per study. χ²: the paper's test (Pearson against 50%, Yates, 1 df). \
         mixed: likelihood-ratio test of the intercept in the mixed model (crossed random intercepts, Laplace). \
         95% MC: Wilson interval of the Monte Carlo estimate. singular: studies whose mixed fit set an SD to 0."
    );
    o
}

/// Runs `jphmm power`.
pub fn run(args: PowerArgs) -> anyhow::Result<()> {
    if let Some(p) = &args.plot {
        analyse::plot::check_path(args.from.as_deref(), p, "plot")?;
    }
    args.simulation.check()?;
    let experiment = Experiment::load(&args.experiment)?;
    let (scenarios, notes) = power::scenarios(&args.simulation, args.from.as_deref(), &experiment)?;
    let d = args.simulation.design(&experiment);
    power::validate(&d)?;
    let pb = super::progress(power::work(&d, scenarios.len()), "power");
    let rows = power::power(&scenarios, &d, &|n| pb.inc(n))?;
    pb.finish_and_clear();
    if args.json {
        super::print_json(&serde_json::json!({
            "experiment": experiment.name,
            "trials_per_subject": d.trials_per_subject,
            "comparisons": d.comparisons,
            "simulations": d.simulations,
            "alpha": d.alpha,
            "seed": d.seed,
            "scenarios": scenarios,
            "notes": notes,
            "rows": rows,
        }));
    } else {
        print!("{}", text(&experiment, &d, &scenarios, &rows, &notes));
    }
    if let Some(p) = &args.plot {
        analyse::plot::write_power_png(&rows, p)?;
        eprintln!("wrote {}", p.display());
    }
    Ok(())
}
