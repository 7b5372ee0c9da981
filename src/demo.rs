//! The whole pipeline on one experiment file (`jphmm demo`): from the video
//! (the embedded actor by default) to a ready experiment and the pilot's
//! predicted Table 1.
//!
//! Stages, each recorded in `work/<experiment>/stages.json` with a key, so
//! that a second run skips what is up to date and a changed option redoes
//! exactly what depends on it:
//!
//! 1. `actor` — synthesise the actor (or use the experiment's image-sequence directory);
//! 2. `aam` — build the Active Appearance Model (or, when `[source]` names a
//!    video with annotations, bootstrap it from the annotated frames: paper
//!    section 6.1, [`crate::aam::bootstrap`]);
//! 3. `track` — parameterise every frame (the behaviour track; the
//!    bootstrap's own track when bootstrapping);
//! 4. `models` — train the JPHMM and the baselines (and the `original` clips);
//! 5. `figures` — the paper's figures 1(a), 3(a), 3(b);
//! 6. `pools` — the stimulus pools;
//! 7. `pilot` — simulated observers run the whole experiment.
//!
//! # Stage keys
//! A stage's key is the SHA-256 of one JSON document,
//! `{"inputs": [<keys of the stages it depends on>, <stage name>], "options": <its options>}`,
//! with the options serialised by serde (object keys sorted), so the key
//! changes exactly when an option's value does. The `models` key is followed
//! by the hash of the `summary.json` the training wrote: what comes after
//! depends on the models as built, so a retrain redoes figures and pools.

use crate::aam::Aam;
use crate::actor::{ActorParams, ActorVideo};
use crate::experiment::{BootstrapSource, DataSource, Experiment, PathList};
use crate::pilot::{ObserverKind, PilotOptions};
use crate::progress::Progress;
use crate::stimuli::layout::WorkDir;
use crate::track::Track;
use serde::Serialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// How the demo shows its work: status lines and one progress bar at a time.
pub trait Ui: Sync {
    /// A status line (the command line prints it on stderr).
    fn note(&self, line: &str);
    /// Starts a progress bar of `total` units labelled `label`.
    fn start(&self, label: &str, total: u64);
    /// Advances the current bar by `n` units.
    fn advance(&self, n: u64);
    /// Ends the current bar.
    fn finish(&self);
}

/// A [`Ui`] that shows nothing.
pub struct Quiet;

impl Ui for Quiet {
    fn note(&self, _: &str) {}
    fn start(&self, _: &str, _: u64) {}
    fn advance(&self, _: u64) {}
    fn finish(&self) {}
}

/// Runs `f` with a progress bar of `total` units on `ui`.
fn with_bar<T>(
    ui: &dyn Ui,
    label: &str,
    total: u64,
    f: impl FnOnce(Progress) -> crate::Result<T>,
) -> crate::Result<T> {
    ui.start(label, total);
    let r = f(&|n| ui.advance(n));
    ui.finish();
    r
}

/// What to run. `rebuild`, `force` and `pilot_subjects` are also `jphmm
/// demo`'s flags (each field's doc its `--help` line); the experiment and
/// the roots are resolved by the caller (`--quick`, `--experiment` and the
/// shared `--work`, `--stimuli`, `--results`).
#[derive(Debug, Clone, clap::Args)]
pub struct DemoOptions {
    /// The experiment file.
    #[arg(skip)]
    pub experiment: PathBuf,
    /// Redo every stage even if it is up to date.
    #[arg(long)]
    pub rebuild: bool,
    /// Rebuild the pools even if session results refer to them (the old pool is kept aside).
    #[arg(long)]
    pub force: bool,
    /// Number of simulated pilot subjects [default: the experiment's planned subjects].
    #[arg(long)]
    pub pilot_subjects: Option<u32>,
    /// Root of the work directories (actor, AAM, track, models, figures).
    #[arg(skip)]
    pub work_root: PathBuf,
    /// Root of the stimulus pools.
    #[arg(skip)]
    pub stimuli_root: PathBuf,
    /// Root of the session results.
    #[arg(skip)]
    pub results_root: PathBuf,
}

