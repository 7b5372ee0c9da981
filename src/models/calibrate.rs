//! Generation settings chosen from the training footage itself.
//!
//! A researcher with a new video cannot tune generation against observers,
//! and must not tune it against the held-out footage the observers and
//! `jphmm realism` judge with. Calibration therefore splits the *training*
//! frames again: the last [`TrainOptions::validation`] of each sequence is
//! set aside as validation frames `V`, and the JPHMM is fitted once on the
//! rest (at most [`MAX_FIT_FRAMES`] frames, so that calibration stays a
//! fraction of training at any length). Every candidate of [`CANDIDATES`]
//! (a reconstruction residual kind × an innovation law) is that one HMM with
//! its own residual model and innovations, so the candidates differ only in
//! the settings being chosen. Each generates [`CLIPS`] clips of
//! `max(10 s, |V|)`; its score is
//!
//! `S = KS(‖v_t‖, ‖v_t^V‖) + KS(‖a_t‖, ‖a_t^V‖)`,
//!
//! the Kolmogorov–Smirnov distances of the frame speeds and accelerations to
//! those of the validation frames, measured in the fitted frames' leading
//! principal components, each at unit variance ([`MotionSpace`], the
//! construction of the observers' perceptual space): how the motion is distributed, not
//! only its size, so footage that is mostly still with rare large steps and
//! smooth steady motion of the same rms score apart. The lowest score wins
//! if it beats the configured settings (the experiment file's or the flags'
//! `residual` and `jphmm_innovations`, the library's defaults where they are
//! not given; always the first candidate) by more than the KS distance's
//! sampling noise, the 5 % critical value `1.36·√((n+m)/(nm))` for `n`
//! validation and `m` generated frames; otherwise the configured settings
//! stay: a short validation split cannot tell small differences apart.
//! The models are then trained on all the training frames with the chosen
//! settings, and the choice and every score go in `summary.json`.
//!
//! # State counts
//!
//! A state count given as `auto` is chosen first, on the same split, by
//! cross-validated likelihood (e.g. Celeux & Durand, *Computational
//! Statistics* 2008): for `K` in [`STATE_GRID`] (while `K` ≤ the fitted
//! observations / [`OBS_PER_STATE`]) the model's HMM is fitted with `K`
//! states on the fitted frames' sequences (the appearance HMM's points, the
//! pathlet HMM's pathlets, the JPHMM's long pathlets) and scored on the
//! validation frames' own; the count with the highest validation
//! log-likelihood per observation is kept. The search stops after two
//! counts in a row score below the best. The smoothed pathlet HMM shares the
//! pathlet HMM's count.

use super::innovations::Innovations;
use super::jphmm::Jphmm;
use super::residual::{Residual, ResidualKind};
use super::training::{split_holdout, TrainingSet};
use super::{BehaviourModel, Fit, ModelName, Progress, TrainOptions};
use crate::error::{Error, Result};
use crate::hmm::SeqSet;
use crate::pathlet::point_lengths;
use crate::stats::ks_distance;
use crate::track::Track;
use serde::Serialize;

/// The candidates, the library's defaults first: every residual kind with each
/// innovation law ([`candidates_for`] puts the configured settings first).
pub const CANDIDATES: [(ResidualKind, Innovations); 8] = [
    (ResidualKind::Independent, Innovations::Gaussian),
    (ResidualKind::Var, Innovations::Gaussian),
    (ResidualKind::Frame, Innovations::Gaussian),
    (ResidualKind::Paced, Innovations::Gaussian),
    (ResidualKind::Independent, Innovations::Empirical),
    (ResidualKind::Var, Innovations::Empirical),
    (ResidualKind::Frame, Innovations::Empirical),
    (ResidualKind::Paced, Innovations::Empirical),
];
/// Generated clips per candidate.
pub const CLIPS: usize = 3;
/// At most this many training frames (the first ones) are fitted in calibration.
pub const MAX_FIT_FRAMES: usize = 15_000;
/// The two-sample KS critical value's coefficient at the 5 % level.
const KS_CRITICAL_5: f64 = 1.36;
/// Shortest generated clip, seconds.
const MIN_CLIP_SECONDS: f64 = 10.0;

/// State counts tried for an `auto` count.
pub const STATE_GRID: [usize; 16] = [
    2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128, 192, 256, 384,
];
/// Fitted observations per state at least (bounds [`STATE_GRID`]).
pub const OBS_PER_STATE: usize = 10;

