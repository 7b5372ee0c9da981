//! The variance weighting of pathlet space (not in the paper): behaviour
//! vectors are rotated onto the training track's frame-level principal modes
//! and mode `k` is scaled by `(λ_k / λ̄)^(w/2)` before resampling and the PCA,
//! so that its variance becomes `λ_k^(1+w) / λ̄^w`.
//!
//! With `w = 0` this is a rotation, which changes neither arc length nor the
//! PCA: the paper's space. With `w > 0` the leading, visible modes of the
//! face weigh more and the low-variance modes (tracker jitter, fine texture
//! detail) less, in the arc length that places the points and in the PCA that
//! chooses the retained dimensions. The dimension cap then spends its
//! dimensions on the motion an observer sees; what it drops, mostly jitter,
//! is what the reconstruction residual adds back (docs/models.md,
//! *Variance weighting*).

use crate::error::{Error, Result};
use crate::track::Track;
use nalgebra::{DMatrix, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// Largest accepted weight exponent `w`.
pub(crate) const MAX_WEIGHT: f64 = 4.0;
/// Floor on a frame mode's variance, relative to the largest (keeps `1/s_k` finite).
const VARIANCE_FLOOR: f64 = 1e-6;

/// A fitted variance weighting: `z = S Vᵀ (y − μ)` with `S = diag(s_k)`,
/// `s_k = (λ_k / λ̄)^(w/2)`, and back `y = μ + V S⁻¹ z`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct VarianceWeighting {
    /// The exponent `w`.
    pub weight: f64,
    /// Mean behaviour vector μ of the training track (D).
    pub mean: Vec<f64>,
    /// Frame modes as rows, by decreasing variance: `modes[k]` is the unit
    /// eigenvector `v_k` of the training track's frame covariance (D each).
    pub modes: Vec<Vec<f64>>,
    /// Scale `s_k` of each mode (D).
    pub scale: Vec<f64>,
}

/// Refuses a weight exponent that is not finite or outside `[0, MAX_WEIGHT]`.
pub(crate) fn check_weight(w: f64) -> Result<()> {
    if w.is_finite() && (0.0..=MAX_WEIGHT).contains(&w) {
        Ok(())
    } else {
        Err(Error::invalid(format!(
            "the pathlet variance weight must be a number in [0, {MAX_WEIGHT}], got {w}"
        )))
    }
}

impl VarianceWeighting {
    /// Fits the weighting with exponent `w` on a training track's frames.
    pub fn fit(track: &Track, w: f64) -> Result<VarianceWeighting> {
        check_weight(w)?;
        super::resample::check_finite(track)?;
        let (n, d) = (track.frames(), track.dims());
        if n < 2 || d == 0 {
            return Err(Error::invalid(format!(
                "track has {n} frames of {d} columns: the variance weighting needs at least 2 frames"
            )));
        }
        let mut mean = vec![0.0; d];
        for f in track.data.chunks(d) {
            for (m, v) in mean.iter_mut().zip(f) {
                *m += v;
            }
        }
        for m in &mut mean {
            *m /= n as f64;
        }
        let mut cov = DMatrix::<f64>::zeros(d, d);
        for f in track.data.chunks(d) {
            let x = nalgebra::DVector::from_iterator(d, f.iter().zip(&mean).map(|(v, m)| v - m));
            cov.ger(1.0 / (n - 1) as f64, &x, &x, 1.0);
        }
        let e = SymmetricEigen::new(cov);
        let mut order: Vec<usize> = (0..d).collect();
        order.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
        let top = e.eigenvalues[order[0]].max(0.0);
        if !(top > 0.0 && top.is_finite()) {
            return Err(Error::invalid(
                "track does not move (zero variance): nothing to weight",
            ));
        }
        let vals: Vec<f64> = order
            .iter()
            .map(|&i| e.eigenvalues[i].max(VARIANCE_FLOOR * top))
            .collect();
        let mean_val = vals.iter().sum::<f64>() / d as f64;
        Ok(VarianceWeighting {
            weight: w,
            mean,
            modes: order
                .iter()
                .map(|&i| e.eigenvectors.column(i).iter().copied().collect())
                .collect(),
            scale: vals.iter().map(|v| (v / mean_val).powf(w / 2.0)).collect(),
        })
    }

    /// Behaviour dimension D.
    pub fn dims(&self) -> usize {
        self.mean.len()
    }

    /// The track in weighted coordinates (same columns, fps, AAM and segments).
    pub(crate) fn forward(&self, track: &Track) -> Track {
        let d = self.dims();
        let mut data = Vec::with_capacity(track.data.len());
        for f in track.data.chunks(d) {
            for (v, s) in self.modes.iter().zip(&self.scale) {
                let z: f64 = v
                    .iter()
                    .zip(f.iter().zip(&self.mean))
                    .map(|(a, (y, m))| a * (y - m))
                    .sum();
                data.push(s * z);
            }
        }
        let mut out = Track::new(track.fps, track.columns.clone(), data, track.aam_id.clone());
        out.segments = track.segments.clone();
        out
    }

