//! The single-run k-means initialisation: one plain k-means++ seeding
//! (Arthur & Vassilvitskii 2007: each next centre drawn with probability
//! `D(x)² / Σ D²`), then Lloyd iterations until no assignment changes.
//!
//! This is [`super::Seeding::Single`], the initialisation the behaviour
//! models train with (see [`crate::models`]): their tests and measurements
//! were made with it. The engine's default (`jphmm hmm fit`) is
//! [`super::Seeding::Greedy`]: greedy seeding and restarts.
//!
//! Distances are computed in blocks as `‖c‖² − 2 X Cᵀ` (one GEMM per block).
//! Results depend only on the seed, not on the number of threads.

use super::dense::{gemm, MatRef};
use rand::Rng;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

const BLOCK_ROWS: usize = 1024;

/// Squared Euclidean distance.
#[inline]
fn dist2(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum()
}

/// k-means++ seeding: the first centre uniformly, each next one with
/// probability proportional to the squared distance to the nearest centre
/// chosen so far (uniformly if every point coincides with a centre, e.g.
/// identical rows or more clusters than distinct points).
fn kmeans_plus_plus(x: &[f64], dim: usize, k: usize, rng: &mut ChaCha8Rng) -> Vec<f64> {
    let n = x.len() / dim;
    let mut centres = Vec::with_capacity(k * dim);
    let first = rng.gen_range(0..n);
    centres.extend_from_slice(&x[first * dim..(first + 1) * dim]);
    let mut d2: Vec<f64> = vec![f64::INFINITY; n];
    for c in 1..=k {
        let newest = &centres[(c - 1) * dim..c * dim].to_vec();
        d2.par_chunks_mut(BLOCK_ROWS)
            .enumerate()
            .for_each(|(b, chunk)| {
                for (i, v) in chunk.iter_mut().enumerate() {
                    let r = b * BLOCK_ROWS + i;
                    let d = dist2(&x[r * dim..(r + 1) * dim], newest);
                    if d < *v {
                        *v = d;
                    }
                }
            });
        if c == k {
            break;
        }
        let total: f64 = d2.iter().sum();
        let pick = if total > 0.0 && total.is_finite() {
            let target = rng.gen::<f64>() * total;
            let mut acc = 0.0;
            let mut idx = n - 1;
            for (i, v) in d2.iter().enumerate() {
                acc += v;
                if acc > target {
                    idx = i;
                    break;
                }
            }
            idx
        } else {
            rng.gen_range(0..n)
        };
        centres.extend_from_slice(&x[pick * dim..(pick + 1) * dim]);
    }
    centres
}

/// k-means: one k-means++ seeding, then up to `max_iter` Lloyd iterations
/// (stopping when no assignment changes). Returns the `k × dim` row-major
/// centres and the inertia of the last assignment. A cluster that becomes
/// empty keeps its previous centre.
pub(crate) fn kmeans(
    x: &[f64],
    dim: usize,
    k: usize,
    seed: u64,
    max_iter: usize,
) -> (Vec<f64>, f64) {
    let n = x.len() / dim;
    let xnorm: Vec<f64> = x
        .chunks_exact(dim)
        .map(|r| r.iter().map(|v| v * v).sum())
        .collect();
    let mut inertia = f64::NAN;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut centres = kmeans_plus_plus(x, dim, k, &mut rng);
    let mut assign = vec![usize::MAX; n];
    for _ in 0..max_iter {
        let norms: Vec<f64> = centres
            .chunks_exact(dim)
            .map(|c| c.iter().map(|v| v * v).sum())
            .collect();
        let cref = &centres;
        // Assignment step, per block; count the changes.
        let (changed, phi): (usize, f64) = assign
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
                        MatRef::row_major(cref, k, dim).t(),
                        0.0,
                        &mut g[..rows * k],
                    );
                    let mut ch = 0;
                    let mut phi = 0.0;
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
                        phi += (bv + xnorm[r0 + r]).max(0.0);
                        if *av != best {
                            *av = best;
                            ch += 1;
                        }
                    }
                    (ch, phi)
                },
            )
            .collect::<Vec<_>>()
            .into_iter()
            .fold((0, 0.0), |(c, p), (ch, ph)| (c + ch, p + ph));
        inertia = phi;
        if changed == 0 {
            break;
        }
        // Update step: per-block sums combined in block order (deterministic).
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
    (centres, inertia)
}
