//! The Joint Pathlet HMM (section 5.3).
//!
//! # Training
//! 1. A Gaussian HMM (default 80 states) is fitted by Baum–Welch to the long
//!    pathlets `Λ_{n+1} = [λ_n, λ_{n+1}]` (eq. 4) of all `l` offset sequences:
//!    `p(Λ_{n+1} | q_{n+1}) = N(Λ; μ_{q_{n+1}}, K_{q_{n+1}})` (eq. 7).
//!    **Unsupported states** (not in the paper; off by default, see
//!    [`crate::models::TrainOptions::jphmm_prune_unsupported`]): a state whose
//!    expected number of training long pathlets `Γₖ = Σₙ γₙₖ` is below
//!    `max(τ, 1)·D` — `D = 2m` the long-pathlet dimension, `τ` the covariance
//!    prior per dimension — is made unreachable (transitions into it and its
//!    start probability set to 0, rows renormalised). With fewer than `D`
//!    observations its maximum-likelihood covariance is singular, and with
//!    fewer than `τD` the pooled covariance of the prior outweighs its own
//!    data: it is not a state learned from the behaviour. Left in, such a
//!    state has a broad, nearly pooled covariance, so eq. 6 favours it for
//!    any atypical `λ_n` and a long generated run drifts into it (one state
//!    with 0.1 % of the stationary mass took 20 % of a 2,000 s run). The
//!    occupancies, the threshold and the states removed are kept in the model
//!    file (`state_occupancy`, `min_support`, `pruned_states`). It is off by
//!    default because it trades one defect for another: on the bmvc2003
//!    JPHMM it halves the long-run occupancy drift, but the chain then spends
//!    that time in other broad states whose motion decorrelates faster than
//!    the data's (docs/models.md).
//! 2. Viterbi aligns the training long pathlets to states `q_1, q_2, …`.
//! 3. For every transition `j → k` seen in the alignment, the pathlets `λ_n`
//!    shared by `Λ_n` (state `j`) and `Λ_{n+1}` (state `k`) estimate the
//!    Gaussian `p(λ_n | q_{n+1} = k, q_n = j)` of eq. 6.
//!
//! **Back-off.** A transition with few samples cannot support a full covariance
//! in `m` dimensions, so every transition Gaussian is the posterior-mean
//! estimate under a normal–inverse-Wishart-style prior centred on the marginal
//! `N(m_k, k_kk)` of state `k`'s first block (what the HMM alone says about the
//! pathlet *before* state `k`), with strength `κ = m + 2` pseudo-samples:
//! with `c` samples of mean `x̄` and scatter `S = Σ(x − x̄)(x − x̄)ᵀ`,
//! `μ = (κ m_k + c x̄)/(κ + c)` and
//! `Σ = (κ k_kk + S + κc/(κ+c) (x̄ − m_k)(x̄ − m_k)ᵀ)/(κ + c)`.
//! Few samples give (nearly) the marginal, many give the sample estimate, and
//! `Σ` is always positive definite. A transition with `a_jk > 0` that never
//! occurs in the alignment (`c = 0`) uses the marginal itself.
//!
//! # Generation (the paper's four steps)
//! 1. `q_1 ~ p_∞` (the stationary distribution of `A`, see *The first state*
//!    in [`crate::models`]); draw a long pathlet `Λ ~ N(μ_{q_1}, K_{q_1})`, giving `λ_0, λ_1`.
//! 2. Choose `q_{n+1} = k` with probability ∝ `a_{q_n,k} · p(λ_n | q_{n+1}=k, q_n)`
//!    (eq. 6's numerator; normalised in log space). This is
//!    [`Evidence::Density`]; the default, [`Evidence::Tolerant`], replaces the
//!    density by `exp(−½ max(0, d² − τ))` (not in the paper; see [`Evidence`]).
//! 3. Draw `λ_{n+1}` from state `k`'s long-pathlet Gaussian conditioned on its
//!    first block being `λ_n`: mean `m₂ + k₂₁ k₁₁⁻¹ (λ_n − m₁)` (eq. 10),
//!    covariance `k₂₂ − k₂₁ k₁₁⁻¹ k₂₁ᵀ` (eq. 11 read with the transpose on the
//!    cross block), via [`crate::hmm::Gaussian::conditional`].
//! 4. Repeat from 2; decode the pathlets to points and the points to a track.
//!
//! **Look-ahead resampling** (not in the paper; off by default,
//! [`crate::models::TrainOptions::jphmm_lookahead`] = `M`). Step 3's
//! Gaussian conditional has the same noise whatever comes next, but in the
//! data a `λ_{n+1}` that leads into a tight, long-dwelling state is itself
//! smooth; eq. 6's sharp transition Gaussians then steer the chain away from
//! tight states into broad ones (docs/models.md, "The mechanism"). With
//! `M > 0`, step 3 draws `M` candidates from the conditional and keeps one
//! with probability ∝ `Σ_{k'} a_{k k'} p(λ_{n+1} | q_{n+2}=k', q_{n+1}=k) /
//! N(λ_{n+1}; m₂, k₂₂)`: importance resampling toward the `λ` that state
//! `k`'s successors are seen to start from, relative to the state's own
//! second-block marginal (which that mixture decomposes in the data).
//!
//! Model file fields: `space`, `hmm` (over long pathlets, dimension `2m`),
//! `fit`, `residual` and `residual_var`
//! ([`super::residual::ResidualFields`]), `prior_strength` (κ), `transitions` (list of `{from, to, count,
//! mean, cov}` for the aligned transitions, after shrinkage).

