//! Behaviour models (paper sections 5.2, 5.3 and 6.3): the Joint Pathlet HMM
//! and the models it is compared against, all behind one trait.
//!
//! | name | what | module |
//! |---|---|---|
//! | `jphmm` | HMM on long pathlets, transitions and pathlets conditioned on the current pathlet (eqs. 5–11) | [`jphmm`] |
//! | `appearance_hmm` | HMM on the per-point vectors `x_i`, independent draws | [`appearance_hmm`] |
//! | `pathlet_hmm` | HMM on pathlets, pathlets drawn independently and concatenated (section 5.2) | [`pathlet_hmm`] |
//! | `smoothed_pathlet_hmm` | the pathlet HMM's output smoothed in appearance space | [`smoothed_pathlet_hmm`] |
//! | `original` | clips cut from the training part of the parameterised track | [`original`] |
//!
//! Every model has the same two sides, as linfa's `Fit` and `Predict`:
//! [`Fit::fit`] builds it from a [`TrainingSet`] (the training part of a
//! track, and the pathlet space every model shares), and
//! [`BehaviourModel::generate`] draws a new [`Track`] at 25 fps in the same
//! columns and AAM as the training track. [`train_all`] fits the requested
//! models in one loop over [`ModelName`], [`load`] reads one back.
//!
//! # Adding a model
//! One new file, `src/models/<name>.rs`, with a type implementing
//! [`BehaviourModel`] and [`Fit`] (its `NAME`, `fit`, `load` and `work`);
//! its `pub mod <name>;` line below; and its line in the table of
//! [`registry`] (variant, name, label, colour, whether it is a row of the
//! paper's Table 1, type). Everything that lists models — [`ModelName::ALL`],
//! the comparisons an experiment accepts, `--only` and `--model`, results
//! rows, Table 1's rows, the pilot's tables, plot colours — follows from that
//! line. Options of its own go into [`options`] as a group of
//! [`TrainOptions`] (a key, a flag and a line of experiments/README.md's
//! table each, from one field).
//!
//! Every model is trained on the first `1 − holdout` of the track only (default
//! 90 %, [`split_holdout`]); the held-out end is never seen and is kept for
//! objective evaluation.
//!
//! # The first state
//! The paper's generation starts with `q_1 ~ π` (section 5.2, step 1). Fitted
//! here, `π` is the distribution of the state at the *start of the recording*:
//! all `l` offset sequences begin within `l` points of frame 0, so Baum–Welch
//! makes `π` one-hot (on the bmvc2003 track the JPHMM's largest `π_k` is
//! 0.99999996), and every generated clip would begin in the same state, from
//! the pose the actor happened to hold at frame 0. A stimulus is ten seconds
//! from the middle of ongoing behaviour, like the original clips cut at random
//! places, so the HMM-based models draw their first state from the stationary
//! distribution `p_∞ = p_∞ A` of the transition matrix
//! ([`crate::hmm::GaussianHmm::stationary_distribution`]) — the state
//! occupancy of a window cut at a random time. `π` itself stays in the model
//! file (it is part of the fitted HMM and of its likelihood).
//!
//! # Model files (version 2)
//! `MODELSDIR/<name>.json`, a JSON object with `"format": "jphmm-behaviour-model"`,
//! `"version": 2` (version 1 files are read too, see [`MODEL_VERSION`]), `"model": "<name>"`, `"training"` ([`TrainingInfo`]) and the
//! model's own fields (documented in each module and in `docs/models.md`). The
//! `original` model also writes `original.track` (the training frames).
//! `MODELSDIR/summary.json` summarises a `jphmm train` run.

pub mod appearance_hmm;
pub mod calibrate;
mod files;
mod generation;
mod hmm_fit;
pub mod innovations;
pub mod jphmm;
pub mod options;
pub mod original;
pub mod pathlet_hmm;
pub mod registry;
pub mod residual;
pub mod smoothed_pathlet_hmm;
mod training;
pub mod video_texture;

pub(crate) use files::{
    check_hmm, hmm_summary, read_model_file, save_single_file, write_model_file,
};
pub(crate) use generation::{check_seconds, finish_track, generate_points};
pub(crate) use hmm_fit::{draw, draw_log, fit_hmm, StateSampler};
pub use hmm_fit::{HmmFitInfo, REL_MIN_COVAR};
pub use options::{
    options_table, HmmFitOptions, JphmmOptions, OptionError, PathletSpaceOptions, StateCounts,
    TrainOptions,
};
pub use registry::ModelName;
pub use training::{
    check_track_against, fit_space, segment_splits, split_holdout, TrainingInfo, TrainingSet,
};

use crate::error::{Error, Result};
use crate::pathlet::PathletSpace;
use crate::track::Track;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Progress of [`train_all`] and [`Fit::fit`], in the work units of
/// [`TrainOptions::work`]; see [`crate::progress`].
pub use crate::progress::Progress;

