//! The smoothed pathlet HMM (section 6.3): the pathlet HMM's output with a
//! smoothing spline constructed through it in appearance space, and the
//! sequence synthesised by sampling along that smooth trajectory.
//!
//! # The smoothing
//! The generated points' behaviour part `c_i` (not the time column) is smoothed
//! by the discrete cubic smoothing spline (Whittaker–Henderson,
//! [`crate::pathlet::spline::whittaker`]): `z` minimises
//! `Σ‖c_i − z_i‖² + ρ Σ‖z_{i−1} − 2z_i + z_{i+1}‖²`. The track is then sampled
//! along the smoothed points at their generated times (PCHIP at 25 fps),
//! exactly as for the other models. The paper does not say how smooth; ρ is
//! chosen in one of two ways ([`Smoothing`]):
//!
//! * **GCV** (the default): ρ minimises the generalised cross-validation
//!   score `GCV(ρ) = n·RSS(ρ) / (n − tr H(ρ))²` of the smoothing spline fitted
//!   to the **training points'** behaviour part (the arc-length resampled
//!   training track the pathlet HMM was fitted on, all columns sharing one ρ;
//!   Craven & Wahba 1979, [`crate::pathlet::spline::whittaker_gcv`]): the
//!   smoothing that best predicts left-out training points, so the
//!   generated trajectory is smoothed as much as the training trajectory
//!   supports and no more.
//! * **A fixed period** (`smoothing_period`, points): ρ such that the
//!   response `1 / (1 + ρ(2 − 2cos ω)²)` is one half at that period.
//!
//! Uses the same fitted HMM as `pathlet_hmm` ("identical to the previous case,
//! except…"); `jphmm train` fits it once for both. Model file fields: `space`,
//! `hmm`, `fit` (as `pathlet_hmm`), `smoothing_version` (2; files without it
//! are version 1, a fixed period), `smoothing` (`"gcv"` or `"period"`),
//! `smoothing_period` (the fixed period, or for GCV the period at which the
//! chosen ρ's response is one half), `smoothing_rho` (the ρ used), and for
//! GCV `gcv` (`rho`, `gcv`, `edf` = tr H, `rss` at the minimum, and `n`, the
//! number of training points).

use super::pathlet_hmm::{Body, PathletHmm};
use super::{BehaviourModel, Fit, ModelName, Progress, TrainOptions, TrainingInfo, TrainingSet};
use crate::error::{Error, Result};
use crate::pathlet::spline::{
    whittaker, whittaker_gcv_in, whittaker_period_for_rho, whittaker_rho_for_period, GcvPoint,
};
use crate::track::Track;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Current `smoothing_version` of the model file body.
pub(crate) const SMOOTHING_VERSION: u32 = 2;

/// How the smoothed pathlet HMM's ρ was chosen.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Smoothing {
    /// Generalised cross-validation on the training points.
    Gcv,
    /// A fixed half-response period, in points.
    Period,
}

/// The GCV choice recorded in the model file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GcvRecord {
    /// The minimum of the criterion.
    #[serde(flatten)]
    pub point: GcvPoint,
    /// Number of training points it was computed on.
    pub n: usize,
}

