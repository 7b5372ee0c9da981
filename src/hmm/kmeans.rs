//! k-means for the initial state means of [`super::GaussianHmm::fit`] (as
//! hmmlearn initialises from scikit-learn's `KMeans`): greedy k-means++
//! seeding, Lloyd iterations, and `n_init` restarts keeping the lowest inertia.
//!
//! **Objective.** The inertia of centres `C = {c₁ … c_K}` on points `x₁ … x_N`
//! is `φ(C) = Σₙ minₖ ‖xₙ − cₖ‖²`; Lloyd's iterations (assign each point to its
//! nearest centre, move each centre to the mean of its points) never increase
//! it, but stop at a local minimum that depends on the seeding.
//!
//! **k-means++ seeding** (Arthur & Vassilvitskii, "k-means++: the advantages of
//! careful seeding", SODA 2007): the first centre is a point drawn uniformly;
//! each next centre is a point drawn with probability `D(x)² / φ`, where `D(x)`
//! is the distance from `x` to its nearest centre chosen so far and `φ = Σ D²`
//! the current potential. This alone is `O(log K)`-competitive in expectation.
//!
//! **Greedy variant** (the one scikit-learn implements, `sklearn.cluster.
//! kmeans_plusplus`, following section 4 of Arthur & Vassilvitskii): for each
//! new centre, draw `L = 2 + ⌊ln K⌋` candidates with the `D²` weighting and keep
//! the candidate `y` that lowers the potential most, i.e. that minimises
//! `Σₙ min(D(xₙ)², ‖xₙ − y‖²)`. Candidates are drawn by inverse transform
//! sampling: `u·φ` with `u ~ U[0, 1)` located in the running sum of `D²` (the
//! first index whose running sum reaches it, as `numpy.searchsorted`).
//!
//! **Lloyd's iterations** stop when no assignment changes, when the centres
//! move by at most `1e-4` times the mean per-feature variance of the data in
//! total squared distance (scikit-learn's `tol`), or after `max_iter`.
//!
//! **Restarts.** The seeding and Lloyd's iterations are run `n_init` times (as
//! scikit-learn's `n_init`, 10 in hmmlearn) and the centres of lowest inertia
//! are kept (the first on ties). Restart `r` draws from stream `r` of a
//! ChaCha8 generator seeded by `seed`, so a run's centres depend only on the
//! seed and `n_init`.
//!
//! Distances are computed in blocks as `‖x‖² + ‖c‖² − 2 X Cᵀ` (one GEMM per
//! block, clamped at 0). Results depend only on the seed, not on the number
//! of threads: parallel work is split into fixed blocks and combined in block
//! order.

use super::dense::{gemm, MatRef};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

const BLOCK_ROWS: usize = 1024;

/// Squared norms `‖xₙ‖²` of the rows.
pub(super) fn row_norms(x: &[f64], dim: usize) -> Vec<f64> {
    x.chunks_exact(dim)
        .map(|r| r.iter().map(|v| v * v).sum())
        .collect()
}

/// Squared distances of every row of `x` to each of the `m` row-major
/// `points` (`N × m`, row-major), by blocks of one GEMM each.
fn squared_distances(x: &[f64], xnorm: &[f64], dim: usize, points: &[f64]) -> Vec<f64> {
    let m = points.len() / dim;
    let pnorm = row_norms(points, dim);
    let mut out = vec![0.0; xnorm.len() * m];
    out.par_chunks_mut(BLOCK_ROWS * m)
        .enumerate()
        .for_each(|(b, o)| {
            let r0 = b * BLOCK_ROWS;
            let rows = o.len() / m;
            gemm(
                -2.0,
                MatRef::row_major(&x[r0 * dim..(r0 + rows) * dim], rows, dim),
                MatRef::row_major(points, m, dim).t(),
                0.0,
                o,
            );
            for (r, row) in o.chunks_exact_mut(m).enumerate() {
                for (v, pn) in row.iter_mut().zip(&pnorm) {
                    *v = (*v + xnorm[r0 + r] + pn).max(0.0);
                }
            }
        });
    out
}

/// Sum in fixed blocks combined in block order (independent of the threads).
fn block_sum(v: &[f64]) -> f64 {
    let parts: Vec<f64> = v
        .par_chunks(BLOCK_ROWS)
        .map(|c| c.iter().sum::<f64>())
        .collect();
    parts.iter().sum()
}

