//! Forward–backward (scaled, with a log-space fallback) and Viterbi for one
//! sequence, given its `T × K` matrix of emission log-densities `ℓ`.
//!
//! **Scaled recursions.** With `cₙ = maxₖ ℓₙₖ` and `Eₙₖ = exp(ℓₙₖ − cₙ) ∈ (0, 1]`:
//! `α̂₀ = π ∘ E₀ / s₀`, `α̂ₙ = (α̂ₙ₋₁ A) ∘ Eₙ / sₙ` with `sₙ` the sum that
//! normalises `α̂ₙ`; then `ln p(X) = Σₙ (ln sₙ + cₙ)`. The backward vectors are
//! normalised independently (`β̂ₙ ∝ A (Eₙ₊₁ ∘ β̂ₙ₊₁)`), so forward and backward run
//! concurrently. Posteriors are `γₙ = α̂ₙ ∘ β̂ₙ / gₙ` with `gₙ = α̂ₙ · β̂ₙ`, and the
//! transition posteriors are
//! `Σₙ ξₙ(i, j) = Aᵢⱼ Σₙ α̂ₙ₋₁,ᵢ Wₙⱼ`, `Wₙ = Eₙ ∘ β̂ₙ / (sₙ gₙ)` — one GEMM.
//!
//! A step whose scaled product underflows (zeros in the transition matrix
//! meeting extreme densities, common once EM has zeroed unused transitions) is
//! redone in the log domain with a step-specific constant `cₙ`; only if a step
//! is impossible is the whole sequence redone in log space (which then reports
//! `−∞` or the exact value).

use super::dense::{gemm, log_sum_exp, MatRef};
use super::emission::Compiled;
use rayon::prelude::*;

/// Time steps per parallel slice of the ξ GEMM.
const XI_SLICE: usize = 8192;
/// Scaled quantities below this are flushed to zero. Subnormal arithmetic is
/// ~100× slower, and with every factor ≥ 1e-150 no product of two can be
/// subnormal. Dropped terms are 1e-150 relative to a normalised sum; if that
/// leaves a step with no mass, the step is rescued in the log domain.
pub(crate) const TINY: f64 = 1e-150;
/// `ln TINY`, rounded up.
const LN_TINY: f64 = -345.0;

/// Scratch and outputs for one sequence (all `T × K` row-major).
pub(crate) struct SeqBuffers<'a> {
    /// In: emission log-densities; left intact.
    pub logb: &'a [f64],
    /// Scratch: scaled emissions, then `W`.
    pub e: &'a mut [f64],
    /// Out: posteriors γ.
    pub alpha: &'a mut [f64],
    /// Scratch: backward vectors.
    pub beta: &'a mut [f64],
}

/// Runs forward–backward on one sequence: writes γ into `buf.alpha`, adds
/// `Σₙ ξₙ` into `xi` (`K × K`), and returns `ln p(X)` (`−∞` if the sequence is
/// impossible under the model).
pub(crate) fn forward_backward(c: &Compiled, buf: SeqBuffers, xi: &mut [f64]) -> f64 {
    let k = c.k;
    let t = buf.logb.len() / k;
    let mut scales = vec![0.0; t];
    let mut cmax = vec![0.0; t];
    for ((erow, lrow), cm) in buf
        .e
        .chunks_exact_mut(k)
        .zip(buf.logb.chunks_exact(k))
        .zip(&mut cmax)
    {
        let m = lrow.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        *cm = m;
        for (ev, lv) in erow.iter_mut().zip(lrow) {
            let z = lv - m;
            *ev = if z < LN_TINY { 0.0 } else { z.exp() };
        }
    }
    let e: &[f64] = buf.e;
    let mut cfwd = cmax.clone();
    let (fwd_ok, bwd_ok) = rayon::join(
        || scaled_forward(c, e, buf.logb, buf.alpha, &mut scales, &mut cfwd),
        || scaled_backward(c, e, buf.logb, buf.beta),
    );
    let mut ok = fwd_ok && bwd_ok && cmax.iter().all(|v| v.is_finite());
    let mut g = vec![0.0; t];
    if ok {
        for ((gn, arow), brow) in g
            .iter_mut()
            .zip(buf.alpha.chunks_exact(k))
            .zip(buf.beta.chunks_exact(k))
        {
            *gn = arow.iter().zip(brow).map(|(a, b)| a * b).sum();
            if !(*gn > 0.0 && gn.is_finite()) {
                ok = false;
                break;
            }
        }
    }
    if !ok {
        return log_space(c, buf, xi);
    }
    let ll: f64 = scales.iter().map(|s| s.ln()).sum::<f64>() + cfwd.iter().sum::<f64>();
    // Rows the forward pass rescued use their own constant cₙ.
    for n in 0..t {
        if cfwd[n] != cmax[n] {
            for (ev, lv) in buf.e[n * k..(n + 1) * k]
                .iter_mut()
                .zip(&buf.logb[n * k..(n + 1) * k])
            {
                *ev = (lv - cfwd[n]).exp();
            }
        }
    }
    // W = E ∘ β̂ / (s g), in place of E.
    for n in 0..t {
        let f = 1.0 / (scales[n] * g[n]);
        for (ev, bv) in buf.e[n * k..(n + 1) * k]
            .iter_mut()
            .zip(&buf.beta[n * k..(n + 1) * k])
        {
            *ev *= bv * f;
        }
    }
    if t > 1 {
        xi_accumulate(k, buf.alpha, buf.e, t, c, xi);
    }
    for (arow, (brow, gn)) in buf
        .alpha
        .chunks_exact_mut(k)
        .zip(buf.beta.chunks_exact(k).zip(&g))
    {
        let f = 1.0 / gn;
        for (a, b) in arow.iter_mut().zip(brow) {
            *a *= b * f;
        }
    }
    ll
}

