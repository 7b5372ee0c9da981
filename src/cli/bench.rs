//! `jphmm bench …`: the speed benchmarks whose numbers are in docs/measurements.md.
//! The measurements live in [`jphmm::bench`] (and, for fitting and online
//! sessions, [`jphmm::aam::fit::bench`] and [`jphmm::serve::bench`]); this
//! module parses, calls and prints.

use clap::Subcommand;
use jphmm::bench;
use jphmm::experiment::Experiment;
use std::path::PathBuf;

/// Benchmarks (run with a release build: `cargo run --release -- bench …`).
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, Subcommand)]
enum What {
    /// Actor rendering and full-length parameterisation speed.
    Actor(ActorArgs),
    /// AAM build and render speed, reconstruction PSNR.
    Aam(AamArgs),
    /// AAM fitting accuracy and speed on the actor (bootstrapped tracking).
    Fit(FitArgs),
    /// Gaussian HMM EM iteration speed on the paper's workloads.
    Hmm(HmmArgs),
    /// Model training and generation speed.
    Models(ModelsArgs),
    /// Stimulus pool generation speed.
    Pools(PoolsArgs),
    /// Online sessions: concurrent participants, trial-save latency, a server kill and restart.
    Serve(ServeArgs),
}

/// Runs one benchmark.
pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    match args.what {
        What::Actor(a) => actor(a),
        What::Aam(a) => aam(a),
        What::Fit(a) => fit(a),
        What::Hmm(a) => hmm(a),
        What::Models(a) => models(a),
        What::Pools(a) => pools(a),
        What::Serve(a) => serve(a),
    }
}

/// Benchmark the actor: single-threaded and parallel rendering, landmarks, timeline.
#[derive(Debug, clap::Args)]
pub struct ActorArgs {
    /// What to measure.
    #[command(flatten)]
    pub options: bench::actor::ActorBenchOptions,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    pub json: bool,
}

/// Runs `jphmm bench actor`.
pub fn actor(args: ActorArgs) -> anyhow::Result<()> {
    let o = args.options;
    let pb = super::progress(o.runs as u64, "bench actor");
    let r = bench::actor::run(&o, &|n| pb.inc(n))?;
    pb.finish_and_clear();
    if args.json {
        super::print_json(&serde_json::to_value(&r)?);
    } else {
        println!(
            "actor benchmark ({}x{}, {} frames/run, median of {} runs, {} threads)",
            r.size, r.size, r.frames_per_run, r.runs, r.threads
        );
        println!(
            "  rendering, parallel:      {:.0} frames/s (target >= 500)",
            r.render_fps_parallel
        );
        println!(
            "  rendering, one thread:    {:.3} ms/frame",
            r.render_ms_single_thread
        );
        println!(
            "  landmarks, one thread:    {:.0} frames/s",
            r.landmarks_fps_single_thread
        );
        println!(
            "  timeline for 3600 s:      {:.2} s",
            r.timeline_3600s_seconds
        );
    }
    Ok(())
}

