//! The pathlet chain table (`jphmm chain`): where the fast events of the
//! footage go on their way through the pathlet models.
//!
//! The held-out footage `H` (the end of the track that no model was trained
//! on) is passed through each step of the chain the pathlet models use, and
//! each result is measured against `H` itself with the measures of
//! `jphmm realism` ([`crate::pilot::realism`]), in the same perceptual space
//! ([`crate::pilot::features::Space`], fitted on `H`):
//!
//! | row | what `H` goes through |
//! |---|---|
//! | `footage` | nothing (the reference: jump ratio 1, KS 0) |
//! | `resample` | arc-length resampling into points, then PCHIP back to 25 fps |
//! | `pca_uncapped` | + the pathlet PCA at the requested variance with no dimension cap (refitted on the training part) |
//! | `pca_cap{N}`, `pca_cap{N}_independent` | (for each `--caps N`) the PCA refitted with cap `N`, without and with the independent residual |
//! | `pca` | + the model's pathlet PCA (with its dimension cap) |
//! | `pca_footage_time` | the `pca` row's points with the footage's own time column |
//! | `pca_footage_behaviour` | the `pca` row's points with the footage's own behaviour columns (the PCA's time column) |
//! | `residual_independent` | + the residual added back as independent noise |
//! | `residual_var` | + the residual drawn from the autoregression (fitted on the training part) |
//! | `residual_frame` | the `pca` row's points at the footage's frame rate, + the frame residual drawn per frame (fitted on the training part) |
//! | `residual_paced` | + the `paced` residual: the points' residual as a process in frame time, and the resampling's frame residual by point spacing (fitted on the training part) |
//! | `hmm_gaussians` | each pathlet replaced by a draw from its Viterbi state's Gaussian (JPHMM, second block), + the model's residual |
//! | `conditional` | each pathlet replaced by eq. 10's draw given the footage's previous pathlet and the Viterbi state, + the model's residual |
//! | `generated` | free JPHMM generation (clips of the pool's length) |
//!
//! The representation rows are the reconstruction path (offset-0 pathlets of
//! `H`, projected and decoded), not generation. Every row ends with the
//! same PCHIP back to the footage's frame rate. Measures per row:
//! `jump_ratio` (the fraction of steps whose speed ‖v_t‖ exceeds `H`'s 99th
//! percentile, divided by 0.01, as in `jphmm realism`), `velocity_ks` (KS
//! distance of the speeds to `H`'s), `velocity_rms_ratio`, and the speed
//! quantiles q10, q50, q90, q99 divided by `H`'s, and the *roughness sd*
//! (`window_acceleration_sd`: the spread over windows of the clip length of
//! each window's rms frame acceleration, over the footage windows' mean;
//! for `generated`, one window per clip). The rows that draw (the
//! residual rows, `hmm_gaussians`, `conditional`) pool
//! [`ChainOptions::draws`] draws over the footage: one draw gives a jump
//! ratio from about a hundred steps above the 99th percentile, which moves by
//! ±0.05–0.1 from one draw to the next.
//!
//! Last, the *calibration* ([`Calibration`]): whether eq. 6's successor
//! probabilities and eq. 10's conditionals, given the footage's own pathlet,
//! spread the next one as widely as the footage's next pathlet falls from
//! their mean (the one-step variance ratio), and how large free generation's
//! steps between successive pathlets are against the footage's, whose ratio
//! is the same test made over the chain's own history.
//!
//! A second table, the *pace* ([`Pace`]), compares how fast the footage and
//! free generation go through pathlets, and whether a difference comes from
//! the states the chain visits or from the draws within a state: the mean
//! log time step `ln Δτ` of the points, in frames (the footage's points with
//! their Viterbi states, the generated points with the states that drew
//! them), and the same mean with one side's state occupancy and the other
//! side's per-state means. Over windows of the clip length (the footage's
//! consecutive windows, the generated clips) it also gives the spread of each
//! window's mean `ln Δτ` and of its rms frame acceleration, and their
//! correlation: whether one clip's roughness differs from another's as the
//! footage's windows do, and how closely it follows the clip's pace.

use crate::error::{Error, Result};
use crate::models::jphmm::Jphmm;
use crate::models::residual::{PacedResidual, Residual, ResidualVar};
use crate::models::BehaviourModel;
use crate::pathlet::PathletSpace;
use crate::pilot::features::{ks_distance, norms, quantile, Clip, Space};
use crate::track::Track;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use std::path::Path;

/// Speed quantiles reported, as fractions.
pub(crate) const SPEED_QUANTILES: [f64; 4] = [0.1, 0.5, 0.9, 0.99];

/// One row of the table.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ChainRow {
    /// Step name (see the module docs).
    pub step: String,
    /// Frames measured.
    pub frames: usize,
    /// Jump ratio (1: as the footage).
    pub jump_ratio: f64,
    /// KS distance of the speeds to the footage's.
    pub velocity_ks: f64,
    /// rms speed / the footage's.
    pub velocity_rms_ratio: f64,
    /// Speed quantiles ([`SPEED_QUANTILES`]) divided by the footage's.
    pub speed_quantile_ratios: Vec<f64>,
    /// Standard deviation over windows of the clip length (each track's
    /// consecutive whole windows; a track shorter than one window is one) of
    /// each window's rms frame acceleration in the perceptual space, divided
    /// by the footage windows' mean: how much roughness differs from one
    /// clip to the next (the footage row is the footage's own spread).
    pub window_acceleration_sd: f64,
}