/// One state count tried for an `auto` count.
#[derive(Debug, Clone, Serialize)]
pub struct StateCandidate {
    /// Hidden states.
    pub states: usize,
    /// Log-likelihood per observation of the fitted sequences.
    pub fit_log_likelihood: f64,
    /// Log-likelihood per observation of the validation sequences.
    pub validation_log_likelihood: f64,
}

/// The choice of one `auto` state count.
#[derive(Debug, Clone, Serialize)]
pub struct StateChoice {
    /// The model whose count this is.
    pub model: ModelName,
    /// Its key (and, with `-` for `_`, its flag).
    pub key: &'static str,
    /// Every count tried, ascending.
    pub candidates: Vec<StateCandidate>,
    /// The count chosen.
    pub chosen: usize,
}

/// What calibration measured and chose (`summary.json`'s `calibration`).
#[derive(Debug, Clone, Serialize)]
pub struct Calibration {
    /// Frames the candidates were fitted on.
    pub fit_frames: usize,
    /// Validation frames (the end of the training part).
    pub validation_frames: usize,
    /// The `auto` state counts, in key order.
    pub states: Vec<StateChoice>,
    /// The generation settings, when `calibrate` asked for them.
    pub settings: Option<Settings>,
}

/// One candidate's settings and scores.
#[derive(Debug, Clone, Serialize)]
pub struct Candidate {
    /// Reconstruction residual kind.
    pub residual: ResidualKind,
    /// Innovation law of the conditional draw.
    pub innovations: Innovations,
    /// KS distance of the frame speeds to the validation frames'.
    pub velocity_ks: f64,
    /// KS distance of the frame accelerations to the validation frames'.
    pub acceleration_ks: f64,
    /// `velocity_ks + acceleration_ks`; the lowest is chosen.
    pub score: f64,
}

/// The generation settings' choice.
#[derive(Debug, Clone, Serialize)]
pub struct Settings {
    /// The criterion, in words.
    pub criterion: &'static str,
    /// Share of the training frames validated on.
    pub validation_fraction: f64,
    /// Every candidate, in [`CANDIDATES`] order.
    pub candidates: Vec<Candidate>,
    /// How far below the defaults' score a candidate must be to be chosen:
    /// the two-sample KS distance at the 5 % level for the validation and
    /// generated frame counts, `1.36·√((n+m)/(nm))`.
    pub margin: f64,
    /// Index of the chosen candidate.
    pub chosen: usize,
}

impl Settings {
    /// The chosen candidate.
    pub fn choice(&self) -> &Candidate {
        &self.candidates[self.chosen]
    }
}

/// Frame speeds `‖v_t‖` and accelerations `‖a_t‖` of `track` in `space`,
/// within each of its segments.
fn motion(track: &Track, space: &MotionSpace) -> (Vec<f64>, Vec<f64>) {
    let (mut v, mut a) = (Vec::new(), Vec::new());
    for clip in track.segment_tracks() {
        let y: Vec<Vec<f64>> = (0..clip.frames())
            .map(|t| space.coords(clip.frame(t)))
            .collect();
        let norm =
            |f: &dyn Fn(usize) -> f64| (0..space.k()).map(f).map(|v| v * v).sum::<f64>().sqrt();
        v.extend((1..y.len()).map(|t| norm(&|c| y[t][c] - y[t - 1][c])));
        a.extend((2..y.len()).map(|t| norm(&|c| y[t][c] - 2.0 * y[t - 1][c] + y[t - 2][c])));
    }
    (v, a)
}

/// Variance the motion space keeps of the fitted frames, and its most modes.
const MOTION_VARIANCE: f64 = 0.95;
/// Most modes of the motion space.
const MOTION_MODES: usize = 6;

/// Where calibration measures motion: the leading principal components of
/// the fitted frames ([`MOTION_VARIANCE`] of their variance, at most
/// [`MOTION_MODES`]), each scaled to unit variance, the construction of the
/// observers' perceptual space. The footage's dominant modes carry what a
/// viewer sees; in every column at its own sd, the many small, mostly
/// tracker-noise columns of an AAM would outweigh them.
struct MotionSpace {
    pca: crate::linalg::Pca,
    inv_sd: Vec<f64>,
}

