//! The reconstruction-residual autoregression: its statistics are recovered
//! from a known process, and its draws reproduce them.
#![allow(clippy::needless_range_loop)] // indices name matrix entries, as in the maths

use jphmm::models::residual::{is_stationary, ResidualVar, VAR_ORDER};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// Three columns, each its own AR(2), with correlated innovations `e = L z`.
const PHI: [[f64; 2]; 3] = [[0.5, 0.2], [-0.3, 0.1], [1.2, -0.5]];
const L: [[f64; 3]; 3] = [[1.0, 0.0, 0.0], [0.6, 0.8, 0.0], [-0.3, 0.2, 0.5]];
const MEAN: [f64; 3] = [0.1, -2.0, 0.0];

fn simulate(n: usize, seed: u64) -> Vec<f64> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut y = vec![[0.0; 3]; n + 200];
    for t in 2..y.len() {
        let z: [f64; 3] = std::array::from_fn(|_| StandardNormal.sample(&mut rng));
        for j in 0..3 {
            let e: f64 = (0..3).map(|c| L[j][c] * z[c]).sum();
            y[t][j] = PHI[j][0] * y[t - 1][j] + PHI[j][1] * y[t - 2][j] + e;
        }
    }
    y[200..]
        .iter()
        .flat_map(|r| (0..3).map(|j| r[j] + MEAN[j]).collect::<Vec<_>>())
        .collect()
}

/// Autocorrelations at lags 1 and 2 of an AR(2): `ρ1 = φ1/(1 − φ2)`, `ρ2 = φ1ρ1 + φ2`.
fn true_acf(phi: [f64; 2]) -> [f64; 2] {
    let r1 = phi[0] / (1.0 - phi[1]);
    [r1, phi[0] * r1 + phi[1]]
}

/// Stationary variance of an AR(2) with innovation variance `s2`.
fn true_var(phi: [f64; 2], s2: f64) -> f64 {
    let [r1, r2] = true_acf(phi);
    s2 / (1.0 - phi[0] * r1 - phi[1] * r2)
}

fn column(x: &[f64], j: usize) -> Vec<f64> {
    x.chunks(3).map(|r| r[j]).collect()
}

fn acf(x: &[f64], lag: usize) -> f64 {
    let n = x.len();
    let m = x.iter().sum::<f64>() / n as f64;
    let v: f64 = x.iter().map(|a| (a - m).powi(2)).sum();
    (0..n - lag)
        .map(|t| (x[t] - m) * (x[t + lag] - m))
        .sum::<f64>()
        / v
}

fn var(x: &[f64]) -> f64 {
    let m = x.iter().sum::<f64>() / x.len() as f64;
    x.iter().map(|a| (a - m).powi(2)).sum::<f64>() / x.len() as f64
}

#[test]
fn a_known_var_process_is_recovered() {
    let x = simulate(40_000, 1);
    let v = ResidualVar::fit(&x, 3, VAR_ORDER).unwrap();
    for j in 0..3 {
        for k in 0..2 {
            assert!(
                (v.coef[j][k] - PHI[j][k]).abs() < 0.03,
                "column {j} lag {}: φ = {} vs {}",
                k + 1,
                v.coef[j][k],
                PHI[j][k]
            );
        }
        assert!((v.mean[j] - MEAN[j]).abs() < 0.1, "mean {j}: {}", v.mean[j]);
        let s2: f64 = L[j].iter().map(|a| a * a).sum();
        let want = true_var(PHI[j], s2);
        assert!(
            (v.variance[j] / want - 1.0).abs() < 0.08,
            "variance {j}: {} vs {want}",
            v.variance[j]
        );
    }
    // innovation covariance Σ_e = L Lᵀ, from its stored Cholesky factor
    let lh = &v.innovation_chol;
    for r in 0..3 {
        for c in 0..=r {
            let got: f64 = (0..=c).map(|k| lh[r][k] * lh[c][k]).sum();
            let want: f64 = (0..3).map(|k| L[r][k] * L[c][k]).sum();
            assert!((got - want).abs() < 0.03, "Σ_e[{r},{c}] = {got} vs {want}");
        }
    }
    v.validate(3).unwrap();
}

#[test]
fn draws_have_the_process_autocorrelation_variance_and_cross_correlation() {
    let v = ResidualVar::fit(&simulate(40_000, 2), 3, VAR_ORDER).unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let mut s = v.sampler(&mut rng);
    let mut draws = Vec::new();
    let mut r = vec![0.0; 3];
    for _ in 0..40_000 {
        s.next_into(&mut r, &mut rng);
        draws.extend_from_slice(&r);
    }
    for j in 0..3 {
        let c = column(&draws, j);
        let [r1, r2] = true_acf(PHI[j]);
        let (a1, a2) = (acf(&c, 1), acf(&c, 2));
        assert!((a1 - r1).abs() < 0.03, "column {j}: lag-1 acf {a1} vs {r1}");
        assert!((a2 - r2).abs() < 0.04, "column {j}: lag-2 acf {a2} vs {r2}");
        let s2: f64 = L[j].iter().map(|a| a * a).sum();
        let want = true_var(PHI[j], s2);
        assert!(
            (var(&c) / want - 1.0).abs() < 0.1,
            "column {j}: variance {} vs {want}",
            var(&c)
        );
        let m = c.iter().sum::<f64>() / c.len() as f64;
        assert!((m - MEAN[j]).abs() < 0.15, "column {j}: mean {m}");
    }
    // columns 0 and 1 share innovations: their draws are correlated, as the process's
    let (a, b) = (column(&draws, 0), column(&draws, 1));
    let (x, y) = (
        column(&simulate(40_000, 3), 0),
        column(&simulate(40_000, 3), 1),
    );
    let corr = |a: &[f64], b: &[f64]| {
        let (ma, mb) = (
            a.iter().sum::<f64>() / a.len() as f64,
            b.iter().sum::<f64>() / b.len() as f64,
        );
        let cov: f64 = a.iter().zip(b).map(|(p, q)| (p - ma) * (q - mb)).sum();
        cov / (var(a) * var(b)).sqrt() / a.len() as f64
    };
    let (got, want) = (corr(&a, &b), corr(&x, &y));
    assert!(
        want.abs() > 0.2,
        "the process's columns are correlated ({want})"
    );
    assert!(
        (got - want).abs() < 0.05,
        "cross-correlation {got} vs {want}"
    );
}

#[test]
fn white_noise_fits_as_white_noise_and_bad_input_is_refused() {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let x: Vec<f64> = (0..20_000)
        .map(|_| StandardNormal.sample(&mut rng))
        .collect();
    let v = ResidualVar::fit(&x, 2, VAR_ORDER).unwrap();
    for c in &v.coef {
        assert!(c.iter().all(|p| p.abs() < 0.03), "{c:?}");
    }
    assert!(ResidualVar::fit(&x[..7], 2, 2).is_err());
    assert!(ResidualVar::fit(&[f64::NAN; 400], 2, 2).is_err());
    let mut bad = v.clone();
    bad.coef[0] = vec![0.7, 0.5];
    assert!(!is_stationary(&bad.coef[0]));
    assert!(bad.validate(2).is_err());
    assert!(v.validate(3).is_err());
}
