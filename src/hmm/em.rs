//! Baum–Welch (EM) for full-covariance Gaussian HMMs over several sequences.
//!
//! E-step: the batched emission kernel, then scaled forward–backward per
//! sequence (sequences in parallel), giving posteriors `γₙₖ`, transition
//! posterior sums `Σₙ ξₙ(i, j)` and the log-likelihood.
//! M-step (closed form): `πₖ ∝ Σₛ γ₁ₖ⁽ˢ⁾`, `Aᵢⱼ ∝ Σₙ ξₙ(i, j)`,
//! `μₖ = Σₙ γₙₖ xₙ / Γₖ`, `Σₖ = Σₙ γₙₖ (xₙ − μₖ)(xₙ − μₖ)ᵀ / Γₖ + min_covar·I`
//! with `Γₖ = Σₙ γₙₖ`. The covariance sums are GEMMs (`YᵀY` with rows
//! `√γₙₖ (xₙ − μₖ)`) over the rows where `γₙₖ > 1e-13` — posteriors are very
//! sparse in high dimension, and skipping the rest changes a sum by at most
//! `1e-13·N` in weight.
//!
//! **Covariance prior** (optional, `FitOptions::covariance_prior = τ > 0`):
//! with `Sₖ` the state's weighted scatter `Σₙ γₙₖ (xₙ − μₖ)(xₙ − μₖ)ᵀ` and
//! `W = Σₖ Sₖ / Σₖ Γₖ` the pooled within-state covariance of this M-step,
//! `Σₖ = (Sₖ + τ W) / (Γₖ + τ) + min_covar·I` — regularised discriminant
//! analysis (Friedman 1989) with a per-state weight `τ / (Γₖ + τ)`: a state
//! with few (or highly redundant) samples borrows the shape shared by all
//! states instead of fitting its sampling noise. `τ = 0` is the ML update.
//! The log-likelihood is then no longer guaranteed to rise every iteration.
//!
//! Degenerate cases: a state whose total responsibility falls below `1e-10`
//! keeps its previous mean and covariance; a transition row with no mass keeps
//! its previous values; a covariance that is not numerically positive definite
//! after the floor gets growing diagonal jitter; so no NaN or inf can enter the
//! model.

use super::dense::{gemm, MatRef};
use super::emission::{self, Compiled};
use super::forward_backward::{self, SeqBuffers};
use super::{kmeans, FitOptions, FitReport, GaussianHmm, Sequences};
use crate::error::{Error, Result};
use nalgebra::DMatrix;
use rayon::prelude::*;
use std::time::Instant;

/// Posteriors at or below this are skipped in the M-step sums.
const PRUNE: f64 = 1e-13;
/// States with less total responsibility than this keep their parameters.
const EMPTY_STATE: f64 = 1e-10;
/// Rows per GEMM block in the covariance sums.
const COV_BLOCK: usize = 1024;
/// Lloyd iterations of the k-means initialisation.
const KMEANS_ITERS: usize = 30;

/// Splits the `N × K` buffers into per-sequence views.
pub(crate) fn split_buffers<'a>(
    spans: &[(usize, usize)],
    k: usize,
    logb: &'a [f64],
    mut e: &'a mut [f64],
    mut alpha: &'a mut [f64],
    mut beta: &'a mut [f64],
) -> Vec<SeqBuffers<'a>> {
    let mut out = Vec::with_capacity(spans.len());
    for &(s, l) in spans {
        let (e1, e2) = e.split_at_mut(l * k);
        let (a1, a2) = alpha.split_at_mut(l * k);
        let (b1, b2) = beta.split_at_mut(l * k);
        out.push(SeqBuffers {
            logb: &logb[s * k..(s + l) * k],
            e: e1,
            alpha: a1,
            beta: b1,
        });
        e = e2;
        alpha = a2;
        beta = b2;
    }
    out
}

