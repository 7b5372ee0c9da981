//! The appearance HMM baseline (section 6.3): a Gaussian HMM (default 300
//! states) built directly on the per-point vectors `X = [x_1 … x_N]` of eq. 3,
//! used by standard generation — draw a state, draw `x` independently from its
//! Gaussian, transition, repeat. There is no history, hence no short-term
//! dynamics.
//!
//! Model file fields (besides the envelope of [`crate::models`]): `space`
//! (the [`PathletSpace`], used for `a` and the way back to a track), `hmm` (a
//! [`GaussianHmm`] over points, hmmlearn key names), `fit` ([`HmmFitInfo`]).

use super::{
    BehaviourModel, Fit, HmmFitInfo, ModelName, Progress, StateSampler, TrainOptions, TrainingInfo,
    TrainingSet,
};
use crate::error::Result;
use crate::hmm::GaussianHmm;
use crate::pathlet::{PathletSpace, SeqSet};
use crate::track::Track;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Body {
    space: PathletSpace,
    hmm: GaussianHmm,
    fit: HmmFitInfo,
}

/// A trained appearance HMM.
#[derive(Debug, Clone)]
pub struct AppearanceHmm {
    training: TrainingInfo,
    body: Body,
    sampler: StateSampler,
}

impl Fit for AppearanceHmm {
    const NAME: ModelName = ModelName::AppearanceHmm;
    fn load(path: &Path) -> Result<AppearanceHmm> {
        AppearanceHmm::load(path)
    }
    /// The shared pathlet space, then one unit per EM iteration.
    fn work(opts: &TrainOptions) -> super::Work {
        super::Work {
            own: opts.hmm.iters.max(1) as u64,
            shared: &[super::Shared::PathletSpace],
        }
    }
    /// Fits the HMM on the training points of the shared pathlet space (the
    /// space gives the points and `a`).
    fn fit(data: &TrainingSet, opts: &TrainOptions, progress: Progress) -> Result<AppearanceHmm> {
        let (space, points) = data.space(opts, progress)?;
        let p = space.point_dim();
        let lengths = data.point_lengths();
        debug_assert_eq!(lengths.iter().sum::<usize>(), points.len() / p);
        let seqs = SeqSet {
            data: points.to_vec(),
            dim: p,
            lengths,
        };
        let (hmm, fit) = super::fit_hmm(
            Self::NAME,
            &seqs,
            opts.states.appearance_hmm_states,
            opts,
            progress,
        )?;
        Ok(Self::assemble(
            data.info.clone(),
            Body {
                space: space.clone(),
                hmm,
                fit,
            },
        ))
    }
}

impl AppearanceHmm {
    fn assemble(training: TrainingInfo, body: Body) -> AppearanceHmm {
        AppearanceHmm {
            training,
            sampler: StateSampler::new(&body.hmm),
            body,
        }
    }

    /// Reads a model file.
    pub fn load(path: &Path) -> Result<AppearanceHmm> {
        let (training, body): (TrainingInfo, Body) =
            super::read_model_file(path, ModelName::AppearanceHmm)?;
        body.space
            .validate()
            .map_err(|e| crate::Error::parse(path, e.to_string()))?;
        super::check_hmm(path, &body.hmm, body.space.point_dim(), "hmm")?;
        Ok(Self::assemble(training, body))
    }

    /// The fitted HMM.
    pub fn hmm(&self) -> &GaussianHmm {
        &self.body.hmm
    }
    /// The pathlet space (points and time scale).
    pub fn space(&self) -> &PathletSpace {
        &self.body.space
    }
}

impl BehaviourModel for AppearanceHmm {
    fn name(&self) -> ModelName {
        ModelName::AppearanceHmm
    }
    fn training(&self) -> &TrainingInfo {
        &self.training
    }
    fn generate(&self, seconds: f64, seed: u64) -> Result<Track> {
        let frames = super::check_seconds(seconds)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let hmm = &self.body.hmm;
        let mut q: Option<usize> = None;
        let pts = super::generate_points(&self.body.space, seconds, None, |out| {
            let g = self.sampler.next(hmm, &mut q, &mut rng);
            out.extend(g.sample(&mut rng));
            Ok(())
        })?;
        super::finish_track(&self.body.space, &pts, frames, self.name(), seed, None)
    }
    fn save(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        super::save_single_file(dir, self.name(), &self.training, &self.body)
    }
    fn summary(&self) -> serde_json::Value {
        super::hmm_summary(self.name(), &self.body.hmm, &self.body.fit)
    }
}
