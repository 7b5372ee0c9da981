//! The simple pathlet HMM (section 5.2): a Gaussian HMM (default 200 states)
//! on the pathlet sequences of all `l` offsets, used by the standard four-step
//! generation — choose `q_1` (from the stationary distribution of `A`, see
//! *The first state* in [`crate::models`]); draw `λ_n ~ N(μ_{q_n}, K_{q_n})`
//! independently of `λ_{n−1}`; choose `q_{n+1} ~ a_{q_n,·}`; repeat — with the
//! pathlets' points concatenated as drawn (so joins need not be continuous).
//!
//! Model file fields: `space`, `hmm` (over pathlet coordinates), `fit`,
//! `residual` and `residual_var` ([`super::residual::ResidualFields`]).

use super::{
    BehaviourModel, Fit, HmmFitInfo, ModelName, Progress, StateSampler, TrainOptions, TrainingInfo,
    TrainingSet,
};
use crate::error::Result;
use crate::hmm::GaussianHmm;
use crate::pathlet::PathletSpace;
use crate::track::Track;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Serialize, Deserialize)]
pub(crate) struct Body {
    pub(crate) space: PathletSpace,
    pub(crate) hmm: GaussianHmm,
    pub(crate) fit: HmmFitInfo,
    #[serde(flatten)]
    pub(crate) residual: super::residual::ResidualFields,
}

/// A trained pathlet HMM.
#[derive(Debug, Clone)]
pub struct PathletHmm {
    pub(crate) training: TrainingInfo,
    pub(crate) body: Body,
    sampler: StateSampler,
    residual: super::residual::Residual,
}

impl Fit for PathletHmm {
    const NAME: ModelName = ModelName::PathletHmm;
    fn load(path: &Path) -> Result<PathletHmm> {
        PathletHmm::load(path)
    }
    /// The shared pathlet space and pathlet HMM.
    fn work(_opts: &TrainOptions) -> super::Work {
        super::Work {
            own: 0,
            shared: &[super::Shared::PathletSpace, super::Shared::PathletHmm],
        }
    }
    /// The HMM on the pathlets of the shared pathlet space (fitted once for
    /// this model and the smoothed pathlet HMM).
    fn fit(data: &TrainingSet, opts: &TrainOptions, progress: Progress) -> Result<PathletHmm> {
        Ok(data.pathlet_hmm(opts, Self::NAME, progress)?.clone())
    }
}

impl PathletHmm {
    /// Fits the HMM on the pathlets of the shared pathlet space; `label`
    /// names the model in errors. Called once per [`TrainingSet`], by
    /// [`TrainingSet::pathlet_hmm`].
    pub(crate) fn fit_shared(
        data: &TrainingSet,
        opts: &TrainOptions,
        label: ModelName,
        progress: Progress,
    ) -> Result<PathletHmm> {
        let (space, points) = data.space(opts, progress)?;
        let seqs = space.pathlets_in(points, &data.point_lengths(), true, 1);
        let (hmm, fit) =
            super::fit_hmm(label, &seqs, opts.states.pathlet_hmm_states, opts, progress)?;
        let residual = data.residual(opts, progress)?;
        Ok(Self::assemble(
            data.info.clone(),
            Body {
                space: space.clone(),
                hmm,
                fit,
                residual: super::residual::ResidualFields::from_residual(residual),
            },
        ))
    }

    /// The model of a body checked by [`Self::check_body`] (or fitted): a
    /// residual that does not convert (only possible unchecked) is
    /// `independent`.
    pub(crate) fn assemble(training: TrainingInfo, body: Body) -> PathletHmm {
        let residual = body
            .residual
            .to_residual(body.space.dims())
            .unwrap_or_default();
        PathletHmm {
            training,
            sampler: StateSampler::new(&body.hmm),
            residual,
            body,
        }
    }

    pub(crate) fn check_body(path: &Path, body: &Body) -> Result<()> {
        body.space
            .validate()
            .map_err(|e| crate::Error::parse(path, e.to_string()))?;
        super::check_hmm(path, &body.hmm, body.space.dim(), "hmm")?;
        body.residual
            .to_residual(body.space.dims())
            .map_err(|e| crate::Error::parse(path, e.to_string()))?;
        Ok(())
    }

    /// Reads a model file.
    pub fn load(path: &Path) -> Result<PathletHmm> {
        let (training, body): (TrainingInfo, Body) =
            super::read_model_file(path, ModelName::PathletHmm)?;
        Self::check_body(path, &body)?;
        Ok(Self::assemble(training, body))
    }

    /// The fitted HMM.
    pub fn hmm(&self) -> &GaussianHmm {
        &self.body.hmm
    }
    /// The pathlet space.
    pub fn space(&self) -> &PathletSpace {
        &self.body.space
    }
    /// The reconstruction residual generation adds back.
    pub fn residual(&self) -> &super::residual::Residual {
        &self.residual
    }

    /// Points of `seconds` of raw (unsmoothed) pathlet-HMM output, and the
    /// index of the first point of every pathlet after the first (the joins).
    pub fn generate_points(&self, seconds: f64, seed: u64) -> Result<(Vec<f64>, Vec<usize>)> {
        super::check_seconds(seconds)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let hmm = &self.body.hmm;
        let space = &self.body.space;
        let per = space.length;
        let mut q: Option<usize> = None;
        let mut joins = Vec::new();
        let p = space.point_dim();
        let pts = super::generate_points(space, seconds, Some((&self.residual, seed)), |out| {
            let g = self.sampler.next(hmm, &mut q, &mut rng);
            if !out.is_empty() {
                joins.push(out.len() / p);
            }
            let lambda = g.sample(&mut rng);
            space.decode_into(&lambda, out);
            debug_assert_eq!(out.len() % (per * p), 0);
            Ok(())
        })?;
        Ok((pts, joins))
    }
}

impl BehaviourModel for PathletHmm {
    fn name(&self) -> ModelName {
        ModelName::PathletHmm
    }
    fn training(&self) -> &TrainingInfo {
        &self.training
    }
    fn generate(&self, seconds: f64, seed: u64) -> Result<Track> {
        let frames = super::check_seconds(seconds)?;
        let (pts, _) = self.generate_points(seconds, seed)?;
        super::finish_track(
            &self.body.space,
            &pts,
            frames,
            self.name(),
            seed,
            Some(&self.residual),
        )
    }
    fn save(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        super::save_single_file(dir, self.name(), &self.training, &self.body)
    }
    fn summary(&self) -> serde_json::Value {
        let mut s = super::hmm_summary(self.name(), &self.body.hmm, &self.body.fit);
        s["residual"] = serde_json::json!(self.residual.kind());
        s
    }
}
