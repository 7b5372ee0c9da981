//! The session as a state machine, free of any GUI code and driven by an
//! explicit monotonic clock (`now`, seconds), so tests run a whole session in
//! simulated time.
//!
//! ```text
//! Start ──begin──▶ Instructions ──start_trials──▶ Neutral ─▶ Playback ─▶ Response ─┐
//!                                                   ▲                             │ row written
//!                                                   ├─────── next trial ◀─────────┤
//!                                                   └── Break (countdown) ◀─ block ends
//!                                                                      all done ─▶ End
//! ```
//!
//! * **Start** — the experimenter's screen; the display's refresh rate is
//!   measured here from the intervals between [`Session::tick`] calls.
//! * **Instructions** — the experiment's written instructions.
//! * **Neutral** — a blank interval of `neutral_seconds`, extended until both
//!   stimuli of the trial are rendered ([`super::player::Preloader`]).
//! * **Playback** — frame `k` of both stimuli is presented from
//!   `t0 + k/fps` (frame-locked to the experiment's fps, `t0` the first tick of
//!   playback); playback ends at `t0 + N/fps`. A frame never presented (the
//!   display fell behind by more than a frame interval) counts as dropped.
//! * **Response** — the two targets, for `response_seconds`; the response time
//!   is measured from the window's onset. No response in time is a timeout
//!   (`response = none`).
//! * **Break** — after the practice trials (`break_seconds`, `break_message`)
//!   and between blocks (`rest_seconds`), with a countdown. It can be ended
//!   early only by holding a key for [`HOLD_TO_CONTINUE_SECONDS`] (a deliberate
//!   action, not a stray click); at the end of the countdown the subject
//!   continues when ready.
//! * **End** — the sidecar is marked completed.
//!
//! Each trial's row goes to the results CSV through
//! [`crate::results::ResultsWriter`] the moment the trial ends (flushed and
//! fsynced), so a crash loses at most the trial in progress; `--resume`
//! ([`Setup::new`] with `resume`) continues with the next trial of the same
//! schedule.

use super::player::{FrameRenderer, Preloader, PreparedTrial};
use super::schedule::{session_seed, Outcome, PlannedTrial, Schedule};
use super::Pool;
use crate::error::{Error, Result};
use crate::experiment::Experiment;
use crate::results::{
    session_id, session_paths, validate_subject_id, Block, ResultsWriter, SessionMeta, Side,
    RESULTS_VERSION,
};
use image::RgbImage;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// How long the continue key must be held to end a break early, seconds.
pub const HOLD_TO_CONTINUE_SECONDS: f64 = 2.0;

/// Tolerance when deciding which frame is due: a tick within this fraction of
/// a frame interval before `t0 + k/fps` presents frame `k` (absorbs rounding
/// in the clock's floating-point sums).
const FRAME_TOLERANCE: f64 = 1e-3;

/// A session interrupted earlier, to be continued.
#[derive(Debug)]
pub struct ResumePoint {
    /// The results CSV being continued.
    pub csv: PathBuf,
    /// Its sidecar.
    pub json: PathBuf,
    /// The sidecar's contents.
    pub meta: SessionMeta,
    /// The schedule rebuilt from the recorded seed.
    pub schedule: Schedule,
    /// The CSV, opened for appending.
    pub writer: ResultsWriter,
    /// Rows already recorded (the next trial is this index).
    pub done: usize,
}

/// Everything a session needs, checked before any window opens or any trial
/// starts.
#[derive(Debug)]
pub struct Setup {
    /// The experiment.
    pub experiment: Experiment,
    /// Its pool.
    pub pool: Arc<Pool>,
    /// The results root (`results/`); files go to `<root>/<experiment>/`.
    pub results_root: PathBuf,
    /// The subject id given on the command line.
    pub subject: String,
    /// The interrupted session being resumed, if any.
    pub resume: Option<ResumePoint>,
}

