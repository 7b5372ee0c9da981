//! The timed side-by-side forced-choice harness (paper section 6.3): "both
//! sequences were played simultaneously for 10 seconds. The subject then had 5
//! seconds to choose the most realistic sequence using a point and click
//! interface."
//!
//! * [`schedule`] — the per-subject schedule drawn from a recorded seed (also
//!   used by the pilot's simulated observers);
//! * [`logic`] — the session as an egui-free state machine driven by an
//!   explicit clock: start screen → instructions → practice → break → blocks
//!   with rests → end, every trial's row written (and fsynced) the moment the
//!   trial ends;
//! * [`player`] — loading and pre-rendering both stimuli before a trial starts;
//! * [`ui`] — the eframe/egui window, which only draws the state and forwards
//!   input.
//!
//! A session reads its experiment file ([`crate::experiment`]), the stimulus
//! pool built for exactly that file ([`Pool::open`]: the manifest must name the
//! experiment and carry its hash), and writes `results/<experiment>/<subject>_<session>.csv`
//! and its `.json` sidecar ([`crate::results`]). Everything that can be wrong
//! with the inputs is checked by [`logic::Setup`] before the window opens.

pub mod logic;
pub mod player;
pub mod schedule;
#[cfg(feature = "gui")]
pub mod ui;

use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::stimuli::manifest::{Manifest, MANIFEST_FILE};
use std::path::{Path, PathBuf};

/// An experiment's stimulus pool, checked against the experiment.
#[derive(Debug, Clone)]
pub struct Pool {
    /// The pool directory, `stimuli/<experiment>/`.
    pub dir: PathBuf,
    /// Its manifest.
    pub manifest: Manifest,
    /// SHA-256 of `manifest.json` (recorded in every session's sidecar).
    pub manifest_hash: String,
}

impl Pool {
    /// Opens `<stimuli_root>/<experiment name>/` and checks that its manifest
    /// was built for exactly this experiment file (name and SHA-256), at the
    /// experiment's frame rate and stimulus length, with stimuli of every
    /// model the experiment compares and every track file present.
    pub fn open(experiment: &Experiment, stimuli_root: &Path) -> Result<Pool> {
        let dir = experiment.pool_dir(stimuli_root);
        let build = format!(
            "build it with `jphmm pools --experiment {} --stimuli {}`",
            shell_quote(&experiment.path.display().to_string()),
            shell_quote(&stimuli_root.display().to_string())
        );
        if !dir.join(MANIFEST_FILE).exists() {
            return Err(Error::invalid(format!(
                "no stimulus pool for experiment {} at {}: {build}",
                experiment.name,
                dir.display()
            )));
        }
        let manifest = Manifest::read(&dir)?;
        let mpath = dir.join(MANIFEST_FILE);
        let bad = |msg: String| Error::parse(&mpath, format!("{msg}; rebuild the pool ({build})"));
        if manifest.experiment != experiment.name {
            return Err(bad(format!(
                "pool was built for experiment {:?}, not {:?}",
                manifest.experiment, experiment.name
            )));
        }
        if manifest.experiment_hash != experiment.hash {
            return Err(bad(format!(
                "pool was built from a different version of {} (experiment hash {} ≠ {})",
                experiment.path.display(),
                short(&manifest.experiment_hash),
                short(&experiment.hash)
            )));
        }
        if (manifest.fps - experiment.fps).abs() > 1e-9 {
            return Err(bad(format!(
                "pool is at {} fps but the experiment plays {} fps",
                manifest.fps, experiment.fps
            )));
        }
        let frames = experiment.stimulus_frames();
        for model in experiment.models_needed() {
            if manifest.of_model(model).next().is_none() {
                return Err(bad(format!("pool has no {model} stimuli")));
            }
        }
        for s in &manifest.stimuli {
            if s.frames < frames {
                return Err(bad(format!(
                    "stimulus {} has {} frames but the experiment shows {frames}",
                    s.id, s.frames
                )));
            }
            let t = Manifest::track_path(&dir, s);
            if !t.is_file() {
                return Err(bad(format!(
                    "track file {} of stimulus {} is missing",
                    t.display(),
                    s.id
                )));
            }
        }
        let manifest_hash = Manifest::hash_file(&dir)?;
        Ok(Pool {
            dir,
            manifest,
            manifest_hash,
        })
    }
}

/// `s` as one POSIX shell word: unchanged when it holds only characters
/// that need no quoting, else in single quotes (a `'` inside written `'\''`),
/// so that a printed command works when pasted into a shell.
pub fn shell_quote(s: &str) -> String {
    let plain = !s.is_empty()
        && s.chars()
            .all(|c| c.is_ascii_alphanumeric() || "-_./,:=@%+".contains(c));
    if plain {
        s.to_string()
    } else {
        format!("'{}'", s.replace('\'', "'\\''"))
    }
}

fn short(h: &str) -> &str {
    &h[..h.len().min(12)]
}
