//! What every model is fitted to: the training part of a track, its
//! provenance, and the parts the models share (the pathlet space, the pathlet
//! HMM, the reconstruction residual), each fitted once.

use super::{pathlet_hmm, residual, ModelName, Progress, TrainOptions};
use crate::error::{Error, Result};
use crate::pathlet::PathletSpace;
use crate::track::Track;
use serde::{Deserialize, Serialize};
use std::cell::OnceCell;

/// Where the training data came from and how it was split.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainingInfo {
    /// SHA-256 of the full track (its `.track` bytes).
    pub track_sha256: String,
    /// Frames of the full track.
    pub track_frames: usize,
    /// Frames used for training: `0..train_frames`.
    pub train_frames: usize,
    /// Held-out frames at the end: `train_frames..track_frames`.
    pub holdout_frames: usize,
    /// Requested hold-out fraction.
    pub holdout_fraction: f64,
    /// Frame rate of the track.
    pub fps: f64,
    /// Column names of the track.
    pub columns: Vec<String>,
    /// AAM identifier of the track.
    pub aam_id: String,
    /// Frames of each segment (clip) of the full track when it has several;
    /// empty (and absent from files) for one. Each segment holds out its own
    /// end ([`split_holdout`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub segment_frames: Vec<usize>,
}

impl TrainingInfo {
    /// For each segment of the full track, its training and held-out frame
    /// ranges (one pair for a track of one segment).
    pub fn splits(&self) -> Vec<(std::ops::Range<usize>, std::ops::Range<usize>)> {
        if self.segment_frames.is_empty() {
            return vec![(0..self.train_frames, self.train_frames..self.track_frames)];
        }
        segment_splits(&self.segment_frames, self.holdout_fraction)
    }

    /// The training part of `track` (the full track this was split from):
    /// the training frames of each segment, each a segment.
    pub fn train_part(&self, track: &Track) -> Track {
        let r: Vec<_> = self.splits().into_iter().map(|(t, _)| t).collect();
        track.gather(&r)
    }

    /// The held-out part of `track` (the full track this was split from):
    /// the held-out end of each segment, each a segment.
    pub fn holdout_part(&self, track: &Track) -> Track {
        let r: Vec<_> = self.splits().into_iter().map(|(_, h)| h).collect();
        track.gather(&r)
    }
}

/// The training and held-out frame ranges of each segment of a track whose
/// segments have `lengths` frames, holding out `fraction` of each
/// segment's end (the split of [`split_holdout`]).
pub fn segment_splits(
    lengths: &[usize],
    fraction: f64,
) -> Vec<(std::ops::Range<usize>, std::ops::Range<usize>)> {
    let mut at = 0;
    lengths
        .iter()
        .map(|&n| {
            let hold = segment_holdout(n, fraction).min(n);
            let r = (at..at + n - hold, at + n - hold..at + n);
            at += n;
            r
        })
        .collect()
}

/// Frames held out at the end of a segment of `n` frames.
fn segment_holdout(n: usize, fraction: f64) -> usize {
    (n as f64 * fraction).round() as usize
}
/// What every model is fitted to: the training part of a track and its
/// provenance, plus what models share, each built once on first use: the
/// pathlet space (with the training points in it) and the one HMM of the
/// pathlet and smoothed pathlet HMMs.
pub struct TrainingSet {
    /// The training frames, `0..info.train_frames`.
    pub train: Track,
    /// Where the frames came from and how they were split.
    pub info: TrainingInfo,
    pub(super) space: OnceCell<(PathletSpace, Vec<f64>)>,
    pathlet_hmm: OnceCell<pathlet_hmm::PathletHmm>,
    residual: OnceCell<residual::Residual>,
}

impl TrainingSet {
    /// Splits off the hold-out of `track` ([`split_holdout`]).
    pub fn new(track: &Track, holdout: f64) -> Result<TrainingSet> {
        let (train, info) = split_holdout(track, holdout)?;
        Ok(TrainingSet {
            train,
            info,
            space: OnceCell::new(),
            pathlet_hmm: OnceCell::new(),
            residual: OnceCell::new(),
        })
    }

    /// The pathlet space with the options' length, variance and dimension
    /// cap, and the training points; fitted on the first call (one unit of
    /// progress), shared by every later one.
    pub fn space(
        &self,
        opts: &TrainOptions,
        progress: Progress,
    ) -> Result<&(PathletSpace, Vec<f64>)> {
        if self.space.get().is_none() {
            let fitted = fit_space(&self.train, opts)?;
            progress(1);
            let _ = self.space.set(fitted);
        }
        Ok(self.space.get().expect("set above"))
    }