/// The initial model: k-means means, pooled covariance + floor, uniform π and A.
/// Also returns the k-means inertia.
fn initial_model(seqs: &Sequences, opts: &FitOptions) -> (GaussianHmm, f64) {
    let (d, k) = (seqs.dim, opts.n_states);
    let n = seqs.n_obs();
    let (centres, inertia) = kmeans::kmeans(seqs.data, d, k, opts.seed, KMEANS_ITERS, opts.n_init);
    let mut mean = vec![0.0; d];
    for row in seqs.data.chunks_exact(d) {
        mean.iter_mut().zip(row).for_each(|(m, x)| *m += x);
    }
    mean.iter_mut().for_each(|m| *m /= n as f64);
    // Pooled covariance (1/(N−1), like numpy.cov) via one GEMM on centred data.
    let mut cen = seqs.data.to_vec();
    for row in cen.chunks_exact_mut(d) {
        row.iter_mut().zip(&mean).for_each(|(x, m)| *x -= m);
    }
    let mut cov = vec![0.0; d * d];
    let c = MatRef::row_major(&cen, n, d);
    gemm(1.0 / (n.max(2) - 1) as f64, c.t(), c, 0.0, &mut cov);
    let floor = opts
        .min_covar
        .max(1e-10 * (0..d).map(|i| cov[i * d + i]).fold(0.0, f64::max))
        .max(1e-300);
    let covm: Vec<Vec<f64>> = (0..d)
        .map(|i| {
            (0..d)
                .map(|j| 0.5 * (cov[i * d + j] + cov[j * d + i]) + if i == j { floor } else { 0.0 })
                .collect()
        })
        .collect();
    let model = GaussianHmm {
        startprob: vec![1.0 / k as f64; k],
        transmat: vec![vec![1.0 / k as f64; k]; k],
        means: centres.chunks_exact(d).map(|c| c.to_vec()).collect(),
        covars: vec![covm; k],
    };
    (model, inertia)
}

/// Baum–Welch; see [`GaussianHmm::fit`].
pub(crate) fn fit(
    seqs: &Sequences,
    opts: &FitOptions,
    progress: &mut dyn FnMut(usize, f64),
) -> Result<(GaussianHmm, FitReport)> {
    let t0 = Instant::now();
    seqs.check()?;
    opts.check()?;
    let k = opts.n_states;
    let n = seqs.n_obs();
    let (mut model, init_inertia) = initial_model(seqs, opts);
    let init_seconds = t0.elapsed().as_secs_f64();
    let spans = seqs.spans();
    let mut logb = vec![0.0; n * k];
    let mut e = vec![0.0; n * k];
    let mut alpha = vec![0.0; n * k];
    let mut beta = vec![0.0; n * k];
    let mut lls = Vec::new();
    let mut converged = false;
    let mut iterations = 0;
    for it in 0..opts.n_iter {
        let c = Compiled::new(&model)?;
        emission::log_densities(&c, seqs.data, &mut logb);
        let results: Vec<(f64, Vec<f64>)> =
            split_buffers(&spans, k, &logb, &mut e, &mut alpha, &mut beta)
                .into_par_iter()
                .map(|b| {
                    let mut xi = vec![0.0; k * k];
                    let ll = forward_backward::forward_backward(&c, b, &mut xi);
                    (ll, xi)
                })
                .collect();
        let mut ll = 0.0;
        let mut xi = vec![0.0; k * k];
        for (l, x) in &results {
            ll += l;
            xi.iter_mut().zip(x).for_each(|(a, b)| *a += b);
        }
        if !ll.is_finite() {
            return Err(Error::invalid(format!(
                "EM iteration {}: the training data have zero probability under the current model",
                it + 1
            )));
        }
        lls.push(ll);
        progress(it, ll);
        m_step(&mut model, seqs, &spans, &alpha, &mut beta, &xi, opts);
        iterations = it + 1;
        if lls.len() >= 2 && lls[lls.len() - 1] - lls[lls.len() - 2] < opts.tol {
            converged = true;
            break;
        }
    }
    let report = FitReport {
        log_likelihoods: lls,
        iterations,
        converged,
        seconds: t0.elapsed().as_secs_f64(),
        init_seconds,
        init_inertia,
    };
    Ok((model, report))
}

/// A state's new mean and covariance.
type StateUpdate = (Vec<f64>, Vec<Vec<f64>>);
/// A state's new mean, weighted scatter `Sₖ` and total responsibility `Γₖ`.
type Scatter = (Vec<f64>, DMatrix<f64>, f64);

