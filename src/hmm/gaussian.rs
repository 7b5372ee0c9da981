//! Multivariate Gaussians with Cholesky factors: densities, sampling, marginal
//! blocks and conditional blocks (paper section 5.3, equations 8–11).
//!
//! Every density is evaluated through the lower Cholesky factor `L` of the
//! covariance (`Σ = L Lᵀ`): with `z = L⁻¹(x − μ)` (a triangular solve),
//! `log N(x; μ, Σ) = −½ (D ln 2π + 2 Σᵢ ln Lᵢᵢ + zᵀz)`. No covariance is ever
//! inverted explicitly.

use crate::error::{Error, Result};
use nalgebra::DMatrix;
use rand_distr::{Distribution, StandardNormal};
use std::ops::Range;

/// `ln 2π`.
pub(crate) const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// A multivariate normal distribution `N(μ, Σ)` with its Cholesky factor.
#[derive(Clone, Debug)]
pub struct Gaussian {
    mean: Vec<f64>,
    cov: DMatrix<f64>,
    /// Lower Cholesky factor `L`, `Σ = L Lᵀ`.
    chol: DMatrix<f64>,
    /// `−½ (D ln 2π + ln det Σ)`.
    log_norm: f64,
}

/// Symmetrises `m` in place (`(m + mᵀ)/2`): sums of outer products and Schur
/// complements are symmetric only up to round-off.
pub(crate) fn symmetrise(m: &mut DMatrix<f64>) {
    let n = m.nrows();
    for j in 0..n {
        for i in (j + 1)..n {
            let v = 0.5 * (m[(i, j)] + m[(j, i)]);
            m[(i, j)] = v;
            m[(j, i)] = v;
        }
    }
}

/// Lower Cholesky factor of a symmetric matrix, or `None` if it is not
/// (numerically) positive definite or not finite.
pub(crate) fn cholesky_lower(m: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    if m.iter().any(|v| !v.is_finite()) || m.nrows() != m.ncols() || m.nrows() == 0 {
        return None;
    }
    let l = nalgebra::Cholesky::new(m.clone())?.unpack();
    if (0..l.nrows()).any(|i| l[(i, i)].is_nan() || l[(i, i)] <= 0.0 || !l[(i, i)].is_finite()) {
        return None;
    }
    Some(l)
}

/// `−½ (D ln 2π + ln det Σ)` from the Cholesky factor (`ln det Σ = 2 Σ ln Lᵢᵢ`).
pub(crate) fn log_norm_from_chol(l: &DMatrix<f64>) -> f64 {
    let d = l.nrows();
    let log_det: f64 = (0..d).map(|i| l[(i, i)].ln()).sum::<f64>() * 2.0;
    -0.5 * (d as f64 * LN_2PI + log_det)
}

/// Solves `L z = r` in place by forward substitution (`L` lower triangular).
pub(crate) fn forward_substitute(l: &DMatrix<f64>, r: &mut [f64]) {
    // Column-oriented (axpy) form: nalgebra stores columns contiguously, so
    // each update streams one column instead of striding across a row.
    let d = l.nrows();
    for j in 0..d {
        let col = &l.as_slice()[j * d..(j + 1) * d];
        let rj = r[j] / col[j];
        r[j] = rj;
        for (ri, lij) in r[j + 1..].iter_mut().zip(&col[j + 1..]) {
            *ri -= lij * rj;
        }
    }
}

/// `y = μ + L z` with `z ~ N(0, I)`.
fn sample_with<R: rand::Rng + ?Sized>(mean: &[f64], l: &DMatrix<f64>, rng: &mut R) -> Vec<f64> {
    let d = mean.len();
    let z: Vec<f64> = (0..d).map(|_| StandardNormal.sample(rng)).collect();
    // column-oriented, as in forward_substitute
    let mut y = mean.to_vec();
    for (j, zj) in z.iter().enumerate() {
        let col = &l.as_slice()[j * d..(j + 1) * d];
        for (yi, lij) in y[j..].iter_mut().zip(&col[j..]) {
            *yi += lij * zj;
        }
    }
    y
}