/// How fast the footage and free generation go through pathlets (see the
/// module docs). Each pair is (footage, generated).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Pace {
    /// Pathlets per 10 s.
    pub pathlets_per_10s: [f64; 2],
    /// Mean `ln Δτ` of the points, frames.
    pub mean_log_step: [f64; 2],
    /// Mean run of one state, pathlets.
    pub mean_state_run: [f64; 2],
    /// Mean `ln Δτ` with the generated state occupancy and the footage's
    /// per-state means (states both visit).
    pub generated_occupancy_footage_steps: f64,
    /// Mean `ln Δτ` with the footage's state occupancy and the generated
    /// per-state means (states both visit).
    pub footage_occupancy_generated_steps: f64,
    /// Standard deviation over windows of the clip length of each window's
    /// mean `ln Δτ`: the footage's consecutive windows, and the generated
    /// clips.
    pub window_log_step_sd: [f64; 2],
    /// Standard deviation over the same windows of each window's rms frame
    /// acceleration in the perceptual space, divided by the footage windows'
    /// mean: how much the roughness of one clip differs from another's.
    pub window_acceleration_sd: [f64; 2],
    /// Correlation over windows of the mean `ln Δτ` with the rms
    /// acceleration: how much a window's roughness follows its pace.
    pub window_pace_roughness_correlation: [f64; 2],
    /// Every footage window as `[mean ln Δτ, rms acceleration / the footage
    /// windows' mean]`, the points of [`plot_windows`].
    pub windows_footage: Vec<[f64; 2]>,
    /// Every generated clip, as [`Self::windows_footage`].
    pub windows_generated: Vec<[f64; 2]>,
}

/// Mean `ln Δτ` of the points of each window of `seconds` (by the points'
/// own durations; an incomplete last window is dropped unless it is the
/// only one).
fn window_log_steps(space: &PathletSpace, points: &[f64], seconds: f64) -> Vec<(f64, usize)> {
    let p = space.point_dim();
    let (mut out, mut sum, mut n, mut dur) = (Vec::new(), 0.0, 0usize, 0.0);
    let mut frame = 0.0;
    let mut start = 0usize;
    for x in points.chunks_exact(p) {
        let t = space.log_step(x);
        sum += t;
        n += 1;
        dur += t.exp() / space.fps;
        frame += t.exp();
        if dur >= seconds {
            out.push((sum / n as f64, start));
            start = frame.round() as usize;
            (sum, n, dur) = (0.0, 0, 0.0);
        }
    }
    if out.is_empty() && n > 0 {
        out.push((sum / n as f64, 0));
    }
    out
}

/// `[pace, roughness / mean]` per window.
fn pairs(pace: &[f64], rough: &[f64], mean: f64) -> Vec<[f64; 2]> {
    pace.iter()
        .zip(rough)
        .map(|(&p, &r)| [p, r / mean.max(1e-300)])
        .collect()
}

fn sd(v: &[f64]) -> f64 {
    let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
    (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

fn correlation(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()).max(1) as f64;
    let (ma, mb) = (a.iter().sum::<f64>() / n, b.iter().sum::<f64>() / n);
    let c: f64 = a
        .iter()
        .zip(b)
        .map(|(x, y)| (x - ma) * (y - mb))
        .sum::<f64>()
        / n;
    let s = sd(a) * sd(b);
    if s > 0.0 {
        c / s
    } else {
        0.0
    }
}

/// Whether eq. 6 and eq. 10 spread the next pathlet as widely as the footage
/// does, one step ahead and in free generation (see the module docs).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Calibration {
    /// Held-out footage: `Σ_n ‖λ_{n+1} − E[λ_{n+1}]‖² / Σ_n tr Var[λ_{n+1}]` under the
    /// one-step predictive mixture `Σ_k p(k | q_n, λ_n) N(μ_{2|1,k}(λ_n), K_{2|1,k})`
    /// (eq. 6's successor probabilities, eq. 10–11's conditionals; `q_n` the
    /// Viterbi state that drew `λ_n`). 1: calibrated; above 1: too narrow.
    pub one_step_variance_ratio: f64,
    /// rms of the step `λ_{n+1} − λ_n` between successive pathlets, per
    /// coordinate, free generation over the footage: the median over
    /// coordinates.
    pub step_rms_ratio_median: f64,
    /// The same ratio over all coordinates together.
    pub step_rms_ratio: f64,
}

/// Per-state sums of `ln Δτ` (sum, points) and the run lengths of a state
/// sequence, gathered over pathlets.
struct PaceSums {
    per_state: Vec<(f64, usize)>,
    seconds: f64,
    pathlets: usize,
    runs: usize,
}

impl PaceSums {
    fn new(k: usize) -> PaceSums {
        PaceSums {
            per_state: vec![(0.0, 0); k],
            seconds: 0.0,
            pathlets: 0,
            runs: 0,
        }
    }
    /// Adds the pathlets of `points` (`l` points each) with their states.
    fn add(&mut self, space: &PathletSpace, points: &[f64], states: &[usize]) {
        let (p, l) = (space.point_dim(), space.length);
        for (n, &q) in states.iter().enumerate() {
            if (n + 1) * l * p > points.len() {
                break;
            }
            if n == 0 || states[n - 1] != q {
                self.runs += 1;
            }
            self.pathlets += 1;
            for x in points[n * l * p..(n + 1) * l * p].chunks(p) {
                let t = space.log_step(x);
                self.per_state[q].0 += t;
                self.per_state[q].1 += 1;
                self.seconds += t.exp() / space.fps;
            }
        }
    }
    fn mean(&self) -> f64 {
        let (s, n) = self
            .per_state
            .iter()
            .fold((0.0, 0), |(a, b), &(s, n)| (a + s, b + n));
        s / n.max(1) as f64
    }
    /// Mean of `means`' per-state means weighted by this side's occupancy.
    fn cross(&self, means: &PaceSums) -> f64 {
        let (mut s, mut w) = (0.0, 0.0);
        for (&(_, n), &(ms, mn)) in self.per_state.iter().zip(&means.per_state) {
            if n > 0 && mn > 0 {
                s += n as f64 * ms / mn as f64;
                w += n as f64;
            }
        }
        s / w.max(1.0)
    }
}

