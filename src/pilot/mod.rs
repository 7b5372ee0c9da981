//! Simulated observers: the whole experiment without people (`jphmm pilot`),
//! the objective realism measures behind them (`jphmm realism`), and the
//! long-run structure of generated behaviour (`jphmm structure`).
//!
//! A simulated observer is blind: it sees each stimulus only as the
//! behaviour track it is rendered from — the numbers, as a [`Clip`], never
//! the model name, the seed, the track's metadata or the manifest — and it is
//! calibrated only on the held-out end of the training track (the part no
//! model was trained on), never on the pool's `original` stimuli.
//!
//! * [`observer`] — the [`Observer`] trait and the list of observers, [`OBSERVERS`].
//! * [`dynamics`] — typicality of short-term motion (velocity/acceleration
//!   densities, heavy tails) and longer-term structure (rhythm, episodes).
//! * [`discriminator`] — a logistic-regression classifier of real vs
//!   surrogate windows.
//! * [`psychometric`] — scores to choices and response times, with internal noise.
//! * [`features`] — the measures they are built on.
//! * [`realism`] — the per-model table of objective measures.
//! * [`structure`] — autocorrelations, episodes and state occupancy over
//!   minutes of generated behaviour (no observer, no pool).

pub mod discriminator;
pub mod dynamics;
pub mod features;
pub mod observer;
pub mod psychometric;
pub mod realism;
pub mod structure;
#[cfg(test)]
pub(crate) mod testdata;

pub use features::Clip;
pub use observer::{Observer, ObserverKind, OBSERVERS};

use crate::error::{Error, Result};
use crate::models::ModelName;
use crate::progress::Progress;
use crate::stimuli::manifest::Manifest;
use crate::track::Track;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

/// The held-out footage of a pool: the last `holdout_fraction` of the
/// manifest's training track. Errors if the manifest names no training track
/// or no hold-out, or the track is unreadable.
pub(crate) fn heldout_footage(manifest: &Manifest, pool_dir: &Path) -> Result<Clip> {
    let mpath = pool_dir.join(crate::stimuli::manifest::MANIFEST_FILE);
    if manifest.training_track.is_empty() {
        return Err(Error::parse(
            &mpath,
            "the manifest names no training track, so there is no held-out footage to calibrate observers on",
        ));
    }
    if !(manifest.holdout_fraction > 0.0 && manifest.holdout_fraction < 1.0) {
        return Err(Error::parse(
            &mpath,
            format!(
                "holdout_fraction is {}; observers need held-out footage (a fraction in (0, 1))",
                manifest.holdout_fraction
            ),
        ));
    }
    let track = Track::read(&manifest.training_track_path(pool_dir))?;
    Ok(split_clips(&track, manifest.holdout_fraction).1)
}

/// A training track as (training part, held-out part): the last `fraction`
/// of its frames held out, or of each clip's for a track of several
/// segments ([`crate::models::segment_splits`], the models' split; the
/// parts are the clips' parts one after another).
pub(crate) fn split_clips(track: &Track, fraction: f64) -> (Clip, Clip) {
    let all = Clip::from_track(track);
    if track.segment_count() == 1 {
        let held = all.tail_fraction(fraction);
        let train = all.slice(0, all.frames() - held.frames());
        return (train, held);
    }
    let splits = crate::models::segment_splits(&track.segment_lengths(), fraction);
    let (mut train, mut held) = (all.slice(0, 0), all.slice(0, 0));
    for (t, h) in splits {
        train.append_segment(&all.slice(t.start, t.end));
        held.append_segment(&all.slice(h.start, h.end));
    }
    (train, held)
}