use super::innovations::{Innovations, RadialLaw};
use super::{
    BehaviourModel, Fit, HmmFitInfo, ModelName, Progress, TrainOptions, TrainingInfo, TrainingSet,
};
use crate::error::{Error, Result};
use crate::hmm::{ConditionalGaussian, Gaussian, GaussianHmm};
use crate::pathlet::PathletSpace;
use crate::track::Track;
use nalgebra::{DMatrix, DVector};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A transition Gaussian `p(λ_n | q_{n+1} = to, q_n = from)` as stored.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct TransitionGaussian {
    /// State `q_n`.
    pub from: usize,
    /// State `q_{n+1}`.
    pub to: usize,
    /// Aligned training samples of this transition.
    pub count: usize,
    /// Mean (after shrinkage).
    pub mean: Vec<f64>,
    /// Covariance (after shrinkage), rows.
    pub cov: Vec<Vec<f64>>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
struct Body {
    space: PathletSpace,
    hmm: GaussianHmm,
    fit: HmmFitInfo,
    prior_strength: f64,
    transitions: Vec<TransitionGaussian>,
    /// Exponent `w` of the evidence term of eq. 6 (see
    /// [`crate::models::TrainOptions::jphmm_evidence_weight`]); 1 in files
    /// written before it existed.
    #[serde(default = "one")]
    evidence_weight: f64,
    /// Expected training long pathlets per state, `Γₖ` (empty in files
    /// written before pruning existed).
    #[serde(default)]
    state_occupancy: Vec<f64>,
    /// The occupancy below which a state is unsupported, `max(τ, 1)·2m`
    /// (0: no pruning).
    #[serde(default)]
    min_support: f64,
    /// States made unreachable because `Γₖ < min_support`.
    #[serde(default)]
    pruned_states: Vec<usize>,
    /// Look-ahead candidates per step (0: the paper's single draw; see the
    /// module docs).
    #[serde(default)]
    lookahead: usize,
    /// How eq. 6 weighs the evidence `p(λ_n | q_{n+1}, q_n)` (`density` in
    /// files written before it existed, as they generated).
    #[serde(default)]
    evidence: Evidence,
    #[serde(flatten)]
    residual: super::residual::ResidualFields,
    /// Per-state radial laws of the conditional's innovations
    /// ([`super::innovations`]); empty: the paper's Gaussian innovations.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    radial: Vec<RadialLaw>,
}

fn one() -> f64 {
    1.0
}

/// How step 2 (eq. 6) weighs the evidence of `λ_n` for each successor `k`:
/// `P(q_{n+1} = k) ∝ a_{q_n k} · e^{w·E_k}` with `w` the evidence weight.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Evidence {
    /// The paper: `E_k = ln p(λ_n | q_{n+1} = k, q_n)`, the transition
    /// Gaussian's log-density.
    #[default]
    Density,
    /// `E_k = −½ max(0, d²_k − τ)`, with `d²_k` the squared Mahalanobis
    /// distance of `λ_n` under the transition Gaussian and
    /// `τ = m + EVIDENCE_TOLERANCE_SIGMAS·√(2m)` (not in the paper). Every
    /// successor under whose transition Gaussian `λ_n` lies within `τ` is as
    /// plausible as its transition probability says; beyond, the evidence
    /// falls as the Gaussian's does. The density's normaliser is left out:
    /// with it a broad (large-determinant) state explains every slightly
    /// atypical `λ_n` better than a tight one, and the chain collapses onto
    /// broad states that never hold still (docs/models.md, *Tolerant
    /// evidence*).
    Tolerant,
}