impl Gaussian {
    /// A Gaussian with the given mean and covariance. The covariance must be
    /// square, of the mean's dimension, symmetric (it is symmetrised to remove
    /// round-off), finite and positive definite; otherwise an error says which.
    pub fn new(mean: Vec<f64>, cov: DMatrix<f64>) -> Result<Gaussian> {
        let d = mean.len();
        if d == 0 {
            return Err(Error::invalid("a Gaussian needs at least one dimension"));
        }
        if cov.nrows() != d || cov.ncols() != d {
            return Err(Error::invalid(format!(
                "covariance is {}×{} but the mean has {d} dimensions",
                cov.nrows(),
                cov.ncols()
            )));
        }
        if mean.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid("mean contains NaN or infinite values"));
        }
        let mut cov = cov;
        let scale = cov.iter().fold(0.0f64, |a, v| a.max(v.abs()));
        for j in 0..d {
            for i in (j + 1)..d {
                if (cov[(i, j)] - cov[(j, i)]).abs() > 1e-8 * scale.max(1e-300) {
                    return Err(Error::invalid(format!(
                        "covariance is not symmetric: entry ({i},{j}) = {} but ({j},{i}) = {}",
                        cov[(i, j)],
                        cov[(j, i)]
                    )));
                }
            }
        }
        symmetrise(&mut cov);
        let chol = cholesky_lower(&cov).ok_or_else(|| {
            Error::invalid("covariance is not positive definite (Cholesky factorisation failed)")
        })?;
        let log_norm = log_norm_from_chol(&chol);
        Ok(Gaussian {
            mean,
            cov,
            chol,
            log_norm,
        })
    }

    /// Maximum-likelihood fit to `n × dim` row-major samples: the sample mean and
    /// the (biased, 1/n) sample covariance plus `min_covar` on the diagonal.
    pub fn fit(samples: &[f64], dim: usize, min_covar: f64) -> Result<Gaussian> {
        if dim == 0 || samples.is_empty() || samples.len() % dim != 0 {
            return Err(Error::invalid(format!(
                "cannot fit a Gaussian: {} values do not form rows of {dim}",
                samples.len()
            )));
        }
        if min_covar.is_nan() || min_covar < 0.0 || !min_covar.is_finite() {
            return Err(Error::invalid(format!(
                "min_covar must be finite and ≥ 0, got {min_covar}"
            )));
        }
        if samples.iter().any(|v| !v.is_finite()) {
            return Err(Error::invalid(
                "cannot fit a Gaussian: samples contain NaN or infinite values",
            ));
        }
        let n = samples.len() / dim;
        let mut mean = vec![0.0; dim];
        for row in samples.chunks_exact(dim) {
            for (m, x) in mean.iter_mut().zip(row) {
                *m += x;
            }
        }
        mean.iter_mut().for_each(|m| *m /= n as f64);
        // Centred samples as a dim × n column-major matrix; Σ = C Cᵀ / n.
        let mut c = DMatrix::<f64>::zeros(dim, n);
        for (j, row) in samples.chunks_exact(dim).enumerate() {
            for i in 0..dim {
                c[(i, j)] = row[i] - mean[i];
            }
        }
        let mut cov = DMatrix::<f64>::zeros(dim, dim);
        cov.gemm(1.0 / n as f64, &c, &c.transpose(), 0.0);
        for i in 0..dim {
            cov[(i, i)] += min_covar;
        }
        symmetrise(&mut cov);
        Gaussian::new(mean, cov).map_err(|e| {
            Error::invalid(format!(
                "cannot fit a Gaussian to {n} samples: {e}; use a larger min_covar"
            ))
        })
    }

    /// Number of dimensions `D`.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// The mean `μ`.
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// The covariance `Σ`.
    pub fn cov(&self) -> &DMatrix<f64> {
        &self.cov
    }

    /// The lower Cholesky factor `L` (`Σ = L Lᵀ`).
    pub fn chol(&self) -> &DMatrix<f64> {
        &self.chol
    }

    /// `log N(x; μ, Σ) = −½ (D ln 2π + ln det Σ + ‖L⁻¹(x − μ)‖²)`.
    ///
    /// Panics if `x` does not have `D` entries (a programming error).
    pub fn log_pdf(&self, x: &[f64]) -> f64 {
        self.log_pdf_with(x, &mut Vec::with_capacity(x.len()))
    }

    /// [`Self::log_pdf`] with a caller-owned buffer for the residual, for
    /// inner loops that would otherwise allocate once per evaluation.
    pub(crate) fn log_pdf_with(&self, x: &[f64], r: &mut Vec<f64>) -> f64 {
        assert_eq!(x.len(), self.dim(), "Gaussian::log_pdf: dimension mismatch");
        r.clear();
        r.extend(x.iter().zip(&self.mean).map(|(a, b)| a - b));
        forward_substitute(&self.chol, r);
        self.log_norm - 0.5 * r.iter().map(|v| v * v).sum::<f64>()
    }

    /// One draw `μ + L z`, `z ~ N(0, I)`.
    pub fn sample<R: rand::Rng + ?Sized>(&self, rng: &mut R) -> Vec<f64> {
        sample_with(&self.mean, &self.chol, rng)
    }

    /// The marginal distribution of the coordinates in `range` (paper eq. 8–9:
    /// a block of a Gaussian is Gaussian with the corresponding blocks of μ and Σ).
    pub fn marginal(&self, range: Range<usize>) -> Result<Gaussian> {
        check_block(&range, self.dim(), false)?;
        let len = range.end - range.start;
        let cov = self
            .cov
            .view((range.start, range.start), (len, len))
            .clone_owned();
        Gaussian::new(self.mean[range.clone()].to_vec(), cov)
    }

    /// The distribution of the remaining coordinates (all those outside `given`,
    /// in their original order) conditioned on the coordinates in `given`.
    ///
    /// With `1` = the given block and `2` = the rest, partition
    /// `μ = (m₁, m₂)` and `Σ = [[k₁₁, k₂₁ᵀ], [k₂₁, k₂₂]]` (paper eqs. 8–9). Then
    /// (eq. 10) `μ₂|₁ = m₂ + k₂₁ k₁₁⁻¹ (x₁ − m₁)` and (eq. 11, read correctly)
    /// `K₂|₁ = k₂₂ − k₂₁ k₁₁⁻¹ k₂₁ᵀ`. The gain `k₂₁ k₁₁⁻¹` is computed with
    /// Cholesky solves against `k₁₁`, never an explicit inverse.
    pub fn conditional(&self, given: Range<usize>) -> Result<ConditionalGaussian> {
        let d = self.dim();
        check_block(&given, d, true)?;
        let g: Vec<usize> = given.clone().collect();
        let rest: Vec<usize> = (0..given.start).chain(given.end..d).collect();
        let (ng, nr) = (g.len(), rest.len());
        let k11 = DMatrix::from_fn(ng, ng, |i, j| self.cov[(g[i], g[j])]);
        let k21 = DMatrix::from_fn(nr, ng, |i, j| self.cov[(rest[i], g[j])]);
        let k22 = DMatrix::from_fn(nr, nr, |i, j| self.cov[(rest[i], rest[j])]);
        let chol11 = nalgebra::Cholesky::new(k11).ok_or_else(|| {
            Error::invalid(
                "conditional: the given block of the covariance is not positive definite",
            )
        })?;
        // X = k₁₁⁻¹ k₂₁ᵀ (ng × nr) by two triangular solves; gain = Xᵀ.
        let x = chol11.solve(&k21.transpose());
        let gain = x.transpose();
        let mut cond = k22 - &k21 * &x;
        symmetrise(&mut cond);
        let chol = cholesky_lower(&cond).ok_or_else(|| {
            Error::invalid("conditional: the conditional covariance k22 − k21 k11⁻¹ k21ᵀ is not positive definite")
        })?;
        let log_norm = log_norm_from_chol(&chol);
        Ok(ConditionalGaussian {
            given,
            rest_mean: rest.iter().map(|&i| self.mean[i]).collect(),
            given_mean: g.iter().map(|&i| self.mean[i]).collect(),
            gain,
            cov: cond,
            chol,
            log_norm,
        })
    }
}

