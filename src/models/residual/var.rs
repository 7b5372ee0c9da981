//! The `var` residual: a vector autoregression of the residual sequence,
//! and the sampler that draws it (also the engine of the `frame` residual).
//!
//! # The model
//! With `y_t = r_t − μ` (the residual less its mean, `μ` per column),
//!
//! `y_{t,j} = Σ_{k=1}^{p} φ_{jk} y_{t−k,j} + e_{t,j}`,  `e_t ~ N(0, Σ_e)`,
//!
//! i.e. a VAR(p) whose coefficient matrices `Φ_k = diag(φ_{·k})` are diagonal
//! (Lütkepohl, *New Introduction to Multiple Time Series Analysis*, 2005,
//! §3.2, estimated column by column; a full `Φ_k` would cost `p·D²` per
//! generated point instead of `p·D`, and cross-column dynamics are a second-order
//! effect next to the cross-column correlation `Σ_e` keeps).
//!
//! **Fitting** (least squares, Lütkepohl §3.2.1): for each column `j`, the
//! normal equations `G φ_j = b` with `G_{kk'} = Σ_t y_{t−k,j} y_{t−k',j}` and
//! `b_k = Σ_t y_{t,j} y_{t−k,j}` (sums over `t = p … n−1`) are solved by
//! Cholesky (`p × p`, a relative ridge of 1e-9 keeps `G` positive
//! definite). A column whose estimated AR polynomial is not stationary (a
//! root on or inside the unit circle; checked on the companion matrix's
//! spectral radius) keeps `φ_j = 0`: white noise of its own variance. The
//! innovation covariance is the mean outer product of the fitted
//! innovations `ê_t`, stored as its lower Cholesky factor `L` (`Σ_e = L Lᵀ`);
//! if `Σ_e` is not positive definite (a column that never varies) its
//! diagonal is floored at 1e-12 of the mean column variance first.
//!
//! **Generation**: `e_t = L z_t` with `z_t ~ N(0, I)`, then the recursion
//! above; the first points come after [`BURN_IN`] steps from `y = 0`, so the
//! draws start close to the stationary distribution (for the fitted
//! processes the AR memory is a few points).

use super::frame::{frame_speeds, SpeedScale};
use super::reconstruction_residual_in;
use crate::error::{Error, Result};
use crate::pathlet::PathletSpace;
use nalgebra::{DMatrix, DVector};
use rand_distr::Distribution;
use serde::{Deserialize, Serialize};

/// Order `p` of the fitted autoregression.
pub const VAR_ORDER: usize = 2;
/// Generation steps run before the first residual is used.
pub const BURN_IN: usize = 64;

/// A fitted residual autoregression (see the module docs). Stored in the
/// model files as the `residual_var` field.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct ResidualVar {
    /// Order `p`.
    pub order: usize,
    /// Columns `D` (behaviour columns of the pathlet space).
    pub dims: usize,
    /// Residual mean per column, `μ`.
    pub mean: Vec<f64>,
    /// AR coefficients per column: `coef[j][k]` is `φ_{j,k+1}` (lag `k + 1`).
    pub coef: Vec<Vec<f64>>,
    /// Lower Cholesky factor of the innovation covariance, rows (`D × D`).
    pub innovation_chol: Vec<Vec<f64>>,
    /// Sample variance of the residual per column (what a draw should show).
    pub variance: Vec<f64>,
    /// Residual vectors fitted on.
    pub n: usize,
    /// For the frame residual: how its size follows the motion (absent: a
    /// stationary draw).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub speed_scale: Option<SpeedScale>,
}

impl ResidualVar {
    /// Fits the autoregression to a residual sequence (`n × dims`, row-major).
    pub fn fit(res: &[f64], dims: usize, order: usize) -> Result<ResidualVar> {
        let n = res.len().checked_div(dims).unwrap_or(0);
        ResidualVar::fit_in(res, dims, order, &[n])
    }

