//! Objective measures on behaviour tracks: the inputs of the simulated
//! observers and of `jphmm realism`.
//!
//! Everything is computed in the observer's *perceptual space*
//! ([`Space`]): the leading principal components of the held-out footage,
//! each scaled to unit variance, so that a distance of 1 means "one held-out
//! standard deviation" whatever the AAM's units. With `y_t` the projected
//! frame t, the frame-to-frame velocity is `v_t = y_{t+1} − y_t` and the
//! acceleration `a_t = v_{t+1} − v_t` (per frame, not per second, so the
//! measures compare tracks at the same frame rate).

// Index loops read more clearly than iterator chains in this numeric code.
#![allow(clippy::needless_range_loop)]

use crate::error::{Error, Result};
use crate::linalg::Pca;
use nalgebra::{DMatrix, DVector};

/// A behaviour clip as the observer sees it: the numbers of a track, its
/// frame rate and where it is cut — nothing else (no model name, seed, column
/// names or metadata), so an observer is blind by construction.
#[derive(Debug, Clone, PartialEq)]
pub struct Clip {
    /// Frames per second.
    pub fps: f64,
    /// Values per frame.
    pub dims: usize,
    /// Row-major values, `frames × dims`.
    pub data: Vec<f64>,
    /// First frame of each segment (`[0]` for one continuous clip): the
    /// held-out footage of several recordings is their held-out ends one after
    /// another, and no velocity, window or episode spans a cut.
    pub segments: Vec<usize>,
}

use crate::track::{segment_ranges, segments_within as slice_segments};

/// Window starts as [`window_starts`], within each segment (no window spans a cut).
fn segment_window_starts(segments: &[usize], n: usize, w: usize, stride: usize) -> Vec<usize> {
    if segments.len() <= 1 {
        return window_starts(n, w, stride);
    }
    segment_ranges(segments, n)
        .into_iter()
        .flat_map(|r| {
            window_starts(r.len(), w, stride)
                .into_iter()
                .map(move |s| s + r.start)
        })
        .collect()
}

impl Clip {
    /// A clip from row-major data (`data.len()` must be a multiple of `dims`).
    pub fn new(fps: f64, dims: usize, data: Vec<f64>) -> Result<Clip> {
        if dims == 0 || data.len() % dims != 0 {
            return Err(Error::invalid(format!(
                "clip of {} values is not a whole number of {dims}-dimensional frames",
                data.len()
            )));
        }
        if !(fps.is_finite() && fps > 0.0) {
            return Err(Error::invalid(format!(
                "clip frame rate {fps} is not positive"
            )));
        }
        if let Some(i) = data.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(format!(
                "clip value at frame {}, dimension {} is not finite",
                i / dims,
                i % dims
            )));
        }
        Ok(Clip {
            fps,
            dims,
            data,
            segments: vec![0],
        })
    }
    /// The numbers of a track (its metadata is deliberately dropped).
    pub fn from_track(t: &crate::track::Track) -> Clip {
        Clip {
            fps: t.fps,
            dims: t.dims(),
            data: t.data.clone(),
            segments: t.segments.clone(),
        }
    }
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.data.len() / self.dims
    }
    /// Frame `i`.
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.dims..(i + 1) * self.dims]
    }
    /// Frames `from..to` as a new clip.
    pub fn slice(&self, from: usize, to: usize) -> Clip {
        Clip {
            fps: self.fps,
            dims: self.dims,
            data: self.data[from * self.dims..to * self.dims].to_vec(),
            segments: slice_segments(&self.segments, from, to),
        }
    }
    /// Appends `other`'s frames as a new segment (same frame rate and dims).
    pub fn append_segment(&mut self, other: &Clip) {
        debug_assert_eq!(self.dims, other.dims);
        let at = self.frames();
        if at == 0 {
            self.segments = other.segments.clone();
        } else if other.frames() > 0 {
            self.segments.extend(other.segments.iter().map(|s| s + at));
        }
        self.data.extend_from_slice(&other.data);
    }
    /// The last `fraction` of the frames (at least one frame): the held-out
    /// part of a training track (the models hold out the track's end).
    pub fn tail_fraction(&self, fraction: f64) -> Clip {
        let n = self.frames();
        let k = ((n as f64) * fraction).round().clamp(1.0, n as f64) as usize;
        self.slice(n - k, n)
    }
}

