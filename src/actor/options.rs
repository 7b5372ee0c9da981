//! `jphmm actor`'s options: the actor they make ([`ActorOptions::params`])
//! and the frames written besides its files.

use super::{ActorParams, TrackerNoise};
use crate::error::OptionError;
use std::path::PathBuf;

/// A half-open frame range `FROM..TO` (frames FROM, FROM+1, …, TO−1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameRange {
    /// First frame.
    pub from: usize,
    /// One past the last frame.
    pub to: usize,
}

impl std::str::FromStr for FrameRange {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (a, b) = s
            .split_once("..")
            .ok_or_else(|| format!("expected FROM..TO (e.g. 0..100), got {s:?}"))?;
        let from: usize = a
            .trim()
            .parse()
            .map_err(|_| format!("FROM in {s:?} is not a frame number"))?;
        let to: usize = b
            .trim()
            .parse()
            .map_err(|_| format!("TO in {s:?} is not a frame number"))?;
        if to <= from {
            return Err(format!("empty range {s:?}: TO must be greater than FROM"));
        }
        Ok(FrameRange { from, to })
    }
}

/// Frames of the GIF preview when none are given: the first 250 (ten
/// seconds at 25 fps), or all of a shorter actor.
pub const DEFAULT_GIF_FRAMES: usize = 250;

/// The actor `jphmm actor` synthesises and what it writes besides
/// `actor.json` and the CSVs: also its flags (each field's doc its `--help`
/// line), with one check ([`ActorOptions::check`]). The `display_order`s
/// keep `--help` in its order with the command's own `--out` (2) and
/// `--json` (9).
#[derive(Debug, Clone, PartialEq, clap::Args)]
pub struct ActorOptions {
    /// Length in seconds (default: an hour, the paper's scale).
    #[arg(long, default_value_t = ActorParams::default().seconds, display_order = 0)]
    pub seconds: f64,
    /// Random seed.
    #[arg(long, default_value_t = ActorParams::default().seed, display_order = 1)]
    pub seed: u64,
    /// Frames per second.
    #[arg(long, default_value_t = ActorParams::default().fps, display_order = 3)]
    pub fps: f64,
    /// Image width and height in pixels.
    #[arg(long, default_value_t = ActorParams::default().width, display_order = 4)]
    pub size: u32,
    /// Also write frames FROM..TO (TO exclusive) as DIR/frames/frame_NNNNNN.png.
    #[arg(long, value_name = "FROM..TO", display_order = 5)]
    pub png_frames: Option<FrameRange>,
    /// Also write a GIF preview of --gif-frames to this file.
    #[arg(long, value_name = "FILE", display_order = 6)]
    pub gif: Option<PathBuf>,
    /// Frames of the GIF preview (default 0..250, ten seconds at 25 fps).
    #[arg(long, value_name = "FROM..TO", display_order = 7)]
    pub gif_frames: Option<FrameRange>,
    /// Also write the landmarks of the true geometry (no tracker jitter) of
    /// every frame to this CSV (`frame,x0,y0,…,x67,y67`, 0-based pixels), the
    /// ground truth tracker benchmarks measure against.
    #[arg(long, value_name = "FILE", display_order = 8)]
    pub true_landmarks: Option<PathBuf>,
    /// Also write a mark-up of `--annotated-frames` frames, spread evenly over
    /// the video, to this directory: one 1-based iBUG `NNNNNN.pts` per frame
    /// (0-based frame number) holding the true geometry, as a careful
    /// annotator would mark it (the `annotations` of an experiment's
    /// `[source]`, docs/aam.md "Tracking a video").
    #[arg(long, value_name = "DIR", display_order = 10)]
    pub annotations: Option<PathBuf>,
    /// Number of frames `--annotations` marks up.
    #[arg(long, default_value_t = ActorOptions::DEFAULT_ANNOTATED_FRAMES, requires = "annotations", display_order = 11)]
    pub annotated_frames: usize,
    /// The tracker noise on the landmarks: `model_based` (a shape-model
    /// tracker's feature-correlated jitter) or `generic` (a 68-point
    /// detector's independent, heavy-tailed per-point error; docs/actor.md).
    #[arg(long, value_enum, default_value = "model_based", display_order = 12)]
    pub tracker_noise: TrackerNoise,
}

impl Default for ActorOptions {
    /// The default actor ([`ActorParams::default`]), no extra outputs.
    fn default() -> Self {
        let p = ActorParams::default();
        ActorOptions {
            seconds: p.seconds,
            seed: p.seed,
            fps: p.fps,
            size: p.width,
            png_frames: None,
            gif: None,
            gif_frames: None,
            true_landmarks: None,
            annotations: None,
            annotated_frames: Self::DEFAULT_ANNOTATED_FRAMES,
            tracker_noise: p.tracker_noise,
        }
    }
}