impl Setup {
    /// Checks the subject id (safe as a file name), opens and checks the pool
    /// ([`Pool::open`]), and checks that the results directory is writable.
    /// With `resume`, finds the subject's most recent session of this
    /// experiment, refuses it if it is completed or was run with a different
    /// experiment file or pool, rebuilds its schedule from the recorded seed and
    /// checks that the recorded rows are exactly its first trials.
    pub fn new(
        experiment: Experiment,
        stimuli_root: &Path,
        results_root: &Path,
        subject: &str,
        resume: bool,
    ) -> Result<Setup> {
        validate_subject_id(subject)?;
        let pool = Arc::new(Pool::open(&experiment, stimuli_root)?);
        // A schedule must be drawable from this pool (the same checks as every session's).
        Schedule::new(&experiment, &pool.manifest, 0)?;
        let dir = experiment.results_dir(results_root);
        std::fs::create_dir_all(&dir).map_err(|e| {
            Error::invalid(format!(
                "cannot create the results directory {}: {e}",
                dir.display()
            ))
        })?;
        tempfile::tempfile_in(&dir).map_err(|e| {
            Error::invalid(format!(
                "the results directory {} is not writable: {e}",
                dir.display()
            ))
        })?;
        let resume = if resume {
            Some(find_resume(
                &experiment,
                &pool,
                &dir,
                results_root,
                subject,
            )?)
        } else {
            None
        };
        Ok(Setup {
            experiment,
            pool,
            results_root: results_root.to_path_buf(),
            subject: subject.to_string(),
            resume,
        })
    }
}

fn find_resume(
    exp: &Experiment,
    pool: &Pool,
    dir: &Path,
    results_root: &Path,
    subject: &str,
) -> Result<ResumePoint> {
    let mut best: Option<SessionMeta> = None;
    let prefix = format!("{subject}_");
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))? {
        let p = entry.map_err(|e| Error::io(dir, e))?.path();
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if !(name.starts_with(&prefix) && name.ends_with(".json")) {
            continue;
        }
        let m = SessionMeta::read(&p)?;
        let newer = best
            .as_ref()
            .map_or(true, |b| m.started_unix_ms > b.started_unix_ms);
        if m.subject == subject && m.experiment == exp.name && newer {
            best = Some(m);
        }
    }
    let meta = best.ok_or_else(|| {
        Error::invalid(format!(
            "no session of subject {subject:?} to resume in {}; start one without --resume",
            dir.display()
        ))
    })?;
    let (csv, json) = session_paths(results_root, &exp.name, subject, &meta.session);
    if meta.completed {
        return Err(Error::parse(&json, "this session is already completed; resuming it is refused (start a new session without --resume)"));
    }
    if meta.experiment_hash != exp.hash {
        return Err(Error::parse(&json, format!("session was run with a different version of {}; it cannot be resumed with this file", exp.path.display())));
    }
    if meta.pool_manifest_hash != pool.manifest_hash {
        return Err(Error::parse(&json, "session was run with a different stimulus pool (manifest hash differs); it cannot be resumed"));
    }
    let schedule = Schedule::new(exp, &pool.manifest, meta.schedule_seed)?;
    let (writer, rows) = ResultsWriter::open_append(&csv)?;
    if rows.len() >= schedule.len() {
        return Err(Error::parse(
            &csv,
            "every trial of this session is already recorded; resuming it is refused",
        ));
    }
    for (i, r) in rows.iter().enumerate() {
        if r.subject != subject || r.session != meta.session || !schedule.trials[i].matches(r) {
            return Err(Error::at_line(&csv, i + 2, "row does not match the session's schedule (rebuilt from its seed); refusing to continue this file"));
        }
    }
    Ok(ResumePoint {
        csv,
        json,
        meta,
        schedule,
        writer,
        done: rows.len(),
    })
}

/// Why a break is shown.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum BreakKind {
    /// The break for questions after the practice trials.
    AfterPractice,
    /// The rest after recorded block `n`.
    Rest(u32),
}

/// The session's phase.
#[derive(Debug, Clone, PartialEq)]
pub enum Phase {
    /// The experimenter's start screen.
    Start,
    /// The written instructions.
    Instructions,
    /// Blank interval before trial `index` (0-based), at least until `until`.
    Neutral {
        /// Trial index.
        index: usize,
        /// Earliest playback start.
        until: f64,
    },
    /// Both stimuli of trial `index` playing since `t0`.
    Playback {
        /// Trial index.
        index: usize,
        /// Playback onset (time of frame 0).
        t0: f64,
    },
    /// The response window of trial `index`.
    Response {
        /// Trial index.
        index: usize,
        /// Window onset.
        onset: f64,
        /// Timeout.
        deadline: f64,
    },
    /// A break with a countdown ending at `until`; the next trial is `next`.
    Break {
        /// After practice, or a rest between blocks.
        kind: BreakKind,
        /// End of the countdown.
        until: f64,
        /// Index of the trial that follows.
        next: usize,
    },
    /// All trials done; the data file is complete and closed.
    End,
    /// Something went wrong (message); the recorded rows are kept and the
    /// session can be resumed.
    Failed(String),
}