/// Options of a pilot run. `observer`, `seed` and `noise` are also `jphmm
/// pilot`'s flags (each field's first paragraph its `--help` line); the
/// rest are resolved by the caller (`--subjects` and `--out` default from
/// the experiment). Checked by [`PilotOptions::check`].
#[derive(Debug, Clone, clap::Args)]
pub struct PilotOptions {
    /// Number of simulated subjects (`sim-01`, `sim-02`, …).
    #[arg(skip)]
    pub subjects: u32,
    /// The simulated observer.
    #[arg(long, value_enum, default_value_t = ObserverKind::DEFAULT)]
    pub observer: ObserverKind,
    /// Seed of the pilot (schedules, responses, calibration).
    ///
    /// Schedules, responses and calibration derive from it.
    #[arg(long, default_value_t = 1, long_help = None)]
    pub seed: u64,
    /// Internal noise σ of the psychometric function, nats per stimulus.
    #[arg(long, default_value_t = psychometric::DEFAULT_NOISE)]
    pub noise: f64,
    /// Directory the session files are written to (must hold no session files yet).
    #[arg(skip)]
    pub out_dir: std::path::PathBuf,
    /// Simulated start time of the first simulated subject's session, ms since the Unix epoch.
    #[arg(skip)]
    pub start_unix_ms: u64,
}

impl PilotOptions {
    /// At least one subject and a positive, finite noise; the error names
    /// the flag.
    pub fn check(&self) -> std::result::Result<(), crate::error::OptionError> {
        use crate::error::OptionError;
        if self.subjects == 0 {
            return Err(OptionError::flag(
                "subjects",
                "a pilot needs at least one simulated subject",
            ));
        }
        if !(self.noise.is_finite() && self.noise > 0.0) {
            return Err(OptionError::flag(
                "noise",
                format!("observer noise {} must be a positive number", self.noise),
            ));
        }
        Ok(())
    }
}

/// What a pilot run did.
#[derive(Debug, Clone, serde::Serialize)]
pub struct PilotSummary {
    /// Directory written.
    pub out_dir: std::path::PathBuf,
    /// Observer name.
    pub observer: String,
    /// Session CSVs written, one per simulated subject.
    pub files: Vec<std::path::PathBuf>,
    /// Trials run, practice included.
    pub trials: usize,
    /// Trials that timed out.
    pub timeouts: usize,
    /// Held-out frames the observer was calibrated on.
    pub heldout_frames: usize,
    /// Mean realism score per stimulus type (the researcher's view, computed
    /// after the observer scored every stimulus blind), in pool model order.
    pub mean_score_by_model: Vec<(String, f64)>,
}

/// A seed derived from the pilot seed and a tag (SHA-256, first 8 bytes), so
/// every subject's schedule and responses have their own reproducible stream.
pub(crate) fn derive_seed(seed: u64, tag: &str) -> u64 {
    let h = crate::io::sha256_hex(format!("jphmm-pilot:{seed}:{tag}").as_bytes());
    u64::from_str_radix(&h[..16], 16).expect("hex digest")
}

/// The id of simulated subject `i` (1-based) of `n`: `sim-01`, `sim-02`, …
/// (zero-padded to at least two digits, more when `n ≥ 100`).
pub(crate) fn subject_id(i: u32, n: u32) -> String {
    let width = n.to_string().len().max(2);
    format!("sim-{i:0width$}")
}

