//! The `paced` residual: the points' residual as a process in frame time,
//! and the resampling's frame residual by the points' spacing.

use super::frame::{SpeedScale, SPEED_BINS};
use super::var::{ResidualVar, VAR_ORDER};
use super::{reconstruction_residual_in, segment_points};
use crate::error::{Error, Result};
use crate::pathlet::PathletSpace;
use crate::track::Track;
use rand_distr::Distribution;
use serde::{Deserialize, Serialize};

/// Bounds of the correlation time searched by [`PacedResidual::fit`], frames.
pub const CORRELATION_FRAMES_RANGE: [f64; 2] = [0.02, 100.0];

/// The `paced` residual (see the module docs): the points' residual as a
/// process in frame time, and the frame residual of the resampling itself
/// sized by the points' spacing. Stored in model files as `residual_paced`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PacedResidual {
    /// Correlation time `τ_c` of the points' residual, input frames: two
    /// successive points `Δτ` frames apart have correlation `exp(−Δτ/τ_c)`.
    pub correlation_frames: f64,
    /// The autoregression of the resampling's frame residual divided by its
    /// spacing scale (its `speed_scale` is absent).
    pub frames: ResidualVar,
    /// Standard-deviation multipliers of the resampling's frame residual by
    /// the `ln Δτ` of the point interval each frame falls in (the same
    /// binning as a [`SpeedScale`], keyed by spacing instead of speed).
    pub spacing_scale: SpeedScale,
}

/// The conditional Gaussian log-likelihood of unit-variance residuals under
/// the frame-time correlation `τ` (see [`PacedResidual::fit`]). Each pair
/// of successive points gives `(Δτ, Σ_j u_ij u_i+1,j, Σ_j u_ij², Σ_j u_i+1,j², columns)`.
fn paced_loglik(pairs: &[(f64, f64, f64, f64, f64)], tau: f64) -> f64 {
    pairs
        .iter()
        .map(|&(dt, xy, xx, yy, k)| {
            let rho = (-dt / tau).exp();
            let v = (1.0 - rho * rho).max(1e-9);
            -0.5 * ((yy - 2.0 * rho * xy + rho * rho * xx) / v + k * v.ln())
        })
        .sum()
}

