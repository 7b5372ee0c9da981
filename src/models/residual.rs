//! The reconstruction residual of pathlet space, and how generation adds it back.
//!
//! A pathlet's PCA coordinates keep the smooth, correlated part of the
//! motion; the *reconstruction residual* `r_i = x_i − x̂_i` (a training point
//! minus its own pathlet reconstruction, behaviour columns only: the time
//! column stays a function of the pathlets) is what the dropped modes carry.
//! Every model that draws whole pathlets (`jphmm`, `pathlet_hmm`,
//! `smoothed_pathlet_hmm`) adds a draw of it back, in one of three ways
//! ([`ResidualKind`], experiment key `[models] residual`, command line
//! `--residual`): the first two to the points it decodes, the third to the
//! frames they become (for the smoothed pathlet HMM, after its smoothing):
//!
//! * `independent` — probabilistic PCA (Tipping & Bishop 1999): every
//!   behaviour value of a decoded pathlet gets independent Gaussian noise
//!   with the standard deviation of the dropped modes at that pathlet
//!   coordinate ([`crate::pathlet::PathletSpace::add_residual`]). No
//!   correlation between columns, nor from one point to the next.
//! * `var` — a vector autoregression of order [`VAR_ORDER`] fitted to the
//!   training track's residual sequence ([`ResidualVar`]): each column
//!   follows its own AR(p), and the innovations are jointly Gaussian with a
//!   full covariance, so the residual keeps both its temporal
//!   autocorrelation and its correlation across columns (a tracker's errors
//!   move a whole feature group together).
//! * `frame` — the same autoregression, fitted instead to the *frame
//!   residual* ([`frame_residual`]: the training track minus its pathlet
//!   reconstruction, brought back to the track's frames), and drawn once per
//!   output frame after the PCHIP, its size following the speed of the
//!   frame it is added to ([`SpeedScale`]). What the points' residual cannot
//!   hold — a tracker's frame-to-frame error, which the PCHIP between points
//!   smooths away — is drawn where it occurred, on the frames.
//!
//! # The VAR model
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

use crate::error::{Error, Result};
use crate::pathlet::PathletSpace;
use crate::track::Track;
use nalgebra::{DMatrix, DVector};
use rand_distr::Distribution;
use serde::{Deserialize, Serialize};

/// How generation adds the reconstruction residual back (see the module docs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ResidualKind {
    /// Independent Gaussian noise per behaviour value (probabilistic PCA).
    /// What model files written before the residual model existed use.
    #[default]
    Independent,
    /// A vector autoregression fitted to the training residual ([`ResidualVar`]).
    Var,
    /// A vector autoregression fitted to the *frame* residual: the training
    /// track minus its pathlet reconstruction at the track's frame rate
    /// ([`frame_residual`]), drawn once per output frame after the PCHIP.
    Frame,
}

impl ResidualKind {
    /// All three, in option order.
    pub const ALL: [ResidualKind; 3] = [
        ResidualKind::Independent,
        ResidualKind::Var,
        ResidualKind::Frame,
    ];
    /// The spelling in files and on the command line.
    pub const fn as_str(self) -> &'static str {
        match self {
            ResidualKind::Independent => "independent",
            ResidualKind::Var => "var",
            ResidualKind::Frame => "frame",
        }
    }
    /// Parses `independent`, `var` or `frame`.
    pub fn parse(s: &str) -> Result<ResidualKind> {
        ResidualKind::ALL
            .into_iter()
            .find(|k| k.as_str() == s.trim())
            .ok_or_else(|| {
                Error::invalid(format!(
                    "unknown residual {s:?}: expected independent, var or frame"
                ))
            })
    }
}

impl std::fmt::Display for ResidualKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.as_str())
    }
}

impl std::str::FromStr for ResidualKind {
    type Err = Error;
    fn from_str(s: &str) -> Result<ResidualKind> {
        ResidualKind::parse(s)
    }
}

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

