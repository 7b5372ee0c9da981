//! Load and fault runs: `N` simulated participants, each a thread running the
//! page's protocol over loopback HTTP against a real `jphmm serve` process,
//! with the stimulus and response times shortened to a think time. Midway
//! the server is killed with SIGKILL and restarted on the same directories
//! and port; the participants retry with backoff, start again when their
//! secret is unknown to the new process, and must all finish.
//!
//! Afterwards every participant's CSV is read back: it must hold each trial
//! of the schedule exactly once, and every trial a participant saw
//! acknowledged must be there ("0 lost, 0 duplicated").

use super::client::{encode, request_with, Reply};
use crate::error::{Error, Result};
use crate::results::read_session_csv;
use std::io::{BufRead, BufReader};
use std::net::SocketAddr;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// What to run. `experiment`, `stimuli`, `participants` and `think_ms` are
/// also `jphmm bench serve`'s flags (each field's doc its `--help` line);
/// the caller sets the rest.
#[derive(Debug, Clone, clap::Args)]
pub struct LoadOptions {
    /// The `jphmm` executable to run as the server.
    #[arg(skip)]
    pub exe: PathBuf,
    /// Experiment file (its pool must be built).
    #[arg(long, default_value = "experiments/quick.toml")]
    pub experiment: PathBuf,
    /// Stimuli root.
    #[arg(long, default_value = "stimuli")]
    pub stimuli: PathBuf,
    /// Results root (should be empty).
    #[arg(skip)]
    pub results: PathBuf,
    /// Simulated participants.
    #[arg(long, default_value_t = 200)]
    pub participants: usize,
    /// Pause between a participant's trials, ms.
    ///
    /// The shortened trial.
    #[arg(long, default_value_t = 100, long_help = None)]
    pub think_ms: u64,
    /// Kill the server with SIGKILL once this fraction of all trials is
    /// acknowledged, then restart it (`None`: no kill).
    #[arg(skip)]
    pub kill_at: Option<f64>,
    /// Participant ids are `<prefix>NNN`.
    #[arg(skip)]
    pub prefix: String,
    /// Whether each participant fetches its first trial's two stimuli.
    #[arg(skip)]
    pub fetch_stimuli: bool,
}

/// What happened.
#[derive(Debug, Clone, serde::Serialize)]
pub struct LoadReport {
    /// Participants run.
    pub participants: usize,
    /// Participants whose session completed.
    pub completed: usize,
    /// Trials per session.
    pub trials_per_session: usize,
    /// Rows expected in all CSVs.
    pub rows_expected: usize,
    /// Rows found.
    pub rows_written: usize,
    /// Acknowledged trials missing from the files, plus planned trials never written.
    pub rows_lost: usize,
    /// Rows present more than once.
    pub rows_duplicated: usize,
    /// Times the server was killed and restarted.
    pub restarts: usize,
    /// Trial saves acknowledged.
    pub saves: usize,
    /// Retries (connection errors, 5xx, restarts).
    pub retries: usize,
    /// Median trial-save latency, ms.
    pub save_p50_ms: f64,
    /// 99th percentile trial-save latency, ms.
    pub save_p99_ms: f64,
    /// Largest trial-save latency, ms.
    pub save_max_ms: f64,
    /// Bytes of one trial's two stimuli (first participant's first trial).
    pub stimulus_pair_bytes: Option<usize>,
    /// Median time from start to both first stimuli fetched, ms.
    pub first_trial_ready_p50_ms: Option<f64>,
    /// Wall time of the run, s.
    pub seconds: f64,
}

/// A `jphmm serve` child process.
pub struct ServerProcess {
    child: Child,
    /// Where it listens.
    pub addr: SocketAddr,
    /// The experimenter token it printed.
    pub token: String,
}

impl ServerProcess {
    /// Starts `exe serve` on `bind` and waits until it prints its links.
    pub fn spawn(
        exe: &Path,
        experiment: &Path,
        stimuli: &Path,
        results: &Path,
        bind: &str,
    ) -> Result<ServerProcess> {
        Self::spawn_with(exe, experiment, stimuli, results, bind, &[])
    }