/// The display refresh rate measured from tick intervals.
#[derive(Debug, Clone, Default)]
pub struct RefreshMeter {
    last: Option<f64>,
    dts: Vec<f64>,
}

impl RefreshMeter {
    /// Records a frame at time `now`.
    pub fn sample(&mut self, now: f64) {
        if let Some(l) = self.last {
            let dt = now - l;
            if dt > 0.0 && dt < 1.0 {
                if self.dts.len() == 240 {
                    self.dts.remove(0);
                }
                self.dts.push(dt);
            }
        }
        self.last = Some(now);
    }
    /// `1 / median(frame interval)` once at least 20 intervals were seen.
    pub fn hz(&self) -> Option<f64> {
        if self.dts.len() < 20 {
            return None;
        }
        let mut d = self.dts.clone();
        d.sort_by(|a, b| a.total_cmp(b));
        Some(1.0 / d[d.len() / 2])
    }
}

struct Active {
    schedule: Schedule,
    writer: ResultsWriter,
    meta: SessionMeta,
    csv: PathBuf,
    json: PathBuf,
    /// Clock reading and wall-clock time at `begin`, to date onsets.
    clock0: f64,
    unix0: u64,
}

/// A running session.
pub struct Session {
    experiment: Experiment,
    pool: Arc<Pool>,
    results_root: PathBuf,
    subject: String,
    resume: Option<ResumePoint>,
    active: Option<Active>,
    preloader: Preloader,
    phase: Phase,
    next: usize,
    refresh: RefreshMeter,
    prepared: Option<PreparedTrial>,
    shown: Vec<bool>,
    frame: Option<usize>,
    hold_since: Option<f64>,
    t0: f64,
    last_playback_seconds: Option<f64>,
    resumed: bool,
    log: Vec<String>,
}

impl Session {
    /// A session in the start phase. `background` renders the next trial on a
    /// thread (the real window); without it rendering happens synchronously
    /// (tests, headless runs).
    pub fn new(setup: Setup, renderer: Arc<dyn FrameRenderer>, background: bool) -> Session {
        let Setup {
            experiment,
            pool,
            results_root,
            subject,
            resume,
        } = setup;
        let frames = experiment.stimulus_frames();
        let preloader = Preloader::new(renderer, pool.clone(), frames, background);
        let next = resume.as_ref().map_or(0, |r| r.done);
        let mut log = Vec::new();
        if let Some(r) = &resume {
            if let Some(t) = r.writer.dropped_torn_line() {
                log.push(format!(
                    "dropped a torn last line of {} (that trial is re-run): {t:?}",
                    r.csv.display()
                ));
            }
        }
        let resumed = resume.is_some();
        Session {
            experiment,
            pool,
            results_root,
            subject,
            resume,
            active: None,
            preloader,
            phase: Phase::Start,
            next,
            refresh: RefreshMeter::default(),
            prepared: None,
            shown: Vec::new(),
            frame: None,
            hold_since: None,
            t0: 0.0,
            last_playback_seconds: None,
            resumed,
            log,
        }
    }