fn check_block(range: &Range<usize>, d: usize, proper: bool) -> Result<()> {
    if range.start >= range.end || range.end > d {
        return Err(Error::invalid(format!(
            "block {}..{} is empty or outside the {d} dimensions",
            range.start, range.end
        )));
    }
    if proper && range.end - range.start == d {
        return Err(Error::invalid(
            "cannot condition on every coordinate: nothing is left",
        ));
    }
    Ok(())
}

/// `p(x₂ | x₁)` for a block partition of a [`Gaussian`]: the output of
/// [`Gaussian::conditional`]. "Given" vectors have the given block's length;
/// outputs are over the remaining coordinates in their original order.
#[derive(Clone, Debug)]
pub struct ConditionalGaussian {
    given: Range<usize>,
    rest_mean: Vec<f64>,
    given_mean: Vec<f64>,
    /// `k₂₁ k₁₁⁻¹`, (rest × given).
    gain: DMatrix<f64>,
    /// `K₂|₁ = k₂₂ − k₂₁ k₁₁⁻¹ k₂₁ᵀ`.
    cov: DMatrix<f64>,
    chol: DMatrix<f64>,
    log_norm: f64,
}

impl ConditionalGaussian {
    /// The conditioning block of coordinates.
    pub fn given(&self) -> Range<usize> {
        self.given.clone()
    }

