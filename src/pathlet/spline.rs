//! Splines used by pathlet space: a natural cubic spline through the frames of a
//! track (uniform knots), a shape-preserving piecewise-cubic Hermite
//! interpolant (PCHIP, Fritsch–Carlson) for non-uniform knots, and a
//! Whittaker–Henderson smoother (the discrete smoothing spline) with its
//! smoothing parameter chosen by generalised cross-validation
//! ([`whittaker_gcv`]).
//!
//! All work on `n × d` row-major data, one spline per column, sharing the knot
//! structure so that the banded solves are factorised once for all columns.

/// A natural cubic spline through `y[k]` at the uniform knots `τ = k`
/// (k = 0 … n−1): piecewise cubic, C², with zero second derivative at both ends.
#[derive(Debug, Clone)]
pub(crate) struct NaturalSpline {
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
    pub(crate) fn eval_into(&self, tau: f64, out: &mut [f64]) {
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
pub(crate) fn pchip(x: &[f64], y: &[f64], d: usize, q: &[f64]) -> Vec<f64> {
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
    let (a0, a1, a2) = whittaker_diagonals(n, rho);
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

/// The Whittaker ρ whose response is one half at period `p` samples, inverted:
/// `cos(2π/p) = 1 − 1/(2√ρ)`. Below `ρ = 1/16` the half-response lies beyond
/// the Nyquist period and 2 is returned.
pub(crate) fn whittaker_period_for_rho(rho: f64) -> f64 {
    if rho.is_nan() || rho <= 1.0 / 16.0 {
        return 2.0;
    }
    let c = 1.0 - 0.5 / rho.sqrt();
    2.0 * std::f64::consts::PI / c.clamp(-1.0, 1.0).acos()
}

/// The banded `L D Lᵀ` factorisation of the Whittaker matrix
/// `A = I + ρ DᵀD` (D the second-difference operator): `l1[i] = L[i][i−1]`,
/// `l2[i] = L[i][i−2]`, `dg[i] = D[i]`.
struct WhittakerLdl {
    l1: Vec<f64>,
    l2: Vec<f64>,
    dg: Vec<f64>,
}

/// `A = I + ρ DᵀD` (D the `(n−2) × n` second-difference matrix) as its three
/// diagonals: the main one and the first and second super-diagonals.
fn whittaker_diagonals(n: usize, rho: f64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut a0 = vec![1.0; n];
    let mut a1 = vec![0.0; n];
    let mut a2 = vec![0.0; n];
    // row r of D: [1, −2, 1] at columns r, r+1, r+2
    let c = [1.0, -2.0, 1.0];
    for r in 0..n.saturating_sub(2) {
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
    (a0, a1, a2)
}

impl WhittakerLdl {
    fn new(n: usize, rho: f64) -> WhittakerLdl {
        let (a0, a1, a2) = whittaker_diagonals(n, rho);
        let (mut l1, mut l2, mut dg) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        for i in 0..n {
            if i >= 2 {
                l2[i] = a2[i - 2] / dg[i - 2];
            }
            if i >= 1 {
                let mut v = a1[i - 1];
                if i >= 2 {
                    v -= l2[i] * l1[i - 1] * dg[i - 2];
                }
                l1[i] = v / dg[i - 1];
            }
            let mut v = a0[i];
            if i >= 1 {
                v -= l1[i] * l1[i] * dg[i - 1];
            }
            if i >= 2 {
                v -= l2[i] * l2[i] * dg[i - 2];
            }
            dg[i] = v.max(1e-300);
        }
        WhittakerLdl { l1, l2, dg }
    }

    /// Solves `A z = y` for every column of `y` (n × d) in place.
    fn solve(&self, z: &mut [f64], d: usize) {
        let n = self.dg.len();
        for j in 0..d {
            for i in 0..n {
                let mut v = z[i * d + j];
                if i >= 1 {
                    v -= self.l1[i] * z[(i - 1) * d + j];
                }
                if i >= 2 {
                    v -= self.l2[i] * z[(i - 2) * d + j];
                }
                z[i * d + j] = v;
            }
            for i in 0..n {
                z[i * d + j] /= self.dg[i];
            }
            for i in (0..n).rev() {
                let mut v = z[i * d + j];
                if i + 1 < n {
                    v -= self.l1[i + 1] * z[(i + 1) * d + j];
                }
                if i + 2 < n {
                    v -= self.l2[i + 2] * z[(i + 2) * d + j];
                }
                z[i * d + j] = v;
            }
        }
    }

    /// `tr A⁻¹` from the band of `Σ = A⁻¹` alone, in O(n) (Hutchinson &
    /// de Hoog, "Smoothing noisy data with spline functions", Numer. Math.
    /// 47, 1985; the Takahashi recursion). From `Σ = D⁻¹L⁻¹ + (I − Lᵀ)Σ`,
    /// for `i = n−1 … 0`:
    /// `Σ[i][i+1] = −(L[i+1][i] Σ[i+1][i+1] + L[i+2][i] Σ[i+2][i+1])`,
    /// `Σ[i][i+2] = −(L[i+1][i] Σ[i+1][i+2] + L[i+2][i] Σ[i+2][i+2])`,
    /// `Σ[i][i]   = 1/D[i] − L[i+1][i] Σ[i][i+1] − L[i+2][i] Σ[i][i+2]`.
    fn trace_inverse(&self) -> f64 {
        let n = self.dg.len();
        let (mut s0, mut s1, mut s2) = (vec![0.0; n + 2], vec![0.0; n + 2], vec![0.0; n + 2]);
        let mut tr = 0.0;
        for i in (0..n).rev() {
            let a = if i + 1 < n { self.l1[i + 1] } else { 0.0 };
            let b = if i + 2 < n { self.l2[i + 2] } else { 0.0 };
            s1[i] = -(a * s0[i + 1] + b * s1[i + 1]);
            s2[i] = -(a * s1[i + 1] + b * s0[i + 2]);
            s0[i] = 1.0 / self.dg[i] - a * s1[i] - b * s2[i];
            tr += s0[i];
        }
        tr
    }
}

/// One evaluation of the GCV criterion of the Whittaker smoother.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GcvPoint {
    /// The smoothing parameter ρ.
    pub rho: f64,
    /// `GCV(ρ) = n · RSS(ρ) / (n − tr H(ρ))²`.
    pub gcv: f64,
    /// Equivalent degrees of freedom `tr H(ρ)` of each column's fit.
    pub edf: f64,
    /// Residual sum of squares over all columns.
    pub rss: f64,
}

/// Evaluates the GCV criterion of [`whittaker`] at `rho` for the columns of
/// `y` (n × d) smoothed with one common ρ: `GCV(ρ) = n · RSS(ρ) / (n − tr H)²`
/// with `H = (I + ρ DᵀD)⁻¹` the hat matrix of each column and `RSS` summed
/// over columns (Craven & Wahba, "Smoothing noisy data with spline
/// functions", Numer. Math. 31, 1979; for the Whittaker smoother, Eilers, "A
/// perfect smoother", Anal. Chem. 75, 2003). One banded factorisation, one
/// solve per column and the O(n) trace: O(n·d) per ρ.
///
/// The rows are in segments of `lengths` rows each (one after another),
/// each smoothed on its own: the hat matrix is block diagonal, so `RSS` and
/// `tr H` are the segments' sums and `n` their total.
pub(crate) fn whittaker_gcv_at_in(y: &[f64], d: usize, lengths: &[usize], rho: f64) -> GcvPoint {
    let n: usize = lengths.iter().sum();
    let (mut rss, mut edf) = (0.0, 0.0);
    let mut at = 0;
    for &len in lengths {
        let ys = &y[at * d..(at + len) * d];
        at += len;
        let f = WhittakerLdl::new(len, rho.max(0.0));
        let mut z = ys.to_vec();
        f.solve(&mut z, d);
        rss += ys
            .iter()
            .zip(&z)
            .map(|(a, b)| (a - b) * (a - b))
            .sum::<f64>();
        edf += f.trace_inverse();
    }
    let nf = n as f64;
    GcvPoint {
        rho,
        gcv: nf * rss / (nf - edf).max(1e-12).powi(2),
        edf,
        rss,
    }
}

/// Range of `log10 ρ` searched by [`whittaker_gcv`].
pub(crate) const GCV_LOG10_RHO: [f64; 2] = [-2.0, 8.0];

/// Chooses the Whittaker ρ for `y` (n × d) by generalised cross-validation:
/// [`whittaker_gcv_at_in`] on a grid of `log10 ρ` over [`GCV_LOG10_RHO`] in
/// steps of 0.25, then golden-section search on `log10 ρ` between the grid
/// neighbours of the grid minimum (to 0.001 decade). Returns the minimum and
/// the grid. Needs n ≥ 4.
pub fn whittaker_gcv(y: &[f64], d: usize) -> (GcvPoint, Vec<GcvPoint>) {
    whittaker_gcv_in(y, d, &[y.len() / d])
}

/// [`whittaker_gcv`] of rows in segments of `lengths` rows each, each
/// smoothed on its own ([`whittaker_gcv_at_in`]): one ρ for all.
pub fn whittaker_gcv_in(y: &[f64], d: usize, lengths: &[usize]) -> (GcvPoint, Vec<GcvPoint>) {
    let [lo, hi] = GCV_LOG10_RHO;
    let steps = ((hi - lo) / 0.25).round() as usize;
    let grid: Vec<GcvPoint> = (0..=steps)
        .map(|k| whittaker_gcv_at_in(y, d, lengths, 10f64.powf(lo + 0.25 * k as f64)))
        .collect();
    let kbest = (0..grid.len())
        .min_by(|&a, &b| grid[a].gcv.total_cmp(&grid[b].gcv))
        .unwrap_or(0);
    let (mut a, mut b) = (
        lo + 0.25 * kbest.saturating_sub(1) as f64,
        lo + 0.25 * (kbest + 1).min(steps) as f64,
    );
    let eval = |x: f64| whittaker_gcv_at_in(y, d, lengths, 10f64.powf(x));
    let g = (5f64.sqrt() - 1.0) / 2.0;
    let (mut c, mut e) = (b - g * (b - a), a + g * (b - a));
    let (mut fc, mut fe) = (eval(c), eval(e));
    while b - a > 1e-3 {
        if fc.gcv < fe.gcv {
            b = e;
            e = c;
            fe = fc;
            c = b - g * (b - a);
            fc = eval(c);
        } else {
            a = c;
            c = e;
            fc = fe;
            e = a + g * (b - a);
            fe = eval(e);
        }
    }
    let best = [fc, fe, grid[kbest]]
        .into_iter()
        .min_by(|x, y| x.gcv.total_cmp(&y.gcv))
        .expect("three candidates");
    (best, grid)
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

    #[test]
    fn whittaker_ldl_matches_the_banded_cholesky_and_the_dense_trace() {
        let n = 13;
        let y: Vec<f64> = (0..n * 2).map(|i| ((i * 7919) % 13) as f64 - 6.0).collect();
        for rho in [0.3, 5.0, 4e3] {
            let mut z = y.clone();
            WhittakerLdl::new(n, rho).solve(&mut z, 2);
            let w = whittaker(&y, 2, rho);
            assert!(z.iter().zip(&w).all(|(a, b)| (a - b).abs() < 1e-9));
            // dense A = I + ρ DᵀD, its inverse's trace by Gauss–Jordan
            let mut a = vec![vec![0.0; 2 * n]; n];
            for (i, row) in a.iter_mut().enumerate() {
                row[i] = 1.0;
                row[n + i] = 1.0;
            }
            for r in 0..n - 2 {
                let c = [1.0, -2.0, 1.0];
                for p in 0..3 {
                    for q in 0..3 {
                        a[r + p][r + q] += rho * c[p] * c[q];
                    }
                }
            }
            for col in 0..n {
                let piv = a[col][col];
                for v in a[col].iter_mut() {
                    *v /= piv;
                }
                for r in 0..n {
                    if r != col {
                        let f = a[r][col];
                        let src = a[col].clone();
                        for (v, s) in a[r].iter_mut().zip(&src) {
                            *v -= f * s;
                        }
                    }
                }
            }
            let dense: f64 = (0..n).map(|i| a[i][n + i]).sum();
            let fast = WhittakerLdl::new(n, rho).trace_inverse();
            assert!((dense - fast).abs() < 1e-9, "ρ {rho}: {dense} vs {fast}");
        }
    }

    #[test]
    fn period_and_rho_are_inverse() {
        for p in [2.5, 4.0, 10.0, 37.0] {
            let back = whittaker_period_for_rho(whittaker_rho_for_period(p));
            assert!((back - p).abs() < 1e-9 * p, "{p} -> {back}");
        }
        assert_eq!(whittaker_period_for_rho(0.01), 2.0);
    }
}
