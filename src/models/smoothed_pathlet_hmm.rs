//! The smoothed pathlet HMM (section 6.3): the pathlet HMM's output with a
//! smoothing spline constructed through it in appearance space, and the
//! sequence synthesised by sampling along that smooth trajectory.
//!
//! # The smoothing
//! The generated points' behaviour part `c_i` (not the time column) is smoothed
//! by the discrete cubic smoothing spline (Whittaker–Henderson,
//! [`crate::pathlet::spline::whittaker`]): `z` minimises
//! `Σ‖c_i − z_i‖² + ρ Σ‖z_{i−1} − 2z_i + z_{i+1}‖²`, with `ρ` chosen so that the
//! response `1 / (1 + ρ(2 − 2cos ω)²)` is one half at a period of
//! `smoothing_period` points (default `l`, one pathlet length: a join's step is
//! spread over about half a pathlet, while slower movement passes). The track is
//! then sampled along the smoothed points at their generated times (PCHIP at
//! 25 fps), exactly as for the other models.
//!
//! Uses the same fitted HMM as `pathlet_hmm` ("identical to the previous case,
//! except…"); `jphmm train` fits it once for both. Model file fields: `space`,
//! `hmm`, `fit` (as `pathlet_hmm`), `smoothing_period`, `smoothing_rho`.

use super::pathlet_hmm::{Body, PathletHmm};
use super::{BehaviourModel, Fit, ModelName, Progress, TrainOptions, TrainingInfo, TrainingSet};
use crate::error::{Error, Result};
use crate::pathlet::spline::{whittaker, whittaker_rho_for_period};
use crate::track::Track;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Serialize, Deserialize)]
struct SmoothBody {
    #[serde(flatten)]
    inner: Body,
    smoothing_period: f64,
    smoothing_rho: f64,
}

/// A trained smoothed pathlet HMM.
#[derive(Debug, Clone)]
pub struct SmoothedPathletHmm {
    inner: PathletHmm,
    period: f64,
    rho: f64,
}

impl Fit for SmoothedPathletHmm {
    const NAME: ModelName = ModelName::SmoothedPathletHmm;
    /// The pathlet HMM (shared with `pathlet_hmm`), then the smoothing settings.
    fn fit(
        data: &TrainingSet,
        opts: &TrainOptions,
        progress: Progress,
    ) -> Result<SmoothedPathletHmm> {
        let p = data.pathlet_hmm(opts, Self::NAME, progress)?;
        Ok(Self::from_pathlet_hmm(p.clone(), opts.smoothing_period))
    }
}

impl SmoothedPathletHmm {
    /// Wraps a fitted pathlet HMM; `period` is the smoothing cut-off in points
    /// (default: the pathlet length).
    pub fn from_pathlet_hmm(inner: PathletHmm, period: Option<f64>) -> SmoothedPathletHmm {
        let period = period.unwrap_or(inner.body.space.length as f64).max(2.0);
        SmoothedPathletHmm {
            rho: whittaker_rho_for_period(period),
            period,
            inner,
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
        let inner = PathletHmm::assemble(training, body.inner);
        Ok(SmoothedPathletHmm {
            rho: whittaker_rho_for_period(body.smoothing_period),
            period: body.smoothing_period,
            inner,
        })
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
        super::finish_track(space, &pts, frames, self.name(), seed)
    }
    fn save(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let p = dir.join(self.name().file_name());
        let body = SmoothBody {
            inner: self.inner.body.clone(),
            smoothing_period: self.period,
            smoothing_rho: self.rho,
        };
        super::write_model_file(&p, self.name(), &self.inner.training, &body)?;
        Ok(vec![p])
    }
    fn summary(&self) -> serde_json::Value {
        serde_json::json!({
            "file": self.name().file_name(),
            "states": self.inner.hmm().n_states(),
            "dim": self.inner.hmm().dim(),
            "smoothing_period": self.period,
            "smoothing_rho": self.rho,
            "fit": self.inner.body.fit,
        })
    }
}
