//! "Original sequences" (section 6.3): clips of the parameterised training
//! data itself, the most realistic behaviour possible. Clips are cut from the
//! *training* part of the track (the hold-out stays unseen by every model),
//! starting at a frame drawn uniformly from all starts that fit, by seed.
//! Clips are output at 25 fps: copied when the track is at 25 fps, PCHIP
//! resampled otherwise.
//!
//! Files: `original.json` (envelope plus `clips_file`, `clips_sha256`,
//! `frames`) and `original.track`, the training frames in the track format.

use super::{BehaviourModel, Fit, ModelName, Progress, TrainOptions, TrainingInfo, TrainingSet};
use crate::error::{Error, Result};
use crate::pathlet::OUTPUT_FPS;
use crate::track::Track;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Name of the side file holding the training frames.
pub(crate) const CLIPS_FILE: &str = "original.track";

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Body {
    clips_file: String,
    clips_sha256: String,
    frames: usize,
}

/// Clips of the training track.
#[derive(Debug, Clone)]
pub struct Original {
    training: TrainingInfo,
    train: Track,
}

impl Fit for Original {
    const NAME: ModelName = ModelName::Original;
    fn load(path: &Path) -> Result<Original> {
        Original::load(path)
    }
    /// One unit: the training frames.
    fn work(_opts: &TrainOptions) -> super::Work {
        super::Work {
            own: 1,
            shared: &[],
        }
    }
    /// The training frames themselves (one unit of progress).
    fn fit(data: &TrainingSet, _opts: &TrainOptions, progress: Progress) -> Result<Original> {
        let m = Original::new(data.train.clone(), data.info.clone());
        progress(1);
        Ok(m)
    }
}

impl Original {
    /// From the training part of a track (see [`super::split_holdout`]).
    pub fn new(train: Track, training: TrainingInfo) -> Original {
        Original { training, train }
    }

    /// Reads `original.json` and its `original.track`, checking the hash.
    pub fn load(path: &Path) -> Result<Original> {
        let (training, body): (TrainingInfo, Body) =
            super::read_model_file(path, ModelName::Original)?;
        if body.clips_file.contains('/') || body.clips_file.contains('\\') {
            return Err(Error::parse(
                path,
                "clips_file must be a file name in the models directory",
            ));
        }
        let tp = path
            .parent()
            .unwrap_or(Path::new("."))
            .join(&body.clips_file);
        let bytes = std::fs::read(&tp).map_err(|e| Error::io(&tp, e))?;
        if crate::io::sha256_hex(&bytes) != body.clips_sha256 {
            return Err(Error::parse(
                &tp,
                format!("contents do not match the hash in {}", path.display()),
            ));
        }
        let train = Track::from_bytes(&bytes, &tp)?;
        if train.frames() != body.frames || train.columns != training.columns {
            return Err(Error::parse(
                &tp,
                "frames or columns differ from the model file",
            ));
        }
        Ok(Original { training, train })
    }

    /// The training frames.
    pub fn track(&self) -> &Track {
        &self.train
    }

    /// The start frame (in the training track) a clip of `seconds` with this
    /// seed begins at.
    pub(crate) fn clip_start(&self, seconds: f64, seed: u64) -> Result<usize> {
        let need = (seconds * self.train.fps).ceil() as usize + 1;
        let n = self.train.frames();
        if need > n {
            return Err(Error::invalid(format!(
                "original: a {seconds} s clip needs {need} frames but the training part has only {n}"
            )));
        }
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        if self.train.segment_count() == 1 {
            return Ok(rng.gen_range(0..=n - need));
        }
        // several clips: a start drawn uniformly among those whose clip
        // holds the whole of it (no clip crosses a cut)
        let fits: Vec<std::ops::Range<usize>> = self
            .train
            .segment_ranges()
            .into_iter()
            .filter(|r| r.len() >= need)
            .map(|r| r.start..r.end - need + 1)
            .collect();
        let total: usize = fits.iter().map(|r| r.len()).sum();
        if total == 0 {
            return Err(Error::invalid(format!(
                "original: a {seconds} s clip needs {need} frames but the longest clip of the training part has {}",
                self.train.segment_lengths().into_iter().max().unwrap_or(0)
            )));
        }
        let mut k = rng.gen_range(0..total);
        fits.iter()
            .find_map(|r| {
                if k < r.len() {
                    Some(r.start + k)
                } else {
                    k -= r.len();
                    None
                }
            })
            .ok_or_else(|| Error::invalid("original: no clip start (internal)"))
    }
}

impl BehaviourModel for Original {
    fn name(&self) -> ModelName {
        ModelName::Original
    }
    fn training(&self) -> &TrainingInfo {
        &self.training
    }
    fn generate(&self, seconds: f64, seed: u64) -> Result<Track> {
        let frames = super::check_seconds(seconds)?;
        let start = self.clip_start(seconds, seed)?;
        let fps = self.train.fps;
        let mut t = if (fps - OUTPUT_FPS).abs() < 1e-9 {
            self.train.slice(start, start + frames)
        } else {
            let need = (seconds * fps).ceil() as usize + 1;
            let d = self.train.dims();
            let x: Vec<f64> = (0..need).map(|i| i as f64 / fps).collect();
            let q: Vec<f64> = (0..frames).map(|k| k as f64 / OUTPUT_FPS).collect();
            let data = crate::pathlet::spline::pchip(
                &x,
                &self.train.data[start * d..(start + need) * d],
                d,
                &q,
            );
            Track::new(
                OUTPUT_FPS,
                self.train.columns.clone(),
                data,
                self.train.aam_id.clone(),
            )
        };
        t.meta = serde_json::json!({"source": "original", "model": Self::NAME.as_str(), "seed": seed, "start_frame": start});
        Ok(t)
    }
    fn save(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let tp = dir.join(CLIPS_FILE);
        let bytes = self.train.to_bytes();
        crate::io::write_bytes_atomic(&tp, &bytes)?;
        let body = Body {
            clips_file: CLIPS_FILE.into(),
            clips_sha256: crate::io::sha256_hex(&bytes),
            frames: self.train.frames(),
        };
        let p = dir.join(self.name().file_name());
        super::write_model_file(&p, self.name(), &self.training, &body)?;
        Ok(vec![p, tp])
    }
    fn summary(&self) -> serde_json::Value {
        serde_json::json!({
            "file": self.name().file_name(),
            "clips_file": CLIPS_FILE,
            "frames": self.train.frames(),
            "seconds": self.train.seconds(),
        })
    }
}
