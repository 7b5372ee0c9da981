//! `jphmm train`, `jphmm generate` and `jphmm figures`.

use jphmm::models::{self, ModelName, TrainOptions};
use jphmm::track::Track;
use std::path::PathBuf;
use std::time::Instant;

/// `jphmm train`: fits the behaviour models on a track. Each option is
/// spelled as the experiment file's `[models]` key of the same name.
#[derive(Debug, clap::Args)]
pub struct TrainArgs {
    /// Behaviour track (`.track`) to train on.
    #[arg(long)]
    pub track: PathBuf,
    /// Output models directory (one `<name>.json` per model plus `summary.json`).
    #[arg(long)]
    pub out: PathBuf,
    /// The training options, spelled as the experiment file's `[models]` keys.
    #[command(flatten)]
    pub options: TrainOptions,
    /// Print the summary as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Trains the models of `opts` on `track` with a progress bar, and writes
/// them and `summary.json` (recording `track_path`) into `out`. Shared by
/// `jphmm train` and `jphmm demo`.
pub fn train_and_save(
    track: &Track,
    track_path: &std::path::Path,
    opts: &TrainOptions,
    out: &std::path::Path,
) -> anyhow::Result<(models::Trained, Vec<PathBuf>)> {
    let pb = super::progress(opts.work(), "models");
    let mut trained = models::train_all(track, opts, &|n| pb.inc(n))?;
    pb.finish_and_clear();
    trained.track_path = Some(track_path.to_path_buf());
    let files = trained.save(out)?;
    Ok((trained, files))
}

/// Runs `jphmm train`.
pub fn train(args: TrainArgs) -> anyhow::Result<()> {
    let opts = args.options;
    opts.check()?;
    let track = Track::read(&args.track)?;
    let t0 = Instant::now();
    let (trained, files) = train_and_save(&track, &args.track, &opts, &args.out)?;
    if args.json {
        super::print_json(&trained.summary());
    } else {
        if let Some(s) = &trained.space {
            let weighting = match &s.weighting {
                Some(w) => format!(", variance weight {}", w.weight),
                None => String::new(),
            };
            println!(
                "pathlet space: l = {}, {} dimensions ({:.2}% of variance{weighting}), a = {:.4}",
                s.length,
                s.dim(),
                100.0 * s.pca.variance_retained(),
                s.time_scale
            );
        }
        if let Some(c) = &trained.calibration {
            println!(
                "calibration: fitted on {} training frames, validated on the {} after them",
                c.fit_frames, c.validation_frames
            );
            for st in &c.states {
                let tried: Vec<String> = st
                    .candidates
                    .iter()
                    .map(|k| format!("{} {:.3}", k.states, k.validation_log_likelihood))
                    .collect();
                println!(
                    "  {} = auto: {} (validation log-likelihood per observation: {})",
                    st.key,
                    st.chosen,
                    tried.join(", ")
                );
            }
            if let Some(g) = &c.settings {
                println!(
                    "  generation settings by {}; other than the defaults only {:.3} below theirs",
                    g.criterion, g.margin
                );
                for (i, k) in g.candidates.iter().enumerate() {
                    println!(
                        "  {} residual {:<11} innovations {:<9}  velocity KS {:.3}  acceleration KS {:.3}  score {:.3}",
                        if i == g.chosen { "*" } else { " " },
                        k.residual.as_str(),
                        k.innovations.as_str(),
                        k.velocity_ks,
                        k.acceleration_ks,
                        k.score
                    );
                }
            }
        }
        for m in &trained.models {
            let sm = m.summary();
            let ll = sm["fit"]["log_likelihoods"]
                .as_array()
                .and_then(|v| v.last().cloned());
            println!(
                "{:<22} states {:>4}  final log-likelihood {}  ({:.1} s)",
                m.name().as_str(),
                sm["states"].as_u64().map_or("-".into(), |v| v.to_string()),
                ll.map_or("-".into(), |v| format!(
                    "{:.6e}",
                    v.as_f64().unwrap_or(f64::NAN)
                )),
                trained.seconds.get(&m.name()).copied().unwrap_or(0.0)
            );
        }
        println!(
            "wrote {} files to {} ({:.1} s)",
            files.len(),
            args.out.display(),
            t0.elapsed().as_secs_f64()
        );
    }
    Ok(())
}

/// `jphmm generate`: draws a new behaviour track from a trained model.
#[derive(Debug, clap::Args)]
pub struct GenerateArgs {
    /// Models directory written by `jphmm train`.
    #[arg(long)]
    pub models: PathBuf,
    /// The model to draw from.
    #[arg(long)]
    pub model: ModelName,
    /// Length of the generated behaviour.
    #[arg(long, default_value_t = 10.0)]
    pub seconds: f64,
    /// Random seed (the same seed gives the same track).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output track (`.track`, 25 fps).
    #[arg(long)]
    pub out: PathBuf,
    /// Also write the track as CSV.
    #[arg(long)]
    pub csv: Option<PathBuf>,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
}

/// Runs `jphmm generate`.
pub fn generate(args: GenerateArgs) -> anyhow::Result<()> {
    let name = args.model;
    let model = models::load(&args.models, name)?;
    let t0 = Instant::now();
    let track = model.generate(args.seconds, args.seed)?;
    let gen_s = t0.elapsed().as_secs_f64();
    track.write(&args.out)?;
    if let Some(c) = &args.csv {
        track.write_csv(c)?;
    }
    if args.json {
        super::print_json(&serde_json::json!({
            "model": name.as_str(), "seed": args.seed, "frames": track.frames(), "fps": track.fps,
            "dims": track.dims(), "seconds": track.seconds(), "generation_seconds": gen_s,
            "out": args.out.display().to_string(),
        }));
    } else {
        println!(
            "{}: {} frames ({:.2} s at {} fps) → {} in {:.2} ms",
            name,
            track.frames(),
            track.seconds(),
            track.fps,
            args.out.display(),
            gen_s * 1e3
        );
    }
    Ok(())
}

/// `jphmm chain`: the held-out footage through each step of the pathlet
/// chain, measured against itself (see [`jphmm::chain`]).
#[derive(Debug, clap::Args)]
pub struct ChainArgs {
    /// The behaviour track the models were trained on.
    #[arg(long)]
    pub track: PathBuf,
    /// Models directory (its `jphmm.json` is used).
    #[arg(long)]
    pub models: PathBuf,
    /// What is measured.
    #[command(flatten)]
    pub options: jphmm::chain::ChainOptions,
    /// Print the table as JSON.
    #[arg(long)]
    pub json: bool,
    /// Also plot the pace table's windows (roughness against pace) to this PNG.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

/// Runs `jphmm chain`.
pub fn chain(args: ChainArgs) -> anyhow::Result<()> {
    let model = jphmm::models::jphmm::Jphmm::load(&args.models.join(ModelName::Jphmm.file_name()))?;
    let track = Track::read(&args.track)?;
    let opts = args.options;
    opts.check()?;
    let pb = super::progress(15 + 2 * opts.caps.len() as u64, "chain");
    let table = jphmm::chain::chain_table(&model, &track, &opts, &|_| pb.inc(1))?;
    pb.finish_and_clear();
    if let Some(p) = &args.plot {
        jphmm::chain::plot_windows(&table, p)?;
        eprintln!("plot: {}", p.display());
    }
    if args.json {
        super::print_json(&serde_json::to_value(&table)?);
    } else {
        print!("{}", table.to_markdown());
    }
    Ok(())
}

/// `jphmm figures`: Figures 3(a), 3(b) and 1(a) as PNG + CSV.
#[derive(Debug, clap::Args)]
pub struct FiguresArgs {
    /// The behaviour track the models were trained on.
    #[arg(long)]
    pub track: PathBuf,
    /// Models directory (Figure 1(a) needs its `jphmm.json`; its hold-out is used).
    #[arg(long)]
    pub models: Option<PathBuf>,
    /// Output directory.
    #[arg(long)]
    pub out: PathBuf,
    /// Hold-out fraction when no models directory is given.
    #[arg(long, default_value_t = 0.1)]
    pub holdout: f64,
    /// Seed of the random data of Figure 3(b).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print a JSON summary.
    #[arg(long)]
    pub json: bool,
}

/// Runs `jphmm figures`.
pub fn figures(args: FiguresArgs) -> anyhow::Result<()> {
    let pb = super::progress(jphmm::figures::WRITE_FIGURES_WORK, "figures");
    let summary = jphmm::figures::write_figures(
        &args.track,
        args.models.as_deref(),
        &args.out,
        args.holdout,
        args.seed,
        &|n| pb.inc(n),
    )?;
    pb.finish();
    print_figures_summary(&summary, args.json);
    Ok(())
}

fn print_figures_summary(summary: &serde_json::Value, json: bool) {
    if json {
        super::print_json(summary);
        return;
    }
    let f3 = &summary["fig3b"];
    println!("Figure 3(b), dims for 99%: lengths {}", f3["lengths"]);
    println!("  data   {}", f3["data_dims"]);
    println!("  random {}", f3["random_dims"]);
    let f = &summary["fig1a"];
    if !f.is_null() {
        println!(
            "Figure 1(a): state {}, destinations {}, {} pathlets; destination predicted from position with accuracy {:.2} (chance {:.2})",
            f["state"],
            f["destinations"],
            f["samples"],
            f["nearest_mean_accuracy"].as_f64().unwrap_or(f64::NAN),
            f["chance_accuracy"].as_f64().unwrap_or(f64::NAN)
        );
    }
    let files = summary["files"].as_array().map_or(0, |v| v.len());
    println!("wrote {files} files");
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct Cli {
        #[command(flatten)]
        train: TrainArgs,
    }

    fn options(args: &[&str]) -> TrainOptions {
        let base = ["jphmm", "--track", "t.track", "--out", "m"];
        Cli::try_parse_from(base.iter().chain(args))
            .unwrap()
            .train
            .options
    }

    #[test]
    fn flags_are_spelled_as_the_experiment_keys_and_default_to_train_options() {
        let d = TrainOptions::default();
        let o = options(&[]);
        assert_eq!(
            serde_json::to_value(&o).unwrap(),
            serde_json::to_value(&d).unwrap()
        );
        let o = options(&[
            "--jphmm-states",
            "5",
            "--appearance-hmm-states",
            "6",
            "--pathlet-hmm-states",
            "7",
            "--jphmm-prune-unsupported",
        ]);
        assert_eq!(
            (
                o.states.jphmm_states,
                o.states.appearance_hmm_states,
                o.states.pathlet_hmm_states
            ),
            (5, 6, 7)
        );
        assert!(o.jphmm.jphmm_prune_unsupported);
        // the aliases
        let o = options(&[
            "--states-jphmm",
            "5",
            "--states-appearance",
            "6",
            "--states-pathlet",
            "7",
            "--jphmm-prune-unsupported-states",
        ]);
        assert_eq!(
            (
                o.states.jphmm_states,
                o.states.appearance_hmm_states,
                o.states.pathlet_hmm_states
            ),
            (5, 6, 7)
        );
        assert!(o.jphmm.jphmm_prune_unsupported);
        assert_eq!(options(&["--only", "jphmm"]).only, vec![ModelName::Jphmm]);
        assert_eq!(
            options(&["--only", "pathlet_hmm,jphmm"]).only,
            vec![ModelName::PathletHmm, ModelName::Jphmm]
        );
        assert_eq!(options(&[]).only, ModelName::paper_models());
        // sentinels as written: 0 is the paper's / none
        let o = options(&["--pathlet-time-share", "0", "--pathlet-max-dims", "0"]);
        assert_eq!((o.space.time_share(), o.space.max_dims()), (None, None));
    }
}
