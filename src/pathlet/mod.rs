//! Pathlet space (section 5.1 of the paper).
//!
//! # From a track to pathlets
//! 1. A natural cubic spline `c(τ)` is fitted through the behaviour vectors of
//!    the track (knots at the frame indices `τ = 0 … N−1`).
//! 2. Its arc length `s(τ)` is measured in the raw behaviour coordinates (chord
//!    sums over [`ARC_SUBSTEPS`] sub-steps per frame interval) and the curve is
//!    resampled at `M = N − 1` points equally spaced in arc length, so that the
//!    mean time between samples equals the frame interval.
//! 3. Each point is `x_i = [c_i, a·t_i]` (eq. 2), where `t_i = ln(Δτ_i)` is the
//!    log of the time from `c_i` to `c_{i+1}`, in frames of the source track
//!    (floored at [`MIN_STEP_FRAMES`]). **"Comparable" variance** means here: `a`
//!    is chosen so that `var(a·t) = (1/D) Σ_d var(c_d)`, i.e. the time column has
//!    the variance of an average behaviour column ([`PathletSpace::time_scale`]).
//! 4. A pathlet is `l` consecutive points (eq. 3), a vector of `l·(D+1)` numbers;
//!    the track gives `l` non-overlapping pathlet sequences, one starting at each
//!    of the first `l` points (section 6.2, "to make maximum use of the training
//!    data").
//! 5. PCA over all those pathlets keeps the fewest modes retaining the requested
//!    fraction of variance (99 % by default); pathlet coordinates `λ` are the PCA
//!    parameters. Long pathlets are `Λ_{n+1} = [λ_n, λ_{n+1}]` (eq. 4).
//!
//! # Back to a track
//! PCA coordinates → `l` points each (concatenated) → times `T_{i+1} = T_i + exp(t_i)`
//! (with `t_i` clamped to the range seen in training) → behaviour vectors
//! interpolated (PCHIP, shape preserving) at the output frame rate
//! ([`OUTPUT_FPS`] = 25 by default) → a [`Track`] in the training track's
//! columns and AAM.
//!
//! The space is stored (JSON) inside every model file that uses it; see
//! `docs/models.md`.

pub mod spline;
pub mod synthetic;

use crate::error::{Error, Result};
use crate::linalg::{modes_for_fraction, Pca};
use crate::track::Track;
use nalgebra::{DMatrix, SymmetricEigen};
use rand_distr::Distribution;
use serde::{Deserialize, Serialize};

/// Version of the serialised [`PathletSpace`].
pub const SPACE_VERSION: u32 = 1;
/// Frame rate of generated tracks.
pub const OUTPUT_FPS: f64 = 25.0;
/// Floor on the time between resampled points, in source frames (a stationary
/// face would otherwise give `ln 0`).
pub const MIN_STEP_FRAMES: f64 = 1e-3;
/// Sub-steps per frame interval used to measure arc length.
pub const ARC_SUBSTEPS: usize = 4;
/// Default pathlet length `l` (the paper's choice, section 6.2).
pub const DEFAULT_LENGTH: usize = 10;
/// Default fraction of pathlet variance retained by the PCA.
pub const DEFAULT_VARIANCE: f64 = 0.99;

/// Default upper bound on the pathlet-space dimension (not in the paper).
///
/// The paper's 99 % of pathlet variance took 30 dimensions on its tracked
/// video. On the synthetic actor (93 AAM modes + pose, l = 10) 99 % takes
/// ~360 dimensions, 60 keep ~93 % (docs/models.md): the tail is tracker
/// jitter and the fine structure of texture modes. Full-covariance HMMs in
/// 2 × 360-dimensional long-pathlet space, with ~1,000 long pathlets per
/// state, could not be estimated reliably (a covariance has 260,000
/// parameters) and would take hours to train, so the PCA stops at this
/// many dimensions unless asked otherwise (`--pathlet-max-dims 0`: no cap).
pub const DEFAULT_MAX_DIMS: usize = 60;

/// A track resampled equally in arc length: `c_i` (M × D, row-major) and
/// `t_i = ln Δτ_i` (M), before scaling by `a`.
#[derive(Debug, Clone)]
pub struct Resampled {
    /// Behaviour vectors at the resampled points.
    pub c: Vec<f64>,
    /// Log time step to the next point, in source frames.
    pub t: Vec<f64>,
    /// Behaviour dimension D.
    pub dims: usize,
}

