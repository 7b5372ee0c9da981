//! Synthetic problems: random ground-truth HMMs and data sampled from them
//! (the benchmarks' and tests' workloads).

use super::GaussianHmm;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// A random "sticky" ground-truth HMM: means `N(0, 4·I)`, covariances
/// `W Wᵀ / D + 0.1 I` with standard-normal `W`, self-transition 0.9 and the rest
/// spread at random over the other states, uniform start.
pub fn random_ground_truth(k: usize, d: usize, seed: u64) -> GaussianHmm {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let normal = rand_distr::StandardNormal;
    let mut transmat = Vec::with_capacity(k);
    for i in 0..k {
        let mut row: Vec<f64> = (0..k).map(|_| rng.gen::<f64>() + 1e-3).collect();
        row[i] = 0.0;
        let s: f64 = row.iter().sum();
        let off = if k > 1 { 0.1 } else { 0.0 };
        let mut row: Vec<f64> = row
            .iter()
            .map(|v| if s > 0.0 { off * v / s } else { 0.0 })
            .collect();
        row[i] = 1.0 - off;
        transmat.push(row);
    }
    let means = (0..k)
        .map(|_| (0..d).map(|_| 2.0 * rng.sample::<f64, _>(normal)).collect())
        .collect();
    let covars = (0..k)
        .map(|_| {
            let w: Vec<f64> = (0..d * d).map(|_| rng.sample::<f64, _>(normal)).collect();
            (0..d)
                .map(|i| {
                    (0..d)
                        .map(|j| {
                            let s: f64 =
                                (0..d).map(|l| w[i * d + l] * w[j * d + l]).sum::<f64>() / d as f64;
                            s + if i == j { 0.1 } else { 0.0 }
                        })
                        .collect()
                })
                .collect()
        })
        .collect();
    GaussianHmm {
        startprob: vec![1.0 / k as f64; k],
        transmat,
        means,
        covars,
    }
}

/// Samples `n` observations in `seqs` sequences (nearly equal lengths);
/// sequence `s` is drawn with the seed `seed · 1000 + s`. Returns the
/// row-major observations and the sequence lengths.
pub fn sample_sequences(
    truth: &GaussianHmm,
    n: usize,
    seqs: usize,
    seed: u64,
) -> (Vec<f64>, Vec<usize>) {
    let mut data = Vec::with_capacity(n * truth.dim());
    let mut lengths = Vec::new();
    for s in 0..seqs {
        let len = n / seqs + usize::from(s < n % seqs);
        if len == 0 {
            continue;
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(1000).wrapping_add(s as u64));
        let (x, _) = truth.sample(len, &mut rng);
        data.extend(x);
        lengths.push(len);
    }
    (data, lengths)
}
