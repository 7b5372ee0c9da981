//! The appearance HMM baseline (section 6.3): a Gaussian HMM (default 300
//! states) built directly on the per-point vectors `X = [x_1 … x_N]` of eq. 3,
//! used by standard generation — draw a state, draw `x` independently from its
//! Gaussian, transition, repeat. There is no history, hence no short-term
//! dynamics.
//!
//! Model file fields (besides the envelope of [`crate::models`]): `space`
//! (the [`PathletSpace`], used for `a` and the way back to a track), `hmm` (a
//! [`GaussianHmm`] over points, hmmlearn key names), `fit` ([`HmmFitInfo`]).

use super::{BehaviourModel, HmmFitInfo, ModelName, Progress, TrainOptions, TrainingInfo};
use crate::error::Result;
use crate::hmm::{Gaussian, GaussianHmm};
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
    states: Vec<Gaussian>,
    /// First-state distribution of generation: the stationary distribution of
    /// `A` (see *The first state* in [`crate::models`]).
    start: Vec<f64>,
}

impl AppearanceHmm {
    /// Trains on a track: holds out the end, builds pathlet space (for the
    /// points and `a`), fits the HMM on the points.
    pub fn fit(
        track: &Track,
        opts: &TrainOptions,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<AppearanceHmm> {
        let (train, info) = super::split_holdout(track, opts.holdout)?;
        let (space, points) = super::fit_space(&train, opts)?;
        Self::fit_in_space(&space, &points, info, opts, progress)
    }

    /// Trains on the training points of an existing pathlet space.
    pub fn fit_in_space(
        space: &PathletSpace,
        points: &[f64],
        training: TrainingInfo,
        opts: &TrainOptions,
        progress: &mut dyn FnMut(Progress),
    ) -> Result<AppearanceHmm> {
        let p = space.point_dim();
        let seqs = SeqSet {
            data: points.to_vec(),
            dim: p,
            lengths: vec![points.len() / p],
        };
        let (hmm, fit) = super::fit_hmm(
            ModelName::AppearanceHmm,
            &seqs,
            opts.states_appearance,
            opts,
            progress,
        )?;
        Self::assemble(
            training,
            Body {
                space: space.clone(),
                hmm,
                fit,
            },
        )
    }

    fn assemble(training: TrainingInfo, body: Body) -> Result<AppearanceHmm> {
        let states = (0..body.hmm.n_states())
            .map(|k| body.hmm.state_gaussian(k))
            .collect();
        let start = body.hmm.stationary_distribution();
        Ok(AppearanceHmm {
            training,
            body,
            states,
            start,
        })
    }

    /// Reads a model file.
    pub fn load(path: &Path) -> Result<AppearanceHmm> {
        let (training, body): (TrainingInfo, Body) =
            super::read_model_file(path, ModelName::AppearanceHmm)?;
        body.space
            .validate()
            .map_err(|e| crate::Error::parse(path, e.to_string()))?;
        super::check_hmm(path, &body.hmm, body.space.point_dim(), "hmm")?;
        Self::assemble(training, body)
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
            let w = match q {
                None => &self.start,
                Some(j) => &hmm.transmat[j],
            };
            let k = super::draw(w, &mut rng);
            q = Some(k);
            out.extend(self.states[k].sample(&mut rng));
            Ok(())
        })?;
        super::finish_track(&self.body.space, &pts, frames, self.name(), seed)
    }
    fn save(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let p = dir.join(self.name().file_name());
        super::write_model_file(&p, self.name(), &self.training, &self.body)?;
        Ok(vec![p])
    }
    fn summary(&self) -> serde_json::Value {
        serde_json::json!({
            "file": self.name().file_name(),
            "states": self.body.hmm.n_states(),
            "dim": self.body.hmm.dim(),
            "fit": self.body.fit,
        })
    }
}