/// Resamples a track at `N − 1` points equally spaced along its cubic-spline
/// trajectory (steps 1–3 of the module docs, without the scale `a`).
pub fn resample(track: &Track) -> Result<Resampled> {
    let n = track.frames();
    let d = track.dims();
    if n < 3 {
        return Err(Error::invalid(format!(
            "track has {n} frames: pathlet space needs at least 3"
        )));
    }
    if let Some(i) = track.data.iter().position(|v| !v.is_finite()) {
        return Err(Error::invalid(format!(
            "track value at frame {}, column {} is not finite",
            i / d,
            i % d
        )));
    }
    let spline = spline::NaturalSpline::fit(&track.data, d);
    let g_n = (n - 1) * ARC_SUBSTEPS + 1;
    let mut cum = vec![0.0; g_n];
    let mut prev = track.frame(0).to_vec();
    let mut cur = vec![0.0; d];
    for g in 1..g_n {
        spline.eval_into(g as f64 / ARC_SUBSTEPS as f64, &mut cur);
        let step: f64 = cur
            .iter()
            .zip(&prev)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>()
            .sqrt();
        cum[g] = cum[g - 1] + step;
        std::mem::swap(&mut prev, &mut cur);
    }
    let total = cum[g_n - 1];
    if total <= 1e-12 {
        return Err(Error::invalid(
            "track does not move (zero arc length): nothing to model",
        ));
    }
    let m = n - 1;
    // τ at the M+1 equally spaced arc lengths s_i = i·L/M
    let mut tau = Vec::with_capacity(m + 1);
    let mut g = 0usize;
    for i in 0..=m {
        let s = total * i as f64 / m as f64;
        while g + 2 < g_n && cum[g + 1] < s {
            g += 1;
        }
        let seg = cum[g + 1] - cum[g];
        let frac = if seg > 0.0 {
            ((s - cum[g]) / seg).clamp(0.0, 1.0)
        } else {
            0.0
        };
        tau.push((g as f64 + frac) / ARC_SUBSTEPS as f64);
    }
    let mut c = vec![0.0; m * d];
    let mut t = Vec::with_capacity(m);
    for i in 0..m {
        spline.eval_into(tau[i], &mut c[i * d..(i + 1) * d]);
        t.push((tau[i + 1] - tau[i]).max(MIN_STEP_FRAMES).ln());
    }
    Ok(Resampled { c, t, dims: d })
}

/// Sequences of vectors (pathlets, long pathlets or points) sharing one
/// dimension, stored back to back: the layout of `crate::hmm::Sequences`.
#[derive(Debug, Clone, PartialEq)]
pub struct SeqSet {
    /// Row-major vectors of all sequences, one after another.
    pub data: Vec<f64>,
    /// Dimension of each vector.
    pub dim: usize,
    /// Number of vectors in each sequence.
    pub lengths: Vec<usize>,
}

impl SeqSet {
    /// Total number of vectors.
    pub fn len(&self) -> usize {
        self.lengths.iter().sum()
    }
    /// True when there are no vectors.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Vector `i` (counting across sequences).
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }
    /// Offsets (in vectors) of the start of each sequence.
    pub fn starts(&self) -> Vec<usize> {
        let mut s = Vec::with_capacity(self.lengths.len());
        let mut acc = 0;
        for &l in &self.lengths {
            s.push(acc);
            acc += l;
        }
        s
    }
    /// Long vectors `[v_{n}, v_{n+1}]` of consecutive vectors in each sequence
    /// (eq. 4); a sequence of length L gives L − 1, sequences of length 1 none.
    pub fn long(&self) -> SeqSet {
        let mut data = Vec::with_capacity(2 * self.data.len());
        let mut lengths = Vec::new();
        for (s, &l) in self.starts().iter().zip(&self.lengths) {
            if l < 2 {
                continue;
            }
            for i in *s..s + l - 1 {
                data.extend_from_slice(self.row(i));
                data.extend_from_slice(self.row(i + 1));
            }
            lengths.push(l - 1);
        }
        SeqSet {
            data,
            dim: 2 * self.dim,
            lengths,
        }
    }
}

/// Slices the raw (un-projected) pathlets of `l` points from a point sequence
/// (M × p): one sequence per offset `o = 0 … l−1` (only those with at least
/// `min_len` pathlets; all offsets when `all_offsets`, otherwise offset 0 only).
/// Returns (offset, pathlet count) pairs; pathlet `j` of offset `o` is the
/// contiguous slice `points[(o + j l)·p .. (o + (j+1) l)·p]`.
pub fn pathlet_layout(
    m: usize,
    l: usize,
    all_offsets: bool,
    min_len: usize,
) -> Vec<(usize, usize)> {
    let offs = if all_offsets { l } else { 1 };
    (0..offs)
        .filter(|&o| o < m)
        .map(|o| (o, (m - o) / l))
        .filter(|&(_, c)| c >= min_len.max(1))
        .collect()
}

/// (mean, eigenvalues descending, eigenvectors as columns, sample count).
type Eigen = (Vec<f64>, Vec<f64>, DMatrix<f64>, usize);

