//! The fitted pathlet space: the resampling scale `a`, the pathlet length,
//! the PCA and its residual; pathlet coordinates of a track, and the way back
//! from coordinates to a track.

use super::pca::{pathlet_eigen, pathlet_layout_in};
use super::resample::{join_points, point_lengths, resample, scaled_points};
use super::weight::VarianceWeighting;
use super::{spline, SeqSet};
use crate::error::{Error, Result};
use crate::linalg::{modes_for_fraction, Pca};
use crate::track::Track;
use nalgebra::DMatrix;
use rand_distr::Distribution;
use serde::{Deserialize, Serialize};

/// Version of the serialised [`PathletSpace`]. Version 2 added
/// [`PathletSpace::weighting`]; version 1 files (without it) are read as
/// unweighted.
pub const SPACE_VERSION: u32 = 2;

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
    /// The constant `a` of eq. 2 on the training track (see
    /// [`Self::time_share`]).
    pub time_scale: f64,
    /// The share of a point's variance the time column was given,
    /// `var(a·t) = s/(1−s) · Σ_d var(c_d)`; `None` (and files written before
    /// it existed): the paper's comparable variance, `var(a·t) = mean_d var(c_d)`.
    #[serde(default)]
    pub time_share: Option<f64>,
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
    /// The variance weighting the points are measured in (see
    /// [`super::weight`]); `None`: raw behaviour coordinates, the paper's.
    /// The points, the PCA and [`Self::residual_sd`] are all in weighted
    /// coordinates; [`Self::points_to_track`] maps back.
    #[serde(default)]
    pub weighting: Option<VarianceWeighting>,
}

