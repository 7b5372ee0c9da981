//! Video-texture baseline (Schödl, Szeliski, Salesin and Essa, "Video
//! Textures", SIGGRAPH 2000): new behaviour made by playing the training
//! footage and jumping, now and then, between frames that look alike. A
//! "frame" is one row of the parameterised training track (AAM parameters and
//! scaled pose), so the output is, like `original`, real footage — but cut
//! and re-joined at places the footage itself suggests, and as long as asked.
//!
//! # Frame distances (paper, section 3.1)
//! Each column `c` is divided by its standard deviation `s_c` over the
//! training frames (floored at `10⁻⁹` times the largest), so that appearance
//! parameters and pose, in different units, count alike; then
//!
//! `D_ij = ‖(x_i − x_j) / s‖₂`,
//!
//! the paper's L2 distance between frames `i` and `j`.
//!
//! # Preserving dynamics (section 3.2)
//! Two frames that look alike may move differently. The distance is filtered
//! along the diagonals with a `2m`-tap binomial kernel:
//!
//! `D'_ij = Σ_{k=−m}^{m−1} w_k D_{i+k, j+k}`,  `w_k = C(2m−1, k+m) / 2^{2m−1}`,
//!
//! with the paper's `m = 2` (weights `1, 3, 3, 1` over 8) by default
//! ([`FILTER_HALF_WIDTH`]). `D'` exists for `i, j ∈ [m, n−m]` (frames `n`).
//!
//! # Transitions (section 3.1)
//! From frame `i` the texture goes to `j` with `P_ij ∝ exp(−D'_{i+1,j} / σ)`:
//! a jump is good when `j` resembles `i`'s own successor (the natural
//! successor `j = i+1` has `D' = 0`). `σ` is [`SIGMA_MULTIPLE`] times the
//! mean nonzero `(D'_ij)^p` over all pairs (the paper: "a small multiple of
//! the average (nonzero) `D_ij`"; measured in the units of `(D')^p` because
//! the probabilities below are taken of costs in those units).
//!
//! # Avoiding dead ends (section 3.3)
//! The footage ends: the last frame has no successor, and a texture that
//! plays into the end is stuck. The paper's anticipated future cost (its
//! eq. 4) adds to the cost of a transition the discounted cost of what
//! follows; with the Q-learning approximation of its eq. 6, the expected
//! future is replaced by the best one. In the indexing used here, the cost
//! of the transition `i → j` and the best future from `j` are
//!
//! `F(i → j) = (D'_{i+1,j})^p + α M_j`,   `M_j = min_k F(j → k)`,
//!
//! (`F(i → j)` is the paper's `D''_{i+1,j}`), with [`EXPONENT_P`] `p = 2` and
//! [`ALPHA`] `α = 0.995` (the paper discusses `p = 1` and `2` and uses `α`
//! slightly below 1). The natural transition costs `α M_{i+1}`; the last
//! frame has no transition, so `M_{n−1} = ∞`. `M` is found by value
//! iteration (sweeps from the end to the start, until no `M_j` changes by
//! more than `10⁻¹²` relative), and the transition probabilities are
//! `P''_ij ∝ exp(−F(i → j) / σ)`. Near the end of the footage the natural
//! path costs `∞`, so the texture always jumps back before it: generation
//! never reaches the end.
//!
//! # Pruning (section 3.4)
//! Only transitions that are local maxima of `P` are kept: `j` is a candidate
//! jump from `i` when `D'_{i+1,j}` is the smallest within
//! `±`[`LOCAL_RADIUS`] frames of `j` along the row, and `j` is at least
//! [`MIN_JUMP`] frames from `i+1` (nearer destinations repeat or skip a few
//! frames rather than jump; see also *Loop avoidance*); the [`MAX_JUMPS`]
//! best of them are kept. Then
//! every jump whose `P''_ij` (normalised over the row, natural successor
//! included) is below [`PRUNE_THRESHOLD`] is dropped — except a source's best
//! jump, so that every frame keeps a way out — and `M` is recomputed on what
//! is left.
//!
//! # Loop avoidance
//! A random walk on a few good jumps can fall into a short loop (A → B → A)
//! that a viewer notices. A jump never lands within [`MIN_JUMP`] frames of any
//! frame played in the last [`LOOP_WINDOW`] output frames (4 s); those jumps
//! are left out of the draw. Jumps back by fewer than `LOOP_WINDOW +
//! MIN_JUMP` frames would be excluded whenever the footage between was just
//! played, so they are not candidates at all. Near the end of the footage,
//! where the texture must jump, sources within `LOOP_WINDOW` frames of the
//! last keep [`END_ZONE_JUMPS`]` × `[`MAX_JUMPS`] jumps, unpruned, so that
//! some way out is nearly always allowed. If none is (the natural successor
//! is a dead end and every jump is excluded) the rule is waived for that one
//! step; the number of such steps is recorded in the track's metadata
//! (`loop_rule_waived`).
//!
//! # Generation and cross-fading (section 5)
//! A texture starts at a frame drawn uniformly from `[m, n−m−1]` (frames with
//! a finite future), by seed, and draws one transition per frame with
//! `P''`, at the footage's frame rate (resampled to 25 fps by PCHIP, as
//! `original` is, when the footage is at another rate). At a jump from `i` to
//! `j` the parameters are cross-faded over [`CROSSFADE`] frames, as the paper
//! cross-fades frames around a transition: output frame `k = 0…L−1` after
//! the jump is `(1 − β_k) x_{j+k} + β_k x_{i+1+k}` with `β_k = 1 − (k+1)/(L+1)`
//! — the old continuation fades out while the new one fades in (AAM
//! parameters are coordinates of a linear model, so blending them blends
//! the faces). No jump is drawn while a cross-fade runs unless the natural
//! successor is a dead end.
//!
//! # Several clips
//! A training track of several segments (clips) is played as footage with
//! cuts: `D'_{a,b}` exists only where both filter windows lie inside a
//! segment, the last frame of every segment is a dead end like the last
//! frame of the footage (no natural successor, `M = ∞`), and the
//! cross-fade's old continuation stops at its segment's last frame. A jump
//! may land in another clip (frames that look alike), but playback never
//! runs across a cut.
//!
//! Files: `video_texture.json` (envelope plus `settings`, `sigma`, `scale`,
//! `jumps`, `frames_file`, `frames_sha256`, `frames`) and
//! `video_texture.track`, the training frames. The future costs `M` are
//! recomputed when the model is loaded (deterministic, from the stored jumps).

