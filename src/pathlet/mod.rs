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
//!
//! The stages are in their own files: [`resample`] (steps 1–3), [`pca`]
//! (the pathlet layout and PCA of steps 4–5) and [`space`] (the fitted
//! [`PathletSpace`], and the way back to a track).

pub mod pca;
pub mod resample;
pub mod space;
pub mod spline;
pub mod synthetic;
pub mod weight;

pub use crate::hmm::SeqSet;
pub use pca::{pathlet_layout, pathlet_layout_in, pathlet_spectrum, pathlet_spectrum_in};
pub use resample::{
    point_lengths, resample, scaled_points, Resampled, ARC_SUBSTEPS, MIN_STEP_FRAMES,
};
pub use space::{PathletSpace, SPACE_VERSION};

/// Frame rate of generated tracks.
pub(crate) const OUTPUT_FPS: f64 = 25.0;
/// Default pathlet length `l` (the paper's choice, section 6.2).
pub(crate) const DEFAULT_LENGTH: usize = 10;
/// Default exponent of the variance weighting ([`weight`]; 0: none, the paper's raw coordinates).
pub(crate) const DEFAULT_VARIANCE_WEIGHT: f64 = 0.0;

/// The variance weighting of a command-line or experiment value, where 0
/// spells none (`None`).
pub fn weight_from(w: f64) -> Option<f64> {
    (w != 0.0).then_some(w)
}

/// Default fraction of pathlet variance retained by the PCA.
pub(crate) const DEFAULT_VARIANCE: f64 = 0.99;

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
pub(crate) const DEFAULT_MAX_DIMS: usize = 60;

/// Default share of a point's variance given to the pathlet time column
/// (not in the paper): `var(a·t) = s/(1−s) · Σ_d var(c_d)`.
///
/// The paper makes the variance of `a·t` "comparable" to that of the
/// behaviour columns, read as an average column's, a share of `1/(D+1)` of a
/// point's variance: 1 % for the actor's 99 columns. The 60-dimensional PCA
/// then keeps little of the time column's point-to-point variation, the long
/// and short steps that make a face hold still or move fast. With 20 % of
/// the variance the PCA keeps it, and with [`crate::models::jphmm::Evidence::Tolerant`] the JPHMM's
/// speed distribution matches the held-out footage's (docs/models.md, *Fast
/// events and stillness*). `None` wherever a share is optional is the
/// paper's comparable variance.
pub const DEFAULT_TIME_SHARE: f64 = 0.2;

#[cfg(test)]
mod tests {
    use super::pca::pathlet_eigen;
    use super::*;
    use crate::track::Track;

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
            let full = pathlet_eigen(x, &[m], p, l, offsets).unwrap().1;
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
        let (s, _) = PathletSpace::fit(&t, 5, 0.99, Some(6), None, None).unwrap();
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
        let (full, _) = PathletSpace::fit(&t, 5, 1.0, None, None, None).unwrap();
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
        let (s, pts) = PathletSpace::fit(&t, 10, 0.99, None, None, None).unwrap();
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
    fn a_weighted_space_spends_its_dimensions_on_the_leading_modes_and_maps_back() {
        let t = demo(120.0, 5);
        let (raw, _) = PathletSpace::fit(&t, 10, 0.99, None, None, None).unwrap();
        let (w, pts) = PathletSpace::fit(&t, 10, 0.99, None, None, Some(1.0)).unwrap();
        w.validate().unwrap();
        // the low-variance columns (the white measurement noise) weigh less,
        // so 99 % of the weighted variance needs fewer dimensions
        assert!(w.dim() < raw.dim(), "{} vs {}", w.dim(), raw.dim());
        // the points are weighted: decoding them exactly gives back the track
        let back = w.points_to_track(&pts, t.fps, Some(t.frames())).unwrap();
        let n = back.frames().min(t.frames()) - 2;
        let (mut err, mut var) = (0.0, 0.0);
        let d = t.dims();
        for j in 0..d {
            let mu = (0..n).map(|i| t.frame(i)[j]).sum::<f64>() / n as f64;
            for i in 0..n {
                err += (back.frame(i)[j] - t.frame(i)[j]).powi(2);
                var += (t.frame(i)[j] - mu).powi(2);
            }
        }
        assert!(
            err < 0.02 * var,
            "uncompressed points decode to the track: {}",
            err / var
        );
        // a weighted space survives its file format; a version-1 file (no weighting) still loads
        let json = serde_json::to_string(&w).unwrap();
        let again: PathletSpace = serde_json::from_str(&json).unwrap();
        again.validate().unwrap();
        let back2 = again
            .points_to_track(&pts, t.fps, Some(t.frames()))
            .unwrap();
        assert!(back
            .data
            .iter()
            .zip(&back2.data)
            .all(|(a, b)| (a - b).abs() < 1e-9));
        let mut v1 = serde_json::to_value(&raw).unwrap();
        v1["version"] = 1.into();
        v1.as_object_mut().unwrap().remove("weighting");
        let old: PathletSpace = serde_json::from_value(v1).unwrap();
        old.validate().unwrap();
        assert!(old.weighting.is_none());
        let mut bad = w.clone();
        bad.weighting.as_mut().unwrap().scale.pop();
        assert!(bad
            .validate()
            .unwrap_err()
            .to_string()
            .contains("variance weighting"));
    }

    #[test]
    fn round_trip_is_close() {
        let t = demo(60.0, 3);
        let (s, _) = PathletSpace::fit(&t, 10, 0.99, None, None, None).unwrap();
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
        let (s, _) = PathletSpace::fit(&t, 5, 0.99, None, None, None).unwrap();
        let other = synthetic::track(20.0, 25.0, 7, 0.01, 4).track;
        let e = s.points(&other).unwrap_err().to_string();
        assert!(e.contains("7 dimensions") && e.contains("6"), "{e}");
        let still = Track::new(25.0, vec!["a".into()], vec![1.0; 100], "");
        assert!(resample(&still)
            .unwrap_err()
            .to_string()
            .contains("does not move"));
        let short = t.slice(0, 20);
        assert!(PathletSpace::fit(&short, 10, 0.99, None, None, None)
            .unwrap_err()
            .to_string()
            .contains("too short"));
    }
}