/// The width of [`Evidence::Tolerant`]'s window, in standard deviations of
/// `χ²_m` above its mean `m` (docs/models.md, *Tolerant evidence*).
pub(crate) const EVIDENCE_TOLERANCE_SIGMAS: f64 = 32.0;

impl Evidence {
    /// The file and command-line spelling.
    pub const fn as_str(self) -> &'static str {
        match self {
            Evidence::Density => "density",
            Evidence::Tolerant => "tolerant",
        }
    }

    /// Parses `density` or `tolerant`.
    pub fn parse(s: &str) -> Result<Evidence> {
        match s {
            "density" => Ok(Evidence::Density),
            "tolerant" => Ok(Evidence::Tolerant),
            other => Err(Error::invalid(format!(
                "unknown JPHMM evidence `{other}`: expected `density` (the paper) or `tolerant`"
            ))),
        }
    }
}

impl std::fmt::Display for Evidence {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

impl std::str::FromStr for Evidence {
    type Err = Error;
    fn from_str(s: &str) -> Result<Evidence> {
        Evidence::parse(s)
    }
}

/// One possible successor of a state in generation.
#[derive(Debug, Clone)]
struct Successor {
    to: usize,
    log_a: f64,
    /// Index into `Jphmm::gauss` of `p(λ_n | to, from)`.
    g: usize,
}

/// Output of [`Jphmm::generate_pathlets`].
#[derive(Debug, Clone)]
pub struct Generated {
    /// Pathlet coordinates, one `m`-vector per pathlet.
    pub lambdas: Vec<f64>,
    /// State of each pathlet.
    pub states: Vec<usize>,
    /// The pathlets' points, concatenated (`l` per pathlet).
    pub points: Vec<f64>,
}

/// A trained Joint Pathlet HMM.
#[derive(Debug, Clone)]
pub struct Jphmm {
    training: TrainingInfo,
    body: Body,
    /// Long-pathlet Gaussians (first step).
    start: Vec<Gaussian>,
    /// `p(λ_{n+1} | λ_n, q_{n+1} = k)` per state (eqs. 10–11).
    cond: Vec<ConditionalGaussian>,
    /// Transition Gaussians (aligned ones, then one marginal per state).
    gauss: Vec<Gaussian>,
    /// Log-density of each of `gauss` at its mean: `d² = 2(top − ln p)`.
    gauss_top: Vec<f64>,
    succ: Vec<Vec<Successor>>,
    /// Marginal of each state's second block, and its log-density at the mean.
    second: Vec<(Gaussian, f64)>,
    /// First-state distribution of generation: the stationary distribution of
    /// `A` (see *The first state* in [`crate::models`]).
    first: Vec<f64>,
    residual: super::residual::Residual,
}

/// Draws of `λ_{n+1}` tried before keeping the most typical one (see
/// [`TYPICAL_D2_SIGMAS`]).
pub(crate) const MAX_DRAWS: usize = 20;
/// Stability guard (not in the paper): a draw of `λ_{n+1}` is accepted when its
/// squared Mahalanobis distance under the marginal `N(m₂, k₂₂)` of the chosen
/// state's second block is at most `m + TYPICAL_D2_SIGMAS·√(2m)` (about the
/// 99.9 % point of χ²_m); otherwise it is redrawn, up to [`MAX_DRAWS`] times, and
/// the most typical draw is kept. If even that is beyond
/// `m + RESTART_D2_SIGMAS·√(2m)`, `λ_{n+1}` is drawn from the marginal instead
/// (a restart, which breaks continuity once). Without it a chain of conditionals whose gain
/// extrapolates can run away from the training data.
pub(crate) const TYPICAL_D2_SIGMAS: f64 = 4.0;
/// See [`TYPICAL_D2_SIGMAS`]: the distance beyond which generation restarts
/// from the state's marginal.
pub(crate) const RESTART_D2_SIGMAS: f64 = 12.0;

/// Count, sum and sum of outer products of a transition's pathlets.
type Moments = (usize, DVector<f64>, DMatrix<f64>);

/// Per-state radial laws of the whitened innovations
/// `‖L_k⁻¹(λ_{n+1} − μ₂|₁(λ_n))‖` of the training long pathlets, each under the
/// conditional of its Viterbi state `k` ([`super::innovations`]).
fn innovation_laws(
    hmm: &GaussianHmm,
    long: &crate::hmm::SeqSet,
    path: &[usize],
    m: usize,
) -> Result<Vec<RadialLaw>> {
    let cond = (0..hmm.n_states())
        .map(|k| hmm.state_gaussian(k).conditional(0..m))
        .collect::<Result<Vec<_>>>()?;
    let samples: Vec<(usize, f64)> = (0..long.len())
        .map(|n| {
            let row = long.row(n);
            let k = path[n];
            let mean = cond[k].mean_given(&row[..m]);
            let z = cond[k].whiten(&row[m..], &mean);
            (k, z.iter().map(|v| v * v).sum::<f64>().sqrt())
        })
        .collect();
    super::innovations::fit_laws(hmm.n_states(), &samples)
}

fn to_matrix(rows: &[Vec<f64>]) -> DMatrix<f64> {
    let d = rows.len();
    DMatrix::from_fn(d, d, |i, j| rows[i][j])
}

impl Fit for Jphmm {
    const NAME: ModelName = ModelName::Jphmm;
    fn load(path: &Path) -> Result<Jphmm> {
        Jphmm::load(path)
    }
    /// The shared pathlet space, one unit per EM iteration, one for the
    /// alignment and transition Gaussians.
    fn work(opts: &TrainOptions) -> super::Work {
        super::Work {
            own: opts.hmm.iters.max(1) as u64 + 1,
            shared: &[super::Shared::PathletSpace],
        }
    }
    /// HMM on the long pathlets of the shared pathlet space, Viterbi
    /// alignment, transition Gaussians (the last one unit of progress).
    fn fit(data: &TrainingSet, opts: &TrainOptions, progress: Progress) -> Result<Jphmm> {
        let (space, points) = data.space(opts, progress)?;
        let residual = data.residual(opts, progress)?.clone();
        let lengths = data.point_lengths();
        let m = Self::fit_in_space(
            space,
            (points, &lengths),
            data.info.clone(),
            opts,
            residual,
            progress,
        )?;
        progress(1);
        Ok(m)
    }
}

impl Jphmm {
    /// Trains on the training points of an existing pathlet space (and the
    /// number of points of each segment: no long pathlet spans two).
    fn fit_in_space(
        space: &PathletSpace,
        (points, lengths): (&[f64], &[usize]),
        training: TrainingInfo,
        opts: &TrainOptions,
        residual: super::residual::Residual,
        progress: Progress,
    ) -> Result<Jphmm> {
        opts.check()?;
        let long = space.pathlets_in(points, lengths, true, 2).long();
        if long.is_empty() {
            return Err(Error::invalid(
                "jphmm: the track is too short to form long pathlets",
            ));
        }
        let (mut hmm, fit) = super::fit_hmm(
            ModelName::Jphmm,
            &long,
            opts.states.jphmm_states,
            opts,
            progress,
        )?;
        let s = long.view();
        let state_occupancy = hmm.state_occupancy(&s)?;
        let (min_support, pruned_states) = if opts.jphmm.jphmm_prune_unsupported {
            let min = opts.hmm.covariance_prior.max(1.0) * long.dim as f64;
            let pruned: Vec<usize> = (0..hmm.n_states())
                .filter(|&k| state_occupancy[k] < min)
                .collect();
            // a track too short to support any state keeps them all
            if pruned.len() < hmm.n_states() {
                hmm.make_unreachable(&pruned)?;
                (min, pruned)
            } else {
                (min, Vec::new())
            }
        } else {
            (0.0, Vec::new())
        };
        let (_, path) = hmm.decode(&s)?;
        let m = space.dim();
        // per aligned transition: count, sum, sum of outer products of λ_n
        let mut acc: BTreeMap<(usize, usize), Moments> = BTreeMap::new();
        for (start, &len) in long.starts().iter().zip(&long.lengths) {
            for n in *start..start + len - 1 {
                let (j, k) = (path[n], path[n + 1]);
                let lam = DVector::from_column_slice(&long.row(n)[m..]);
                let e = acc
                    .entry((j, k))
                    .or_insert_with(|| (0, DVector::zeros(m), DMatrix::zeros(m, m)));
                e.0 += 1;
                e.1 += &lam;
                e.2.ger(1.0, &lam, &lam, 1.0);
            }
        }
        let radial = match opts.jphmm.jphmm_innovations {
            Innovations::Gaussian => Vec::new(),
            Innovations::Empirical => innovation_laws(&hmm, &long, &path, m)?,
        };
        let kappa = m as f64 + 2.0;
        let mut transitions = Vec::with_capacity(acc.len());
        for ((j, k), (c, sum, outer)) in acc {
            let prior = hmm.state_gaussian(k).marginal(0..m)?;
            let mu0 = DVector::from_column_slice(prior.mean());
            let cf = c as f64;
            let xbar = &sum / cf;
            let scatter = &outer - &xbar * xbar.transpose() * cf;
            let dm = &xbar - &mu0;
            let mean = (&mu0 * kappa + &xbar * cf) / (kappa + cf);
            let mut cov = (prior.cov() * kappa
                + scatter
                + &dm * dm.transpose() * (kappa * cf / (kappa + cf)))
                / (kappa + cf);
            cov = (&cov + cov.transpose()) * 0.5;
            transitions.push(TransitionGaussian {
                from: j,
                to: k,
                count: c,
                mean: mean.iter().copied().collect(),
                cov: (0..m)
                    .map(|r| cov.row(r).iter().copied().collect())
                    .collect(),
            });
        }
        Self::assemble(
            training,
            Body {
                space: space.clone(),
                hmm,
                fit,
                prior_strength: kappa,
                transitions,
                evidence_weight: opts.jphmm.jphmm_evidence_weight,
                state_occupancy,
                min_support,
                pruned_states,
                lookahead: opts.jphmm.jphmm_lookahead,
                evidence: opts.jphmm.jphmm_evidence,
                residual: super::residual::ResidualFields::from_residual(&residual),
                radial,
            },
        )
    }