    /// One weighted vector `z` back to behaviour coordinates, into `out` (D).
    pub(crate) fn inverse_into(&self, z: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&self.mean);
        for ((v, s), zk) in self.modes.iter().zip(&self.scale).zip(z) {
            let c = zk / s;
            for (o, a) in out.iter_mut().zip(v) {
                *o += a * c;
            }
        }
    }

    /// Checks a deserialised weighting against the behaviour dimension `d`.
    pub fn validate(&self, d: usize) -> Result<()> {
        let ok = self.mean.len() == d
            && self.scale.len() == d
            && self.modes.len() == d
            && self
                .modes
                .iter()
                .all(|v| v.len() == d && v.iter().all(|x| x.is_finite()))
            && self.mean.iter().all(|x| x.is_finite())
            && self.scale.iter().all(|s| s.is_finite() && *s > 0.0);
        check_weight(self.weight)?;
        if ok {
            Ok(())
        } else {
            Err(Error::invalid(format!(
                "variance weighting must hold a mean, {d} modes of {d} finite numbers and {d} positive scales"
            )))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn track(n: usize) -> Track {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let sd = [3.0, 1.0, 0.3];
        let data = (0..n)
            .flat_map(|i| {
                let common: f64 = rng.gen::<f64>() - 0.5;
                let r: Vec<f64> = sd.iter().map(|s| s * (rng.gen::<f64>() - 0.5)).collect();
                vec![
                    r[0] + common,
                    r[1] - common + (i as f64 * 0.01).sin(),
                    r[2] + 5.0,
                ]
            })
            .collect();
        Track::new(25.0, vec!["a".into(), "b".into(), "c".into()], data, "")
    }

    #[test]
    fn forward_then_inverse_is_the_identity_and_variances_follow_the_power() {
        let t = track(4000);
        for w in [0.0, 1.0, 2.0] {
            let m = VarianceWeighting::fit(&t, w).unwrap();
            m.validate(3).unwrap();
            let z = m.forward(&t);
            let mut back = vec![0.0; 3];
            for (y, zf) in t.data.chunks(3).zip(z.data.chunks(3)) {
                m.inverse_into(zf, &mut back);
                for (a, b) in y.iter().zip(&back) {
                    assert!((a - b).abs() < 1e-9, "w {w}: {a} vs {b}");
                }
            }
            // the weighted coordinates are uncorrelated, with variance λ_k^(1+w)/λ̄^w
            let (mut lam, mut var) = (Vec::new(), Vec::new());
            let white = VarianceWeighting::fit(&t, 0.0).unwrap().forward(&t);
            for k in 0..3 {
                let col = |tr: &Track| -> f64 {
                    let n = tr.frames() as f64;
                    let mu = tr.data.iter().skip(k).step_by(3).sum::<f64>() / n;
                    tr.data
                        .iter()
                        .skip(k)
                        .step_by(3)
                        .map(|v| (v - mu).powi(2))
                        .sum::<f64>()
                        / (n - 1.0)
                };
                lam.push(col(&white));
                var.push(col(&z));
            }
            let mean_l = lam.iter().sum::<f64>() / 3.0;
            for k in 0..3 {
                let want = lam[k].powf(1.0 + w) / mean_l.powf(w);
                assert!(
                    (var[k] / want - 1.0).abs() < 1e-6,
                    "w {w} mode {k}: {} vs {want}",
                    var[k]
                );
            }
            assert!(lam[0] > lam[1] && lam[1] > lam[2]);
        }
    }

    #[test]
    fn bad_weights_and_flat_tracks_are_refused() {
        let t = track(100);
        for w in [-0.5, f64::NAN, 5.0] {
            let e = VarianceWeighting::fit(&t, w).unwrap_err().to_string();
            assert!(e.contains("variance weight"), "{e}");
        }
        let flat = Track::new(25.0, vec!["a".into()], vec![1.0; 10], "");
        assert!(VarianceWeighting::fit(&flat, 1.0).is_err());
        let mut nan = t.clone();
        nan.data[7] = f64::NAN;
        let e = VarianceWeighting::fit(&nan, 1.0).unwrap_err().to_string();
        assert!(e.contains("frame 2, column 1"), "{e}");
        let mut m = VarianceWeighting::fit(&t, 1.0).unwrap();
        m.scale[1] = 0.0;
        assert!(m.validate(3).is_err());
        assert!(VarianceWeighting::fit(&t, 1.0)
            .unwrap()
            .validate(4)
            .is_err());
    }
}
