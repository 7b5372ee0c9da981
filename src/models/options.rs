//! The training options: one definition for every surface.
//!
//! [`TrainOptions`] and its groups are the experiment file's `[models]` table
//! (serde, each group flattened into it) and `jphmm train`'s flags (clap,
//! each group flattened into the command): the field `jphmm_states` is the
//! key `[models] jphmm_states` and the flag `--jphmm-states`, with one
//! default and one check ([`TrainOptions::check`]). Values with a sentinel
//! ("0 = the paper's", "0 = none") are stored as written and decoded by one
//! accessor each ([`PathletSpaceOptions::time_share`],
//! [`PathletSpaceOptions::max_dims`], [`PathletSpaceOptions::variance_weight`]).
//! The key table of `experiments/README.md` is [`options_table`].

use super::{jphmm, residual, ModelName, Shared, DEFAULT_COVARIANCE_PRIOR};
use serde::{Deserialize, Serialize};

/// An option value that cannot be used; names the experiment key and the flag.
#[derive(Debug, Clone, PartialEq)]
pub struct OptionError {
    /// The option's key in `[models]` (the field name).
    pub key: &'static str,
    /// What is wrong.
    pub message: String,
}

impl OptionError {
    fn new(key: &'static str, message: impl Into<String>) -> OptionError {
        OptionError {
            key,
            message: message.into(),
        }
    }
}

impl std::fmt::Display for OptionError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "key `models.{}` (flag `--{}`): {}",
            self.key,
            self.key.replace('_', "-"),
            self.message
        )
    }
}

impl std::error::Error for OptionError {}

impl From<OptionError> for crate::error::Error {
    fn from(e: OptionError) -> Self {
        crate::error::Error::invalid(e.to_string())
    }
}

type Check = std::result::Result<(), OptionError>;

fn finite_non_negative(key: &'static str, what: &str, v: f64) -> Check {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(OptionError::new(
            key,
            format!("the {what} must be a finite number ≥ 0, got {v}"),
        ))
    }
}

/// Hidden states of each HMM-based model (paper section 6.3).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default)]
pub struct StateCounts {
    /// Hidden states of the JPHMM, at least 1, or `auto`: chosen by the likelihood of a validation split of the training frames (the paper: "an HMM with 80 hidden states"; docs/models.md, *Calibration*).
    #[arg(long, alias = "states-jphmm", default_value_t = TrainOptions::DEFAULT_JPHMM_STATES, value_parser = parse_count)]
    #[serde(with = "count")]
    pub jphmm_states: usize,
    /// Hidden states of the appearance HMM, at least 1, or `auto` (the paper: "an HMM with 300 states").
    #[arg(long, alias = "states-appearance", default_value_t = TrainOptions::DEFAULT_APPEARANCE_HMM_STATES, value_parser = parse_count)]
    #[serde(with = "count")]
    pub appearance_hmm_states: usize,
    /// Hidden states of the pathlet HMM and of the smoothed pathlet HMM, at least 1, or `auto` (the paper: "using 200 states").
    #[arg(long, alias = "states-pathlet", default_value_t = TrainOptions::DEFAULT_PATHLET_HMM_STATES, value_parser = parse_count)]
    #[serde(with = "count")]
    pub pathlet_hmm_states: usize,
}

/// The stored form of an `auto` state count (the one place it is decoded:
/// [`StateCounts::auto`]).
pub const AUTO_STATES: usize = 0;

/// A state count on the command line: a number ≥ 1, or `auto`.
fn parse_count(s: &str) -> std::result::Result<usize, String> {
    match s.trim() {
        "auto" => Ok(AUTO_STATES),
        t => match t.parse::<usize>() {
            Ok(0) => Err("the number of states must be at least 1, or auto".into()),
            Ok(v) => Ok(v),
            Err(_) => Err(format!("expected a number of states or auto, got {t:?}")),
        },
    }
}