    /// [`Self::spawn`] with extra arguments (e.g. `--public-url`).
    pub fn spawn_with(
        exe: &Path,
        experiment: &Path,
        stimuli: &Path,
        results: &Path,
        bind: &str,
        extra: &[&str],
    ) -> Result<ServerProcess> {
        let mut child = Command::new(exe)
            .arg("serve")
            .arg("--experiment")
            .arg(experiment)
            .arg("--stimuli")
            .arg(stimuli)
            .arg("--results")
            .arg(results)
            .arg("--bind")
            .arg(bind)
            .args(extra)
            .env("JPHMM_NO_PROGRESS", "1")
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| Error::invalid(format!("cannot run {}: {e}", exe.display())))?;
        let stdout = child.stdout.take().expect("piped");
        let mut lines = BufReader::new(stdout).lines();
        let (mut addr, mut token) = (None, None);
        for line in lines.by_ref() {
            let Ok(line) = line else { break };
            if let Some(a) = line.strip_prefix("listening on http://") {
                addr = a.trim().parse::<SocketAddr>().ok();
            }
            if let Some(i) = line.find("token=") {
                token = Some(line[i + 6..].trim().to_string());
            }
            if addr.is_some() && token.is_some() {
                break;
            }
        }
        // Keep draining stdout so the child never blocks on a full pipe.
        std::thread::spawn(move || for _ in lines {});
        match (addr, token) {
            (Some(addr), Some(token)) => Ok(ServerProcess { child, addr, token }),
            _ => {
                let _ = child.kill();
                let out = child.wait_with_output().ok();
                let err = out
                    .map(|o| String::from_utf8_lossy(&o.stderr).into_owned())
                    .unwrap_or_default();
                Err(Error::invalid(format!(
                    "the server did not start: {}",
                    err.trim()
                )))
            }
        }
    }

    /// SIGKILL (no chance to flush or clean up), then reap.
    pub fn kill(mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

impl Drop for ServerProcess {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[derive(Default)]
struct Shared {
    latencies: Mutex<Vec<f64>>,
    ready: Mutex<Vec<f64>>,
    pair_bytes: Mutex<Option<usize>>,
    acked: AtomicUsize,
    retries: AtomicUsize,
    lost_acks: AtomicUsize,
    errors: Mutex<Vec<String>>,
    addr: Mutex<Option<SocketAddr>>,
}

const TIMEOUT: Duration = Duration::from_secs(30);
const GIVE_UP: Duration = Duration::from_secs(180);

fn addr_of(s: &Shared) -> SocketAddr {
    s.addr
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .expect("server address set")
}

/// Sends with retries on connection errors and 5xx, until [`GIVE_UP`].
fn send(
    s: &Shared,
    method: &str,
    target: &str,
    headers: &[(&str, &str)],
    body: Option<&[u8]>,
) -> std::result::Result<(Reply, f64), String> {
    let t_start = Instant::now();
    let mut backoff = Duration::from_millis(20);
    loop {
        let t0 = Instant::now();
        match request_with(addr_of(s), method, target, headers, body, TIMEOUT) {
            Ok(r) if r.status < 500 => return Ok((r, t0.elapsed().as_secs_f64() * 1000.0)),
            Ok(_) | Err(_) => {
                s.retries.fetch_add(1, Ordering::Relaxed);
                if t_start.elapsed() > GIVE_UP {
                    return Err(format!("{method} {target}: no answer for {GIVE_UP:?}"));
                }
                std::thread::sleep(backoff);
                backoff = (backoff * 2).min(Duration::from_millis(1000));
            }
        }
    }
}

/// Starts (or continues) a session; `None` when the server says it is completed.
fn start(s: &Shared, subject: &str) -> std::result::Result<Option<serde_json::Value>, String> {
    let body = serde_json::json!({
        "subject": subject,
        "user_agent": "jphmm-bench",
        "refresh_hz": 60.0,
        "window_width": 1280,
        "window_height": 800,
        "fullscreen": true,
    })
    .to_string();
    let (r, _) = send(s, "POST", "/api/start", &[], Some(body.as_bytes()))?;
    if r.status == 409 && r.json()["code"] == "completed" {
        return Ok(None);
    }
    if r.status != 200 {
        return Err(format!(
            "start {subject}: {} {}",
            r.status,
            String::from_utf8_lossy(&r.body)
        ));
    }
    Ok(Some(r.json()))
}

fn participant(
    s: &Shared,
    subject: &str,
    frames: usize,
    think: Duration,
    fetch: bool,
) -> std::result::Result<(), String> {
    let t_begin = Instant::now();
    let mut st = start(s, subject)?.ok_or_else(|| format!("{subject} is already completed"))?;
    let total = st["total"].as_u64().unwrap_or(0) as usize;
    if fetch {
        let mut bytes = 0;
        let secret = st["secret"].as_str().unwrap_or("").to_string();
        for side in ["left", "right"] {
            let id = st["trials"][0][side].as_str().unwrap_or("");
            let (r, _) = send(
                s,
                "GET",
                &format!("/api/stimulus/{}", encode(id)),
                &[(super::routes::SECRET_HEADER, &secret)],
                None,
            )?;
            if r.status != 200 {
                return Err(format!("stimulus {id}: {}", r.status));
            }
            bytes += r.body.len();
        }
        s.ready
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .push(t_begin.elapsed().as_secs_f64() * 1000.0);
        s.pair_bytes
            .lock()
            .unwrap_or_else(|p| p.into_inner())
            .get_or_insert(bytes);
    }
    let mut acked = st["next"].as_u64().unwrap_or(0) as usize;
    let mut i = acked;
    while i < total {
        std::thread::sleep(think);
        let trial = i + 1;
        let respond = trial % 5 != 0;
        let body = serde_json::json!({
            "secret": st["secret"],
            "trial": trial,
            "response": if respond { serde_json::json!(if trial % 2 == 0 { "left" } else { "right" }) } else { serde_json::Value::Null },
            "rt_ms": if respond { serde_json::json!(400.0 + trial as f64) } else { serde_json::Value::Null },
            "onset_unix_ms": now_unix_ms(),
            "frames_shown": frames,
            "frames_dropped": 0,
            "playback_ms": 10.0,
        })
        .to_string();
        let (r, ms) = send(s, "POST", "/api/trial", &[], Some(body.as_bytes()))?;
        match r.status {
            200 => {
                s.latencies
                    .lock()
                    .unwrap_or_else(|p| p.into_inner())
                    .push(ms);
                s.acked.fetch_add(1, Ordering::Relaxed);
                acked = acked.max(trial);
                i += 1;
            }
            403 => {
                // A restarted server does not know the secret: start again.
                s.retries.fetch_add(1, Ordering::Relaxed);
                match start(s, subject)? {
                    Some(v) => st = v,
                    // The last trial was written but its answer was lost.
                    None if trial == total => break,
                    None => {
                        return Err(format!(
                            "{subject}: completed after {acked} acknowledged trials"
                        ))
                    }
                }
                let next = st["next"].as_u64().unwrap_or(0) as usize;
                if next < acked {
                    s.lost_acks.fetch_add(acked - next, Ordering::Relaxed);
                }
                i = next;
            }
            code => {
                return Err(format!(
                    "{subject} trial {trial}: {code} {}",
                    String::from_utf8_lossy(&r.body)
                ))
            }
        }
    }
    Ok(())
}

fn now_unix_ms() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_millis() as u64)
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    let k = ((p / 100.0) * (sorted.len() - 1) as f64).round() as usize;
    sorted[k.min(sorted.len() - 1)]
}