impl ActorOptions {
    /// Default [`ActorOptions::annotated_frames`].
    pub const DEFAULT_ANNOTATED_FRAMES: usize = 20;

    /// The actor: `size` is its width and its height.
    pub fn params(&self) -> ActorParams {
        ActorParams {
            seed: self.seed,
            seconds: self.seconds,
            fps: self.fps,
            width: self.size,
            height: self.size,
            tracker_noise: self.tracker_noise,
        }
    }

    /// The GIF preview's frames, with `--gif`: `--gif-frames`, or the first
    /// [`DEFAULT_GIF_FRAMES`] of the actor's `n` frames.
    pub fn gif_range(&self, n: usize) -> Option<FrameRange> {
        self.gif.as_ref().map(|_| {
            self.gif_frames.unwrap_or(FrameRange {
                from: 0,
                to: n.min(DEFAULT_GIF_FRAMES),
            })
        })
    }

    /// The actor is valid ([`ActorParams::validate`]); `--gif-frames` comes
    /// with `--gif`; the frame ranges are within the actor's frames; with
    /// `--annotations`, 1 to all of its frames are marked up. The error names
    /// the flag.
    pub fn check(&self) -> Result<(), OptionError> {
        let params = self.params();
        if let Some((flag, msg)) = params.problem() {
            return Err(OptionError::flag(flag, msg));
        }
        if self.gif_frames.is_some() && self.gif.is_none() {
            return Err(OptionError::flag("gif-frames", "needs --gif FILE"));
        }
        let n = params.n_frames();
        for (flag, r) in [
            ("png-frames", self.png_frames),
            ("gif-frames", self.gif_range(n)),
        ] {
            if let Some(r) = r.filter(|r| r.to > n) {
                return Err(OptionError::flag(
                    flag,
                    format!(
                        "{}..{}: the actor has only {n} frames (0..{n})",
                        r.from, r.to
                    ),
                ));
            }
        }
        let k = self.annotated_frames;
        if self.annotations.is_some() && !(1..=n).contains(&k) {
            return Err(OptionError::flag(
                "annotated-frames",
                format!("{k}: must be in 1..={n} (the actor's frames)"),
            ));
        }
        Ok(())
    }

    /// The frames `--annotations` marks up, of the actor's `n`: the centre
    /// of each of `annotated_frames` equal parts.
    pub fn annotated(&self, n: usize) -> Vec<usize> {
        let k = self.annotated_frames;
        (0..k).map(|j| (2 * j + 1) * n / (2 * k)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_size_is_both_sides_and_the_defaults_are_the_default_actor() {
        assert_eq!(ActorOptions::default().params(), ActorParams::default());
        let o = ActorOptions {
            size: 64,
            ..Default::default()
        };
        assert_eq!((o.params().width, o.params().height), (64, 64));
    }

    #[test]
    fn checks_name_the_flag() {
        let short = ActorOptions {
            seconds: 2.0,
            ..Default::default()
        };
        let flag = |o: ActorOptions| o.check().unwrap_err().flag;
        assert_eq!(
            flag(ActorOptions {
                size: 8,
                ..short.clone()
            }),
            "size"
        );
        assert_eq!(
            flag(ActorOptions {
                fps: 0.0,
                ..short.clone()
            }),
            "fps"
        );
        assert_eq!(
            flag(ActorOptions {
                seconds: 0.01,
                ..short.clone()
            }),
            "seconds"
        );
        let r = |from, to| Some(FrameRange { from, to });
        assert_eq!(
            flag(ActorOptions {
                png_frames: r(0, 51),
                ..short.clone()
            }),
            "png-frames"
        );
        assert_eq!(
            flag(ActorOptions {
                gif_frames: r(0, 10),
                ..short.clone()
            }),
            "gif-frames"
        );
        let annotated = ActorOptions {
            annotations: Some("a".into()),
            annotated_frames: 51,
            ..short.clone()
        };
        assert_eq!(flag(annotated.clone()), "annotated-frames");
        // the default 20 frames only count with --annotations
        assert!(ActorOptions {
            seconds: 0.4,
            ..Default::default()
        }
        .check()
        .is_ok());
        let ok = ActorOptions {
            png_frames: r(0, 50),
            gif: Some("g.gif".into()),
            annotated_frames: 50,
            ..annotated
        };
        assert!(ok.check().is_ok());
        assert_eq!(ok.gif_range(50), r(0, 50));
        assert_eq!(ok.annotated(50).len(), 50);
    }
}
