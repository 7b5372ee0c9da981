//! `--mixed`: per comparison, a logistic mixed model of "chose the JPHMM"
//! with crossed random intercepts for the subject, the JPHMM stimulus and
//! the comparison stimulus ([`glmm`] has the model and the Laplace fit).
//!
//! ```text
//! logit P(chose JPHMM) = β₀ [+ β_side · side] + b_subject + b_JPHMM stimulus + b_comparison stimulus
//! ```
//!
//! β₀ is the log-odds of preferring the JPHMM for a typical subject and
//! typical stimuli; % JPHMM = 100 · logistic(β₀), with the 95 % Wald
//! interval logistic(β₀ ± 1.96 SE) and the Wald p of z = β₀ / SE. The
//! likelihood-ratio test refits with β₀ = 0 (50 %, "no preference"; random
//! effects, and the side effect if any, re-estimated) and compares
//! 2 (ℓ₁ − ℓ₀) with χ²₁. With `--side` the side is coded +½ when the JPHMM
//! was shown on the left and −½ on the right, so β₀ stays the preference
//! averaged over the two sides and β_side is the log-odds ratio left vs right.
//!
//! A variance needs replication: a factor with fewer than
//! [`MIN_LEVELS`] levels, or with only one trial in every level, is dropped
//! from the model with a note; with every factor dropped the model is the
//! ordinary logistic regression (the fixed-effect estimate). When every trial
//! has the same response the log-odds estimate is infinite: no estimate or
//! interval is reported, and the LR test compares the null model with that
//! limit (deviance 0).

use super::glmm::{self, Fit, GlmmOutputs, Problem};
use super::stats::chi2_sf;
use crate::results::{Side, TrialRecord};
use nalgebra::DMatrix;
use statrs::distribution::{ContinuousCDF, Normal};
use std::collections::BTreeMap;

/// A random-intercept factor needs at least this many levels to estimate its variance.
pub(crate) const MIN_LEVELS: usize = 3;

/// The grouping factors, in model order.
pub(crate) const FACTORS: [&str; 3] = ["subject", "JPHMM stimulus", "comparison stimulus"];

/// What `--mixed` fits.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MixedOptions {
    /// Add the side on which the JPHMM was shown as a fixed effect (`--side`).
    pub side: bool,
}

/// `jphmm analyse`'s flags of the mixed model (each field's doc its `--help`
/// line): whether it is fitted, and the [`MixedOptions`] it is fitted with
/// ([`MixedFlags::options`]).
#[derive(Clone, Debug, Default, PartialEq, Eq, clap::Args)]
pub struct MixedFlags {
    /// Also fit, per comparison, the logistic mixed model with crossed random
    /// intercepts for subject, JPHMM stimulus and comparison stimulus (Laplace, as lme4::glmer).
    #[arg(long)]
    pub mixed: bool,
    /// With --mixed: add the side the JPHMM was shown on as a fixed effect.
    #[arg(long, requires = "mixed")]
    pub side: bool,
    /// Draw the mixed model's random effects (conditional modes with 95% intervals,
    /// per subject and per stimulus) to this PNG file (outside DIR); implies --mixed.
    #[arg(long, value_name = "FILE.png")]
    pub plot_effects: Option<std::path::PathBuf>,
}

impl MixedFlags {
    /// The model to fit: with `--mixed` or `--plot-effects`, none otherwise.
    pub fn options(&self) -> Option<MixedOptions> {
        (self.mixed || self.plot_effects.is_some()).then_some(MixedOptions { side: self.side })
    }
}

/// One comparison's trials, as the model sees them.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trials {
    /// Whether the JPHMM was chosen.
    pub y: Vec<bool>,
    /// +½ when the JPHMM was shown on the left, −½ on the right.
    pub side: Vec<f64>,
    /// Per factor ([`FACTORS`]), the level of each trial.
    pub levels: [Vec<u32>; 3],
    /// Per factor, the level names (subject ids, stimulus ids).
    pub names: [Vec<String>; 3],
}