impl MotionSpace {
    fn fit(track: &Track) -> MotionSpace {
        let m = nalgebra::DMatrix::from_row_slice(track.frames(), track.dims(), &track.data);
        let pca = crate::linalg::Pca::fit(&m, MOTION_VARIANCE, Some(MOTION_MODES));
        let inv_sd = pca.whitening();
        MotionSpace { pca, inv_sd }
    }
    fn k(&self) -> usize {
        self.inv_sd.len()
    }
    fn coords(&self, frame: &[f64]) -> Vec<f64> {
        self.pca
            .project(frame)
            .iter()
            .zip(&self.inv_sd)
            .map(|(b, s)| b * s)
            .collect()
    }
}

/// The training frames of `track` split for calibration: the fitted part
/// (with its pathlet space) and the validation frames after it.
struct Split {
    data: TrainingSet,
    valid: Track,
}

fn split(track: &Track, opts: &TrainOptions) -> Result<Split> {
    let (train, _) = split_holdout(track, opts.holdout)?;
    let keep = MAX_FIT_FRAMES + MAX_FIT_FRAMES / 4;
    // the first frames, and validation after them (at the end of each clip)
    let train = if train.frames() > keep {
        train.slice(0, keep)
    } else {
        train
    };
    let data = TrainingSet::new(&train, opts.validation).map_err(|e| {
        Error::invalid(format!(
            "calibration: the training frames cannot be split for validation ({e})"
        ))
    })?;
    let valid = data.info.holdout_part(&train);
    Ok(Split { data, valid })
}

/// Resolves `auto` state counts and, with `calibrate`, the JPHMM's
/// generation settings, on a validation split of the training frames of
/// `track` (see the module docs). Returns `opts` with the choices and the
/// record (`None` when there was nothing to choose). One unit of progress
/// per `auto` count and per settings candidate.
pub fn calibrate(
    track: &Track,
    opts: &TrainOptions,
    progress: Progress,
) -> Result<(TrainOptions, Option<Calibration>)> {
    let auto = opts.states.auto();
    if auto.is_empty() && !opts.calibrate {
        return Ok((opts.clone(), None));
    }
    let sp = split(track, opts)?;
    let mut out = opts.clone();
    out.holdout = opts.validation;
    let quiet: Progress = &|_| {};
    let mut states = Vec::new();
    if !auto.is_empty() {
        let (space, points) = sp.data.space(&out, quiet)?;
        let vpoints = space.points(&sp.valid)?;
        let (lengths, vlengths) = (sp.data.point_lengths(), point_lengths(&sp.valid));
        for (model, key) in auto {
            // each model's own sequences, one per clip (and offset)
            let seqs = |p: &[f64], lens: &[usize]| match model {
                ModelName::AppearanceHmm => SeqSet {
                    data: p.to_vec(),
                    dim: space.point_dim(),
                    lengths: lens.to_vec(),
                },
                ModelName::Jphmm => space.pathlets_in(p, lens, true, 2).long(),
                _ => space.pathlets_in(p, lens, true, 1),
            };
            let choice = choose_states(
                model,
                key,
                &seqs(points, &lengths),
                &seqs(&vpoints, &vlengths),
                &out,
            )?;
            out.states.set(key, choice.chosen);
            states.push(choice);
            progress(1);
        }
    }
    let settings = if opts.calibrate {
        let (chosen, record) = choose_settings(&sp, &out, progress)?;
        out.residual = chosen.0;
        out.jphmm.jphmm_innovations = chosen.1;
        Some(record)
    } else {
        None
    };
    out.holdout = opts.holdout;
    Ok((
        out,
        Some(Calibration {
            fit_frames: sp.data.info.train_frames,
            validation_frames: sp.valid.frames(),
            states,
            settings,
        }),
    ))
}