/// `xi += A ∘ (α̂[0..T−1]ᵀ W[1..T])`, in parallel slices of time.
fn xi_accumulate(k: usize, alpha: &[f64], w: &[f64], t: usize, c: &Compiled, xi: &mut [f64]) {
    let steps = t - 1;
    let n_slices = steps.div_ceil(XI_SLICE);
    let parts: Vec<Vec<f64>> = (0..n_slices)
        .into_par_iter()
        .map(|s| {
            let n0 = s * XI_SLICE;
            let len = XI_SLICE.min(steps - n0);
            let mut m = vec![0.0; k * k];
            // α̂ rows n0..n0+len as a K × len matrix (transposed view).
            let a = MatRef {
                data: &alpha[n0 * k..(n0 + len) * k],
                rows: k,
                cols: len,
                rs: 1,
                cs: k,
            };
            let b = MatRef::row_major(&w[(n0 + 1) * k..(n0 + 1 + len) * k], len, k);
            gemm(1.0, a, b, 0.0, &mut m);
            m
        })
        .collect();
    for m in parts {
        for ((x, mv), av) in xi.iter_mut().zip(&m).zip(&c.trans) {
            *x += mv * av;
        }
    }
}

/// Scaled forward pass. `cfwd` holds the per-step constants `cₙ` (row maxima
/// of ℓ on entry); a step whose scaled product underflows is redone with
/// `cₙ = maxⱼ (ℓₙⱼ + ln predⱼ)` (stored back into `cfwd`). `false` only if a
/// step is impossible.
fn scaled_forward(
    c: &Compiled,
    e: &[f64],
    l: &[f64],
    alpha: &mut [f64],
    scales: &mut [f64],
    cfwd: &mut [f64],
) -> bool {
    let k = c.k;
    let t = e.len() / k;
    for j in 0..k {
        alpha[j] = c.start[j] * e[j];
    }
    if !normalise(&mut alpha[..k], &mut scales[0])
        && !rescue(
            &c.start,
            &l[..k],
            &mut alpha[..k],
            &mut scales[0],
            &mut cfwd[0],
        )
    {
        return false;
    }
    let mut pred = vec![0.0; k];
    for n in 1..t {
        let (prev, cur) = alpha[(n - 1) * k..(n + 1) * k].split_at_mut(k);
        predict(c, prev, &mut pred);
        for ((cv, pv), ev) in cur.iter_mut().zip(&pred).zip(&e[n * k..(n + 1) * k]) {
            *cv = if *pv < TINY { 0.0 } else { pv * ev };
        }
        if !normalise(cur, &mut scales[n])
            && !rescue(
                &pred,
                &l[n * k..(n + 1) * k],
                cur,
                &mut scales[n],
                &mut cfwd[n],
            )
        {
            return false;
        }
    }
    true
}

/// `pred = prev · A` (axpy over contiguous rows of A).
#[inline]
fn predict(c: &Compiled, prev: &[f64], pred: &mut [f64]) {
    let k = c.k;
    pred.fill(0.0);
    for (i, &p) in prev.iter().enumerate() {
        if p != 0.0 {
            for (cv, av) in pred.iter_mut().zip(&c.trans_ftz[i * k..(i + 1) * k]) {
                *cv += p * av;
            }
        }
    }
}

