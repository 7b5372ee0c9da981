//! The reconstruction residual of pathlet space, and how generation adds it back.
//!
//! A pathlet's PCA coordinates keep the smooth, correlated part of the
//! motion; the *reconstruction residual* `r_i = x_i − x̂_i` (a training point
//! minus its own pathlet reconstruction, behaviour columns only: the time
//! column stays a function of the pathlets) is what the dropped modes carry.
//! Every model that draws whole pathlets (`jphmm`, `pathlet_hmm`,
//! `smoothed_pathlet_hmm`) adds a draw of it back, in one of four ways
//! ([`ResidualKind`], experiment key `[models] residual`, command line
//! `--residual`): the first two to the points it decodes, the third to the
//! frames they become (for the smoothed pathlet HMM, after its smoothing),
//! the fourth to both:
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
//! * `paced` — the residual of a process that lives on the frames, seen
//!   through points spaced by the motion ([`PacedResidual`]). The points'
//!   part is the independent residual's draw made a process in frame time
//!   (an Ornstein–Uhlenbeck process sampled at the points' times, so points
//!   a fraction of a frame apart get nearly the same residual, as the
//!   footage's do), and the frames' part is what the arc-length resampling
//!   leaves out between points: the training track minus the PCHIP through
//!   its own points, drawn per output frame with its size set by the spacing
//!   of the points around the frame (large between sparse points, where the
//!   face is still, near zero between dense ones). With the independent
//!   residual, a clip's roughness follows its pace: dense points each get
//!   independent noise, sparse points lose the tracker's error between
//!   them.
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
    /// The points' residual as a process in frame time, plus the
    /// resampling's frame residual by the points' spacing ([`PacedResidual`]).
    Paced,
}

