//! Online sessions: the same experiment in participants' browsers, served by
//! jphmm itself (`jphmm serve`, docs/online.md).
//!
//! The online mode runs exactly the desktop experiment: the same experiment
//! file and checks ([`crate::session::logic::Setup`]), the same pool
//! ([`crate::session::Pool`]), the same [`crate::session::schedule::Schedule`]
//! drawn from the same recorded seed, the same rows written by the same
//! [`crate::results::ResultsWriter`] (appended and fsynced before the answer),
//! and the same sidecar with `mode = "online"` and the browser's
//! [`crate::results::OnlineInfo`]. `jphmm analyse` reads the files unchanged.
//!
//! * [`state`] — sessions, secrets, idempotent trial recording, progress and
//!   the results zip, free of HTTP;
//! * [`blind`] — the per-session, per-trial, per-side stimulus ids the page
//!   sees;
//! * [`stimulus`] — the AAM-rendered frames of a stimulus, JPEG-encoded and
//!   cached;
//! * [`routes`] — the axum router; the page itself (plain HTML, CSS and JS
//!   in `assets/`) is compiled into the binary;
//! * [`client`] — a minimal blocking HTTP/1.1 client for loopback tests and
//!   benchmarks;
//! * [`bench`] — simulated participants against a real server process,
//!   killed with SIGKILL and restarted mid-run (`jphmm bench serve`).

pub mod bench;
pub mod blind;
pub mod client;
pub mod routes;
pub mod state;
pub mod stimulus;

use crate::error::{Error, Result};
use crate::progress::Progress;
use state::App;
use std::net::SocketAddr;
use std::sync::Arc;

/// Default in-memory budget of encoded stimuli, bytes.
pub const DEFAULT_CACHE_BYTES: usize = 512 * 1024 * 1024;

/// The links a server prints when it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Links {
    /// The address the server listens on.
    pub addr: SocketAddr,
    /// Base URL participants reach (the `--public-url`, or `http://ADDR`).
    pub base: String,
    /// Participant link template for a subject id given by hand.
    pub participant: String,
    /// Participant link for Prolific (its placeholders filled by Prolific).
    pub prolific: String,
    /// The experimenter page, with its token.
    pub experimenter: String,
}

impl Links {
    /// The links of a server at `addr`, reachable as `public_url` (if given).
    pub fn new(addr: SocketAddr, public_url: Option<&str>, token: &str) -> Links {
        let base = public_url
            .map(|u| u.trim_end_matches('/').to_string())
            .unwrap_or_else(|| format!("http://{addr}"));
        Links {
            addr,
            participant: format!("{base}/?subject=SUBJECT_ID"),
            prolific: format!(
                "{base}/?PROLIFIC_PID={{{{%PROLIFIC_PID%}}}}&STUDY_ID={{{{%STUDY_ID%}}}}&SESSION_ID={{{{%SESSION_ID%}}}}"
            ),
            experimenter: format!("{base}/experimenter?token={token}"),
            base,
        }
    }
}

/// Serves `app` on `bind` until Ctrl-C (or SIGTERM); `warmed` is called with
/// 1 after each stimulus is in the cache, before the socket is bound, and
/// `ready` with the links once it is. First finishes or removes what a kill
/// left of session starts ([`App::recover`]).
pub fn run(
    mut app: App,
    bind: SocketAddr,
    public_url: Option<&str>,
    warmed: Progress,
    ready: impl FnOnce(&Links),
) -> Result<()> {
    app.public_origin = public_url.map(state::origin_of);
    for note in app.recover()? {
        eprintln!("note: {note}");
    }
    let rt = tokio::runtime::Builder::new_multi_thread()
        .enable_all()
        .build()
        .map_err(|e| Error::invalid(format!("cannot start the server runtime: {e}")))?;
    rt.block_on(async move {
        // Every stimulus is rendered (or read from the pool's disk cache)
        // before the links are printed, so the first participant's first
        // trial never waits for a render.
        let n = app.pool.manifest.stimuli.len();
        let cached = app.stimuli.warm_with(|| warmed(1)).await;
        if cached < n {
            eprintln!("note: {cached} of {n} stimuli fit the cache (--cache-mib); the rest render on demand");
        }
        let listener = tokio::net::TcpListener::bind(bind)
            .await
            .map_err(|e| Error::invalid(format!("cannot listen on {bind}: {e}")))?;
        let addr = listener
            .local_addr()
            .map_err(|e| Error::invalid(format!("cannot listen on {bind}: {e}")))?;
        let links = Links::new(addr, public_url, &app.token);
        ready(&links);
        let app = Arc::new(app);
        let router = routes::router(app);
        axum::serve(listener, router)
            .with_graceful_shutdown(shutdown_signal())
            .await
            .map_err(|e| Error::invalid(format!("server error: {e}")))
    })
}

async fn shutdown_signal() {
    let ctrl_c = async {
        let _ = tokio::signal::ctrl_c().await;
    };
    #[cfg(unix)]
    let term = async {
        match tokio::signal::unix::signal(tokio::signal::unix::SignalKind::terminate()) {
            Ok(mut s) => {
                s.recv().await;
            }
            Err(_) => std::future::pending::<()>().await,
        }
    };
    #[cfg(not(unix))]
    let term = std::future::pending::<()>();
    tokio::select! {
        _ = ctrl_c => {},
        _ = term => {},
    }
}