/// Redoes one forward step in the log domain: `curⱼ ∝ predⱼ exp(ℓⱼ − c)` with
/// `c = maxⱼ (ℓⱼ + ln predⱼ)`; writes `c` and the normaliser. `false` if every
/// `predⱼ` is zero or ℓ is not finite (an impossible step).
fn rescue(pred: &[f64], l: &[f64], cur: &mut [f64], s: &mut f64, cn: &mut f64) -> bool {
    let m = pred
        .iter()
        .zip(l)
        .filter(|(p, _)| **p > 0.0)
        .map(|(p, lv)| lv + p.ln())
        .fold(f64::NEG_INFINITY, f64::max);
    if !m.is_finite() {
        return false;
    }
    for ((cv, p), lv) in cur.iter_mut().zip(pred).zip(l) {
        *cv = if *p > 0.0 {
            (lv + p.ln() - m).exp()
        } else {
            0.0
        };
    }
    *cn = m;
    normalise(cur, s)
}

/// Scaled backward pass (own normalisation). A step whose product underflows
/// is redone with `uⱼ = exp(ℓₙ₊₁,ⱼ + ln β̂ₙ₊₁,ⱼ − max)`; `false` only if a step is
/// impossible.
fn scaled_backward(c: &Compiled, e: &[f64], l: &[f64], beta: &mut [f64]) -> bool {
    let k = c.k;
    let t = e.len() / k;
    beta[(t - 1) * k..].fill(1.0);
    let mut u = vec![0.0; k];
    let mut s = 0.0;
    for n in (0..t - 1).rev() {
        let (cur, next) = beta[n * k..(n + 2) * k].split_at_mut(k);
        for ((uv, ev), bv) in u
            .iter_mut()
            .zip(&e[(n + 1) * k..(n + 2) * k])
            .zip(next.iter())
        {
            let v = ev * bv;
            *uv = if v < TINY { 0.0 } else { v };
        }
        back_step(c, &u, cur);
        if !normalise(cur, &mut s) {
            let lrow = &l[(n + 1) * k..(n + 2) * k];
            let m = next
                .iter()
                .zip(lrow)
                .filter(|(b, _)| **b > 0.0)
                .map(|(b, lv)| lv + b.ln())
                .fold(f64::NEG_INFINITY, f64::max);
            if !m.is_finite() {
                return false;
            }
            for ((uv, bv), lv) in u.iter_mut().zip(next.iter()).zip(lrow) {
                *uv = if *bv > 0.0 {
                    (lv + bv.ln() - m).exp()
                } else {
                    0.0
                };
            }
            back_step(c, &u, cur);
            if !normalise(cur, &mut s) {
                return false;
            }
        }
    }
    true
}

/// `cur = A u`.
#[inline]
fn back_step(c: &Compiled, u: &[f64], cur: &mut [f64]) {
    let k = c.k;
    for (i, cv) in cur.iter_mut().enumerate() {
        *cv = c.trans_ftz[i * k..(i + 1) * k]
            .iter()
            .zip(u)
            .map(|(a, b)| a * b)
            .sum();
    }
}

/// Divides `v` by its sum (stored in `s`); `false` if the sum is not a positive normal number.
#[inline]
fn normalise(v: &mut [f64], s: &mut f64) -> bool {
    let sum: f64 = v.iter().sum();
    *s = sum;
    if !(sum.is_normal() && sum > 0.0) {
        return false;
    }
    let inv = 1.0 / sum;
    v.iter_mut().for_each(|x| {
        let y = *x * inv;
        *x = if y < TINY { 0.0 } else { y };
    });
    true
}