impl Trials {
    /// The analysed trials of one comparison (timeouts have no choice and are skipped).
    pub(crate) fn from_records(rows: &[&TrialRecord]) -> Trials {
        let mut t = Trials::default();
        let mut index: [BTreeMap<String, u32>; 3] = Default::default();
        // Level numbers in sorted order of the names, so output order is stable.
        let keyed: Vec<(&TrialRecord, bool, [String; 3])> = rows
            .iter()
            .filter_map(|r| {
                let y = r.chose_jphmm?;
                let (j, c) = match r.jphmm_side {
                    Side::Left => (&r.left_stimulus, &r.right_stimulus),
                    Side::Right => (&r.right_stimulus, &r.left_stimulus),
                };
                Some((*r, y, [r.subject.clone(), j.clone(), c.clone()]))
            })
            .collect();
        for (_, _, names) in &keyed {
            for k in 0..3 {
                index[k].entry(names[k].clone()).or_insert(0);
            }
        }
        for (k, idx) in index.iter_mut().enumerate() {
            for (j, (name, v)) in idx.iter_mut().enumerate() {
                *v = j as u32;
                t.names[k].push(name.clone());
            }
        }
        for (r, y, names) in keyed {
            t.y.push(y);
            t.side.push(if r.jphmm_side == Side::Left {
                0.5
            } else {
                -0.5
            });
            for k in 0..3 {
                t.levels[k].push(index[k][&names[k]]);
            }
        }
        t
    }

    /// Trials.
    pub fn len(&self) -> usize {
        self.y.len()
    }

    /// Whether there are no trials.
    pub fn is_empty(&self) -> bool {
        self.y.is_empty()
    }

    /// Why factor `k` cannot carry a variance, or `None` if it can.
    pub(crate) fn unusable(&self, k: usize) -> Option<String> {
        let q = self.names[k].len();
        if q < MIN_LEVELS {
            return Some(format!(
                "{} random effect dropped: {q} level(s), at least {MIN_LEVELS} are needed to estimate its variance",
                FACTORS[k]
            ));
        }
        let mut count = vec![0u32; q];
        for &l in &self.levels[k] {
            count[l as usize] += 1;
        }
        if count.iter().all(|&c| c < 2) {
            return Some(format!(
                "{} random effect dropped: every one of its {q} levels has a single trial, so its variance cannot be told from the trial noise",
                FACTORS[k]
            ));
        }
        None
    }

    /// The model's problem: intercept (and side) columns, the given factors.
    pub(crate) fn problem(&self, side: bool, factors: &[usize]) -> Problem {
        let n = self.len();
        let p = if side { 2 } else { 1 };
        let x = DMatrix::from_fn(n, p, |i, j| if j == 0 { 1.0 } else { self.side[i] });
        Problem {
            y: self.y.iter().map(|&b| if b { 1.0 } else { 0.0 }).collect(),
            x,
            factors: factors.iter().map(|&k| self.levels[k].clone()).collect(),
            levels: factors.iter().map(|&k| self.names[k].len()).collect(),
        }
    }
}

/// The test of "no preference" (β₀ = 0) on one comparison.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Test {
    /// The factors in the model (indices into [`FACTORS`]).
    pub factors: Vec<usize>,
    /// Notes: dropped factors, singular fits, separation, convergence.
    pub notes: Vec<String>,
    /// The fit; `None` when the responses are all alike (no finite estimate).
    pub fit: Option<Fit>,
    /// The fit with β₀ = 0.
    pub null: Fit,
    /// 2 (ℓ₁ − ℓ₀), ≥ 0.
    pub lr_chi2: f64,
    /// P(χ²₁ ≥ `lr_chi2`).
    pub lr_p: f64,
    /// Two-sided Wald p of β₀; `None` without a standard error.
    pub wald_p: Option<f64>,
}

/// Whether a fit's Wald statistics mean anything: no parameter on its bound.
fn reliable(f: &Fit) -> bool {
    !f.separated() && f.unbounded().is_empty()
}

fn normal() -> Normal {
    Normal::new(0.0, 1.0).expect("standard normal")
}

