//! `jphmm power`: the probability that a comparison reaches significance, by
//! simulating whole studies from the mixed model ([`super::mixed`]).
//!
//! A scenario is one comparison's log-odds β₀ and its three random-effect
//! SDs (subject, JPHMM stimulus, comparison stimulus) — estimated from a
//! pilot or real results, or given. For each design (number of subjects S,
//! pool size P per model type) and each simulated study:
//!
//! 1. every subject runs the experiment file's recorded trials; each trial's
//!    comparison is drawn uniformly, its JPHMM stimulus and comparison
//!    stimulus dealt from shuffled decks of the P stimuli of each type,
//!    reshuffled when empty — the session schedule's algorithm, so the
//!    trials per subject and per stimulus are those of the real design;
//! 2. the random effects are drawn: b_subject ~ N(0, σ_s²) per subject,
//!    b ~ N(0, σ_j²) per JPHMM stimulus, b ~ N(0, σ_c²) per comparison
//!    stimulus; each trial chooses the JPHMM with probability
//!    logistic(β₀ + b_subject + b_JPHMM + b_comparison);
//! 3. the comparison's trials are analysed as `jphmm analyse` does: the
//!    paper's χ² (Pearson against 50 %, Yates-corrected, 1 df) and the
//!    mixed model's likelihood-ratio test of β₀ = 0.
//!
//! Power is the fraction of studies with p < `alpha` (0.05: the paper's
//! "significant at 0.95"), with a 95 % Wilson interval for its Monte Carlo
//! error. Study `i` of design `d` and scenario `c` draws from its own seed
//! (derived from `seed`, `d`, `c`, `i`), so results do not depend on the
//! number of threads.

use super::glmm::GlmmOutputs;
use super::mixed::{self, MixedOptions, Trials};
use super::stats;
use crate::error::{Error, OptionError, Result};
use crate::experiment::Experiment;
use crate::progress::Progress;
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// One comparison's assumed truth.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Scenario {
    /// The comparison model's snake_case name.
    pub comparison: String,
    /// The paper's row label.
    pub label: String,
    /// β₀: log-odds of choosing the JPHMM.
    pub log_odds: f64,
    /// SDs of the subject, JPHMM-stimulus and comparison-stimulus intercepts.
    pub sd: [f64; 3],
}

impl Scenario {
    /// 100 · logistic(β₀).
    pub fn percent(&self) -> f64 {
        100.0 / (1.0 + (-self.log_odds).exp())
    }
}

/// The design of the simulated studies.
#[derive(Clone, Debug, PartialEq)]
pub struct Design {
    /// Recorded trials per subject (practice is not analysed).
    pub trials_per_subject: u32,
    /// Comparisons per experiment (each trial's comparison is uniform over them).
    pub comparisons: usize,
    /// Subject counts to try.
    pub subjects: Vec<u32>,
    /// Pool sizes (stimuli per model type) to try.
    pub stimuli: Vec<u32>,
    /// Simulated studies per design and scenario.
    pub simulations: u32,
    /// Significance threshold on p.
    pub alpha: f64,
    /// Seed.
    pub seed: u64,
}

/// Default SDs without results to estimate them from (`--from`): subject,
/// JPHMM stimulus, comparison stimulus.
pub const DEFAULT_SD: [f64; 3] = [0.5, 0.25, 0.25];

/// What `jphmm power` simulates: also its flags (each field's doc its
/// `--help` line), with one check ([`SimulationOptions::check`]). With an
/// experiment file they make the [`Design`] ([`SimulationOptions::design`])
/// and, with or without results to estimate from, the scenarios
/// ([`scenarios`]).
#[derive(Clone, Debug, PartialEq, clap::Args)]
pub struct SimulationOptions {
    /// Subject counts to simulate, comma-separated (default: half, once and
    /// twice the experiment's `subjects`).
    #[arg(long, value_delimiter = ',')]
    pub subjects: Vec<u32>,
    /// Pool sizes (stimuli per model type), comma-separated (default: the experiment's pool size).
    #[arg(long, value_delimiter = ',')]
    pub stimuli: Vec<u32>,
    /// The proportion of trials preferring the JPHMM for a typical subject and
    /// stimulus, e.g. 0.54 (overrides --from's estimates).
    #[arg(long)]
    pub effect: Option<f64>,
    /// SD of the subject intercepts, log-odds (overrides --from; default 0.5 without --from).
    #[arg(long)]
    pub sd_subject: Option<f64>,
    /// SD of the JPHMM-stimulus intercepts, log-odds (overrides --from; default 0.25 without --from).
    #[arg(long)]
    pub sd_jphmm_stimulus: Option<f64>,
    /// SD of the comparison-stimulus intercepts, log-odds (overrides --from; default 0.25 without --from).
    #[arg(long)]
    pub sd_comparison_stimulus: Option<f64>,
    /// Simulated studies per design and comparison.
    #[arg(long, default_value_t = SimulationOptions::DEFAULT_SIMULATIONS)]
    pub simulations: u32,
    /// Significance level: a study is significant when p < ALPHA (0.05 is the paper's 0.95).
    #[arg(long, default_value_t = SimulationOptions::DEFAULT_ALPHA)]
    pub alpha: f64,
    /// Seed of the simulations.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
}