impl PacedResidual {
    /// Fits both parts on a space's training points (`M × (D+1)`) and the
    /// training track they were resampled from.
    ///
    /// **The points' part.** `u_{i,j} = r_{i,j} / σ_{(i mod l),j}` is the
    /// reconstruction residual ([`super::reconstruction_residual_in`]) over the
    /// independent residual's own standard deviation at that pathlet
    /// coordinate (`space.residual_sd`), so `u` has unit variance. Modelled
    /// as an Ornstein–Uhlenbeck process sampled at the points' times,
    /// `u_{i+1} | u_i ~ N(ρ_i u_i, 1 − ρ_i²)` with `ρ_i = exp(−Δτ_i/τ_c)`
    /// (`Δτ_i` the step from point `i` to `i + 1`, frames), `τ_c` maximises
    /// the conditional log-likelihood summed over every successive pair and
    /// column: a grid over `ln τ_c` in [`CORRELATION_FRAMES_RANGE`], refined
    /// by golden-section search around the best grid point.
    ///
    /// **The frames' part.** The training track minus its own points
    /// brought back to its frames by the PCHIP (no PCA: what the arc-length
    /// resampling alone leaves out, a tracker's error between sparse
    /// points). Its per-column rms in each decile bin of the frames' point
    /// spacing gives the scale (as [`SpeedScale::fit`]), and the rescaled
    /// residual gets the order-[`VAR_ORDER`] autoregression.
    ///
    /// A track of several segments: each segment's points and frames on
    /// their own (no pair of points, no frame lag across a cut).
    pub fn fit(space: &PathletSpace, points: &[f64], track: &Track) -> Result<PacedResidual> {
        let (p, d, l) = (space.point_dim(), space.dims(), space.length);
        let lengths = crate::pathlet::point_lengths(track);
        let (res, rows) = reconstruction_residual_in(space, points, &lengths);
        let n = res.len() / d.max(1);
        if space.residual_sd.len() != l * p || n < 2 {
            return Err(Error::invalid(
                "residual: too few points to fit the paced residual",
            ));
        }
        let step = |i: usize| space.log_step(&points[i * p..(i + 1) * p]).exp();
        // successive pairs inside each segment: (residual row, its point,
        // the point's index in its segment); a segment's residual row q is
        // its point q, at pathlet coordinate q mod l
        let mut pair_rows = Vec::with_capacity(n);
        let (mut at_row, mut at_point) = (0usize, 0usize);
        for (&r, &m) in rows.iter().zip(&lengths) {
            pair_rows.extend((0..r.saturating_sub(1)).map(|q| (at_row + q, at_point + q, q)));
            at_row += r;
            at_point += m;
        }
        let mut pairs = Vec::with_capacity(n);
        for &(i, pi, q) in &pair_rows {
            let (a, b) = (q % l, (q + 1) % l);
            let (mut xy, mut xx, mut yy, mut k) = (0.0, 0.0, 0.0, 0.0);
            for j in 0..d {
                let (sa, sb) = (space.residual_sd[a * p + j], space.residual_sd[b * p + j]);
                if sa > 0.0 && sb > 0.0 {
                    let (x, y) = (res[i * d + j] / sa, res[(i + 1) * d + j] / sb);
                    xy += x * y;
                    xx += x * x;
                    yy += y * y;
                    k += 1.0;
                }
            }
            if k > 0.0 {
                pairs.push((step(pi), xy, xx, yy, k));
            }
        }
        if pairs.is_empty() {
            return Err(Error::invalid(
                "residual: the independent residual is zero, nothing to pace",
            ));
        }
        let correlation_frames = max_log_tau(&pairs);

        let (mut fr, mut keys, mut frame_rows) = (Vec::new(), Vec::new(), Vec::new());
        for (pts, seg) in segment_points(points, &lengths, p).zip(track.segment_tracks()) {
            let rs = space.points_to_track(pts, seg.fps, Some(seg.frames()))?;
            let nf = rs.frames().min(seg.frames());
            fr.extend(
                seg.data[..nf * d]
                    .iter()
                    .zip(&rs.data[..nf * d])
                    .map(|(a, b)| a - b),
            );
            keys.extend(space.frame_log_steps(pts, seg.fps, nf));
            frame_rows.push(nf);
        }
        let nf = keys.len();
        if nf < 10 * SPEED_BINS {
            return Err(Error::invalid(format!(
                "residual: {nf} frames are too few to fit the paced residual (at least {})",
                10 * SPEED_BINS
            )));
        }
        let spacing_scale = SpeedScale::fit(&fr, d, &keys);
        for (t, row) in fr.chunks_mut(d).enumerate() {
            for (v, s) in row
                .iter_mut()
                .zip(&spacing_scale.scale[spacing_scale.bin(keys[t])])
            {
                *v /= s;
            }
        }
        Ok(PacedResidual {
            correlation_frames,
            frames: ResidualVar::fit_in(&fr, d, VAR_ORDER, &frame_rows)?,
            spacing_scale,
        })
    }

    /// Checks a deserialised model against the space's behaviour columns.
    pub fn validate(&self, dims: usize) -> Result<()> {
        let [lo, hi] = CORRELATION_FRAMES_RANGE;
        if !(self.correlation_frames >= lo && self.correlation_frames <= hi) {
            return Err(Error::invalid(format!(
                "residual_paced: correlation_frames must be in [{lo}, {hi}], got {}",
                self.correlation_frames
            )));
        }
        if self.frames.speed_scale.is_some() {
            return Err(Error::invalid(
                "residual_paced: frames must not have a speed_scale",
            ));
        }
        let mut v = self.frames.clone();
        v.speed_scale = Some(self.spacing_scale.clone());
        v.validate(dims)
            .map_err(|e| Error::invalid(format!("residual_paced: {e}")))
    }