/// Runs `opts.subjects` simulated subjects through the experiment's session
/// schedule ([`crate::session::schedule::Schedule`], the code real sessions
/// use) on the pool under `stimuli_root`, writing one session CSV and sidecar
/// per subject into `opts.out_dir` in exactly the session schema.
///
/// Per subject `sim-NN`: the schedule seed is `derive_seed(seed, "schedule:sim-NN")`
/// and the responses' `derive_seed(seed, "responses:sim-NN")`; the observer is
/// calibrated once, with `derive_seed(seed, "calibration")`. The observer
/// scores each stimulus's first `stimulus_frames` frames (what a subject is
/// shown); each trial's choice and response time come from
/// [`psychometric::Psychometric::decide`]. The wall-clock waits are skipped
/// but the recorded times are those of a real session: each trial's onset
/// follows the break/rest, the neutral interval and the previous response, and
/// the next subject starts a minute after the previous one ends.
/// `progress` receives one unit per subject.
pub fn run_pilot(
    experiment: &crate::experiment::Experiment,
    stimuli_root: &Path,
    opts: &PilotOptions,
    progress: Progress,
) -> Result<PilotSummary> {
    opts.check()?;
    let pool = crate::session::Pool::open(experiment, stimuli_root)?;
    let frames = experiment.stimulus_frames();
    let heldout = heldout_footage(&pool.manifest, &pool.dir)?;
    let observer =
        opts.observer
            .calibrate(&heldout, frames, derive_seed(opts.seed, "calibration"))?;
    let scores = score_pool(&pool, observer.as_ref(), frames, opts)?;
    refuse_existing_sessions(&opts.out_dir)?;
    let calibration = format!(
        "last {} frames of {} (held-out fraction {})",
        heldout.frames(),
        pool.manifest.training_track,
        pool.manifest.holdout_fraction
    );
    let mut t_ms = opts.start_unix_ms as f64;
    let mut files = Vec::new();
    let (mut trials, mut timeouts) = (0usize, 0usize);
    for i in 1..=opts.subjects {
        let run = simulate_subject(
            experiment,
            &pool,
            opts,
            &scores,
            &calibration,
            subject_id(i, opts.subjects),
            &mut t_ms,
        )?;
        files.push(run.csv);
        trials += run.trials;
        timeouts += run.timeouts;
        // the next subject starts a minute after the previous one ends
        t_ms += 60_000.0;
        progress(1);
    }
    Ok(PilotSummary {
        out_dir: opts.out_dir.clone(),
        observer: opts.observer.name().to_string(),
        files,
        trials,
        timeouts,
        heldout_frames: heldout.frames(),
        mean_score_by_model: mean_score_by_model(&pool.manifest, &scores),
    })
}

/// Scores every stimulus of the pool blind: the observer gets only the
/// numbers of the frames a subject would see. Keyed by stimulus id.
fn score_pool(
    pool: &crate::session::Pool,
    observer: &dyn Observer,
    frames: usize,
    opts: &PilotOptions,
) -> Result<HashMap<String, f64>> {
    use rayon::prelude::*;
    pool.manifest
        .stimuli
        .par_iter()
        .map(|s| {
            let path = Manifest::track_path(&pool.dir, s);
            let track = Track::read(&path)?;
            if track.frames() < frames {
                return Err(Error::parse(
                    &path,
                    format!(
                        "track has {} frames but the experiment shows {frames}",
                        track.frames()
                    ),
                ));
            }
            let clip = Clip::from_track(&track).slice(0, frames);
            let score = observer.score(&clip).map_err(|e| {
                Error::parse(
                    &path,
                    format!(
                        "the {} observer cannot judge this track: {e}",
                        opts.observer.name()
                    ),
                )
            })?;
            Ok((s.id.clone(), score))
        })
        .collect()
}

/// Refuses an output directory that already holds session files: results are
/// never overwritten or mixed.
fn refuse_existing_sessions(out_dir: &Path) -> Result<()> {
    if !out_dir.is_dir() {
        return Ok(());
    }
    let existing = std::fs::read_dir(out_dir)
        .map_err(|e| Error::io(out_dir, e))?
        .filter_map(|e| e.ok())
        .any(|e| {
            e.path()
                .extension()
                .is_some_and(|x| x == "csv" || x == "json")
        });
    if existing {
        return Err(Error::invalid(format!(
            "{} already holds session files; results are never overwritten or mixed: \
             remove it or give another --out",
            out_dir.display()
        )));
    }
    Ok(())
}

/// What one simulated session wrote.
struct SubjectRun {
    csv: PathBuf,
    trials: usize,
    timeouts: usize,
}