use super::{BehaviourModel, Fit, ModelName, Progress, TrainOptions, TrainingInfo, TrainingSet};
use crate::error::{Error, Result};
use crate::pathlet::OUTPUT_FPS;
use crate::track::Track;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Half-width `m` of the dynamics filter (`2m` taps; the paper: 2).
pub(crate) const FILTER_HALF_WIDTH: usize = 2;
/// `σ` as a multiple of the mean nonzero `(D'_ij)^p`.
pub(crate) const SIGMA_MULTIPLE: f64 = 0.05;
/// Exponent `p` of the transition cost `(D')^p` (the paper: 1 or 2).
pub(crate) const EXPONENT_P: f64 = 2.0;
/// Discount `α` of the anticipated future cost (the paper: slightly below 1).
pub const ALPHA: f64 = 0.995;
/// Jumps with a normalised `P''_ij` below this are pruned (section 3.4).
pub(crate) const PRUNE_THRESHOLD: f64 = 1e-3;
/// Most candidate jumps kept per source frame.
pub(crate) const MAX_JUMPS: usize = 8;
/// Radius (frames) of the local-maximum test along a row of `P`.
pub(crate) const LOCAL_RADIUS: usize = 6;
/// Nearest distance (frames) between a jump's destination and the natural
/// successor, and between it and any recently played frame.
pub(crate) const MIN_JUMP: usize = 12;
/// Output frames whose source frames a jump must keep away from (4 s).
pub(crate) const LOOP_WINDOW: usize = 100;
/// Cross-fade length `L` at a jump, frames.
pub(crate) const CROSSFADE: usize = 5;
/// Sources in the last [`LOOP_WINDOW`] frames before the end of the
/// footage, where the natural path runs out, keep this many times
/// [`MAX_JUMPS`] jumps, unpruned (see *Loop avoidance*).
pub(crate) const END_ZONE_JUMPS: usize = 4;
/// Work units of one fit (one per tenth of the distance rows).
pub(crate) const WORK_UNITS: u64 = 10;
/// Name of the side file holding the training frames.
pub(crate) const FRAMES_FILE: &str = "video_texture.track";

/// Rows of `D'` computed together (sharing their rows of `D`).
const ROW_BLOCK: usize = 32;
/// Value-iteration tolerance (relative) and sweep cap of the future costs.
const FUTURE_TOL: f64 = 1e-12;
const FUTURE_MAX_SWEEPS: usize = 100_000;

/// The settings a video texture was built with (stored in its file).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// Half-width `m` of the dynamics filter.
    pub filter_half_width: usize,
    /// `σ` over the mean nonzero `(D')^p`.
    pub sigma_multiple: f64,
    /// Exponent `p`.
    pub p: f64,
    /// Discount `α`.
    pub alpha: f64,
    /// Pruning threshold on the normalised `P''`.
    pub prune_threshold: f64,
    /// Most jumps per source frame.
    pub max_jumps: usize,
    /// Local-maximum radius, frames.
    pub local_radius: usize,
    /// Minimum jump distance, frames.
    pub min_jump: usize,
    /// Loop-avoidance window, output frames.
    pub loop_window: usize,
    /// Cross-fade length, frames.
    pub crossfade: usize,
}

impl Default for Settings {
    /// The `pub const` defaults of this module.
    fn default() -> Settings {
        Settings {
            filter_half_width: FILTER_HALF_WIDTH,
            sigma_multiple: SIGMA_MULTIPLE,
            p: EXPONENT_P,
            alpha: ALPHA,
            prune_threshold: PRUNE_THRESHOLD,
            max_jumps: MAX_JUMPS,
            local_radius: LOCAL_RADIUS,
            min_jump: MIN_JUMP,
            loop_window: LOOP_WINDOW,
            crossfade: CROSSFADE,
        }
    }
}