    /// [`Self::fit`] to residual sequences of `lengths` rows each, one after
    /// another: one mean, variance and autoregression for all, but every
    /// lag stays inside its sequence.
    pub fn fit_in(
        res: &[f64],
        dims: usize,
        order: usize,
        lengths: &[usize],
    ) -> Result<ResidualVar> {
        if dims == 0 || res.len() % dims != 0 || lengths.iter().sum::<usize>() * dims != res.len() {
            return Err(Error::invalid(
                "residual: data is not a whole number of rows",
            ));
        }
        let n = res.len() / dims;
        if n < 10 * (order + 1) + dims {
            return Err(Error::invalid(format!(
                "residual: {n} vectors are too few for an order-{order} autoregression in {dims} dimensions"
            )));
        }
        if let Some(i) = res.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(format!("residual: value {i} is not finite")));
        }
        let mean: Vec<f64> = (0..dims)
            .map(|j| (0..n).map(|t| res[t * dims + j]).sum::<f64>() / n as f64)
            .collect();
        let y = |t: usize, j: usize| res[t * dims + j] - mean[j];
        let variance: Vec<f64> = (0..dims)
            .map(|j| (0..n).map(|t| y(t, j).powi(2)).sum::<f64>() / n as f64)
            .collect();
        // the rows `t` with `order` predecessors in their own sequence
        let lagged: Vec<std::ops::Range<usize>> = lengths
            .iter()
            .scan(0usize, |at, &len| {
                let r = *at + order.min(len)..*at + len;
                *at += len;
                Some(r)
            })
            .collect();
        let rows: usize = lagged.iter().map(|r| r.len()).sum();
        if rows == 0 {
            return Err(Error::invalid(format!(
                "residual: no sequence is longer than the order-{order} autoregression"
            )));
        }
        let mut coef = Vec::with_capacity(dims);
        for j in 0..dims {
            let mut g = DMatrix::<f64>::zeros(order, order);
            let mut b = DVector::<f64>::zeros(order);
            for t in lagged.iter().flat_map(|r| r.clone()) {
                for k in 0..order {
                    let yk = y(t - k - 1, j);
                    b[k] += y(t, j) * yk;
                    for k2 in 0..order {
                        g[(k, k2)] += yk * y(t - k2 - 1, j);
                    }
                }
            }
            let ridge =
                1e-9 * (0..order).map(|k| g[(k, k)]).sum::<f64>().max(1e-300) / order.max(1) as f64;
            for k in 0..order {
                g[(k, k)] += ridge;
            }
            let phi: Vec<f64> = match g.cholesky() {
                Some(c) => c.solve(&b).iter().copied().collect(),
                None => vec![0.0; order],
            };
            coef.push(
                if phi.iter().all(|v| v.is_finite()) && is_stationary(&phi) {
                    phi
                } else {
                    vec![0.0; order]
                },
            );
        }
        // innovation covariance
        let mut s = DMatrix::<f64>::zeros(dims, dims);
        let mut e = DVector::<f64>::zeros(dims);
        for t in lagged.iter().flat_map(|r| r.clone()) {
            for j in 0..dims {
                let pred: f64 = (0..order).map(|k| coef[j][k] * y(t - k - 1, j)).sum();
                e[j] = y(t, j) - pred;
            }
            s.ger(1.0, &e, &e, 1.0);
        }
        s /= rows as f64;
        let floor = 1e-12 * variance.iter().sum::<f64>().max(1e-300) / dims as f64;
        let chol = match s.clone().cholesky() {
            Some(c) => c,
            None => {
                for j in 0..dims {
                    s[(j, j)] = s[(j, j)].max(floor) + floor;
                }
                s.cholesky().ok_or_else(|| {
                    Error::invalid("residual: the innovation covariance is not positive definite")
                })?
            }
        };
        let l = chol.l();
        Ok(ResidualVar {
            order,
            dims,
            mean,
            coef,
            innovation_chol: (0..dims)
                .map(|r| (0..=r).map(|c| l[(r, c)]).collect())
                .collect(),
            variance,
            n,
            speed_scale: None,
        })
    }

    /// Fits the autoregression to the reconstruction residual of a pathlet
    /// space's training points (`M × (D+1)`): the offset-0 pathlets are
    /// projected and decoded, and the behaviour columns of `x_i − x̂_i`, in
    /// point order, are the residual sequence.
    pub fn fit_space(space: &PathletSpace, points: &[f64]) -> Result<ResidualVar> {
        ResidualVar::fit_space_in(space, points, &[points.len() / space.point_dim()])
    }

    /// [`Self::fit_space`] on points in segments of `lengths` points (a
    /// track's [`crate::pathlet::point_lengths`]), each its own sequence.
    pub fn fit_space_in(
        space: &PathletSpace,
        points: &[f64],
        lengths: &[usize],
    ) -> Result<ResidualVar> {
        let (res, rows) = reconstruction_residual_in(space, points, lengths);
        ResidualVar::fit_in(&res, space.dims(), VAR_ORDER, &rows)
    }

    /// Checks the shapes and values of a deserialised model.
    pub fn validate(&self, dims: usize) -> Result<()> {
        let bad = |m: &str| Err(Error::invalid(format!("residual_var: {m}")));
        if self.dims != dims {
            return bad(&format!(
                "has {} columns but the pathlet space has {dims}",
                self.dims
            ));
        }
        if self.order == 0 || self.order > 16 {
            return bad("order must be in 1..=16");
        }
        if self.mean.len() != dims
            || self.variance.len() != dims
            || self.coef.len() != dims
            || self.coef.iter().any(|c| c.len() != self.order)
            || self.innovation_chol.len() != dims
            || self
                .innovation_chol
                .iter()
                .enumerate()
                .any(|(r, row)| row.len() != r + 1)
        {
            return bad("wrong shape");
        }
        let all = self
            .mean
            .iter()
            .chain(&self.variance)
            .chain(self.coef.iter().flatten())
            .chain(self.innovation_chol.iter().flatten());
        if all.into_iter().any(|v| !v.is_finite()) {
            return bad("values must be finite");
        }
        if self.coef.iter().any(|c| !is_stationary(c)) {
            return bad("an AR polynomial is not stationary");
        }
        if let Some(sc) = &self.speed_scale {
            if sc.edges.len() + 1 != sc.scale.len() || sc.scale.iter().any(|r| r.len() != dims) {
                return bad("speed_scale has the wrong shape");
            }
            if sc.edges.iter().any(|e| !e.is_finite()) || sc.edges.windows(2).any(|w| w[0] > w[1]) {
                return bad("speed_scale edges must be finite and increasing");
            }
            if sc
                .scale
                .iter()
                .flatten()
                .any(|v| !(v.is_finite() && *v > 0.0))
            {
                return bad("speed_scale values must be finite and positive");
            }
        }
        Ok(())
    }

    /// A generator of residual draws (see the module docs), started after
    /// [`BURN_IN`] steps.
    pub fn sampler<R: rand::Rng>(&self, rng: &mut R) -> VarSampler<'_> {
        let mut s = VarSampler {
            var: self,
            hist: vec![0.0; self.order * self.dims],
            head: 0,
            z: vec![0.0; self.dims],
        };
        let mut sink = vec![0.0; self.dims];
        for _ in 0..BURN_IN {
            s.next_into(&mut sink, rng);
        }
        s
    }
}