/// Runs one simulated session of `subject` from the clock `t_ms` (advanced to
/// its end): writes its results CSV and sidecar as a real session would.
fn simulate_subject(
    experiment: &crate::experiment::Experiment,
    pool: &crate::session::Pool,
    opts: &PilotOptions,
    scores: &HashMap<String, f64>,
    calibration: &str,
    subject: String,
    t_ms: &mut f64,
) -> Result<SubjectRun> {
    use crate::results::{session_id, ResultsWriter, SessionMeta};
    use crate::session::schedule::{Outcome, Schedule};
    use rand::SeedableRng;

    let frames = experiment.stimulus_frames();
    let psy = psychometric::Psychometric { sigma: opts.noise };
    let window_ms = experiment.response_seconds * 1000.0;
    let schedule_seed = derive_seed(opts.seed, &format!("schedule:{subject}"));
    let response_seed = derive_seed(opts.seed, &format!("responses:{subject}"));
    let schedule = Schedule::new(experiment, &pool.manifest, schedule_seed)?;
    let started = t_ms.round() as u64;
    let session = session_id(started);
    let csv = opts.out_dir.join(format!("{subject}_{session}.csv"));
    let json = opts.out_dir.join(format!("{subject}_{session}.json"));
    let mut fields = std::collections::BTreeMap::new();
    fields.insert("pilot_seed".to_string(), opts.seed.to_string());
    fields.insert("response_seed".to_string(), response_seed.to_string());
    fields.insert("observer_noise".to_string(), opts.noise.to_string());
    fields.insert("calibration".to_string(), calibration.to_string());
    let mut meta = SessionMeta {
        fields,
        simulated: true,
        observer: Some(opts.observer.name().to_string()),
        ..SessionMeta::new(
            experiment,
            &pool.manifest_hash,
            &subject,
            started,
            schedule_seed,
            schedule.len(),
            crate::results::SessionMode::Desktop,
        )
    };
    let mut writer = ResultsWriter::create_new(&csv)?;
    meta.write(&json)?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(response_seed);
    let (mut trials, mut timeouts) = (0usize, 0usize);
    for (k, trial) in schedule.trials.iter().enumerate() {
        if k > 0 && schedule.ends_block(k - 1) {
            let pause = if schedule.trials[k - 1].block == crate::results::Block::Practice {
                experiment.break_seconds
            } else {
                experiment.rest_seconds
            };
            *t_ms += pause * 1000.0;
        }
        *t_ms += experiment.neutral_seconds * 1000.0;
        let onset = t_ms.round() as u64;
        *t_ms += experiment.stimulus_seconds * 1000.0;
        let d = psy.decide(
            scores[&trial.left_stimulus],
            scores[&trial.right_stimulus],
            window_ms,
            &mut rng,
        );
        *t_ms += d.rt_ms.unwrap_or(window_ms);
        let outcome = Outcome {
            response: d.response,
            rt_ms: d.rt_ms,
            onset_unix_ms: onset,
            frames_shown: frames as u32,
            frames_dropped: 0,
            // The simulated display keeps time exactly.
            playback_ms: Some(experiment.stimulus_seconds * 1000.0),
        };
        writer.append(&trial.record(&experiment.name, &subject, &meta.session, &outcome))?;
        trials += 1;
        timeouts += d.response.is_none() as usize;
    }
    meta.ended_unix_ms = Some(t_ms.round() as u64);
    meta.completed = true;
    meta.write(&json)?;
    Ok(SubjectRun {
        csv,
        trials,
        timeouts,
    })
}

/// The mean observer score of each stimulus type in the pool, in
/// [`ModelName`] order.
fn mean_score_by_model(manifest: &Manifest, scores: &HashMap<String, f64>) -> Vec<(String, f64)> {
    ModelName::ALL
        .into_iter()
        .filter_map(|model| {
            let s: Vec<f64> = manifest.of_model(model).map(|e| scores[&e.id]).collect();
            (!s.is_empty()).then(|| (model.to_string(), s.iter().sum::<f64>() / s.len() as f64))
        })
        .collect()
}
