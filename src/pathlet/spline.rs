//! Splines used by pathlet space: a natural cubic spline through the frames of a
//! track (uniform knots), a shape-preserving piecewise-cubic Hermite
//! interpolant (PCHIP, Fritsch–Carlson) for non-uniform knots, and a
//! Whittaker–Henderson smoother (the discrete smoothing spline).
//!
//! All work on `n × d` row-major data, one spline per column, sharing the knot
//! structure so that the banded solves are factorised once for all columns.

/// A natural cubic spline through `y[k]` at the uniform knots `τ = k`
/// (k = 0 … n−1): piecewise cubic, C², with zero second derivative at both ends.
#[derive(Debug, Clone)]
pub struct NaturalSpline {
    n: usize,
    d: usize,
    y: Vec<f64>,
    /// Second derivatives at the knots (n × d, row-major).
    m: Vec<f64>,
}

impl NaturalSpline {
    /// Fits the spline to `n = y.len() / d` knots. Needs n ≥ 2.
    ///
    /// With unit spacing the second derivatives solve the tridiagonal system
    /// `M[k−1] + 4 M[k] + M[k+1] = 6 (y[k+1] − 2 y[k] + y[k−1])`, `M[0] = M[n−1] = 0`
    /// (Thomas algorithm; the elimination factors are shared by all columns).
    pub fn fit(y: &[f64], d: usize) -> NaturalSpline {
        let n = y.len() / d;
        assert!(n >= 2 && d >= 1);
        let mut m = vec![0.0; n * d];
        if n > 2 {
            let k = n - 2; // interior unknowns 1..=n-2
                           // forward elimination on the constant (1,4,1) system
            let mut cp = vec![0.0; k];
            let mut denom = vec![0.0; k];
            for i in 0..k {
                let den = if i == 0 { 4.0 } else { 4.0 - cp[i - 1] };
                denom[i] = den;
                cp[i] = 1.0 / den;
            }
            let mut rhs = vec![0.0; k * d];
            for i in 0..k {
                let r = i + 1;
                for j in 0..d {
                    let v = 6.0 * (y[(r + 1) * d + j] - 2.0 * y[r * d + j] + y[(r - 1) * d + j]);
                    let prev = if i == 0 { 0.0 } else { rhs[(i - 1) * d + j] };
                    rhs[i * d + j] = (v - prev) / denom[i];
                }
            }
            for i in (0..k).rev() {
                for j in 0..d {
                    let next = if i + 1 < k { m[(i + 2) * d + j] } else { 0.0 };
                    m[(i + 1) * d + j] = rhs[i * d + j] - cp[i] * next;
                }
            }
        }
        NaturalSpline {
            n,
            d,
            y: y.to_vec(),
            m,
        }
    }

    /// Evaluates all columns at `τ ∈ [0, n−1]` (clamped) into `out` (length d).
    pub fn eval_into(&self, tau: f64, out: &mut [f64]) {
        let d = self.d;
        let tau = tau.clamp(0.0, (self.n - 1) as f64);
        let k = (tau.floor() as usize).min(self.n - 2);
        let b = tau - k as f64;
        let a = 1.0 - b;
        let ca = (a * a * a - a) / 6.0;
        let cb = (b * b * b - b) / 6.0;
        let (y0, y1) = (
            &self.y[k * d..(k + 1) * d],
            &self.y[(k + 1) * d..(k + 2) * d],
        );
        let (m0, m1) = (
            &self.m[k * d..(k + 1) * d],
            &self.m[(k + 1) * d..(k + 2) * d],
        );
        for j in 0..d {
            out[j] = a * y0[j] + b * y1[j] + ca * m0[j] + cb * m1[j];
        }
    }
}