/// The covariance eigen-spectrum (all eigenvalues, descending) and PCA of the
/// pathlets of length `l` of a point sequence, computed in chunks so that the
/// pathlet matrix is never held in memory. Returns (mean, eigenvalues,
/// eigenvectors as columns, pathlet count).
/// The mean and sample covariance of the pathlets of length `l` (the
/// `(mean, covariance, pathlet count)` of [`pathlet_eigen`]), accumulated in chunks.
fn pathlet_covariance(
    points: &[f64],
    p: usize,
    l: usize,
    all_offsets: bool,
) -> Result<(Vec<f64>, DMatrix<f64>, usize)> {
    let m = points.len() / p;
    let layout = pathlet_layout(m, l, all_offsets, 1);
    let count: usize = layout.iter().map(|x| x.1).sum();
    if count < 2 {
        return Err(Error::invalid(format!(
            "{m} points give {count} pathlet(s) of length {l}: need at least 2 (use a longer track or shorter pathlets)"
        )));
    }
    let dim = l * p;
    let mut mean = vec![0.0; dim];
    for &(o, c) in &layout {
        for j in 0..c {
            let s = &points[(o + j * l) * p..(o + (j + 1) * l) * p];
            for (a, b) in mean.iter_mut().zip(s) {
                *a += b;
            }
        }
    }
    for v in &mut mean {
        *v /= count as f64;
    }
    let mut cov = DMatrix::<f64>::zeros(dim, dim);
    const CHUNK: usize = 1024;
    let mut buf: Vec<f64> = Vec::with_capacity(CHUNK * dim);
    let flush = |buf: &mut Vec<f64>, cov: &mut DMatrix<f64>| {
        if buf.is_empty() {
            return;
        }
        let rows = buf.len() / dim;
        let x = DMatrix::from_row_slice(rows, dim, buf);
        cov.gemm_tr(1.0, &x, &x, 1.0);
        buf.clear();
    };
    for &(o, c) in &layout {
        for j in 0..c {
            let s = &points[(o + j * l) * p..(o + (j + 1) * l) * p];
            buf.extend(s.iter().zip(&mean).map(|(a, b)| a - b));
            if buf.len() >= CHUNK * dim {
                flush(&mut buf, &mut cov);
            }
        }
    }
    flush(&mut buf, &mut cov);
    cov /= (count - 1) as f64;
    Ok((mean, cov, count))
}

fn pathlet_eigen(points: &[f64], p: usize, l: usize, all_offsets: bool) -> Result<Eigen> {
    let (mean, cov, count) = pathlet_covariance(points, p, l, all_offsets)?;
    let dim = l * p;
    let e = SymmetricEigen::new(cov);
    let mut order: Vec<usize> = (0..dim).collect();
    order.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
    let vals: Vec<f64> = order.iter().map(|&i| e.eigenvalues[i].max(0.0)).collect();
    let vecs = DMatrix::from_fn(dim, dim, |r, c| e.eigenvectors[(r, order[c])]);
    Ok((mean, vals, vecs, count))
}

/// All eigenvalues (descending) of the covariance of the pathlets of length
/// `l` of a point sequence with `p` columns (Figure 3(a)).
///
/// Only eigenvalues are computed. With fewer pathlets `n` than dimensions
/// `d = l·p`, they come from the `n × n` Gram matrix `X Xᵀ / (n − 1)` of the
/// centred pathlets `X`: `X Xᵀ` and `Xᵀ X` share their non-zero eigenvalues
/// (if `Xᵀ X v = λ v` with `λ ≠ 0` then `X Xᵀ (X v) = λ (X v)`, `X v ≠ 0`), and
/// the other `d − n` eigenvalues of the covariance are 0 (its rank is at most
/// `n − 1`), so they are appended as zeros. The cost falls from `O(d³)` to
/// `O(n² d + n³)`.
pub fn pathlet_spectrum(points: &[f64], p: usize, l: usize, all_offsets: bool) -> Result<Vec<f64>> {
    let m = points.len() / p;
    let dim = l * p;
    let layout = pathlet_layout(m, l, all_offsets, 1);
    let count: usize = layout.iter().map(|x| x.1).sum();
    let mut vals: Vec<f64> = if count >= 2 && count < dim {
        let mut x = DMatrix::<f64>::zeros(count, dim);
        let mut r = 0;
        for &(o, c) in &layout {
            for j in 0..c {
                let s = &points[(o + j * l) * p..(o + (j + 1) * l) * p];
                for (col, v) in s.iter().enumerate() {
                    x[(r, col)] = *v;
                }
                r += 1;
            }
        }
        let mean = x.row_mean();
        for mut row in x.row_iter_mut() {
            row -= &mean;
        }
        let g = (&x * x.transpose()) / (count - 1) as f64;
        let mut v: Vec<f64> = g.symmetric_eigenvalues().iter().copied().collect();
        v.resize(dim, 0.0);
        v
    } else {
        let (_, cov, _) = pathlet_covariance(points, p, l, all_offsets)?;
        cov.symmetric_eigenvalues().iter().copied().collect()
    };
    vals.sort_by(|a, b| b.total_cmp(a));
    Ok(vals.into_iter().map(|v| v.max(0.0)).collect())
}