/// Exact log-space forward–backward (the fallback): same outputs as
/// [`forward_backward`].
fn log_space(c: &Compiled, buf: SeqBuffers, xi: &mut [f64]) -> f64 {
    let k = c.k;
    let l = buf.logb;
    let t = l.len() / k;
    let la = buf.alpha;
    let lb = buf.beta;
    let mut tmp = vec![0.0; k];
    for j in 0..k {
        la[j] = c.log_start[j] + l[j];
    }
    for n in 1..t {
        for j in 0..k {
            for i in 0..k {
                tmp[i] = la[(n - 1) * k + i] + c.log_trans[i * k + j];
            }
            la[n * k + j] = log_sum_exp(&tmp) + l[n * k + j];
        }
    }
    let ll = log_sum_exp(&la[(t - 1) * k..]);
    if !ll.is_finite() {
        // Impossible sequence: no posteriors exist; leave zeros, report −∞.
        la.fill(0.0);
        return f64::NEG_INFINITY;
    }
    lb[(t - 1) * k..].fill(0.0);
    for n in (0..t - 1).rev() {
        for i in 0..k {
            for j in 0..k {
                tmp[j] = c.log_trans[i * k + j] + l[(n + 1) * k + j] + lb[(n + 1) * k + j];
            }
            lb[n * k + i] = log_sum_exp(&tmp);
        }
    }
    for n in 1..t {
        for i in 0..k {
            let a = la[(n - 1) * k + i];
            if a == f64::NEG_INFINITY {
                continue;
            }
            for j in 0..k {
                let v = a + c.log_trans[i * k + j] + l[n * k + j] + lb[n * k + j] - ll;
                xi[i * k + j] += v.exp();
            }
        }
    }
    // γₙ = exp(ln αₙ + ln βₙ − ln Σ(αₙβₙ)): normalising each row with its own
    // sum (not the global ln p(X)) keeps rows summing to 1 to round-off.
    for (arow, brow) in la.chunks_exact_mut(k).zip(lb.chunks_exact(k)) {
        for (j, a) in tmp.iter_mut().enumerate() {
            *a = arow[j] + brow[j];
        }
        let z = log_sum_exp(&tmp);
        for (a, t) in arow.iter_mut().zip(&tmp) {
            *a = (t - z).exp();
        }
    }
    ll
}

/// Forward log-likelihood only (for `score`), `O(K)` extra memory, with the
/// same per-step rescue as the forward–backward pass.
pub(crate) fn forward_log_likelihood(c: &Compiled, logb: &[f64]) -> f64 {
    let k = c.k;
    let t = logb.len() / k;
    let mut prev = vec![0.0; k];
    let mut pred = vec![0.0; k];
    let mut cur = vec![0.0; k];
    let mut ll = 0.0;
    let mut s = 0.0;
    for n in 0..t {
        let lrow = &logb[n * k..(n + 1) * k];
        let mut m = lrow.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        if n == 0 {
            pred.copy_from_slice(&c.start);
        } else {
            predict(c, &prev, &mut pred);
        }
        for ((cv, pv), lv) in cur.iter_mut().zip(&pred).zip(lrow) {
            let z = lv - m;
            *cv = if z < LN_TINY || *pv < TINY {
                0.0
            } else {
                pv * z.exp()
            };
        }
        if (!m.is_finite() || !normalise(&mut cur, &mut s))
            && !rescue(&pred, lrow, &mut cur, &mut s, &mut m)
        {
            return forward_log_space(c, logb);
        }
        ll += s.ln() + m;
        std::mem::swap(&mut prev, &mut cur);
    }
    ll
}

fn forward_log_space(c: &Compiled, l: &[f64]) -> f64 {
    let k = c.k;
    let t = l.len() / k;
    let mut prev: Vec<f64> = (0..k).map(|j| c.log_start[j] + l[j]).collect();
    let mut cur = vec![0.0; k];
    let mut tmp = vec![0.0; k];
    for n in 1..t {
        for j in 0..k {
            for i in 0..k {
                tmp[i] = prev[i] + c.log_trans[i * k + j];
            }
            cur[j] = log_sum_exp(&tmp) + l[n * k + j];
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    log_sum_exp(&prev)
}

/// Viterbi: writes the most probable state path into `path` and returns its
/// log-probability. Ties go to the lowest state index (as in hmmlearn).
pub(crate) fn viterbi(c: &Compiled, logb: &[f64], path: &mut [usize]) -> f64 {
    let k = c.k;
    let t = logb.len() / k;
    let mut back = vec![0u32; t * k];
    let mut prev: Vec<f64> = (0..k).map(|j| c.log_start[j] + logb[j]).collect();
    let mut cur = vec![0.0; k];
    let mut tmp = vec![0.0; k];
    for n in 1..t {
        for j in 0..k {
            let col = &c.log_trans_t[j * k..(j + 1) * k];
            for ((tv, p), a) in tmp.iter_mut().zip(&prev).zip(col) {
                *tv = p + a;
            }
            let best = tmp.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let arg = tmp.iter().position(|&v| v == best).unwrap_or(0);
            back[n * k + j] = arg as u32;
            cur[j] = best + logb[n * k + j];
        }
        std::mem::swap(&mut prev, &mut cur);
    }
    let best = prev.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let mut s = prev.iter().position(|&v| v == best).unwrap_or(0);
    for n in (0..t).rev() {
        path[n] = s;
        if n > 0 {
            s = back[n * k + s] as usize;
        }
    }
    best
}