/// Sums of squared steps between successive pathlets, per coordinate.
struct StepSums {
    sq: Vec<f64>,
    n: usize,
}

impl StepSums {
    fn new(m: usize) -> StepSums {
        StepSums {
            sq: vec![0.0; m],
            n: 0,
        }
    }
    /// Adds the steps of one pathlet sequence (`dim` coordinates each).
    fn add(&mut self, lambdas: &[f64]) {
        let m = self.sq.len();
        for w in lambdas.chunks_exact(m).collect::<Vec<_>>().windows(2) {
            for (j, s) in self.sq.iter_mut().enumerate() {
                *s += (w[1][j] - w[0][j]).powi(2);
            }
            self.n += 1;
        }
    }
    fn per_coord(&self, j: usize) -> f64 {
        self.sq[j] / self.n.max(1) as f64
    }
    fn total(&self) -> f64 {
        self.sq.iter().sum::<f64>() / self.n.max(1) as f64
    }
}

/// The table.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct ChainTable {
    /// Format version (5; version 4 had no `window_acceleration_sd` in the
    /// rows, no `window_frames` and no `pace.windows_*`, version 3 no window
    /// spreads in `pace`, version 2 no `draws`, version 1 no `pace`).
    pub version: u32,
    /// Frames per window of the roughness spreads (the clip length).
    pub window_frames: usize,
    /// Draws pooled in each row that draws ([`ChainOptions::draws`]).
    pub draws: usize,
    /// Held-out frames.
    pub heldout_frames: usize,
    /// The footage's speed quantiles ([`SPEED_QUANTILES`]), perceptual units per frame.
    pub heldout_speed_quantiles: Vec<f64>,
    /// Pathlet dimensions of the model's space and of the uncapped space.
    pub pathlet_dims: [usize; 2],
    /// The rows, in chain order.
    pub rows: Vec<ChainRow>,
    /// The footage's and free generation's pace through pathlets.
    pub pace: Pace,
    /// One-step and free-generation spread of the pathlets.
    pub calibration: Calibration,
}

/// Options of [`chain_table`]; also `jphmm chain`'s flags (each field's
/// first paragraph is its `--help` line), checked by [`ChainOptions::check`].
#[derive(Debug, Clone, clap::Args)]
pub struct ChainOptions {
    /// Generated clips of the `generated` row.
    #[arg(long, default_value_t = 20)]
    pub clips: usize,
    /// Seconds per generated clip.
    #[arg(long, default_value_t = 10.0)]
    pub clip_seconds: f64,
    /// Seed of every draw.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Draws pooled in each row that draws (residual, `hmm_gaussians`, `conditional`).
    ///
    /// One draw over the footage gives a jump ratio from about a hundred
    /// steps above the footage's 99th percentile, whose count varies by
    /// ±10 % from draw to draw.
    #[arg(long, default_value_t = 5, long_help = None)]
    pub draws: usize,
    /// Extra pathlet dimension caps to measure (rows `pca_capN`, `pca_capN_independent`), e.g. `80,150`.
    ///
    /// For each cap `N`, rows `pca_cap{N}` (the pathlet PCA refitted on the
    /// training part with that cap) and `pca_cap{N}_independent` (+ the
    /// independent residual).
    #[arg(long, value_delimiter = ',', long_help = None)]
    pub caps: Vec<usize>,
}

impl ChainOptions {
    /// Every cap at least 1 (the uncapped PCA is always measured); the
    /// error names the flag.
    pub fn check(&self) -> std::result::Result<(), crate::error::OptionError> {
        if self.caps.contains(&0) {
            return Err(crate::error::OptionError::flag(
                "caps",
                "a dimension cap to measure must be at least 1 (the uncapped PCA is always measured)",
            ));
        }
        Ok(())
    }
}

impl Default for ChainOptions {
    fn default() -> Self {
        ChainOptions {
            clips: 20,
            clip_seconds: 10.0,
            seed: 1,
            draws: 5,
            caps: Vec::new(),
        }
    }
}

/// The measures of one processed track against the footage.
struct Reference {
    space: Space,
    speeds: Vec<f64>,
    q: Vec<f64>,
    rms: f64,
    /// Frames per window of [`ChainRow::window_acceleration_sd`].
    window: usize,
    /// The footage windows' mean rms acceleration.
    roughness: f64,
}