impl PathletSpace {
    /// Builds pathlet space from a training track: resampling, `a`, and the
    /// PCA over the pathlets of all `l` offsets. Returns the space and the
    /// training points `x_i` (M × (D+1), row-major). The PCA keeps the fewest
    /// modes that retain `variance_fraction` of the pathlet variance, but at
    /// most `max_dims` when given (see [`super::DEFAULT_MAX_DIMS`]). The time
    /// column gets the share `time_share` of a point's variance (see
    /// [`super::DEFAULT_TIME_SHARE`]; `None` is the paper's). With
    /// `variance_weight = Some(w)` the points are measured in the variance
    /// weighting with exponent `w` ([`super::weight`]; `None` is the paper's
    /// raw coordinates); the returned points are then weighted too.
    pub fn fit(
        track: &Track,
        length: usize,
        variance_fraction: f64,
        max_dims: Option<usize>,
        time_share: Option<f64>,
        variance_weight: Option<f64>,
    ) -> Result<(PathletSpace, Vec<f64>)> {
        if length == 0 {
            return Err(Error::invalid("pathlet length must be at least 1"));
        }
        if !(variance_fraction > 0.0 && variance_fraction <= 1.0) {
            return Err(Error::invalid(format!(
                "variance fraction must be in (0, 1], got {variance_fraction}"
            )));
        }
        let weighting = variance_weight
            .map(|w| VarianceWeighting::fit(track, w))
            .transpose()?;
        let weighted = weighting.as_ref().map(|m| m.forward(track));
        let (points, a, [tmin, tmax]) =
            scaled_points(weighted.as_ref().unwrap_or(track), time_share)?;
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
        let (mean, vals, vecs, count) =
            pathlet_eigen(&points, &point_lengths(track), p, length, true)?;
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
                time_share,
                log_step_range: [tmin, tmax],
                variance_fraction,
                n_pathlets: count,
                pca,
                residual_sd,
                weighting,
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
        if !(1..=SPACE_VERSION).contains(&self.version) {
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
        if let Err(e) = super::resample::check_time_share(self.time_share) {
            return bad(e.to_string());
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
        if let Some(w) = &self.weighting {
            if let Err(e) = w.validate(self.dims()) {
                return bad(e.to_string());
            }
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

    /// The points `x_i = [c_i, a·t_i]` of a track (M × (D+1)), with this
    /// space's `a` (and in its weighting, if it has one).
    pub fn points(&self, track: &Track) -> Result<Vec<f64>> {
        self.check_track(track)?;
        super::resample::check_finite(track)?;
        let weighted = self.weighting.as_ref().map(|m| m.forward(track));
        let r = resample(weighted.as_ref().unwrap_or(track))?;
        Ok(join_points(&r.c, &r.t, r.dims, self.time_scale))
    }

    /// PCA coordinates of the pathlets of a point sequence: one sequence per
    /// offset (all `l` offsets when `all_offsets`, else offset 0), each with at
    /// least `min_len` pathlets.
    pub fn pathlets(&self, points: &[f64], all_offsets: bool, min_len: usize) -> SeqSet {
        self.pathlets_in(
            points,
            &[points.len() / self.point_dim()],
            all_offsets,
            min_len,
        )
    }

    /// [`Self::pathlets`] of points in segments of `lengths` points each (a
    /// track's [`super::point_lengths`]): one sequence per offset and
    /// segment, so that no pathlet (and no long pathlet of
    /// [`SeqSet::long`]) spans two segments.
    pub fn pathlets_in(
        &self,
        points: &[f64],
        lengths: &[usize],
        all_offsets: bool,
        min_len: usize,
    ) -> SeqSet {
        let p = self.point_dim();
        let l = self.length;
        let layout = pathlet_layout_in(lengths, l, all_offsets, min_len);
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
    pub(crate) fn decode_into(&self, lambda: &[f64], out: &mut Vec<f64>) {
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
    pub(crate) fn add_residual<R: rand::Rng>(&self, points: &mut [f64], rng: &mut R) {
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
    /// `t = x_D / a` (clamped to [`Self::log_step_range`]), `c` out of the
    /// weighting (if any), then PCHIP interpolation of `c` at the output
    /// frame times. At most `max_frames`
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
            match &self.weighting {
                Some(w) => {
                    let s = c.len();
                    c.resize(s + d, 0.0);
                    w.inverse_into(&x[..d], &mut c[s..]);
                }
                None => c.extend_from_slice(&x[..d]),
            }
            let lt = self.log_step(x);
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

    /// The log time step `ln Δτ` (input frames) from a point (`D + 1`
    /// values) to the next: its time column over [`Self::time_scale`],
    /// clamped to [`Self::log_step_range`], as generation reads it.
    pub(crate) fn log_step(&self, point: &[f64]) -> f64 {
        (point[self.dims()] / self.time_scale).clamp(self.log_step_range[0], self.log_step_range[1])
    }

    /// The spacing of the points around each frame of the track that
    /// [`Self::points_to_track`] makes of them: for output frame `k` (time
    /// `k / out_fps`), the `ln Δτ` (input frames, clamped as there) of the
    /// interval between the two points it falls between; `frames` values
    /// (frames past the last point take the last interval's).
    pub(crate) fn frame_log_steps(&self, points: &[f64], out_fps: f64, frames: usize) -> Vec<f64> {
        let p = self.point_dim();
        let lt: Vec<f64> = points.chunks_exact(p).map(|x| self.log_step(x)).collect();
        if lt.is_empty() {
            return vec![0.0; frames];
        }
        let last = lt.len().saturating_sub(2);
        let (mut i, mut start) = (0usize, 0.0f64);
        (0..frames)
            .map(|k| {
                let t = k as f64 / out_fps;
                while i < last && start + lt[i].exp() / self.fps <= t {
                    start += lt[i].exp() / self.fps;
                    i += 1;
                }
                lt[i]
            })
            .collect()
    }

    /// A track passed through pathlet space and back: points → offset-0
    /// pathlets → PCA coordinates → points → track at the track's frame rate.
    pub fn round_trip(&self, track: &Track) -> Result<Track> {
        let pts = self.points(track)?;
        let seqs = self.pathlets_in(&pts, &point_lengths(track), false, 1);
        let back = self.decode_sequence(&seqs.data);
        self.points_to_track(&back, track.fps, Some(track.frames()))
    }
}