    /// The pathlet HMM of these options, fitted on the first call (`label`
    /// names the model in errors) and shared by the pathlet and smoothed
    /// pathlet HMMs ("identical to the previous case, except…").
    pub(crate) fn pathlet_hmm(
        &self,
        opts: &TrainOptions,
        label: ModelName,
        progress: Progress,
    ) -> Result<&pathlet_hmm::PathletHmm> {
        if self.pathlet_hmm.get().is_none() {
            let fitted = pathlet_hmm::PathletHmm::fit_shared(self, opts, label, progress)?;
            let _ = self.pathlet_hmm.set(fitted);
        }
        Ok(self.pathlet_hmm.get().expect("set above"))
    }

    /// The reconstruction residual model of `opts.residual` on the pathlet
    /// space's training points (fitted on the first call, shared by the
    /// pathlet models; the space must have been fitted).
    pub(crate) fn residual(
        &self,
        opts: &TrainOptions,
        progress: Progress,
    ) -> Result<&residual::Residual> {
        if self.residual.get().is_none() {
            let (space, points) = self.space(opts, progress)?;
            let r = residual::Residual::fit(opts.residual, space, points, &self.train)?;
            let _ = self.residual.set(r);
        }
        Ok(self.residual.get().expect("set above"))
    }

    /// The number of training points of each segment (see
    /// [`crate::pathlet::point_lengths`]), in the order of the points of
    /// [`Self::space`].
    pub fn point_lengths(&self) -> Vec<usize> {
        crate::pathlet::point_lengths(&self.train)
    }

    /// The pathlet space, if a model has fitted it.
    pub fn fitted_space(&self) -> Option<&PathletSpace> {
        self.space.get().map(|(s, _)| s)
    }
}
/// The shared check behind [`BehaviourModel::check_track`].
pub fn check_track_against(info: &TrainingInfo, track: &Track) -> Result<()> {
    if track.dims() != info.columns.len() {
        return Err(Error::invalid(format!(
            "track has {} dimensions but the model was built on a track with {}: use a track parameterised by the same AAM",
            track.dims(),
            info.columns.len()
        )));
    }
    if !info.aam_id.is_empty() && !track.aam_id.is_empty() && info.aam_id != track.aam_id {
        return Err(Error::invalid(format!(
            "track was parameterised by AAM {} but the model by AAM {}",
            &track.aam_id[..track.aam_id.len().min(12)],
            &info.aam_id[..info.aam_id.len().min(12)]
        )));
    }
    Ok(())
}

/// Pathlet space with the options' length, variance, dimension cap, time
/// share and variance weighting, fitted on a training track, as every
/// pathlet-based model fits it; returns it and the training points.
pub fn fit_space(train: &Track, opts: &TrainOptions) -> Result<(PathletSpace, Vec<f64>)> {
    PathletSpace::fit(
        train,
        opts.space.pathlet_length,
        opts.space.pathlet_variance,
        opts.space.max_dims(),
        opts.space.time_share(),
        opts.space.variance_weight(),
    )
}

/// Splits off the hold-out: returns the training part (the first
/// `N − round(N · fraction)` frames) and its provenance record. A track of
/// several segments holds out the end of each segment (`round(N_k ·
/// fraction)` of its `N_k` frames); the training part is the rest of each,
/// one segment per segment ([`TrainingInfo::splits`]).
pub fn split_holdout(track: &Track, fraction: f64) -> Result<(Track, TrainingInfo)> {
    if !(0.0..0.9).contains(&fraction) {
        return Err(Error::invalid(format!(
            "hold-out fraction must be in [0, 0.9), got {fraction}"
        )));
    }
    let n = track.frames();
    let lengths = track.segment_lengths();
    let hold: usize = lengths.iter().map(|&k| segment_holdout(k, fraction)).sum();
    let train = n - hold;
    if train < 3 {
        return Err(Error::invalid(format!(
            "track has only {n} frames: nothing left to train on"
        )));
    }
    if lengths.len() > 1 {
        if let Some((k, &len)) = lengths
            .iter()
            .enumerate()
            .find(|(_, &len)| len - segment_holdout(len, fraction) < 3)
        {
            return Err(Error::invalid(format!(
                "segment {k} of the track has only {len} frames: each clip needs at least 3 to train on"
            )));
        }
    }
    let info = TrainingInfo {
        track_sha256: crate::io::sha256_hex(&track.to_bytes()),
        track_frames: n,
        train_frames: train,
        holdout_frames: hold,
        holdout_fraction: fraction,
        fps: track.fps,
        columns: track.columns.clone(),
        aam_id: track.aam_id.clone(),
        segment_frames: if lengths.len() > 1 {
            lengths
        } else {
            Vec::new()
        },
    };
    let train_part = info.train_part(track);
    Ok((train_part, info))
}