/// `format` field of every model file.
pub(crate) const MODEL_FORMAT: &str = "jphmm-behaviour-model";
/// Current model file version. 2: the pathlet models record how their
/// reconstruction residual is drawn (`residual`, `residual_var`; see
/// [`residual`]). Version 1 files are read as `residual = "independent"`,
/// which is how they were generated.
pub(crate) const MODEL_VERSION: u32 = 2;
/// Model file versions this jphmm reads.
pub(crate) const MODEL_VERSIONS_READ: [u32; 2] = [1, 2];
/// Revision of the generation code: bumped whenever the same model file and
/// seed would generate a different track (so `jphmm demo` rebuilds pools made
/// by an older generator). 2: first states drawn from the stationary
/// distribution (see *The first state*); 3: column-oriented Gaussian
/// sampling and conditional means (same distribution, different rounding).
pub(crate) const GENERATOR_REVISION: u32 = 3;
/// Default [`TrainOptions::covariance_prior`]: one pseudo-observation per
/// dimension (not in the paper, whose fits are maximum likelihood; chosen by
/// the JPHMM's held-out long-pathlet log-likelihood on the bmvc2003 track,
/// see docs/models.md, "Covariance prior").
pub const DEFAULT_COVARIANCE_PRIOR: f64 = 1.0;
/// `format` field of `summary.json`.
pub(crate) const SUMMARY_FORMAT: &str = "jphmm-models-summary";

/// A trained generative model of behaviour.
pub trait BehaviourModel: Send + Sync {
    /// Which model this is.
    fn name(&self) -> ModelName;
    /// Training provenance.
    fn training(&self) -> &TrainingInfo;
    /// Draws `seconds` of new behaviour at 25 fps, deterministically for a
    /// given `seed`, in the training track's columns and AAM.
    fn generate(&self, seconds: f64, seed: u64) -> Result<Track>;
    /// Writes the model into `dir` (its `<name>.json` and any side files);
    /// returns the files written.
    fn save(&self, dir: &Path) -> Result<Vec<PathBuf>>;
    /// A JSON summary (states, dimensions, log-likelihoods, seconds).
    fn summary(&self) -> serde_json::Value;
    /// Refuses a track of another parameter space (different dimension or AAM).
    fn check_track(&self, track: &Track) -> Result<()> {
        check_track_against(self.training(), track)
    }
}

/// Training and loading of a model (linfa's `Fit`): every model is built the
/// same way, from the same [`TrainingSet`] and options, and named by its
/// line of the [`registry`].
pub trait Fit: BehaviourModel + Sized + 'static {
    /// Which model this trains (its registry line).
    const NAME: ModelName;
    /// Fits the model on `data`, reporting [`Fit::work`] to `progress`.
    fn fit(data: &TrainingSet, opts: &TrainOptions, progress: Progress) -> Result<Self>;
    /// Reads the model from its file (`<name>.json` in a models directory).
    fn load(path: &Path) -> Result<Self>;
    /// The progress units [`Fit::fit`] reports with these options.
    fn work(opts: &TrainOptions) -> Work;
}

/// The work of one model's fit, in progress units: its own, and the shared
/// parts of the [`TrainingSet`] it needs (whose units count once however many
/// models need them).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Work {
    /// Units of the model's own fit.
    pub own: u64,
    /// Shared parts the fit builds on first use.
    pub shared: &'static [Shared],
}

/// A part of the [`TrainingSet`] that several models share.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Shared {
    /// The pathlet space and the training points in it (one unit).
    PathletSpace,
    /// The pathlet HMM of the pathlet and smoothed pathlet HMMs (one unit per
    /// EM iteration).
    PathletHmm,
}

impl Shared {
    /// The progress units of building this part.
    pub(crate) fn units(self, opts: &TrainOptions) -> u64 {
        match self {
            Shared::PathletSpace => 1,
            Shared::PathletHmm => opts.hmm.iters.max(1) as u64,
        }
    }
}

/// Fits one model on a track: holds out its end (`opts.holdout`) and fits on
/// the rest (see [`Fit`]).
pub fn fit_track<M: Fit>(track: &Track, opts: &TrainOptions, progress: Progress) -> Result<M> {
    opts.check()?;
    M::fit(&TrainingSet::new(track, opts.holdout)?, opts, progress)
}

/// Loads model `name` from a models directory.
pub fn load(models_dir: &Path, name: ModelName) -> Result<Box<dyn BehaviourModel>> {
    if !models_dir.is_dir() {
        return Err(Error::parse(
            models_dir,
            "models directory does not exist (make it with `jphmm train`)",
        ));
    }
    let path = models_dir.join(name.file_name());
    if !path.is_file() {
        return Err(Error::parse(
            &path,
            format!(
                "no {name} model here: train it with `jphmm train --only {name} --out {}`",
                models_dir.display()
            ),
        ));
    }
    name.load_file(&path)
}

