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
//!
//! The files: [`var`] (the autoregression and its sampler), [`frame`] (the
//! frame residual and its speed scale), [`paced`] (the paced residual);
//! this module holds the kinds, the reconstruction residual they start
//! from, and the stored form of a model's residual.

mod frame;
mod paced;
mod var;

pub use frame::{frame_residual, frame_speeds, SpeedScale, SPEED_BINS};
pub use paced::{PacedResidual, PacedState, CORRELATION_FRAMES_RANGE};
pub use var::{is_stationary, ResidualVar, VarSampler, BURN_IN, VAR_ORDER};

use crate::error::{Error, Result};
use crate::pathlet::PathletSpace;
use crate::track::Track;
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

/// The reconstruction residual of a point sequence (`M × (D+1)`) in a
/// pathlet space: the behaviour columns of `x_i − x̂_i` for the points of
/// the offset-0 pathlets, in point order (`⌊M/l⌋·l × D`, row-major).
///
/// The points are in segments of `lengths` points (a track's
/// [`crate::pathlet::point_lengths`]), each segment on its own: returns the
/// residual rows and the number of rows of each segment.
pub(crate) fn reconstruction_residual_in(
    space: &PathletSpace,
    points: &[f64],
    lengths: &[usize],
) -> (Vec<f64>, Vec<usize>) {
    let p = space.point_dim();
    let mut res = Vec::new();
    let mut rows = Vec::with_capacity(lengths.len());
    for seg in segment_points(points, lengths, p) {
        let r = reconstruction_residual_one(space, seg);
        rows.push(r.len() / space.dims().max(1));
        res.extend_from_slice(&r);
    }
    (res, rows)
}

/// The points of each segment of `lengths` points (`p` values each).
pub(crate) fn segment_points<'a>(
    points: &'a [f64],
    lengths: &'a [usize],
    p: usize,
) -> impl Iterator<Item = &'a [f64]> + 'a {
    lengths.iter().scan(0usize, move |at, &m| {
        let s = &points[*at * p..(*at + m) * p];
        *at += m;
        Some(s)
    })
}

fn reconstruction_residual_one(space: &PathletSpace, points: &[f64]) -> Vec<f64> {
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
    /// training track they were resampled from (each of its segments on its
    /// own: nothing is fitted across a cut).
    pub fn fit(
        kind: ResidualKind,
        space: &PathletSpace,
        points: &[f64],
        track: &Track,
    ) -> Result<Residual> {
        Ok(match kind {
            ResidualKind::Independent => Residual::Independent,
            ResidualKind::Var => Residual::Var(ResidualVar::fit_space_in(
                space,
                points,
                &crate::pathlet::point_lengths(track),
            )?),
            ResidualKind::Frame => Residual::Frame(ResidualVar::fit_frames(space, points, track)?),
            ResidualKind::Paced => Residual::Paced(PacedResidual::fit(space, points, track)?),
        })
    }
}

/// The serialised form of [`Residual`], flattened into model bodies.
#[derive(Debug, Clone, Default, Serialize, Deserialize, PartialEq)]
pub(crate) struct ResidualFields {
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
    pub(crate) fn from_residual(r: &Residual) -> ResidualFields {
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
    pub(crate) fn to_residual(&self, dims: usize) -> Result<Residual> {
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
    use super::paced::max_log_tau;
    use super::*;
    use rand::SeedableRng;
    use rand_distr::Distribution;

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
