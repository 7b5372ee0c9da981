//! Shared linear algebra: principal component analysis and a strided GEMM
//! over plain `f64` slices (used by the AAM projection and the HMM engine).
//!
//! PCA is used twice in the paper: for the shape, texture and combined
//! appearance models of the AAM (section 4) and for pathlet space (section 5.1).

use nalgebra::{DMatrix, DVector, SymmetricEigen};
use serde::{Deserialize, Serialize};

/// A fitted principal component analysis.
///
/// With centred data `X` (N × D) and covariance `S = XᵀX / (N − 1)`, the modes
/// are the leading eigenvectors `P` of `S` with eigenvalues `λ`; a vector `x`
/// has parameters `b = Pᵀ(x − x̄)` and is reconstructed as `x ≈ x̄ + P b`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Pca {
    /// Mean vector x̄ (length D).
    pub mean: Vec<f64>,
    /// Modes as rows: `components[m]` is the m-th unit eigenvector (length D).
    pub components: Vec<Vec<f64>>,
    /// Eigenvalue (variance) of each retained mode, descending.
    pub variances: Vec<f64>,
    /// Total variance of the data (sum of all eigenvalues), retained or not.
    pub total_variance: f64,
}

/// Eigen-decomposition of the sample covariance of `data` (rows = samples):
/// returns (mean, eigenvalues descending, eigenvectors as columns, total variance).
/// Uses the N × N Gram matrix when D > N, so that e.g. a texture model with
/// tens of thousands of pixels and a thousand examples stays cheap.
pub(crate) fn covariance_eigen(data: &DMatrix<f64>) -> (DVector<f64>, Vec<f64>, DMatrix<f64>, f64) {
    let (n, d) = data.shape();
    assert!(n >= 1 && d >= 1, "PCA needs data");
    let mean = data.row_mean().transpose();
    let mut x = data.clone();
    for mut r in x.row_iter_mut() {
        r -= mean.transpose();
    }
    let denom = (n.max(2) - 1) as f64;
    let (vals, vecs) = if d <= n {
        let c = (x.transpose() * &x) / denom;
        let e = SymmetricEigen::new(c);
        (e.eigenvalues, e.eigenvectors)
    } else {
        let g = (&x * x.transpose()) / denom;
        let e = SymmetricEigen::new(g);
        // Map Gram eigenvectors u to covariance eigenvectors v = Xᵀu / ‖Xᵀu‖.
        let mut v = x.transpose() * &e.eigenvectors;
        for mut c in v.column_iter_mut() {
            let nrm = c.norm();
            if nrm > 0.0 {
                c /= nrm;
            }
        }
        (e.eigenvalues, v)
    };
    let mut order: Vec<usize> = (0..vals.len()).collect();
    order.sort_by(|&a, &b| {
        vals[b]
            .partial_cmp(&vals[a])
            .unwrap_or(std::cmp::Ordering::Equal)
    });
    let sorted_vals: Vec<f64> = order.iter().map(|&i| vals[i].max(0.0)).collect();
    let sorted_vecs = DMatrix::from_fn(d, order.len(), |r, c| vecs[(r, order[c])]);
    let total = sorted_vals.iter().sum();
    (mean, sorted_vals, sorted_vecs, total)
}

/// Number of leading modes needed to retain `fraction` of the total variance.
pub(crate) fn modes_for_fraction(variances: &[f64], total: f64, fraction: f64) -> usize {
    if total <= 0.0 {
        return 1;
    }
    let mut acc = 0.0;
    for (i, v) in variances.iter().enumerate() {
        acc += v;
        if acc >= fraction * total - 1e-12 * total {
            return i + 1;
        }
    }
    variances.len()
}

impl Pca {
    /// Fits a PCA to `data` (rows = samples), keeping the fewest modes that
    /// retain `fraction` (0–1] of the total variance, capped at `max_modes`.
    pub fn fit(data: &DMatrix<f64>, fraction: f64, max_modes: Option<usize>) -> Pca {
        let (mean, vals, vecs, total) = covariance_eigen(data);
        let mut m = modes_for_fraction(&vals, total, fraction);
        if let Some(cap) = max_modes {
            m = m.min(cap);
        }
        let m = m.max(1).min(vals.len());
        Pca {
            mean: mean.iter().copied().collect(),
            components: (0..m)
                .map(|j| vecs.column(j).iter().copied().collect())
                .collect(),
            variances: vals[..m].to_vec(),
            total_variance: total,
        }
    }
    /// Number of retained modes.
    pub fn n_modes(&self) -> usize {
        self.components.len()
    }
    /// Dimension of the original space.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }
    /// Fraction of the total variance the retained modes explain.
    pub fn variance_retained(&self) -> f64 {
        if self.total_variance > 0.0 {
            self.variances.iter().sum::<f64>() / self.total_variance
        } else {
            1.0
        }
    }
    /// Whitening scales `1/√λ_k` of the retained modes, each variance floored
    /// at 1e-6 of the leading one (a degenerate mode must not blow up to
    /// infinity).
    pub fn whitening(&self) -> Vec<f64> {
        let top = self.variances.first().copied().unwrap_or(0.0).max(1e-300);
        self.variances
            .iter()
            .map(|&v| 1.0 / v.max(1e-6 * top).sqrt())
            .collect()
    }
    /// Parameters `b = Pᵀ(x − x̄)`.
    pub fn project(&self, x: &[f64]) -> Vec<f64> {
        self.components
            .iter()
            .map(|p| {
                p.iter()
                    .zip(x)
                    .zip(&self.mean)
                    .map(|((p, x), m)| p * (x - m))
                    .sum()
            })
            .collect()
    }
    /// Reconstruction `x̄ + P b`.
    pub fn reconstruct(&self, b: &[f64]) -> Vec<f64> {
        let mut x = self.mean.clone();
        self.reconstruct_into(b, &mut x);
        x
    }
    /// Reconstruction `x̄ + P b` into a caller-provided buffer (no allocation).
    pub(crate) fn reconstruct_into(&self, b: &[f64], out: &mut [f64]) {
        out.copy_from_slice(&self.mean);
        for (p, &bi) in self.components.iter().zip(b) {
            if bi != 0.0 {
                for (o, pv) in out.iter_mut().zip(p) {
                    *o += bi * pv;
                }
            }
        }
    }
    /// The modes as a D × M matrix (columns are modes).
    pub(crate) fn basis(&self) -> DMatrix<f64> {
        DMatrix::from_fn(self.dim(), self.n_modes(), |r, c| self.components[c][r])
    }
}