/// Largest number of principal components the observers look at.
pub(crate) const MAX_COMPONENTS: usize = 6;
/// Variance fraction of the held-out frames the perceptual space retains
/// (capped at [`MAX_COMPONENTS`]).
pub(crate) const SPACE_VARIANCE: f64 = 0.95;

/// A projected clip: `frames × k` values in the perceptual space.
#[derive(Debug, Clone, PartialEq)]
pub struct Projected {
    /// Frames per second.
    pub fps: f64,
    /// Components per frame.
    pub k: usize,
    /// Row-major values.
    pub y: Vec<f64>,
    /// First frame of each segment (`[0]` for one continuous series), as [`Clip::segments`].
    pub segments: Vec<usize>,
}

impl Projected {
    /// Number of frames.
    pub fn frames(&self) -> usize {
        self.y.len() / self.k
    }
    /// Frame `t`.
    pub fn row(&self, t: usize) -> &[f64] {
        &self.y[t * self.k..(t + 1) * self.k]
    }
    /// Frames `from..to`.
    pub fn slice(&self, from: usize, to: usize) -> Projected {
        Projected {
            fps: self.fps,
            k: self.k,
            y: self.y[from * self.k..to * self.k].to_vec(),
            segments: slice_segments(&self.segments, from, to),
        }
    }
    /// Start frames of windows of `w` frames with stride `stride` inside each
    /// segment ([`window_starts`] per segment; no window spans a cut).
    pub fn window_starts(&self, w: usize, stride: usize) -> Vec<usize> {
        segment_window_starts(&self.segments, self.frames(), w, stride)
    }
    /// Whether frames `t − 1` and `t` are consecutive (no cut between them).
    pub fn continuous_at(&self, t: usize) -> bool {
        t > 0 && !self.segments[1..].contains(&t)
    }
    /// Differences of consecutive rows within each segment: velocities (or,
    /// applied twice, accelerations). A segment of `m` frames gives `m − 1`
    /// rows; no difference spans a cut.
    pub fn diff(&self) -> Projected {
        let n = self.frames();
        let mut y = Vec::with_capacity(n.saturating_sub(1) * self.k);
        let mut segments = vec![0];
        for r in segment_ranges(&self.segments, n) {
            let at = y.len() / self.k;
            if at > 0 && r.len() > 1 {
                segments.push(at);
            }
            for t in r.start + 1..r.end {
                for (a, b) in self.row(t).iter().zip(self.row(t - 1)) {
                    y.push(a - b);
                }
            }
        }
        Projected {
            fps: self.fps,
            k: self.k,
            y,
            segments,
        }
    }
    /// Component `j` as a series.
    pub(crate) fn series(&self, j: usize) -> Vec<f64> {
        (0..self.frames()).map(|t| self.y[t * self.k + j]).collect()
    }
}

/// The perceptual space: PCA of the held-out frames, keeping the fewest
/// components that retain [`SPACE_VARIANCE`] of the variance (at most
/// [`MAX_COMPONENTS`]), each scaled to unit variance: `y = diag(1/√λ) Pᵀ(x − x̄)`.
#[derive(Debug, Clone, PartialEq)]
pub struct Space {
    pca: Pca,
    inv_sd: Vec<f64>,
}

impl Space {
    /// Fits the space to held-out footage (at least 2 frames, non-constant).
    pub fn fit(heldout: &Clip) -> Result<Space> {
        let n = heldout.frames();
        if n < 2 {
            return Err(Error::invalid(format!(
                "the held-out footage has {n} frame(s); at least 2 are needed"
            )));
        }
        let m = DMatrix::from_row_slice(n, heldout.dims, &heldout.data);
        let pca = Pca::fit(&m, SPACE_VARIANCE, Some(MAX_COMPONENTS));
        let top = pca.variances.first().copied().unwrap_or(0.0);
        if top.is_nan() || top <= 0.0 {
            return Err(Error::invalid(
                "the held-out footage does not move (zero variance)",
            ));
        }
        let inv_sd = pca.whitening();
        Ok(Space { pca, inv_sd })
    }
    /// Number of components.
    pub fn k(&self) -> usize {
        self.inv_sd.len()
    }
    /// Frame dimension the space expects.
    pub fn dims(&self) -> usize {
        self.pca.dim()
    }
    /// Projects a clip; errors if its dimension differs from the held-out footage's.
    pub fn project(&self, clip: &Clip) -> Result<Projected> {
        if clip.dims != self.dims() {
            return Err(Error::invalid(format!(
                "clip has {} values per frame but the held-out footage has {}",
                clip.dims,
                self.dims()
            )));
        }
        let mut y = Vec::with_capacity(clip.frames() * self.k());
        for t in 0..clip.frames() {
            let b = self.pca.project(clip.row(t));
            y.extend(b.iter().zip(&self.inv_sd).map(|(b, s)| b * s));
        }
        Ok(Projected {
            fps: clip.fps,
            k: self.k(),
            y,
            segments: clip.segments.clone(),
        })
    }
}