/// Greedy k-means++ seeding (see the module docs): `k × dim` row-major centres
/// drawn from the rows of `x`. When the potential is 0 (every point coincides
/// with a centre: identical rows, or more clusters than distinct points) the
/// candidates are drawn uniformly instead.
pub(crate) fn greedy_kmeans_plus_plus(
    x: &[f64],
    xnorm: &[f64],
    dim: usize,
    k: usize,
    rng: &mut ChaCha8Rng,
) -> Vec<f64> {
    let n = xnorm.len();
    let trials = 2 + (k as f64).ln().floor() as usize;
    let mut centres = Vec::with_capacity(k * dim);
    let first = rng.gen_range(0..n);
    centres.extend_from_slice(&x[first * dim..(first + 1) * dim]);
    let mut d2 = squared_distances(x, xnorm, dim, &centres);
    let mut pot = block_sum(&d2);
    let mut cum = vec![0.0; n];
    for _ in 1..k {
        let candidates: Vec<usize> = if pot > 0.0 && pot.is_finite() {
            let mut acc = 0.0;
            for (c, v) in cum.iter_mut().zip(&d2) {
                acc += v;
                *c = acc;
            }
            (0..trials)
                .map(|_| {
                    let target = rng.gen::<f64>() * pot;
                    cum.partition_point(|&c| c < target).min(n - 1)
                })
                .collect()
        } else {
            (0..trials).map(|_| rng.gen_range(0..n)).collect()
        };
        let cand: Vec<f64> = candidates
            .iter()
            .flat_map(|&i| x[i * dim..(i + 1) * dim].iter().copied())
            .collect();
        let dc = squared_distances(x, xnorm, dim, &cand);
        // Potential after adding each candidate, by fixed blocks.
        let parts: Vec<Vec<f64>> = d2
            .par_chunks(BLOCK_ROWS)
            .zip(dc.par_chunks(BLOCK_ROWS * trials))
            .map(|(d, c)| {
                let mut s = vec![0.0; trials];
                for (dv, row) in d.iter().zip(c.chunks_exact(trials)) {
                    for (sv, cv) in s.iter_mut().zip(row) {
                        *sv += dv.min(*cv);
                    }
                }
                s
            })
            .collect();
        let mut pots = vec![0.0; trials];
        for p in &parts {
            pots.iter_mut().zip(p).for_each(|(a, b)| *a += b);
        }
        let mut best = 0;
        for (t, p) in pots.iter().enumerate() {
            if *p < pots[best] {
                best = t;
            }
        }
        pot = pots[best];
        for (dv, row) in d2.iter_mut().zip(dc.chunks_exact(trials)) {
            *dv = dv.min(row[best]);
        }
        centres.extend_from_slice(&cand[best * dim..(best + 1) * dim]);
    }
    centres
}

/// Assigns every row to its nearest centre (lowest index on ties); returns
/// how many assignments changed and the inertia `Σₙ minₖ ‖xₙ − cₖ‖²`.
pub(super) fn assign_step(
    x: &[f64],
    xnorm: &[f64],
    dim: usize,
    centres: &[f64],
    assign: &mut [usize],
) -> (usize, f64) {
    let k = centres.len() / dim;
    let norms = row_norms(centres, dim);
    let parts: Vec<(usize, f64)> = assign
        .par_chunks_mut(BLOCK_ROWS)
        .enumerate()
        .map_init(
            || vec![0.0; BLOCK_ROWS * k],
            |g, (b, a)| {
                let r0 = b * BLOCK_ROWS;
                let rows = a.len();
                gemm(
                    1.0,
                    MatRef::row_major(&x[r0 * dim..(r0 + rows) * dim], rows, dim),
                    MatRef::row_major(centres, k, dim).t(),
                    0.0,
                    &mut g[..rows * k],
                );
                let mut ch = 0;
                let mut inertia = 0.0;
                for (r, av) in a.iter_mut().enumerate() {
                    let row = &g[r * k..(r + 1) * k];
                    let mut best = 0;
                    let mut bv = f64::INFINITY;
                    for (c, (gv, nv)) in row.iter().zip(&norms).enumerate() {
                        let v = nv - 2.0 * gv;
                        if v < bv {
                            bv = v;
                            best = c;
                        }
                    }
                    inertia += (bv + xnorm[r0 + r]).max(0.0);
                    if *av != best {
                        *av = best;
                        ch += 1;
                    }
                }
                (ch, inertia)
            },
        )
        .collect();
    parts
        .iter()
        .fold((0, 0.0), |(c, s), (pc, ps)| (c + pc, s + ps))
}

