//! Small dense-matrix helpers over plain `f64` slices: a strided GEMM
//! (`matrixmultiply`, the backend nalgebra uses) and numerically careful reductions.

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
    pub fn row_major(data: &'a [f64], rows: usize, cols: usize) -> Self {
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

/// `ln Σ exp(vᵢ)`, stable; `−∞` for an empty slice or all `−∞`.
pub(crate) fn log_sum_exp(v: &[f64]) -> f64 {
    let m = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if m == f64::NEG_INFINITY {
        return m;
    }
    m + v.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gemm_with_transposes() {
        // A = [[1,2,3],[4,5,6]] (2×3), B = Aᵀ.
        let a = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let ar = MatRef::row_major(&a, 2, 3);
        let mut c = [f64::NAN; 4];
        gemm(1.0, ar, ar.t(), 0.0, &mut c);
        assert_eq!(c, [14.0, 32.0, 32.0, 77.0]);
        let mut c9 = [1.0; 9];
        gemm(2.0, ar.t(), ar, 1.0, &mut c9);
        assert_eq!(c9[0], 1.0 + 2.0 * 17.0);
        assert_eq!(c9[5], 1.0 + 2.0 * (2.0 * 3.0 + 5.0 * 6.0));
        assert!((log_sum_exp(&[1000.0, 1000.0]) - (1000.0 + 2f64.ln())).abs() < 1e-12);
        assert_eq!(log_sum_exp(&[f64::NEG_INFINITY]), f64::NEG_INFINITY);
    }
}