    /// The experiment.
    pub fn experiment(&self) -> &Experiment {
        &self.experiment
    }
    /// The pool.
    pub fn pool(&self) -> &Pool {
        &self.pool
    }
    /// The subject id (as given, or as entered on the start screen once begun).
    pub fn subject(&self) -> &str {
        &self.subject
    }
    /// Whether this session continues an interrupted one.
    pub fn is_resume(&self) -> bool {
        self.resumed
    }
    /// The current phase.
    pub fn phase(&self) -> &Phase {
        &self.phase
    }
    /// Index of the next trial to run (= rows recorded so far).
    pub fn next_trial(&self) -> usize {
        self.next
    }
    /// Trials in the session, practice included.
    pub fn total_trials(&self) -> usize {
        self.experiment.total_trials() as usize
    }
    /// The schedule, once the session has begun (or when resuming).
    pub fn schedule(&self) -> Option<&Schedule> {
        self.active
            .as_ref()
            .map(|a| &a.schedule)
            .or(self.resume.as_ref().map(|r| &r.schedule))
    }
    /// The planned trial `index`.
    pub fn trial(&self, index: usize) -> Option<&PlannedTrial> {
        self.schedule().and_then(|s| s.trials.get(index))
    }
    /// The results CSV and sidecar, once the session has begun.
    pub fn paths(&self) -> Option<(&Path, &Path)> {
        self.active
            .as_ref()
            .map(|a| (a.csv.as_path(), a.json.as_path()))
    }
    /// The session's metadata, once begun.
    pub fn meta(&self) -> Option<&SessionMeta> {
        self.active.as_ref().map(|a| &a.meta)
    }
    /// Measured display refresh rate, Hz.
    pub fn refresh_hz(&self) -> Option<f64> {
        self.refresh.hz()
    }
    /// A warning when the measured refresh rate is below the experiment's fps.
    pub fn refresh_warning(&self) -> Option<String> {
        let hz = self.refresh.hz()?;
        (hz < self.experiment.fps * 0.98).then(|| {
            format!(
                "the display refreshes at {hz:.1} Hz, below the experiment's {} fps: frames will be dropped",
                self.experiment.fps
            )
        })
    }
    /// Messages worth showing the experimenter (warnings, dropped frames, …).
    pub fn log(&self) -> &[String] {
        &self.log
    }
    /// Measured duration of the last playback, seconds.
    pub fn last_playback_seconds(&self) -> Option<f64> {
        self.last_playback_seconds
    }
    /// Seconds left in the current countdown (response window or break).
    pub fn remaining(&self, now: f64) -> Option<f64> {
        match self.phase {
            Phase::Response { deadline, .. } => Some((deadline - now).max(0.0)),
            Phase::Break { until, .. } => Some((until - now).max(0.0)),
            _ => None,
        }
    }
    /// Progress of a hold-to-continue in a break, 0–1.
    pub fn hold_progress(&self, now: f64) -> f64 {
        self.hold_since.map_or(0.0, |s| {
            ((now - s) / HOLD_TO_CONTINUE_SECONDS).clamp(0.0, 1.0)
        })
    }
    /// During playback: the frame index presented now and both images.
    pub fn frames(&self) -> Option<(usize, &RgbImage, &RgbImage)> {
        let (Phase::Playback { .. }, Some(k), Some(p)) = (&self.phase, self.frame, &self.prepared)
        else {
            return None;
        };
        Some((k, &p.left.frames[k], &p.right.frames[k]))
    }
    /// The rendered frame size.
    pub fn frame_size(&self) -> (u32, u32) {
        self.preloader.frame_size()
    }

    /// Advances the clock: measures the refresh rate on the start screen, ends
    /// the neutral interval, picks the frame due during playback, times out the
    /// response window. Call once per displayed frame, before drawing.
    pub fn tick(&mut self, now: f64) {
        match self.phase.clone() {
            Phase::Start => self.refresh.sample(now),
            Phase::Neutral { index, until } => {
                if self.prepared.as_ref().map_or(true, |p| p.index != index) {
                    match self.preloader.take_ready(index) {
                        Some(Ok(p)) => self.prepared = Some(p),
                        Some(Err(e)) => {
                            return self.fail(format!("cannot prepare trial {}: {e}", index + 1))
                        }
                        None => {
                            if let Some(t) = self.trial(index).cloned() {
                                self.preloader.request(index, &t);
                            }
                        }
                    }
                }
                if now >= until && self.prepared.as_ref().is_some_and(|p| p.index == index) {
                    self.shown = vec![false; self.experiment.stimulus_frames()];
                    self.phase = Phase::Playback { index, t0: now };
                    self.t0 = now;
                    self.present(now, index, now);
                }
            }
            Phase::Playback { index, t0 } => self.present(now, index, t0),
            Phase::Response { deadline, .. } => {
                if now >= deadline {
                    self.finish_trial(now, None);
                }
            }
            Phase::Break { .. } => {
                if let Some(t) = self.trial(self.next).cloned() {
                    self.preloader.request(self.next, &t);
                }
            }
            Phase::Instructions | Phase::End | Phase::Failed(_) => {}
        }
    }

    fn present(&mut self, now: f64, index: usize, t0: f64) {
        let n = self.shown.len();
        let k = ((now - t0) * self.experiment.fps + FRAME_TOLERANCE)
            .floor()
            .max(0.0) as usize;
        if k < n {
            self.shown[k] = true;
            self.frame = Some(k);
            return;
        }
        self.last_playback_seconds = Some(now - t0);
        self.frame = None;
        self.prepared = None;
        self.phase = Phase::Response {
            index,
            onset: now,
            deadline: now + self.experiment.response_seconds,
        };
        // Render the next trial while the subject responds.
        if let Some(t) = self.trial(index + 1).cloned() {
            self.preloader.request(index + 1, &t);
        }
    }