impl ResidualKind {
    /// All four, in option order.
    pub const ALL: [ResidualKind; 4] = [
        ResidualKind::Independent,
        ResidualKind::Var,
        ResidualKind::Frame,
        ResidualKind::Paced,
    ];
    /// The spelling in files and on the command line.
    pub const fn as_str(self) -> &'static str {
        match self {
            ResidualKind::Independent => "independent",
            ResidualKind::Var => "var",
            ResidualKind::Frame => "frame",
            ResidualKind::Paced => "paced",
        }
    }
    /// Parses `independent`, `var`, `frame` or `paced`.
    pub fn parse(s: &str) -> Result<ResidualKind> {
        ResidualKind::ALL
            .into_iter()
            .find(|k| k.as_str() == s.trim())
            .ok_or_else(|| {
                Error::invalid(format!(
                    "unknown residual {s:?}: expected independent, var, frame or paced"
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

/// Bounds of the correlation time searched by [`PacedResidual::fit`], frames.
pub const CORRELATION_FRAMES_RANGE: [f64; 2] = [0.02, 100.0];

/// The `paced` residual (see the module docs): the points' residual as a
/// process in frame time, and the frame residual of the resampling itself
/// sized by the points' spacing. Stored in model files as `residual_paced`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PacedResidual {
    /// Correlation time `τ_c` of the points' residual, input frames: two
    /// successive points `Δτ` frames apart have correlation `exp(−Δτ/τ_c)`.
    pub correlation_frames: f64,
    /// The autoregression of the resampling's frame residual divided by its
    /// spacing scale (its `speed_scale` is absent).
    pub frames: ResidualVar,
    /// Standard-deviation multipliers of the resampling's frame residual by
    /// the `ln Δτ` of the point interval each frame falls in (the same
    /// binning as a [`SpeedScale`], keyed by spacing instead of speed).
    pub spacing_scale: SpeedScale,
}

/// The conditional Gaussian log-likelihood of unit-variance residuals under
/// the frame-time correlation `τ` (see [`PacedResidual::fit`]). Each pair
/// of successive points gives `(Δτ, Σ_j u_ij u_i+1,j, Σ_j u_ij², Σ_j u_i+1,j², columns)`.
fn paced_loglik(pairs: &[(f64, f64, f64, f64, f64)], tau: f64) -> f64 {
    pairs
        .iter()
        .map(|&(dt, xy, xx, yy, k)| {
            let rho = (-dt / tau).exp();
            let v = (1.0 - rho * rho).max(1e-9);
            -0.5 * ((yy - 2.0 * rho * xy + rho * rho * xx) / v + k * v.ln())
        })
        .sum()
}

impl PacedResidual {
    /// Fits both parts on a space's training points (`M × (D+1)`) and the
    /// training track they were resampled from.
    ///
    /// **The points' part.** `u_{i,j} = r_{i,j} / σ_{(i mod l),j}` is the
    /// reconstruction residual ([`reconstruction_residual`]) over the
    /// independent residual's own standard deviation at that pathlet
    /// coordinate (`space.residual_sd`), so `u` has unit variance. Modelled
    /// as an Ornstein–Uhlenbeck process sampled at the points' times,
    /// `u_{i+1} | u_i ~ N(ρ_i u_i, 1 − ρ_i²)` with `ρ_i = exp(−Δτ_i/τ_c)`
    /// (`Δτ_i` the step from point `i` to `i + 1`, frames), `τ_c` maximises
    /// the conditional log-likelihood summed over every successive pair and
    /// column: a grid over `ln τ_c` in [`CORRELATION_FRAMES_RANGE`], refined
    /// by golden-section search around the best grid point.
    ///
    /// **The frames' part.** The training track minus its own points
    /// brought back to its frames by the PCHIP (no PCA: what the arc-length
    /// resampling alone leaves out, a tracker's error between sparse
    /// points). Its per-column rms in each decile bin of the frames' point
    /// spacing gives the scale (as [`SpeedScale::fit`]), and the rescaled
    /// residual gets the order-[`VAR_ORDER`] autoregression.
    pub fn fit(space: &PathletSpace, points: &[f64], track: &Track) -> Result<PacedResidual> {
        let (p, d, l) = (space.point_dim(), space.dims(), space.length);
        let res = reconstruction_residual(space, points);
        let n = res.len() / d.max(1);
        if space.residual_sd.len() != l * p || n < 2 {
            return Err(Error::invalid(
                "residual: too few points to fit the paced residual",
            ));
        }
        let step = |i: usize| space.log_step(&points[i * p..(i + 1) * p]).exp();
        let mut pairs = Vec::with_capacity(n);
        for i in 0..n - 1 {
            let (a, b) = (i % l, (i + 1) % l);
            let (mut xy, mut xx, mut yy, mut k) = (0.0, 0.0, 0.0, 0.0);
            for j in 0..d {
                let (sa, sb) = (space.residual_sd[a * p + j], space.residual_sd[b * p + j]);
                if sa > 0.0 && sb > 0.0 {
                    let (x, y) = (res[i * d + j] / sa, res[(i + 1) * d + j] / sb);
                    xy += x * y;
                    xx += x * x;
                    yy += y * y;
                    k += 1.0;
                }
            }
            if k > 0.0 {
                pairs.push((step(i), xy, xx, yy, k));
            }
        }
        if pairs.is_empty() {
            return Err(Error::invalid(
                "residual: the independent residual is zero, nothing to pace",
            ));
        }
        let correlation_frames = max_log_tau(&pairs);

        let rs = space.points_to_track(points, track.fps, Some(track.frames()))?;
        let nf = rs.frames().min(track.frames());
        if nf < 10 * SPEED_BINS {
            return Err(Error::invalid(format!(
                "residual: {nf} frames are too few to fit the paced residual (at least {})",
                10 * SPEED_BINS
            )));
        }
        let mut fr: Vec<f64> = track.data[..nf * d]
            .iter()
            .zip(&rs.data[..nf * d])
            .map(|(a, b)| a - b)
            .collect();
        let keys = space.frame_log_steps(points, track.fps, nf);
        let spacing_scale = SpeedScale::fit(&fr, d, &keys);
        for (t, row) in fr.chunks_mut(d).enumerate() {
            for (v, s) in row
                .iter_mut()
                .zip(&spacing_scale.scale[spacing_scale.bin(keys[t])])
            {
                *v /= s;
            }
        }
        Ok(PacedResidual {
            correlation_frames,
            frames: ResidualVar::fit(&fr, d, VAR_ORDER)?,
            spacing_scale,
        })
    }

    /// Checks a deserialised model against the space's behaviour columns.
    pub fn validate(&self, dims: usize) -> Result<()> {
        let [lo, hi] = CORRELATION_FRAMES_RANGE;
        if !(self.correlation_frames >= lo && self.correlation_frames <= hi) {
            return Err(Error::invalid(format!(
                "residual_paced: correlation_frames must be in [{lo}, {hi}], got {}",
                self.correlation_frames
            )));
        }
        if self.frames.speed_scale.is_some() {
            return Err(Error::invalid(
                "residual_paced: frames must not have a speed_scale",
            ));
        }
        let mut v = self.frames.clone();
        v.speed_scale = Some(self.spacing_scale.clone());
        v.validate(dims)
            .map_err(|e| Error::invalid(format!("residual_paced: {e}")))
    }

    /// Adds the points' part to the points of `points[first..]` (whole
    /// pathlets, rows of `D + 1`, the first at a pathlet boundary), carrying
    /// the process on from the previous call through `state`.
    pub fn add_to_points<R: rand::Rng>(
        &self,
        space: &PathletSpace,
        points: &mut [f64],
        first: usize,
        state: &mut PacedState,
        rng: &mut R,
    ) {
        let (p, d, l) = (space.point_dim(), space.dims(), space.length);
        if space.residual_sd.len() != l * p {
            return;
        }
        state.u.resize(d, 0.0);
        let n = points.len() / p;
        for i in first..n {
            let rho = if i == 0 || !state.started {
                0.0
            } else {
                let lt = space.log_step(&points[(i - 1) * p..i * p]);
                (-lt.exp() / self.correlation_frames).exp()
            };
            let c = (1.0 - rho * rho).sqrt();
            let pos = (i - first) % l;
            for j in 0..d {
                let sd = space.residual_sd[pos * p + j];
                if sd > 0.0 {
                    let z: f64 = rand_distr::StandardNormal.sample(rng);
                    state.u[j] = rho * state.u[j] + c * z;
                    points[i * p + j] += sd * state.u[j];
                }
            }
            state.started = true;
        }
    }

    /// Adds the frames' part to a track's frames (`data`, rows of `D`) made
    /// from `points` at `out_fps`: frame `t` gets a draw of the
    /// autoregression times the scale of its point spacing.
    pub fn add_to_frames<R: rand::Rng>(
        &self,
        space: &PathletSpace,
        points: &[f64],
        out_fps: f64,
        data: &mut [f64],
        rng: &mut R,
    ) {
        let d = self.frames.dims;
        let keys = space.frame_log_steps(points, out_fps, data.len() / d.max(1));
        let mut s = self.frames.sampler(rng);
        let mut r = vec![0.0; d];
        for (x, &k) in data.chunks_mut(d).zip(&keys) {
            s.next_into(&mut r, rng);
            let sc = &self.spacing_scale.scale[self.spacing_scale.bin(k)];
            for ((a, b), c) in x.iter_mut().zip(&r).zip(sc) {
                *a += b * c;
            }
        }
    }
}

/// The running state of the points' part of a [`PacedResidual`] draw.
#[derive(Debug, Clone, Default)]
pub struct PacedState {
    /// The last point's unit-variance residual per column.
    u: Vec<f64>,
    /// Whether a point has been drawn.
    started: bool,
}

/// The `τ_c` maximising [`paced_loglik`]: a grid of 121 values over
/// `ln τ_c`, then golden-section search between the best one's neighbours.
fn max_log_tau(pairs: &[(f64, f64, f64, f64, f64)]) -> f64 {
    let [lo, hi] = CORRELATION_FRAMES_RANGE.map(f64::ln);
    let grid = 120;
    let at = |k: usize| lo + (hi - lo) * k as f64 / grid as f64;
    let f = |x: f64| paced_loglik(pairs, x.exp());
    let best = (0..=grid)
        .max_by(|&a, &b| f(at(a)).total_cmp(&f(at(b))))
        .unwrap_or(0);
    let (mut a, mut b) = (at(best.saturating_sub(1)), at((best + 1).min(grid)));
    let g = (5f64.sqrt() - 1.0) / 2.0;
    for _ in 0..60 {
        let (c, e) = (b - g * (b - a), a + g * (b - a));
        if f(c) >= f(e) {
            b = e;
        } else {
            a = c;
        }
    }
    ((a + b) / 2.0)
        .exp()
        .clamp(CORRELATION_FRAMES_RANGE[0], CORRELATION_FRAMES_RANGE[1])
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
    /// [`ResidualKind::Paced`] with its fitted model.
    Paced(PacedResidual),
}

impl Residual {
    /// Which kind.
    pub fn kind(&self) -> ResidualKind {
        match self {
            Residual::Independent => ResidualKind::Independent,
            Residual::Var(_) => ResidualKind::Var,
            Residual::Frame(_) => ResidualKind::Frame,
            Residual::Paced(_) => ResidualKind::Paced,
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
            ResidualKind::Paced => Residual::Paced(PacedResidual::fit(space, points, track)?),
        })
    }
}

/// The serialised form of [`Residual`], flattened into model bodies.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub struct ResidualFields {
    /// `independent`, `var`, `frame` or `paced` (absent in older files:
    /// `independent`).
    #[serde(default)]
    pub residual: ResidualKind,
    /// The fitted autoregression when `residual` is `var` or `frame`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual_var: Option<ResidualVar>,
    /// The fitted model when `residual` is `paced`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub residual_paced: Option<PacedResidual>,
}

impl ResidualFields {
    /// From a residual.
    pub fn from_residual(r: &Residual) -> ResidualFields {
        match r {
            Residual::Independent => ResidualFields::default(),
            Residual::Var(v) => ResidualFields {
                residual: ResidualKind::Var,
                residual_var: Some(v.clone()),
                ..ResidualFields::default()
            },
            Residual::Frame(v) => ResidualFields {
                residual: ResidualKind::Frame,
                residual_var: Some(v.clone()),
                ..ResidualFields::default()
            },
            Residual::Paced(v) => ResidualFields {
                residual: ResidualKind::Paced,
                residual_paced: Some(v.clone()),
                ..ResidualFields::default()
            },
        }
    }
    /// Back to a residual, checked against the space's behaviour columns.
    pub fn to_residual(&self, dims: usize) -> Result<Residual> {
        let missing = |field: &str| {
            Err(Error::invalid(format!(
                "residual is \"{}\" but the file has no {field}",
                self.residual
            )))
        };
        match self.residual {
            ResidualKind::Independent => Ok(Residual::Independent),
            ResidualKind::Var | ResidualKind::Frame => {
                let Some(v) = &self.residual_var else {
                    return missing("residual_var");
                };
                v.validate(dims)?;
                Ok(if self.residual == ResidualKind::Var {
                    Residual::Var(v.clone())
                } else {
                    Residual::Frame(v.clone())
                })
            }
            ResidualKind::Paced => {
                let Some(v) = &self.residual_paced else {
                    return missing("residual_paced");
                };
                v.validate(dims)?;
                Ok(Residual::Paced(v.clone()))
            }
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

    /// An Ornstein–Uhlenbeck process with `τ_c` frames, sampled at random
    /// spacings `Δτ`: `(Δτ_i, u_i, u_i+1)` sums of `d` columns.
    fn ou_pairs(tau: f64, n: usize, d: usize, seed: u64) -> Vec<(f64, f64, f64, f64, f64)> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let mut u: Vec<f64> = (0..d)
            .map(|_| rand_distr::StandardNormal.sample(&mut rng))
            .collect();
        (0..n)
            .map(|_| {
                let z: f64 = rand_distr::StandardNormal.sample(&mut rng);
                let dt = (0.7 * z).exp();
                let rho = (-dt / tau).exp();
                let (mut xy, mut xx, mut yy) = (0.0, 0.0, 0.0);
                for x in u.iter_mut() {
                    let e: f64 = rand_distr::StandardNormal.sample(&mut rng);
                    let y = rho * *x + (1.0 - rho * rho).sqrt() * e;
                    xy += *x * y;
                    xx += *x * *x;
                    yy += y * y;
                    *x = y;
                }
                (dt, xy, xx, yy, d as f64)
            })
            .collect()
    }

    #[test]
    fn the_paced_correlation_time_is_recovered_from_a_known_process() {
        for tau in [0.3, 1.6, 6.0] {
            let got = max_log_tau(&ou_pairs(tau, 4000, 6, 11));
            assert!((got / tau - 1.0).abs() < 0.08, "τ {tau}: got {got}");
        }
        // white noise: the shortest correlation time searched
        let white: Vec<_> = ou_pairs(1e-6, 2000, 4, 3);
        assert!(max_log_tau(&white) < 0.1);
    }

    #[test]
    fn the_paced_points_residual_has_the_residual_sd_and_the_frame_time_correlation() {
        use crate::pathlet::synthetic;
        let t = synthetic::track(200.0, 25.0, 4, 0.05, 2).track;
        let (space, _) = PathletSpace::fit(&t, 10, 0.9, Some(3), Some(0.2), None).unwrap();
        let (p, d, l) = (space.point_dim(), space.dims(), space.length);
        let frames = ResidualVar::fit(
            &(0..400 * d)
                .map(|k| ((k * 7919) % 13) as f64)
                .collect::<Vec<_>>(),
            d,
            2,
        )
        .unwrap();
        let paced = PacedResidual {
            correlation_frames: 2.0,
            frames,
            spacing_scale: SpeedScale::fit(&[], d, &[]),
        };
        // points one frame apart (ln Δτ = 0 is inside the track's range)
        assert!(space.log_step_range[0] < 0.0 && space.log_step_range[1] > 0.0);
        let n = 20_000 * l;
        let mut pts = vec![0.0; n * p];
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(4);
        let mut state = PacedState::default();
        // two calls carry the process on
        paced.add_to_points(&space, &mut pts[..n / 2 * p], 0, &mut state, &mut rng);
        paced.add_to_points(&space, &mut pts, n / 2, &mut state, &mut rng);
        let rho = (-1.0f64 / 2.0).exp();
        for pos in [0, l - 1] {
            for j in 0..d {
                let sd = space.residual_sd[pos * p + j];
                let at = |i: usize| pts[i * p + j];
                let idx: Vec<usize> = (pos..n - 1).step_by(l).collect();
                let var = idx.iter().map(|&i| at(i).powi(2)).sum::<f64>() / idx.len() as f64;
                assert!(
                    (var.sqrt() / sd - 1.0).abs() < 0.05,
                    "sd {} vs {sd}",
                    var.sqrt()
                );
                let c = idx.iter().map(|&i| at(i) * at(i + 1)).sum::<f64>()
                    / (idx.len() as f64 * sd * space.residual_sd[((pos + 1) % l) * p + j]);
                assert!((c - rho).abs() < 0.05, "lag-1 correlation {c} vs {rho}");
            }
        }
        // the time column is left alone
        assert!(pts.chunks(p).all(|x| x[d] == 0.0));
    }

    #[test]
    fn frames_take_the_spacing_of_the_interval_they_fall_in() {
        use crate::pathlet::synthetic;
        let t = synthetic::track(60.0, 25.0, 3, 0.05, 2).track;
        let (space, _) = PathletSpace::fit(&t, 10, 0.9, Some(3), Some(0.2), None).unwrap();
        let (p, d, a) = (space.point_dim(), space.dims(), space.time_scale);
        // steps of 2 frames, then 0.4 frames (both inside the track's range)
        let lts = [2f64.ln(), 0.4f64.ln()];
        assert!(lts
            .iter()
            .all(|x| (space.log_step_range[0]..=space.log_step_range[1]).contains(x)));
        let mut pts = vec![0.0; 8 * p];
        for i in 0..8 {
            pts[i * p + d] = a * lts[usize::from(i >= 3)];
        }
        let f = space.frame_log_steps(&pts, space.fps, 10);
        let near = |k: usize, want: f64| assert!((f[k] - want).abs() < 1e-12, "frame {k}: {f:?}");
        // points at frames 0, 2, 4, 6, 6.4, 6.8, 7.2, 7.6 (frames between them)
        for k in [1, 3, 5] {
            near(k, lts[0]);
        }
        near(7, lts[1]);
        // past the last point: the last interval's
        near(8, lts[1]);
        near(9, lts[1]);
    }
}