impl Settings {
    fn validate(&self) -> std::result::Result<(), String> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if self.filter_half_width == 0 || self.filter_half_width > 16 {
            return Err("filter_half_width must be in 1..=16".into());
        }
        if !pos(self.sigma_multiple) || !pos(self.p) {
            return Err("sigma_multiple and p must be positive numbers".into());
        }
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err("alpha must be in (0, 1)".into());
        }
        if !(self.prune_threshold.is_finite() && (0.0..1.0).contains(&self.prune_threshold)) {
            return Err("prune_threshold must be in [0, 1)".into());
        }
        if self.max_jumps == 0 || self.min_jump == 0 {
            return Err("max_jumps and min_jump must be at least 1".into());
        }
        Ok(())
    }

    /// The binomial weights `w_k`, `k = −m…m−1`.
    pub fn weights(&self) -> Vec<f64> {
        let taps = 2 * self.filter_half_width;
        let mut w = vec![1.0];
        for _ in 1..taps {
            let mut next = vec![1.0; w.len() + 1];
            for k in 1..w.len() {
                next[k] = w[k - 1] + w[k];
            }
            w = next;
        }
        let total: f64 = w.iter().sum();
        w.iter().map(|v| v / total).collect()
    }

    /// Fewest training frames a texture needs.
    pub(crate) fn min_frames(&self) -> usize {
        2 * self.filter_half_width + 4 * self.min_jump + 2
    }
}

/// One candidate jump from a source frame `i`: destination `j` and its cost
/// `(D'_{i+1,j})^p`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub(crate) struct Jump {
    /// Destination frame `j`.
    pub to: usize,
    /// `(D'_{i+1,j})^p`.
    pub cost: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Body {
    settings: Settings,
    sigma: f64,
    scale: Vec<f64>,
    /// Per source frame, `[to, cost]` pairs.
    jumps: Vec<Vec<(usize, f64)>>,
    frames_file: String,
    frames_sha256: String,
    frames: usize,
}

/// A video texture of the training frames (see the module docs).
#[derive(Debug, Clone)]
pub struct VideoTexture {
    training: TrainingInfo,
    train: Track,
    settings: Settings,
    sigma: f64,
    scale: Vec<f64>,
    jumps: Vec<Vec<Jump>>,
    /// `M_j`, the best future cost from frame `j` (`∞`: a dead end).
    future: Vec<f64>,
    /// Whether frame `j` is the last of its segment (no natural successor).
    last: Vec<bool>,
}

/// For each frame of `t`, whether it is the last of its segment: the
/// footage does not go on from it (the end, or a cut).
fn last_frames(t: &Track) -> Vec<bool> {
    let mut last = vec![false; t.frames()];
    for r in t.segment_ranges() {
        if !r.is_empty() {
            last[r.end - 1] = true;
        }
    }
    last
}

/// For each frame of `t`, whether the dynamics filter of half-width `m`
/// around it (frames `j − m … j + m − 1`, and `j − 1`) lies inside its
/// segment: `D'` rows and columns exist only there (see *Several clips*).
fn filter_inside(t: &Track, m: usize) -> Vec<bool> {
    let mut ok = vec![false; t.frames()];
    for r in t.segment_ranges() {
        for (j, o) in ok.iter_mut().enumerate().take(r.end).skip(r.start) {
            *o = j >= r.start + m.max(1) && j + m <= r.end;
        }
    }
    ok
}

/// What one generation played: the source frame of every output frame (at
/// the footage's rate, before cross-fading and resampling) and its jumps.
#[derive(Debug, Clone, PartialEq)]
pub struct Playback {
    /// Source frame of output frame `t`.
    pub source: Vec<usize>,
    /// `(t, from, to)`: output frame `t` is the destination `to` of a jump
    /// from source frame `from` (output frame `t − 1`).
    pub jumps: Vec<(usize, usize, usize)>,
    /// Steps at which the loop rule had to be waived.
    pub loop_rule_waived: usize,
}

impl Fit for VideoTexture {
    const NAME: ModelName = ModelName::VideoTexture;
    fn load(path: &Path) -> Result<VideoTexture> {
        VideoTexture::load(path)
    }
    /// [`WORK_UNITS`] units, no shared parts.
    fn work(_opts: &TrainOptions) -> super::Work {
        super::Work {
            own: WORK_UNITS,
            shared: &[],
        }
    }
    /// Builds the texture from the training frames with the default
    /// [`Settings`] ([`WORK_UNITS`] units of progress).
    fn fit(data: &TrainingSet, _opts: &TrainOptions, progress: Progress) -> Result<VideoTexture> {
        VideoTexture::build(
            data.train.clone(),
            data.info.clone(),
            Settings::default(),
            progress,
        )
    }
}

/// Per-column standard deviations, floored at `10⁻⁹` of the largest (and 1
/// when every column is constant).
fn column_scale(t: &Track) -> Vec<f64> {
    let (n, d) = (t.frames(), t.dims());
    let mut sd = vec![0.0; d];
    for (c, s) in sd.iter_mut().enumerate() {
        let mu = (0..n).map(|i| t.data[i * d + c]).sum::<f64>() / n as f64;
        *s = ((0..n)
            .map(|i| (t.data[i * d + c] - mu).powi(2))
            .sum::<f64>()
            / n as f64)
            .sqrt();
    }
    let mx = sd.iter().copied().fold(0.0, f64::max);
    let floor = if mx > 0.0 { 1e-9 * mx } else { 1.0 };
    sd.iter().map(|s| s.max(floor)).collect()
}