/// Pathlet space: the resampling scale, the pathlet length and the PCA.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PathletSpace {
    /// [`SPACE_VERSION`].
    pub version: u32,
    /// Column names of the behaviour tracks this space was built from.
    pub columns: Vec<String>,
    /// AAM identifier of those tracks (may be empty).
    pub aam_id: String,
    /// Frame rate of the source track; `t` is measured in its frames.
    pub fps: f64,
    /// Pathlet length `l` (points per pathlet).
    pub length: usize,
    /// The constant `a` of eq. 2: `var(a·t) = mean_d var(c_d)` on the training track.
    pub time_scale: f64,
    /// Smallest and largest `t = ln Δτ` seen in training (generation clamps to this range).
    pub log_step_range: [f64; 2],
    /// Variance fraction requested for the PCA.
    pub variance_fraction: f64,
    /// Number of pathlets the PCA was fitted on.
    pub n_pathlets: usize,
    /// PCA of raw pathlets (`l·(D+1)` → `dim()`).
    pub pca: Pca,
    /// Standard deviation of what the PCA discards, per raw pathlet
    /// coordinate: `√(Σ_{k>K} λ_k v_{jk}²)` over the dropped modes `k`.
    /// Generation from pathlet space adds it back as independent Gaussian
    /// noise on the behaviour columns (the probabilistic reading of PCA,
    /// Tipping & Bishop 1999; see [`PathletSpace::add_residual`]). Empty in
    /// files written before it existed: no noise is added then.
    #[serde(default)]
    pub residual_sd: Vec<f64>,
}

impl PathletSpace {
    /// Builds pathlet space from a training track: resampling, `a`, and the
    /// PCA over the pathlets of all `l` offsets. Returns the space and the
    /// training points `x_i` (M × (D+1), row-major). The PCA keeps the fewest
    /// modes that retain `variance_fraction` of the pathlet variance, but at
    /// most `max_dims` when given (see [`DEFAULT_MAX_DIMS`]).
    pub fn fit(
        track: &Track,
        length: usize,
        variance_fraction: f64,
        max_dims: Option<usize>,
    ) -> Result<(PathletSpace, Vec<f64>)> {
        if length == 0 {
            return Err(Error::invalid("pathlet length must be at least 1"));
        }
        if !(variance_fraction > 0.0 && variance_fraction <= 1.0) {
            return Err(Error::invalid(format!(
                "variance fraction must be in (0, 1], got {variance_fraction}"
            )));
        }
        let (points, a, [tmin, tmax]) = scaled_points(track)?;
        let d = track.dims();
        let m = points.len() / (d + 1);
        if m < 3 * length {
            return Err(Error::invalid(format!(
                "track of {} frames is too short for pathlets of length {length}: need at least {} frames",
                track.frames(),
                3 * length + 1
            )));
        }
        let p = d + 1;
        let (mean, vals, vecs, count) = pathlet_eigen(&points, p, length, true)?;
        let total: f64 = vals.iter().sum();
        let k = modes_for_fraction(&vals, total, variance_fraction)
            .min(max_dims.unwrap_or(usize::MAX))
            .clamp(1, vals.len());
        let residual_sd: Vec<f64> = (0..vecs.nrows())
            .map(|j| {
                (k..vals.len())
                    .map(|c| vals[c] * vecs[(j, c)] * vecs[(j, c)])
                    .sum::<f64>()
                    .max(0.0)
                    .sqrt()
            })
            .collect();
        let pca = Pca {
            mean,
            components: (0..k)
                .map(|j| vecs.column(j).iter().copied().collect())
                .collect(),
            variances: vals[..k].to_vec(),
            total_variance: total,
        };
        Ok((
            PathletSpace {
                version: SPACE_VERSION,
                columns: track.columns.clone(),
                aam_id: track.aam_id.clone(),
                fps: track.fps,
                length,
                time_scale: a,
                log_step_range: [tmin, tmax],
                variance_fraction,
                n_pathlets: count,
                pca,
                residual_sd,
            },
            points,
        ))
    }

    /// Behaviour dimension D.
    pub fn dims(&self) -> usize {
        self.columns.len()
    }
    /// Dimension of a point `x = [c, a·t]` (D + 1).
    pub fn point_dim(&self) -> usize {
        self.columns.len() + 1
    }
    /// Dimension of pathlet space (retained PCA modes).
    pub fn dim(&self) -> usize {
        self.pca.n_modes()
    }

    /// Checks the internal consistency of a deserialised space.
    pub fn validate(&self) -> Result<()> {
        let bad = |m: String| Err(Error::invalid(format!("pathlet space: {m}")));
        if self.version != SPACE_VERSION {
            return bad(format!(
                "version {} is not supported (expected {SPACE_VERSION})",
                self.version
            ));
        }
        if self.columns.is_empty() || self.length == 0 || self.pca.n_modes() == 0 {
            return bad("empty columns, pathlet length or PCA".into());
        }
        let raw = self.length * self.point_dim();
        if self.pca.mean.len() != raw || self.pca.components.iter().any(|c| c.len() != raw) {
            return bad(format!(
                "PCA dimension does not match {} points × {} values",
                self.length,
                self.point_dim()
            ));
        }
        if !(self.time_scale.is_finite() && self.time_scale > 0.0 && self.fps > 0.0) {
            return bad("time scale and fps must be positive".into());
        }
        if !self.residual_sd.is_empty()
            && (self.residual_sd.len() != raw
                || self.residual_sd.iter().any(|s| !s.is_finite() || *s < 0.0))
        {
            return bad(format!(
                "residual_sd must hold {raw} finite non-negative numbers"
            ));
        }
        let [lo, hi] = self.log_step_range;
        if lo.is_nan() || hi.is_nan() || lo > hi {
            return bad("log step range is empty".into());
        }
        Ok(())
    }

