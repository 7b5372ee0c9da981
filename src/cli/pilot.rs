//! `jphmm pilot` (simulated subjects run the whole experiment),
//! `jphmm realism` (objective measures per model type) and `jphmm structure`
//! (long-run structure of each model's behaviour). See `docs/pilot.md`.

use jphmm::experiment::Experiment;
use jphmm::pilot::{self, PilotOptions};
use std::path::PathBuf;

/// Arguments of `jphmm pilot`.
#[derive(Debug, clap::Args)]
pub struct PilotArgs {
    /// The experiment file, e.g. `experiments/quick.toml`.
    #[arg(long)]
    pub experiment: PathBuf,
    /// Number of simulated subjects (default: the experiment's `subjects`).
    #[arg(long)]
    pub subjects: Option<u32>,
    /// The observer and its noise.
    #[command(flatten)]
    pub options: PilotOptions,
    /// Output directory (default `results/<experiment>-pilot`); must hold no session files yet.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Stimuli root; the pool is `<DIR>/<experiment>/`.
    #[arg(long, default_value = "stimuli")]
    pub stimuli: PathBuf,
    /// Print one JSON object (the run and the predicted Table 1) instead of text.
    #[arg(long)]
    pub json: bool,
}

/// Runs the pilot, then analyses its directory and prints the predicted Table 1.
pub fn pilot(args: PilotArgs) -> anyhow::Result<()> {
    let experiment = Experiment::load(&args.experiment)?;
    let subjects = args.subjects.unwrap_or(experiment.subjects);
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from("results").join(format!("{}-pilot", experiment.name)));
    let opts = PilotOptions {
        subjects,
        out_dir: out.clone(),
        start_unix_ms: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_millis() as u64)
            .unwrap_or(0),
        ..args.options
    };
    let pb = super::progress(subjects as u64, "pilot");
    let summary = pilot::run_pilot(&experiment, &args.stimuli, &opts, &|n| pb.inc(n))?;
    pb.finish_and_clear();
    let analysis = jphmm::analyse::analyse_dir(&out, false, false)?;
    if args.json {
        let table: serde_json::Value =
            serde_json::from_str(&jphmm::analyse::format::json(&analysis, false))?;
        super::print_json(&serde_json::json!({
            "experiment": experiment.name,
            "observer": summary.observer,
            "subjects": subjects,
            "seed": opts.seed,
            "noise": opts.noise,
            "out_dir": summary.out_dir,
            "files": summary.files,
            "trials": summary.trials,
            "timeouts": summary.timeouts,
            "heldout_frames": summary.heldout_frames,
            "mean_score_by_model": summary.mean_score_by_model.iter()
                .map(|(m, s)| serde_json::json!({"model": m, "score": s}))
                .collect::<Vec<_>>(),
            "table1": table,
        }));
    } else {
        println!(
            "pilot: {} simulated subjects ({} observer, noise σ = {} nats, seed {}) ran {} trials \
             ({} timeouts); calibrated on {} held-out frames; session files in {}",
            subjects,
            summary.observer,
            opts.noise,
            opts.seed,
            summary.trials,
            summary.timeouts,
            summary.heldout_frames,
            out.display()
        );
        let scores: Vec<String> = summary
            .mean_score_by_model
            .iter()
            .map(|(m, s)| format!("{m} {s:.2}"))
            .collect();
        println!(
            "mean observer score by stimulus type (nats): {}",
            scores.join(", ")
        );
        println!();
        println!("Predicted Table 1:");
        print!("{}", jphmm::analyse::format::text(&analysis, false));
    }
    Ok(())
}

/// Arguments of `jphmm realism`.
#[derive(Debug, clap::Args)]
pub struct RealismArgs {
    /// The experiment file.
    #[arg(long)]
    pub experiment: PathBuf,
    /// Stimuli root; the pool is `<DIR>/<experiment>/`.
    #[arg(long, default_value = "stimuli")]
    pub stimuli: PathBuf,
    /// Also print every window feature's shift from the held-out footage and its
    /// contribution to the discriminator's log-odds, per model.
    #[arg(long)]
    pub features: bool,
    /// Print the table as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Prints the per-model table of objective realism measures.
pub fn realism(args: RealismArgs) -> anyhow::Result<()> {
    let experiment = Experiment::load(&args.experiment)?;
    let pool = jphmm::session::Pool::open(&experiment, &args.stimuli)?;
    let pb = super::progress(pool.manifest.stimuli.len() as u64, "realism");
    let table = pilot::realism::realism_table(&experiment, &pool.dir, &|| pb.inc(1))?;
    pb.finish_and_clear();
    if args.json {
        super::print_json(&serde_json::to_value(&table)?);
    } else {
        print!("{}", table.to_text());
        if args.features {
            print!("{}", table.features_text());
        }
    }
    Ok(())
}

/// Arguments of `jphmm structure`.
#[derive(Debug, clap::Args)]
pub struct StructureArgs {
    /// Directory of trained models (`jphmm train --out`).
    #[arg(long)]
    pub models: PathBuf,
    /// The track the models were trained on (its held-out end is the reference).
    #[arg(long)]
    pub track: PathBuf,
    /// What is measured.
    #[command(flatten)]
    pub options: pilot::structure::StructureOptions,
    /// Also write the autocorrelation figure here (PNG; the numbers go beside it as CSV).
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// Print the table as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Prints the long-run structure table of every model in a directory.
pub fn structure(args: StructureArgs) -> anyhow::Result<()> {
    let track = jphmm::track::Track::read(&args.track)?;
    let opts = args.options;
    let n_models = jphmm::models::ModelName::ALL
        .iter()
        .filter(|m| args.models.join(m.file_name()).is_file())
        .count();
    let pb = super::progress((n_models * opts.seeds.len()) as u64, "structure");
    let report = pilot::structure::structure_table(&args.models, &track, &opts, &|n| pb.inc(n))?;
    pb.finish_and_clear();
    if let Some(png) = &args.plot {
        let csv = png.with_extension("csv");
        report.write_acf_figure(png, &csv)?;
        eprintln!("figure: {} (numbers: {})", png.display(), csv.display());
    }
    if args.json {
        super::print_json(&serde_json::to_value(&report)?);
    } else {
        print!("{}", report.to_text());
    }
    Ok(())
}