fn version_1() -> u32 {
    1
}
fn by_period() -> Smoothing {
    Smoothing::Period
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct SmoothBody {
    #[serde(flatten)]
    inner: Body,
    #[serde(default = "version_1")]
    smoothing_version: u32,
    #[serde(default = "by_period")]
    smoothing: Smoothing,
    smoothing_period: f64,
    smoothing_rho: f64,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    gcv: Option<GcvRecord>,
}

/// A trained smoothed pathlet HMM.
#[derive(Debug, Clone)]
pub struct SmoothedPathletHmm {
    inner: PathletHmm,
    period: f64,
    rho: f64,
    smoothing: Smoothing,
    gcv: Option<GcvRecord>,
}

impl Fit for SmoothedPathletHmm {
    const NAME: ModelName = ModelName::SmoothedPathletHmm;
    fn load(path: &Path) -> Result<SmoothedPathletHmm> {
        SmoothedPathletHmm::load(path)
    }
    /// The shared pathlet space and pathlet HMM (the smoothing reports none).
    fn work(_opts: &TrainOptions) -> super::Work {
        super::Work {
            own: 0,
            shared: &[super::Shared::PathletSpace, super::Shared::PathletHmm],
        }
    }
    /// The pathlet HMM (shared with `pathlet_hmm`), then the smoothing: a
    /// fixed `smoothing_period` when given, else ρ by GCV on the training
    /// points.
    fn fit(
        data: &TrainingSet,
        opts: &TrainOptions,
        progress: Progress,
    ) -> Result<SmoothedPathletHmm> {
        let p = data.pathlet_hmm(opts, Self::NAME, progress)?.clone();
        if opts.smoothing_period.is_some() {
            return Ok(Self::from_pathlet_hmm(p, opts.smoothing_period));
        }
        let (space, points) = data.space(opts, progress)?;
        Ok(Self::from_pathlet_hmm_gcv(
            p,
            &behaviour_part(space, points),
            &data.point_lengths(),
        ))
    }
}

/// The behaviour part `c_i` (M × D) of points `x_i = [c_i, a·t_i]` (M × (D+1)).
fn behaviour_part(space: &crate::pathlet::PathletSpace, points: &[f64]) -> Vec<f64> {
    let (p, d) = (space.point_dim(), space.dims());
    points
        .chunks_exact(p)
        .flat_map(|x| x[..d].iter().copied())
        .collect()
}

impl SmoothedPathletHmm {
    /// Wraps a fitted pathlet HMM with a fixed smoothing period in points
    /// (`None`: the pathlet length).
    pub(crate) fn from_pathlet_hmm(inner: PathletHmm, period: Option<f64>) -> SmoothedPathletHmm {
        let period = period.unwrap_or(inner.body.space.length as f64).max(2.0);
        SmoothedPathletHmm {
            rho: whittaker_rho_for_period(period),
            period,
            inner,
            smoothing: Smoothing::Period,
            gcv: None,
        }
    }

    /// Wraps a fitted pathlet HMM with ρ chosen by GCV on `c` (M × D, the
    /// behaviour part of the training points, in segments of `lengths`
    /// points, each smoothed on its own; see the [module docs](self)).
    pub(crate) fn from_pathlet_hmm_gcv(
        inner: PathletHmm,
        c: &[f64],
        lengths: &[usize],
    ) -> SmoothedPathletHmm {
        let d = inner.body.space.dims();
        if c.len() / d.max(1) < 4 {
            return Self::from_pathlet_hmm(inner, None);
        }
        let (best, _) = whittaker_gcv_in(c, d, lengths);
        SmoothedPathletHmm {
            rho: best.rho,
            period: whittaker_period_for_rho(best.rho),
            inner,
            smoothing: Smoothing::Gcv,
            gcv: Some(GcvRecord {
                point: best,
                n: c.len() / d,
            }),
        }
    }

    /// Reads a model file.
    pub fn load(path: &Path) -> Result<SmoothedPathletHmm> {
        let (training, body): (TrainingInfo, SmoothBody) =
            super::read_model_file(path, ModelName::SmoothedPathletHmm)?;
        PathletHmm::check_body(path, &body.inner)?;
        if !(body.smoothing_period.is_finite() && body.smoothing_period >= 2.0) {
            return Err(Error::parse(
                path,
                "smoothing_period must be at least 2 points",
            ));
        }
        if body.smoothing_version > SMOOTHING_VERSION {
            return Err(Error::parse(
                path,
                format!(
                    "smoothing_version {} is not supported (this jphmm reads 1 and {SMOOTHING_VERSION})",
                    body.smoothing_version
                ),
            ));
        }
        let rho = match body.smoothing {
            // version 1 files hold a fixed period; ρ follows from it
            Smoothing::Period => whittaker_rho_for_period(body.smoothing_period),
            Smoothing::Gcv => {
                if !(body.smoothing_rho.is_finite() && body.smoothing_rho >= 0.0) {
                    return Err(Error::parse(
                        path,
                        "smoothing_rho must be finite and non-negative",
                    ));
                }
                body.smoothing_rho
            }
        };
        let inner = PathletHmm::assemble(training, body.inner);
        Ok(SmoothedPathletHmm {
            rho,
            period: body.smoothing_period,
            inner,
            smoothing: body.smoothing,
            gcv: body.gcv,
        })
    }

    /// How ρ was chosen.
    pub fn smoothing(&self) -> Smoothing {
        self.smoothing
    }

    /// The smoothing parameter ρ used.
    pub fn rho(&self) -> f64 {
        self.rho
    }

    /// The GCV minimum, when ρ was chosen by GCV.
    pub fn gcv(&self) -> Option<&GcvRecord> {
        self.gcv.as_ref()
    }

    /// The underlying pathlet HMM.
    pub fn pathlet_hmm(&self) -> &PathletHmm {
        &self.inner
    }
}

impl BehaviourModel for SmoothedPathletHmm {
    fn name(&self) -> ModelName {
        ModelName::SmoothedPathletHmm
    }
    fn training(&self) -> &TrainingInfo {
        &self.inner.training
    }
    fn generate(&self, seconds: f64, seed: u64) -> Result<Track> {
        let frames = super::check_seconds(seconds)?;
        let (mut pts, _) = self.inner.generate_points(seconds, seed)?;
        let space = self.inner.space();
        let (p, d) = (space.point_dim(), space.dims());
        let m = pts.len() / p;
        let c: Vec<f64> = (0..m)
            .flat_map(|i| pts[i * p..i * p + d].to_vec())
            .collect();
        let z = whittaker(&c, d, self.rho);
        for i in 0..m {
            pts[i * p..i * p + d].copy_from_slice(&z[i * d..(i + 1) * d]);
        }
        super::finish_track(
            space,
            &pts,
            frames,
            self.name(),
            seed,
            Some(self.inner.residual()),
        )
    }
    fn save(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let p = dir.join(self.name().file_name());
        let body = SmoothBody {
            inner: self.inner.body.clone(),
            smoothing_version: SMOOTHING_VERSION,
            smoothing: self.smoothing,
            smoothing_period: self.period,
            smoothing_rho: self.rho,
            gcv: self.gcv,
        };
        super::write_model_file(&p, self.name(), &self.inner.training, &body)?;
        Ok(vec![p])
    }
    fn summary(&self) -> serde_json::Value {
        serde_json::json!({
            "file": self.name().file_name(),
            "states": self.inner.hmm().n_states(),
            "dim": self.inner.hmm().dim(),
            "smoothing": self.smoothing,
            "smoothing_period": self.period,
            "smoothing_rho": self.rho,
            "gcv": self.gcv,
            "fit": self.inner.body.fit,
        })
    }
}