impl Default for SimulationOptions {
    /// The experiment's subjects and pool size, no effect given, the SDs
    /// estimated or [`DEFAULT_SD`], 200 studies, α = 0.05, seed 1.
    fn default() -> Self {
        SimulationOptions {
            subjects: Vec::new(),
            stimuli: Vec::new(),
            effect: None,
            sd_subject: None,
            sd_jphmm_stimulus: None,
            sd_comparison_stimulus: None,
            simulations: Self::DEFAULT_SIMULATIONS,
            alpha: Self::DEFAULT_ALPHA,
            seed: 1,
        }
    }
}

impl SimulationOptions {
    /// Default [`SimulationOptions::simulations`].
    pub const DEFAULT_SIMULATIONS: u32 = 200;
    /// Default [`SimulationOptions::alpha`]: the paper's "significant at 0.95".
    pub const DEFAULT_ALPHA: f64 = 0.05;

    /// The SD options in model order (subject, JPHMM stimulus, comparison
    /// stimulus), with their flags.
    fn sds(&self) -> [(&'static str, Option<f64>); 3] {
        [
            ("sd-subject", self.sd_subject),
            ("sd-jphmm-stimulus", self.sd_jphmm_stimulus),
            ("sd-comparison-stimulus", self.sd_comparison_stimulus),
        ]
    }

    /// At least 2 subjects and 1 stimulus in every design, at least one
    /// study, α in (0, 1), the effect a proportion strictly between 0 and 1,
    /// every SD finite and ≥ 0. The error names the flag.
    pub fn check(&self) -> std::result::Result<(), OptionError> {
        if let Some(s) = self.subjects.iter().find(|&&s| s < 2) {
            return Err(OptionError::flag(
                "subjects",
                format!(
                    "{s} subject(s) is too few (at least 2; the subject variance needs {} to be estimated)",
                    mixed::MIN_LEVELS
                ),
            ));
        }
        if let Some(s) = self.stimuli.iter().find(|&&s| s < 1) {
            return Err(OptionError::flag(
                "stimuli",
                format!("a pool of {s} stimuli is empty"),
            ));
        }
        if self.simulations == 0 {
            return Err(OptionError::flag(
                "simulations",
                "the number of simulated studies must be at least 1",
            ));
        }
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(OptionError::flag(
                "alpha",
                format!("{} is not in (0, 1)", self.alpha),
            ));
        }
        if let Some(p) = self.effect {
            if !(p > 0.0 && p < 1.0) {
                return Err(OptionError::flag(
                    "effect",
                    format!(
                        "{p}: give the proportion preferring the JPHMM, strictly between 0 and 1 (e.g. 0.54)"
                    ),
                ));
            }
        }
        for (flag, v) in self.sds() {
            if let Some(x) = v {
                if !(x.is_finite() && x >= 0.0) {
                    return Err(OptionError::flag(
                        flag,
                        format!("{x}: an SD must be a finite number ≥ 0"),
                    ));
                }
            }
        }
        Ok(())
    }

    /// The design of `experiment`'s studies: its recorded trials per
    /// subject and comparisons; the subject counts and pool sizes given, or
    /// by default half, once and twice its `subjects` (at least 3 each) and
    /// its pool size.
    pub fn design(&self, experiment: &Experiment) -> Design {
        let subjects = if self.subjects.is_empty() {
            let n = experiment.subjects;
            let mut v = vec![(n / 2).max(3), n.max(3), (2 * n).max(3)];
            v.dedup();
            v
        } else {
            self.subjects.clone()
        };
        Design {
            trials_per_subject: experiment.recorded_trials(),
            comparisons: experiment.comparisons.len(),
            subjects,
            stimuli: if self.stimuli.is_empty() {
                vec![experiment.pool.size]
            } else {
                self.stimuli.clone()
            },
            simulations: self.simulations,
            alpha: self.alpha,
            seed: self.seed,
        }
    }