    fn fail(&mut self, msg: String) {
        self.log.push(msg.clone());
        self.phase = Phase::Failed(msg);
    }

    /// Begins the session (the experimenter pressed Start): creates the results
    /// CSV and sidecar (never overwriting an existing file) or, when resuming,
    /// takes over the interrupted session's files. `unix_ms` is the wall-clock
    /// time at `now`; `subject` may differ from the command line's for a new
    /// session (it is validated again); `fields` are the free subject fields.
    pub fn begin(
        &mut self,
        now: f64,
        unix_ms: u64,
        subject: &str,
        fields: BTreeMap<String, String>,
        display: Option<(u32, u32)>,
    ) -> Result<()> {
        if self.phase != Phase::Start {
            return Err(Error::invalid("the session has already begun"));
        }
        let refresh = self.refresh.hz();
        if let Some(w) = self.refresh_warning() {
            self.log.push(w);
        }
        let active = match self.resume.take() {
            Some(r) => {
                let mut meta = r.meta;
                meta.fields.extend(fields);
                if display.is_some() {
                    meta.display_width = display.map(|d| d.0);
                    meta.display_height = display.map(|d| d.1);
                }
                if refresh.is_some() {
                    meta.measured_refresh_hz = refresh;
                }
                meta.write(&r.json)?;
                self.log.push(format!(
                    "resumed at trial {} of {}",
                    r.done + 1,
                    r.schedule.len()
                ));
                Active {
                    schedule: r.schedule,
                    writer: r.writer,
                    meta,
                    csv: r.csv,
                    json: r.json,
                    clock0: now,
                    unix0: unix_ms,
                }
            }
            None => {
                validate_subject_id(subject)?;
                let session = session_id(unix_ms);
                let seed = session_seed(self.experiment.pool.seed, subject, unix_ms);
                let schedule = Schedule::new(&self.experiment, &self.pool.manifest, seed)?;
                let (csv, json) =
                    session_paths(&self.results_root, &self.experiment.name, subject, &session);
                if json.exists() {
                    return Err(Error::parse(
                        &json,
                        "a session sidecar already exists here; it is never overwritten",
                    ));
                }
                let writer = ResultsWriter::create_new(&csv)?;
                let meta = SessionMeta {
                    version: RESULTS_VERSION,
                    experiment: self.experiment.name.clone(),
                    subject: subject.to_string(),
                    session,
                    fields,
                    experiment_hash: self.experiment.hash.clone(),
                    pool_manifest_hash: self.pool.manifest_hash.clone(),
                    schedule_seed: seed,
                    software_version: env!("CARGO_PKG_VERSION").to_string(),
                    display_width: display.map(|d| d.0),
                    display_height: display.map(|d| d.1),
                    measured_refresh_hz: refresh,
                    started_unix_ms: unix_ms,
                    ended_unix_ms: None,
                    completed: false,
                    trials_planned: schedule.len() as u32,
                    simulated: false,
                    observer: None,
                    mode: crate::results::SessionMode::Desktop,
                    online: None,
                };
                meta.write(&json)?;
                self.subject = subject.to_string();
                Active {
                    schedule,
                    writer,
                    meta,
                    csv,
                    json,
                    clock0: now,
                    unix0: unix_ms,
                }
            }
        };
        if let Some(t) = active.schedule.trials.get(self.next).cloned() {
            self.preloader.request(self.next, &t);
        }
        self.active = Some(active);
        self.phase = Phase::Instructions;
        Ok(())
    }

    /// Leaves the instructions and starts the next trial (its neutral interval).
    pub fn start_trials(&mut self, now: f64) {
        if self.phase == Phase::Instructions {
            self.phase = Phase::Neutral {
                index: self.next,
                until: now + self.experiment.neutral_seconds,
            };
        }
    }

    /// The subject chose `side` at `now`; accepted only during the response
    /// window (before its deadline). Returns whether it was accepted.
    pub fn respond(&mut self, side: Side, now: f64) -> bool {
        match self.phase {
            Phase::Response { deadline, .. } if now < deadline => {
                self.finish_trial(now, Some(side));
                true
            }
            _ => false,
        }
    }