/// A read-only strided matrix: element `(i, j)` is `data[i * rs + j * cs]`.
#[derive(Clone, Copy)]
pub(crate) struct MatRef<'a> {
    pub data: &'a [f64],
    pub rows: usize,
    pub cols: usize,
    pub rs: usize,
    pub cs: usize,
}

impl<'a> MatRef<'a> {
    /// A row-major `rows × cols` matrix.
    pub(crate) fn row_major(data: &'a [f64], rows: usize, cols: usize) -> Self {
        MatRef {
            data,
            rows,
            cols,
            rs: cols,
            cs: 1,
        }
    }
    /// The transpose (swaps the strides; no copy).
    pub fn t(self) -> Self {
        MatRef {
            data: self.data,
            rows: self.cols,
            cols: self.rows,
            rs: self.cs,
            cs: self.rs,
        }
    }
}

/// `C ← α A B + β C` for a row-major `C` (`a.rows × b.cols`, leading dimension
/// `b.cols`). `C` is not read when `β = 0`. Runs `matrixmultiply::dgemm` on
/// the strided operands (no copies for transposes).
pub(crate) fn gemm(alpha: f64, a: MatRef, b: MatRef, beta: f64, c: &mut [f64]) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    assert_eq!(k, b.rows, "gemm: inner dimensions differ");
    assert!(c.len() >= m * n, "gemm: output too small");
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 {
        for v in &mut c[..m * n] {
            *v = if beta == 0.0 { 0.0 } else { *v * beta };
        }
        return;
    }
    a.check();
    b.check();
    // SAFETY: the bounds of A and B were checked above; C is m × n row-major
    // inside `c`; the three slices cannot alias (one is `&mut`).
    unsafe {
        matrixmultiply::dgemm(
            m,
            k,
            n,
            alpha,
            a.data.as_ptr(),
            a.rs as isize,
            a.cs as isize,
            b.data.as_ptr(),
            b.rs as isize,
            b.cs as isize,
            beta,
            c.as_mut_ptr(),
            n as isize,
            1,
        );
    }
}

impl MatRef<'_> {
    /// Panics unless every element lies inside `data`.
    fn check(&self) {
        let last = (self.rows - 1) * self.rs + (self.cols - 1) * self.cs;
        assert!(
            last < self.data.len(),
            "gemm: strided operand exceeds its slice"
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn data(n: usize, d: usize, seed: u64) -> DMatrix<f64> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        // anisotropic: variance of column j is (j+1)^-2 scaled, plus correlation
        let mut m = DMatrix::from_fn(n, d, |_, j| rng.gen_range(-1.0..1.0) / (j + 1) as f64);
        for i in 0..n {
            let a = m[(i, 0)];
            m[(i, d - 1)] += 0.5 * a;
        }
        m
    }

    #[test]
    fn retains_the_variance_it_reports() {
        for &(n, d) in &[(200, 6), (5, 40)] {
            let x = data(n, d, 3);
            let p = Pca::fit(&x, 0.9, None);
            // measured retained variance = variance of projections / total
            let mut proj_var = 0.0;
            let mut tot = 0.0;
            for r in x.row_iter() {
                let v: Vec<f64> = r.iter().copied().collect();
                let b = p.project(&v);
                proj_var += b.iter().map(|b| b * b).sum::<f64>();
                tot += v
                    .iter()
                    .zip(&p.mean)
                    .map(|(a, m)| (a - m).powi(2))
                    .sum::<f64>();
            }
            let measured = proj_var / tot;
            assert!(
                (measured - p.variance_retained()).abs() < 1e-9,
                "{measured} vs {}",
                p.variance_retained()
            );
            assert!(p.variance_retained() >= 0.9 - 1e-12);
            // one fewer mode would not have been enough
            let fewer: f64 = p.variances[..p.n_modes() - 1].iter().sum::<f64>() / p.total_variance;
            assert!(fewer < 0.9);
        }
    }

    #[test]
    fn full_rank_reconstruction_is_exact() {
        let x = data(50, 5, 1);
        let p = Pca::fit(&x, 1.0, None);
        let v: Vec<f64> = x.row(7).iter().copied().collect();
        let r = p.reconstruct(&p.project(&v));
        for (a, b) in v.iter().zip(&r) {
            assert!((a - b).abs() < 1e-10);
        }
    }
}