/// Moves each centre to the mean of its points (per-block sums combined in
/// block order); a cluster left empty keeps its centre.
pub(super) fn update_step(x: &[f64], dim: usize, assign: &[usize], centres: &mut [f64]) {
    let k = centres.len() / dim;
    let partial: Vec<(Vec<f64>, Vec<usize>)> = assign
        .par_chunks(BLOCK_ROWS)
        .enumerate()
        .map(|(b, a)| {
            let mut s = vec![0.0; k * dim];
            let mut cnt = vec![0usize; k];
            for (r, &c) in a.iter().enumerate() {
                let row = &x[(b * BLOCK_ROWS + r) * dim..(b * BLOCK_ROWS + r + 1) * dim];
                for (sv, xv) in s[c * dim..(c + 1) * dim].iter_mut().zip(row) {
                    *sv += xv;
                }
                cnt[c] += 1;
            }
            (s, cnt)
        })
        .collect();
    let mut sum = vec![0.0; k * dim];
    let mut cnt = vec![0usize; k];
    for (s, c) in partial {
        sum.iter_mut().zip(&s).for_each(|(a, b)| *a += b);
        cnt.iter_mut().zip(&c).for_each(|(a, b)| *a += b);
    }
    for c in 0..k {
        if cnt[c] > 0 {
            for i in 0..dim {
                centres[c * dim + i] = sum[c * dim + i] / cnt[c] as f64;
            }
        }
    }
}

/// One run: greedy k-means++ seeding, then up to `max_iter` Lloyd iterations,
/// stopping when no assignment changes or when the centres move by at most
/// `tol` in total squared distance (`Σₖ ‖cₖ′ − cₖ‖²`, scikit-learn's rule).
/// Returns the centres and their inertia.
fn lloyd(
    x: &[f64],
    xnorm: &[f64],
    dim: usize,
    k: usize,
    max_iter: usize,
    tol: f64,
    rng: &mut ChaCha8Rng,
) -> (Vec<f64>, f64) {
    let n = xnorm.len();
    let mut centres = greedy_kmeans_plus_plus(x, xnorm, dim, k, rng);
    let mut assign = vec![usize::MAX; n];
    let mut previous = centres.clone();
    for _ in 0..max_iter {
        let (changed, inertia) = assign_step(x, xnorm, dim, &centres, &mut assign);
        if changed == 0 {
            return (centres, inertia);
        }
        previous.copy_from_slice(&centres);
        update_step(x, dim, &assign, &mut centres);
        let shift: f64 = centres
            .iter()
            .zip(&previous)
            .map(|(a, b)| (a - b) * (a - b))
            .sum();
        if shift <= tol {
            break;
        }
    }
    let (_, inertia) = assign_step(x, xnorm, dim, &centres, &mut assign);
    (centres, inertia)
}

/// Lloyd's stopping tolerance on the total squared centre shift: `1e-4` times
/// the mean per-feature variance of the data (scikit-learn's `tol=1e-4`).
fn shift_tolerance(x: &[f64], dim: usize) -> f64 {
    let n = (x.len() / dim).max(1) as f64;
    let mut mean = vec![0.0; dim];
    for r in x.chunks_exact(dim) {
        mean.iter_mut().zip(r).for_each(|(m, v)| *m += v / n);
    }
    let mut var = 0.0;
    for r in x.chunks_exact(dim) {
        var += r
            .iter()
            .zip(&mean)
            .map(|(v, m)| (v - m) * (v - m))
            .sum::<f64>();
    }
    1e-4 * var / (n * dim as f64)
}