/// Fits the model and its null to `t` (see the module docs). `fit_opts`
/// says whether standard errors and conditional SDs are computed.
pub(crate) fn test_half(t: &Trials, opts: &MixedOptions, fit_opts: &GlmmOutputs) -> Test {
    let mut notes = Vec::new();
    let mut factors = Vec::new();
    for k in 0..3 {
        match t.unusable(k) {
            Some(why) => notes.push(why),
            None => factors.push(k),
        }
    }
    if factors.is_empty() && !t.is_empty() {
        notes
            .push("no random effect left: the fixed-effect logistic regression is reported".into());
    }
    let pr = t.problem(opts.side, &factors);
    let null_pr = pr.without_column(0);
    let k = t.y.iter().filter(|&&b| b).count();
    let alike = k == 0 || k == t.len();
    let fit = if alike {
        notes.push(format!(
            "every trial {} the JPHMM: the log-odds estimate is infinite (no interval), \
             and the LR test compares the null model with that limit",
            if k == 0 { "rejected" } else { "chose" }
        ));
        None
    } else {
        let f = glmm::fit(&pr, fit_opts);
        if f.separated() {
            notes.push(format!(
                "a fixed effect reached its bound (±{}): the data are (quasi-)separated and the estimate is not finite",
                glmm::BETA_BOUND
            ));
        }
        let runaway: Vec<&str> = f.unbounded().iter().map(|&j| FACTORS[factors[j]]).collect();
        if !runaway.is_empty() {
            notes.push(
                format!(
                    "the {} SD ran to its bound ({}): too few trials per level to estimate it; \
                 no Wald interval (the LR test is reported, but is unreliable)",
                    runaway.join(" and "),
                    glmm::THETA_BOUND
                )
                .replace("; ", ", "),
            );
        }
        Some(f)
    };
    // The null model is fitted from scratch, both stages (started from the
    // full model's SDs it can stop in a worse local optimum).
    let null = glmm::fit(&null_pr, &GlmmOutputs::default());
    let dev1 = fit.as_ref().map_or(0.0, |f| f.deviance);
    let lr_chi2 = (null.deviance - dev1).max(0.0);
    let lr_p = chi2_sf(lr_chi2, 1);
    let wald_p = fit.as_ref().and_then(|f| {
        let se = f.se[0]?;
        (se > 0.0 && reliable(f)).then(|| 2.0 * normal().cdf(-(f.beta[0] / se).abs()))
    });
    if let Some(f) = &fit {
        let sing: Vec<&str> = f.singular().iter().map(|&j| FACTORS[factors[j]]).collect();
        if !sing.is_empty() {
            notes.push(if sing.len() == 1 {
                format!(
                    "singular fit: the {} SD is estimated as 0 (that random effect drops out)",
                    sing[0]
                )
            } else {
                format!(
                    "singular fit: the {} SDs are estimated as 0 (those random effects drop out)",
                    sing.join(" and ")
                )
            });
        }
        if !f.converged {
            notes.push("the optimiser did not converge".into());
        }
        if fit_opts.standard_errors && !f.se_from_hessian && f.se[0].is_some() {
            notes.push(
                "the Hessian is not positive definite: standard errors from the PIRLS information"
                    .into(),
            );
        }
    }
    Test {
        factors,
        notes,
        fit,
        null,
        lr_chi2,
        lr_p,
        wald_p,
    }
}

/// One comparison's random effects: conditional modes with their SDs, per factor.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Effects {
    /// The factor's name ([`FACTORS`]).
    pub factor: String,
    /// Its estimated SD.
    pub sd: f64,
    /// Level names.
    pub levels: Vec<String>,
    /// Conditional modes (log-odds).
    pub modes: Vec<f64>,
    /// Their conditional SDs.
    pub mode_sds: Vec<f64>,
}