    /// Refuses a track from another parameter space: a different number of
    /// columns, or a different (non-empty) AAM.
    pub fn check_track(&self, track: &Track) -> Result<()> {
        if track.dims() != self.dims() {
            return Err(Error::invalid(format!(
                "track has {} dimensions but the model was built on a track with {} ({}…): use a track parameterised by the same AAM",
                track.dims(),
                self.dims(),
                self.columns.iter().take(3).cloned().collect::<Vec<_>>().join(",")
            )));
        }
        if !self.aam_id.is_empty() && !track.aam_id.is_empty() && self.aam_id != track.aam_id {
            return Err(Error::invalid(format!(
                "track was parameterised by AAM {} but the model by AAM {}",
                &track.aam_id[..track.aam_id.len().min(12)],
                &self.aam_id[..self.aam_id.len().min(12)]
            )));
        }
        Ok(())
    }

    /// The points `x_i = [c_i, a·t_i]` of a track (M × (D+1)), with this space's `a`.
    pub fn points(&self, track: &Track) -> Result<Vec<f64>> {
        self.check_track(track)?;
        let r = resample(track)?;
        Ok(join_points(&r.c, &r.t, r.dims, self.time_scale))
    }

    /// PCA coordinates of the pathlets of a point sequence: one sequence per
    /// offset (all `l` offsets when `all_offsets`, else offset 0), each with at
    /// least `min_len` pathlets.
    pub fn pathlets(&self, points: &[f64], all_offsets: bool, min_len: usize) -> SeqSet {
        let p = self.point_dim();
        let l = self.length;
        let layout = pathlet_layout(points.len() / p, l, all_offsets, min_len);
        let k = self.dim();
        let raw = l * p;
        let basis = self.pca.basis(); // raw × k
        let mut data = Vec::with_capacity(layout.iter().map(|x| x.1).sum::<usize>() * k);
        let mut lengths = Vec::new();
        for &(o, c) in &layout {
            const CHUNK: usize = 2048;
            let mut j0 = 0;
            while j0 < c {
                let rows = (c - j0).min(CHUNK);
                let x = DMatrix::from_fn(rows, raw, |r, col| {
                    points[(o + (j0 + r) * l) * p + col] - self.pca.mean[col]
                });
                let y = x * &basis;
                for r in 0..rows {
                    data.extend(y.row(r).iter());
                }
                j0 += rows;
            }
            lengths.push(c);
        }
        SeqSet {
            data,
            dim: k,
            lengths,
        }
    }

    /// Points (l × (D+1), appended to `out`) of the pathlet with coordinates `lambda`.
    pub fn decode_into(&self, lambda: &[f64], out: &mut Vec<f64>) {
        let s = out.len();
        out.resize(s + self.pca.dim(), 0.0);
        self.pca.reconstruct_into(lambda, &mut out[s..]);
    }

    /// Points of a whole sequence of pathlets (each `dim()` long), concatenated.
    pub fn decode_sequence(&self, lambdas: &[f64]) -> Vec<f64> {
        let mut out = Vec::with_capacity(lambdas.len() / self.dim() * self.pca.dim());
        for l in lambdas.chunks(self.dim()) {
            self.decode_into(l, &mut out);
        }
        out
    }

    /// Adds the PCA residual back to freshly decoded pathlets: `points` holds
    /// whole pathlets (a multiple of `l` points, the first at a pathlet
    /// boundary); every behaviour value gets independent noise
    /// `N(0, residual_sd_j²)` for its raw pathlet coordinate `j`. The time
    /// column is left alone, so timing stays a function of the pathlets.
    ///
    /// Why: the PCA keeps the smooth, correlated part of the motion; what it
    /// drops is mostly frame-to-frame variation (tracker jitter, fine texture
    /// detail). Decoding without it makes every pathlet model visibly
    /// smoother than the data it was trained on (the pilot's velocity
    /// measures showed generated motion at a quarter of the data's speed).
    pub fn add_residual<R: rand::Rng>(&self, points: &mut [f64], rng: &mut R) {
        let p = self.point_dim();
        let raw = self.length * p;
        if self.residual_sd.len() != raw {
            return;
        }
        let d = self.dims();
        for pathlet in points.chunks_mut(raw) {
            for (j, (v, sd)) in pathlet.iter_mut().zip(&self.residual_sd).enumerate() {
                if j % p != d && *sd > 0.0 {
                    let z: f64 = rand_distr::StandardNormal.sample(rng);
                    *v += sd * z;
                }
            }
        }
    }

    /// Fraction of the pathlet variance that [`Self::residual_sd`] carries.
    pub fn residual_fraction(&self) -> f64 {
        let r: f64 = self.residual_sd.iter().map(|s| s * s).sum();
        if self.pca.total_variance > 0.0 {
            r / self.pca.total_variance
        } else {
            0.0
        }
    }