/// The best jumps of one row of `D'` (source `i = a − 1`): local minima along
/// the row at least `min_jump` from `a` and not a short jump back, the `keep`
/// smallest, as costs `(D')^p`, sorted by destination.
fn row_candidates(row: &[f64], a: usize, lo: usize, s: &Settings, keep: usize) -> Vec<Jump> {
    let r = s.local_radius;
    let mut c: Vec<Jump> = Vec::new();
    for (idx, &v) in row.iter().enumerate() {
        let b = lo + idx;
        // no destination there (its window crosses a cut)
        if !v.is_finite() {
            continue;
        }
        // near the natural successor: a repeat or skip, not a jump; a short
        // jump back: a loop the loop rule forbids whenever the frames in
        // between were just played
        if b.abs_diff(a) < s.min_jump || (b < a && a - b < s.loop_window + s.min_jump) {
            continue;
        }
        let from = idx.saturating_sub(r);
        let to = (idx + r + 1).min(row.len());
        // the smallest in its neighbourhood (ties: the first)
        let is_min = row[from..to]
            .iter()
            .enumerate()
            .all(|(k, &u)| u > v || (u == v && from + k >= idx));
        if is_min {
            c.push(Jump {
                to: b,
                cost: v.powf(s.p),
            });
        }
    }
    c.sort_by(|x, y| x.cost.total_cmp(&y.cost).then(x.to.cmp(&y.to)));
    c.truncate(keep);
    c.sort_by_key(|j| j.to);
    c
}

/// `M_j = min(α M_{j+1}, min_k cost_jk + α M_k)` by value iteration from
/// `M = 0` (the values rise monotonically to the fixed point; a frame from
/// which every path runs into the last frame, which has no transition, stays
/// `∞`).
fn future_costs(jumps: &[Vec<Jump>], last: &[bool], alpha: f64) -> Vec<f64> {
    let n = jumps.len();
    let mut m = vec![0.0f64; n];
    for _ in 0..FUTURE_MAX_SWEEPS {
        let mut change = 0.0f64;
        // backwards, so the natural chain j → j+1 propagates in one sweep
        for j in (0..n).rev() {
            let mut best = if j + 1 < n && !last[j] {
                alpha * m[j + 1]
            } else {
                f64::INFINITY
            };
            for jp in &jumps[j] {
                best = best.min(jp.cost + alpha * m[jp.to]);
            }
            if best != m[j] {
                let rel = if best.is_finite() {
                    (best - m[j]).abs() / best.abs().max(1e-300)
                } else {
                    f64::INFINITY
                };
                change = change.max(rel);
                m[j] = best;
            }
        }
        if change <= FUTURE_TOL {
            break;
        }
    }
    m
}

