//! `jphmm demo [--quick]`: from a fresh clone to a ready experiment on the
//! embedded default data.
//!
//! Stages, each recorded in `work/<experiment>/stages.json` with a key (a hash
//! of its options and of the keys of the stages it depends on), so that a
//! second run skips what is up to date and a changed option redoes exactly what
//! depends on it:
//!
//! 1. `actor` — synthesise the actor (or use the experiment's `--video` dir);
//! 2. `aam` — build the Active Appearance Model;
//! 3. `track` — parameterise every frame (the behaviour track);
//! 4. `models` — train the JPHMM and the baselines (and the `original` clips);
//! 5. `figures` — the paper's figures 1(a), 3(a), 3(b);
//! 6. `pools` — the stimulus pools;
//! 7. `pilot` — simulated observers run the whole experiment;
//!
//! and finally the pilot's predicted Table 1.

use super::stimuli::Roots;
use crate::aam::{Aam, BuildOptions};
use crate::actor::{ActorParams, ActorVideo};
use crate::experiment::{DataSource, Experiment};
use crate::models::{ModelName, TrainOptions};
use crate::pilot::{ObserverKind, PilotOptions};
use crate::stimuli::layout::WorkDir;
use crate::track::Track;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Run the whole pipeline on the embedded default data.
#[derive(Debug, clap::Args)]
pub struct DemoArgs {
    /// Use experiments/quick.toml (small actor, small models, small pools).
    #[arg(long)]
    pub quick: bool,
    /// Experiment file [default: experiments/bmvc2003.toml, or quick.toml with --quick].
    #[arg(long)]
    pub experiment: Option<PathBuf>,
    /// Redo every stage even if it is up to date.
    #[arg(long)]
    pub rebuild: bool,
    /// Rebuild the pools even if session results refer to them (the old pool is kept aside).
    #[arg(long)]
    pub force: bool,
    /// Number of simulated pilot subjects [default: the experiment's planned subjects].
    #[arg(long)]
    pub pilot_subjects: Option<u32>,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub roots: Roots,
}

/// One stage's outcome.
#[derive(Debug, Clone, serde::Serialize)]
pub struct StageRow {
    /// Stage name.
    pub stage: String,
    /// Seconds taken (0 when skipped).
    pub seconds: f64,
    /// Whether it was skipped as up to date.
    pub skipped: bool,
    /// Main output.
    pub output: String,
}

struct Stages {
    file: PathBuf,
    keys: BTreeMap<String, String>,
    rows: Vec<StageRow>,
    rebuild: bool,
}

impl Stages {
    fn load(file: PathBuf, rebuild: bool) -> Stages {
        let keys = std::fs::read_to_string(&file)
            .ok()
            .and_then(|s| serde_json::from_str(&s).ok())
            .unwrap_or_default();
        Stages {
            file,
            keys,
            rows: Vec::new(),
            rebuild,
        }
    }
    /// Runs `f` unless stage `name` is recorded with `key` and `output` exists.
    fn run(
        &mut self,
        name: &str,
        key: &str,
        output: &Path,
        f: impl FnOnce() -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        let up_to_date = !self.rebuild
            && self.keys.get(name).map(String::as_str) == Some(key)
            && output.exists();
        let t0 = Instant::now();
        if up_to_date {
            eprintln!("{name:>8}: up to date ({})", output.display());
        } else {
            eprintln!("{name:>8}: building …");
            // Forget the key first: an interrupted stage is redone next time.
            self.keys.remove(name);
            self.save()?;
            f()?;
            self.keys.insert(name.to_string(), key.to_string());
            self.save()?;
        }
        self.rows.push(StageRow {
            stage: name.to_string(),
            seconds: t0.elapsed().as_secs_f64(),
            skipped: up_to_date,
            output: output.display().to_string(),
        });
        Ok(())
    }
    fn save(&self) -> anyhow::Result<()> {
        crate::io::write_json(&self.file, &self.keys)?;
        Ok(())
    }
}