/// What [`train_all`] returns.
pub struct Trained {
    /// The models, in [`ModelName`] order.
    pub models: Vec<Box<dyn BehaviourModel>>,
    /// The shared pathlet space (when a pathlet model was built).
    pub space: Option<PathletSpace>,
    /// The training/hold-out record.
    pub training: TrainingInfo,
    /// Seconds spent on each model (the shared pathlet space and pathlet HMM
    /// count in the first model that needed them).
    pub seconds: BTreeMap<ModelName, f64>,
    /// Seconds of the whole training.
    pub seconds_total: f64,
    /// The track file trained on, when known (recorded in `summary.json`).
    pub track_path: Option<PathBuf>,
    /// The calibration's choice and scores, when the options asked for one.
    pub calibration: Option<calibrate::Calibration>,
}

impl Trained {
    /// The summary written to `summary.json` and printed by `jphmm train --json`.
    pub fn summary(&self) -> serde_json::Value {
        let models: serde_json::Map<String, serde_json::Value> = self
            .models
            .iter()
            .map(|m| (m.name().as_str().to_string(), m.summary()))
            .collect();
        serde_json::json!({
            "format": SUMMARY_FORMAT,
            "version": MODEL_VERSION,
            "training": self.training,
            "track": self.track_path.as_ref().map(|p| p.display().to_string()),
            "pathlet_space": self.space.as_ref().map(|s| serde_json::json!({
                "length": s.length,
                "dim": s.dim(),
                "point_dim": s.point_dim(),
                "variance_retained": s.pca.variance_retained(),
                "time_scale": s.time_scale,
                "n_pathlets": s.n_pathlets,
            })),
            "models": models,
            "seconds_per_model": self.seconds,
            "seconds_total": self.seconds_total,
            "calibration": self.calibration,
        })
    }

    /// Writes every model and `summary.json` into `dir`.
    pub fn save(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let mut files = Vec::new();
        for m in &self.models {
            files.extend(m.save(dir)?);
        }
        let p = dir.join("summary.json");
        crate::io::write_json(&p, &self.summary())?;
        files.push(p);
        Ok(files)
    }
}

/// Trains the requested models on the training part of `track` (the last
/// `opts.holdout` is held out), sharing one pathlet space and, for the pathlet
/// and smoothed pathlet HMMs, one fitted HMM. `progress` receives
/// [`TrainOptions::work`] units in all.
pub fn train_all(track: &Track, opts: &TrainOptions, progress: Progress) -> Result<Trained> {
    opts.check()?;
    let t_all = Instant::now();
    let (calibrated, calibration) = calibrate::calibrate(track, opts, progress)?;
    let opts = &calibrated;
    let data = TrainingSet::new(track, opts.holdout)?;
    let mut models = Vec::new();
    let mut seconds = BTreeMap::new();
    for name in ModelName::ALL {
        if !opts.only.contains(&name) {
            continue;
        }
        let t0 = Instant::now();
        models.push(name.fit(&data, opts, progress)?);
        seconds.insert(name, t0.elapsed().as_secs_f64());
    }
    models.sort_by_key(|m| m.name());
    Ok(Trained {
        models,
        space: data.space.into_inner().map(|(s, _)| s),
        training: data.info,
        seconds,
        seconds_total: t_all.elapsed().as_secs_f64(),
        track_path: None,
        calibration,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn holdout_is_the_end() {
        let t = Track::new(
            25.0,
            vec!["a".into()],
            (0..100).map(|i| i as f64).collect(),
            "x",
        );
        let (tr, info) = split_holdout(&t, 0.1).unwrap();
        assert_eq!(tr.frames(), 90);
        assert_eq!(tr.frame(89), &[89.0]);
        assert_eq!((info.train_frames, info.holdout_frames), (90, 10));
        assert!(split_holdout(&t, 0.95).is_err());
    }

    #[test]
    fn progress_reports_exactly_the_announced_work() {
        use std::sync::atomic::{AtomicU64, Ordering};
        let track = crate::pathlet::synthetic::track(40.0, 25.0, 3, 0.02, 1).track;
        for only in [
            ModelName::ALL.to_vec(),
            vec![ModelName::SmoothedPathletHmm],
            vec![ModelName::PathletHmm, ModelName::SmoothedPathletHmm],
            vec![ModelName::Original],
        ] {
            let opts = TrainOptions {
                only: only.clone(),
                states: StateCounts {
                    jphmm_states: 3,
                    appearance_hmm_states: 3,
                    pathlet_hmm_states: 3,
                },
                hmm: HmmFitOptions {
                    iters: 4,
                    ..HmmFitOptions::default()
                },
                ..TrainOptions::default()
            };
            let done = AtomicU64::new(0);
            let t = train_all(&track, &opts, &|n| {
                done.fetch_add(n, Ordering::Relaxed);
            })
            .unwrap();
            assert_eq!(done.load(Ordering::Relaxed), opts.work(), "{only:?}");
            let names: Vec<ModelName> = t.models.iter().map(|m| m.name()).collect();
            assert_eq!(names, only);
            assert_eq!(t.seconds.keys().copied().collect::<Vec<_>>(), only);
            assert_eq!(t.space.is_some(), only != [ModelName::Original]);
        }
    }
}