/// One stage's outcome.
#[derive(Debug, Clone, Serialize)]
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

/// What a demo run did and where its outputs are.
#[derive(Debug, Clone)]
pub struct DemoReport {
    /// The experiment run.
    pub experiment: Experiment,
    /// Every stage, in order.
    pub stages: Vec<StageRow>,
    /// Seconds of the whole run.
    pub seconds: f64,
    /// The behaviour track.
    pub track: PathBuf,
    /// The models directory.
    pub models_dir: PathBuf,
    /// The figures directory.
    pub figures_dir: PathBuf,
    /// The stimulus pool.
    pub pool_dir: PathBuf,
    /// The pilot's simulated sessions.
    pub pilot_dir: PathBuf,
    /// Simulated pilot subjects.
    pub subjects: u32,
    /// The pilot's predicted Table 1, as text.
    pub table: String,
}

/// The stage cache: `stages.json`, stage name → key of its last complete run.
pub(crate) struct Stages {
    file: PathBuf,
    keys: BTreeMap<String, String>,
    rows: Vec<StageRow>,
    rebuild: bool,
}

impl Stages {
    /// Reads the cache file (a missing or unreadable one is an empty cache:
    /// every stage is redone); `rebuild` redoes every stage regardless.
    pub fn load(file: PathBuf, rebuild: bool) -> Stages {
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
    pub fn run(
        &mut self,
        ui: &dyn Ui,
        name: &str,
        key: &str,
        output: &Path,
        f: impl FnOnce() -> crate::Result<()>,
    ) -> crate::Result<()> {
        let up_to_date = !self.rebuild
            && self.keys.get(name).map(String::as_str) == Some(key)
            && output.exists();
        let t0 = Instant::now();
        if up_to_date {
            ui.note(&format!("{name:>8}: up to date ({})", output.display()));
        } else {
            ui.note(&format!("{name:>8}: building …"));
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

    /// The stages run so far.
    pub fn rows(&self) -> &[StageRow] {
        &self.rows
    }

    fn save(&self) -> crate::Result<()> {
        crate::io::write_json(&self.file, &self.keys)?;
        Ok(())
    }
}

/// The key of a stage (see *Stage keys*): SHA-256 of the JSON document of its
/// inputs' keys and name, and its serialised options.
pub(crate) fn stage_key(inputs: &[&str], options: &impl Serialize) -> crate::Result<String> {
    let doc = serde_json::json!({
        "inputs": inputs,
        "options": serde_json::to_value(options)
            .map_err(|e| crate::Error::invalid(format!("stage options: {e}")))?,
    });
    let text = serde_json::to_string(&doc)
        .map_err(|e| crate::Error::invalid(format!("stage options: {e}")))?;
    Ok(crate::io::sha256_hex(text.as_bytes()))
}

/// Opens a `--video SRC`: an actor directory (has `actor.json`, which carries
/// its own frame rate), an image-sequence directory with landmarks (at
/// `fps`), or a video file with landmarks beside it (see [`crate::video::file`]). `pts_one_based` overrides the `.pts` convention of `video.json`
/// (`None`: as the file says, default 1-based).
pub fn open_video(
    dir: &Path,
    fps: Option<f64>,
    pts_one_based: Option<bool>,
) -> crate::Result<Box<dyn crate::video::VideoSource>> {
    // A video file: its frames from ffmpeg, its landmarks from beside it.
    if crate::video::file::is_video_file(dir) {
        return Ok(Box::new(crate::video::file::open_landmarked(dir, fps)?));
    }
    // An actor directory carries its own frame rate in actor.json; `fps` applies to image sequences.
    if dir.join("actor.json").is_file() {
        return Ok(Box::new(ActorVideo::open(dir)?));
    }
    let opts = crate::video::sequence::SequenceOptions { fps, pts_one_based };
    Ok(Box::new(crate::video::sequence::ImageSequence::open(
        dir, &opts,
    )?))
}

/// Opens the experiment's video ([`open_video`]), or its clips joined one
/// after another ([`crate::video::clips::Clips`]): one AAM over all of
/// them, a track with a segment per clip.
pub fn open_videos(
    paths: &PathList,
    fps: Option<f64>,
) -> crate::Result<Box<dyn crate::video::VideoSource>> {
    if let Some(p) = paths.single() {
        return open_video(p, fps, None);
    }
    let parts = paths
        .paths()
        .iter()
        .map(|p| open_video(p, fps, None))
        .collect::<crate::Result<Vec<_>>>()?;
    Ok(Box::new(crate::video::clips::Clips::new_landmarked(parts)?))
}

/// Opens the frames of a video to bootstrap (a video file's frames, or the
/// frames of [`open_video`]), or of its clips joined one after another.
pub fn open_frames(
    paths: &PathList,
    fps: Option<f64>,
) -> crate::Result<Box<dyn crate::video::FrameSource>> {
    use crate::video::{file, FrameSource};
    let open = |p: &Path| -> crate::Result<Box<dyn FrameSource>> {
        Ok(if file::is_video_file(p) {
            Box::new(file::VideoFile::open(p, fps)?)
        } else {
            open_video(p, fps, None)?
        })
    };
    if let Some(p) = paths.single() {
        return open(p);
    }
    let parts = paths
        .paths()
        .iter()
        .map(|p| open(p))
        .collect::<crate::Result<Vec<_>>>()?;
    Ok(Box::new(crate::video::clips::Clips::new(parts)?))
}

/// The files `dir/*.EXT`, sorted by name.
fn files_with(dir: &Path, ext: &str) -> crate::Result<Vec<PathBuf>> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| crate::Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file() && p.extension().is_some_and(|x| x == ext))
        .collect();
    v.sort();
    Ok(v)
}

/// SHA-256 over the names and bytes of the files `dir/*.EXT`.
fn dir_hash(dir: &Path, ext: &str) -> crate::Result<String> {
    let mut doc = Vec::new();
    for p in files_with(dir, ext)? {
        let name = p.file_name().unwrap_or_default().to_string_lossy();
        doc.push(format!("{name} {}", crate::io::sha256_file(&p)?));
    }
    Ok(crate::io::sha256_hex(doc.join("\n").as_bytes()))
}

/// Copies the files `from/*.EXT` into `to` (created).
fn copy_files(from: &Path, to: &Path, ext: &str) -> crate::Result<()> {
    std::fs::create_dir_all(to).map_err(|e| crate::Error::io(to, e))?;
    for p in files_with(from, ext)? {
        let bytes = std::fs::read(&p).map_err(|e| crate::Error::io(&p, e))?;
        crate::io::write_bytes_atomic(&to.join(p.file_name().unwrap_or_default()), &bytes)?;
    }
    Ok(())
}

/// True when the pool exists and every session that used it is a simulated
/// one of the demo's pilot (under `results/<experiment>-pilot` or a
/// `<experiment>-pilot.old-*` directory it was moved aside to).
fn used_only_by_pilots(pool_dir: &Path, results: &Path, experiment: &str) -> crate::Result<bool> {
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

fn now_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_millis() as u64)
        .unwrap_or(0)
}

