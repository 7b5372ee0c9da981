//! The server's state, free of HTTP: the experiment, its pool, the live
//! sessions and their secrets, and the two operations that change results
//! files — starting (or resuming) a session and recording a trial.
//!
//! Every operation returns either a value or an [`ApiError`] (an HTTP status
//! and a message); nothing here panics on client input.
//!
//! * A session is started by [`App::start`] with the participant's id. A new
//!   participant gets a new session exactly as `jphmm session` makes one (the
//!   same [`session_id`], [`session_seed`], [`Schedule`], files and sidecar),
//!   with `mode = online`. A participant whose latest session is unfinished
//!   continues it: its schedule is rebuilt from the recorded seed and its rows
//!   are checked against it, as `jphmm session --resume` does. A participant
//!   with a completed session is refused.
//! * Each start issues a fresh random per-session secret (and forgets the
//!   previous one of that session), so only the most recently started page can
//!   write, and a page can write only to the session its secret names.
//! * [`App::record`] appends trial `n` only when the file holds exactly
//!   `n − 1` rows; a trial already written is acknowledged again and nothing is
//!   written; a trial ahead of the file is refused. The row is appended and
//!   fsynced by [`ResultsWriter`] before the call returns, so an acknowledged
//!   trial is on disk.

use super::stimulus::StimulusCache;
use crate::experiment::Experiment;
use crate::results::{
    session_id, session_paths, validate_subject_id, Block, ResultsWriter, SessionMeta, SessionMode,
    Side, RESULTS_VERSION,
};
use crate::session::player::FrameRenderer;
use crate::session::schedule::{session_seed, Outcome, Schedule};
use crate::session::Pool;
use rand::RngCore;
use serde::{Deserialize, Serialize};
use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

/// A refused request: the HTTP status and what is wrong.
#[derive(Debug, Clone, PartialEq)]
pub struct ApiError {
    /// HTTP status code (4xx for a bad request, 500 when the server cannot write).
    pub status: u16,
    /// Machine-readable reason (`completed`, `out_of_order`, `bad_secret`, …).
    pub code: &'static str,
    /// What is wrong, in words.
    pub message: String,
}

impl ApiError {
    /// A refusal with `status`, `code` and `message`.
    pub fn new(status: u16, code: &'static str, message: impl Into<String>) -> ApiError {
        ApiError {
            status,
            code,
            message: message.into(),
        }
    }
    fn bad(message: impl Into<String>) -> ApiError {
        ApiError::new(400, "bad_request", message)
    }
    fn internal(message: impl Into<String>) -> ApiError {
        ApiError::new(500, "server_error", message)
    }
}

/// Result of a state operation.
pub type ApiResult<T> = std::result::Result<T, ApiError>;

/// Longest accepted optional text field (study id, Prolific session id).
const MAX_FIELD: usize = 100;
/// Longest accepted user agent.
const MAX_USER_AGENT: usize = 1000;

/// What a page sends to start or continue a session.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartRequest {
    /// The participant id (`PROLIFIC_PID` or `subject`).
    pub subject: String,
    /// Prolific `STUDY_ID`.
    #[serde(default)]
    pub study_id: Option<String>,
    /// Prolific `SESSION_ID`.
    #[serde(default)]
    pub session_id: Option<String>,
    /// `navigator.userAgent`.
    #[serde(default)]
    pub user_agent: String,
    /// Refresh rate measured by the page, Hz.
    #[serde(default)]
    pub refresh_hz: Option<f64>,
    /// Viewport width, CSS pixels.
    #[serde(default)]
    pub window_width: u32,
    /// Viewport height, CSS pixels.
    #[serde(default)]
    pub window_height: u32,
    /// `screen.width`, CSS pixels.
    #[serde(default)]
    pub screen_width: Option<u32>,
    /// `screen.height`, CSS pixels.
    #[serde(default)]
    pub screen_height: Option<u32>,
    /// Whether the page is fullscreen.
    #[serde(default)]
    pub fullscreen: bool,
}

/// One planned trial as the page sees it.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PageTrial {
    /// 1-based trial number (the CSV's `trial`).
    pub trial: u32,
    /// `practice` or the block number.
    pub block: String,
    /// 1-based index within the block.
    pub trial_in_block: u32,
    /// Left stimulus id.
    pub left: String,
    /// Right stimulus id.
    pub right: String,
    /// Seconds of the break that follows this trial (0: none).
    pub break_after: f64,
    /// Whether that break follows the practice trials (else it is a rest).
    pub after_practice: bool,
}