/// A multivariate Gaussian with a Cholesky factor of its covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct Gaussian {
    /// Mean.
    pub mean: Vec<f64>,
    /// Lower Cholesky factor L of the covariance Σ = L Lᵀ.
    l: DMatrix<f64>,
    /// log det Σ.
    logdet: f64,
}

impl Gaussian {
    /// Maximum-likelihood fit to the rows of `x` (`n × d`, `n ≥ 2`), with the
    /// covariance floored at `Σ + ε I`, ε = 1e-6 · tr(Σ)/d + 1e-12.
    pub fn fit(x: &Projected) -> Result<Gaussian> {
        let (n, d) = (x.frames(), x.k);
        if n < 2 {
            return Err(Error::invalid(format!(
                "cannot fit a Gaussian to {n} sample(s)"
            )));
        }
        let mut mean = vec![0.0; d];
        for t in 0..n {
            for (m, v) in mean.iter_mut().zip(x.row(t)) {
                *m += v / n as f64;
            }
        }
        let mut s = DMatrix::<f64>::zeros(d, d);
        for t in 0..n {
            let r = DVector::from_iterator(d, x.row(t).iter().zip(&mean).map(|(v, m)| v - m));
            s += &r * r.transpose();
        }
        s /= n as f64;
        let floor = 1e-6 * s.trace() / d as f64 + 1e-12;
        for i in 0..d {
            s[(i, i)] += floor;
        }
        let chol = nalgebra::Cholesky::new(s)
            .ok_or_else(|| Error::invalid("covariance is not positive definite"))?;
        let l = chol.l();
        let logdet = 2.0 * (0..d).map(|i| l[(i, i)].ln()).sum::<f64>();
        Ok(Gaussian { mean, l, logdet })
    }
    /// Squared Mahalanobis distance (x − μ)ᵀ Σ⁻¹ (x − μ), by forward substitution with L.
    pub(crate) fn mahal2(&self, x: &[f64]) -> f64 {
        let d = self.mean.len();
        let mut z = vec![0.0; d];
        let mut acc = 0.0;
        for i in 0..d {
            let mut s = x[i] - self.mean[i];
            for j in 0..i {
                s -= self.l[(i, j)] * z[j];
            }
            z[i] = s / self.l[(i, i)];
            acc += z[i] * z[i];
        }
        acc
    }
    /// log N(x; μ, Σ).
    pub(crate) fn logpdf(&self, x: &[f64]) -> f64 {
        let d = self.mean.len() as f64;
        -0.5 * (self.mahal2(x) + self.logdet + d * (2.0 * std::f64::consts::PI).ln())
    }
}

/// Empirical quantile of unsorted values ([`crate::stats::quantile`]: type 7,
/// NaN if empty).
pub use crate::stats::quantile;

/// Mean and (population) standard deviation.
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    let n = v.len() as f64;
    let m = v.iter().sum::<f64>() / n;
    let var = v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n;
    (m, var.sqrt())
}

pub use crate::stats::ks_distance;

/// Spectral bands, Hz (lower edge inclusive): slow movement below 1 Hz, the
/// speech/mouth rhythm band 1–3 Hz, and fast motion (jitter) above 3 Hz.
pub(crate) const BANDS_HZ: [(f64, f64); 3] = [(0.0, 1.0), (1.0, 3.0), (3.0, f64::INFINITY)];