    /// Adds the points' part to the points of `points[first..]` (whole
    /// pathlets, rows of `D + 1`, the first at a pathlet boundary), carrying
    /// the process on from the previous call through `state`.
    pub(crate) fn add_to_points<R: rand::Rng>(
        &self,
        space: &PathletSpace,
        points: &mut [f64],
        first: usize,
        state: &mut PacedState,
        rng: &mut R,
    ) {
        let (p, d, l) = (space.point_dim(), space.dims(), space.length);
        if space.residual_sd.len() != l * p {
            return;
        }
        state.u.resize(d, 0.0);
        let n = points.len() / p;
        for i in first..n {
            let rho = if i == 0 || !state.started {
                0.0
            } else {
                let lt = space.log_step(&points[(i - 1) * p..i * p]);
                (-lt.exp() / self.correlation_frames).exp()
            };
            let c = (1.0 - rho * rho).sqrt();
            let pos = (i - first) % l;
            for j in 0..d {
                let sd = space.residual_sd[pos * p + j];
                if sd > 0.0 {
                    let z: f64 = rand_distr::StandardNormal.sample(rng);
                    state.u[j] = rho * state.u[j] + c * z;
                    points[i * p + j] += sd * state.u[j];
                }
            }
            state.started = true;
        }
    }

    /// Adds the frames' part to a track's frames (`data`, rows of `D`) made
    /// from `points` at `out_fps`: frame `t` gets a draw of the
    /// autoregression times the scale of its point spacing.
    pub fn add_to_frames<R: rand::Rng>(
        &self,
        space: &PathletSpace,
        points: &[f64],
        out_fps: f64,
        data: &mut [f64],
        rng: &mut R,
    ) {
        let d = self.frames.dims;
        let keys = space.frame_log_steps(points, out_fps, data.len() / d.max(1));
        let mut s = self.frames.sampler(rng);
        let mut r = vec![0.0; d];
        for (x, &k) in data.chunks_mut(d).zip(&keys) {
            s.next_into(&mut r, rng);
            let sc = &self.spacing_scale.scale[self.spacing_scale.bin(k)];
            for ((a, b), c) in x.iter_mut().zip(&r).zip(sc) {
                *a += b * c;
            }
        }
    }
}

/// The running state of the points' part of a [`PacedResidual`] draw.
#[derive(Debug, Clone, Default)]
pub struct PacedState {
    /// The last point's unit-variance residual per column.
    u: Vec<f64>,
    /// Whether a point has been drawn.
    started: bool,
}

/// The `τ_c` maximising [`paced_loglik`]: a grid of 121 values over
/// `ln τ_c`, then golden-section search between the best one's neighbours.
pub(super) fn max_log_tau(pairs: &[(f64, f64, f64, f64, f64)]) -> f64 {
    let [lo, hi] = CORRELATION_FRAMES_RANGE.map(f64::ln);
    let grid = 120;
    let at = |k: usize| lo + (hi - lo) * k as f64 / grid as f64;
    let f = |x: f64| paced_loglik(pairs, x.exp());
    let best = (0..=grid)
        .max_by(|&a, &b| f(at(a)).total_cmp(&f(at(b))))
        .unwrap_or(0);
    let (mut a, mut b) = (at(best.saturating_sub(1)), at((best + 1).min(grid)));
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..60 {
        let (c, e) = (b - g * (b - a), a + g * (b - a));
        if f(c) >= f(e) {
            b = e;
        } else {
            a = c;
        }
    }
    ((a + b) / 2.0)
        .exp()
        .clamp(CORRELATION_FRAMES_RANGE[0], CORRELATION_FRAMES_RANGE[1])
}