/// A demo run in progress: the experiment, its directories and the cache.
struct Run<'a> {
    opts: &'a DemoOptions,
    exp: Experiment,
    work: WorkDir,
    stages: Stages,
    ui: &'a dyn Ui,
}

impl Run<'_> {
    /// 1. The video: the actor, or the experiment's video (or clips).
    ///
    /// Returns its paths (one per clip) and key.
    fn video(&mut self) -> crate::Result<(PathList, String)> {
        let version = env!("CARGO_PKG_VERSION");
        match self.exp.data_source() {
            DataSource::Actor { seed, seconds } => {
                let params = ActorParams {
                    seed,
                    seconds,
                    fps: self.exp.fps,
                    tracker_noise: self.exp.tracker_noise(),
                    ..ActorParams::default()
                };
                params.validate().map_err(|e| {
                    crate::Error::parse(&self.opts.experiment, format!("[source]: {e}"))
                })?;
                let k = stage_key(&[version, "actor"], &params)?;
                let dir = self.work.actor_dir();
                let ui = self.ui;
                self.stages
                    .run(ui, "actor", &k, &dir.join("actor.json"), || {
                        let actor = ActorVideo::new(params);
                        with_bar(ui, "actor", params.n_frames() as u64, |p| {
                            actor.write_with_progress(&dir, p)
                        })
                    })?;
                Ok((PathList::one(dir), k))
            }
            DataSource::Video(dir) => {
                let k = stage_key(&[version, "video"], &dir)?;
                Ok((dir, k))
            }
        }
    }

    /// 2. The AAM. Returns its directory and key.
    fn aam(&mut self, video_dir: &PathList, k_video: &str) -> crate::Result<(PathBuf, String)> {
        let aam_opts = self.exp.aam.build_options();
        let k = stage_key(&[k_video, "aam"], &aam_opts)?;
        let aam_dir = self.work.aam_dir();
        let aam_file = crate::aam::format::model_path(&aam_dir);
        let (ui, fps) = (self.ui, self.exp.fps);
        self.stages.run(ui, "aam", &k, &aam_file, || {
            let video = open_videos(video_dir, Some(fps))?;
            let (aam, report) = with_bar(ui, "aam build", aam_opts.work(video.as_ref()), |p| {
                Aam::build(video.as_ref(), &aam_opts, p)
            })?;
            aam.save(&aam_dir)?;
            ui.note(&format!(
                "          {} modes ({} shape, {} texture), {:.1} % variance, held-out PSNR {} dB",
                report.modes,
                report.shape_modes,
                report.texture_modes,
                100.0 * report.variance_retained,
                report
                    .reconstruction_psnr_db
                    .map_or("-".into(), |p| format!("{p:.1}"))
            ));
            Ok(())
        })?;
        Ok((aam_dir, k))
    }

    /// 2'. The AAM bootstrapped from the annotated frames of `[source]`'s
    /// video ([`crate::aam::bootstrap`]), instead of built from landmarks of
    /// every frame. The loop runs in `work/<experiment>/bootstrap/` on a copy
    /// of the annotations (an oracle's mark-up never changes the source's);
    /// its best model becomes the `aam` stage's output and its track the
    /// `track` stage's. When the worst frames need mark-up by a person, the
    /// demo stops with the `jphmm annotate` command that opens them.
    ///
    /// The key covers the video, the settings, and the bytes of every
    /// annotation and of the oracle, so marking up frames redoes the stage.
    fn bootstrap(
        &mut self,
        b: &BootstrapSource,
        k_video: &str,
    ) -> crate::Result<(PathBuf, String)> {
        use crate::aam::bootstrap::{self, clips, Outcome};
        // One clip keys as a plain path always has; several as lists.
        let one_or_list = |v: Vec<String>| match v.as_slice() {
            [one] => serde_json::json!(one),
            _ => serde_json::json!(v),
        };
        let annotations_hash = one_or_list(
            b.annotations
                .paths()
                .iter()
                .map(|d| dir_hash(d, "pts"))
                .collect::<crate::Result<_>>()?,
        );
        let oracle_hash = match &b.oracle {
            Some(ps) => Some(one_or_list(
                ps.paths()
                    .iter()
                    .map(|p| {
                        if p.is_dir() {
                            dir_hash(p, "pts")
                        } else {
                            crate::io::sha256_file(p)
                        }
                    })
                    .collect::<crate::Result<_>>()?,
            )),
            None => None,
        };
        let opts = b.options(self.exp.aam.variance);
        let k = stage_key(
            &[k_video, "aam-bootstrap"],
            &serde_json::json!({
                "source": b,
                "variance": opts.variance,
                "annotations": annotations_hash,
                "oracle": oracle_hash,
            }),
        )?;
        let aam_dir = self.work.aam_dir();
        let aam_file = crate::aam::format::model_path(&aam_dir);
        let out = self.work.root.join("bootstrap");
        let (ui, fps, exp_file) = (self.ui, self.exp.fps, &self.opts.experiment);
        self.stages.run(ui, "aam", &k, &aam_file, || {
            use crate::video::file;
            let frames = open_frames(&b.video, Some(fps))?;
            // Every round reads every frame: hold them in memory when that is modest.
            let frames = file::InMemory::hold_if_modest(frames)?;
            let work_ann = out.join("annotations");
            if work_ann.exists() {
                std::fs::remove_dir_all(&work_ann).map_err(|e| crate::Error::io(&work_ann, e))?;
            }
            match b.annotations.single() {
                Some(a) => copy_files(a, &work_ann, "pts")?,
                // Each clip's mark-up, under its frame numbers in the join.
                None => {
                    clips::join_annotations(frames.as_ref(), b.annotations.paths(), &work_ann)?;
                }
            }
            let lookup = b
                .oracle
                .as_ref()
                .map(|o| clips::JoinedOracle::read(frames.as_ref(), o.paths()))
                .transpose()?;
            let oracle_fn = lookup.as_ref().map(|l| move |f: usize| l.get(f));
            type Oracle<'o> = &'o (dyn Fn(usize) -> crate::Result<crate::video::Landmarks> + Sync);
            let oracle: Option<Oracle> = oracle_fn.as_ref().map(|f| f as Oracle);
            let total = (frames.len() * opts.max_rounds) as u64;
            let report = with_bar(ui, "aam bootstrap", total, |p| {
                bootstrap::run(
                    frames.as_ref(),
                    &work_ann,
                    &out,
                    &opts,
                    oracle,
                    &|r| {
                        let pe = r.point_error.map_or(String::new(), |p| {
                            format!(
                                ", point error median {:.2} %, p99 {:.2} %, max {:.2} %",
                                100.0 * p[0],
                                100.0 * p[1],
                                100.0 * p[2]
                            )
                        });
                        ui.note(&format!(
                            "          round {}: {} annotated, matching error median {:.4}, worst {:.4}, {} lost{pe}",
                            r.round, r.annotated, r.median_error, r.max_error, r.lost
                        ));
                    },
                    p,
                )
            })?;
            if let Outcome::NeedsMarkup(dir) = &report.outcome {
                let last = report.rounds.last().expect("a round");
                let head = format!(
                    "{}: the worst frames need mark-up (worst matching error {:.4}, accept {}); \
                     mark them up, then rerun the demo:",
                    exp_file.display(),
                    last.max_error,
                    opts.accept,
                );
                let command = |video: &Path, frames: &[usize], start: &Path, to: &Path| {
                    let fr: Vec<String> = frames.iter().map(|f| f.to_string()).collect();
                    format!(
                        "\n  jphmm annotate --video {} --frames {} --start {} --out {}",
                        video.display(),
                        fr.join(","),
                        start.display(),
                        to.display()
                    )
                };
                let commands = match (b.video.single(), b.annotations.single()) {
                    (Some(v), Some(a)) => command(v, &last.worst_frames, dir, a),
                    // One command per clip, with the clip's own files and frame numbers.
                    _ => clips::split_markup(frames.as_ref(), dir, &last.worst_frames)?
                        .iter()
                        .map(|m| {
                            command(
                                &b.video.paths()[m.clip],
                                &m.frames,
                                &m.dir,
                                &b.annotations.paths()[m.clip],
                            )
                        })
                        .collect(),
                };
                return Err(crate::Error::invalid(format!("{head}{commands}")));
            }
            Aam::load(&out.join("aam"))?.save(&aam_dir)?;
            Ok(())
        })?;
        Ok((aam_dir, k))
    }

    /// 3'. The bootstrap's behaviour track. Returns its key.
    fn bootstrap_track(&mut self, k_aam: &str) -> crate::Result<String> {
        let k = stage_key(&[k_aam, "track"], &())?;
        let track_path = self.work.track();
        let from = self.work.root.join("bootstrap").join("track.track");
        self.stages.run(self.ui, "track", &k, &track_path, || {
            let bytes = std::fs::read(&from).map_err(|e| crate::Error::io(&from, e))?;
            crate::io::write_bytes_atomic(&track_path, &bytes)?;
            Ok(())
        })?;
        Ok(k)
    }

    /// 3. The behaviour track. Returns its key.
    fn track(
        &mut self,
        video_dir: &PathList,
        aam_dir: &Path,
        k_aam: &str,
    ) -> crate::Result<String> {
        let k = stage_key(&[k_aam, "track"], &())?;
        let track_path = self.work.track();
        let (ui, fps) = (self.ui, self.exp.fps);
        self.stages.run(ui, "track", &k, &track_path, || {
            let video = open_videos(video_dir, Some(fps))?;
            let aam = Aam::load(aam_dir)?;
            let track = with_bar(ui, "aam project", video.len() as u64, |p| {
                aam.project(video.as_ref(), p)
            })?;
            track.write(&track_path)?;
            Ok(())
        })?;
        Ok(k)
    }

    /// 4. The models. Returns the key of the models as built.
    fn models(&mut self, k_track: &str) -> crate::Result<String> {
        let train_opts = self.exp.train_options();
        // `only` is not part of the options' serialisation: key it by name
        let only: Vec<&str> = train_opts.only.iter().map(|m| m.as_str()).collect();
        let k = stage_key(&[k_track, "models", &only.join(",")], &train_opts)?;
        let models_dir = self.work.models_dir();
        let track_path = self.work.track();
        let summary = models_dir.join("summary.json");
        let ui = self.ui;
        self.stages.run(ui, "models", &k, &summary, || {
            let track = Track::read(&track_path)?;
            let mut trained = with_bar(ui, "models", train_opts.work(), |p| {
                crate::models::train_all(&track, &train_opts, p)
            })?;
            trained.track_path = Some(track_path.clone());
            trained.save(&models_dir)?;
            Ok(())
        })?;
        // What follows depends on the models as built, not only on the
        // options that built them: a retrain redoes figures and pools.
        stage_key(&[&k, &crate::io::sha256_file(&summary)?], &())
    }

    /// 5. The figures.
    fn figures(&mut self, k_models: &str) -> crate::Result<()> {
        let k = stage_key(&[k_models, "figures"], &())?;
        let fig_dir = self.work.figures_dir();
        let (track_path, models_dir) = (self.work.track(), self.work.models_dir());
        let (holdout, seed) = (self.exp.models.holdout, self.exp.models.hmm.seed);
        let ui = self.ui;
        self.stages
            .run(ui, "figures", &k, &fig_dir.join("fig3b.csv"), || {
                with_bar(ui, "figures", crate::figures::WRITE_FIGURES_WORK, |p| {
                    crate::figures::write_figures(
                        &track_path,
                        Some(&models_dir),
                        &fig_dir,
                        holdout,
                        seed,
                        p,
                    )?;
                    Ok(())
                })
            })
    }

    /// 6. The pools. Returns the pool directory and key.
    fn pools(&mut self, k_models: &str) -> crate::Result<(PathBuf, String)> {
        let k = stage_key(
            &[k_models, "pools"],
            &serde_json::json!({
                "experiment_hash": self.exp.hash,
                "generator_revision": crate::models::GENERATOR_REVISION,
            }),
        )?;
        let pool_dir = self.exp.pool_dir(&self.opts.stimuli_root);
        let (ui, opts, exp, work) = (self.ui, self.opts, &self.exp, &self.work);
        self.stages
            .run(ui, "pools", &k, &pool_dir.join("manifest.json"), || {
                // The demo's own simulated sessions need not block a rebuild: the old
                // pool is kept aside (as with --force) and the pilot is redone below.
                let force =
                    opts.force || used_only_by_pilots(&pool_dir, &opts.results_root, &exp.name)?;
                let (models_dir, aam_dir, track) =
                    (work.models_dir(), work.aam_dir(), work.track());
                let paths = crate::stimuli::pools::PoolPaths {
                    models_dir: &models_dir,
                    aam: &aam_dir,
                    track: &track,
                    stimuli_root: &opts.stimuli_root,
                    results_root: &opts.results_root,
                };
                let r = with_bar(ui, "pools", crate::stimuli::pools::pool_work(exp), |p| {
                    crate::stimuli::pools::build_pools(exp, &paths, force, p)
                })?;
                for t in &r.types {
                    ui.note(&format!(
                        "          {:<22} {:>3} stimuli, {:>5} frames outside ±3 s.d.",
                        t.model, t.stimuli, t.frames_outside_3sd
                    ));
                }
                Ok(())
            })?;
        Ok((pool_dir, k))
    }

    /// 7. The pilot. Returns its results directory.
    fn pilot(&mut self, k_pools: &str, subjects: u32) -> crate::Result<PathBuf> {
        let k = stage_key(
            &[k_pools, "pilot"],
            &serde_json::json!({ "subjects": subjects }),
        )?;
        let results = &self.opts.results_root;
        let pilot_dir = results.join(format!("{}-pilot", self.exp.name));
        let (ui, exp, stimuli) = (self.ui, &self.exp, &self.opts.stimuli_root);
        self.stages.run(ui, "pilot", &k, &pilot_dir, || {
            if pilot_dir.exists() {
                // Simulated sessions of an older pool or model: keep them aside, never delete.
                let aside = results.join(format!("{}-pilot.old-{}", exp.name, now_ms()));
                std::fs::rename(&pilot_dir, &aside).map_err(|e| crate::Error::io(&pilot_dir, e))?;
                ui.note(&format!(
                    "          previous pilot results moved to {}",
                    aside.display()
                ));
            }
            let opts = PilotOptions {
                subjects,
                observer: ObserverKind::DEFAULT,
                seed: exp.models.hmm.seed,
                noise: crate::pilot::psychometric::DEFAULT_NOISE,
                out_dir: pilot_dir.clone(),
                start_unix_ms: now_ms(),
            };
            with_bar(ui, "pilot", subjects as u64, |p| {
                crate::pilot::run_pilot(exp, stimuli, &opts, p)
            })?;
            Ok(())
        })?;
        Ok(pilot_dir)
    }
}