/// Piecewise-cubic Hermite interpolation with Fritsch–Carlson slopes (no
/// overshoot between knots, so irregular time steps cannot create wild
/// excursions). `x` are strictly increasing knots, `y` is `x.len() × d`.
/// Evaluates at the sorted query points `q` (clamped to the knot range) and
/// returns `q.len() × d` values.
pub fn pchip(x: &[f64], y: &[f64], d: usize, q: &[f64]) -> Vec<f64> {
    let n = x.len();
    assert!(n >= 1 && y.len() == n * d);
    let mut out = vec![0.0; q.len() * d];
    if n == 1 {
        for r in 0..q.len() {
            out[r * d..(r + 1) * d].copy_from_slice(&y[..d]);
        }
        return out;
    }
    let h: Vec<f64> = (0..n - 1).map(|i| x[i + 1] - x[i]).collect();
    // slopes δ (n−1 × d) and derivatives at the knots (n × d)
    let mut delta = vec![0.0; (n - 1) * d];
    for i in 0..n - 1 {
        for j in 0..d {
            delta[i * d + j] = (y[(i + 1) * d + j] - y[i * d + j]) / h[i];
        }
    }
    let mut der = vec![0.0; n * d];
    for j in 0..d {
        der[j] = delta[j];
        der[(n - 1) * d + j] = delta[(n - 2) * d + j];
    }
    for i in 1..n - 1 {
        let (w1, w2) = (2.0 * h[i] + h[i - 1], h[i] + 2.0 * h[i - 1]);
        for j in 0..d {
            let (d0, d1) = (delta[(i - 1) * d + j], delta[i * d + j]);
            der[i * d + j] = if d0 * d1 <= 0.0 {
                0.0
            } else {
                (w1 + w2) / (w1 / d0 + w2 / d1)
            };
        }
    }
    let mut k = 0;
    for (r, &t) in q.iter().enumerate() {
        let t = t.clamp(x[0], x[n - 1]);
        while k + 2 < n && x[k + 1] < t {
            k += 1;
        }
        let s = (t - x[k]) / h[k];
        let (s2, s3) = (s * s, s * s * s);
        let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
        let h10 = s3 - 2.0 * s2 + s;
        let h01 = -2.0 * s3 + 3.0 * s2;
        let h11 = s3 - s2;
        for j in 0..d {
            out[r * d + j] = h00 * y[k * d + j]
                + h10 * h[k] * der[k * d + j]
                + h01 * y[(k + 1) * d + j]
                + h11 * h[k] * der[(k + 1) * d + j];
        }
    }
    out
}

/// Whittaker–Henderson smoothing of each column of `y` (n × d): the `z` that
/// minimises `Σ_i (y_i − z_i)² + ρ Σ_i (z_{i−1} − 2 z_i + z_{i+1})²`, the
/// discrete form of the cubic smoothing spline's `∫ f''²` penalty. Solves the
/// pentadiagonal system `(I + ρ DᵀD) z = y` by banded Cholesky.
///
/// Its frequency response is `H(ω) = 1 / (1 + ρ (2 − 2 cos ω)²)`; see
/// [`whittaker_rho_for_period`] to choose ρ from a cut-off period.
pub fn whittaker(y: &[f64], d: usize, rho: f64) -> Vec<f64> {
    let n = y.len() / d;
    if n < 3 || rho <= 0.0 {
        return y.to_vec();
    }
    // Build A = I + ρ DᵀD as three diagonals (main, first and second super).
    let mut a0 = vec![1.0; n];
    let mut a1 = vec![0.0; n];
    let mut a2 = vec![0.0; n];
    for r in 0..n - 2 {
        // row r of D: [1, −2, 1] at columns r, r+1, r+2
        let c = [1.0, -2.0, 1.0];
        for p in 0..3 {
            for q in p..3 {
                let v = rho * c[p] * c[q];
                match q - p {
                    0 => a0[r + p] += v,
                    1 => a1[r + p] += v,
                    _ => a2[r + p] += v,
                }
            }
        }
    }
    // Banded Cholesky A = L Lᵀ with bandwidth 2: l0 (diag), l1, l2 (sub-diagonals).
    let mut l0 = vec![0.0; n];
    let mut l1 = vec![0.0; n];
    let mut l2 = vec![0.0; n];
    for i in 0..n {
        if i >= 2 {
            l2[i] = a2[i - 2] / l0[i - 2];
        }
        if i >= 1 {
            let mut v = a1[i - 1];
            if i >= 2 {
                v -= l2[i] * l1[i - 1];
            }
            l1[i] = v / l0[i - 1];
        }
        let v = a0[i] - l1[i] * l1[i] - l2[i] * l2[i];
        l0[i] = v.max(1e-300).sqrt();
    }
    let mut z = y.to_vec();
    for j in 0..d {
        // forward: L w = y
        for i in 0..n {
            let mut v = z[i * d + j];
            if i >= 1 {
                v -= l1[i] * z[(i - 1) * d + j];
            }
            if i >= 2 {
                v -= l2[i] * z[(i - 2) * d + j];
            }
            z[i * d + j] = v / l0[i];
        }
        // backward: Lᵀ z = w
        for i in (0..n).rev() {
            let mut v = z[i * d + j];
            if i + 1 < n {
                v -= l1[i + 1] * z[(i + 1) * d + j];
            }
            if i + 2 < n {
                v -= l2[i + 2] * z[(i + 2) * d + j];
            }
            z[i * d + j] = v / l0[i];
        }
    }
    z
}

