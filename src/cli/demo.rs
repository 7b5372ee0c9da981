//! `jphmm demo [--quick]`: from a fresh clone to a ready experiment on the
//! embedded default data. The stages and their cache are [`jphmm::demo`];
//! this parses, runs it with progress bars and prints the stage table, the
//! pilot's predicted Table 1 and the next commands.

use super::stimuli::Roots;
use jphmm::demo;
use std::path::{Path, PathBuf};

/// Run the whole pipeline on the embedded default data.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Use experiments/quick.toml (small actor, small models, small pools).
    #[arg(long)]
    pub quick: bool,
    /// Experiment file [default: experiments/bmvc2003.toml, or quick.toml with --quick].
    #[arg(long)]
    pub experiment: Option<PathBuf>,
    /// What is rebuilt, and the pilot's size.
    #[command(flatten)]
    pub options: demo::DemoOptions,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
    /// Where pools, results and work directories live.
    #[command(flatten)]
    pub roots: Roots,
}

/// The command line's [`demo::Ui`]: status lines on stderr, one
/// [`super::progress`] bar at a time.
#[derive(Default)]
struct Terminal {
    bar: std::sync::Mutex<Option<indicatif::ProgressBar>>,
}

impl demo::Ui for Terminal {
    fn note(&self, line: &str) {
        eprintln!("{line}");
    }
    fn start(&self, label: &str, total: u64) {
        let mut bar = self.bar.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(b) = bar.take() {
            b.finish_and_clear();
        }
        *bar = Some(super::progress(total, label));
    }
    fn advance(&self, n: u64) {
        if let Some(b) = self.bar.lock().unwrap_or_else(|e| e.into_inner()).as_ref() {
            b.inc(n);
        }
    }
    fn finish(&self) {
        if let Some(b) = self.bar.lock().unwrap_or_else(|e| e.into_inner()).take() {
            b.finish_and_clear();
        }
    }
}

/// Runs `jphmm demo`.
pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    let exp_path = args.experiment.clone().unwrap_or_else(|| {
        PathBuf::from(if args.quick {
            "experiments/quick.toml"
        } else {
            "experiments/bmvc2003.toml"
        })
    });
    let opts = demo::DemoOptions {
        experiment: exp_path.clone(),
        work_root: args.roots.work.clone(),
        stimuli_root: args.roots.stimuli.clone(),
        results_root: args.roots.results.clone(),
        ..args.options.clone()
    };
    let r = demo::run(&opts, &Terminal::default())?;
    if args.json {
        super::print_json(&serde_json::json!({
            "experiment": r.experiment.name,
            "seconds": r.seconds,
            "stages": r.stages,
            "pool": r.pool_dir,
            "pilot_results": r.pilot_dir,
        }));
        return Ok(());
    }
    print_report(&r, &exp_path, &args.roots);
    Ok(())
}

/// The `--stimuli` and `--results` flags a follow-up command needs to find
/// this demo's pools and results: those given that differ from the defaults.
fn root_flags(roots: &super::stimuli::Roots) -> String {
    let mut flags = String::new();
    for (flag, value, default) in [
        ("--stimuli", &roots.stimuli, "stimuli"),
        ("--results", &roots.results, "results"),
    ] {
        if value.as_path() != Path::new(default) {
            flags += &format!(
                " {flag} {}",
                jphmm::session::shell_quote(&value.display().to_string())
            );
        }
    }
    flags
}

/// The stage table, the predicted Table 1 and what to do next.
fn print_report(r: &demo::DemoReport, exp_path: &Path, roots: &super::stimuli::Roots) {
    println!("\n{:<8} {:>9}  {:<8} output", "stage", "seconds", "");
    for row in &r.stages {
        println!(
            "{:<8} {:>9.1}  {:<8} {}",
            row.stage,
            row.seconds,
            if row.skipped { "skipped" } else { "built" },
            row.output
        );
    }
    println!("{:<8} {:>9.1}", "total", r.seconds);
    println!(
        "\nPredicted Table 1 (simulated observers, {} subjects):\n",
        r.subjects
    );
    println!("{}", r.table);
    println!(
        "Contact sheets:  {}/contact_<type>.png",
        r.pool_dir.display()
    );
    println!("Figures:         {}", r.figures_dir.display());
    println!("\nNext:");
    println!(
        "  jphmm session --experiment {} --subject S01{}     # run a real subject (opens a window)",
        jphmm::session::shell_quote(&exp_path.display().to_string()),
        root_flags(roots)
    );
    println!(
        "  jphmm serve --experiment {}{}     # run subjects online, in their browsers",
        jphmm::session::shell_quote(&exp_path.display().to_string()),
        root_flags(roots)
    );
    println!(
        "  jphmm analyse {}                          # Table 1 from real sessions",
        jphmm::session::shell_quote(&roots.results.join(&r.experiment.name).display().to_string())
    );
    println!(
        "  jphmm structure --models {} --track {} --plot acf.png     # minutes of each model against held-out footage",
        r.models_dir.display(),
        r.track.display()
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follow_up_commands_name_the_roots_that_differ_from_the_defaults() {
        let roots = |s: &str, r: &str| super::super::stimuli::Roots {
            stimuli: PathBuf::from(s),
            results: PathBuf::from(r),
            work: PathBuf::from("work"),
        };
        assert_eq!(root_flags(&roots("stimuli", "results")), "");
        assert_eq!(
            root_flags(&roots("/tmp/pools", "results")),
            " --stimuli /tmp/pools"
        );
        assert_eq!(
            root_flags(&roots("stimuli", "/data/my results")),
            " --results '/data/my results'"
        );
    }
}