/// A state count in a file: a number ≥ 1, or `"auto"`.
mod count {
    use serde::{de::Error as _, Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(v: &usize, s: S) -> Result<S::Ok, S::Error> {
        if *v == super::AUTO_STATES {
            s.serialize_str("auto")
        } else {
            s.serialize_u64(*v as u64)
        }
    }

    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Count {
        N(u64),
        S(String),
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<usize, D::Error> {
        match Count::deserialize(d)? {
            Count::N(0) => Err(D::Error::custom(
                "the number of states must be at least 1, or \"auto\"",
            )),
            Count::N(v) => Ok(v as usize),
            Count::S(s) if s == "auto" => Ok(super::AUTO_STATES),
            Count::S(s) => Err(D::Error::custom(format!(
                "expected a number of states or \"auto\", got {s:?}"
            ))),
        }
    }
}

impl Default for StateCounts {
    fn default() -> Self {
        StateCounts {
            jphmm_states: TrainOptions::DEFAULT_JPHMM_STATES,
            appearance_hmm_states: TrainOptions::DEFAULT_APPEARANCE_HMM_STATES,
            pathlet_hmm_states: TrainOptions::DEFAULT_PATHLET_HMM_STATES,
        }
    }
}

impl StateCounts {
    /// Every count is a number ≥ 1 or `auto` ([`AUTO_STATES`]); nothing to
    /// refuse once parsed.
    pub fn check(&self) -> Check {
        Ok(())
    }

    /// The models whose count is `auto`, with their keys.
    pub fn auto(&self) -> Vec<(ModelName, &'static str)> {
        [
            (ModelName::Jphmm, "jphmm_states", self.jphmm_states),
            (
                ModelName::AppearanceHmm,
                "appearance_hmm_states",
                self.appearance_hmm_states,
            ),
            (
                ModelName::PathletHmm,
                "pathlet_hmm_states",
                self.pathlet_hmm_states,
            ),
        ]
        .into_iter()
        .filter(|x| x.2 == AUTO_STATES)
        .map(|x| (x.0, x.1))
        .collect()
    }

    /// Sets the count behind `key` (one of [`Self::auto`]'s keys).
    pub(crate) fn set(&mut self, key: &str, v: usize) {
        match key {
            "jphmm_states" => self.jphmm_states = v,
            "appearance_hmm_states" => self.appearance_hmm_states = v,
            _ => self.pathlet_hmm_states = v,
        }
    }
}

/// The pathlet space every pathlet model shares (paper section 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default)]
pub struct PathletSpaceOptions {
    /// Samples per pathlet `l`, at least 1 (the paper, section 6.2: 10).
    #[arg(long, default_value_t = TrainOptions::DEFAULT_PATHLET_LENGTH)]
    pub pathlet_length: usize,
    /// Fraction of the pathlet variance retained by the pathlet PCA, in (0, 1] (the paper: "We retained 99% of the total pathlet variance").
    #[arg(long, default_value_t = TrainOptions::DEFAULT_PATHLET_VARIANCE)]
    pub pathlet_variance: f64,
    /// Share of a point's variance given to the pathlets' time column, in [0, 1): `var(a·t) = s/(1−s) · Σ_d var(c_d)`; 0 = the paper's "comparable" variance (an average behaviour column's, 1 % on the actor). 0.2 keeps the time steps that make a face hold still or move fast through the PCA (docs/models.md, *Fast events and stillness*).
    #[arg(long, default_value_t = TrainOptions::DEFAULT_PATHLET_TIME_SHARE)]
    pub pathlet_time_share: f64,
    /// Upper bound on the pathlet PCA dimension, 0 = none (the paper's). Not in the paper: its 99 % took 30 dimensions, on the synthetic actor 99 % takes ~360 and full-covariance HMMs on twice that are neither estimable from ~1,000 long pathlets per state nor trainable in minutes (docs/models.md).
    #[arg(long, default_value_t = TrainOptions::DEFAULT_PATHLET_MAX_DIMS)]
    pub pathlet_max_dims: usize,
    /// Exponent `w` of pathlet space's variance weighting, in [0, 4]: the frame modes are scaled by `(λ_k/λ̄)^(w/2)` before the arc length and the PCA; 0 = the paper's raw coordinates. `bmvc2003.toml` uses 0.75 with the paced residual (docs/models.md, *Variance weighting* and *The paced residual*).
    #[arg(long, default_value_t = TrainOptions::DEFAULT_PATHLET_VARIANCE_WEIGHT, allow_hyphen_values = true)]
    pub pathlet_variance_weight: f64,
}

impl Default for PathletSpaceOptions {
    fn default() -> Self {
        PathletSpaceOptions {
            pathlet_length: TrainOptions::DEFAULT_PATHLET_LENGTH,
            pathlet_variance: TrainOptions::DEFAULT_PATHLET_VARIANCE,
            pathlet_time_share: TrainOptions::DEFAULT_PATHLET_TIME_SHARE,
            pathlet_max_dims: TrainOptions::DEFAULT_PATHLET_MAX_DIMS,
            pathlet_variance_weight: TrainOptions::DEFAULT_PATHLET_VARIANCE_WEIGHT,
        }
    }
}

impl PathletSpaceOptions {
    /// The time share to fit with (`None`: the paper's comparable variance,
    /// written 0).
    pub fn time_share(&self) -> Option<f64> {
        (self.pathlet_time_share != 0.0).then_some(self.pathlet_time_share)
    }
    /// The PCA dimension bound (`None`: no bound, written 0).
    pub fn max_dims(&self) -> Option<usize> {
        (self.pathlet_max_dims != 0).then_some(self.pathlet_max_dims)
    }
    /// The variance weighting exponent (`None`: raw behaviour coordinates,
    /// the paper's, written 0).
    pub fn variance_weight(&self) -> Option<f64> {
        (self.pathlet_variance_weight != 0.0).then_some(self.pathlet_variance_weight)
    }

    /// Length ≥ 1, variance in (0, 1], time share in [0, 1), weight in
    /// [0, [`crate::pathlet::weight::MAX_WEIGHT`]].
    pub fn check(&self) -> Check {
        if self.pathlet_length < 1 {
            return Err(OptionError::new(
                "pathlet_length",
                "the pathlet length must be at least 1",
            ));
        }
        let v = self.pathlet_variance;
        if !(v.is_finite() && v > 0.0 && v <= 1.0) {
            return Err(OptionError::new(
                "pathlet_variance",
                format!("the pathlet variance retained must be a fraction in (0, 1], got {v}"),
            ));
        }
        let s = self.pathlet_time_share;
        if !(0.0..1.0).contains(&s) {
            return Err(OptionError::new(
                "pathlet_time_share",
                format!("the pathlet time share must be a fraction in [0, 1) (0: the paper's comparable variance), got {s}"),
            ));
        }
        let w = self.pathlet_variance_weight;
        if crate::pathlet::weight::check_weight(w).is_err() {
            return Err(OptionError::new(
                "pathlet_variance_weight",
                format!(
                    "the pathlet variance weight must be a number in [0, {}] (0: none, the paper's), got {w}",
                    crate::pathlet::weight::MAX_WEIGHT
                ),
            ));
        }
        Ok(())
    }
}

/// How every HMM is fitted (Baum–Welch from a k-means initialisation).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default)]
pub struct HmmFitOptions {
    /// EM iterations per HMM (at most; a fit stops earlier when it converges).
    #[arg(long, default_value_t = TrainOptions::DEFAULT_ITERS)]
    pub iters: usize,
    /// EM tolerance: a fit has converged when an iteration gains less total log-likelihood than this.
    #[arg(long, default_value_t = TrainOptions::DEFAULT_TOL)]
    pub tol: f64,
    /// Seed of model training (every HMM initialisation).
    #[arg(long, default_value_t = TrainOptions::DEFAULT_SEED)]
    pub seed: u64,
    /// Restarts of every HMM's k-means initialisation, at least 1 (greedy k-means++ seeding, the lowest inertia kept, as scikit-learn's `n_init` in hmmlearn; docs/hmm.md, "Initialisation").
    #[arg(long, default_value_t = TrainOptions::DEFAULT_N_INIT)]
    pub n_init: usize,
    /// Shrinkage of every HMM state's covariance toward the pooled within-state covariance, in pseudo-observations per data dimension (regularised discriminant analysis), ≥ 0; 0 = maximum likelihood, the paper's (docs/models.md, "Covariance prior").
    #[arg(long, default_value_t = TrainOptions::DEFAULT_COVARIANCE_PRIOR, allow_hyphen_values = true)]
    pub covariance_prior: f64,
}

impl Default for HmmFitOptions {
    fn default() -> Self {
        HmmFitOptions {
            iters: TrainOptions::DEFAULT_ITERS,
            tol: TrainOptions::DEFAULT_TOL,
            seed: TrainOptions::DEFAULT_SEED,
            n_init: TrainOptions::DEFAULT_N_INIT,
            covariance_prior: TrainOptions::DEFAULT_COVARIANCE_PRIOR,
        }
    }
}

impl HmmFitOptions {
    /// `n_init` ≥ 1 and a finite covariance prior ≥ 0.
    pub fn check(&self) -> Check {
        finite_non_negative(
            "covariance_prior",
            "covariance prior",
            self.covariance_prior,
        )?;
        if self.n_init == 0 {
            return Err(OptionError::new(
                "n_init",
                "the number of k-means restarts (n_init) must be at least 1",
            ));
        }
        Ok(())
    }
}

/// The JPHMM's generation (paper eqs. 6–11) and its fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default)]
pub struct JphmmOptions {
    /// Exponent `w` of the evidence term of the JPHMM's eq. 6, `a_{q_n k} · p(λ_n | q_{n+1}=k, q_n)^w`, ≥ 0; 1 is the paper, 0 draws states from the transition matrix alone (docs/models.md, "Evidence weight").
    #[arg(long, default_value_t = TrainOptions::DEFAULT_JPHMM_EVIDENCE_WEIGHT)]
    pub jphmm_evidence_weight: f64,
    /// How the JPHMM's eq. 6 weighs the last pathlet: `density` is the paper's transition-Gaussian density, under which the chain collapses onto broad states that never hold still; `tolerant` treats every successor under whose transition Gaussian the pathlet is within a wide window as equally plausible (docs/models.md, *Tolerant evidence*).
    #[arg(long, default_value_t = TrainOptions::DEFAULT_JPHMM_EVIDENCE)]
    pub jphmm_evidence: jphmm::Evidence,
    /// JPHMM generation draws this many candidates per step and resamples them toward what the successors' transition Gaussians support (stored in the model); 0 = the paper's single draw. 16 removes most of the long-run drift, at about 7× the generation time (docs/models.md, "look-ahead").
    #[arg(long, default_value_t = TrainOptions::DEFAULT_JPHMM_LOOKAHEAD)]
    pub jphmm_lookahead: usize,
    /// Make the JPHMM's unsupported states unreachable: states whose expected number of training long pathlets is below `max(covariance_prior, 1)·2m` (their covariance would be singular or mostly the prior's); `false` = the paper. A trade-off on the bmvc2003 JPHMM: long runs keep their state occupancy better, but their motion decorrelates faster (docs/models.md, "unsupported states").
    #[arg(long, alias = "jphmm-prune-unsupported-states")]
    pub jphmm_prune_unsupported: bool,
    /// How the JPHMM's conditional draw (eqs. 10–11) draws its innovation: `gaussian` is the paper's `N(0, K₂|₁)`; `empirical` keeps the Gaussian's direction and shape and draws the whitened radius from the training pathlets' own innovations of that state, so footage that is mostly still with rare large steps is generated so (docs/models.md, *Innovations*).
    #[arg(long, default_value_t = TrainOptions::DEFAULT_JPHMM_INNOVATIONS)]
    pub jphmm_innovations: super::innovations::Innovations,
}

impl Default for JphmmOptions {
    fn default() -> Self {
        JphmmOptions {
            jphmm_evidence_weight: TrainOptions::DEFAULT_JPHMM_EVIDENCE_WEIGHT,
            jphmm_evidence: TrainOptions::DEFAULT_JPHMM_EVIDENCE,
            jphmm_lookahead: TrainOptions::DEFAULT_JPHMM_LOOKAHEAD,
            jphmm_prune_unsupported: TrainOptions::DEFAULT_JPHMM_PRUNE_UNSUPPORTED,
            jphmm_innovations: TrainOptions::DEFAULT_JPHMM_INNOVATIONS,
        }
    }
}

impl JphmmOptions {
    /// A finite evidence weight ≥ 0.
    pub fn check(&self) -> Check {
        finite_non_negative(
            "jphmm_evidence_weight",
            "JPHMM evidence weight",
            self.jphmm_evidence_weight,
        )
    }
}

/// Options of [`super::train_all`]; the defaults (the `DEFAULT_*` constants)
/// are the paper's values except where a field says otherwise. See the
/// module documentation for how this one definition serves the experiment
/// file and the command line.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default)]
pub struct TrainOptions {
    /// Comma-separated subset of the models to build [default: the paper's five].
    #[serde(skip)]
    #[arg(long, value_delimiter = ',', default_values_t = ModelName::paper_models(), hide_default_value = true)]
    pub only: Vec<ModelName>,
    /// Hidden states of each HMM.
    #[serde(flatten)]
    #[command(flatten)]
    pub states: StateCounts,
    /// The shared pathlet space.
    #[serde(flatten)]
    #[command(flatten)]
    pub space: PathletSpaceOptions,
    /// How every HMM is fitted.
    #[serde(flatten)]
    #[command(flatten)]
    pub hmm: HmmFitOptions,
    /// The JPHMM's generation.
    #[serde(flatten)]
    #[command(flatten)]
    pub jphmm: JphmmOptions,
    /// How the pathlet models add back what the pathlet PCA drops: independent Gaussian noise per value (`independent`, probabilistic PCA); draws from an order-2 autoregression fitted to the training track's reconstruction residual, which keeps its autocorrelation and cross-column correlation (`var`); the training frames' residual drawn per output frame (`frame`); or the independent residual as a process in frame time plus what the arc-length resampling leaves out between points, sized by the points' spacing (`paced`) (docs/models.md, "The reconstruction residual").
    #[arg(long, default_value_t = TrainOptions::DEFAULT_RESIDUAL)]
    pub residual: residual::ResidualKind,
    /// A fixed smoothing period, in points (≥ 2), of the smoothed pathlet HMM (ρ with response ½ at that period); absent = ρ chosen by generalised cross-validation on the training points (docs/models.md, *Smoothing by GCV*). 10 (= `pathlet_length`) spreads a join's step over about half a pathlet.
    #[arg(long)]
    pub smoothing_period: Option<f64>,
    /// Fraction of the parameterised track held out at its end, in [0, 1): never trained on, kept for validation.
    #[arg(long, default_value_t = TrainOptions::DEFAULT_HOLDOUT)]
    pub holdout: f64,
    /// Choose the JPHMM's generation settings (`residual`, `jphmm_innovations`) from the training footage itself: each candidate is fitted on the training frames less their last `validation` fraction, and the one whose generated motion is closest to those validation frames (velocity KS + acceleration KS) is trained on (docs/models.md, *Calibration*). The held-out part is never used; the choice and its scores go in `summary.json`.
    #[arg(long)]
    pub calibrate: bool,
    /// Fraction of the training frames (after the hold-out), at the end of each sequence, that calibration validates on, in (0, 0.5].
    #[arg(long, default_value_t = TrainOptions::DEFAULT_VALIDATION)]
    pub validation: f64,
}

impl Default for TrainOptions {
    fn default() -> Self {
        TrainOptions {
            only: ModelName::paper_models(),
            states: StateCounts::default(),
            space: PathletSpaceOptions::default(),
            hmm: HmmFitOptions::default(),
            jphmm: JphmmOptions::default(),
            residual: Self::DEFAULT_RESIDUAL,
            smoothing_period: None,
            holdout: Self::DEFAULT_HOLDOUT,
            calibrate: false,
            validation: Self::DEFAULT_VALIDATION,
        }
    }
}

impl TrainOptions {
    /// The paper's settings, where it gives one (section 6.2: 80 / 300 /
    /// 200 states, pathlets of 10 samples, 99 % of their variance, the
    /// time column's "comparable" variance, maximum-likelihood Gaussians,
    /// eq. 6's transition-Gaussian density); the rest are this crate's
    /// defaults. It trains on the whole track: the paper holds nothing out.
    /// The `the paper` column of docs/models.md's options table.
    pub fn paper() -> TrainOptions {
        let mut o = TrainOptions::default();
        o.space.pathlet_time_share = 0.0;
        o.space.pathlet_max_dims = 0;
        o.space.pathlet_variance_weight = 0.0;
        o.hmm.covariance_prior = 0.0;
        o.jphmm.jphmm_evidence_weight = 1.0;
        o.jphmm.jphmm_evidence = jphmm::Evidence::Density;
        o.jphmm.jphmm_lookahead = 0;
        o.jphmm.jphmm_prune_unsupported = false;
        o.jphmm.jphmm_innovations = super::innovations::Innovations::Gaussian;
        o.residual = residual::ResidualKind::Independent;
        o.holdout = 0.0;
        o
    }

    /// Default [`StateCounts::jphmm_states`] (the paper: 80).
    pub(crate) const DEFAULT_JPHMM_STATES: usize = 80;
    /// Default [`StateCounts::appearance_hmm_states`] (the paper: 300).
    pub(crate) const DEFAULT_APPEARANCE_HMM_STATES: usize = 300;
    /// Default [`StateCounts::pathlet_hmm_states`] (the paper: 200).
    pub(crate) const DEFAULT_PATHLET_HMM_STATES: usize = 200;
    /// Default [`PathletSpaceOptions::pathlet_length`] (the paper: 10).
    pub(crate) const DEFAULT_PATHLET_LENGTH: usize = crate::pathlet::DEFAULT_LENGTH;
    /// Default [`PathletSpaceOptions::pathlet_variance`] (the paper: 0.99).
    pub(crate) const DEFAULT_PATHLET_VARIANCE: f64 = crate::pathlet::DEFAULT_VARIANCE;
    /// Default [`PathletSpaceOptions::pathlet_time_share`].
    pub(crate) const DEFAULT_PATHLET_TIME_SHARE: f64 = crate::pathlet::DEFAULT_TIME_SHARE;
    /// Default bound [`PathletSpaceOptions::pathlet_max_dims`].
    pub(crate) const DEFAULT_PATHLET_MAX_DIMS: usize = crate::pathlet::DEFAULT_MAX_DIMS;
    /// Default [`PathletSpaceOptions::pathlet_variance_weight`] (0: none).
    pub(crate) const DEFAULT_PATHLET_VARIANCE_WEIGHT: f64 = crate::pathlet::DEFAULT_VARIANCE_WEIGHT;
    /// Default [`TrainOptions::validation`].
    pub(crate) const DEFAULT_VALIDATION: f64 = 0.2;
    /// Default [`TrainOptions::holdout`].
    pub(crate) const DEFAULT_HOLDOUT: f64 = 0.1;
    /// Default [`HmmFitOptions::iters`].
    pub(crate) const DEFAULT_ITERS: usize = 10;
    /// Default [`HmmFitOptions::tol`].
    pub(crate) const DEFAULT_TOL: f64 = 1e-2;
    /// Default [`HmmFitOptions::seed`].
    pub(crate) const DEFAULT_SEED: u64 = 0;
    /// Default [`HmmFitOptions::n_init`] ([`crate::hmm::DEFAULT_N_INIT`]).
    pub const DEFAULT_N_INIT: usize = crate::hmm::DEFAULT_N_INIT;
    /// Default [`JphmmOptions::jphmm_evidence_weight`] (the paper: 1).
    pub(crate) const DEFAULT_JPHMM_EVIDENCE_WEIGHT: f64 = 1.0;
    /// Default [`HmmFitOptions::covariance_prior`] ([`DEFAULT_COVARIANCE_PRIOR`]).
    pub const DEFAULT_COVARIANCE_PRIOR: f64 = DEFAULT_COVARIANCE_PRIOR;
    /// Default [`JphmmOptions::jphmm_innovations`] (the paper: `gaussian`).
    pub(crate) const DEFAULT_JPHMM_INNOVATIONS: super::innovations::Innovations =
        super::innovations::Innovations::Gaussian;
    /// Default [`JphmmOptions::jphmm_prune_unsupported`] (the paper: off).
    pub(crate) const DEFAULT_JPHMM_PRUNE_UNSUPPORTED: bool = false;
    /// Default [`JphmmOptions::jphmm_evidence`] (the paper: `density`;
    /// evidence in docs/models.md, *Tolerant evidence*).
    pub(crate) const DEFAULT_JPHMM_EVIDENCE: jphmm::Evidence = jphmm::Evidence::Tolerant;
    /// Default [`JphmmOptions::jphmm_lookahead`] (the paper: 0).
    pub(crate) const DEFAULT_JPHMM_LOOKAHEAD: usize = 0;
    /// Default [`TrainOptions::residual`] (evidence in docs/models.md,
    /// "The reconstruction residual").
    pub(crate) const DEFAULT_RESIDUAL: residual::ResidualKind = residual::ResidualKind::Independent;

    /// The `[models]` keys an experiment file must give (the experiment's
    /// identity: its sizes, its split and its seed); every other key
    /// defaults as on the command line.
    pub(crate) const REQUIRED_IN_EXPERIMENT: [&'static str; 7] = [
        "jphmm_states",
        "appearance_hmm_states",
        "pathlet_hmm_states",
        "pathlet_length",
        "pathlet_variance",
        "holdout",
        "seed",
    ];

    /// The work units [`super::train_all`] reports to its
    /// [`super::Progress`] in all: each wanted model's own units
    /// ([`super::Fit::work`]) plus, once, each shared part any of them needs
    /// (the pathlet space, the pathlet HMM).
    pub fn work(&self) -> u64 {
        let mut shared: Vec<Shared> = Vec::new();
        let mut w = 0;
        for m in ModelName::ALL {
            if !self.only.contains(&m) {
                continue;
            }
            let mw = m.work(self);
            w += mw.own;
            for s in mw.shared {
                if !shared.contains(s) {
                    shared.push(*s);
                }
            }
        }
        let calibration = self.states.auto().len() as u64
            + if self.calibrate {
                super::calibrate::CANDIDATES.len() as u64
            } else {
                0
            };
        w + shared.iter().map(|s| s.units(self)).sum::<u64>() + calibration
    }

    /// Checks every value; the error names the key and the flag.
    pub fn check(&self) -> Check {
        self.states.check()?;
        self.space.check()?;
        self.hmm.check()?;
        self.jphmm.check()?;
        if let Some(p) = self.smoothing_period {
            if !(p.is_finite() && p >= 2.0) {
                return Err(OptionError::new(
                    "smoothing_period",
                    format!("the smoothing period must be a finite number of points ≥ 2, got {p}"),
                ));
            }
        }
        let h = self.holdout;
        if !(h.is_finite() && (0.0..1.0).contains(&h)) {
            return Err(OptionError::new(
                "holdout",
                format!("the hold-out must be a fraction in [0, 1), got {h}"),
            ));
        }
        let v = self.validation;
        if !(v.is_finite() && v > 0.0 && v <= 0.5) {
            return Err(OptionError::new(
                "validation",
                format!("the validation share must be a fraction in (0, 0.5], got {v}"),
            ));
        }
        Ok(())
    }

    /// The `[models]` keys, in the order of the definitions (every field
    /// but `only`, which is a command-line choice).
    pub fn keys() -> Vec<String> {
        command()
            .get_arguments()
            .map(|a| a.get_id().to_string())
            .filter(|id| id != "only")
            .collect()
    }
}

fn command() -> clap::Command {
    <TrainOptions as clap::Args>::augment_args(clap::Command::new("train"))
}

/// The markdown table of the `[models]` keys and `jphmm train` flags, made
/// from the definitions above (their names, defaults and help), with one
/// column of values per `(title, options)` example (e.g. an experiment
/// file's): the marked region of `experiments/README.md`.
pub fn options_table(examples: &[(&str, &TrainOptions)]) -> String {
    let example_values: Vec<serde_json::Value> = examples
        .iter()
        .map(|(_, o)| serde_json::to_value(o).expect("options serialise"))
        .collect();
    let mut s = String::from("| key | flag | default |");
    for (title, _) in examples {
        s += &format!(" {title} |");
    }
    s += " what it does |\n|---|---|---|";
    s += &"---|".repeat(examples.len());
    s += "---|\n";
    for a in command().get_arguments() {
        let id = a.get_id().as_str();
        if id == "only" {
            continue;
        }
        let default = if matches!(a.get_action(), clap::ArgAction::SetTrue) {
            "`false`".to_string()
        } else {
            let d: Vec<String> = a
                .get_default_values()
                .iter()
                .map(|v| v.to_string_lossy().into_owned())
                .collect();
            if d.is_empty() {
                "absent".to_string()
            } else {
                format!("`{}`", d.join(","))
            }
        };
        let help = a.get_help().map(|h| h.to_string()).unwrap_or_default();
        let required = if TrainOptions::REQUIRED_IN_EXPERIMENT.contains(&id) {
            " (required in a file)"
        } else {
            ""
        };
        let mut cells = String::new();
        for v in &example_values {
            cells += &match &v[id] {
                serde_json::Value::Null => " absent |".to_string(),
                serde_json::Value::String(x) => format!(" `{x}` |"),
                // numbers as the defaults print them (`1`, not `1.0`)
                serde_json::Value::Number(n) if n.is_f64() => {
                    format!(" `{}` |", n.as_f64().unwrap_or(f64::NAN))
                }
                x => format!(" `{x}` |"),
            };
        }
        s += &format!(
            "| `{id}` | `--{}` | {default}{required} |{cells} {} |\n",
            a.get_long().unwrap_or(id),
            help.replace('|', "\\|")
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_are_the_serialised_fields() {
        let v = serde_json::to_value(TrainOptions::default()).unwrap();
        let mut fields: Vec<String> = v.as_object().unwrap().keys().cloned().collect();
        let mut keys = TrainOptions::keys();
        fields.sort();
        keys.sort();
        assert_eq!(fields, keys);
        for k in TrainOptions::REQUIRED_IN_EXPERIMENT {
            assert!(keys.iter().any(|x| x == k), "{k}");
        }
    }

    #[test]
    fn sentinels_decode_in_one_place() {
        let mut s = PathletSpaceOptions::default();
        assert_eq!(s.time_share(), Some(crate::pathlet::DEFAULT_TIME_SHARE));
        assert_eq!(s.max_dims(), Some(crate::pathlet::DEFAULT_MAX_DIMS));
        s.pathlet_time_share = 0.0;
        s.pathlet_max_dims = 0;
        s.pathlet_variance_weight = 0.0;
        assert_eq!(
            (s.time_share(), s.max_dims(), s.variance_weight()),
            (None, None, None)
        );
    }

    #[test]
    fn checks_name_the_key_and_the_flag() {
        let mut o = TrainOptions::default();
        o.space.pathlet_time_share = 1.0;
        let e = o.check().unwrap_err().to_string();
        assert!(
            e.contains("`models.pathlet_time_share`") && e.contains("`--pathlet-time-share`"),
            "{e}"
        );
        let o = TrainOptions {
            validation: 0.9,
            ..Default::default()
        };
        assert_eq!(o.check().unwrap_err().key, "validation");
        assert!(TrainOptions::default().check().is_ok());
    }

    #[test]
    fn state_counts_are_numbers_or_auto() {
        assert_eq!(parse_count("12"), Ok(12));
        assert_eq!(parse_count("auto"), Ok(AUTO_STATES));
        assert!(parse_count("0").unwrap_err().contains("auto"));
        assert!(parse_count("-3").is_err());
        let mut o = TrainOptions::default();
        o.states.pathlet_hmm_states = AUTO_STATES;
        assert_eq!(
            o.states.auto(),
            vec![(ModelName::PathletHmm, "pathlet_hmm_states")]
        );
        let v = serde_json::to_value(&o.states).unwrap();
        assert_eq!(v["pathlet_hmm_states"], "auto");
        assert_eq!(v["jphmm_states"], 80);
        let back: StateCounts = serde_json::from_value(v).unwrap();
        assert_eq!(back, o.states);
        let zero = serde_json::json!({"jphmm_states": 0});
        assert!(serde_json::from_value::<StateCounts>(zero).is_err());
    }
}