    /// Dimension of the conditioned (output) block.
    pub fn dim(&self) -> usize {
        self.rest_mean.len()
    }

    /// The gain matrix `k₂₁ k₁₁⁻¹` (rest × given).
    pub fn gain(&self) -> &DMatrix<f64> {
        &self.gain
    }

    /// Eq. 10: `μ₂|₁ = m₂ + k₂₁ k₁₁⁻¹ (x₁ − m₁)`.
    ///
    /// Panics if `x_given` does not have the given block's length.
    pub fn mean_given(&self, x_given: &[f64]) -> Vec<f64> {
        assert_eq!(
            x_given.len(),
            self.given_mean.len(),
            "ConditionalGaussian: given-block length mismatch"
        );
        let dx: Vec<f64> = x_given
            .iter()
            .zip(&self.given_mean)
            .map(|(a, b)| a - b)
            .collect();
        // column by column: the gain is stored column-major
        let n = self.rest_mean.len();
        let mut y = self.rest_mean.clone();
        for (j, dj) in dx.iter().enumerate() {
            let col = &self.gain.as_slice()[j * n..(j + 1) * n];
            for (yi, g) in y.iter_mut().zip(col) {
                *yi += g * dj;
            }
        }
        y
    }

    /// Eq. 11: `K₂|₁ = k₂₂ − k₂₁ k₁₁⁻¹ k₂₁ᵀ` (independent of the given values).
    pub fn cov(&self) -> &DMatrix<f64> {
        &self.cov
    }

    /// One draw from `N(μ₂|₁(x₁), K₂|₁)`.
    pub fn sample_given<R: rand::Rng + ?Sized>(&self, x_given: &[f64], rng: &mut R) -> Vec<f64> {
        let m = self.mean_given(x_given);
        sample_with(&m, &self.chol, rng)
    }

    /// One draw from `N(mean, K₂|₁)` for a conditional mean already computed
    /// by [`Self::mean_given`]: several draws given the same `x₁` then share
    /// one evaluation of eq. 10.
    ///
    /// Panics if `mean` does not have the output block's length.
    pub(crate) fn sample_around<R: rand::Rng + ?Sized>(
        &self,
        mean: &[f64],
        rng: &mut R,
    ) -> Vec<f64> {
        assert_eq!(
            mean.len(),
            self.dim(),
            "ConditionalGaussian::sample_around: dimension mismatch"
        );
        sample_with(mean, &self.chol, rng)
    }

