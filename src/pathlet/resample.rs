//! Steps 1–3 of pathlet space: a track resampled equally in arc length along
//! its cubic spline, and the points `x_i = [c_i, a·t_i]` (eq. 2).

use super::spline;
use crate::error::{Error, Result};
use crate::track::Track;

/// Floor on the time between resampled points, in source frames (a stationary
/// face would otherwise give `ln 0`).
pub const MIN_STEP_FRAMES: f64 = 1e-3;
/// Sub-steps per frame interval used to measure arc length.
pub const ARC_SUBSTEPS: usize = 4;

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

/// The number of points [`resample`] gives each segment of a track: one
/// fewer than its frames.
pub fn point_lengths(track: &Track) -> Vec<usize> {
    track
        .segment_lengths()
        .into_iter()
        .map(|n| n.saturating_sub(1))
        .collect()
}

/// Resamples a track at `N − 1` points equally spaced along its cubic-spline
/// trajectory (steps 1–3 of the module docs, without the scale `a`). A track
/// of several segments is resampled segment by segment (a spline of its own
/// for each, `N_k − 1` points each, [`point_lengths`]), the points one
/// segment after another.
pub fn resample(track: &Track) -> Result<Resampled> {
    if track.segment_count() == 1 {
        return resample_one(track);
    }
    check_finite(track)?;
    let mut out = Resampled {
        c: Vec::new(),
        t: Vec::new(),
        dims: track.dims(),
    };
    for (k, seg) in track.segment_tracks().iter().enumerate() {
        let r = resample_one(seg)
            .map_err(|e| Error::invalid(format!("segment {k} (clip {}): {e}", k + 1)))?;
        out.c.extend_from_slice(&r.c);
        out.t.extend_from_slice(&r.t);
    }
    Ok(out)
}

/// [`resample`] of one continuous sequence.
fn resample_one(track: &Track) -> Result<Resampled> {
    let n = track.frames();
    let d = track.dims();
    if n < 3 {
        return Err(Error::invalid(format!(
            "track has {n} frames: pathlet space needs at least 3"
        )));
    }
    check_finite(track)?;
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

/// Refuses a track with a value that is not finite, naming its frame and column.
pub(crate) fn check_finite(track: &Track) -> Result<()> {
    let d = track.dims().max(1);
    match track.data.iter().position(|v| !v.is_finite()) {
        Some(i) => Err(Error::invalid(format!(
            "track value at frame {}, column {} is not finite",
            i / d,
            i % d
        ))),
        None => Ok(()),
    }
}

/// Resamples a track and scales its time column (steps 1–3 of the module
/// docs): returns the points `x_i = [c_i, a·t_i]` (M × (D+1)), the scale `a`,
/// and the range of `t`. With `time_share = Some(s)` the time column gets
/// the share `s` of a point's variance, `var(a·t) = s/(1−s) · Σ_d var(c_d)`
/// (see [`super::DEFAULT_TIME_SHARE`]); `None` is the paper's comparable
/// variance, `var(a·t) = mean_d var(c_d)`.
pub fn scaled_points(track: &Track, time_share: Option<f64>) -> Result<(Vec<f64>, f64, [f64; 2])> {
    check_time_share(time_share)?;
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
    let target = match time_share {
        Some(s) => s / (1.0 - s) * var_c,
        None => var_c / d as f64,
    };
    let a = if var_t > 1e-12 && target > 0.0 {
        (target / var_t).sqrt()
    } else {
        1.0
    };
    let tmin = r.t.iter().copied().fold(f64::INFINITY, f64::min);
    let tmax = r.t.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    Ok((join_points(&r.c, &r.t, d, a), a, [tmin, tmax]))
}

/// The time share of a command-line or experiment value, where 0 spells the
/// paper's comparable variance (`None`).
pub fn time_share_from(s: f64) -> Option<f64> {
    (s != 0.0).then_some(s)
}

/// Refuses a time share outside (0, 1).
pub(crate) fn check_time_share(time_share: Option<f64>) -> Result<()> {
    match time_share {
        Some(s) if !(s > 0.0 && s < 1.0) => Err(Error::invalid(format!(
            "the pathlet time share must be a fraction in (0, 1), got {s}"
        ))),
        _ => Ok(()),
    }
}

/// `x_i = [c_i, a t_i]` rows.
pub(super) fn join_points(c: &[f64], t: &[f64], d: usize, a: f64) -> Vec<f64> {
    let mut out = Vec::with_capacity(t.len() * (d + 1));
    for (i, &ti) in t.iter().enumerate() {
        out.extend_from_slice(&c[i * d..(i + 1) * d]);
        out.push(a * ti);
    }
    out
}