/// Number of speed bins of a [`SpeedScale`] (deciles of the training
/// reconstruction's frame speed).
pub const SPEED_BINS: usize = 10;

/// How the frame residual's standard deviation follows the motion of the
/// frames it is added to: the frame speed `s_t = ‖x̂_t − x̂_{t−1}‖` of the
/// reconstruction (`t = 0` takes frame 1's) falls in one of [`SPEED_BINS`]
/// bins, and column `j` of the residual is `scale[b][j]` times a draw of the
/// stationary autoregression fitted to the residual divided by the same
/// scales. A tracker's error is the same in still and moving frames, the
/// representation's error grows with the motion; the scale keeps both.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SpeedScale {
    /// Upper edges of the first `B − 1` bins, increasing (track units per frame).
    pub edges: Vec<f64>,
    /// Standard-deviation multiplier per bin (rows, `B`) and column (`D`).
    pub scale: Vec<Vec<f64>>,
}

impl SpeedScale {
    /// The bin of a frame speed.
    pub fn bin(&self, speed: f64) -> usize {
        bin_of(&self.edges, speed)
    }

    /// Fits the scales of a residual (`n × d`) on the speeds of the frames it
    /// belongs to: the bin edges are the speed deciles, and `scale[b][j]` is
    /// the root mean square of column `j`'s centred residual over the frames
    /// in bin `b`, over its root mean square over all frames (floored at 1e-3).
    /// With no frames every scale is 1.
    pub fn fit(res: &[f64], d: usize, speeds: &[f64]) -> SpeedScale {
        let n = speeds.len();
        if n == 0 {
            return SpeedScale {
                edges: vec![0.0; SPEED_BINS - 1],
                scale: vec![vec![1.0; d]; SPEED_BINS],
            };
        }
        let mut sorted = speeds.to_vec();
        sorted.sort_by(f64::total_cmp);
        let edges: Vec<f64> = (1..SPEED_BINS)
            .map(|b| sorted[(b * n / SPEED_BINS).min(n - 1)])
            .collect();
        let mean: Vec<f64> = (0..d)
            .map(|j| (0..n).map(|t| res[t * d + j]).sum::<f64>() / n as f64)
            .collect();
        let mut all = vec![0.0; d];
        let mut per = vec![vec![0.0; d]; SPEED_BINS];
        let mut count = vec![0usize; SPEED_BINS];
        for t in 0..n {
            let b = bin_of(&edges, speeds[t]);
            count[b] += 1;
            for j in 0..d {
                let y = (res[t * d + j] - mean[j]).powi(2);
                all[j] += y;
                per[b][j] += y;
            }
        }
        let scale = per
            .iter()
            .zip(&count)
            .map(|(row, &c)| {
                row.iter()
                    .zip(&all)
                    .map(|(&s, &a)| {
                        if c == 0 || a <= 0.0 {
                            1.0
                        } else {
                            ((s / c as f64) / (a / n as f64)).sqrt().max(1e-3)
                        }
                    })
                    .collect()
            })
            .collect();
        SpeedScale { edges, scale }
    }
}

/// The bin of `speed` among increasing upper `edges`.
fn bin_of(edges: &[f64], speed: f64) -> usize {
    edges.partition_point(|&e| e < speed)
}

/// Frame speeds `‖x_t − x_{t−1}‖` of row-major frames of `d` columns
/// (frame 0 takes frame 1's; a single frame is still).
pub fn frame_speeds(data: &[f64], d: usize) -> Vec<f64> {
    let n = data.len() / d;
    let mut s: Vec<f64> = (0..n)
        .map(|t| {
            if t == 0 {
                return 0.0;
            }
            data[(t - 1) * d..t * d]
                .iter()
                .zip(&data[t * d..(t + 1) * d])
                .map(|(a, b)| (b - a) * (b - a))
                .sum::<f64>()
                .sqrt()
        })
        .collect();
    if n > 1 {
        s[0] = s[1];
    }
    s
}