fn rms(v: &[f64]) -> f64 {
    (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt()
}

impl Reference {
    fn new(held: &Track, window: usize) -> Result<Reference> {
        let clip = Clip::from_track(held);
        let space = Space::fit(&clip)?;
        let speeds = norms(&space.project(&clip)?.diff());
        let q = SPEED_QUANTILES
            .iter()
            .map(|&p| quantile(&speeds, p))
            .collect();
        let mut r = Reference {
            rms: rms(&speeds),
            space,
            speeds,
            q,
            window: window.max(3),
            roughness: 1.0,
        };
        let w = r.window_roughness(std::slice::from_ref(held))?;
        r.roughness = (w.iter().sum::<f64>() / w.len().max(1) as f64).max(1e-300);
        Ok(r)
    }

    /// rms frame acceleration of each whole window of each track.
    fn window_roughness(&self, tracks: &[Track]) -> Result<Vec<f64>> {
        let mut out = Vec::new();
        for t in tracks {
            let n = (t.frames() / self.window).max(1);
            for k in 0..n {
                let end = ((k + 1) * self.window).min(t.frames());
                out.push(self.acceleration_rms(&t.slice(k * self.window, end))?);
            }
        }
        Ok(out)
    }

    /// rms frame acceleration of a track in the footage's perceptual space.
    fn acceleration_rms(&self, t: &Track) -> Result<f64> {
        Ok(rms(&norms(
            &self.space.project(&Clip::from_track(t))?.diff().diff(),
        )))
    }

    fn row(&self, step: &str, tracks: &[Track]) -> Result<ChainRow> {
        let mut speeds = Vec::new();
        let mut frames = 0;
        for t in tracks {
            speeds.extend(norms(&self.space.project(&Clip::from_track(t))?.diff()));
            frames += t.frames();
        }
        let q99 = self.q[SPEED_QUANTILES.len() - 1];
        let jump =
            speeds.iter().filter(|&&s| s > q99).count() as f64 / speeds.len().max(1) as f64 / 0.01;
        let windows = self.window_roughness(tracks)?;
        Ok(ChainRow {
            window_acceleration_sd: sd(&windows) / self.roughness,
            step: step.to_string(),
            frames,
            jump_ratio: jump,
            velocity_ks: ks_distance(&speeds, &self.speeds),
            velocity_rms_ratio: rms(&speeds) / self.rms,
            speed_quantile_ratios: SPEED_QUANTILES
                .iter()
                .zip(&self.q)
                .map(|(&p, &h)| quantile(&speeds, p) / h)
                .collect(),
        })
    }
}

/// Decodes pathlet coordinates back to tracks of the footage's frame rate
/// and length, drawing every residual from one seeded stream.
struct Decoder {
    fps: f64,
    frames: usize,
    draws: usize,
    rng: ChaCha8Rng,
}

impl Decoder {
    /// Decodes offset-0 pathlet coordinates (`n × dim`) to points, adds a
    /// residual draw (`None`: none), and returns the track.
    fn once(
        &mut self,
        space: &PathletSpace,
        lambdas: &[f64],
        residual: Option<&Residual>,
    ) -> Result<Track> {
        let rng = &mut self.rng;
        let mut pts = space.decode_sequence(lambdas);
        match residual {
            None | Some(Residual::Frame(_)) => {}
            Some(Residual::Independent) => space.add_residual(&mut pts, rng),
            Some(Residual::Var(v)) => v.sampler(rng).add_to_points(&mut pts, rng),
            Some(Residual::Paced(v)) => {
                v.add_to_points(space, &mut pts, 0, &mut Default::default(), rng)
            }
        }
        let mut t = space.points_to_track(&pts, self.fps, Some(self.frames))?;
        match residual {
            Some(Residual::Frame(v)) => v.sampler(rng).add_to_frames(&mut t.data, rng),
            Some(Residual::Paced(v)) => v.add_to_frames(space, &pts, self.fps, &mut t.data, rng),
            _ => {}
        }
        Ok(t)
    }

    /// [`Self::once`] with `residual`, `draws` times (at least once), for
    /// rows pooled over draws.
    fn pooled(
        &mut self,
        space: &PathletSpace,
        lambdas: &[f64],
        residual: &Residual,
    ) -> Result<Vec<Track>> {
        (0..self.draws.max(1))
            .map(|_| self.once(space, lambdas, Some(residual)))
            .collect()
    }
}

/// The representation rows of the chain (`footage`, `resample`, `pca`,
/// `residual_independent`, and with `train` also `residual_paced`) for a
/// pathlet space alone: `held` through the space's resampling, its PCA, and
/// its PCA with the independent residual (and with the paced residual fitted
/// on `train`, the footage the space was fitted on), pooled over `draws`
/// draws from `seed`, each measured against `held` as in [`chain_table`],
/// with windows of [`ChainOptions::default`]'s clip length. `space` should have been fitted on footage other
/// than `held`. No model is needed: this is what the representation keeps of
/// the footage's fast steps before any HMM draws.
pub fn representation_rows(
    space: &PathletSpace,
    held: &Track,
    train: Option<&Track>,
    draws: usize,
    seed: u64,
) -> Result<Vec<ChainRow>> {
    if held.dims() != space.dims() {
        return Err(Error::invalid(format!(
            "the footage has {} behaviour dimensions but the pathlet space {}",
            held.dims(),
            space.dims()
        )));
    }
    if held.frames() < 3 * space.length + 1 {
        return Err(Error::invalid(format!(
            "the footage has {} frames: too few to measure (at least {})",
            held.frames(),
            3 * space.length + 1
        )));
    }
    let (fps, frames) = (held.fps, held.frames());
    let window = (ChainOptions::default().clip_seconds * fps).round() as usize;
    let reference = Reference::new(held, window)?;
    let mut dec = Decoder {
        fps,
        frames,
        draws,
        rng: ChaCha8Rng::seed_from_u64(seed),
    };
    let pts = space.points(held)?;
    let seqs = space.pathlets(&pts, false, 1);
    let mut rows = vec![
        reference.row("footage", std::slice::from_ref(held))?,
        reference.row(
            "resample",
            &[space.points_to_track(&pts, fps, Some(frames))?],
        )?,
        reference.row("pca", &[dec.once(space, &seqs.data, None)?])?,
        reference.row(
            "residual_independent",
            &dec.pooled(space, &seqs.data, &Residual::Independent)?,
        )?,
    ];
    if let Some(train) = train {
        if train.dims() != space.dims() {
            return Err(Error::invalid(format!(
                "the training footage has {} behaviour dimensions but the pathlet space {}",
                train.dims(),
                space.dims()
            )));
        }
        let paced = PacedResidual::fit(space, &space.points(train)?, train)?;
        rows.push(reference.row(
            "residual_paced",
            &dec.pooled(space, &seqs.data, &Residual::Paced(paced))?,
        )?);
    }
    Ok(rows)
}

/// The rows measured so far, each reported to `progress` as it is added.
struct Rows<'a> {
    reference: &'a Reference,
    rows: Vec<ChainRow>,
    progress: &'a dyn Fn(&str),
}

impl Rows<'_> {
    /// Measures `tracks` as row `step`.
    fn push(&mut self, step: &str, tracks: &[Track]) -> Result<()> {
        self.rows.push(self.reference.row(step, tracks)?);
        (self.progress)(step);
        Ok(())
    }
}

