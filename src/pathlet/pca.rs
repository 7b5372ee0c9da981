//! Steps 4–5 of pathlet space: pathlets of `l` points sliced from a point
//! sequence at every offset, and the eigen-decomposition of their covariance.

use crate::error::{Error, Result};
use nalgebra::{DMatrix, SymmetricEigen};

/// Slices the raw (un-projected) pathlets of `l` points from a point sequence
/// (M × p): one sequence per offset `o = 0 … l−1` (only those with at least
/// `min_len` pathlets; all offsets when `all_offsets`, otherwise offset 0 only).
/// Returns (offset, pathlet count) pairs; pathlet `j` of offset `o` is the
/// contiguous slice `points[(o + j l)·p .. (o + (j+1) l)·p]`.
pub fn pathlet_layout(
    m: usize,
    l: usize,
    all_offsets: bool,
    min_len: usize,
) -> Vec<(usize, usize)> {
    pathlet_layout_in(&[m], l, all_offsets, min_len)
}

/// [`pathlet_layout`] of points in segments of `lengths` points each (one
/// after another): for each offset, one sequence per segment, each inside
/// its segment, so that no pathlet spans two. Returns (first point, pathlet
/// count) pairs; pathlet `j` of a pair `(s, c)` is
/// `points[(s + j l)·p .. (s + (j+1) l)·p]`.
pub fn pathlet_layout_in(
    lengths: &[usize],
    l: usize,
    all_offsets: bool,
    min_len: usize,
) -> Vec<(usize, usize)> {
    let offs = if all_offsets { l } else { 1 };
    let mut out = Vec::new();
    for o in 0..offs {
        let mut at = 0;
        for &m in lengths {
            if o < m {
                let c = (m - o) / l;
                if c >= min_len.max(1) {
                    out.push((at + o, c));
                }
            }
            at += m;
        }
    }
    out
}

/// (mean, eigenvalues descending, eigenvectors as columns, sample count).
pub(super) type Eigen = (Vec<f64>, Vec<f64>, DMatrix<f64>, usize);

/// The covariance eigen-spectrum (all eigenvalues, descending) and PCA of the
/// pathlets of length `l` of a point sequence, computed in chunks so that the
/// pathlet matrix is never held in memory. Returns (mean, eigenvalues,
/// eigenvectors as columns, pathlet count).
/// The mean and sample covariance of the pathlets of length `l` (the
/// `(mean, covariance, pathlet count)` of [`pathlet_eigen`]), accumulated in chunks.
fn pathlet_covariance(
    points: &[f64],
    lengths: &[usize],
    p: usize,
    l: usize,
    all_offsets: bool,
) -> Result<(Vec<f64>, DMatrix<f64>, usize)> {
    let m = points.len() / p;
    let layout = pathlet_layout_in(lengths, l, all_offsets, 1);
    let count: usize = layout.iter().map(|x| x.1).sum();
    if count < 2 {
        return Err(Error::invalid(format!(
            "{m} points give {count} pathlet(s) of length {l}: need at least 2 (use a longer track or shorter pathlets)"
        )));
    }
    let dim = l * p;
    let mut mean = vec![0.0; dim];
    for &(o, c) in &layout {
        for j in 0..c {
            let s = &points[(o + j * l) * p..(o + (j + 1) * l) * p];
            for (a, b) in mean.iter_mut().zip(s) {
                *a += b;
            }
        }
    }
    for v in &mut mean {
        *v /= count as f64;
    }
    let mut cov = DMatrix::<f64>::zeros(dim, dim);
    const CHUNK: usize = 1024;
    let mut buf: Vec<f64> = Vec::with_capacity(CHUNK * dim);
    let flush = |buf: &mut Vec<f64>, cov: &mut DMatrix<f64>| {
        if buf.is_empty() {
            return;
        }
        let rows = buf.len() / dim;
        let x = DMatrix::from_row_slice(rows, dim, buf);
        cov.gemm_tr(1.0, &x, &x, 1.0);
        buf.clear();
    };
    for &(o, c) in &layout {
        for j in 0..c {
            let s = &points[(o + j * l) * p..(o + (j + 1) * l) * p];
            buf.extend(s.iter().zip(&mean).map(|(a, b)| a - b));
            if buf.len() >= CHUNK * dim {
                flush(&mut buf, &mut cov);
            }
        }
    }
    flush(&mut buf, &mut cov);
    cov /= (count - 1) as f64;
    Ok((mean, cov, count))
}

