//! Table 1 of the paper and its statistics, from session result files.
//!
//! [`analyse_dir`] reads every session CSV under a directory (recursively;
//! schema in [`crate::results`]), validates each row, drops practice trials
//! and timeouts (counting both), and per experiment builds the paper's Table 1
//! — Comparison, Total Comparisons, % JPHMM, χ², Significance, in the row
//! order Original Sequences, Appearance HMM, Pathlet HMM, Smoothed Pathlet
//! HMM — plus the extras reviewers ask for (exact binomial test, Wilson
//! interval, uncorrected χ², Holm correction, position bias, response times,
//! per-subject rows, a homogeneity test across subjects).
//!
//! The paper's conventions (worked out from its published numbers, see
//! [`stats`]): χ² is Pearson's goodness-of-fit statistic against "no
//! preference" (50 %) on 1 df **with Yates' continuity correction**, and
//! "Significance" is **1 − p**.
//!
//! Files from several experiments under one directory are analysed per
//! experiment: one report (one headed table) each. Nothing is ever written
//! into the directory.
//!
//! A session whose sidecar says it was not completed (interrupted, and not
//! resumed to its end) is analysed with the trials it recorded, and counted
//! ([`Analysis::incomplete_sessions`]); [`AnalyseOptions::complete_only`]
//! (`--complete-only`) analyses completed sessions only.
//!
//! With [`AnalyseOptions::mixed`] (`--mixed`) each comparison is also fitted
//! with a logistic mixed model of "chose the JPHMM" with crossed random
//! intercepts for subject and stimuli ([`mixed`], numerics in [`glmm`]);
//! [`power`] simulates studies from that model (`jphmm power`).

pub mod format;
pub mod glmm;
pub mod load;
pub mod mixed;
pub(crate) mod optim;
pub mod plot;
pub mod power;
pub mod report;
pub mod stats;

pub use report::{ComparisonRow, Counts, ExperimentReport, SideBias};

use crate::error::{Error, Result};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The analysis of a results directory.
#[derive(Clone, Debug, PartialEq)]
pub struct Analysis {
    /// The directory analysed.
    pub dir: PathBuf,
    /// Session files found (sorted).
    pub files: Vec<PathBuf>,
    /// Whether practice trials were analysed (`--include-practice`).
    pub include_practice: bool,
    /// One report per experiment, sorted by experiment name.
    pub experiments: Vec<ExperimentReport>,
    /// Files excluded by `--skip-bad`, one message each.
    pub excluded_files: Vec<String>,
    /// Rows excluded by `--skip-bad`, one `file:line: reason` each.
    pub excluded_rows: Vec<String>,
    /// Sidecars that could not be read (not fatal), one message each.
    pub sidecar_problems: Vec<String>,
    /// Simulated (pilot) sessions left out because real sessions were found
    /// beside them: a pilot predicts an experiment, it is not data of it.
    pub excluded_simulated_sessions: usize,
    /// Whether only completed sessions were analysed (`--complete-only`).
    pub complete_only: bool,
    /// Sessions read whose sidecar says they were not completed.
    pub incomplete_sessions: usize,
    /// Sessions read without a readable sidecar (whether they were completed is unknown).
    pub sessions_without_sidecar: usize,
    /// Sessions left out by `--complete-only` (the incomplete ones and those
    /// without a sidecar).
    pub excluded_incomplete_sessions: usize,
}

/// What [`analyse_dir_with`] analyses: also flags of `jphmm analyse` (each
/// field's doc its `--help` line), with one check
/// ([`AnalyseOptions::check`]).
#[derive(Clone, Debug, Default, PartialEq, Eq, clap::Args)]
pub struct AnalyseOptions {
    /// Analyse practice trials too (they are dropped by default).
    #[arg(long)]
    pub include_practice: bool,
    /// Exclude bad files and rows (counted and listed) instead of failing.
    #[arg(long)]
    pub skip_bad: bool,
    /// Analyse only sessions whose sidecar says they were completed (leaving
    /// out interrupted sessions and sessions without a sidecar, counted).
    #[arg(long)]
    pub complete_only: bool,
    /// Whether the mixed-effects model of each comparison is fitted too, and how.
    #[command(flatten)]
    pub mixed: mixed::MixedFlags,
}