    /// During a break: whether the continue key is held at `now`. Held for
    /// [`HOLD_TO_CONTINUE_SECONDS`] it ends the break early.
    pub fn hold_continue(&mut self, held: bool, now: f64) {
        if !matches!(self.phase, Phase::Break { .. }) || !held {
            self.hold_since = None;
            return;
        }
        let since = *self.hold_since.get_or_insert(now);
        if now - since >= HOLD_TO_CONTINUE_SECONDS {
            self.hold_since = None;
            self.end_break(now);
        }
    }

    /// Whether the break's countdown is over (the subject may continue).
    pub fn break_over(&self, now: f64) -> bool {
        matches!(self.phase, Phase::Break { until, .. } if now >= until)
    }

    /// Continues after a break whose countdown is over; refused (false) before.
    pub fn continue_after_break(&mut self, now: f64) -> bool {
        if self.break_over(now) {
            self.end_break(now);
            true
        } else {
            false
        }
    }

    fn end_break(&mut self, now: f64) {
        if let Phase::Break { next, .. } = self.phase {
            self.phase = Phase::Neutral {
                index: next,
                until: now + self.experiment.neutral_seconds,
            };
        }
    }

    fn finish_trial(&mut self, now: f64, response: Option<Side>) {
        let Phase::Response { index, onset, .. } = self.phase else {
            return;
        };
        let Some(active) = self.active.as_mut() else {
            return;
        };
        let trial = active.schedule.trials[index].clone();
        let n = self.shown.len() as u32;
        let shown = self.shown.iter().filter(|&&s| s).count() as u32;
        let dropped = n - shown;
        if dropped > 0 {
            self.log.push(format!(
                "trial {}: {dropped} of {n} frames dropped",
                trial.trial
            ));
        }
        let onset_unix_ms = (active.unix0 as f64 + (self.t0 - active.clock0) * 1000.0)
            .round()
            .max(0.0) as u64;
        let outcome = Outcome {
            response,
            rt_ms: response.map(|_| (now - onset) * 1000.0),
            onset_unix_ms,
            frames_shown: shown,
            frames_dropped: dropped,
            playback_ms: self.last_playback_seconds.map(|s| s * 1000.0),
        };
        let rec = trial.record(
            &active.meta.experiment,
            &active.meta.subject,
            &active.meta.session,
            &outcome,
        );
        if let Err(e) = active.writer.append(&rec) {
            return self.fail(format!("cannot record trial {}: {e}", trial.trial));
        }
        self.next = index + 1;
        let now_unix = (active.unix0 as f64 + (now - active.clock0) * 1000.0).round() as u64;
        if self.next >= active.schedule.len() {
            active.meta.completed = true;
            active.meta.ended_unix_ms = Some(now_unix);
            let (meta, json) = (active.meta.clone(), active.json.clone());
            if let Err(e) = meta.write(&json) {
                return self.fail(format!("cannot write {}: {e}", json.display()));
            }
            self.phase = Phase::End;
            return;
        }
        let break_seconds = if active.schedule.ends_block(index) {
            match trial.block {
                Block::Practice => Some((BreakKind::AfterPractice, self.experiment.break_seconds)),
                Block::Number(b) => Some((BreakKind::Rest(b), self.experiment.rest_seconds)),
            }
        } else {
            None
        };
        self.phase = match break_seconds {
            Some((kind, s)) if s > 0.0 => Phase::Break {
                kind,
                until: now + s,
                next: self.next,
            },
            _ => Phase::Neutral {
                index: self.next,
                until: now + self.experiment.neutral_seconds,
            },
        };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn refresh_meter_reports_the_median_rate() {
        let mut m = RefreshMeter::default();
        let mut t = 0.0;
        for _ in 0..19 {
            m.sample(t);
            t += 1.0 / 60.0;
        }
        assert_eq!(m.hz(), None, "too few intervals");
        // 60 Hz with an occasional stall: the median ignores the stalls.
        for i in 0..100 {
            m.sample(t);
            t += if i % 10 == 0 { 0.1 } else { 1.0 / 60.0 };
        }
        assert!((m.hz().unwrap() - 60.0).abs() < 1e-6);
        // A pause of over a second (e.g. a dialog) is not a frame interval.
        m.sample(t + 5.0);
        assert!((m.hz().unwrap() - 60.0).abs() < 1e-6);
    }
}