/// True when the pool exists and every session that used it is a simulated
/// one of the demo's pilot (under `results/<experiment>-pilot` or a
/// `<experiment>-pilot.old-*` directory it was moved aside to).
fn used_only_by_pilots(pool_dir: &Path, results: &Path, experiment: &str) -> anyhow::Result<bool> {
    if !pool_dir
        .join(crate::stimuli::manifest::MANIFEST_FILE)
        .exists()
    {
        return Ok(false);
    }
    let h = crate::stimuli::manifest::Manifest::hash_file(pool_dir)?;
    let using = crate::stimuli::pools::sessions_using(results, experiment, &h);
    let pilot = format!("{experiment}-pilot");
    let is_pilot = |p: &PathBuf| {
        p.strip_prefix(results)
            .ok()
            .and_then(|r| r.components().next())
            .and_then(|c| c.as_os_str().to_str())
            .is_some_and(|d| d == pilot || d.starts_with(&format!("{pilot}.old-")))
    };
    Ok(!using.is_empty() && using.iter().all(is_pilot))
}

/// The key of a stage: SHA-256 over its options and its inputs' keys.
fn key(parts: &[&str]) -> String {
    crate::io::sha256_hex(parts.join("\u{1f}").as_bytes())
}

/// Runs `jphmm demo`.
pub fn run(args: DemoArgs) -> anyhow::Result<()> {
    let t_all = Instant::now();
    let exp_path = args.experiment.clone().unwrap_or_else(|| {
        PathBuf::from(if args.quick {
            "experiments/quick.toml"
        } else {
            "experiments/bmvc2003.toml"
        })
    });
    let exp = Experiment::load(&exp_path)?;
    let work = WorkDir::new(&args.roots.work, &exp);
    std::fs::create_dir_all(&work.root).map_err(|e| crate::Error::io(&work.root, e))?;
    let mut st = Stages::load(work.stages_file(), args.rebuild);
    let version = env!("CARGO_PKG_VERSION");

    // 1. The video: the actor, or the experiment's image-sequence directory.
    let (video_dir, k_video) = match exp.data_source() {
        DataSource::Actor { seed, seconds } => {
            let params = ActorParams {
                seed,
                seconds,
                fps: exp.fps,
                ..ActorParams::default()
            };
            params
                .validate()
                .map_err(|e| anyhow::anyhow!("{}: [source]: {e}", exp_path.display()))?;
            let k = key(&[version, "actor", &serde_json::to_string(&params)?]);
            let dir = work.actor_dir();
            st.run("actor", &k, &dir.join("actor.json"), || {
                let actor = ActorVideo::new(params);
                let pb = super::progress(params.n_frames() as u64, "actor");
                actor.write_with_progress(&dir, &|n| pb.inc(n))?;
                pb.finish_and_clear();
                Ok(())
            })?;
            (dir, k)
        }
        DataSource::Video(dir) => {
            let k = key(&[version, "video", &dir.display().to_string()]);
            (dir, k)
        }
    };

    // 2. The AAM.
    let aam_opts = BuildOptions {
        frames: exp.aam.frames as usize,
        variance: exp.aam.variance,
        ..BuildOptions::default()
    };
    let k_aam = key(&[&k_video, "aam", &format!("{:?}", aam_opts)]);
    let aam_dir = work.aam_dir();
    let aam_file = crate::aam::format::model_path(&aam_dir);
    st.run("aam", &k_aam, &aam_file, || {
        let video = super::open_video(&video_dir, Some(exp.fps), None)?;
        let pb = super::progress(aam_opts.work(video.as_ref()), "aam build");
        let (aam, report) = Aam::build(video.as_ref(), &aam_opts, &|n| pb.inc(n))?;
        pb.finish_and_clear();
        aam.save(&aam_dir)?;
        eprintln!(
            "          {} modes ({} shape, {} texture), {:.1} % variance, held-out PSNR {} dB",
            report.modes,
            report.shape_modes,
            report.texture_modes,
            100.0 * report.variance_retained,
            report
                .reconstruction_psnr_db
                .map_or("-".into(), |p| format!("{p:.1}"))
        );
        Ok(())
    })?;

    // 3. The behaviour track.
    let k_track = key(&[&k_aam, "track"]);
    let track_path = work.track();
    st.run("track", &k_track, &track_path, || {
        let video = super::open_video(&video_dir, Some(exp.fps), None)?;
        let aam = Aam::load(&aam_dir)?;
        let pb = super::progress(video.len() as u64, "aam project");
        let track = aam.project(video.as_ref(), &|n| pb.inc(n))?;
        pb.finish_and_clear();
        track.write(&track_path)?;
        Ok(())
    })?;

    // 4. The models.
    let train_opts = train_options_for(&exp);
    let k_models = key(&[&k_track, "models", &format!("{:?}", train_opts)]);
    let models_dir = work.models_dir();
    st.run(
        "models",
        &k_models,
        &models_dir.join("summary.json"),
        || {
            let track = Track::read(&track_path)?;
            super::models::train_and_save(&track, &track_path, &train_opts, &models_dir)?;
            Ok(())
        },
    )?;

    // What follows depends on the models as built, not only on the options
    // that built them: a retrain (e.g. by a newer jphmm) redoes figures and pools.
    let k_models = key(&[
        &k_models,
        &crate::io::sha256_file(&models_dir.join("summary.json"))?,
    ]);

    // 5. The figures.
    let k_fig = key(&[&k_models, "figures"]);
    let fig_dir = work.figures_dir();
    st.run("figures", &k_fig, &fig_dir.join("fig3b.csv"), || {
        super::models::write_figures(
            &track_path,
            Some(&models_dir),
            &fig_dir,
            exp.models.holdout,
            exp.models.seed,
        )?;
        Ok(())
    })?;

    // 6. The pools.
    let k_pools = key(&[
        &k_models,
        "pools",
        &exp.hash,
        &crate::models::GENERATOR_REVISION.to_string(),
    ]);
    let pool_dir = exp.pool_dir(&args.roots.stimuli);
    st.run("pools", &k_pools, &pool_dir.join("manifest.json"), || {
        // The demo's own simulated sessions need not block a rebuild: the old
        // pool is kept aside (as with --force) and the pilot is redone below.
        let force = args.force || used_only_by_pilots(&pool_dir, &args.roots.results, &exp.name)?;
        let r = super::stimuli::build_pools(&exp, &args.roots, None, None, None, force)?;
        for t in &r.types {
            eprintln!(
                "          {:<22} {:>3} stimuli, {:>5} frames outside ±3 s.d.",
                t.model, t.stimuli, t.frames_outside_3sd
            );
        }
        Ok(())
    })?;

    // 7. The pilot, and its predicted Table 1.
    let subjects = args.pilot_subjects.unwrap_or(exp.subjects);
    let k_pilot = key(&[&k_pools, "pilot", &subjects.to_string()]);
    let pilot_dir = args.roots.results.join(format!("{}-pilot", exp.name));
    st.run("pilot", &k_pilot, &pilot_dir, || {
        if pilot_dir.exists() {
            // Simulated sessions of an older pool or model: keep them aside, never delete.
            let aside = args
                .roots
                .results
                .join(format!("{}-pilot.old-{}", exp.name, now_ms()));
            std::fs::rename(&pilot_dir, &aside).map_err(|e| crate::Error::io(&pilot_dir, e))?;
            eprintln!(
                "          previous pilot results moved to {}",
                aside.display()
            );
        }
        let opts = PilotOptions {
            subjects,
            observer: ObserverKind::Dynamics,
            seed: exp.models.seed,
            noise: crate::pilot::psychometric::DEFAULT_NOISE,
            out_dir: pilot_dir.clone(),
            start_unix_ms: now_ms(),
        };
        let pb = super::progress(subjects as u64, "pilot");
        crate::pilot::run_pilot(&exp, &args.roots.stimuli, &opts, &|| pb.inc(1))?;
        pb.finish_and_clear();
        Ok(())
    })?;
    let analysis = crate::analyse::analyse_dir(&pilot_dir, false, false)?;
    let table = crate::analyse::format::text(&analysis, false);

    if args.json {
        super::print_json(&serde_json::json!({
            "experiment": exp.name,
            "seconds": t_all.elapsed().as_secs_f64(),
            "stages": st.rows,
            "pool": pool_dir,
            "pilot_results": pilot_dir,
        }));
        return Ok(());
    }
    println!("\n{:<8} {:>9}  {:<8} output", "stage", "seconds", "");
    for r in &st.rows {
        println!(
            "{:<8} {:>9.1}  {:<8} {}",
            r.stage,
            r.seconds,
            if r.skipped { "skipped" } else { "built" },
            r.output
        );
    }
    println!("{:<8} {:>9.1}", "total", t_all.elapsed().as_secs_f64());
    println!(
        "\nPredicted Table 1 (simulated observers, {} subjects):\n",
        subjects
    );
    println!("{table}");
    println!("Contact sheets:  {}/contact_<type>.png", pool_dir.display());
    println!("Figures:         {}", fig_dir.display());
    println!("\nNext:");
    println!(
        "  jphmm session --experiment {} --subject S01     # run a real subject (opens a window)",
        exp_path.display()
    );
    println!(
        "  jphmm analyse {}                          # Table 1 from real sessions",
        args.roots.results.join(&exp.name).display()
    );
    println!(
        "  jphmm structure --models {} --track {} --plot acf.png     # minutes of each model against held-out footage",
        models_dir.display(),
        track_path.display()
    );
    Ok(())
}