/// The mixed-model columns of one comparison (the `mixed_*` columns of the
/// csv output, the `mixed` object of the json output).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MixedRow {
    /// `glmm` (random effects in the model), `glm` (none left: the
    /// fixed-effect estimate) or `none` (all responses alike).
    pub model: String,
    /// Trials in the fit.
    pub trials: u64,
    /// Subjects.
    pub subjects: u64,
    /// Distinct JPHMM stimuli.
    pub jphmm_stimuli: u64,
    /// Distinct comparison stimuli.
    pub comparison_stimuli: u64,
    /// 100 · logistic(β₀).
    pub percent: Option<f64>,
    /// Lower end of the 95 % Wald interval, in percent.
    pub ci_low: Option<f64>,
    /// Upper end of the 95 % Wald interval, in percent.
    pub ci_high: Option<f64>,
    /// β₀, the log-odds of choosing the JPHMM.
    pub log_odds: Option<f64>,
    /// Its standard error.
    pub se: Option<f64>,
    /// Two-sided Wald p of β₀ = 0 (50 %).
    pub wald_p: Option<f64>,
    /// Likelihood-ratio χ² (1 df) of β₀ = 0.
    pub lr_chi2: f64,
    /// Its p-value.
    pub lr_p: f64,
    /// β_side (with `--side`): log-odds ratio of choosing the JPHMM when it is on the left.
    pub side_log_odds: Option<f64>,
    /// Its standard error.
    pub side_se: Option<f64>,
    /// SD of the subject intercepts (`None`: not in the model).
    pub sd_subject: Option<f64>,
    /// SD of the JPHMM-stimulus intercepts.
    pub sd_jphmm_stimulus: Option<f64>,
    /// SD of the comparison-stimulus intercepts.
    pub sd_comparison_stimulus: Option<f64>,
    /// Laplace log-likelihood (glmer's `logLik`).
    pub loglik: f64,
    /// Whether the optimiser converged.
    pub converged: bool,
    /// Whether some SD is estimated as 0.
    pub singular: bool,
    /// Notes (dropped factors, singular fit, …), separated by "; ".
    pub notes: String,
}

/// Fits one comparison and summarises it; also returns its random effects.
pub fn analyse_trials(t: &Trials, opts: &MixedOptions) -> (MixedRow, Vec<Effects>) {
    let fit_opts = GlmmOutputs {
        standard_errors: true,
        mode_sds: true,
    };
    let test = test_half(t, opts, &fit_opts);
    let z = normal().inverse_cdf(0.975);
    let logistic = |x: f64| 100.0 / (1.0 + (-x).exp());
    let k = t.y.iter().filter(|&&b| b).count();
    let mut sd = [None; 3];
    let mut effects = Vec::new();
    let (model, percent, ci, log_odds, se, side, loglik, converged, singular) = match &test.fit {
        Some(f) => {
            for (j, &kf) in test.factors.iter().enumerate() {
                sd[kf] = Some(f.theta[j]);
                effects.push(Effects {
                    factor: FACTORS[kf].to_string(),
                    sd: f.theta[j],
                    levels: t.names[kf].clone(),
                    modes: f.modes[j].clone(),
                    mode_sds: f.mode_sds.get(j).cloned().unwrap_or_default(),
                });
            }
            let finite = reliable(f);
            let b0 = f.beta[0];
            let ci = f.se[0]
                .filter(|_| finite)
                .map(|s| (logistic(b0 - z * s), logistic(b0 + z * s)));
            (
                if test.factors.is_empty() {
                    "glm"
                } else {
                    "glmm"
                },
                Some(logistic(b0)),
                ci,
                Some(b0),
                f.se[0],
                if opts.side {
                    (f.beta.get(1).copied(), f.se.get(1).copied().flatten())
                } else {
                    (None, None)
                },
                f.loglik(),
                f.converged,
                !f.singular().is_empty(),
            )
        }
        None => (
            "none",
            Some(if k == 0 { 0.0 } else { 100.0 }),
            None,
            None,
            None,
            (None, None),
            0.0,
            true,
            false,
        ),
    };
    let row = MixedRow {
        model: model.to_string(),
        trials: t.len() as u64,
        subjects: t.names[0].len() as u64,
        jphmm_stimuli: t.names[1].len() as u64,
        comparison_stimuli: t.names[2].len() as u64,
        percent,
        ci_low: ci.map(|c| c.0),
        ci_high: ci.map(|c| c.1),
        log_odds,
        se,
        wald_p: test.wald_p,
        lr_chi2: test.lr_chi2,
        lr_p: test.lr_p,
        side_log_odds: side.0,
        side_se: side.1,
        sd_subject: sd[0],
        sd_jphmm_stimulus: sd[1],
        sd_comparison_stimulus: sd[2],
        loglik,
        converged,
        singular,
        notes: test.notes.join("; "),
    };
    (row, effects)
}

/// One comparison's mixed-model analysis, as carried by the report.
#[derive(Clone, Debug, PartialEq)]
pub struct MixedComparison {
    /// The comparison model.
    pub comparison: crate::models::ModelName,
    /// The paper's row label.
    pub label: String,
    /// The numbers.
    pub row: MixedRow,
    /// The random effects (for `--plot-effects`).
    pub effects: Vec<Effects>,
}
