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

use super::kmeans::{assign_step, row_norms, update_step};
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
/// (the steps of [`super::kmeans`], stopping when no assignment changes).
/// Returns the `k × dim` row-major centres and the inertia of the last
/// assignment. A cluster that becomes empty keeps its previous centre.
pub(crate) fn kmeans(
    x: &[f64],
    dim: usize,
    k: usize,
    seed: u64,
    max_iter: usize,
) -> (Vec<f64>, f64) {
    let n = x.len() / dim;
    let xnorm = row_norms(x, dim);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut centres = kmeans_plus_plus(x, dim, k, &mut rng);
    let mut assign = vec![usize::MAX; n];
    let mut inertia = f64::NAN;
    for _ in 0..max_iter {
        let (changed, phi) = assign_step(x, &xnorm, dim, &centres, &mut assign);
        inertia = phi;
        if changed == 0 {
            break;
        }
        update_step(x, dim, &assign, &mut centres);
    }
    (centres, inertia)
}