    /// The whitened innovation `L⁻¹(x − mean)` of an output-block value `x`
    /// about a conditional mean from [`Self::mean_given`] (`K₂|₁ = L Lᵀ`).
    ///
    /// Panics if `x` or `mean` does not have the output block's length.
    pub(crate) fn whiten(&self, x: &[f64], mean: &[f64]) -> Vec<f64> {
        assert!(
            x.len() == self.dim() && mean.len() == self.dim(),
            "ConditionalGaussian::whiten: dimension mismatch"
        );
        let mut r: Vec<f64> = x.iter().zip(mean).map(|(a, b)| a - b).collect();
        forward_substitute(&self.chol, &mut r);
        r
    }

    /// `mean + L z` for a whitened innovation `z`: the inverse of
    /// [`Self::whiten`], and with `z ~ N(0, I)` a draw of eq. 11.
    ///
    /// Panics if `z` or `mean` does not have the output block's length.
    pub(crate) fn colour(&self, mean: &[f64], z: &[f64]) -> Vec<f64> {
        let d = self.dim();
        assert!(
            z.len() == d && mean.len() == d,
            "ConditionalGaussian::colour: dimension mismatch"
        );
        let mut y = mean.to_vec();
        for (j, zj) in z.iter().enumerate() {
            let col = &self.chol.as_slice()[j * d..(j + 1) * d];
            for (yi, lij) in y[j..].iter_mut().zip(&col[j..]) {
                *yi += lij * zj;
            }
        }
        y
    }