    /// The effect as log-odds, where one is given.
    fn log_odds(&self) -> Option<f64> {
        self.effect.map(|p| (p / (1.0 - p)).ln())
    }
}

/// The scenarios to simulate, and notes on how they were made: without
/// `from`, one from `opts`' effect (required) and SDs (by default
/// [`DEFAULT_SD`]); with `from`, one per comparison of the mixed model fitted
/// to the results in that directory (`--from`), `opts`' effect and SDs
/// overriding the estimates. The results of `experiment` are used, or the
/// directory's only experiment's (with a note).
pub fn scenarios(
    opts: &SimulationOptions,
    from: Option<&std::path::Path>,
    experiment: &Experiment,
) -> Result<(Vec<Scenario>, Vec<String>)> {
    opts.check()?;
    let sds = opts.sds().map(|(_, v)| v);
    let effect = opts.log_odds();
    let mut notes = Vec::new();
    let Some(dir) = from else {
        let Some(b0) = effect else {
            return Err(Error::invalid(
                "give --from DIR (results to estimate the effects from) or --effect P (e.g. 0.54)",
            ));
        };
        let sd = [0, 1, 2].map(|k| sds[k].unwrap_or(DEFAULT_SD[k]));
        return Ok((
            vec![Scenario {
                comparison: "any".into(),
                label: "Any comparison".into(),
                log_odds: b0,
                sd,
            }],
            notes,
        ));
    };
    let a = super::analyse_dir_with(dir, &super::AnalyseOptions::with_mixed())?;
    let report = match a
        .experiments
        .iter()
        .find(|e| e.experiment == experiment.name)
    {
        Some(e) => e,
        None if a.experiments.len() == 1 => {
            notes.push(format!(
                "--from {} holds experiment {:?}, not {:?}: its estimates are used with {}'s design",
                dir.display(),
                a.experiments[0].experiment,
                experiment.name,
                experiment.path.display()
            ));
            &a.experiments[0]
        }
        None => {
            return Err(Error::invalid(format!(
                "--from {}: no results of experiment {:?} (found {})",
                dir.display(),
                experiment.name,
                a.experiments
                    .iter()
                    .map(|e| e.experiment.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )))
        }
    };
    let mut out = Vec::new();
    for c in report.mixed.iter().flatten() {
        let m = &c.row;
        for n in m.notes.split("; ").filter(|n| !n.is_empty()) {
            notes.push(format!("estimates for {}: {n}", c.label));
        }
        let Some(b0) = effect.or(m
            .log_odds
            .filter(|b| b.abs() < super::glmm::BETA_BOUND - 1e-6))
        else {
            notes.push(format!(
                "{} left out: its results give no finite effect (pass --effect to set one)",
                c.label
            ));
            continue;
        };
        let fitted = [m.sd_subject, m.sd_jphmm_stimulus, m.sd_comparison_stimulus];
        out.push(Scenario {
            comparison: c.comparison.to_string(),
            label: c.label.clone(),
            log_odds: b0,
            sd: [0, 1, 2].map(|k| sds[k].or(fitted[k]).unwrap_or(0.0)),
        });
    }
    if out.is_empty() {
        return Err(Error::invalid(format!(
            "--from {}: no comparison gives an effect to simulate",
            dir.display()
        )));
    }
    Ok((out, notes))
}

/// The estimated power of one scenario under one design.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PowerRow {
    /// The comparison.
    pub comparison: String,
    /// Its label.
    pub label: String,
    /// The assumed % JPHMM.
    pub percent: f64,
    /// Subjects.
    pub subjects: u32,
    /// Pool size per type.
    pub stimuli: u32,
    /// Mean trials of this comparison per study.
    pub mean_trials: f64,
    /// Studies simulated.
    pub simulations: u32,
    /// Fraction significant under the paper's χ².
    pub power_chi2: f64,
    /// Its 95 % Wilson interval (Monte Carlo error).
    pub power_chi2_low: f64,
    /// Upper end.
    pub power_chi2_high: f64,
    /// Fraction significant under the mixed model's LR test.
    pub power_mixed: f64,
    /// Its 95 % Wilson interval.
    pub power_mixed_low: f64,
    /// Upper end.
    pub power_mixed_high: f64,
    /// Studies whose mixed fit was singular (some SD estimated as 0).
    pub singular_fits: u32,
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn study_seed(seed: u64, design: usize, scenario: usize, study: u32) -> u64 {
    splitmix(splitmix(splitmix(seed ^ design as u64) ^ scenario as u64) ^ u64::from(study))
}

/// A deck of `n` stimulus indices dealt without replacement, reshuffled when empty.
struct Deck {
    n: u32,
    next: Vec<u32>,
}

impl Deck {
    fn deal(&mut self, rng: &mut ChaCha8Rng) -> u32 {
        if self.next.is_empty() {
            self.next = (0..self.n).collect();
            self.next.shuffle(rng);
        }
        self.next.pop().expect("decks are never empty")
    }
}

/// Simulates one study of `subjects` subjects with pools of `pool` stimuli
/// and returns the trials of the scenario's comparison (comparison 0 of the
/// design's `comparisons`: they are exchangeable).
pub fn simulate_study(
    sc: &Scenario,
    d: &Design,
    subjects: u32,
    pool: u32,
    rng: &mut ChaCha8Rng,
) -> Trials {
    let z = |rng: &mut ChaCha8Rng, sd: f64| -> f64 {
        let x: f64 = StandardNormal.sample(rng);
        sd * x
    };
    let bs: Vec<f64> = (0..subjects).map(|_| z(rng, sc.sd[0])).collect();
    let bj: Vec<f64> = (0..pool).map(|_| z(rng, sc.sd[1])).collect();
    let bc: Vec<f64> = (0..pool).map(|_| z(rng, sc.sd[2])).collect();
    let mut t = Trials::default();
    let k = d.comparisons.max(1);
    for s in 0..subjects {
        let mut jdeck = Deck {
            n: pool,
            next: vec![],
        };
        let mut cdecks: Vec<Deck> = (0..k)
            .map(|_| Deck {
                n: pool,
                next: vec![],
            })
            .collect();
        for _ in 0..d.trials_per_subject {
            let c = rng.gen_range(0..k);
            let j = jdeck.deal(rng);
            let o = cdecks[c].deal(rng);
            let left: bool = rng.gen();
            if c != 0 {
                continue;
            }
            let eta = sc.log_odds + bs[s as usize] + bj[j as usize] + bc[o as usize];
            let p = 1.0 / (1.0 + (-eta).exp());
            t.y.push(rng.gen::<f64>() < p);
            t.side.push(if left { 0.5 } else { -0.5 });
            t.levels[0].push(s);
            t.levels[1].push(j);
            t.levels[2].push(o);
        }
    }
    // Renumber each factor's levels densely over the levels that occur.
    for k in 0..3 {
        let max = t.levels[k].iter().max().map_or(0, |&m| m as usize + 1);
        let mut map = vec![u32::MAX; max];
        let mut next = 0;
        for l in t.levels[k].iter_mut() {
            if map[*l as usize] == u32::MAX {
                map[*l as usize] = next;
                t.names[k].push(format!("{}{next}", ["s", "j", "c"][k]));
                next += 1;
            }
            *l = map[*l as usize];
        }
    }
    t
}

/// One simulated study's verdicts: (χ² significant, mixed significant, singular).
fn one_study(
    sc: &Scenario,
    d: &Design,
    subjects: u32,
    pool: u32,
    seed: u64,
) -> (bool, bool, bool, usize) {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let t = simulate_study(sc, d, subjects, pool, &mut rng);
    let n = t.len() as u64;
    if n == 0 {
        return (false, false, false, 0);
    }
    let k = t.y.iter().filter(|&&b| b).count() as u64;
    let chi = stats::chi2_half(k, n, true).p < d.alpha;
    let test = mixed::test_half(&t, &MixedOptions::default(), &GlmmOutputs::default());
    let singular = test.fit.as_ref().is_some_and(|f| !f.singular().is_empty());
    (chi, test.lr_p < d.alpha, singular, t.len())
}

/// Checks a design: positive counts, at least 3 subjects, a sensible alpha.
pub fn validate(d: &Design) -> Result<()> {
    if d.subjects.is_empty() || d.stimuli.is_empty() {
        return Err(Error::invalid(
            "power: give at least one subject count and one pool size",
        ));
    }
    if let Some(s) = d.subjects.iter().find(|&&s| s < 2) {
        return Err(Error::invalid(format!(
            "power: {s} subject(s) is too few (at least 2; the subject variance needs {} to be estimated)",
            mixed::MIN_LEVELS
        )));
    }
    if let Some(s) = d.stimuli.iter().find(|&&s| s < 1) {
        return Err(Error::invalid(format!(
            "power: a pool of {s} stimuli is empty"
        )));
    }
    if d.simulations == 0 {
        return Err(Error::invalid("power: --simulations must be at least 1"));
    }
    if d.trials_per_subject == 0 || d.comparisons == 0 {
        return Err(Error::invalid(
            "power: the experiment has no recorded trials or no comparisons",
        ));
    }
    if !(d.alpha > 0.0 && d.alpha < 1.0) {
        return Err(Error::invalid(format!(
            "power: alpha {} is not in (0, 1)",
            d.alpha
        )));
    }
    Ok(())
}

/// Work items [`power`] reports to its progress callback (one per study).
pub fn work(d: &Design, scenarios: usize) -> u64 {
    (d.subjects.len() * d.stimuli.len() * scenarios) as u64 * u64::from(d.simulations)
}

/// Estimates the power of every scenario under every design (rows ordered
/// by scenario, pool size, subjects). Deterministic for `d.seed`.
pub fn power(scenarios: &[Scenario], d: &Design, progress: Progress) -> Result<Vec<PowerRow>> {
    validate(d)?;
    for sc in scenarios {
        if !sc.log_odds.is_finite() || sc.sd.iter().any(|s| !s.is_finite() || *s < 0.0) {
            return Err(Error::invalid(format!(
                "power: scenario {} has a non-finite effect or a negative SD",
                sc.comparison
            )));
        }
    }
    let mut rows = Vec::new();
    for (ci, sc) in scenarios.iter().enumerate() {
        for (pi, &pool) in d.stimuli.iter().enumerate() {
            for (si, &subjects) in d.subjects.iter().enumerate() {
                let di = pi * d.subjects.len() + si;
                let out: Vec<(bool, bool, bool, usize)> = (0..d.simulations)
                    .into_par_iter()
                    .map(|i| {
                        let r = one_study(sc, d, subjects, pool, study_seed(d.seed, di, ci, i));
                        progress(1);
                        r
                    })
                    .collect();
                let m = u64::from(d.simulations);
                let chi = out.iter().filter(|r| r.0).count() as u64;
                let mix = out.iter().filter(|r| r.1).count() as u64;
                let (cl, ch) = stats::wilson_interval(chi, m, 0.95);
                let (ml, mh) = stats::wilson_interval(mix, m, 0.95);
                rows.push(PowerRow {
                    comparison: sc.comparison.clone(),
                    label: sc.label.clone(),
                    percent: sc.percent(),
                    subjects,
                    stimuli: pool,
                    mean_trials: out.iter().map(|r| r.3 as f64).sum::<f64>() / m as f64,
                    simulations: d.simulations,
                    power_chi2: chi as f64 / m as f64,
                    power_chi2_low: cl,
                    power_chi2_high: ch,
                    power_mixed: mix as f64 / m as f64,
                    power_mixed_low: ml,
                    power_mixed_high: mh,
                    singular_fits: out.iter().filter(|r| r.2).count() as u32,
                });
            }
        }
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn design() -> Design {
        Design {
            trials_per_subject: 40,
            comparisons: 4,
            subjects: vec![6],
            stimuli: vec![12],
            simulations: 4,
            alpha: 0.05,
            seed: 3,
        }
    }

    #[test]
    fn studies_follow_the_design() {
        let sc = Scenario {
            comparison: "original".into(),
            label: "Original Sequences".into(),
            log_odds: 0.0,
            sd: [0.0; 3],
        };
        let d = design();
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let t = simulate_study(&sc, &d, 6, 12, &mut rng);
        // About a quarter of 6 × 40 trials are of this comparison.
        assert!(t.len() > 30 && t.len() < 90, "{}", t.len());
        assert_eq!(t.names[0].len(), 6);
        assert!(t.names[1].len() <= 12 && t.names[2].len() <= 12);
        let mut rng2 = ChaCha8Rng::seed_from_u64(1);
        assert_eq!(simulate_study(&sc, &d, 6, 12, &mut rng2), t);
    }

    #[test]
    fn bad_designs_are_errors() {
        let mut d = design();
        d.subjects = vec![1];
        assert!(validate(&d).unwrap_err().to_string().contains("too few"));
        let mut d = design();
        d.simulations = 0;
        assert!(validate(&d).is_err());
        let sc = Scenario {
            comparison: "x".into(),
            label: "x".into(),
            log_odds: f64::NAN,
            sd: [0.0; 3],
        };
        assert!(power(&[sc], &design(), crate::progress::NONE).is_err());
    }
}