/// The footage, the model and the decoder one chain table is computed from.
struct Chain<'a> {
    model: &'a Jphmm,
    opts: &'a ChainOptions,
    space: &'a PathletSpace,
    /// The training part of the track.
    train: Track,
    /// The held-out footage `H`.
    held: Track,
    /// `H`'s points in the model's pathlet space.
    pts: Vec<f64>,
    /// `H`'s offset-0 pathlets.
    seqs: crate::hmm::SeqSet,
    /// The Viterbi states of `H`'s long pathlets.
    path: Vec<usize>,
    dec: Decoder,
}

/// Computes the chain table of a JPHMM on the track it was trained on
/// (the model's training record gives the hold-out). `progress` is called
/// once per row.
pub fn chain_table(
    model: &Jphmm,
    track: &Track,
    opts: &ChainOptions,
    progress: &dyn Fn(&str),
) -> Result<ChainTable> {
    check_chain_inputs(model, track, opts)?;
    let info = model.training();
    let train = info.train_part(track);
    let held = info.holdout_part(track);
    let (fps, frames) = (held.fps, held.frames());
    let reference = Reference::new(&held, (opts.clip_seconds * fps).round() as usize)?;
    let space = model.space();
    let pts = space.points(&held)?;
    let seqs = space.pathlets_in(&pts, &crate::pathlet::point_lengths(&held), false, 1);
    let (_, path) = model.hmm().decode(&seqs.long().view())?;
    let mut c = Chain {
        model,
        opts,
        space,
        train,
        held,
        pts,
        seqs,
        path,
        dec: Decoder {
            fps,
            frames,
            draws: opts.draws,
            rng: ChaCha8Rng::seed_from_u64(opts.seed),
        },
    };
    let mut rows = Rows {
        reference: &reference,
        rows: Vec::new(),
        progress,
    };
    let uncapped_dim = c.representation_rows(&mut rows)?;
    c.hmm_rows(&mut rows)?;
    let clips = (0..opts.clips.max(1))
        .map(|i| model.generate(opts.clip_seconds, opts.seed.wrapping_add(1000 + i as u64)))
        .collect::<Result<Vec<_>>>()?;
    rows.push("generated", &clips)?;
    let (pace, win_frames, gen_steps) = c.pace(&reference, &clips)?;
    progress("pace");
    let calibration = c.calibration(&gen_steps);
    progress("calibration");

    Ok(ChainTable {
        version: 5,
        window_frames: win_frames,
        draws: opts.draws.max(1),
        heldout_frames: frames,
        heldout_speed_quantiles: reference.q.clone(),
        pathlet_dims: [space.dim(), uncapped_dim],
        rows: rows.rows,
        pace,
        calibration,
    })
}

/// Checks that `track` is the one `model` was trained on, with a hold-out
/// long enough to measure, and that every cap is at least 1.
fn check_chain_inputs(model: &Jphmm, track: &Track, opts: &ChainOptions) -> Result<()> {
    let info = model.training();
    model.check_track(track)?;
    if track.frames() != info.track_frames {
        return Err(Error::invalid(format!(
            "the track has {} frames but the model was trained on one of {}: pass the track it was trained on",
            track.frames(),
            info.track_frames
        )));
    }
    opts.check()?;
    if info.holdout_frames < 3 * model.space().length + 1 {
        return Err(Error::invalid(format!(
            "the model's hold-out has {} frames: too few to measure (train with a hold-out)",
            info.holdout_frames
        )));
    }
    Ok(())
}