/// Runs the load (module docs) and checks the files.
pub fn run(opts: &LoadOptions) -> Result<LoadReport> {
    let exp = crate::experiment::Experiment::load(&opts.experiment)?;
    let total = exp.total_trials() as usize;
    let frames = exp.stimulus_frames();
    let t0 = Instant::now();
    let mut server = Some(ServerProcess::spawn(
        &opts.exe,
        &opts.experiment,
        &opts.stimuli,
        &opts.results,
        "127.0.0.1:0",
    )?);
    let port_addr = server.as_ref().map(|s| s.addr).expect("spawned");
    let shared = Arc::new(Shared::default());
    *shared.addr.lock().unwrap_or_else(|p| p.into_inner()) = Some(port_addr);
    let done = Arc::new(AtomicUsize::new(0));
    let mut handles = Vec::new();
    for p in 0..opts.participants {
        let (s, d) = (shared.clone(), done.clone());
        let subject = format!("{}{p:03}", opts.prefix);
        let think = Duration::from_millis(opts.think_ms);
        let fetch = opts.fetch_stimuli;
        handles.push(std::thread::spawn(move || {
            if let Err(e) = participant(&s, &subject, frames, think, fetch) {
                s.errors.lock().unwrap_or_else(|p| p.into_inner()).push(e);
            }
            d.fetch_add(1, Ordering::Relaxed);
        }));
    }
    let mut restarts = 0;
    if let Some(f) = opts.kill_at {
        let target = ((opts.participants * total) as f64 * f).ceil() as usize;
        while shared.acked.load(Ordering::Relaxed) < target
            && done.load(Ordering::Relaxed) < opts.participants
        {
            std::thread::sleep(Duration::from_millis(5));
        }
        if done.load(Ordering::Relaxed) < opts.participants {
            if let Some(s) = server.take() {
                s.kill();
            }
            let bind = port_addr.to_string();
            let mut again = None;
            for _ in 0..50 {
                match ServerProcess::spawn(
                    &opts.exe,
                    &opts.experiment,
                    &opts.stimuli,
                    &opts.results,
                    &bind,
                ) {
                    Ok(s) => {
                        again = Some(s);
                        break;
                    }
                    Err(_) => std::thread::sleep(Duration::from_millis(100)),
                }
            }
            server =
                Some(again.ok_or_else(|| {
                    Error::invalid(format!("cannot restart the server on {bind}"))
                })?);
            restarts += 1;
        }
    }
    for h in handles {
        let _ = h.join();
    }
    drop(server);
    let seconds = t0.elapsed().as_secs_f64();
    let errors = shared
        .errors
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .clone();
    if let Some(e) = errors.first() {
        return Err(Error::invalid(format!(
            "{} of {} participants failed; first: {e}",
            errors.len(),
            opts.participants
        )));
    }
    // Read every participant's files back.
    let dir = exp.results_dir(&opts.results);
    let (mut written, mut lost, mut dup, mut completed) = (0, 0, 0, 0);
    for p in 0..opts.participants {
        let subject = format!("{}{p:03}", opts.prefix);
        let csvs: Vec<PathBuf> = std::fs::read_dir(&dir)
            .map_err(|e| Error::io(&dir, e))?
            .flatten()
            .map(|e| e.path())
            .filter(|x| {
                let n = x.file_name().and_then(|n| n.to_str()).unwrap_or("");
                n.starts_with(&format!("{subject}_")) && n.ends_with(".csv")
            })
            .collect();
        if csvs.len() != 1 {
            return Err(Error::invalid(format!(
                "participant {subject} has {} session files, expected 1",
                csvs.len()
            )));
        }
        let rows = read_session_csv(&csvs[0])?;
        written += rows.len();
        let mut seen = vec![0usize; total + 1];
        for r in &rows {
            if let Some(c) = seen.get_mut(r.trial as usize) {
                *c += 1;
            }
        }
        lost += seen[1..].iter().filter(|&&c| c == 0).count();
        dup += seen[1..]
            .iter()
            .map(|&c| c.saturating_sub(1))
            .sum::<usize>();
        let meta = crate::results::SessionMeta::read(&csvs[0].with_extension("json"))?;
        completed += usize::from(meta.completed);
    }
    let mut lat = shared
        .latencies
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .clone();
    lat.sort_by(f64::total_cmp);
    let mut ready = shared
        .ready
        .lock()
        .unwrap_or_else(|p| p.into_inner())
        .clone();
    ready.sort_by(f64::total_cmp);
    let pair = *shared.pair_bytes.lock().unwrap_or_else(|p| p.into_inner());
    Ok(LoadReport {
        participants: opts.participants,
        completed,
        trials_per_session: total,
        rows_expected: opts.participants * total,
        rows_written: written,
        rows_lost: lost + shared.lost_acks.load(Ordering::Relaxed),
        rows_duplicated: dup,
        restarts,
        saves: lat.len(),
        retries: shared.retries.load(Ordering::Relaxed),
        save_p50_ms: percentile(&lat, 50.0),
        save_p99_ms: percentile(&lat, 99.0),
        save_max_ms: lat.last().copied().unwrap_or(f64::NAN),
        stimulus_pair_bytes: pair,
        first_trial_ready_p50_ms: (!ready.is_empty()).then(|| percentile(&ready, 50.0)),
        seconds,
    })
}