/// `jphmm bench aam`: build time, render and projection speed, PSNR.
#[derive(Debug, clap::Args)]
pub struct AamArgs {
    /// What to measure.
    #[command(flatten)]
    options: bench::aam::AamBenchOptions,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `jphmm bench aam`.
pub fn aam(a: AamArgs) -> anyhow::Result<()> {
    let o = a.options;
    // A bar for the full-length parameterisation (25 fps), drawn from its first report.
    let frames = o.full.map_or(0, |s| (s * 25.0).round() as u64);
    let pb = std::sync::OnceLock::new();
    let r = bench::aam::run(&o, &|line| eprintln!("{line}"), &|k| {
        pb.get_or_init(|| super::progress(frames, "parameterise"))
            .inc(k)
    });
    if let Some(pb) = pb.get() {
        pb.finish_and_clear();
    }
    let summary = serde_json::to_value(r?)?;
    if a.json {
        super::print_json(&summary);
    } else {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    }
    Ok(())
}

/// `jphmm bench hmm`: EM seconds per iteration on the paper's workloads, on
/// data sampled from a random ground-truth HMM.
#[derive(Debug, clap::Args)]
pub struct HmmArgs {
    /// Workloads: a (80 states, 60 dims, 10 sequences), b (300 states, 54 dims,
    /// 1 sequence), c (200 states, 30 dims, 10 sequences), or all.
    #[arg(long, default_value = "all")]
    workload: String,
    /// Observations per workload (the paper's ~88,000 by default).
    #[arg(long, default_value_t = 88_000)]
    n: usize,
    /// EM iterations per run; seconds per iteration is the median time between successive E-steps.
    #[arg(long, default_value_t = 3)]
    iters: usize,
    /// Seed of the ground truth, the data and the initialisation.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `jphmm bench hmm`.
pub fn hmm(args: HmmArgs) -> anyhow::Result<()> {
    let chosen = bench::hmm::workloads(&args.workload)?;
    let mut rows = Vec::new();
    for w in chosen {
        let pb = super::progress(args.iters as u64, &format!("workload {}", w.name));
        let r = bench::hmm::run_workload(w, args.n, args.iters, args.seed, &mut |it| {
            pb.set_position(it as u64)
        });
        pb.finish_and_clear();
        let r = r?;
        if !args.json {
            println!(
                "workload {}: K={} D={} N={} ({} seqs): {:.3} s/iteration (median of {}), {:.1} GFLOP/s of the {:.2e}-flop lower bound, init {:.2} s, held-out LL/obs {:.4} (truth {:.4})",
                r.workload, r.states, r.dims, r.observations, r.sequences, r.seconds_per_iteration,
                r.timed_iterations, r.gflops, r.lower_bound_flops_per_iteration, r.init_seconds,
                r.heldout_ll_per_obs, r.truth_heldout_ll_per_obs
            );
        }
        rows.push(serde_json::to_value(&r)?);
    }
    if args.json {
        super::print_json(&serde_json::json!({
            "benchmark": "hmm", "threads": rayon::current_num_threads(), "workloads": rows
        }));
    }
    Ok(())
}

/// `jphmm bench models`: training time of the four HMM models and
/// generation time of 10 s of behaviour (medians).
#[derive(Debug, clap::Args)]
pub struct ModelsArgs {
    /// What to measure.
    #[command(flatten)]
    pub options: bench::models::ModelsBenchOptions,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// Runs `jphmm bench models`.
pub fn models(args: ModelsArgs) -> anyhow::Result<()> {
    let o = args.options;
    let work = o.train_options().work();
    // A bar for the training, drawn from its first report.
    let pb = std::sync::OnceLock::new();
    let r = bench::models::run(&o, &|n| {
        pb.get_or_init(|| super::progress(work, "models")).inc(n)
    });
    if let Some(pb) = pb.get() {
        pb.finish_and_clear();
    }
    let v = r?.to_json();
    if args.json {
        super::print_json(&v);
    } else {
        println!("{}", serde_json::to_string_pretty(&v)?);
    }
    Ok(())
}

/// `jphmm bench pools`: pool generation time once the models exist (runs of the
/// whole pool build into a temporary stimuli root).
#[derive(Debug, clap::Args)]
pub struct PoolsArgs {
    /// Experiment file.
    #[arg(long, default_value = "experiments/bmvc2003.toml")]
    pub experiment: PathBuf,
    /// Repetitions (the median is reported).
    #[arg(long, default_value_t = 3)]
    pub runs: usize,
    /// Where pools, results and work directories live.
    #[command(flatten)]
    pub roots: super::stimuli::Roots,
}

/// Runs `jphmm bench pools`.
pub fn pools(args: PoolsArgs) -> anyhow::Result<()> {
    let exp = Experiment::load(&args.experiment)?;
    let work = jphmm::stimuli::pools::pool_work(&exp) * args.runs.max(1) as u64;
    let pb = super::progress(work, "pools");
    let r = bench::pools::run(&exp, &args.roots.work, args.runs, &|k| pb.inc(k));
    pb.finish_and_clear();
    let r = r?;
    println!(
        "pools {}: {} stimuli of {} s; runs {:?} s; median {:.2} s (target ≤ 30 s for bmvc2003)",
        r.experiment,
        r.stimuli,
        r.stimulus_seconds,
        r.runs_s
            .iter()
            .map(|s| (s * 100.0).round() / 100.0)
            .collect::<Vec<_>>(),
        r.median_s
    );
    Ok(())
}

/// `jphmm bench fit`: AAM fitting on the default actor.
#[derive(Debug, clap::Args)]
pub struct FitArgs {
    /// What to measure.
    #[command(flatten)]
    options: jphmm::aam::fit::BenchOptions,
    /// Print a JSON summary on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `jphmm bench fit`.
pub fn fit(a: FitArgs) -> anyhow::Result<()> {
    let rep = jphmm::aam::fit::bench(&a.options)?;
    let mut v = serde_json::to_value(&rep)?;
    v["threads"] = rayon::current_num_threads().into();
    v["targets"] = serde_json::json!({"point_error_median": 0.02, "point_error_p99": 0.05,
        "point_error_max": 0.10, "fit_fps": 100.0});
    if a.json {
        super::print_json(&v);
    } else {
        println!("{}", serde_json::to_string_pretty(&v)?);
    }
    Ok(())
}

/// Arguments of `jphmm bench serve`.
#[derive(Debug, clap::Args)]
pub struct ServeArgs {
    /// The load.
    #[command(flatten)]
    pub options: jphmm::serve::bench::LoadOptions,
    /// Do not kill and restart the server midway.
    #[arg(long)]
    pub no_kill: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

/// Runs `jphmm bench serve`: results go to a temporary directory.
pub fn serve(args: ServeArgs) -> anyhow::Result<()> {
    let tmp = tempfile::tempdir()?;
    let opts = jphmm::serve::bench::LoadOptions {
        exe: std::env::current_exe()?,
        results: tmp.path().join("results"),
        kill_at: (!args.no_kill).then_some(0.5),
        prefix: "bench".into(),
        fetch_stimuli: true,
        ..args.options
    };
    let r = jphmm::serve::bench::run(&opts)?;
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
