//! `jphmm bench …`: the speed benchmarks whose numbers are in docs/measurements.md.
//! Each stage's benchmark lives beside its commands; this module dispatches.

use clap::Subcommand;

/// Benchmarks (run with a release build: `cargo run --release -- bench …`).
#[derive(Debug, clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    what: What,
}

#[derive(Debug, Subcommand)]
enum What {
    /// Actor rendering and full-length parameterisation speed.
    Actor(super::actor::BenchArgs),
    /// AAM build and render speed, reconstruction PSNR.
    Aam(super::aam::BenchArgs),
    /// AAM fitting accuracy and speed on the actor (bootstrapped tracking).
    Fit(super::aam::FitBenchArgs),
    /// Gaussian HMM EM iteration speed on the paper's workloads.
    Hmm(super::hmm::BenchArgs),
    /// Model training and generation speed.
    Models(super::models::BenchArgs),
    /// Stimulus pool generation speed.
    Pools(super::stimuli::BenchArgs),
    /// Online sessions: concurrent participants, trial-save latency, a server kill and restart.
    Serve(super::serve::BenchArgs),
}

/// Runs one benchmark.
pub fn run(args: BenchArgs) -> anyhow::Result<()> {
    match args.what {
        What::Actor(a) => super::actor::bench(a),
        What::Aam(a) => super::aam::bench(a),
        What::Fit(a) => super::aam::fit_bench(a),
        What::Hmm(a) => super::hmm::bench(a),
        What::Models(a) => super::models::bench(a),
        What::Pools(a) => super::stimuli::bench(a),
        What::Serve(a) => super::serve::bench(a),
    }
}
