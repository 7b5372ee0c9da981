//! Small dense-matrix helpers over plain `f64` slices: the strided GEMM of
//! [`crate::linalg`] (shared with the AAM projection) and numerically careful reductions.

pub(crate) use crate::linalg::{gemm, MatRef};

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
