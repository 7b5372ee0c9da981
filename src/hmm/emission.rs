//! The batched E-step kernel: the `N × K` matrix of state log-densities.
//!
//! For state `k` with Cholesky factor `Σₖ = Lₖ Lₖᵀ`, the Mahalanobis terms of a
//! block of observations are the squared row norms of `Z = (X − 1μₖᵀ) Lₖ⁻ᵀ`.
//! `Lₖ⁻ᵀ` (a triangular inverse, never a covariance inverse) is formed once per
//! state per model, and each block of rows is centred and multiplied by it as
//! one GEMM, so the `K·N·D²` work runs as matrix–matrix products. Row blocks are
//! processed in parallel (rayon), each thread reusing its own scratch buffers.

use super::dense::{gemm, MatRef};
use super::gaussian::{cholesky_lower, log_norm_from_chol, symmetrise};
use super::GaussianHmm;
use crate::error::{Error, Result};
use nalgebra::DMatrix;
use rayon::prelude::*;

/// Rows per block of the emission kernel.
const BLOCK_ROWS: usize = 512;

/// One state's emission density, in the form the kernel needs.
pub(crate) struct StateFactor {
    pub mean: Vec<f64>,
    /// `Lₖ⁻ᵀ`, row-major `D × D` (upper triangular).
    pub linv_t: Vec<f64>,
    /// `−½ (D ln 2π + ln det Σₖ)`.
    pub log_norm: f64,
}

impl StateFactor {
    /// Factorises a covariance; `None` if it is not positive definite.
    pub fn new(mean: Vec<f64>, cov: &DMatrix<f64>) -> Option<StateFactor> {
        let mut c = cov.clone();
        symmetrise(&mut c);
        let chol = cholesky_lower(&c)?;
        let d = chol.nrows();
        let linv = chol.solve_lower_triangular(&DMatrix::identity(d, d))?;
        if linv.iter().any(|v| !v.is_finite()) {
            return None;
        }
        // nalgebra is column-major, so L⁻¹'s storage is L⁻ᵀ in row-major order.
        let linv_t = linv.as_slice().to_vec();
        let log_norm = log_norm_from_chol(&chol);
        Some(StateFactor {
            mean,
            linv_t,
            log_norm,
        })
    }
}

/// A validated model in computational form: factorised states, row-major
/// transition matrices and their logarithms.
pub(crate) struct Compiled {
    pub k: usize,
    pub d: usize,
    pub start: Vec<f64>,
    pub log_start: Vec<f64>,
    /// `A[i, j] = P(q_{n+1} = j | q_n = i)`, row-major.
    pub trans: Vec<f64>,
    /// `A` with entries below `TINY` set to 0 (for the scaled recursions).
    pub trans_ftz: Vec<f64>,
    /// `ln Aᵀ`, row-major (row `j` holds `ln A[·, j]`), for Viterbi.
    pub log_trans_t: Vec<f64>,
    /// `ln A`, row-major.
    pub log_trans: Vec<f64>,
    pub states: Vec<StateFactor>,
}

impl Compiled {
    /// Factorises every state of `hmm`; errors if a covariance is not positive definite.
    pub fn new(hmm: &GaussianHmm) -> Result<Compiled> {
        let k = hmm.n_states();
        let d = hmm.dim();
        let mut states = Vec::with_capacity(k);
        for s in 0..k {
            let cov = hmm.cov_matrix(s);
            let f = StateFactor::new(hmm.means[s].clone(), &cov)
                .ok_or_else(|| Error::invalid(format!("covars[{s}] is not positive definite")))?;
            states.push(f);
        }
        let trans: Vec<f64> = hmm.transmat.iter().flatten().copied().collect();
        let log_trans: Vec<f64> = trans.iter().map(|v| v.ln()).collect();
        let tiny = super::forward_backward::TINY;
        let trans_ftz: Vec<f64> = trans
            .iter()
            .map(|&v| if v < tiny { 0.0 } else { v })
            .collect();
        let mut log_trans_t = vec![0.0; k * k];
        for i in 0..k {
            for j in 0..k {
                log_trans_t[j * k + i] = log_trans[i * k + j];
            }
        }
        Ok(Compiled {
            k,
            d,
            start: hmm.startprob.clone(),
            log_start: hmm.startprob.iter().map(|v| v.ln()).collect(),
            trans,
            trans_ftz,
            log_trans_t,
            log_trans,
            states,
        })
    }
}

/// Fills `out` (`N × K`, row-major) with `ln N(xₙ; μₖ, Σₖ)` for the `N × D`
/// row-major observations `x`.
pub(crate) fn log_densities(c: &Compiled, x: &[f64], out: &mut [f64]) {
    let (k, d) = (c.k, c.d);
    let n = x.len() / d;
    assert_eq!(out.len(), n * k);
    out.par_chunks_mut(BLOCK_ROWS * k)
        .enumerate()
        .for_each_init(
            || (vec![0.0; BLOCK_ROWS * d], vec![0.0; BLOCK_ROWS * d]),
            |(cen, z), (blk, out_blk)| {
                let r0 = blk * BLOCK_ROWS;
                let rows = out_blk.len() / k;
                let xb = &x[r0 * d..(r0 + rows) * d];
                for (s, st) in c.states.iter().enumerate() {
                    // Centre the block on μₖ, then Z = (X − μₖ) Lₖ⁻ᵀ in one GEMM.
                    for (crow, xrow) in cen.chunks_exact_mut(d).zip(xb.chunks_exact(d)) {
                        for ((cv, xv), mv) in crow.iter_mut().zip(xrow).zip(&st.mean) {
                            *cv = xv - mv;
                        }
                    }
                    gemm(
                        1.0,
                        MatRef::row_major(&cen[..rows * d], rows, d),
                        MatRef::row_major(&st.linv_t, d, d),
                        0.0,
                        &mut z[..rows * d],
                    );
                    for (r, zrow) in z[..rows * d].chunks_exact(d).enumerate() {
                        let q: f64 = zrow.iter().map(|v| v * v).sum();
                        out_blk[r * k + s] = st.log_norm - 0.5 * q;
                    }
                }
            },
        );
}

/// The arithmetic lower bound on one EM iteration's floating-point work, as
/// used for the GFLOP/s figures of `jphmm bench hmm`: `KND²` for the
/// Mahalanobis terms (a triangular solve, `D²/2` multiply–adds per row and
/// state), `KND²` for the covariance sums (a symmetric rank update), `6NK²`
/// for forward, backward and the ξ sums, `4NKD` for centring and the means.
/// About 5.6e10 for workload A (K = 80, D = 60, N = 88,000).
pub fn nominal_flops_per_iteration(n: usize, k: usize, d: usize) -> f64 {
    let (n, k, d) = (n as f64, k as f64, d as f64);
    2.0 * k * n * d * d + 6.0 * n * k * k + 4.0 * n * k * d
}