impl Chain<'_> {
    /// The representation rows, `footage` to `residual_paced` (see the
    /// module docs); returns the uncapped PCA's dimension.
    fn representation_rows(&mut self, rows: &mut Rows<'_>) -> Result<usize> {
        let (space, held, train) = (self.space, &self.held, &self.train);
        let (fps, frames) = (self.dec.fps, self.dec.frames);
        let (pts, dec) = (&self.pts, &mut self.dec);
        rows.push("footage", std::slice::from_ref(held))?;
        rows.push(
            "resample",
            &[space.points_to_track(pts, fps, Some(frames))?],
        )?;

        let refit = |cap: Option<usize>| {
            PathletSpace::fit(
                train,
                space.length,
                space.variance_fraction,
                cap,
                space.time_share,
                space.weighting.as_ref().map(|w| w.weight),
            )
            .map(|(s, _)| s)
        };
        let uncapped = refit(None)?;
        let useqs = uncapped.pathlets(&uncapped.points(held)?, false, 1);
        rows.push("pca_uncapped", &[dec.once(&uncapped, &useqs.data, None)?])?;
        for &cap in &self.opts.caps {
            let cs = refit(Some(cap))?;
            let cq = cs.pathlets(&cs.points(held)?, false, 1);
            rows.push(&format!("pca_cap{cap}"), &[dec.once(&cs, &cq.data, None)?])?;
            rows.push(
                &format!("pca_cap{cap}_independent"),
                &dec.pooled(&cs, &cq.data, &Residual::Independent)?,
            )?;
        }

        let seqs = &self.seqs;
        rows.push("pca", &[dec.once(space, &seqs.data, None)?])?;
        // the same points with the footage's own time column, then with its own
        // behaviour columns: how much of the PCA's loss is in each half of a point
        let (p, d) = (space.point_dim(), space.dims());
        let with_footage = |cols: std::ops::Range<usize>| {
            let mut x = space.decode_sequence(&seqs.data);
            for (a, b) in x.chunks_mut(p).zip(pts.chunks(p)) {
                a[cols.clone()].copy_from_slice(&b[cols.clone()]);
            }
            space.points_to_track(&x, fps, Some(frames))
        };
        rows.push("pca_footage_time", &[with_footage(d..d + 1)?])?;
        rows.push("pca_footage_behaviour", &[with_footage(0..d)?])?;
        rows.push(
            "residual_independent",
            &dec.pooled(space, &seqs.data, &Residual::Independent)?,
        )?;
        let train_pts = space.points(train)?;
        let own = self.model.residual();
        let var = match own {
            Residual::Var(v) => v.clone(),
            _ => {
                ResidualVar::fit_space_in(space, &train_pts, &crate::pathlet::point_lengths(train))?
            }
        };
        rows.push(
            "residual_var",
            &dec.pooled(space, &seqs.data, &Residual::Var(var))?,
        )?;
        let frame = match own {
            Residual::Frame(v) => v.clone(),
            _ => ResidualVar::fit_frames(space, &train_pts, train)?,
        };
        rows.push(
            "residual_frame",
            &dec.pooled(space, &seqs.data, &Residual::Frame(frame))?,
        )?;
        let paced = match own {
            Residual::Paced(v) => v.clone(),
            _ => PacedResidual::fit(space, &train_pts, train)?,
        };
        rows.push(
            "residual_paced",
            &dec.pooled(space, &seqs.data, &Residual::Paced(paced))?,
        )?;
        Ok(uncapped.dim())
    }

    /// The state of the long pathlet that holds pathlet `n` as its second
    /// half (pathlet 0 takes the first state).
    fn state_of(&self, n: usize) -> usize {
        self.path[n.saturating_sub(1).min(self.path.len() - 1)]
    }

    /// The rows `hmm_gaussians` and `conditional`: each of the footage's
    /// pathlets redrawn from its Viterbi state, with the model's residual.
    fn hmm_rows(&mut self, rows: &mut Rows<'_>) -> Result<()> {
        let (model, seqs) = (self.model, &self.seqs);
        let m = self.space.dim();
        let n_pathlets = seqs.len();
        let own = model.residual();
        let (mut drawn, mut cond) = (Vec::new(), Vec::new());
        for _ in 0..self.opts.draws.max(1) {
            let mut d = Vec::with_capacity(n_pathlets * m);
            let mut c = Vec::with_capacity(n_pathlets * m);
            for n in 0..n_pathlets {
                let q = self.state_of(n);
                let g = model.hmm().state_gaussian(q);
                let block = if n == 0 { 0..m } else { m..2 * m };
                d.extend(g.marginal(block)?.sample(&mut self.dec.rng));
                if n == 0 {
                    c.extend_from_slice(seqs.row(0));
                } else {
                    c.extend(
                        model
                            .state_conditional(q)
                            .sample_given(seqs.row(n - 1), &mut self.dec.rng),
                    );
                }
            }
            drawn.push(self.dec.once(self.space, &d, Some(own))?);
            cond.push(self.dec.once(self.space, &c, Some(own))?);
        }
        rows.push("hmm_gaussians", &drawn)?;
        rows.push("conditional", &cond)
    }

    /// The pace table (see [`Pace`]) of the footage against free generation
    /// (`clips`, and the pathlets of the same seeds), with the window length
    /// in frames and the generated pathlets' step sums, which the calibration
    /// compares with the footage's.
    fn pace(&self, reference: &Reference, clips: &[Track]) -> Result<(Pace, usize, StepSums)> {
        let (model, space, opts) = (self.model, self.space, self.opts);
        let (fps, frames) = (self.dec.fps, self.dec.frames);
        let (pts, n_pathlets) = (&self.pts, self.seqs.len());
        // pathlet n ≥ 1 of the footage is the second of long pathlet n − 1
        let k = model.hmm().n_states();
        let p = space.point_dim();
        let mut foot = PaceSums::new(k);
        let l = space.length;
        if n_pathlets > 1 {
            let states: Vec<usize> = (1..n_pathlets).map(|n| self.state_of(n)).collect();
            foot.add(space, &pts[l * p..], &states);
        }
        let mut gen = PaceSums::new(k);
        let mut gen_steps = StepSums::new(space.dim());
        let mut gen_windows = Vec::new();
        for i in 0..opts.clips.max(1) {
            let g = model
                .generate_pathlets(opts.clip_seconds, opts.seed.wrapping_add(1000 + i as u64))?;
            gen.add(space, &g.points, &g.states);
            gen_steps.add(&g.lambdas);
            gen_windows.push(window_log_steps(space, &g.points, f64::INFINITY)[0].0);
        }
        // windows of the clip length: pace against roughness, footage and clips
        let win_frames = ((opts.clip_seconds * fps).round() as usize).max(3);
        let mut foot_pace = Vec::new();
        let mut foot_rough = Vec::new();
        for (t, start) in window_log_steps(space, pts, opts.clip_seconds) {
            if start + win_frames <= frames {
                foot_pace.push(t);
                foot_rough
                    .push(reference.acceleration_rms(&self.held.slice(start, start + win_frames))?);
            }
        }
        let gen_rough = clips
            .iter()
            .map(|c| reference.acceleration_rms(c))
            .collect::<Result<Vec<_>>>()?;
        let rough_mean = foot_rough.iter().sum::<f64>() / foot_rough.len().max(1) as f64;
        let rel = |v: &[f64]| sd(v) / rough_mean.max(1e-300);
        let per_10s = |s: &PaceSums| 10.0 * s.pathlets as f64 / s.seconds.max(1e-12);
        let run = |s: &PaceSums| s.pathlets as f64 / s.runs.max(1) as f64;
        let pace = Pace {
            pathlets_per_10s: [per_10s(&foot), per_10s(&gen)],
            mean_log_step: [foot.mean(), gen.mean()],
            mean_state_run: [run(&foot), run(&gen)],
            generated_occupancy_footage_steps: gen.cross(&foot),
            footage_occupancy_generated_steps: foot.cross(&gen),
            window_log_step_sd: [sd(&foot_pace), sd(&gen_windows)],
            window_acceleration_sd: [rel(&foot_rough), rel(&gen_rough)],
            window_pace_roughness_correlation: [
                correlation(&foot_pace, &foot_rough),
                correlation(&gen_windows, &gen_rough),
            ],
            windows_footage: pairs(&foot_pace, &foot_rough, rough_mean),
            windows_generated: pairs(&gen_windows, &gen_rough, rough_mean),
        };
        Ok((pace, win_frames, gen_steps))
    }

    /// The calibration (see [`Calibration`]): one step ahead on the footage,
    /// pathlet n + 1 predicted from pathlet n and the state that drew it
    /// (long pathlet n − 1), and free generation's steps (`gen_steps`)
    /// against the footage's.
    fn calibration(&self, gen_steps: &StepSums) -> Calibration {
        let (model, seqs) = (self.model, &self.seqs);
        let m = self.space.dim();
        let (mut err2, mut var) = (0.0, 0.0);
        for n in 1..seqs.len().saturating_sub(1) {
            let q = self.state_of(n);
            let given = seqs.row(n);
            let next = seqs.row(n + 1);
            let mut mean = vec![0.0; m];
            let mut second = 0.0;
            for (kk, w) in model.transition_probabilities(q, given) {
                let c = model.state_conditional(kk);
                let mu = c.mean_given(given);
                for (j, v) in mu.iter().enumerate() {
                    mean[j] += w * v;
                    second += w * (c.cov()[(j, j)] + v * v);
                }
            }
            var += second - mean.iter().map(|v| v * v).sum::<f64>();
            err2 += next
                .iter()
                .zip(&mean)
                .map(|(x, e)| (x - e).powi(2))
                .sum::<f64>();
        }
        let mut foot_steps = StepSums::new(m);
        foot_steps.add(&seqs.data);
        let ratios: Vec<f64> = (0..m)
            .map(|j| (gen_steps.per_coord(j) / foot_steps.per_coord(j)).sqrt())
            .collect();
        Calibration {
            one_step_variance_ratio: err2 / var.max(1e-300),
            step_rms_ratio_median: quantile(&ratios, 0.5),
            step_rms_ratio: (gen_steps.total() / foot_steps.total()).sqrt(),
        }
    }
}