/// The Whittaker ρ whose response is one half at period `p` samples:
/// `ρ = 1 / (2 − 2 cos(2π/p))²`.
pub fn whittaker_rho_for_period(p: f64) -> f64 {
    let w = 2.0 * std::f64::consts::PI / p.max(2.0);
    1.0 / (2.0 - 2.0 * w.cos()).powi(2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn natural_spline_interpolates_and_is_smooth() {
        let y: Vec<f64> = (0..20)
            .flat_map(|k| [(k as f64 * 0.3).sin(), k as f64])
            .collect();
        let s = NaturalSpline::fit(&y, 2);
        let mut o = [0.0; 2];
        for k in 0..20 {
            s.eval_into(k as f64, &mut o);
            assert!((o[0] - y[2 * k]).abs() < 1e-12 && (o[1] - y[2 * k + 1]).abs() < 1e-12);
        }
        // mid-point of a smooth function is close to the function
        s.eval_into(7.5, &mut o);
        assert!((o[0] - (7.5f64 * 0.3).sin()).abs() < 1e-3, "{}", o[0]);
        assert!((o[1] - 7.5).abs() < 1e-9);
    }

    #[test]
    fn pchip_interpolates_without_overshoot() {
        let x = [0.0, 0.1, 5.0, 5.2, 9.0];
        let y = [0.0, 1.0, 1.0, 3.0, 3.0];
        let q: Vec<f64> = (0..=90).map(|i| i as f64 * 0.1).collect();
        let v = pchip(&x, &y, 1, &q);
        assert!(v.iter().all(|&v| (-1e-12..=3.0 + 1e-12).contains(&v)));
        assert!((v[50] - 1.0).abs() < 1e-12 && (v[90] - 3.0).abs() < 1e-12);
        // flat segment between equal values stays flat
        assert!(v[20..50].iter().all(|&u| (u - 1.0).abs() < 1e-12));
    }

    #[test]
    fn whittaker_keeps_lines_and_damps_noise() {
        let n = 200;
        let line: Vec<f64> = (0..n).map(|i| 0.5 * i as f64 - 3.0).collect();
        let z = whittaker(&line, 1, 50.0);
        assert!(line.iter().zip(&z).all(|(a, b)| (a - b).abs() < 1e-8));
        let alt: Vec<f64> = (0..n)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let z = whittaker(&alt, 1, whittaker_rho_for_period(10.0));
        let mid = z[n / 2].abs();
        assert!(mid < 0.01, "{mid}");
        // response at the cut-off period is one half
        let p = 20.0;
        let sig: Vec<f64> = (0..2000)
            .map(|i| (2.0 * std::f64::consts::PI * i as f64 / p).sin())
            .collect();
        let z = whittaker(&sig, 1, whittaker_rho_for_period(p));
        let amp = z[900..1100].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!((amp - 0.5).abs() < 0.02, "{amp}");
    }
}