    /// Converts points back to a behaviour track at `out_fps`: times from
    /// `t = x_D / a` (clamped to [`Self::log_step_range`]), then PCHIP
    /// interpolation of `c` at the output frame times. At most `max_frames`
    /// frames are kept; the track is as long as the points last.
    pub fn points_to_track(
        &self,
        points: &[f64],
        out_fps: f64,
        max_frames: Option<usize>,
    ) -> Result<Track> {
        let p = self.point_dim();
        let d = self.dims();
        let m = points.len() / p;
        if m == 0 {
            return Err(Error::invalid("no points to convert to a track"));
        }
        let mut times = Vec::with_capacity(m); // seconds
        let mut c = Vec::with_capacity(m * d);
        let mut tsec = 0.0;
        for i in 0..m {
            let x = &points[i * p..(i + 1) * p];
            if x.iter().any(|v| !v.is_finite()) {
                return Err(Error::invalid(format!("point {i} is not finite")));
            }
            times.push(tsec);
            c.extend_from_slice(&x[..d]);
            let lt = (x[d] / self.time_scale).clamp(self.log_step_range[0], self.log_step_range[1]);
            tsec += lt.exp() / self.fps;
        }
        let last = times[m - 1];
        let mut frames = (last * out_fps).floor() as usize + 1;
        if let Some(mx) = max_frames {
            frames = frames.min(mx);
        }
        let q: Vec<f64> = (0..frames).map(|k| k as f64 / out_fps).collect();
        let data = if m == 1 {
            c[..d].repeat(frames)
        } else {
            spline::pchip(&times, &c, d, &q)
        };
        Ok(Track::new(
            out_fps,
            self.columns.clone(),
            data,
            self.aam_id.clone(),
        ))
    }

    /// Total duration in seconds of a point sequence.
    pub fn points_seconds(&self, points: &[f64]) -> f64 {
        let p = self.point_dim();
        let d = self.dims();
        points
            .chunks(p)
            .map(|x| {
                (x[d] / self.time_scale)
                    .clamp(self.log_step_range[0], self.log_step_range[1])
                    .exp()
                    / self.fps
            })
            .sum()
    }

    /// A track passed through pathlet space and back: points → offset-0
    /// pathlets → PCA coordinates → points → track at the track's frame rate.
    pub fn round_trip(&self, track: &Track) -> Result<Track> {
        let pts = self.points(track)?;
        let seqs = self.pathlets(&pts, false, 1);
        let back = self.decode_sequence(&seqs.data);
        self.points_to_track(&back, track.fps, Some(track.frames()))
    }
}

/// Resamples a track and scales its time column (steps 1–3 of the module
/// docs): returns the points `x_i = [c_i, a·t_i]` (M × (D+1)), the scale `a`
/// with `var(a·t) = mean_d var(c_d)`, and the range of `t`.
pub fn scaled_points(track: &Track) -> Result<(Vec<f64>, f64, [f64; 2])> {
    let r = resample(track)?;
    let d = r.dims;
    let m = r.t.len();
    let mean_t = r.t.iter().sum::<f64>() / m as f64;
    let var_t = r.t.iter().map(|t| (t - mean_t).powi(2)).sum::<f64>() / m as f64;
    let mut var_c = 0.0;
    for j in 0..d {
        let mu = (0..m).map(|i| r.c[i * d + j]).sum::<f64>() / m as f64;
        var_c += (0..m).map(|i| (r.c[i * d + j] - mu).powi(2)).sum::<f64>() / m as f64;
    }
    var_c /= d as f64;
    let a = if var_t > 1e-12 && var_c > 0.0 {
        (var_c / var_t).sqrt()
    } else {
        1.0
    };
    let tmin = r.t.iter().copied().fold(f64::INFINITY, f64::min);
    let tmax = r.t.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Ok((join_points(&r.c, &r.t, d, a), a, [tmin, tmax]))
}