    fn assemble(training: TrainingInfo, body: Body) -> Result<Jphmm> {
        let w = body.evidence_weight;
        if !(w.is_finite() && w >= 0.0) {
            return Err(Error::invalid(format!(
                "evidence_weight must be a finite number ≥ 0, got {w}"
            )));
        }
        let hmm = &body.hmm;
        let k = hmm.n_states();
        let m = body.space.dim();
        let start: Vec<Gaussian> = (0..k).map(|s| hmm.state_gaussian(s)).collect();
        let cond = start
            .iter()
            .map(|g| g.conditional(0..m))
            .collect::<Result<Vec<_>>>()?;
        let mut gauss = Vec::with_capacity(body.transitions.len() + k);
        let mut index = BTreeMap::new();
        for (i, t) in body.transitions.iter().enumerate() {
            if t.from >= k
                || t.to >= k
                || t.mean.len() != m
                || t.cov.len() != m
                || t.cov.iter().any(|r| r.len() != m)
            {
                return Err(Error::invalid(format!(
                    "transition {i} ({} → {}) has the wrong shape",
                    t.from, t.to
                )));
            }
            gauss.push(
                Gaussian::new(t.mean.clone(), to_matrix(&t.cov)).map_err(|e| {
                    Error::invalid(format!("transition {} → {}: {e}", t.from, t.to))
                })?,
            );
            index.insert((t.from, t.to), i);
        }
        let base = gauss.len();
        for g in &start {
            gauss.push(g.marginal(0..m)?);
        }
        let gauss_top = gauss.iter().map(|g| g.log_pdf(g.mean())).collect();
        let succ = (0..k)
            .map(|j| {
                (0..k)
                    .filter(|&t| hmm.transmat[j][t] > 0.0)
                    .map(|t| Successor {
                        to: t,
                        log_a: hmm.transmat[j][t].ln(),
                        g: index.get(&(j, t)).copied().unwrap_or(base + t),
                    })
                    .collect()
            })
            .collect();
        let second = start
            .iter()
            .map(|g| {
                let s = g.marginal(m..2 * m)?;
                let top = s.log_pdf(s.mean());
                Ok((s, top))
            })
            .collect::<Result<Vec<_>>>()?;
        if !(body.radial.is_empty() || body.radial.len() == k) {
            return Err(Error::invalid(format!(
                "jphmm: {} radial laws for {k} states",
                body.radial.len()
            )));
        }
        for law in &body.radial {
            law.check()?;
        }
        let first = body.hmm.stationary_distribution();
        let residual = body.residual.to_residual(body.space.dims())?;
        Ok(Jphmm {
            residual,
            training,
            body,
            start,
            cond,
            gauss,
            gauss_top,
            succ,
            second,
            first,
        })
    }

