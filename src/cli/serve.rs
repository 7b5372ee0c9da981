//! `jphmm serve`: run the experiment online, in participants' browsers
//! (see `docs/online.md`); and `jphmm bench serve`.

use crate::aam::Aam;
use crate::experiment::Experiment;
use crate::serve::bench::LoadOptions;
use crate::serve::state::{random_hex, App};
use crate::session::logic::Setup;
use crate::session::player::FrameRenderer;
use anyhow::Context;
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::Arc;

/// Arguments of `jphmm serve`.
#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// The experiment file, e.g. `experiments/bmvc2003.toml`.
    #[arg(long)]
    pub experiment: PathBuf,
    /// Address to listen on (loopback by default; put a TLS proxy in front for the internet).
    #[arg(long, default_value = "127.0.0.1:8080")]
    pub bind: SocketAddr,
    /// Results root; files go to `<DIR>/<experiment>/`.
    #[arg(long, default_value = "results")]
    pub results: PathBuf,
    /// Stimuli root; the pool is `<DIR>/<experiment>/`.
    #[arg(long, default_value = "stimuli")]
    pub stimuli: PathBuf,
    /// The URL participants reach the server at (e.g. `https://study.example.org`), for the printed links.
    #[arg(long)]
    pub public_url: Option<String>,
    /// Memory for encoded stimuli, MiB.
    #[arg(long, default_value_t = 512)]
    pub cache_mib: usize,
}

/// Checks the experiment, pool, AAM and results directory exactly as
/// `jphmm session` does, then serves until Ctrl-C.
pub fn run(args: ServeArgs) -> anyhow::Result<()> {
    let experiment = Experiment::load(&args.experiment)?;
    // The same checks as a desktop session's (the subject id is the page's, checked per request).
    let setup = Setup::new(experiment, &args.stimuli, &args.results, "online", false)?;
    let aam_path = setup.pool.manifest.aam_path(&setup.pool.dir);
    let aam = Aam::load(&aam_path)
        .with_context(|| format!("loading the pool's AAM {}", aam_path.display()))?;
    if aam.id() != setup.pool.manifest.aam_id {
        anyhow::bail!(
            "{}: this AAM is not the one the pool was made with (manifest aam_id {}); rebuild the pool",
            aam_path.display(),
            setup.pool.manifest.aam_id
        );
    }
    if let Some(u) = &args.public_url {
        if !(u.starts_with("http://") || u.starts_with("https://")) {
            anyhow::bail!("--public-url {u:?} must start with http:// or https://");
        }
    }
    let renderer: Arc<dyn FrameRenderer> = Arc::new(aam);
    let token = random_hex(24);
    let app = App::new(
        setup.experiment,
        setup.pool,
        setup.results_root,
        renderer,
        token,
        args.cache_mib.saturating_mul(1024 * 1024),
    );
    let results = app.results_dir();
    crate::serve::run(app, args.bind, args.public_url.as_deref(), |l| {
        println!("listening on http://{}", l.addr);
        println!("results: {}", results.display());
        println!("participant link: {}", l.participant);
        println!("Prolific study link: {}", l.prolific);
        println!("experimenter page (keep private): {}", l.experimenter);
        use std::io::Write;
        let _ = std::io::stdout().flush();
    })?;
    println!("server stopped");
    Ok(())
}

/// Arguments of `jphmm bench serve`.
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    /// Experiment file (its pool must be built).
    #[arg(long, default_value = "experiments/quick.toml")]
    pub experiment: PathBuf,
    /// Stimuli root.
    #[arg(long, default_value = "stimuli")]
    pub stimuli: PathBuf,
    /// Simulated participants.
    #[arg(long, default_value_t = 200)]
    pub participants: usize,
    /// Pause between a participant's trials, ms.
    #[arg(long, default_value_t = 100)]
    pub think_ms: u64,
    /// Do not kill and restart the server midway.
    #[arg(long)]
    pub no_kill: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `jphmm bench serve`: results go to a temporary directory.
pub fn bench(args: BenchArgs) -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let opts = LoadOptions {
        exe: std::env::current_exe()?,
        experiment: args.experiment.clone(),
        stimuli: args.stimuli.clone(),
        results: tmp.path().join("results"),
        participants: args.participants,
        think_ms: args.think_ms,
        kill_at: (!args.no_kill).then_some(0.5),
        prefix: "bench".into(),
        fetch_stimuli: true,
    };
    let r = crate::serve::bench::run(&opts)?;
    if args.json {
        super::print_json(&serde_json::to_value(&r)?);
    } else {
        println!(
            "{} participants × {} trials: {} rows written of {}, {} lost, {} duplicated, {} completed; server killed and restarted {}×",
            r.participants, r.trials_per_session, r.rows_written, r.rows_expected, r.rows_lost, r.rows_duplicated, r.completed, r.restarts
        );
        println!(
            "trial save latency: p50 {:.1} ms, p99 {:.1} ms, max {:.1} ms ({} saves, {} retries)",
            r.save_p50_ms, r.save_p99_ms, r.save_max_ms, r.saves, r.retries
        );
        if let (Some(b), Some(t)) = (r.stimulus_pair_bytes, r.first_trial_ready_p50_ms) {
            println!("one trial's stimulus pair: {b} bytes; first trial's stimuli fetched {t:.0} ms after start (median)");
        }
        println!("{:.1} s", r.seconds);
    }
    if r.rows_lost > 0 || r.rows_duplicated > 0 || r.completed != r.participants {
        anyhow::bail!("rows were lost or duplicated, or sessions did not complete");
    }
    Ok(())
}