impl ResidualVar {
    /// Fits the autoregression to a residual sequence (`n × dims`, row-major).
    pub fn fit(res: &[f64], dims: usize, order: usize) -> Result<ResidualVar> {
        if dims == 0 || res.len() % dims != 0 {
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
        let mut coef = Vec::with_capacity(dims);
        for j in 0..dims {
            let mut g = DMatrix::<f64>::zeros(order, order);
            let mut b = DVector::<f64>::zeros(order);
            for t in order..n {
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
        let rows = n - order;
        for t in order..n {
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
        let res = reconstruction_residual(space, points);
        ResidualVar::fit(&res, space.dims(), VAR_ORDER)
    }

    /// Fits the autoregression to the frame residual of a training track
    /// ([`frame_residual`]).
    pub fn fit_frames(space: &PathletSpace, points: &[f64], track: &Track) -> Result<ResidualVar> {
        let d = space.dims();
        let (mut res, rec) = frame_residual(space, points, track)?;
        let speeds = frame_speeds(&rec, d);
        if speeds.len() < 10 * SPEED_BINS {
            return Err(Error::invalid(format!(
                "residual: {} frames are too few to fit the frame residual (at least {})",
                speeds.len(),
                10 * SPEED_BINS
            )));
        }
        let sc = SpeedScale::fit(&res, d, &speeds);
        for (t, row) in res.chunks_mut(d).enumerate() {
            let k = &sc.scale[sc.bin(speeds[t])];
            for (v, s) in row.iter_mut().zip(k) {
                *v /= s;
            }
        }
        let mut v = ResidualVar::fit(&res, d, VAR_ORDER)?;
        v.speed_scale = Some(sc);
        Ok(v)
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
    pub fn add_to_points<R: rand::Rng>(&mut self, points: &mut [f64], rng: &mut R) {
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

/// The reconstruction residual of a point sequence (`M × (D+1)`) in a
/// pathlet space: the behaviour columns of `x_i − x̂_i` for the points of
/// the offset-0 pathlets, in point order (`⌊M/l⌋·l × D`, row-major).
pub fn reconstruction_residual(space: &PathletSpace, points: &[f64]) -> Vec<f64> {
    let p = space.point_dim();
    let d = space.dims();
    let seqs = space.pathlets(points, false, 1);
    let back = space.decode_sequence(&seqs.data);
    let mut res = Vec::with_capacity(back.len() / p * d);
    for (x, xh) in points.chunks(p).zip(back.chunks(p)) {
        res.extend(x[..d].iter().zip(&xh[..d]).map(|(a, b)| a - b));
    }
    res
}

/// The frame residual of a training track: its frames minus their pathlet
/// reconstruction (`frames × D`, row-major, over the frames the offset-0
/// pathlets cover). The reconstruction decodes the behaviour columns of each
/// point from its pathlet's PCA coordinates but keeps the point's own time
/// column, so the reconstructed points fall where the track's did, and is
/// brought back to the track's frames by the PCHIP generation uses
/// ([`PathletSpace::points_to_track`]).
pub fn frame_residual(
    space: &PathletSpace,
    points: &[f64],
    track: &Track,
) -> Result<(Vec<f64>, Vec<f64>)> {
    let p = space.point_dim();
    let d = space.dims();
    let seqs = space.pathlets(points, false, 1);
    let mut back = space.decode_sequence(&seqs.data);
    for (xh, x) in back.chunks_mut(p).zip(points.chunks(p)) {
        xh[d] = x[d];
    }
    let rec = space.points_to_track(&back, track.fps, Some(track.frames()))?;
    let n = rec.frames();
    let res = track.data[..n * d]
        .iter()
        .zip(&rec.data[..n * d])
        .map(|(a, b)| a - b)
        .collect();
    Ok((res, rec.data))
}

/// The residual a model adds back, as stored in its file (`residual` and
/// `residual_var` fields; files without them are `independent`).
#[derive(Debug, Clone, Default, PartialEq)]
pub enum Residual {
    /// [`ResidualKind::Independent`].
    #[default]
    Independent,
    /// [`ResidualKind::Var`] with its fitted model.
    Var(ResidualVar),
    /// [`ResidualKind::Frame`] with its fitted model.
    Frame(ResidualVar),
}

impl Residual {
    /// Which kind.
    pub fn kind(&self) -> ResidualKind {
        match self {
            Residual::Independent => ResidualKind::Independent,
            Residual::Var(_) => ResidualKind::Var,
            Residual::Frame(_) => ResidualKind::Frame,
        }
    }
    /// Fits the residual of `kind` on a space's training points and the
    /// training track they were resampled from.
    pub fn fit(
        kind: ResidualKind,
        space: &PathletSpace,
        points: &[f64],
        track: &Track,
    ) -> Result<Residual> {
        Ok(match kind {
            ResidualKind::Independent => Residual::Independent,
            ResidualKind::Var => Residual::Var(ResidualVar::fit_space(space, points)?),
            ResidualKind::Frame => Residual::Frame(ResidualVar::fit_frames(space, points, track)?),
        })
    }
}

/// The serialised form of [`Residual`], flattened into model bodies.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct ResidualFields {
    /// `independent` or `var` (absent in older files: `independent`).
    #[serde(default)]
    pub residual: ResidualKind,
    /// The fitted autoregression when `residual` is `var`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual_var: Option<ResidualVar>,
}

impl ResidualFields {
    /// From a residual.
    pub fn from_residual(r: &Residual) -> ResidualFields {
        match r {
            Residual::Independent => ResidualFields::default(),
            Residual::Var(v) => ResidualFields {
                residual: ResidualKind::Var,
                residual_var: Some(v.clone()),
            },
            Residual::Frame(v) => ResidualFields {
                residual: ResidualKind::Frame,
                residual_var: Some(v.clone()),
            },
        }
    }
    /// Back to a residual, checked against the space's behaviour columns.
    pub fn to_residual(&self, dims: usize) -> Result<Residual> {
        match (self.residual, &self.residual_var) {
            (ResidualKind::Independent, _) => Ok(Residual::Independent),
            (ResidualKind::Var, Some(v)) => {
                v.validate(dims)?;
                Ok(Residual::Var(v.clone()))
            }
            (ResidualKind::Frame, Some(v)) => {
                v.validate(dims)?;
                Ok(Residual::Frame(v.clone()))
            }
            (kind, None) => Err(Error::invalid(format!(
                "residual is \"{kind}\" but the file has no residual_var"
            ))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn stationarity_of_ar2() {
        assert!(is_stationary(&[0.5, 0.3]));
        assert!(is_stationary(&[1.2, -0.5]));
        assert!(!is_stationary(&[0.6, 0.5]));
        assert!(!is_stationary(&[1.0]));
        assert!(is_stationary(&[]));
    }

    #[test]
    fn kinds_parse() {
        for k in ResidualKind::ALL {
            assert_eq!(k.as_str().parse::<ResidualKind>().unwrap(), k);
        }
        assert!(ResidualKind::parse("ar").is_err());
    }

    #[test]
    fn a_sampler_is_deterministic_by_seed() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let res: Vec<f64> = (0..4000)
            .map(|_| rand_distr::StandardNormal.sample(&mut rng))
            .collect();
        let v = ResidualVar::fit(&res, 2, 2).unwrap();
        let draw = |s| {
            let mut r = rand_chacha::ChaCha8Rng::seed_from_u64(s);
            let mut smp = v.sampler(&mut r);
            let mut out = vec![0.0; 2];
            smp.next_into(&mut out, &mut r);
            out
        };
        assert_eq!(draw(1), draw(1));
        assert_ne!(draw(1), draw(2));
    }
}
