//! `jphmm hmm fit|score|decode|sample`: the Gaussian HMM tool.
//!
//! File formats are described in [`jphmm::hmm::io`] and `docs/hmm.md`.

use anyhow::Context;
use clap::Subcommand;
use jphmm::hmm::{FitOptions, GaussianHmm, SeqSet};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Gaussian HMM engine: fit, score, decode, sample.
#[derive(Debug, clap::Args)]
pub struct HmmArgs {
    #[command(subcommand)]
    cmd: Cmd,
}

#[derive(Debug, Subcommand)]
enum Cmd {
    /// Fit a full-covariance Gaussian HMM by Baum–Welch (k-means++ initialisation).
    Fit(FitArgs),
    /// Forward log-likelihood of data under a model.
    Score(ScoreArgs),
    /// Most probable state sequence (Viterbi), one 0-based state per line.
    Decode(DecodeArgs),
    /// Sample one sequence of observations from a model.
    Sample(SampleArgs),
}

/// Data arguments shared by the subcommands.
#[derive(Debug, clap::Args)]
struct DataArgs {
    /// Observations: CSV, one row per observation, no header.
    #[arg(long)]
    data: PathBuf,
    /// Sequence lengths: one positive integer per line, summing to the row count
    /// (default: the whole file is one sequence).
    #[arg(long)]
    lengths: Option<PathBuf>,
}