/// Fraction of the velocity-free signal power in each of [`BANDS_HZ`]:
/// Hann-windowed periodogram `P(f_j) = |Σ_t w_t (y_t − ȳ) e^{−2πi j t/T}|²`
/// of each component, summed over components, for `j = 1 … T/2`, `f_j = j·fps/T`.
/// Empty bands get fraction 0; a constant clip gets all zeros.
pub(crate) fn band_fractions(p: &Projected) -> [f64; 3] {
    let n = p.frames();
    let mut out = [0.0; 3];
    if n < 4 {
        return out;
    }
    let w: Vec<f64> = (0..n)
        .map(|t| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * t as f64 / (n - 1) as f64).cos())
        .collect();
    let (cos, sin): (Vec<f64>, Vec<f64>) = (0..n)
        .map(|m| {
            let a = 2.0 * std::f64::consts::PI * m as f64 / n as f64;
            (a.cos(), a.sin())
        })
        .unzip();
    let mut total = 0.0;
    for k in 0..p.k {
        let s = p.series(k);
        let mean = s.iter().sum::<f64>() / n as f64;
        let x: Vec<f64> = s.iter().zip(&w).map(|(v, w)| (v - mean) * w).collect();
        for j in 1..=n / 2 {
            let (mut re, mut im) = (0.0, 0.0);
            for (t, xv) in x.iter().enumerate() {
                let m = (j * t) % n;
                re += xv * cos[m];
                im -= xv * sin[m];
            }
            let pw = re * re + im * im;
            let f = j as f64 * p.fps / n as f64;
            if let Some(b) = BANDS_HZ.iter().position(|&(lo, hi)| f >= lo && f < hi) {
                out[b] += pw;
            }
            total += pw;
        }
    }
    if total > 0.0 {
        for o in &mut out {
            *o /= total;
        }
    }
    out
}

/// Number of leading components whose episodes are measured.
pub(crate) const EPISODE_COMPONENTS: usize = 3;

/// Episode thresholds: the upper quartile of each of the leading
/// [`EPISODE_COMPONENTS`] components over the held-out footage. An *episode*
/// of a component is a maximal run of frames above its threshold — for the
/// leading appearance modes these are e.g. mouth-opening or head-turn episodes.
pub(crate) fn episode_thresholds(heldout: &Projected) -> Vec<f64> {
    (0..heldout.k.min(EPISODE_COMPONENTS))
        .map(|j| quantile(&heldout.series(j), 0.75))
        .collect()
}

/// Durations (seconds) of all episodes of the leading components, pooled.
pub(crate) fn episode_durations(p: &Projected, thresholds: &[f64]) -> Vec<f64> {
    let mut out = Vec::new();
    for (j, &th) in thresholds.iter().enumerate().take(p.k) {
        let mut run = 0usize;
        for t in 0..p.frames() {
            if run > 0 && !p.continuous_at(t) {
                out.push(run as f64 / p.fps);
                run = 0;
            }
            if p.y[t * p.k + j] > th {
                run += 1;
            } else if run > 0 {
                out.push(run as f64 / p.fps);
                run = 0;
            }
        }
        if run > 0 {
            out.push(run as f64 / p.fps);
        }
    }
    out
}

/// Row norms ‖r_t‖ of a projected series (e.g. speeds from velocities).
pub(crate) fn norms(p: &Projected) -> Vec<f64> {
    (0..p.frames())
        .map(|t| p.row(t).iter().map(|v| v * v).sum::<f64>().sqrt())
        .collect()
}