/// The running state of a [`ResidualVar`] draw: the last `p` centred residuals.
#[derive(Debug, Clone)]
pub struct VarSampler<'a> {
    var: &'a ResidualVar,
    /// Ring buffer of the last `p` centred vectors; `head` is the newest.
    hist: Vec<f64>,
    head: usize,
    z: Vec<f64>,
}

impl VarSampler<'_> {
    /// The next residual vector `r_t = μ + y_t`, written into `out` (`D`).
    pub fn next_into<R: rand::Rng>(&mut self, out: &mut [f64], rng: &mut R) {
        let v = self.var;
        let (d, p) = (v.dims, v.order);
        for z in self.z.iter_mut() {
            *z = rand_distr::StandardNormal.sample(rng);
        }
        let next = (self.head + 1) % p;
        for (j, (o, (row, coef))) in out[..d]
            .iter_mut()
            .zip(v.innovation_chol.iter().zip(&v.coef))
            .enumerate()
        {
            let mut y: f64 = row.iter().zip(&self.z).map(|(a, b)| a * b).sum();
            for (k, phi) in coef.iter().enumerate() {
                // lag k + 1 is k slots behind the head
                let slot = (self.head + p - k) % p;
                y += phi * self.hist[slot * d + j];
            }
            *o = y;
        }
        self.hist[next * d..(next + 1) * d].copy_from_slice(&out[..d]);
        self.head = next;
        for (o, m) in out.iter_mut().zip(&v.mean) {
            *o += m;
        }
    }

    /// Adds one residual draw to every frame of `data` (rows of `D`).
    ///
    /// With a [`SpeedScale`], each draw is scaled by the bin of the frame's
    /// speed in `data` before the residual is added.
    pub fn add_to_frames<R: rand::Rng>(&mut self, data: &mut [f64], rng: &mut R) {
        let d = self.var.dims;
        let speeds = self.var.speed_scale.as_ref().map(|_| frame_speeds(data, d));
        let mut r = vec![0.0; d];
        for (t, x) in data.chunks_mut(d).enumerate() {
            self.next_into(&mut r, rng);
            if let (Some(sc), Some(sp)) = (&self.var.speed_scale, &speeds) {
                for (v, s) in r.iter_mut().zip(&sc.scale[sc.bin(sp[t])]) {
                    *v *= s;
                }
            }
            for (a, b) in x.iter_mut().zip(&r) {
                *a += b;
            }
        }
    }

    /// Adds one residual draw to the behaviour columns of every point in
    /// `points` (rows of `D + 1`; the time column is left alone).
    pub(crate) fn add_to_points<R: rand::Rng>(&mut self, points: &mut [f64], rng: &mut R) {
        let d = self.var.dims;
        let mut r = vec![0.0; d];
        for x in points.chunks_mut(d + 1) {
            self.next_into(&mut r, rng);
            for (a, b) in x.iter_mut().zip(&r) {
                *a += b;
            }
        }
    }
}

/// Whether the AR polynomial `1 − Σ φ_k z^k` has all roots outside the unit
/// circle: the companion matrix's eigenvalues lie strictly inside it.
pub fn is_stationary(phi: &[f64]) -> bool {
    let p = phi.len();
    if p == 0 {
        return true;
    }
    let c = DMatrix::from_fn(p, p, |r, col| {
        if r == 0 {
            phi[col]
        } else if r == col + 1 {
            1.0
        } else {
            0.0
        }
    });
    c.complex_eigenvalues()
        .iter()
        .all(|e| e.norm() < 1.0 - 1e-9)
}