/// The answer to a start.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct StartResponse {
    /// The per-session secret every trial request must carry.
    pub secret: String,
    /// The session id (`YYYYMMDDTHHMMSSZ`).
    pub session: String,
    /// Index (0-based) of the next trial to run: the rows already recorded.
    pub next: usize,
    /// Whether this continues an earlier session.
    pub resumed: bool,
    /// The whole schedule, in order.
    pub trials: Vec<PageTrial>,
}

/// One finished trial, as the page reports it.
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TrialRequest {
    /// The secret of the session.
    pub secret: String,
    /// 1-based trial number.
    pub trial: u32,
    /// `left`, `right`, or null on timeout.
    pub response: Option<String>,
    /// Response time, ms from the response window's onset (null on timeout).
    #[serde(default)]
    pub rt_ms: Option<f64>,
    /// Stimulus onset, ms since the Unix epoch.
    pub onset_unix_ms: u64,
    /// Frames presented.
    pub frames_shown: u32,
    /// Frames never presented.
    pub frames_dropped: u32,
    /// Measured playback duration, ms.
    #[serde(default)]
    pub playback_ms: Option<f64>,
    /// Whether the tab was hidden at some point during playback.
    #[serde(default)]
    pub hidden: bool,
}

/// The answer to a recorded trial.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TrialResponse {
    /// Rows now recorded (the next trial's 0-based index).
    pub next: usize,
    /// Whether this trial was already recorded (nothing was written).
    pub duplicate: bool,
    /// Whether the session is complete.
    pub completed: bool,
}

/// One session's row in the experimenter's progress table.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Progress {
    /// Participant id.
    pub subject: String,
    /// Session id.
    pub session: String,
    /// `desktop` or `online`.
    pub mode: SessionMode,
    /// Rows recorded.
    pub trials_done: usize,
    /// Trials planned.
    pub trials_planned: u32,
    /// Whether the session is complete.
    pub completed: bool,
    /// Last write to the session's files, ms since the Unix epoch.
    pub last_seen_unix_ms: u64,
    /// Prolific study id, when given.
    pub study_id: Option<String>,
}

struct Live {
    subject: String,
    schedule: Schedule,
    writer: ResultsWriter,
    meta: SessionMeta,
    json: PathBuf,
    done: usize,
    secret: String,
    /// Starts so far (a session reopened from disk counts as started).
    starts: u32,
}

/// The server's state (shared by every request).
pub struct App {
    /// The experiment.
    pub experiment: Experiment,
    /// Its pool, checked.
    pub pool: Arc<Pool>,
    /// The results root; files go to `<root>/<experiment>/`.
    pub results_root: PathBuf,
    /// The experimenter's token.
    pub token: String,
    /// Encoded stimuli.
    pub stimuli: StimulusCache,
    /// Live sessions by participant id.
    live: Mutex<HashMap<String, Arc<Mutex<Live>>>>,
    /// Secrets → participant id.
    secrets: Mutex<HashMap<String, String>>,
    /// Serialises starts of the same participant (and new-session creation).
    start_lock: Mutex<()>,
}