fn rms(v: &[f64]) -> f64 {
    if v.is_empty() {
        0.0
    } else {
        (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt()
    }
}

/// Number of values of [`window_features`] for a space of `k` components.
pub(crate) fn window_feature_len(k: usize) -> usize {
    3 * k + 4 + BANDS_HZ.len()
}

/// Names of the [`window_features`] of a space of `k` components:
/// `amplitude_j`, `speed_j`, `jerk_j` per component, then `max_jump`,
/// `speed_kurtosis`, `jitter`, `velocity_lag1`, and `band_b` per band of
/// [`band_fractions`].
pub(crate) fn window_feature_names(k: usize) -> Vec<String> {
    let mut n = Vec::with_capacity(window_feature_len(k));
    for what in ["amplitude", "speed", "jerk"] {
        n.extend((0..k).map(|j| format!("{what}_{j}")));
    }
    n.extend(["max_jump", "speed_kurtosis", "jitter", "velocity_lag1"].map(String::from));
    n.extend((0..BANDS_HZ.len()).map(|b| format!("band_{b}")));
    n
}

/// Summary features of one window (at least 4 frames) in perceptual space,
/// the discriminator's input (all scale-free or logarithmic):
///
/// * `ln sd(y_j)` per component (amplitude), `ln rms(v_j)` per component
///   (speed), `ln rms(a_j)` per component (jerkiness);
/// * `ln(max‖v‖ / median‖v‖)` (single jumps), `ln` kurtosis of the speeds
///   ‖v_t‖ (heavy tails: jumps and jitter), `ln(rms‖a‖ / rms‖v‖)` (jitter
///   relative to motion), the mean lag-1 autocorrelation of the velocity
///   components (smoothness);
/// * the band fractions of [`band_fractions`].
///
/// Logarithms are floored at `ln 1e-9` so a frozen window is finite.
pub(crate) fn window_features(p: &Projected) -> Vec<f64> {
    let ln = |x: f64| x.max(1e-9).ln();
    let v = p.diff();
    let a = v.diff();
    let mut f = Vec::with_capacity(window_feature_len(p.k));
    for j in 0..p.k {
        let (_, sd) = mean_sd(&p.series(j));
        f.push(ln(sd));
    }
    for j in 0..p.k {
        f.push(ln(rms(&v.series(j))));
    }
    for j in 0..p.k {
        f.push(ln(rms(&a.series(j))));
    }
    let speeds = norms(&v);
    let med = quantile(&speeds, 0.5);
    let max = speeds.iter().copied().fold(0.0, f64::max);
    f.push(ln(max.max(1e-9) / med.max(1e-9)));
    let (m, sd) = mean_sd(&speeds);
    let kurt = if sd > 0.0 {
        speeds.iter().map(|s| ((s - m) / sd).powi(4)).sum::<f64>() / speeds.len() as f64
    } else {
        1e-9
    };
    f.push(ln(kurt));
    f.push(ln(rms(&norms(&a)).max(1e-9) / rms(&speeds).max(1e-9)));
    let mut ac = 0.0;
    for j in 0..p.k {
        let s = v.series(j);
        let (m, sd) = mean_sd(&s);
        if sd > 0.0 && s.len() > 1 {
            let c: f64 = s.windows(2).map(|w| (w[0] - m) * (w[1] - m)).sum::<f64>()
                / ((s.len() - 1) as f64 * sd * sd);
            ac += c / p.k as f64;
        }
    }
    f.push(ac);
    f.extend(band_fractions(p));
    f
}

/// Start frames of windows of `w` frames over `n` frames with stride `stride`
/// (the last window ends at the last frame when possible); empty if `n < w`.
pub(crate) fn window_starts(n: usize, w: usize, stride: usize) -> Vec<usize> {
    if n < w || w == 0 {
        return Vec::new();
    }
    let stride = stride.max(1);
    let mut s: Vec<usize> = (0..=n - w).step_by(stride).collect();
    if *s.last().unwrap() != n - w {
        s.push(n - w);
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};

    fn noise(n: usize, k: usize, seed: u64) -> Projected {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let nd = Normal::new(0.0, 1.0).unwrap();
        Projected {
            fps: 25.0,
            k,
            y: (0..n * k).map(|_| nd.sample(&mut rng)).collect(),
            segments: vec![0],
        }
    }

    #[test]
    fn gaussian_matches_known_density() {
        let p = noise(20000, 2, 1);
        let g = Gaussian::fit(&p).unwrap();
        // Standard normal in 2-D: log N(0) = −ln 2π.
        assert!((g.logpdf(&[0.0, 0.0]) + (2.0 * std::f64::consts::PI).ln()).abs() < 0.03);
        assert!((g.mahal2(&[2.0, 0.0]) - 4.0).abs() < 0.15);
    }

    #[test]
    fn ks_distance_basics() {
        assert_eq!(ks_distance(&[1.0, 2.0], &[1.0, 2.0]), 0.0);
        assert_eq!(ks_distance(&[1.0, 2.0], &[3.0, 4.0]), 1.0);
        assert!((ks_distance(&[1.0, 2.0, 3.0, 4.0], &[3.0, 4.0]) - 0.5).abs() < 1e-12);
        assert_eq!(ks_distance(&[], &[1.0]), 1.0);
    }

    #[test]
    fn band_fractions_find_a_sinusoid() {
        // A 2 Hz sinusoid at 25 fps over 200 frames lies in the 1–3 Hz band.
        let y: Vec<f64> = (0..200)
            .map(|t| (2.0 * std::f64::consts::PI * 2.0 * t as f64 / 25.0).sin())
            .collect();
        let b = band_fractions(&Projected {
            fps: 25.0,
            k: 1,
            y,
            segments: vec![0],
        });
        assert!(b[1] > 0.95, "{b:?}");
        assert!((b.iter().sum::<f64>() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn space_whitens_and_checks_dims() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let nd = Normal::new(0.0, 1.0).unwrap();
        let data: Vec<f64> = (0..3000)
            .flat_map(|_| {
                let a: f64 = nd.sample(&mut rng);
                let b: f64 = nd.sample(&mut rng);
                [10.0 * a, 3.0 * b, a + 0.01 * b]
            })
            .collect();
        let clip = Clip::new(25.0, 3, data).unwrap();
        let s = Space::fit(&clip).unwrap();
        let p = s.project(&clip).unwrap();
        for j in 0..p.k {
            let (_, sd) = mean_sd(&p.series(j));
            assert!((sd - 1.0).abs() < 0.01, "component {j}: sd {sd}");
        }
        let wrong = Clip::new(25.0, 2, vec![0.0; 10]).unwrap();
        assert!(s
            .project(&wrong)
            .unwrap_err()
            .to_string()
            .contains("2 values per frame"));
    }

    #[test]
    fn window_features_flag_a_jump() {
        let smooth = Projected {
            fps: 25.0,
            k: 1,
            y: (0..50).map(|t| (t as f64 * 0.2).sin()).collect(),
            segments: vec![0],
        };
        let mut jumped = smooth.clone();
        for t in 25..50 {
            jumped.y[t] += 2.0;
        }
        let a = window_features(&smooth);
        let b = window_features(&jumped);
        assert_eq!(a.len(), window_feature_len(1));
        // ln(max/median speed) grows with the jump.
        assert!(b[3] > a[3] + 1.0, "{} vs {}", b[3], a[3]);
    }

    #[test]
    fn episodes_and_windows() {
        let p = Projected {
            fps: 10.0,
            k: 1,
            y: vec![0.0, 1.0, 1.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 1.0],
            segments: vec![0],
        };
        let d = episode_durations(&p, &[0.5]);
        assert_eq!(d, vec![0.2, 0.1, 0.3]);
        assert_eq!(window_starts(10, 4, 3), vec![0, 3, 6]);
        assert_eq!(window_starts(10, 4, 4), vec![0, 4, 6]);
        assert!(window_starts(3, 4, 1).is_empty());
    }

    #[test]
    fn no_velocity_window_or_episode_spans_a_cut() {
        // two clips, 0..5 and 5..10, the second far from the first
        let mut y: Vec<f64> = vec![0.0, 1.0, 1.0, 1.0, 1.0];
        y.extend([100.0, 101.0, 101.0, 0.0, 0.0]);
        let p = Projected {
            fps: 10.0,
            k: 1,
            y,
            segments: vec![0, 5],
        };
        let v = p.diff();
        assert_eq!(v.y, vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, -101.0, 0.0]);
        assert_eq!(v.segments, vec![0, 4]);
        let a = v.diff();
        assert_eq!(a.y, vec![-1.0, 0.0, 0.0, -1.0, -101.0, 101.0]);
        assert_eq!(a.segments, vec![0, 3]);
        assert_eq!(p.window_starts(4, 1), vec![0, 1, 5, 6]);
        assert!(p.window_starts(6, 1).is_empty());
        assert_eq!(p.slice(3, 8).segments, vec![0, 2]);
        // the run 1,1,1,1 | 100,101,101 above 0.5 is two episodes, not one
        assert_eq!(episode_durations(&p, &[0.5]), vec![0.4, 0.3]);
        // a clip split and appended again keeps its cut
        let c = Clip::new(10.0, 1, p.y.clone()).unwrap();
        let mut joined = c.slice(0, 5);
        joined.append_segment(&c.slice(5, 10));
        assert_eq!(joined.segments, vec![0, 5]);
        assert_eq!(joined.data, c.data);
    }
}