/// The model options of an experiment file (`[models]`), with the paper's
/// defaults for what the file does not set.
pub fn train_options_for(exp: &Experiment) -> TrainOptions {
    TrainOptions {
        only: ModelName::ALL.to_vec(),
        states_jphmm: exp.models.jphmm_states as usize,
        states_appearance: exp.models.appearance_hmm_states as usize,
        states_pathlet: exp.models.pathlet_hmm_states as usize,
        pathlet_length: exp.models.pathlet_length as usize,
        pathlet_variance: exp.models.pathlet_variance,
        pathlet_max_dims: exp.models.pathlet_max_dims(),
        jphmm_evidence_weight: exp.models.jphmm_evidence_weight.unwrap_or(1.0),
        covariance_prior: exp
            .models
            .covariance_prior
            .unwrap_or(crate::models::DEFAULT_COVARIANCE_PRIOR),
        jphmm_prune_unsupported: exp.models.jphmm_prune_unsupported.unwrap_or(false),
        jphmm_lookahead: exp.models.jphmm_lookahead.unwrap_or(0) as usize,
        holdout: exp.models.holdout,
        seed: exp.models.seed,
        ..TrainOptions::default()
    }
}

fn now_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn experiment_model_options_reach_training() {
        let text = include_str!("../../experiments/bmvc2003.toml");
        let exp = Experiment::from_toml_str(text, Path::new("bmvc2003.toml")).unwrap();
        let o = train_options_for(&exp);
        assert_eq!(
            (o.states_jphmm, o.states_appearance, o.states_pathlet),
            (80, 300, 200)
        );
        assert_eq!(o.covariance_prior, 1.0);
        assert!(!o.jphmm_prune_unsupported);
        assert_eq!(o.jphmm_lookahead, 0);
        let look = text.replacen("[models]\n", "[models]\njphmm_lookahead = 16\n", 1);
        let exp = Experiment::from_toml_str(&look, Path::new("x.toml")).unwrap();
        assert_eq!(train_options_for(&exp).jphmm_lookahead, 16);
        let paper = text.replacen(
            "jphmm_prune_unsupported = false",
            "jphmm_prune_unsupported = true",
            1,
        );
        let exp = Experiment::from_toml_str(&paper, Path::new("x.toml")).unwrap();
        assert!(train_options_for(&exp).jphmm_prune_unsupported);
    }
}