/// Runs every stage of the experiment `opts.experiment` that is not up to
/// date, then analyses the pilot's sessions (the predicted Table 1).
pub fn run(opts: &DemoOptions, ui: &dyn Ui) -> crate::Result<DemoReport> {
    let t_all = Instant::now();
    let exp = Experiment::load(&opts.experiment)?;
    let work = WorkDir::new(&opts.work_root, &exp);
    std::fs::create_dir_all(&work.root).map_err(|e| crate::Error::io(&work.root, e))?;
    let stages = Stages::load(work.stages_file(), opts.rebuild);
    let subjects = opts.pilot_subjects.unwrap_or(exp.subjects);
    let mut run = Run {
        opts,
        exp,
        work,
        stages,
        ui,
    };
    let (video_dir, k_video) = run.video()?;
    let k_track = match run.exp.bootstrap_source() {
        Some(b) => {
            let (_, k_aam) = run.bootstrap(&b, &k_video)?;
            run.bootstrap_track(&k_aam)?
        }
        None => {
            let (aam_dir, k_aam) = run.aam(&video_dir, &k_video)?;
            run.track(&video_dir, &aam_dir, &k_aam)?
        }
    };
    let k_models = run.models(&k_track)?;
    run.figures(&k_models)?;
    let (pool_dir, k_pools) = run.pools(&k_models)?;
    let pilot_dir = run.pilot(&k_pools, subjects)?;
    let analysis = crate::analyse::analyse_dir(&pilot_dir, false, false)?;
    Ok(DemoReport {
        stages: run.stages.rows().to_vec(),
        seconds: t_all.elapsed().as_secs_f64(),
        track: run.work.track(),
        models_dir: run.work.models_dir(),
        figures_dir: run.work.figures_dir(),
        pool_dir,
        pilot_dir,
        subjects,
        table: crate::analyse::format::text(&analysis, false),
        experiment: run.exp,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stage_keys_follow_option_values_and_inputs() {
        let a = crate::models::TrainOptions::default();
        let mut b = a.clone();
        b.states.jphmm_states += 1;
        let k = |inputs: &[&str], o: &crate::models::TrainOptions| stage_key(inputs, o).unwrap();
        assert_eq!(k(&["t", "models"], &a), k(&["t", "models"], &a.clone()));
        assert_ne!(k(&["t", "models"], &a), k(&["t", "models"], &b));
        assert_ne!(k(&["t", "models"], &a), k(&["u", "models"], &a));
        // the key is the hash of the documented JSON document
        let doc = r#"{"inputs":["t","track"],"options":null}"#;
        assert_eq!(
            stage_key(&["t", "track"], &()).unwrap(),
            crate::io::sha256_hex(doc.as_bytes())
        );
    }

    #[test]
    fn one_clip_keys_as_a_plain_path() {
        // The keys of the `video` and bootstrap `aam` stages of a `[source]`
        // naming one video are those of its plain paths.
        let video = crate::experiment::PathList::one("exp/talk.mkv");
        assert_eq!(
            stage_key(&["v", "video"], &video).unwrap(),
            stage_key(&["v", "video"], &PathBuf::from("exp/talk.mkv")).unwrap()
        );
        let b = BootstrapSource {
            video,
            annotations: crate::experiment::PathList::one("exp/talk.ann"),
            worst: 10,
            max_rounds: 4,
            accept: 0.03,
            oracle: Some(crate::experiment::PathList::one("/t.csv")),
        };
        let plain = serde_json::json!({
            "video": "exp/talk.mkv",
            "annotations": "exp/talk.ann",
            "worst": 10,
            "max_rounds": 4,
            "accept": 0.03,
            "oracle": "/t.csv",
        });
        assert_eq!(
            stage_key(&["v", "aam-bootstrap"], &serde_json::json!({ "source": b })).unwrap(),
            stage_key(
                &["v", "aam-bootstrap"],
                &serde_json::json!({ "source": plain })
            )
            .unwrap()
        );
    }

    #[test]
    fn stages_skip_what_is_up_to_date_and_redo_what_failed() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("stages.json");
        let out = dir.path().join("out");
        let runs = std::cell::Cell::new(0);
        let build = || {
            runs.set(runs.get() + 1);
            std::fs::write(&out, b"x").unwrap();
            Ok(())
        };
        let mut st = Stages::load(file.clone(), false);
        st.run(&Quiet, "a", "k1", &out, build).unwrap();
        let mut st = Stages::load(file.clone(), false);
        st.run(&Quiet, "a", "k1", &out, build).unwrap();
        assert_eq!(runs.get(), 1);
        assert!(st.rows()[0].skipped);
        // a changed key redoes the stage
        st.run(&Quiet, "a", "k2", &out, build).unwrap();
        assert_eq!(runs.get(), 2);
        // a failed stage forgets its key, so it is redone next time
        let mut st = Stages::load(file.clone(), false);
        assert!(st
            .run(&Quiet, "a", "k3", &out, || Err(crate::Error::invalid(
                "interrupted"
            )))
            .is_err());
        let mut st = Stages::load(file.clone(), false);
        st.run(&Quiet, "a", "k2", &out, build).unwrap();
        assert_eq!(runs.get(), 3);
        // --rebuild redoes everything
        let mut st = Stages::load(file, true);
        st.run(&Quiet, "a", "k2", &out, build).unwrap();
        assert_eq!(runs.get(), 4);
    }
}