#[derive(Debug, clap::Args)]
struct FitArgs {
    #[command(flatten)]
    data: DataArgs,
    /// The fit.
    #[command(flatten)]
    options: FitOptions,
    /// Output model JSON.
    #[arg(long)]
    out: PathBuf,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct ScoreArgs {
    /// Model JSON (hmmlearn key names).
    #[arg(long)]
    model: PathBuf,
    #[command(flatten)]
    data: DataArgs,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct DecodeArgs {
    /// Model JSON (hmmlearn key names).
    #[arg(long)]
    model: PathBuf,
    #[command(flatten)]
    data: DataArgs,
    /// Output: one 0-based state index per line.
    #[arg(long)]
    out: PathBuf,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
struct SampleArgs {
    /// Model JSON (hmmlearn key names).
    #[arg(long)]
    model: PathBuf,
    /// Number of observations.
    #[arg(long)]
    n: usize,
    /// Random seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Output CSV, one observation per row.
    #[arg(long)]
    out: PathBuf,
    /// Also write the hidden states, one 0-based index per line.
    #[arg(long)]
    states_out: Option<PathBuf>,
    /// Print one JSON object on stdout.
    #[arg(long)]
    json: bool,
}

/// Runs `jphmm hmm …`.
pub fn run(args: HmmArgs) -> anyhow::Result<()> {
    match args.cmd {
        Cmd::Fit(a) => fit(a),
        Cmd::Score(a) => score(a),
        Cmd::Decode(a) => decode(a),
        Cmd::Sample(a) => sample(a),
    }
}

fn load_data(a: &DataArgs) -> jphmm::Result<SeqSet> {
    jphmm::hmm::read_sequences(&a.data, a.lengths.as_deref())
}

fn check_dim(
    model: &GaussianHmm,
    model_path: &Path,
    d: &SeqSet,
    data_path: &Path,
) -> jphmm::Result<()> {
    if model.dim() != d.dim {
        return Err(jphmm::Error::parse(
            data_path,
            format!(
                "rows have {} numbers but the model {} has {} dimensions",
                d.dim,
                model_path.display(),
                model.dim()
            ),
        ));
    }
    Ok(())
}

fn fit(a: FitArgs) -> anyhow::Result<()> {
    let d = load_data(&a.data)?;
    let opts = a.options;
    opts.check()?;
    let pb = super::progress(opts.n_iter as u64, "EM");
    // (wall, CPU) clock at every E-step: their differences are full iterations.
    let mut stamps: Vec<(Instant, Option<f64>)> = Vec::new();
    let mut cb = |it: usize, ll: f64| {
        stamps.push((Instant::now(), process_cpu_seconds()));
        pb.set_position(it as u64 + 1);
        pb.set_message(format!("LL {ll:.6e}"));
    };
    let (model, rep) = GaussianHmm::fit(&d.view(), &opts, &mut cb)?;
    pb.finish_and_clear();
    model.save_json(&a.out)?;
    let ll = rep.log_likelihoods.last().copied().unwrap_or(f64::NAN);
    let em_seconds = rep.seconds - rep.init_seconds;
    let spi = if rep.iterations > 0 {
        em_seconds / rep.iterations as f64
    } else {
        0.0
    };
    let cpu_spi = match (stamps.first(), stamps.last()) {
        (Some((_, Some(c0))), Some((_, Some(c1)))) if stamps.len() >= 2 => {
            Some((c1 - c0) / (stamps.len() - 1) as f64)
        }
        _ => None,
    };
    if a.json {
        super::print_json(&json!({
            "log_likelihood": ll,
            "iterations": rep.iterations,
            "seconds": rep.seconds,
            "seconds_per_iteration": spi,
            "init_seconds": rep.init_seconds,
            "init_inertia": rep.init_inertia,
            "n_init": opts.n_init,
            "cpu_seconds_per_iteration": cpu_spi,
            "converged": rep.converged,
            "log_likelihoods": rep.log_likelihoods,
            "observations": d.view().n_obs(),
            "sequences": d.lengths.len(),
            "n_states": model.n_states(),
            "n_features": model.dim(),
            "model": a.out,
        }));
    } else {
        println!(
            "fitted {} states on {} observations × {} dims in {} iterations ({}; log-likelihood {ll:.6}, {spi:.3} s/iteration); wrote {}",
            model.n_states(),
            d.view().n_obs(),
            d.dim,
            rep.iterations,
            if rep.converged { "converged" } else { "not converged" },
            a.out.display()
        );
    }
    Ok(())
}

/// CPU seconds (user + system) used so far by this process, from
/// `/proc/self/stat` (Linux; `None` elsewhere). Assumes 100 clock ticks per second.
fn process_cpu_seconds() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let utime: f64 = f.get(11)?.parse().ok()?;
    let stime: f64 = f.get(12)?.parse().ok()?;
    Some((utime + stime) / 100.0)
}

fn score(a: ScoreArgs) -> anyhow::Result<()> {
    let model = GaussianHmm::load_json(&a.model)?;
    let d = load_data(&a.data)?;
    check_dim(&model, &a.model, &d, &a.data.data)?;
    let ll = model
        .score(&d.view())
        .with_context(|| format!("scoring {}", a.data.data.display()))?;
    if !ll.is_finite() {
        anyhow::bail!(
            "{}: the data have zero probability under the model {}",
            a.data.data.display(),
            a.model.display()
        );
    }
    let n = d.view().n_obs();
    if a.json {
        super::print_json(
            &json!({ "log_likelihood": ll, "per_observation": ll / n as f64, "observations": n }),
        );
    } else {
        println!(
            "log-likelihood {ll:.10} ({:.10} per observation, {n} observations)",
            ll / n as f64
        );
    }
    Ok(())
}

fn decode(a: DecodeArgs) -> anyhow::Result<()> {
    let model = GaussianHmm::load_json(&a.model)?;
    let d = load_data(&a.data)?;
    check_dim(&model, &a.model, &d, &a.data.data)?;
    let (lp, path) = model.decode(&d.view())?;
    let mut text = String::with_capacity(path.len() * 4);
    for s in &path {
        text.push_str(&s.to_string());
        text.push('\n');
    }
    jphmm::io::write_bytes_atomic(&a.out, text.as_bytes())?;
    if a.json {
        super::print_json(
            &json!({ "log_probability": lp, "observations": path.len(), "out": a.out }),
        );
    } else {
        println!(
            "Viterbi path of {} observations (log-probability {lp:.6}); wrote {}",
            path.len(),
            a.out.display()
        );
    }
    Ok(())
}

fn sample(a: SampleArgs) -> anyhow::Result<()> {
    let model = GaussianHmm::load_json(&a.model)?;
    if a.n == 0 {
        anyhow::bail!("--n must be at least 1");
    }
    let mut rng = ChaCha8Rng::seed_from_u64(a.seed);
    let (x, q) = model.sample(a.n, &mut rng);
    jphmm::io::write_numeric_csv(&a.out, model.dim(), &x)?;
    if let Some(p) = &a.states_out {
        let text: String = q.iter().map(|s| format!("{s}\n")).collect();
        jphmm::io::write_bytes_atomic(p, text.as_bytes())?;
    }
    if a.json {
        super::print_json(&json!({ "observations": a.n, "n_features": model.dim(), "out": a.out }));
    } else {
        println!(
            "sampled {} observations × {} dims; wrote {}",
            a.n,
            model.dim(),
            a.out.display()
        );
    }
    Ok(())
}