/// Plots the pace table's windows (roughness against pace: each window's
/// rms frame acceleration over the footage windows' mean, against its mean
/// `ln Δτ`), footage and generated clips, as a PNG written atomically.
pub fn plot_windows(table: &ChainTable, path: &Path) -> Result<()> {
    use plotters::prelude::*;
    crate::figures::ensure_font();
    let pc = &table.pace;
    let all = || pc.windows_footage.iter().chain(&pc.windows_generated);
    if all().any(|w| !w.iter().all(|v| v.is_finite())) || pc.windows_footage.is_empty() {
        return Err(Error::parse(
            path,
            "the chain table has no finite windows to plot",
        ));
    }
    let range = |k: usize| {
        let (lo, hi) = all().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), w| {
            (a.min(w[k]), b.max(w[k]))
        });
        let pad = 0.05 * (hi - lo).max(1e-3);
        (lo - pad)..(hi + pad)
    };
    let draw = |e: &dyn std::fmt::Display| Error::parse(path, format!("cannot draw the plot: {e}"));
    let (w, h) = (900u32, 600u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| draw(&e))?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                format!(
                    "Roughness against pace, windows of {} frames",
                    table.window_frames
                ),
                ("sans-serif", 24),
            )
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(range(0), range(1))
            .map_err(|e| draw(&e))?;
        chart
            .configure_mesh()
            .x_desc("mean ln Δτ of the window's points (frames)")
            .y_desc("rms frame acceleration / footage mean")
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(|e| draw(&e))?;
        let series = [
            (
                "held-out footage",
                &pc.windows_footage,
                RGBColor(40, 90, 200),
            ),
            (
                "generated clips",
                &pc.windows_generated,
                RGBColor(220, 110, 30),
            ),
        ];
        for (label, pts, col) in series {
            chart
                .draw_series(
                    pts.iter()
                        .map(|p| Circle::new((p[0], p[1]), 4, col.mix(0.8).filled())),
                )
                .map_err(|e| draw(&e))?
                .label(format!(
                    "{label} ({}; sd {:.3})",
                    pts.len(),
                    sd(&pts.iter().map(|p| p[1]).collect::<Vec<_>>())
                ))
                .legend(move |(x, y)| Circle::new((x + 10, y), 4, col.filled()));
        }
        crate::plot::draw_legend(&mut chart).map_err(|e| draw(&e))?;
        root.present().map_err(|e| draw(&e))?;
    }
    let img = image::RgbImage::from_raw(w, h, buf).expect("w·h·3 buffer");
    crate::plot::write_png(path, &img)
}