    /// Reads a model file.
    pub fn load(path: &Path) -> Result<Jphmm> {
        let (training, body): (TrainingInfo, Body) =
            super::read_model_file(path, ModelName::Jphmm)?;
        body.space
            .validate()
            .map_err(|e| Error::parse(path, e.to_string()))?;
        super::check_hmm(path, &body.hmm, 2 * body.space.dim(), "hmm")?;
        Self::assemble(training, body).map_err(|e| Error::parse(path, e.to_string()))
    }

    /// The fitted long-pathlet HMM.
    pub fn hmm(&self) -> &GaussianHmm {
        &self.body.hmm
    }
    /// The pathlet space.
    pub fn space(&self) -> &PathletSpace {
        &self.body.space
    }
    /// The reconstruction residual generation adds back.
    pub fn residual(&self) -> &super::residual::Residual {
        &self.residual
    }
    /// The aligned transition Gaussians.
    pub fn transitions(&self) -> &[TransitionGaussian] {
        &self.body.transitions
    }
    /// The shrinkage strength κ of the back-off.
    pub fn prior_strength(&self) -> f64 {
        self.body.prior_strength
    }
    /// Expected training long pathlets per state, `Γₖ` (empty for files
    /// written before pruning existed).
    pub fn state_occupancy(&self) -> &[f64] {
        &self.body.state_occupancy
    }
    /// The occupancy below which a state was made unreachable (0: no pruning).
    pub fn min_support(&self) -> f64 {
        self.body.min_support
    }
    /// The states made unreachable for want of support (see the module docs).
    pub fn pruned_states(&self) -> &[usize] {
        &self.body.pruned_states
    }
    /// The exponent `w` of eq. 6's evidence term (1: the paper).
    pub fn evidence_weight(&self) -> f64 {
        self.body.evidence_weight
    }

