//! The `jphmm` binary: parses arguments and dispatches to [`cli`].

use clap::{Parser, Subcommand};

mod cli;

/// jphmm — generative models of talking-head behaviour (the BMVC 2003 Joint Pathlet HMM)
/// and a forced-choice psychophysics harness.
#[derive(Parser)]
#[command(name = "jphmm", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Synthesise the default talking-head actor (the embedded default video).
    Actor(cli::actor::ActorArgs),
    /// Active Appearance Model: build, project frames to parameters, render parameters to frames.
    Aam(cli::aam::AamArgs),
    /// Behaviour tracks: export to CSV, join clips as segments.
    Track(cli::aam::TrackArgs),
    /// Gaussian HMM engine: fit, score, decode, sample.
    Hmm(cli::hmm::HmmArgs),
    /// Train the JPHMM and the baseline models on a behaviour track.
    Train(cli::models::TrainArgs),
    /// Generate a new behaviour track from a trained model.
    Generate(cli::models::GenerateArgs),
    /// Draw the paper's figures 1(a), 3(a) and 3(b).
    Figures(cli::models::FiguresArgs),
    /// Held-out footage through each step of the pathlet chain: jump ratio and speed quantiles per step.
    Chain(cli::models::ChainArgs),
    /// Generate the stimulus pools of an experiment.
    Pools(cli::stimuli::PoolsArgs),
    /// Export a stimulus as GIF, PNG frames or MP4.
    Export(cli::stimuli::ExportArgs),
    /// From nothing to a ready experiment on the embedded default data.
    Demo(cli::demo::DemoArgs),
    /// Run a subject through a timed forced-choice session (opens a window).
    Session(cli::session::SessionArgs),
    /// Mark up (correct) some frames' landmarks in a window; saves 1-based iBUG .pts.
    Annotate(cli::annotate::AnnotateArgs),
    /// Run the experiment online: serve it to participants' browsers.
    Serve(cli::serve::ServeArgs),
    /// Run simulated observers through the whole experiment.
    Pilot(cli::pilot::PilotArgs),
    /// Objective realism measures per model type.
    Realism(cli::pilot::RealismArgs),
    /// Long-run temporal structure of each model's behaviour (autocorrelation, episodes, state occupancy).
    Structure(cli::pilot::StructureArgs),
    /// Analyse session results: the paper's Table 1.
    Analyse(cli::analyse::AnalyseArgs),
    /// Power of the paper's χ² and of the mixed model, by simulating studies.
    Power(cli::power::PowerArgs),
    /// Speed benchmarks.
    Bench(cli::bench::BenchArgs),
}

fn main() {
    let cli = Cli::parse();
    let r = match cli.command {
        Command::Actor(a) => cli::actor::run(a),
        Command::Aam(a) => cli::aam::run(a),
        Command::Track(a) => cli::aam::run_track(a),
        Command::Hmm(a) => cli::hmm::run(a),
        Command::Train(a) => cli::models::train(a),
        Command::Generate(a) => cli::models::generate(a),
        Command::Figures(a) => cli::models::figures(a),
        Command::Chain(a) => cli::models::chain(a),
        Command::Pools(a) => cli::stimuli::pools(a),
        Command::Export(a) => cli::stimuli::export(a),
        Command::Demo(a) => cli::demo::run(a),
        Command::Session(a) => cli::session::run(a),
        Command::Annotate(a) => cli::annotate::run(a),
        Command::Serve(a) => cli::serve::run(a),
        Command::Pilot(a) => cli::pilot::pilot(a),
        Command::Realism(a) => cli::pilot::realism(a),
        Command::Structure(a) => cli::pilot::structure(a),
        Command::Analyse(a) => cli::analyse::run(a),
        Command::Power(a) => cli::power::run(a),
        Command::Bench(a) => cli::bench::run(a),
    };
    if let Err(e) = r {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