impl VideoTexture {
    /// Builds the texture of `train` with `settings`; reports
    /// [`WORK_UNITS`] units to `progress`.
    pub fn build(
        train: Track,
        training: TrainingInfo,
        settings: Settings,
        progress: Progress,
    ) -> Result<VideoTexture> {
        settings.validate().map_err(Error::invalid)?;
        let (n, d) = (train.frames(), train.dims());
        if n < settings.min_frames() {
            return Err(Error::invalid(format!(
                "video_texture: the training part has {n} frames, fewer than the {} a texture needs",
                settings.min_frames()
            )));
        }
        if train.data.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "video_texture: the training track holds a non-finite value",
            ));
        }
        let scale = column_scale(&train);
        let last = last_frames(&train);
        let inside = filter_inside(&train, settings.filter_half_width);
        let z: Vec<f64> = train
            .data
            .iter()
            .enumerate()
            .map(|(k, v)| v / scale[k % d])
            .collect();
        let m = settings.filter_half_width;
        let w = settings.weights();
        // D'_{a,b} exists for a, b in [m, n − m]
        let (lo, hi) = (m, n - m);
        let dist = |x: &[f64], y: &[f64]| -> f64 {
            x.iter()
                .zip(y)
                .map(|(p, q)| (p - q) * (p - q))
                .sum::<f64>()
                .sqrt()
        };
        let pow = |v: f64| {
            if settings.p == 2.0 {
                v * v
            } else {
                v.powf(settings.p)
            }
        };
        // the end zone of each frame's segment: the end of the footage, or a cut
        let seg_hi: Vec<usize> = {
            let mut v = vec![hi; n];
            for r in train.segment_ranges() {
                for x in &mut v[r.clone()] {
                    *x = r.end.saturating_sub(m).min(hi);
                }
            }
            v
        };
        let end_zone_of = |a: usize| seg_hi[a].saturating_sub(settings.loop_window);
        // A block of rows of D': the rows of D it needs (a − m … a + m − 1,
        // all columns) once, then D'_{a,b} = Σ_k w_k D_{a+k,b+k}, b in [lo, hi].
        let block = |blk: &[usize]| -> Vec<(Vec<Jump>, f64, u64)> {
            let (a0, a1) = (blk[0], blk[blk.len() - 1]);
            let base = a0 - m;
            let nr = a1 + m - base;
            let mut dr = vec![0.0; nr * n];
            for (r, out) in dr.chunks_mut(n).enumerate() {
                let x = &z[(base + r) * d..(base + r + 1) * d];
                for (b, o) in out.iter_mut().enumerate() {
                    *o = dist(x, &z[b * d..(b + 1) * d]);
                }
            }
            blk.iter()
                .map(|&a| {
                    if !inside[a] {
                        return (Vec::new(), 0.0, 0);
                    }
                    let mut row = vec![0.0; hi - lo + 1];
                    for (k, wk) in w.iter().enumerate() {
                        let dk = &dr[(a + k - m - base) * n..(a + k - m - base + 1) * n];
                        for (idx, r) in row.iter_mut().enumerate() {
                            *r += wk * dk[lo + idx + k - m];
                        }
                    }
                    // no destination whose window crosses a cut
                    for (idx, r) in row.iter_mut().enumerate() {
                        if !inside[lo + idx] {
                            *r = f64::INFINITY;
                        }
                    }
                    let (mut s, mut c) = (0.0, 0u64);
                    for &v in &row {
                        if v > 0.0 && v.is_finite() {
                            s += pow(v);
                            c += 1;
                        }
                    }
                    let keep = if a > end_zone_of(a) {
                        END_ZONE_JUMPS * settings.max_jumps
                    } else {
                        settings.max_jumps
                    };
                    (row_candidates(&row, a, lo, &settings, keep), s, c)
                })
                .collect()
        };
        let rows: Vec<usize> = (lo..=hi).collect();
        let chunk = rows.len().div_ceil(WORK_UNITS as usize).max(1);
        let mut cands: Vec<Vec<Jump>> = Vec::with_capacity(rows.len());
        let (mut sum, mut count) = (0.0f64, 0u64);
        let mut reported = 0u64;
        for part in rows.chunks(chunk) {
            let out: Vec<(Vec<Jump>, f64, u64)> = part
                .par_chunks(ROW_BLOCK)
                .map(block)
                .collect::<Vec<_>>()
                .into_iter()
                .flatten()
                .collect();
            for (j, s, c) in out {
                cands.push(j);
                sum += s;
                count += c;
            }
            progress(1);
            reported += 1;
        }
        if reported < WORK_UNITS {
            progress(WORK_UNITS - reported);
        }
        if count == 0 {
            return Err(Error::invalid(
                "video_texture: every frame of the training part is the same",
            ));
        }
        let sigma = settings.sigma_multiple * sum / count as f64;
        // source i = a − 1 holds the jumps of row a
        let mut jumps = vec![Vec::new(); n];
        for (k, c) in cands.into_iter().enumerate() {
            jumps[lo + k - 1] = c;
        }
        let future = future_costs(&jumps, &last, settings.alpha);
        let end_zone: Vec<usize> = (0..n).map(end_zone_of).collect();
        let jumps = prune(
            &jumps,
            &future,
            &last,
            sigma,
            settings.alpha,
            settings.prune_threshold,
            &end_zone,
        );
        let vt = VideoTexture::assemble(training, train, settings, sigma, scale, jumps)?;
        Ok(vt)
    }

    /// The model from its parts; recomputes the future costs and checks that
    /// some start frame has a way on.
    fn assemble(
        training: TrainingInfo,
        train: Track,
        settings: Settings,
        sigma: f64,
        scale: Vec<f64>,
        jumps: Vec<Vec<Jump>>,
    ) -> Result<VideoTexture> {
        let last = last_frames(&train);
        let future = future_costs(&jumps, &last, settings.alpha);
        let vt = VideoTexture {
            training,
            train,
            settings,
            sigma,
            scale,
            jumps,
            future,
            last,
        };
        if vt.starts().is_empty() {
            return Err(Error::invalid(
                "video_texture: no frame of the training part has a jump away from the end of the footage",
            ));
        }
        Ok(vt)
    }

    /// Reads `video_texture.json` and its `video_texture.track`, checking the
    /// hash and every stored jump.
    pub fn load(path: &Path) -> Result<VideoTexture> {
        let (training, body): (TrainingInfo, Body) =
            super::read_model_file(path, ModelName::VideoTexture)?;
        if body.frames_file.contains('/') || body.frames_file.contains('\\') {
            return Err(Error::parse(
                path,
                "frames_file must be a file name in the models directory",
            ));
        }
        body.settings
            .validate()
            .map_err(|e| Error::parse(path, format!("settings: {e}")))?;
        let tp = path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&body.frames_file);
        let bytes = std::fs::read(&tp).map_err(|e| Error::io(&tp, e))?;
        if crate::io::sha256_hex(&bytes) != body.frames_sha256 {
            return Err(Error::parse(
                &tp,
                format!("contents do not match the hash in {}", path.display()),
            ));
        }
        let train = Track::from_bytes(&bytes, &tp)?;
        let n = train.frames();
        if n != body.frames || train.columns != training.columns {
            return Err(Error::parse(
                &tp,
                "frames or columns differ from the model file",
            ));
        }
        if n < body.settings.min_frames() {
            return Err(Error::parse(path, format!("{n} frames are too few")));
        }
        if body.scale.len() != train.dims()
            || body.scale.iter().any(|s| !(s.is_finite() && *s > 0.0))
        {
            return Err(Error::parse(
                path,
                "scale must hold one positive number per column",
            ));
        }
        if !(body.sigma.is_finite() && body.sigma > 0.0) {
            return Err(Error::parse(path, "sigma must be a positive number"));
        }
        if body.jumps.len() != n {
            return Err(Error::parse(
                path,
                format!(
                    "jumps has {} rows, expected one per frame ({n})",
                    body.jumps.len()
                ),
            ));
        }
        let m = body.settings.filter_half_width;
        let mut jumps = Vec::with_capacity(n);
        for (i, row) in body.jumps.iter().enumerate() {
            let mut r = Vec::with_capacity(row.len());
            for &(to, cost) in row {
                if !(m..=n - m).contains(&to)
                    || i + 1 < m
                    || i + 1 > n - m
                    || to.abs_diff(i + 1) < body.settings.min_jump
                    || !(cost.is_finite() && cost >= 0.0)
                {
                    return Err(Error::parse(
                        path,
                        format!("jumps[{i}] holds an invalid jump to {to} (cost {cost})"),
                    ));
                }
                r.push(Jump { to, cost });
            }
            jumps.push(r);
        }
        VideoTexture::assemble(
            training,
            train,
            body.settings,
            body.sigma,
            body.scale,
            jumps,
        )
        .map_err(|e| Error::parse(path, e.to_string()))
    }

    /// The settings it was built with.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The training frames.
    pub fn track(&self) -> &Track {
        &self.train
    }

    /// `σ` of the transition probabilities.
    pub fn sigma(&self) -> f64 {
        self.sigma
    }

    /// `D'_{a,b}` (both in `[m, n−m]`), computed from the frames.
    pub fn filtered_distance(&self, a: usize, b: usize) -> f64 {
        let (d, m) = (self.train.dims(), self.settings.filter_half_width);
        let w = self.settings.weights();
        let frame = |i: usize| &self.train.data[i * d..(i + 1) * d];
        w.iter()
            .enumerate()
            .map(|(k, wk)| {
                let (x, y) = (frame(a + k - m), frame(b + k - m));
                wk * x
                    .iter()
                    .zip(y)
                    .zip(&self.scale)
                    .map(|((p, q), s)| ((p - q) / s).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .sum()
    }

    /// Frames a texture may start at: `[m, n−m−1]` with a finite future.
    fn starts(&self) -> Vec<usize> {
        let (n, m) = (self.train.frames(), self.settings.filter_half_width);
        let inside = filter_inside(&self.train, m);
        (m..n - m)
            .filter(|&j| self.future[j].is_finite() && inside[j] && !self.last[j])
            .collect()
    }

    /// The source frames of `frames` output frames at the footage's rate
    /// (see *Generation* and *Loop avoidance*), deterministic for `seed`.
    pub(crate) fn play(&self, frames: usize, seed: u64) -> Result<Playback> {
        let s = &self.settings;
        let n = self.train.frames();
        let starts = self.starts();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut source = Vec::with_capacity(frames);
        source.push(starts[rng.gen_range(0..starts.len())]);
        let mut jumps = Vec::new();
        let mut waived = 0;
        let mut since_jump = s.crossfade;
        let (alpha, sigma) = (s.alpha, self.sigma);
        let mut to: Vec<usize> = Vec::new();
        let mut lw: Vec<f64> = Vec::new();
        while source.len() < frames {
            let i = *source.last().expect("one frame at least");
            let recent = &source[source.len().saturating_sub(s.loop_window)..];
            let near_recent = |j: usize| recent.iter().any(|&f| f.abs_diff(j) < s.min_jump);
            let natural =
                (i + 1 < n && !self.last[i] && self.future[i + 1].is_finite()).then_some(i + 1);
            let may_jump = natural.is_none() || since_jump >= s.crossfade;
            let mut pick = |loop_rule: bool, to: &mut Vec<usize>, lw: &mut Vec<f64>| {
                to.clear();
                lw.clear();
                if let Some(k) = natural {
                    to.push(k);
                    lw.push(-alpha * self.future[k] / sigma);
                }
                if may_jump {
                    for jp in &self.jumps[i] {
                        if self.future[jp.to].is_finite() && !(loop_rule && near_recent(jp.to)) {
                            to.push(jp.to);
                            lw.push(-(jp.cost + alpha * self.future[jp.to]) / sigma);
                        }
                    }
                }
                super::draw_log(lw, &mut rng).map(|k| to[k])
            };
            let next = match pick(true, &mut to, &mut lw) {
                Some(j) => j,
                None => {
                    waived += 1;
                    pick(false, &mut to, &mut lw).ok_or_else(|| {
                        Error::invalid(format!(
                            "video_texture: frame {i} has no way on (a damaged model file?)"
                        ))
                    })?
                }
            };
            if next != i + 1 {
                jumps.push((source.len(), i, next));
                since_jump = 0;
            } else {
                since_jump += 1;
            }
            source.push(next);
        }
        Ok(Playback {
            source,
            jumps,
            loop_rule_waived: waived,
        })
    }

    /// The frames of a playback with every jump cross-faded (see
    /// *Generation and cross-fading*), row-major at the footage's rate.
    pub fn render(&self, play: &Playback) -> Vec<f64> {
        let (n, d) = (self.train.frames(), self.train.dims());
        let frame = |i: usize| &self.train.data[i * d..(i + 1) * d];
        let mut out: Vec<f64> = play
            .source
            .iter()
            .flat_map(|&i| frame(i).to_vec())
            .collect();
        let l = self.settings.crossfade;
        let ends = self.train.segment_ranges();
        for &(t, from, _) in &play.jumps {
            // the old continuation stops at the last frame of its clip
            let end = ends[self.train.segment_of(from)].end.min(n);
            for k in 0..l {
                if t + k >= play.source.len() {
                    break;
                }
                let beta = 1.0 - (k + 1) as f64 / (l + 1) as f64;
                let ghost = frame((from + 1 + k).min(end - 1));
                for (o, g) in out[(t + k) * d..(t + k + 1) * d].iter_mut().zip(ghost) {
                    *o = (1.0 - beta) * *o + beta * g;
                }
            }
        }
        out
    }
}

/// Drops the jumps whose normalised `P''_ij` is below `threshold`, keeping
/// each source's best jump and every jump from a source at or after
/// `end_zone` (see *Loop avoidance*).
fn prune(
    jumps: &[Vec<Jump>],
    future: &[f64],
    last: &[bool],
    sigma: f64,
    alpha: f64,
    threshold: f64,
    end_zone: &[usize],
) -> Vec<Vec<Jump>> {
    let n = jumps.len();
    jumps
        .iter()
        .enumerate()
        .map(|(i, row)| {
            if row.is_empty() || i + 1 > end_zone[(i + 1).min(n - 1)] {
                return row.clone();
            }
            let f = |jp: &Jump| jp.cost + alpha * future[jp.to];
            let natural = if i + 1 < n && !last[i] {
                alpha * future[i + 1]
            } else {
                f64::INFINITY
            };
            let best = row.iter().map(f).fold(natural, f64::min);
            // normaliser Σ exp(−(F − best)/σ) over the row, natural included
            let z: f64 = row
                .iter()
                .map(|jp| (-(f(jp) - best) / sigma).exp())
                .sum::<f64>()
                + if natural.is_finite() {
                    (-(natural - best) / sigma).exp()
                } else {
                    0.0
                };
            let top = row
                .iter()
                .copied()
                .min_by(|a, b| f(a).total_cmp(&f(b)).then(a.to.cmp(&b.to)))
                .expect("non-empty");
            row.iter()
                .copied()
                .filter(|jp| jp.to == top.to || (-(f(jp) - best) / sigma).exp() / z >= threshold)
                .collect()
        })
        .collect()
}

impl BehaviourModel for VideoTexture {
    fn name(&self) -> ModelName {
        ModelName::VideoTexture
    }
    fn training(&self) -> &TrainingInfo {
        &self.training
    }
    fn generate(&self, seconds: f64, seed: u64) -> Result<Track> {
        let frames = super::check_seconds(seconds)?;
        let fps = self.train.fps;
        let same_rate = (fps - OUTPUT_FPS).abs() < 1e-9;
        let need = if same_rate {
            frames
        } else {
            (seconds * fps).ceil() as usize + 1
        };
        let play = self.play(need, seed)?;
        let data = self.render(&play);
        let d = self.train.dims();
        let data = if same_rate {
            data
        } else {
            let x: Vec<f64> = (0..need).map(|i| i as f64 / fps).collect();
            let q: Vec<f64> = (0..frames).map(|k| k as f64 / OUTPUT_FPS).collect();
            crate::pathlet::spline::pchip(&x, &data, d, &q)
        };
        let mut t = Track::new(
            OUTPUT_FPS,
            self.train.columns.clone(),
            data,
            self.train.aam_id.clone(),
        );
        t.meta = serde_json::json!({
            "source": "generated",
            "model": self.name().as_str(),
            "seed": seed,
            "start_frame": play.source[0],
            "jumps": play.jumps.len(),
            "loop_rule_waived": play.loop_rule_waived,
        });
        Ok(t)
    }
    fn save(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let tp = dir.join(FRAMES_FILE);
        let bytes = self.train.to_bytes();
        crate::io::write_bytes_atomic(&tp, &bytes)?;
        let body = Body {
            settings: self.settings,
            sigma: self.sigma,
            scale: self.scale.clone(),
            jumps: self
                .jumps
                .iter()
                .map(|r| r.iter().map(|j| (j.to, j.cost)).collect())
                .collect(),
            frames_file: FRAMES_FILE.into(),
            frames_sha256: crate::io::sha256_hex(&bytes),
            frames: self.train.frames(),
        };
        let p = dir.join(self.name().file_name());
        super::write_model_file(&p, self.name(), &self.training, &body)?;
        Ok(vec![p, tp])
    }
    fn summary(&self) -> serde_json::Value {
        let n_jumps: usize = self.jumps.iter().map(Vec::len).sum();
        let sources = self.jumps.iter().filter(|r| !r.is_empty()).count();
        serde_json::json!({
            "file": self.name().file_name(),
            "frames_file": FRAMES_FILE,
            "frames": self.train.frames(),
            "seconds": self.train.seconds(),
            "settings": self.settings,
            "sigma": self.sigma,
            "jumps": n_jumps,
            "sources_with_jumps": sources,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texture(seconds: f64, seed: u64) -> VideoTexture {
        let track = crate::pathlet::synthetic::track(seconds, 25.0, 4, 0.02, seed).track;
        let data = TrainingSet::new(&track, 0.1).unwrap();
        VideoTexture::fit(&data, &TrainOptions::default(), &|_| {}).unwrap()
    }

    #[test]
    fn binomial_weights() {
        let w = Settings::default().weights();
        let want = [1.0 / 8.0, 3.0 / 8.0, 3.0 / 8.0, 1.0 / 8.0];
        assert_eq!(w.len(), 4);
        for (a, b) in w.iter().zip(want) {
            assert!((a - b).abs() < 1e-15);
        }
    }

    #[test]
    fn generates_the_right_length_and_columns_deterministically() {
        let vt = texture(60.0, 1);
        let t = vt.generate(7.0, 3).unwrap();
        assert_eq!(t.frames(), 175);
        assert_eq!(t.columns, vt.track().columns);
        assert_eq!(t.fps, OUTPUT_FPS);
        assert!(t.data.iter().all(|v| v.is_finite()));
        assert_eq!(t, vt.generate(7.0, 3).unwrap());
        assert_ne!(t.data, vt.generate(7.0, 4).unwrap().data);
    }

    #[test]
    fn jumps_land_on_similar_frames_and_never_reach_the_end() {
        let vt = texture(60.0, 2);
        let n = vt.track().frames();
        let m = vt.settings().filter_half_width;
        let mut jumps = 0;
        let mut ranks = Vec::new();
        for seed in 0..4 {
            // far longer than the footage: it must jump back before the end
            let play = vt.play(4 * n, seed).unwrap();
            assert!(play.source.iter().all(|&f| f < n - m), "seed {seed}");
            for &(_, from, to) in &play.jumps {
                // D'_{from+1,to} against the row's other destinations at
                // least `min_jump` away: in the best 20 % (a random frame is
                // at 50 %), and in the best 3 % on average. Within the loop
                // window of the end of the footage, where the texture must
                // leave, the future cost accepts worse jumps: better than a
                // random frame.
                let dj = vt.filtered_distance(from + 1, to);
                let row: Vec<f64> = (m..=n - m)
                    .filter(|&b| b.abs_diff(from + 1) >= vt.settings().min_jump)
                    .map(|b| vt.filtered_distance(from + 1, b))
                    .collect();
                let rank = row.iter().filter(|&&v| v < dj).count() as f64 / row.len() as f64;
                let near_end = from + 1 > n - m - vt.settings().loop_window;
                let bound = if near_end { 0.5 } else { 0.2 };
                assert!(rank <= bound, "jump {from}→{to}: D' {dj} ranks {rank}");
                ranks.push(rank);
            }
            jumps += play.jumps.len();
        }
        let mean = ranks.iter().sum::<f64>() / ranks.len() as f64;
        eprintln!("{jumps} jumps in {} frames, mean rank {mean}", 16 * n);
        assert!(jumps > 4, "only {jumps} jumps");
        assert!(mean <= 0.03, "mean rank {mean}");
    }

    #[test]
    fn loop_avoidance_holds() {
        let vt = texture(40.0, 3);
        let s = *vt.settings();
        for seed in 0..4 {
            let play = vt.play(3000, seed).unwrap();
            assert_eq!(play.loop_rule_waived, 0);
            for &(t, _, to) in &play.jumps {
                let recent = &play.source[t.saturating_sub(s.loop_window)..t];
                assert!(
                    recent.iter().all(|&f| f.abs_diff(to) >= s.min_jump),
                    "seed {seed}: jump at {t} to {to} lands near a recent frame"
                );
            }
        }
    }

    #[test]
    fn cross_fades_blend_old_and_new_continuations() {
        let vt = texture(40.0, 4);
        let play = vt.play(2000, 1).unwrap();
        let &(t, from, to) = play.jumps.first().expect("a jump");
        let out = vt.render(&play);
        let d = vt.track().dims();
        let l = vt.settings().crossfade as f64;
        let x = |i: usize| &vt.track().data[i * d..(i + 1) * d];
        let beta = 1.0 - 1.0 / (l + 1.0);
        for c in 0..d {
            let want = (1.0 - beta) * x(to)[c] + beta * x(from + 1)[c];
            assert!((out[t * d + c] - want).abs() < 1e-12);
        }
    }

    #[test]
    fn load_of_save_generates_the_same_track() {
        let vt = texture(40.0, 5);
        let dir = tempfile::tempdir().unwrap();
        let files = vt.save(dir.path()).unwrap();
        assert_eq!(files.len(), 2);
        let back = VideoTexture::load(&dir.path().join("video_texture.json")).unwrap();
        assert_eq!(back.generate(5.0, 9).unwrap(), vt.generate(5.0, 9).unwrap());
        assert_eq!(back.summary(), vt.summary());
        // a damaged jump is refused with the file named
        let p = dir.path().join("video_texture.json");
        let mut v: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        let row = v["jumps"]
            .as_array_mut()
            .unwrap()
            .iter_mut()
            .find(|r| !r.as_array().unwrap().is_empty())
            .unwrap();
        row[0][0] = serde_json::json!(100_000);
        std::fs::write(&p, v.to_string()).unwrap();
        let e = VideoTexture::load(&p).unwrap_err().to_string();
        assert!(
            e.contains("video_texture.json") && e.contains("invalid jump"),
            "{e}"
        );
    }

    #[test]
    fn refuses_short_or_foreign_tracks() {
        let short = crate::pathlet::synthetic::track(1.0, 25.0, 3, 0.02, 1).track;
        let data = TrainingSet::new(&short, 0.1).unwrap();
        assert!(VideoTexture::fit(&data, &TrainOptions::default(), &|_| {}).is_err());
        let vt = texture(40.0, 6);
        let other = crate::pathlet::synthetic::track(5.0, 25.0, 7, 0.02, 1).track;
        assert!(vt.check_track(&other).is_err());
        assert!(vt.generate(-1.0, 0).is_err());
    }

    #[test]
    fn reports_its_work() {
        use std::sync::atomic::{AtomicU64, Ordering};
        let track = crate::pathlet::synthetic::track(30.0, 25.0, 3, 0.02, 1).track;
        let data = TrainingSet::new(&track, 0.1).unwrap();
        let done = AtomicU64::new(0);
        VideoTexture::fit(&data, &TrainOptions::default(), &|k| {
            done.fetch_add(k, Ordering::Relaxed);
        })
        .unwrap();
        assert_eq!(done.load(Ordering::Relaxed), WORK_UNITS);
    }
}