impl ChainTable {
    /// The table as Markdown.
    pub fn to_markdown(&self) -> String {
        let mut s = String::from(
            "| step | jump ratio | velocity KS | rms speed | q10 | q50 | q90 | q99 | roughness sd |\n|---|---|---|---|---|---|---|---|---|\n",
        );
        for r in &self.rows {
            s.push_str(&format!(
                "| {} | {:.2} | {:.3} | {:.2} | {} | {:.3} |\n",
                r.step,
                r.jump_ratio,
                r.velocity_ks,
                r.velocity_rms_ratio,
                r.speed_quantile_ratios
                    .iter()
                    .map(|v| format!("{v:.2}"))
                    .collect::<Vec<_>>()
                    .join(" | "),
                r.window_acceleration_sd
            ));
        }
        s.push_str(&format!(
            "\nThe residual, `hmm_gaussians` and `conditional` rows pool {} draws.\n",
            self.draws
        ));
        let pc = &self.pace;
        s.push_str(&format!(
            "\n| pace | pathlets per 10 s | mean ln Δτ (frames) | mean state run (pathlets) |\n|---|---|---|---|\n\
             | footage (Viterbi states) | {:.1} | {:.3} | {:.2} |\n\
             | generated | {:.1} | {:.3} | {:.2} |\n\n\
             Mean ln Δτ with the generated state occupancy and the footage's per-state means: {:.3}; \
             with the footage's occupancy and the generated per-state means: {:.3}.\n\n\
             | windows of the clip length | sd of mean ln Δτ | sd of rms acceleration (/ footage mean) | correlation of the two |\n|---|---|---|---|\n\
             | footage | {:.3} | {:.3} | {:.2} |\n\
             | generated | {:.3} | {:.3} | {:.2} |\n",
            pc.pathlets_per_10s[0],
            pc.mean_log_step[0],
            pc.mean_state_run[0],
            pc.pathlets_per_10s[1],
            pc.mean_log_step[1],
            pc.mean_state_run[1],
            pc.generated_occupancy_footage_steps,
            pc.footage_occupancy_generated_steps,
            pc.window_log_step_sd[0],
            pc.window_acceleration_sd[0],
            pc.window_pace_roughness_correlation[0],
            pc.window_log_step_sd[1],
            pc.window_acceleration_sd[1],
            pc.window_pace_roughness_correlation[1],
        ));
        let c = &self.calibration;
        s.push_str(&format!(
            "\nOne step ahead on the footage (eq. 6 and eq. 10), squared error over predictive variance: {:.3}. \
             Step between successive pathlets, rms of free generation over the footage's: {:.3} \
             (median over coordinates {:.3}).\n",
            c.one_step_variance_ratio, c.step_rms_ratio, c.step_rms_ratio_median,
        ));
        s
    }
}

#[cfg(test)]
mod tests {
    use super::{correlation, sd, window_log_steps, PaceSums, StepSums};
    use crate::pathlet::{synthetic, PathletSpace};

    #[test]
    fn windows_follow_the_points_own_durations() {
        let track = synthetic::track(60.0, 25.0, 3, 0.02, 1).track;
        let (space, _) = PathletSpace::fit(&track, 5, 0.99, None, None, None).unwrap();
        let (p, d) = (space.point_dim(), space.dims());
        let [lo, hi] = space.log_step_range;
        let (a, b) = (lo + 0.25 * (hi - lo), lo + 0.75 * (hi - lo));
        // 10 s of points at Δτ = e^a frames, then 10 s at e^b frames
        let mut pts = Vec::new();
        for (t, secs) in [(a, 10.0), (b, 10.0)] {
            let n = (secs * space.fps / t.exp()).ceil() as usize;
            for _ in 0..n {
                let mut x = vec![0.0; p];
                x[d] = t * space.time_scale;
                pts.extend(x);
            }
        }
        let w = window_log_steps(&space, &pts, 10.0);
        assert_eq!(w.len(), 2, "{w:?}");
        assert!((w[0].0 - a).abs() < 1e-9 && w[0].1 == 0, "{w:?}");
        // the second window starts where the first one's frames end
        assert!((w[1].0 - b).abs() < 0.02 * (hi - lo), "{w:?}");
        assert!((w[1].1 as f64 - 250.0).abs() <= 1.0 + a.exp(), "{w:?}");
        // clips shorter than the window give one window
        assert_eq!(window_log_steps(&space, &pts[..10 * p], 10.0).len(), 1);
        assert!((sd(&[1.0, 3.0]) - 1.0).abs() < 1e-12);
        assert!((correlation(&[1.0, 2.0, 3.0], &[2.0, 4.0, 6.5]) - 1.0).abs() < 1e-2);
        assert!((correlation(&[1.0, 2.0, 3.0], &[3.0, 2.0, 1.0]) + 1.0).abs() < 1e-12);
        assert_eq!(correlation(&[1.0, 1.0], &[0.0, 5.0]), 0.0);
    }

    #[test]
    fn step_sums_are_the_squared_steps_between_successive_pathlets() {
        let mut s = StepSums::new(2);
        // three pathlets of two coordinates: steps (1, 0) and (2, −3)
        s.add(&[0.0, 0.0, 1.0, 0.0, 3.0, -3.0]);
        // a second sequence adds its own steps, not one across the join
        s.add(&[10.0, 10.0, 10.0, 11.0]);
        assert_eq!(s.n, 3);
        assert!((s.per_coord(0) - 5.0 / 3.0).abs() < 1e-12);
        assert!((s.per_coord(1) - 10.0 / 3.0).abs() < 1e-12);
        assert!((s.total() - 5.0).abs() < 1e-12);
    }

    #[test]
    fn the_pace_decomposition_separates_occupancy_from_the_draws() {
        // two states: state 0 takes log-steps −1, state 1 takes +1
        let mut a = PaceSums::new(2);
        a.per_state = vec![(-30.0, 30), (10.0, 10)];
        let mut b = PaceSums::new(2);
        // the same per-state means, the other occupancy
        b.per_state = vec![(-10.0, 10), (30.0, 30)];
        assert!((a.mean() + 0.5).abs() < 1e-12);
        assert!((b.mean() - 0.5).abs() < 1e-12);
        // with its own means, each side's occupancy gives its own mean
        assert!((a.cross(&a) - a.mean()).abs() < 1e-12);
        // b's occupancy with a's per-state means is b's mean: the difference is occupancy
        assert!((b.cross(&a) - b.mean()).abs() < 1e-12);
        // per-state means shifted by +0.2: a's occupancy with them is a's mean + 0.2
        let mut c = PaceSums::new(2);
        c.per_state = vec![(-0.8 * 5.0, 5), (1.2 * 5.0, 5)];
        assert!((a.cross(&c) - (a.mean() + 0.2)).abs() < 1e-12);
        // states one side never visits are left out
        let mut d = PaceSums::new(2);
        d.per_state = vec![(-4.0, 4), (0.0, 0)];
        assert!((a.cross(&d) + 1.0).abs() < 1e-12);
    }
}