/// `n` random bytes from the operating system's CSPRNG, as lowercase hex.
pub fn random_hex(n: usize) -> String {
    let mut b = vec![0u8; n];
    rand::rngs::OsRng.fill_bytes(&mut b);
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Compares two strings in time independent of where they differ.
pub fn constant_time_eq(a: &str, b: &str) -> bool {
    let (a, b) = (a.as_bytes(), b.as_bytes());
    if a.len() != b.len() {
        return false;
    }
    a.iter().zip(b).fold(0u8, |acc, (x, y)| acc | (x ^ y)) == 0
}

fn now_unix_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    // A panic while holding a lock cannot leave a torn row (rows are written
    // whole or not at all), so a poisoned lock's data is still consistent.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

fn check_field(what: &str, v: &Option<String>) -> ApiResult<()> {
    if let Some(s) = v {
        if s.chars().count() > MAX_FIELD || s.chars().any(char::is_control) {
            return Err(ApiError::bad(format!(
                "{what} must be at most {MAX_FIELD} printable characters"
            )));
        }
    }
    Ok(())
}

impl App {
    /// The state for an experiment whose pool and results directory were
    /// checked (by [`crate::session::logic::Setup::new`]).
    pub fn new(
        experiment: Experiment,
        pool: Arc<Pool>,
        results_root: PathBuf,
        renderer: Arc<dyn FrameRenderer>,
        token: String,
        cache_bytes: usize,
    ) -> App {
        let frames = experiment.stimulus_frames();
        let stimuli = StimulusCache::new(renderer, pool.clone(), frames, cache_bytes);
        App {
            experiment,
            pool,
            results_root,
            token,
            stimuli,
            live: Mutex::default(),
            secrets: Mutex::default(),
            start_lock: Mutex::default(),
        }
    }

    /// The experiment's results directory.
    pub fn results_dir(&self) -> PathBuf {
        self.experiment.results_dir(&self.results_root)
    }

    /// Whether `token` is the experimenter's (constant time).
    pub fn token_ok(&self, token: &str) -> bool {
        constant_time_eq(token, &self.token)
    }

    fn page_trials(&self, schedule: &Schedule) -> Vec<PageTrial> {
        schedule
            .trials
            .iter()
            .enumerate()
            .map(|(i, t)| {
                let last = i + 1 == schedule.len();
                let (break_after, after_practice) = if schedule.ends_block(i) && !last {
                    match t.block {
                        Block::Practice => (self.experiment.break_seconds, true),
                        Block::Number(_) => (self.experiment.rest_seconds, false),
                    }
                } else {
                    (0.0, false)
                };
                PageTrial {
                    trial: t.trial,
                    block: t.block.to_string(),
                    trial_in_block: t.trial_in_block,
                    left: self.stimuli.public_id(&t.left_stimulus),
                    right: self.stimuli.public_id(&t.right_stimulus),
                    break_after,
                    after_practice,
                }
            })
            .collect()
    }

    /// Every sidecar of `subject` for this experiment.
    fn sidecars_of(&self, subject: &str) -> ApiResult<Vec<(PathBuf, SessionMeta)>> {
        let dir = self.results_dir();
        let prefix = format!("{subject}_");
        let rd = std::fs::read_dir(&dir)
            .map_err(|e| ApiError::internal(format!("cannot read {}: {e}", dir.display())))?;
        let mut out = Vec::new();
        for entry in rd.flatten() {
            let p = entry.path();
            let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
            if !(name.starts_with(&prefix) && name.ends_with(".json")) {
                continue;
            }
            let m = SessionMeta::read(&p).map_err(|e| ApiError::internal(e.to_string()))?;
            if m.subject == subject && m.experiment == self.experiment.name {
                out.push((p, m));
            }
        }
        out.sort_by_key(|(_, m)| m.started_unix_ms);
        Ok(out)
    }

    /// Starts the participant's session, or continues their unfinished one
    /// (module docs). Refuses a participant who has completed a session (409,
    /// `completed`).
    pub fn start(&self, req: &StartRequest) -> ApiResult<StartResponse> {
        validate_subject_id(&req.subject).map_err(|e| ApiError::bad(e.to_string()))?;
        check_field("study_id", &req.study_id)?;
        check_field("session_id", &req.session_id)?;
        if req.user_agent.chars().count() > MAX_USER_AGENT {
            return Err(ApiError::bad("user_agent is too long"));
        }
        if let Some(hz) = req.refresh_hz {
            if !(hz.is_finite() && hz > 0.0 && hz < 1000.0) {
                return Err(ApiError::bad(format!(
                    "refresh_hz {hz} is not a rate in (0, 1000) Hz"
                )));
            }
        }
        let _guard = lock(&self.start_lock);
        let subject = req.subject.clone();
        let existing = lock(&self.live).get(&subject).cloned();
        let live = match existing {
            Some(l) => l,
            None => {
                let l = Arc::new(Mutex::new(self.open_or_create(req)?));
                lock(&self.live).insert(subject.clone(), l.clone());
                l
            }
        };
        let mut l = lock(&live);
        if l.meta.completed {
            return Err(ApiError::new(
                409,
                "completed",
                format!("participant {subject:?} has already completed this experiment"),
            ));
        }
        let resumed = l.starts > 0;
        l.starts += 1;
        // Record the browser of this (latest) start.
        let mut online = l.meta.online.clone().unwrap_or_default();
        online.user_agent = req.user_agent.clone();
        online.refresh_hz = req.refresh_hz;
        online.window_width = req.window_width;
        online.window_height = req.window_height;
        online.fullscreen = req.fullscreen;
        if req.study_id.is_some() {
            online.study_id = req.study_id.clone();
        }
        if req.session_id.is_some() {
            online.prolific_session_id = req.session_id.clone();
        }
        l.meta.online = Some(online);
        l.meta.mode = SessionMode::Online;
        if req.refresh_hz.is_some() {
            l.meta.measured_refresh_hz = req.refresh_hz;
        }
        if req.screen_width.is_some() {
            l.meta.display_width = req.screen_width;
            l.meta.display_height = req.screen_height;
        }
        l.meta
            .write(&l.json)
            .map_err(|e| ApiError::internal(e.to_string()))?;
        let secret = random_hex(32);
        {
            let mut s = lock(&self.secrets);
            s.remove(&l.secret);
            s.insert(secret.clone(), subject.clone());
        }
        l.secret = secret.clone();
        Ok(StartResponse {
            secret,
            session: l.meta.session.clone(),
            next: l.done,
            resumed,
            trials: self.page_trials(&l.schedule),
        })
    }

    /// Opens the participant's unfinished session from disk, or creates one.
    fn open_or_create(&self, req: &StartRequest) -> ApiResult<Live> {
        let subject = &req.subject;
        let sidecars = self.sidecars_of(subject)?;
        if let Some((p, _)) = sidecars.iter().find(|(_, m)| m.completed) {
            return Err(ApiError::new(
                409,
                "completed",
                format!(
                    "participant {subject:?} has already completed this experiment ({})",
                    p.file_name().and_then(|n| n.to_str()).unwrap_or("")
                ),
            ));
        }
        if let Some((json, meta)) = sidecars.into_iter().last() {
            return self.reopen(json, meta);
        }
        let mut unix_ms = now_unix_ms();
        // One session per participant per second (the id's resolution).
        let (session, csv, json) = loop {
            let session = session_id(unix_ms);
            let (csv, json) =
                session_paths(&self.results_root, &self.experiment.name, subject, &session);
            if !json.exists() && !csv.exists() {
                break (session, csv, json);
            }
            unix_ms += 1000;
        };
        let seed = session_seed(self.experiment.pool.seed, subject, unix_ms);
        let schedule = Schedule::new(&self.experiment, &self.pool.manifest, seed)
            .map_err(|e| ApiError::internal(e.to_string()))?;
        let writer =
            ResultsWriter::create_new(&csv).map_err(|e| ApiError::internal(e.to_string()))?;
        let meta = SessionMeta {
            version: RESULTS_VERSION,
            experiment: self.experiment.name.clone(),
            subject: subject.clone(),
            session,
            fields: BTreeMap::new(),
            experiment_hash: self.experiment.hash.clone(),
            pool_manifest_hash: self.pool.manifest_hash.clone(),
            schedule_seed: seed,
            software_version: env!("CARGO_PKG_VERSION").to_string(),
            display_width: None,
            display_height: None,
            measured_refresh_hz: None,
            started_unix_ms: unix_ms,
            ended_unix_ms: None,
            completed: false,
            trials_planned: schedule.len() as u32,
            simulated: false,
            observer: None,
            mode: SessionMode::Online,
            online: None,
        };
        meta.write(&json)
            .map_err(|e| ApiError::internal(e.to_string()))?;
        Ok(Live {
            subject: subject.clone(),
            schedule,
            writer,
            meta,
            json,
            done: 0,
            secret: String::new(),
            starts: 0,
        })
    }

    /// Continues an unfinished session from its files (as `--resume` does).
    fn reopen(&self, json: PathBuf, meta: SessionMeta) -> ApiResult<Live> {
        let conflict = |m: String| ApiError::new(409, "cannot_resume", m);
        if meta.experiment_hash != self.experiment.hash {
            return Err(conflict(format!(
                "{}: the session was run with a different version of the experiment file; it cannot be continued",
                json.display()
            )));
        }
        if meta.pool_manifest_hash != self.pool.manifest_hash {
            return Err(conflict(format!(
                "{}: the session was run with a different stimulus pool; it cannot be continued",
                json.display()
            )));
        }
        let (csv, _) = session_paths(
            &self.results_root,
            &self.experiment.name,
            &meta.subject,
            &meta.session,
        );
        let schedule = Schedule::new(&self.experiment, &self.pool.manifest, meta.schedule_seed)
            .map_err(|e| ApiError::internal(e.to_string()))?;
        let (writer, rows) =
            ResultsWriter::open_append(&csv).map_err(|e| conflict(e.to_string()))?;
        for (i, r) in rows.iter().enumerate() {
            let ok = schedule.trials.get(i).is_some_and(|t| t.matches(r))
                && r.subject == meta.subject
                && r.session == meta.session;
            if !ok {
                return Err(conflict(format!(
                    "{}:{}: row does not match the session's schedule; refusing to continue this file",
                    csv.display(),
                    i + 2
                )));
            }
        }
        let done = rows.len();
        let mut meta = meta;
        if done >= schedule.len() && !meta.completed {
            // Every row was written but the sidecar update was lost.
            meta.completed = true;
            meta.write(&json)
                .map_err(|e| ApiError::internal(e.to_string()))?;
        }
        Ok(Live {
            subject: meta.subject.clone(),
            schedule,
            writer,
            meta,
            json,
            done,
            secret: String::new(),
            starts: 1,
        })
    }

    /// Records one trial (module docs): 403 for an unknown secret, 409 for a
    /// trial ahead of the file, 400 for an impossible row.
    pub fn record(&self, req: &TrialRequest) -> ApiResult<TrialResponse> {
        let subject = lock(&self.secrets).get(&req.secret).cloned();
        let live = subject.and_then(|s| lock(&self.live).get(&s).cloned());
        let Some(live) = live else {
            return Err(ApiError::new(
                403,
                "bad_secret",
                "unknown or expired session secret: start the session again",
            ));
        };
        let mut l = lock(&live);
        if !constant_time_eq(&req.secret, &l.secret) {
            return Err(ApiError::new(
                403,
                "bad_secret",
                "this session was continued in another window",
            ));
        }
        let n = req.trial as usize;
        if n == 0 || n > l.schedule.len() {
            return Err(ApiError::bad(format!(
                "trial {} is not in the session (1–{})",
                req.trial,
                l.schedule.len()
            )));
        }
        if n <= l.done {
            return Ok(TrialResponse {
                next: l.done,
                duplicate: true,
                completed: l.meta.completed,
            });
        }
        if n > l.done + 1 {
            return Err(ApiError::new(
                409,
                "out_of_order",
                format!(
                    "trial {n} is ahead of the recorded trials: trial {} comes next",
                    l.done + 1
                ),
            ));
        }
        let outcome = self.outcome(req)?;
        let planned = l.schedule.trials[n - 1].clone();
        let rec = planned.record(
            &l.meta.experiment,
            &l.meta.subject,
            &l.meta.session,
            &outcome,
        );
        rec.validate().map_err(ApiError::bad)?;
        l.writer
            .append(&rec)
            .map_err(|e| ApiError::internal(format!("cannot record trial {n}: {e}")))?;
        l.done = n;
        let mut meta_changed = false;
        if req.hidden {
            if let Some(o) = l.meta.online.as_mut() {
                o.hidden_trials.push(n);
                meta_changed = true;
            }
        }
        if l.done == l.schedule.len() {
            l.meta.completed = true;
            l.meta.ended_unix_ms = Some(now_unix_ms());
            meta_changed = true;
        }
        if meta_changed {
            l.meta
                .write(&l.json)
                .map_err(|e| ApiError::internal(e.to_string()))?;
        }
        if l.meta.completed {
            let secret = std::mem::take(&mut l.secret);
            lock(&self.secrets).remove(&secret);
        }
        Ok(TrialResponse {
            next: l.done,
            duplicate: false,
            completed: l.meta.completed,
        })
    }

    fn outcome(&self, req: &TrialRequest) -> ApiResult<Outcome> {
        let frames = self.experiment.stimulus_frames() as u64;
        if u64::from(req.frames_shown) + u64::from(req.frames_dropped) != frames {
            return Err(ApiError::bad(format!(
                "frames_shown + frames_dropped = {} but a stimulus has {frames} frames",
                u64::from(req.frames_shown) + u64::from(req.frames_dropped)
            )));
        }
        let response = match req.response.as_deref() {
            None => None,
            Some(s) => Some(s.parse::<Side>().map_err(ApiError::bad)?),
        };
        let limit = self.experiment.response_seconds * 1000.0 + 100.0;
        let rt_ms = match (response, req.rt_ms) {
            (None, None) => None,
            (None, Some(_)) => return Err(ApiError::bad("rt_ms given for a timeout")),
            (Some(_), None) => return Err(ApiError::bad("rt_ms missing for a response")),
            (Some(_), Some(t)) if t.is_finite() && (0.0..=limit).contains(&t) => Some(t),
            (Some(_), Some(t)) => {
                return Err(ApiError::bad(format!(
                    "rt_ms {t} is outside the response window (0–{} ms)",
                    self.experiment.response_seconds * 1000.0
                )))
            }
        };
        if let Some(p) = req.playback_ms {
            if !(p.is_finite() && (0.0..86_400_000.0).contains(&p)) {
                return Err(ApiError::bad(format!("playback_ms {p} is not a duration")));
            }
        }
        if req.onset_unix_ms == 0 {
            return Err(ApiError::bad("onset_unix_ms is 0"));
        }
        Ok(Outcome {
            response,
            rt_ms,
            onset_unix_ms: req.onset_unix_ms,
            frames_shown: req.frames_shown,
            frames_dropped: req.frames_dropped,
            playback_ms: req.playback_ms,
        })
    }

    /// Progress of every session of the experiment, from the files (so
    /// sessions from before a restart are listed too).
    pub fn progress(&self) -> ApiResult<Vec<Progress>> {
        let dir = self.results_dir();
        let rd = std::fs::read_dir(&dir)
            .map_err(|e| ApiError::internal(format!("cannot read {}: {e}", dir.display())))?;
        let mut out = Vec::new();
        for entry in rd.flatten() {
            let p = entry.path();
            if p.extension().and_then(|x| x.to_str()) != Some("json") {
                continue;
            }
            let Ok(m) = SessionMeta::read(&p) else {
                continue;
            };
            let csv = p.with_extension("csv");
            let (rows, mtime) = match std::fs::read(&csv) {
                Ok(b) => {
                    let lines = b.iter().filter(|&&c| c == b'\n').count();
                    let t = std::fs::metadata(&csv)
                        .and_then(|md| md.modified())
                        .ok()
                        .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
                        .map_or(0, |d| d.as_millis() as u64);
                    (lines.saturating_sub(1), t)
                }
                Err(_) => (0, 0),
            };
            out.push(Progress {
                subject: m.subject.clone(),
                session: m.session.clone(),
                mode: m.mode,
                trials_done: rows,
                trials_planned: m.trials_planned,
                completed: m.completed,
                last_seen_unix_ms: mtime.max(m.started_unix_ms),
                study_id: m.online.as_ref().and_then(|o| o.study_id.clone()),
            });
        }
        out.sort_by(|a, b| (&a.subject, &a.session).cmp(&(&b.subject, &b.session)));
        Ok(out)
    }

    /// The experiment's results directory as a zip (`<experiment>/<file>` for
    /// every session CSV and sidecar).
    pub fn results_zip(&self) -> ApiResult<Vec<u8>> {
        use std::io::Write;
        let dir = self.results_dir();
        let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
            .map_err(|e| ApiError::internal(format!("cannot read {}: {e}", dir.display())))?
            .flatten()
            .map(|e| e.path())
            .filter(|p| {
                let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
                !name.starts_with('.')
                    && p.is_file()
                    && matches!(p.extension().and_then(|x| x.to_str()), Some("csv" | "json"))
            })
            .collect();
        files.sort();
        let mut zip = zip::ZipWriter::new(std::io::Cursor::new(Vec::new()));
        let opts = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated);
        for p in files {
            let bytes = std::fs::read(&p)
                .map_err(|e| ApiError::internal(format!("cannot read {}: {e}", p.display())))?;
            let name = format!(
                "{}/{}",
                self.experiment.name,
                p.file_name().and_then(|n| n.to_str()).unwrap_or("")
            );
            zip.start_file(name, opts)
                .map_err(|e| ApiError::internal(format!("zip: {e}")))?;
            zip.write_all(&bytes)
                .map_err(|e| ApiError::internal(format!("zip: {e}")))?;
        }
        let c = zip
            .finish()
            .map_err(|e| ApiError::internal(format!("zip: {e}")))?;
        Ok(c.into_inner())
    }

    /// Number of live sessions (loaded since the server started).
    pub fn live_sessions(&self) -> usize {
        lock(&self.live).len()
    }
}

impl std::fmt::Debug for Live {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Live")
            .field("subject", &self.subject)
            .field("done", &self.done)
            .finish()
    }
}