/// The M-step. `gamma` is `N × K`; `scratch` (same size) receives its transpose.
fn m_step(
    model: &mut GaussianHmm,
    seqs: &Sequences,
    spans: &[(usize, usize)],
    gamma: &[f64],
    scratch: &mut [f64],
    xi: &[f64],
    opts: &FitOptions,
) {
    let (min_covar, prior) = (opts.min_covar, opts.covariance_prior);
    let (d, k) = (seqs.dim, model.n_states());
    let n = seqs.n_obs();
    // Start probabilities.
    let mut sp = vec![0.0; k];
    for &(s, _) in spans {
        sp.iter_mut()
            .zip(&gamma[s * k..(s + 1) * k])
            .for_each(|(a, b)| *a += b);
    }
    let tot: f64 = sp.iter().sum();
    if tot > 0.0 && tot.is_finite() {
        model.startprob = sp.iter().map(|v| v / tot).collect();
    }
    // Transitions.
    for i in 0..k {
        let row = &xi[i * k..(i + 1) * k];
        let s: f64 = row.iter().sum();
        if s > 0.0 && s.is_finite() {
            model.transmat[i] = row.iter().map(|v| v / s).collect();
        }
    }
    // γ transposed to K × N so each state reads a contiguous column.
    scratch.par_chunks_mut(n).enumerate().for_each(|(s, col)| {
        for (r, v) in col.iter_mut().enumerate() {
            *v = gamma[r * k + s];
        }
    });
    let gt: &[f64] = scratch;
    let x = seqs.data;
    let updates: Vec<Option<Scatter>> = (0..k)
        .into_par_iter()
        .map_init(
            || (Vec::<u32>::new(), vec![0.0; COV_BLOCK * d]),
            |(idx, y), s| {
                let g = &gt[s * n..(s + 1) * n];
                idx.clear();
                idx.extend((0..n as u32).filter(|&r| g[r as usize] > PRUNE));
                let w: f64 = idx.iter().map(|&r| g[r as usize]).sum();
                if w.is_nan() || w <= EMPTY_STATE {
                    return None;
                }
                let mut mean = vec![0.0; d];
                for &r in idx.iter() {
                    let gr = g[r as usize];
                    let row = &x[r as usize * d..(r as usize + 1) * d];
                    mean.iter_mut().zip(row).for_each(|(m, xv)| *m += gr * xv);
                }
                mean.iter_mut().for_each(|m| *m /= w);
                let mut sacc = vec![0.0; d * d];
                for (bi, blk) in idx.chunks(COV_BLOCK).enumerate() {
                    for (yrow, &r) in y.chunks_exact_mut(d).zip(blk) {
                        let sw = g[r as usize].sqrt();
                        let row = &x[r as usize * d..(r as usize + 1) * d];
                        for ((yv, xv), m) in yrow.iter_mut().zip(row).zip(&mean) {
                            *yv = sw * (xv - m);
                        }
                    }
                    let yb = MatRef::row_major(&y[..blk.len() * d], blk.len(), d);
                    gemm(1.0, yb.t(), yb, if bi == 0 { 0.0 } else { 1.0 }, &mut sacc);
                }
                if mean.iter().any(|v| !v.is_finite()) {
                    return None;
                }
                let scatter =
                    DMatrix::from_fn(d, d, |i, j| 0.5 * (sacc[i * d + j] + sacc[j * d + i]));
                Some((mean, scatter, w))
            },
        )
        .collect();
    // Pooled within-state covariance W (only needed with a prior).
    let pooled = (prior > 0.0).then(|| {
        let mut wsum = 0.0;
        let mut acc = DMatrix::zeros(d, d);
        // (a state with a non-finite scatter is skipped: it keeps its old
        // parameters below and must not poison the others)
        for (_, sc, w) in updates
            .iter()
            .flatten()
            .filter(|(_, sc, _)| sc.iter().all(|v| v.is_finite()))
        {
            acc += sc;
            wsum += w;
        }
        acc / wsum
    });
    let finals: Vec<Option<StateUpdate>> = updates
        .into_par_iter()
        .map(|u| {
            let (mean, scatter, w) = u?;
            let mut cov = match &pooled {
                Some(pw) => (scatter + pw * prior) / (w + prior),
                None => scatter / w,
            };
            for i in 0..d {
                cov[(i, i)] += min_covar;
            }
            let cov = make_positive_definite(cov)?;
            Some((
                mean,
                (0..d)
                    .map(|i| (0..d).map(|j| cov[(i, j)]).collect())
                    .collect(),
            ))
        })
        .collect();
    for (s, u) in finals.into_iter().enumerate() {
        if let Some((m, c)) = u {
            model.means[s] = m;
            model.covars[s] = c;
        }
    }
}

/// Adds growing diagonal jitter until the Cholesky factorisation succeeds;
/// `None` if even that fails (the caller then keeps the old covariance).
fn make_positive_definite(mut cov: DMatrix<f64>) -> Option<DMatrix<f64>> {
    if cov.iter().any(|v| !v.is_finite()) {
        return None;
    }
    let d = cov.nrows();
    let scale = (0..d)
        .map(|i| cov[(i, i)].abs())
        .fold(0.0, f64::max)
        .max(1e-300);
    let mut jitter = 1e-12 * scale;
    for _ in 0..40 {
        if super::gaussian::cholesky_lower(&cov).is_some()
            && emission::StateFactor::new(vec![0.0; d], &cov).is_some()
        {
            return Some(cov);
        }
        for i in 0..d {
            cov[(i, i)] += jitter;
        }
        jitter *= 10.0;
    }
    None
}