    /// Look-ahead candidates per step (0: the paper).
    pub fn lookahead(&self) -> usize {
        self.body.lookahead
    }

    /// Log look-ahead weight of a candidate `λ_{n+1}` drawn for state `k`:
    /// `ln Σ_{k'} a_{kk'} p(λ | k', k) − ln N(λ; m₂, k₂₂)`.
    /// `terms` (the per-successor terms) and `buf` are scratch.
    fn lookahead_weight(
        &self,
        k: usize,
        cand: &[f64],
        terms: &mut Vec<f64>,
        buf: &mut Vec<f64>,
    ) -> f64 {
        terms.clear();
        for s in &self.succ[k] {
            terms.push(s.log_a + self.gauss[s.g].log_pdf_with(cand, buf));
        }
        crate::hmm::log_sum_exp(terms) - self.second[k].0.log_pdf_with(cand, buf)
    }

    /// `w · E_k` for successor `k = s.to` (see [`Evidence`]); exactly 0 when
    /// `w = 0`.
    fn evidence(&self, s: &Successor, lambda: &[f64]) -> f64 {
        let w = self.body.evidence_weight;
        if w == 0.0 {
            return 0.0;
        }
        let log_p = self.gauss[s.g].log_pdf(lambda);
        match self.body.evidence {
            Evidence::Density => w * log_p,
            Evidence::Tolerant => {
                let m = lambda.len() as f64;
                let tau = m + EVIDENCE_TOLERANCE_SIGMAS * (2.0 * m).sqrt();
                let d2 = 2.0 * (self.gauss_top[s.g] - log_p);
                -0.5 * w * (d2 - tau).max(0.0)
            }
        }
    }

