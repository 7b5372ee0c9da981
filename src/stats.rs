//! Order statistics shared by the stages: the empirical quantile, the median,
//! the median of the values that are not NaN, and the upper median. Empty
//! input gives NaN, never a panic.

/// The `q`-quantile (`q` clamped to `[0, 1]`) of `sorted` (ascending) by
/// linear interpolation between order statistics (Hyndman & Fan 1996, type 7;
/// numpy's and R's default): with `h = (n − 1) q`,
/// `Q(q) = x₍⌊h⌋₎ + (h − ⌊h⌋)(x₍⌊h⌋₊₁₎ − x₍⌊h⌋₎)` (0-based order statistics).
/// NaN if `sorted` is empty.
pub fn quantile_sorted(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let h = (sorted.len() - 1) as f64 * q.clamp(0.0, 1.0);
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
}

/// The type-7 `q`-quantile of unsorted `values` (sorted by `f64::total_cmp`,
/// so NaNs sort last); NaN if empty. See [`quantile_sorted`].
pub fn quantile(values: &[f64], q: f64) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    quantile_sorted(&v, q)
}

/// The median of unsorted `values`: the middle order statistic, or the
/// midpoint of the two middle ones for an even count; NaN if empty.
pub fn median(values: &[f64]) -> f64 {
    quantile(values, 0.5)
}

/// The median of the values of `values` that are not NaN (see [`median`]);
/// NaN if there are none.
pub(crate) fn median_ignoring_nan(values: &[f64]) -> f64 {
    let v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    median(&v)
}

/// The upper median `x₍⌊n/2⌋₎` of unsorted `values` (0-based order statistic,
/// sorted by `f64::total_cmp`): the middle value for an odd count, the upper
/// of the two middle ones for an even count, so always a value that was
/// observed (the benchmarks report a run that was measured). NaN if empty.
pub fn upper_median(values: &[f64]) -> f64 {
    let mut v = values.to_vec();
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

/// Two-sample Kolmogorov–Smirnov distance `sup_x |F_a(x) − F_b(x)|`;
/// 1 when exactly one sample is empty, 0 when both are.
pub fn ks_distance(a: &[f64], b: &[f64]) -> f64 {
    match (a.is_empty(), b.is_empty()) {
        (true, true) => return 0.0,
        (true, false) | (false, true) => return 1.0,
        _ => {}
    }
    let mut a = a.to_vec();
    let mut b = b.to_vec();
    a.sort_by(f64::total_cmp);
    b.sort_by(f64::total_cmp);
    let (mut i, mut j, mut d) = (0usize, 0usize, 0.0f64);
    while i < a.len() && j < b.len() {
        let x = a[i].min(b[j]);
        while i < a.len() && a[i] <= x {
            i += 1;
        }
        while j < b.len() && b[j] <= x {
            j += 1;
        }
        d = d.max((i as f64 / a.len() as f64 - j as f64 / b.len() as f64).abs());
    }
    d
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn type_7_quantiles_and_empty_input() {
        let v = [4.0, 1.0, 3.0, 2.0];
        assert_eq!(median(&v), 2.5);
        assert_eq!(median(&[3.0, 9.0, 1.0]), 3.0);
        assert_eq!(quantile(&v, 0.25), 1.75);
        assert_eq!(quantile(&v, 1.0), 4.0);
        assert_eq!(quantile(&v, 2.0), 4.0);
        assert_eq!(quantile_sorted(&[7.0], 0.75), 7.0);
        assert!(median(&[]).is_nan());
        assert!(quantile_sorted(&[], 0.3).is_nan());
    }

    #[test]
    fn nan_skipping_and_upper_medians() {
        assert_eq!(median_ignoring_nan(&[4.0, 1.0, f64::NAN, 2.0, 3.0]), 2.5);
        assert!(median_ignoring_nan(&[f64::NAN]).is_nan());
        assert_eq!(upper_median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(upper_median(&[4.0, 1.0, 3.0, 2.0]), 3.0);
        assert!(upper_median(&[]).is_nan());
    }
}