/// k-means with `n_init` restarts (at least one) of greedy k-means++ seeding
/// and up to `max_iter` Lloyd iterations (see [`lloyd`]); returns the
/// `k × dim` row-major centres of lowest inertia and that inertia.
pub(crate) fn kmeans(
    x: &[f64],
    dim: usize,
    k: usize,
    seed: u64,
    max_iter: usize,
    n_init: usize,
) -> (Vec<f64>, f64) {
    let xnorm = row_norms(x, dim);
    let tol = shift_tolerance(x, dim);
    let mut best: Option<(Vec<f64>, f64)> = None;
    for r in 0..n_init.max(1) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(r as u64);
        let (c, inertia) = lloyd(x, &xnorm, dim, k, max_iter, tol, &mut rng);
        if best.as_ref().map_or(true, |(_, b)| inertia < *b) {
            best = Some((c, inertia));
        }
    }
    best.expect("at least one k-means run")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Inertia of `centres` computed directly.
    fn inertia(x: &[f64], dim: usize, centres: &[f64]) -> f64 {
        x.chunks_exact(dim)
            .map(|r| {
                centres
                    .chunks_exact(dim)
                    .map(|c| r.iter().zip(c).map(|(a, b)| (a - b) * (a - b)).sum::<f64>())
                    .fold(f64::INFINITY, f64::min)
            })
            .sum()
    }

    #[test]
    fn finds_separated_clusters_and_survives_degenerate_input() {
        // Three tight clusters at 0, 10, 20 on the line.
        let mut x = Vec::new();
        for c in [0.0, 10.0, 20.0] {
            for i in 0..50 {
                x.push(c + (i as f64 - 25.0) * 0.01);
                x.push(-c);
            }
        }
        let (cen, phi) = kmeans(&x, 2, 3, 7, 50, 1);
        let mut firsts: Vec<f64> = cen.chunks(2).map(|c| c[0]).collect();
        firsts.sort_by(|a, b| a.partial_cmp(b).unwrap());
        for (got, want) in firsts.iter().zip([0.0, 10.0, 20.0]) {
            assert!((got - want).abs() < 0.05, "{firsts:?}");
        }
        assert!((phi - inertia(&x, 2, &cen)).abs() < 1e-9 * (1.0 + phi));
        // Same seed, same answer.
        assert_eq!(cen, kmeans(&x, 2, 3, 7, 50, 1).0);
        // Identical rows and K > N: finite, no panic.
        let same = vec![3.0; 8];
        let (cen, phi) = kmeans(&same, 2, 6, 1, 10, 3);
        assert_eq!(cen.len(), 12);
        assert!(cen.iter().all(|v| *v == 3.0));
        assert_eq!(phi, 0.0);
    }

    #[test]
    fn greedy_seeding_picks_the_candidate_that_lowers_the_potential_most() {
        // Points on a line; after the first centre, every candidate the
        // seeding could have drawn is scored, and the one kept must have the
        // lowest resulting potential among the L drawn (so its potential is
        // at most the mean over D²-weighted draws).
        let x: Vec<f64> = (0..200).map(|i| ((i * 37) % 101) as f64).collect();
        let xnorm = row_norms(&x, 1);
        let k = 5;
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let c = greedy_kmeans_plus_plus(&x, &xnorm, 1, k, &mut rng);
        assert_eq!(c.len(), k);
        // Every centre is a data point, all distinct here.
        for v in &c {
            assert!(x.contains(v));
        }
        let mut s = c.clone();
        s.sort_by(f64::total_cmp);
        s.dedup();
        assert_eq!(s.len(), k);
        // Replaying the draws: the kept centre of step 2 beats the other candidates.
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let first = rng.gen_range(0..x.len());
        assert_eq!(c[0], x[first]);
        let d2: Vec<f64> = x.iter().map(|v| (v - c[0]).powi(2)).collect();
        let pot: f64 = d2.iter().sum();
        let mut cum = Vec::new();
        let mut acc = 0.0;
        for v in &d2 {
            acc += v;
            cum.push(acc);
        }
        let trials = 2 + (k as f64).ln().floor() as usize;
        let pots: Vec<f64> = (0..trials)
            .map(|_| {
                let t = rng.gen::<f64>() * pot;
                let i = cum.partition_point(|&c| c < t).min(x.len() - 1);
                x.iter()
                    .zip(&d2)
                    .map(|(v, d)| d.min((v - x[i]).powi(2)))
                    .sum::<f64>()
            })
            .collect();
        let kept: f64 = x
            .iter()
            .zip(&d2)
            .map(|(v, d)| d.min((v - c[1]).powi(2)))
            .sum();
        let lowest = pots.iter().copied().fold(f64::INFINITY, f64::min);
        assert!((kept - lowest).abs() < 1e-9, "{kept} vs {pots:?}");
    }

    #[test]
    fn restarts_keep_the_lowest_inertia() {
        // Two well-separated pairs of overlapping blobs: single runs differ,
        // and the best of several restarts is no worse than any one of them.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let mut x = Vec::new();
        for (cx, cy) in [(0.0, 0.0), (1.5, 0.0), (8.0, 8.0), (8.0, 9.5), (-6.0, 7.0)] {
            for _ in 0..40 {
                x.push(cx + rng.gen::<f64>() - 0.5);
                x.push(cy + rng.gen::<f64>() - 0.5);
            }
        }
        let n_init = 6;
        let (best, phi) = kmeans(&x, 2, 5, 2, 100, n_init);
        assert!((phi - inertia(&x, 2, &best)).abs() < 1e-9 * phi);
        let xnorm = row_norms(&x, 2);
        let tol = shift_tolerance(&x, 2);
        for r in 0..n_init {
            let mut rng = ChaCha8Rng::seed_from_u64(2);
            rng.set_stream(r as u64);
            let (_, one) = lloyd(&x, &xnorm, 2, 5, 100, tol, &mut rng);
            assert!(phi <= one, "restart {r}: {one} < kept {phi}");
        }
        // Restart 0 alone is the n_init = 1 run.
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        rng.set_stream(0);
        assert_eq!(
            lloyd(&x, &xnorm, 2, 5, 100, tol, &mut rng).0,
            kmeans(&x, 2, 5, 2, 100, 1).0
        );
    }
}