    /// How eq. 6 weighs the evidence (stored in the model file).
    pub fn evidence_kind(&self) -> Evidence {
        self.body.evidence
    }

    /// `p(λ_{n+1} | λ_n, q_{n+1} = k)` (eqs. 10–11).
    pub fn state_conditional(&self, k: usize) -> &ConditionalGaussian {
        &self.cond[k]
    }

    /// Eq. 6: the normalised probabilities `P(q_{n+1} = k | λ_n, q_n = j)` over
    /// the successors of `j`, as `(k, probability)` pairs:
    /// `∝ a_{jk} · p(λ_n | q_{n+1} = k, q_n = j)^w` with the model's
    /// [`Self::evidence_weight`] `w` (the paper: `w = 1`).
    pub fn transition_probabilities(&self, j: usize, lambda: &[f64]) -> Vec<(usize, f64)> {
        let lw: Vec<f64> = self.succ[j]
            .iter()
            .map(|s| s.log_a + self.evidence(s, lambda))
            .collect();
        let lse = crate::hmm::log_sum_exp(&lw);
        self.succ[j]
            .iter()
            .zip(lw)
            .map(|(s, v)| (s.to, (v - lse).exp()))
            .collect()
    }

    /// One draw of eq. 11 about the conditional mean `mean` of state `k`,
    /// with the model's innovations ([`super::innovations`]).
    fn draw(&self, k: usize, mean: &[f64], rng: &mut ChaCha8Rng) -> Vec<f64> {
        match self.body.radial.get(k) {
            Some(law) => self.cond[k].colour(mean, &law.sample(mean.len(), rng)),
            None => self.cond[k].sample_around(mean, rng),
        }
    }

    /// The same fitted HMM with another residual model and innovation law
    /// (calibration's candidates, [`super::calibrate`]). Empirical
    /// innovations need the radial laws of a model fitted with them.
    pub(crate) fn with_generation(
        &self,
        residual: super::residual::Residual,
        innovations: Innovations,
    ) -> Result<Jphmm> {
        let mut body = self.body.clone();
        body.residual = super::residual::ResidualFields::from_residual(&residual);
        match innovations {
            Innovations::Gaussian => body.radial.clear(),
            Innovations::Empirical if body.radial.is_empty() => {
                return Err(Error::invalid(
                    "jphmm: empirical innovations need a model fitted with them",
                ))
            }
            Innovations::Empirical => {}
        }
        Self::assemble(self.training.clone(), body)
    }

    /// How the conditional draw's innovations are drawn.
    pub fn innovations(&self) -> Innovations {
        if self.body.radial.is_empty() {
            Innovations::Gaussian
        } else {
            Innovations::Empirical
        }
    }