/// `x_i = [c_i, a t_i]` rows.
fn join_points(c: &[f64], t: &[f64], d: usize, a: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(t.len() * (d + 1));
    for (i, &ti) in t.iter().enumerate() {
        out.extend_from_slice(&c[i * d..(i + 1) * d]);
        out.push(a * ti);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gram_spectrum_equals_the_full_decomposition() {
        // Fewer pathlets than dimensions (the Gram path) and more (the
        // covariance path): the spectrum and the dimension counts for each
        // variance fraction equal those of the full eigen-decomposition.
        let p = 5;
        let pts: Vec<f64> = (0..400 * p)
            .map(|i| ((i * 7919) % 1013) as f64 / 1013.0 + (i / p) as f64 * 0.01)
            .collect();
        for (m, l, offsets) in [(60, 10, false), (60, 10, true), (400, 4, false)] {
            let x = &pts[..m * p];
            let fast = pathlet_spectrum(x, p, l, offsets).unwrap();
            let full = pathlet_eigen(x, p, l, offsets).unwrap().1;
            assert_eq!(fast.len(), full.len());
            let scale = full[0];
            for (a, b) in fast.iter().zip(&full) {
                assert!((a - b).abs() <= 1e-9 * scale, "{a} vs {b}");
            }
            let total_f: f64 = fast.iter().sum();
            let total_e: f64 = full.iter().sum();
            for frac in [0.5, 0.8, 0.9, 0.95, 0.99] {
                assert_eq!(
                    crate::linalg::modes_for_fraction(&fast, total_f, frac),
                    crate::linalg::modes_for_fraction(&full, total_e, frac),
                    "m {m} l {l} fraction {frac}"
                );
            }
        }
    }

    fn demo(seconds: f64, seed: u64) -> Track {
        synthetic::track(seconds, 25.0, 6, 0.01, seed).track
    }

    #[test]
    fn residual_carries_the_discarded_variance_and_spares_time() {
        use rand::SeedableRng;
        let t = demo(120.0, 4);
        let (s, _) = PathletSpace::fit(&t, 5, 0.99, Some(6)).unwrap();
        assert_eq!(s.dim(), 6);
        let dropped = 1.0 - s.pca.variance_retained();
        assert!(dropped > 0.005, "the cap should drop variance: {dropped}");
        assert!(
            (s.residual_fraction() - dropped).abs() < 1e-9 * (1.0 + dropped),
            "residual {} vs dropped {dropped}",
            s.residual_fraction()
        );
        // Monte Carlo: the added noise has the stored sd, the time column none.
        let raw = s.length * s.point_dim();
        let n = 4000;
        let mut pts = vec![0.0; n * raw];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        s.add_residual(&mut pts, &mut rng);
        let p = s.point_dim();
        for j in 0..raw {
            let var = (0..n).map(|i| pts[i * raw + j].powi(2)).sum::<f64>() / n as f64;
            if j % p == s.dims() {
                assert_eq!(var, 0.0, "time coordinate {j} got noise");
            } else {
                let want = s.residual_sd[j].powi(2);
                assert!(
                    (var - want).abs() <= 0.1 * want + 1e-15,
                    "coordinate {j}: variance {var} vs {want}"
                );
            }
        }
        // no cap and 100 %: nothing is dropped, nothing is added
        let (full, _) = PathletSpace::fit(&t, 5, 1.0, None).unwrap();
        assert!(full.residual_fraction() < 1e-9);
    }

    #[test]
    fn resampling_has_unit_mean_step_and_equal_arc() {
        // a helix traversed at varying speed θ(τ) = τ/10 + 0.5 sin(τ/10)
        let n = 600;
        let theta = |k: f64| k / 10.0 + 0.5 * (k / 10.0).sin();
        let data: Vec<f64> = (0..n)
            .flat_map(|k| {
                let th = theta(k as f64);
                [th.cos(), th.sin(), 0.1 * th]
            })
            .collect();
        let t = Track::new(25.0, vec!["a".into(), "b".into(), "c".into()], data, "");
        let r = resample(&t).unwrap();
        assert_eq!(r.t.len(), n - 1);
        let mean_step = r.t.iter().map(|x| x.exp()).sum::<f64>() / r.t.len() as f64;
        assert!((mean_step - 1.0).abs() < 1e-3, "{mean_step}");
        // chords between successive points are equal (equal arc length)
        let d = r.dims;
        let chords: Vec<f64> = (0..r.t.len() - 1)
            .map(|i| {
                (0..d)
                    .map(|j| (r.c[(i + 1) * d + j] - r.c[i * d + j]).powi(2))
                    .sum::<f64>()
                    .sqrt()
            })
            .collect();
        let mu = chords.iter().sum::<f64>() / chords.len() as f64;
        let cv = (chords.iter().map(|c| (c - mu).powi(2)).sum::<f64>() / chords.len() as f64)
            .sqrt()
            / mu;
        assert!(cv < 0.01, "chord cv {cv}");
        // the time step is long where the helix is slow: dθ/dτ = (1 + 0.5 cos(τ/10))/10
        // is smallest at τ/10 = π and largest at τ/10 = 0 (or 2π)
        let mut tau = 0.0;
        let (mut slow, mut fast) = (Vec::new(), Vec::new());
        for &lt in &r.t {
            let ph = (tau / 10.0f64) % (2.0 * std::f64::consts::PI);
            if (ph - std::f64::consts::PI).abs() < 0.3 {
                slow.push(lt.exp())
            }
            if !(0.3..=2.0 * std::f64::consts::PI - 0.3).contains(&ph) {
                fast.push(lt.exp())
            }
            tau += lt.exp();
        }
        let m = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        assert!(
            m(&slow) > 2.0 * m(&fast),
            "slow {} fast {}",
            m(&slow),
            m(&fast)
        );
    }

    #[test]
    fn space_is_consistent_and_time_scale_balances_variance() {
        let t = demo(60.0, 2);
        let (s, pts) = PathletSpace::fit(&t, 10, 0.99, None).unwrap();
        s.validate().unwrap();
        let p = s.point_dim();
        let m = pts.len() / p;
        let col_var = |j: usize| {
            let mu = (0..m).map(|i| pts[i * p + j]).sum::<f64>() / m as f64;
            (0..m).map(|i| (pts[i * p + j] - mu).powi(2)).sum::<f64>() / m as f64
        };
        let mean_c: f64 = (0..p - 1).map(col_var).sum::<f64>() / (p - 1) as f64;
        assert!((col_var(p - 1) / mean_c - 1.0).abs() < 1e-9);
        assert!(s.pca.variance_retained() >= 0.99 && s.dim() < 10 * p);
        let seqs = s.pathlets(&pts, true, 2);
        assert_eq!(seqs.lengths.len(), 10);
        assert_eq!(seqs.lengths[0], m / 10);
        let long = seqs.long();
        assert_eq!(long.dim, 2 * s.dim());
        assert_eq!(long.row(0)[s.dim()..], *seqs.row(1));
    }

    #[test]
    fn round_trip_is_close() {
        let t = demo(60.0, 3);
        let (s, _) = PathletSpace::fit(&t, 10, 0.99, None).unwrap();
        let d = t.dims();
        let var_of = |x: &Track| {
            let n = x.frames();
            (0..d)
                .map(|j| {
                    let mu = (0..n).map(|i| x.data[i * d + j]).sum::<f64>() / n as f64;
                    (0..n)
                        .map(|i| (x.data[i * d + j] - mu).powi(2))
                        .sum::<f64>()
                        / n as f64
                })
                .sum::<f64>()
        };
        // PCA pulls long (convex, exp) time steps toward the mean, so a little
        // time is lost overall; the shape of the behaviour is kept.
        let back = s.round_trip(&t).unwrap();
        assert!(
            back.frames() as f64 >= 0.95 * t.frames() as f64,
            "{} vs {}",
            back.frames(),
            t.frames()
        );
        // short horizon, before timing drift accumulates
        // Timing errors of the reconstructed `t` accumulate (a random walk in
        // time), so compare after dynamic time warping (band ±2 s): the
        // behaviour itself must be reproduced.
        let (n1, n2) = (t.frames(), back.frames());
        let band = 50usize;
        let cost = |i: usize, j: usize| -> f64 {
            (0..d)
                .map(|c| (t.data[i * d + c] - back.data[j * d + c]).powi(2))
                .sum()
        };
        let inf = f64::INFINITY;
        let mut dp = vec![inf; n1 * n2];
        let mut len = vec![0usize; n1 * n2];
        for i in 0..n1 {
            let lo = i.saturating_sub(band + (n1 - n2.min(n1)));
            for j in lo..n2.min(i + band + 1) {
                let c = cost(i, j);
                let (best, l) = if i == 0 && j == 0 {
                    (0.0, 0)
                } else {
                    let mut b = (inf, 0);
                    if i > 0 && dp[(i - 1) * n2 + j] < b.0 {
                        b = (dp[(i - 1) * n2 + j], len[(i - 1) * n2 + j]);
                    }
                    if j > 0 && dp[i * n2 + j - 1] < b.0 {
                        b = (dp[i * n2 + j - 1], len[i * n2 + j - 1]);
                    }
                    if i > 0 && j > 0 && dp[(i - 1) * n2 + j - 1] < b.0 {
                        b = (dp[(i - 1) * n2 + j - 1], len[(i - 1) * n2 + j - 1]);
                    }
                    b
                };
                dp[i * n2 + j] = best + c;
                len[i * n2 + j] = l + 1;
            }
        }
        let k = (n1 - 1) * n2 + n2 - 1;
        let dtw = dp[k] / len[k] as f64 / var_of(&t);
        eprintln!(
            "round trip: DTW mean squared error / track variance {dtw:.4}, frames {n2} vs {n1}"
        );
        assert!(dtw < 0.05, "DTW relative error {dtw}");
        // the points themselves are reconstructed closely (99 % variance kept)
        let pts = s.points(&t).unwrap();
        let bp = s.decode_sequence(&s.pathlets(&pts, false, 1).data);
        let p = s.point_dim();
        let (mut e, mut v) = (0.0, 0.0);
        let mu: Vec<f64> = (0..p)
            .map(|j| pts.chunks(p).map(|x| x[j]).sum::<f64>() / (pts.len() / p) as f64)
            .collect();
        for (a, b) in pts.chunks(p).zip(bp.chunks(p)) {
            for j in 0..p {
                e += (a[j] - b[j]).powi(2);
                v += (a[j] - mu[j]).powi(2);
            }
        }
        assert!(e / v < 0.02, "point-space relative error {}", e / v);
    }

    #[test]
    fn refuses_other_dimensions_and_degenerate_tracks() {
        let t = demo(20.0, 4);
        let (s, _) = PathletSpace::fit(&t, 5, 0.99, None).unwrap();
        let other = synthetic::track(20.0, 25.0, 7, 0.01, 4).track;
        let e = s.points(&other).unwrap_err().to_string();
        assert!(e.contains("7 dimensions") && e.contains("6"), "{e}");
        let still = Track::new(25.0, vec!["a".into()], vec![1.0; 100], "");
        assert!(resample(&still)
            .unwrap_err()
            .to_string()
            .contains("does not move"));
        let short = t.slice(0, 20);
        assert!(PathletSpace::fit(&short, 10, 0.99, None)
            .unwrap_err()
            .to_string()
            .contains("too short"));
    }
}