    /// `log N(x; μ₂|₁(x₁), K₂|₁)` for `x` over the remaining coordinates.
    pub fn log_pdf_given(&self, x: &[f64], x_given: &[f64]) -> f64 {
        assert_eq!(
            x.len(),
            self.dim(),
            "ConditionalGaussian::log_pdf_given: dimension mismatch"
        );
        let m = self.mean_given(x_given);
        let mut r: Vec<f64> = x.iter().zip(&m).map(|(a, b)| a - b).collect();
        forward_substitute(&self.chol, &mut r);
        self.log_norm - 0.5 * r.iter().map(|v| v * v).sum::<f64>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn example() -> Gaussian {
        let cov = DMatrix::from_row_slice(3, 3, &[4.0, 1.2, 0.5, 1.2, 3.0, -0.7, 0.5, -0.7, 2.0]);
        Gaussian::new(vec![1.0, -2.0, 0.5], cov).unwrap()
    }

    #[test]
    fn whitening_and_colouring_are_inverse() {
        let c = example().conditional(0..1).unwrap();
        let mean = c.mean_given(&[0.7]);
        let x = [1.5, -0.25];
        let z = c.whiten(&x, &mean);
        let back = c.colour(&mean, &z);
        for (a, b) in back.iter().zip(&x) {
            assert!((a - b).abs() < 1e-12);
        }
        // ‖z‖² is the Mahalanobis distance under K₂|₁
        let lp = c.log_pdf_given(&x, &[0.7]);
        let top = c.log_pdf_given(&mean, &[0.7]);
        let d2: f64 = z.iter().map(|v| v * v).sum();
        assert!((2.0 * (top - lp) - d2).abs() < 1e-10);
    }

    #[test]
    fn buffered_density_and_shared_mean_draws_match_the_plain_ones() {
        let g = example();
        let mut buf = vec![99.0; 7]; // stale contents must not matter
        for x in [[0.3, -1.0, 2.0], [5.0, 1.0, -3.0]] {
            assert_eq!(g.log_pdf_with(&x, &mut buf), g.log_pdf(&x));
        }
        let c = g.conditional(0..1).unwrap();
        let mean = c.mean_given(&[0.7]);
        let (mut r1, mut r2) = (ChaCha8Rng::seed_from_u64(3), ChaCha8Rng::seed_from_u64(3));
        for _ in 0..5 {
            assert_eq!(
                c.sample_around(&mean, &mut r1),
                c.sample_given(&[0.7], &mut r2)
            );
        }
    }

    #[test]
    fn log_pdf_matches_closed_form() {
        let g = example();
        let x = [0.3, -1.0, 2.0];
        let inv = g.cov().clone().try_inverse().unwrap();
        let dx = nalgebra::DVector::from_vec(vec![x[0] - 1.0, x[1] + 2.0, x[2] - 0.5]);
        let q = (dx.transpose() * inv * &dx)[(0, 0)];
        let want = -0.5 * (3.0 * LN_2PI + g.cov().determinant().ln() + q);
        assert!((g.log_pdf(&x) - want).abs() < 1e-12);
    }

    #[test]
    fn rejects_bad_covariances() {
        let e = Gaussian::new(
            vec![0.0, 0.0],
            DMatrix::from_row_slice(2, 2, &[1.0, 2.0, 2.0, 1.0]),
        )
        .unwrap_err();
        assert!(e.to_string().contains("positive definite"), "{e}");
        let e = Gaussian::new(
            vec![0.0, 0.0],
            DMatrix::from_row_slice(2, 2, &[1.0, 0.5, 0.1, 1.0]),
        )
        .unwrap_err();
        assert!(e.to_string().contains("symmetric"), "{e}");
        assert!(Gaussian::new(vec![0.0], DMatrix::from_element(1, 1, f64::NAN)).is_err());
        assert!(Gaussian::new(vec![0.0, 1.0], DMatrix::identity(3, 3)).is_err());
    }

    #[test]
    fn conditional_matches_joint_over_marginal() {
        // log p(x2 | x1) = log p(x1, x2) − log p(x1), for any x.
        let g = example();
        for given in [0..1, 1..3, 0..2, 2..3] {
            let c = g.conditional(given.clone()).unwrap();
            let m = g.marginal(given.clone()).unwrap();
            let x = [0.7, -2.5, 1.9];
            let xg: Vec<f64> = x[given.clone()].to_vec();
            let xr: Vec<f64> = (0..3)
                .filter(|i| !given.contains(i))
                .map(|i| x[i])
                .collect();
            let lhs = c.log_pdf_given(&xr, &xg);
            let rhs = g.log_pdf(&x) - m.log_pdf(&xg);
            assert!((lhs - rhs).abs() < 1e-12, "{given:?}: {lhs} vs {rhs}");
        }
        // Eq. 11 explicitly for given = {0}: K = k22 − k21 k11⁻¹ k21ᵀ.
        let c = g.conditional(0..1).unwrap();
        let k = g.cov();
        for (a, i) in [1usize, 2].iter().enumerate() {
            for (b, j) in [1usize, 2].iter().enumerate() {
                let want = k[(*i, *j)] - k[(*i, 0)] * k[(*j, 0)] / k[(0, 0)];
                assert!((c.cov()[(a, b)] - want).abs() < 1e-12);
            }
        }
        assert!(g.conditional(0..3).is_err());
        assert!(g.marginal(2..5).is_err());
    }

    #[test]
    fn fit_and_sample_round_trip() {
        let g = example();
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let n = 20000;
        let data: Vec<f64> = (0..n).flat_map(|_| g.sample(&mut rng)).collect();
        let f = Gaussian::fit(&data, 3, 0.0).unwrap();
        for i in 0..3 {
            assert!((f.mean()[i] - g.mean()[i]).abs() < 0.05);
            for j in 0..3 {
                assert!((f.cov()[(i, j)] - g.cov()[(i, j)]).abs() < 0.15);
            }
        }
        // Identical rows: singular without the floor, fine with it.
        let same = vec![1.0; 30];
        assert!(Gaussian::fit(&same, 3, 0.0).is_err());
        let f = Gaussian::fit(&same, 3, 1e-3).unwrap();
        assert!((f.cov()[(0, 0)] - 1e-3).abs() < 1e-15);
        // Conditional samples have the conditional mean.
        let c = g.conditional(1..3).unwrap();
        let xg = [0.0, 1.0];
        let mut acc = 0.0;
        for _ in 0..5000 {
            acc += c.sample_given(&xg, &mut rng)[0];
        }
        assert!((acc / 5000.0 - c.mean_given(&xg)[0]).abs() < 0.06);
    }
}