    /// Draws pathlets for at least `seconds` of behaviour: returns the
    /// pathlets (`n × m`, row-major), the state of each pathlet (the first two
    /// come from the first long pathlet and share `q_1`) and their points
    /// (`n·l × (D+1)`).
    pub fn generate_pathlets(&self, seconds: f64, seed: u64) -> Result<Generated> {
        super::check_seconds(seconds)?;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let space = &self.body.space;
        let m = space.dim();
        let mut lambdas: Vec<f64> = Vec::new();
        let mut states = Vec::new();
        let mut q = 0usize;
        let mut w = Vec::with_capacity(self.start.len());
        let mut scratch = Vec::with_capacity(self.start.len());
        let mut buf = Vec::with_capacity(m);
        let points = super::generate_points(space, seconds, Some((&self.residual, seed)), |out| {
            if states.is_empty() {
                q = super::draw(&self.first, &mut rng);
                let big = self.start[q].sample(&mut rng);
                space.decode_into(&big[..m], out);
                space.decode_into(&big[m..], out);
                lambdas.extend_from_slice(&big);
                states.extend([q, q]);
                return Ok(());
            }
            let prev = &lambdas[lambdas.len() - m..];
            let succ = &self.succ[q];
            w.clear();
            w.extend(succ.iter().map(|s| s.log_a + self.evidence(s, prev)));
            let Some(pick) = super::draw_log(&mut w, &mut rng) else {
                return Err(Error::invalid(
                    "jphmm: no successor state can follow the current pathlet",
                ));
            };
            let k = succ[pick].to;
            let limit = m as f64 + TYPICAL_D2_SIGMAS * (2.0 * m as f64).sqrt();
            let (sg, top) = &self.second[k];
            // eq. 10's mean is shared by every draw below
            let mean = self.cond[k].mean_given(prev);
            let mut best: Option<(f64, Vec<f64>)> = None;
            for _ in 0..MAX_DRAWS {
                let cand = self.draw(k, &mean, &mut rng);
                let d2 = 2.0 * (top - sg.log_pdf(&cand));
                if best.as_ref().map_or(true, |b| d2 < b.0) {
                    best = Some((d2, cand));
                }
                if d2 <= limit {
                    break;
                }
            }
            let (d2, mut next) = best.expect("at least one draw");
            if d2 > m as f64 + RESTART_D2_SIGMAS * (2.0 * m as f64).sqrt() {
                // the conditional has left the state's support: restart from its marginal
                next = sg.sample(&mut rng);
            } else if self.body.lookahead > 1 {
                let mut cands = vec![next];
                for _ in 1..self.body.lookahead {
                    cands.push(self.draw(k, &mean, &mut rng));
                }
                let mut lw: Vec<f64> = cands
                    .iter()
                    .map(|c| self.lookahead_weight(k, c, &mut scratch, &mut buf))
                    .collect();
                let pick = super::draw_log(&mut lw, &mut rng).unwrap_or(0);
                next = cands.swap_remove(pick);
            }
            space.decode_into(&next, out);
            lambdas.extend_from_slice(&next);
            states.push(k);
            q = k;
            Ok(())
        })?;
        Ok(Generated {
            lambdas,
            states,
            points,
        })
    }

    /// [`BehaviourModel::generate`] together with the state of each pathlet
    /// behind the track (as in [`Jphmm::generate_pathlets`]), from one run.
    pub(crate) fn generate_with_states(
        &self,
        seconds: f64,
        seed: u64,
    ) -> Result<(Track, Vec<usize>)> {
        let frames = super::check_seconds(seconds)?;
        let g = self.generate_pathlets(seconds, seed)?;
        let track = super::finish_track(
            &self.body.space,
            &g.points,
            frames,
            self.name(),
            seed,
            Some(&self.residual),
        )?;
        Ok((track, g.states))
    }
}

impl BehaviourModel for Jphmm {
    fn name(&self) -> ModelName {
        ModelName::Jphmm
    }
    fn training(&self) -> &TrainingInfo {
        &self.training
    }
    fn generate(&self, seconds: f64, seed: u64) -> Result<Track> {
        Ok(self.generate_with_states(seconds, seed)?.0)
    }
    fn save(&self, dir: &Path) -> Result<Vec<PathBuf>> {
        let p = dir.join(self.name().file_name());
        super::write_model_file(&p, self.name(), &self.training, &self.body)?;
        Ok(vec![p])
    }
    fn summary(&self) -> serde_json::Value {
        let counts: Vec<usize> = self.body.transitions.iter().map(|t| t.count).collect();
        serde_json::json!({
            "file": self.name().file_name(),
            "states": self.body.hmm.n_states(),
            "dim": self.body.hmm.dim(),
            "pathlet_dim": self.body.space.dim(),
            "aligned_transitions": counts.len(),
            "evidence_weight": self.body.evidence_weight,
            "lookahead": self.body.lookahead,
            "evidence": self.body.evidence.as_str(),
            "residual": self.residual.kind(),
            "min_support": self.body.min_support,
            "pruned_states": self.body.pruned_states,
            "transitions_below_dim_samples": counts.iter().filter(|&&c| c < self.body.space.dim()).count(),
            "prior_strength": self.body.prior_strength,
            "innovations": self.innovations().as_str(),
            "fit": self.body.fit,
        })
    }
}
