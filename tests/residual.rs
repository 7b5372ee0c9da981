//! The reconstruction-residual autoregression: its statistics are recovered
//! from a known process, and its draws reproduce them.
#![allow(clippy::needless_range_loop)] // indices name matrix entries, as in the maths

use jphmm::models::residual::{is_stationary, ResidualVar, VAR_ORDER};
use rand::{Rng, SeedableRng};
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

#[test]
fn the_speed_scale_recovers_how_the_residual_grows_with_motion() {
    use jphmm::models::residual::{SpeedScale, SPEED_BINS};
    // column j of the residual is (1 + g_j·s_t)·z_t with s_t ~ U(0, 1): a
    // known standard deviation per frame speed
    let mut rng = ChaCha8Rng::seed_from_u64(6);
    let n = 100_000;
    let g = [4.0, 0.0];
    let speeds: Vec<f64> = (0..n).map(|_| rng.gen::<f64>()).collect();
    let mut res = Vec::with_capacity(2 * n);
    for &s in &speeds {
        for gj in g {
            let z: f64 = StandardNormal.sample(&mut rng);
            res.push((1.0 + gj * s) * z);
        }
    }
    let sc = SpeedScale::fit(&res, 2, &speeds);
    assert_eq!(sc.edges.len(), SPEED_BINS - 1);
    for (j, gj) in g.into_iter().enumerate() {
        // E[(1 + g s)²] over all s, and over the bin [b/B, (b+1)/B)
        let m2 = |a: f64, b: f64| {
            let f = |s: f64| s + gj * s * s + gj * gj * s * s * s / 3.0;
            (f(b) - f(a)) / (b - a)
        };
        for b in 0..SPEED_BINS {
            let (lo, hi) = (
                b as f64 / SPEED_BINS as f64,
                (b + 1) as f64 / SPEED_BINS as f64,
            );
            let want = (m2(lo, hi) / m2(0.0, 1.0)).sqrt();
            let got = sc.scale[b][j];
            assert!(
                (got / want - 1.0).abs() < 0.03,
                "column {j}, bin {b}: scale {got} vs {want}"
            );
        }
    }
}

#[test]
fn frame_draws_follow_the_speed_of_the_frames_they_are_added_to() {
    use jphmm::models::residual::SpeedScale;
    let mut rng = ChaCha8Rng::seed_from_u64(8);
    let white: Vec<f64> = (0..20_000)
        .map(|_| StandardNormal.sample(&mut rng))
        .collect();
    let mut v = ResidualVar::fit(&white, 2, VAR_ORDER).unwrap();
    v.speed_scale = Some(SpeedScale {
        edges: vec![0.5],
        scale: vec![vec![1.0, 1.0], vec![3.0, 0.5]],
    });
    v.validate(2).unwrap();
    // blocks of 50 still frames, then 50 frames moving by 1 per frame (column 0)
    let n = 20_000;
    let base: Vec<f64> = (0..n)
        .flat_map(|t| {
            let x = if (t / 50) % 2 == 1 { t as f64 } else { 0.0 };
            [x, 0.0]
        })
        .collect();
    let mut data = base.clone();
    v.sampler(&mut rng).add_to_frames(&mut data, &mut rng);
    let (mut still, mut moving) = ([0.0f64; 2], [0.0f64; 2]);
    let (mut ns, mut nm) = (0.0, 0.0);
    for t in 0..n {
        // the first frame of a block is where the speed changes
        if t % 50 == 0 {
            continue;
        }
        let r = [data[2 * t] - base[2 * t], data[2 * t + 1] - base[2 * t + 1]];
        let (acc, k) = if (t / 50) % 2 == 1 {
            (&mut moving, &mut nm)
        } else {
            (&mut still, &mut ns)
        };
        *k += 1.0;
        for j in 0..2 {
            acc[j] += r[j] * r[j];
        }
    }
    let ratio0 = (moving[0] / nm) / (still[0] / ns);
    let ratio1 = (moving[1] / nm) / (still[1] / ns);
    assert!((ratio0 / 9.0 - 1.0).abs() < 0.1, "column 0: {ratio0}");
    assert!((ratio1 / 0.25 - 1.0).abs() < 0.1, "column 1: {ratio1}");
    // a hostile scale is refused
    let mut bad = v.clone();
    bad.speed_scale.as_mut().unwrap().scale[1][0] = -1.0;
    assert!(bad.validate(2).is_err());
    let mut bad = v.clone();
    bad.speed_scale.as_mut().unwrap().edges.push(0.1);
    assert!(bad.validate(2).is_err());
}