pub(super) fn pathlet_eigen(
    points: &[f64],
    lengths: &[usize],
    p: usize,
    l: usize,
    all_offsets: bool,
) -> Result<Eigen> {
    let (mean, cov, count) = pathlet_covariance(points, lengths, p, l, all_offsets)?;
    let dim = l * p;
    let e = SymmetricEigen::new(cov);
    let mut order: Vec<usize> = (0..dim).collect();
    order.sort_by(|&a, &b| e.eigenvalues[b].total_cmp(&e.eigenvalues[a]));
    let vals: Vec<f64> = order.iter().map(|&i| e.eigenvalues[i].max(0.0)).collect();
    let vecs = DMatrix::from_fn(dim, dim, |r, c| e.eigenvectors[(r, order[c])]);
    Ok((mean, vals, vecs, count))
}

/// All eigenvalues (descending) of the covariance of the pathlets of length
/// `l` of a point sequence with `p` columns (Figure 3(a)).
///
/// Only eigenvalues are computed. With fewer pathlets `n` than dimensions
/// `d = l·p`, they come from the `n × n` Gram matrix `X Xᵀ / (n − 1)` of the
/// centred pathlets `X`: `X Xᵀ` and `Xᵀ X` share their non-zero eigenvalues
/// (if `Xᵀ X v = λ v` with `λ ≠ 0` then `X Xᵀ (X v) = λ (X v)`, `X v ≠ 0`), and
/// the other `d − n` eigenvalues of the covariance are 0 (its rank is at most
/// `n − 1`), so they are appended as zeros. The cost falls from `O(d³)` to
/// `O(n² d + n³)`.
pub fn pathlet_spectrum(points: &[f64], p: usize, l: usize, all_offsets: bool) -> Result<Vec<f64>> {
    pathlet_spectrum_in(points, &[points.len() / p], p, l, all_offsets)
}

/// [`pathlet_spectrum`] of points in segments of `lengths` points each
/// (pathlets never span two; see [`pathlet_layout_in`]).
pub fn pathlet_spectrum_in(
    points: &[f64],
    lengths: &[usize],
    p: usize,
    l: usize,
    all_offsets: bool,
) -> Result<Vec<f64>> {
    let dim = l * p;
    let layout = pathlet_layout_in(lengths, l, all_offsets, 1);
    let count: usize = layout.iter().map(|x| x.1).sum();
    let mut vals: Vec<f64> = if count >= 2 && count < dim {
        let mut x = DMatrix::<f64>::zeros(count, dim);
        let mut r = 0;
        for &(o, c) in &layout {
            for j in 0..c {
                let s = &points[(o + j * l) * p..(o + (j + 1) * l) * p];
                for (col, v) in s.iter().enumerate() {
                    x[(r, col)] = *v;
                }
                r += 1;
            }
        }
        let mean = x.row_mean();
        for mut row in x.row_iter_mut() {
            row -= &mean;
        }
        let g = (&x * x.transpose()) / (count - 1) as f64;
        let mut v: Vec<f64> = g.symmetric_eigenvalues().iter().copied().collect();
        v.resize(dim, 0.0);
        v
    } else {
        let (_, cov, _) = pathlet_covariance(points, lengths, p, l, all_offsets)?;
        cov.symmetric_eigenvalues().iter().copied().collect()
    };
    vals.sort_by(|a, b| b.total_cmp(a));
    Ok(vals.into_iter().map(|v| v.max(0.0)).collect())
}