impl AnalyseOptions {
    /// The options that fit the mixed model of each comparison too (`--mixed`).
    pub fn with_mixed() -> AnalyseOptions {
        AnalyseOptions {
            mixed: mixed::MixedFlags {
                mixed: true,
                ..Default::default()
            },
            ..Default::default()
        }
    }

    /// The effects plot ([`mixed::MixedFlags::plot_effects`]) is a PNG file
    /// outside the results directory `dir` ([`plot::check_path`]). The
    /// error names the flag.
    pub fn check(&self, dir: &Path) -> std::result::Result<(), crate::error::OptionError> {
        match &self.mixed.plot_effects {
            Some(p) => plot::check_path(Some(dir), p, "plot-effects"),
            None => Ok(()),
        }
    }
}

/// Reads and analyses every session CSV under `dir` (see the module docs).
/// With `skip_bad`, bad files and rows are excluded and listed instead of
/// being errors.
pub fn analyse_dir(dir: &Path, include_practice: bool, skip_bad: bool) -> Result<Analysis> {
    analyse_dir_with(
        dir,
        &AnalyseOptions {
            include_practice,
            skip_bad,
            complete_only: false,
            mixed: Default::default(),
        },
    )
}

/// [`analyse_dir`] with every option, `--complete-only` included.
pub fn analyse_dir_with(dir: &Path, opts: &AnalyseOptions) -> Result<Analysis> {
    let AnalyseOptions {
        include_practice,
        skip_bad,
        complete_only,
        ..
    } = *opts;
    let mixed = opts.mixed.options();
    let mut loaded = load::load_dir(dir, skip_bad)?;
    // A directory holding both real and simulated sessions (e.g. `results/`
    // with `results/<exp>-pilot/` inside) is analysed on the real ones; a
    // directory of simulated sessions only is analysed as the pilot it is.
    let is_sim = |r: &crate::results::TrialRecord| {
        loaded
            .simulated
            .contains(&(r.subject.clone(), r.session.clone()))
    };
    let any_real = loaded.trials.iter().any(|r| !is_sim(r));
    let mut excluded_simulated_sessions = 0;
    if any_real && !loaded.simulated.is_empty() {
        excluded_simulated_sessions = loaded.simulated.len();
        let sim = std::mem::take(&mut loaded.simulated);
        loaded
            .trials
            .retain(|r| !sim.contains(&(r.subject.clone(), r.session.clone())));
    }
    let sessions: BTreeSet<(String, String)> = loaded
        .trials
        .iter()
        .map(|r| (r.subject.clone(), r.session.clone()))
        .collect();
    let incomplete_sessions = sessions.intersection(&loaded.incomplete).count();
    let sessions_without_sidecar = sessions
        .iter()
        .filter(|k| !loaded.completed.contains(*k) && !loaded.incomplete.contains(*k))
        .count();
    let mut excluded_incomplete_sessions = 0;
    if complete_only {
        excluded_incomplete_sessions = incomplete_sessions + sessions_without_sidecar;
        let done = &loaded.completed;
        loaded
            .trials
            .retain(|r| done.contains(&(r.subject.clone(), r.session.clone())));
        if loaded.trials.is_empty() {
            return Err(Error::parse(
                dir,
                format!(
                    "--complete-only: none of the {} session(s) is completed \
                     ({incomplete_sessions} incomplete, {sessions_without_sidecar} without a sidecar)",
                    sessions.len()
                ),
            ));
        }
    }
    let mut by_exp: BTreeMap<&str, Vec<crate::results::TrialRecord>> = BTreeMap::new();
    for r in &loaded.trials {
        by_exp
            .entry(r.experiment.as_str())
            .or_default()
            .push(r.clone());
    }
    let experiments = by_exp
        .iter()
        .map(|(e, rows)| {
            report::analyse_experiment(e, rows, &loaded.simulated, include_practice, mixed)
        })
        .collect();
    Ok(Analysis {
        dir: dir.to_path_buf(),
        files: loaded.files.clone(),
        include_practice,
        experiments,
        excluded_files: loaded.excluded_files,
        excluded_rows: loaded.excluded_rows,
        sidecar_problems: loaded.sidecar_problems,
        excluded_simulated_sessions,
        complete_only,
        incomplete_sessions,
        sessions_without_sidecar,
        excluded_incomplete_sessions,
    })
}