/// Cross-validated likelihood over [`STATE_GRID`] (see the module docs).
fn choose_states(
    model: ModelName,
    key: &'static str,
    fit: &SeqSet,
    valid: &SeqSet,
    opts: &TrainOptions,
) -> Result<StateChoice> {
    let quiet: Progress = &|_| {};
    let (nf, nv) = (fit.len().max(1) as f64, valid.len().max(1) as f64);
    if valid.is_empty() {
        return Err(Error::invalid(format!(
            "calibration: {key} = auto needs validation frames that form at least one sequence; give more footage or a larger validation"
        )));
    }
    let mut candidates: Vec<StateCandidate> = Vec::new();
    let mut below = 0;
    for &k in STATE_GRID
        .iter()
        .filter(|&&k| k == STATE_GRID[0] || k * OBS_PER_STATE <= fit.len())
    {
        let (hmm, fitted) = super::fit_hmm(model, fit, k, opts, quiet)?;
        let v = hmm.score(&valid.view())? / nv;
        let f = fitted.log_likelihoods.last().copied().unwrap_or(f64::NAN) / nf;
        let best = candidates
            .iter()
            .map(|c| c.validation_log_likelihood)
            .fold(f64::NEG_INFINITY, f64::max);
        below = if v > best { 0 } else { below + 1 };
        candidates.push(StateCandidate {
            states: k,
            fit_log_likelihood: f,
            validation_log_likelihood: v,
        });
        if below >= 2 {
            break;
        }
    }
    let chosen = candidates
        .iter()
        .max_by(|a, b| {
            a.validation_log_likelihood
                .total_cmp(&b.validation_log_likelihood)
        })
        .map(|c| c.states)
        .expect("at least one count");
    Ok(StateChoice {
        model,
        key,
        candidates,
        chosen,
    })
}

/// [`CANDIDATES`] with the configured `(residual, innovations)` first and
/// the others in their order: the first is what calibration keeps unless
/// another is clearly closer to the validation frames.
pub fn candidates_for(opts: &TrainOptions) -> Vec<(ResidualKind, Innovations)> {
    let configured = (opts.residual, opts.jphmm.jphmm_innovations);
    std::iter::once(configured)
        .chain(CANDIDATES.into_iter().filter(|&c| c != configured))
        .collect()
}

/// The generation settings' candidates on the split (see the module docs).
fn choose_settings(
    sp: &Split,
    opts: &TrainOptions,
    progress: Progress,
) -> Result<((ResidualKind, Innovations), Settings)> {
    let data = &sp.data;
    let valid = &sp.valid;
    let mut fit_opts = opts.clone();
    fit_opts.only = vec![ModelName::Jphmm];
    fit_opts.calibrate = false;
    fit_opts.jphmm.jphmm_innovations = Innovations::Empirical;
    fit_opts.residual = ResidualKind::Independent;
    let quiet: Progress = &|_| {};
    let base = Jphmm::fit(data, &fit_opts, quiet)?;
    let (space, points) = data.space(&fit_opts, quiet)?;
    let space_m = MotionSpace::fit(&data.train);
    let (vv, va) = motion(valid, &space_m);
    let seconds = (valid.frames() as f64 / valid.fps).max(MIN_CLIP_SECONDS);
    let mut candidates = Vec::with_capacity(CANDIDATES.len());
    for (kind, innovations) in candidates_for(opts) {
        let residual = Residual::fit(kind, space, points, &data.train)?;
        let model = base.with_generation(residual, innovations)?;
        let (mut gv, mut ga) = (Vec::new(), Vec::new());
        for c in 0..CLIPS {
            let clip = model.generate(seconds, opts.hmm.seed.wrapping_add(1000 + c as u64))?;
            let (v, a) = motion(&clip, &space_m);
            gv.extend(v);
            ga.extend(a);
        }
        let (kv, ka) = (ks_distance(&gv, &vv), ks_distance(&ga, &va));
        candidates.push(Candidate {
            residual: kind,
            innovations,
            velocity_ks: kv,
            acceleration_ks: ka,
            score: kv + ka,
        });
        progress(1);
    }
    let best = (0..candidates.len())
        .min_by(|&a, &b| candidates[a].score.total_cmp(&candidates[b].score))
        .expect("at least one candidate");
    let (n, m) = (
        vv.len() as f64,
        (CLIPS * (seconds * valid.fps) as usize) as f64,
    );
    let margin = KS_CRITICAL_5 * ((n + m) / (n * m)).sqrt();
    let chosen = if candidates[best].score < candidates[0].score - margin {
        best
    } else {
        0
    };
    let c = &candidates[chosen];
    Ok((
        (c.residual, c.innovations),
        Settings {
            criterion: "velocity KS + acceleration KS against the validation frames",
            validation_fraction: opts.validation,
            candidates,
            margin,
            chosen,
        },
    ))
}
