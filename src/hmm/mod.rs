//! The Gaussian HMM engine (paper section 5.2): full-covariance Gaussian
//! hidden Markov models trained by Baum–Welch over several sequences, with
//! forward log-likelihoods, Viterbi decoding, posteriors and sampling, plus the
//! block marginal and conditional Gaussians the JPHMM is built on
//! ([`Gaussian::marginal`], [`Gaussian::conditional`], paper eqs. 8–11).
//!
//! * [`gaussian`]: densities via Cholesky factors, marginals, conditionals.
//! * `emission`: the batched `N × K` log-density kernel (GEMMs on blocks).
//! * `forward_backward`: scaled forward–backward (log-space fallback), Viterbi.
//! * `kmeans`: seeded greedy k-means++ / Lloyd initialisation with restarts.
//! * `em`: Baum–Welch.
//! * `synthetic`: random ground-truth HMMs and data sampled from them.
//! * `io`: model JSON (hmmlearn's key names), data CSV and lengths files.
//!
//! The model file format (`MODEL.json`, version 1) is documented in
//! `docs/hmm.md`: `{"startprob": [K], "transmat": [[K]], "means": [[D]],
//! "covars": [[[D]]], "format": "jphmm-gaussian-hmm", "version": 1,
//! "covariance_type": "full", "n_states": K, "n_features": D}` — loadable by
//! hmmlearn users as `GaussianHMM(covariance_type="full")` attributes.

mod dense;
mod em;
pub(crate) mod emission;
mod forward_backward;
pub mod gaussian;
pub mod io;
mod kmeans;
mod synthetic;

pub use emission::nominal_flops_per_iteration;
pub use gaussian::{ConditionalGaussian, Gaussian};
pub use io::{read_data, read_lengths, read_sequences};
pub use synthetic::{random_ground_truth, sample_sequences};

pub(crate) use dense::log_sum_exp;

use crate::error::{Error, OptionError, Result};
use emission::Compiled;
use nalgebra::DMatrix;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;

/// Several observation sequences, concatenated row-major
/// (`sum(lengths) × dim`): sequence `s` is the `lengths[s]` rows after the
/// first `lengths[..s].sum()`. The borrowed form of [`SeqSet`].
#[derive(Clone, Copy, Debug)]
pub struct Sequences<'a> {
    /// Row-major observations.
    pub data: &'a [f64],
    /// Dimension `D` of one observation.
    pub dim: usize,
    /// Length of each sequence (all positive, summing to the number of rows).
    pub lengths: &'a [usize],
}

impl<'a> Sequences<'a> {
    /// Number of observations `N`.
    pub fn n_obs(&self) -> usize {
        self.lengths.iter().sum()
    }

    /// Checks shapes: positive dimension and lengths, lengths summing to the
    /// row count, finite values.
    pub fn check(&self) -> Result<()> {
        if self.dim == 0 {
            return Err(Error::invalid(
                "observations must have at least one dimension",
            ));
        }
        if self.data.len() % self.dim != 0 {
            return Err(Error::invalid(format!(
                "{} values do not form rows of {} numbers",
                self.data.len(),
                self.dim
            )));
        }
        let rows = self.data.len() / self.dim;
        if rows == 0 || self.lengths.is_empty() {
            return Err(Error::invalid("no observations"));
        }
        if let Some(i) = self.lengths.iter().position(|&l| l == 0) {
            return Err(Error::invalid(format!("sequence length {} is 0", i + 1)));
        }
        let total = self.n_obs();
        if total != rows {
            return Err(Error::invalid(format!(
                "sequence lengths sum to {total} but there are {rows} observations"
            )));
        }
        if let Some(i) = self.data.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(format!(
                "observation {} contains NaN or infinity",
                i / self.dim + 1
            )));
        }
        Ok(())
    }

    /// Row ranges (start, len) of the sequences.
    pub(crate) fn spans(&self) -> Vec<(usize, usize)> {
        let mut s = 0;
        self.lengths
            .iter()
            .map(|&l| {
                let r = (s, l);
                s += l;
                r
            })
            .collect()
    }
}

/// Owned sequences of vectors sharing one dimension, stored back to back:
/// observations read from a file, pathlets, long pathlets or points.
/// [`SeqSet::view`] borrows them as the [`Sequences`] every HMM routine takes.
#[derive(Debug, Clone, PartialEq)]
pub struct SeqSet {
    /// Row-major vectors of all sequences, one after another.
    pub data: Vec<f64>,
    /// Dimension of each vector.
    pub dim: usize,
    /// Number of vectors in each sequence.
    pub lengths: Vec<usize>,
}

impl SeqSet {
    /// The sequences as the borrowed [`Sequences`] the HMM routines take.
    pub fn view(&self) -> Sequences<'_> {
        Sequences {
            data: &self.data,
            dim: self.dim,
            lengths: &self.lengths,
        }
    }
    /// Total number of vectors.
    pub fn len(&self) -> usize {
        self.lengths.iter().sum()
    }
    /// True when there are no vectors.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// Vector `i` (counting across sequences).
    pub fn row(&self, i: usize) -> &[f64] {
        &self.data[i * self.dim..(i + 1) * self.dim]
    }
    /// Offsets (in vectors) of the start of each sequence.
    pub fn starts(&self) -> Vec<usize> {
        let mut s = Vec::with_capacity(self.lengths.len());
        let mut acc = 0;
        for &l in &self.lengths {
            s.push(acc);
            acc += l;
        }
        s
    }
    /// Long vectors `[v_{n}, v_{n+1}]` of consecutive vectors in each sequence
    /// (eq. 4); a sequence of length L gives L − 1, sequences of length 1 none.
    pub fn long(&self) -> SeqSet {
        let mut data = Vec::with_capacity(2 * self.data.len());
        let mut lengths = Vec::new();
        for (s, &l) in self.starts().iter().zip(&self.lengths) {
            if l < 2 {
                continue;
            }
            for i in *s..s + l - 1 {
                data.extend_from_slice(self.row(i));
                data.extend_from_slice(self.row(i + 1));
            }
            lengths.push(l - 1);
        }
        SeqSet {
            data,
            dim: 2 * self.dim,
            lengths,
        }
    }
}

/// Options of [`GaussianHmm::fit`]; also `jphmm hmm fit`'s flags (each
/// field's first paragraph is its `--help` line), with one check
/// ([`FitOptions::check`]).
#[derive(Clone, Debug, clap::Args)]
pub struct FitOptions {
    /// Number of hidden states K.
    #[arg(long = "states", value_name = "STATES")]
    pub n_states: usize,
    /// Maximum number of EM iterations.
    #[arg(long = "iters", value_name = "ITERS", default_value_t = FitOptions::DEFAULT_N_ITER)]
    pub n_iter: usize,
    /// Convergence threshold on the log-likelihood gain per iteration.
    ///
    /// EM stops when the log-likelihood gains less than this in one iteration.
    #[arg(long, default_value_t = FitOptions::DEFAULT_TOL, long_help = None)]
    pub tol: f64,
    /// Added to the diagonal of every covariance (floor).
    #[arg(long, default_value_t = FitOptions::DEFAULT_MIN_COVAR)]
    pub min_covar: f64,
    /// Shrinkage of each state's covariance toward the pooled within-state covariance, in pseudo-observations (0: maximum likelihood, as hmmlearn).
    ///
    /// The strength `τ ≥ 0` of the shrinkage in the M-step (regularised
    /// discriminant analysis, Friedman 1989; see the `em` module docs).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true, long_help = None)]
    pub covariance_prior: f64,
    /// Seed of the k-means++ initialisation.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Restarts of the k-means initialisation (greedy k-means++ and Lloyd iterations); the lowest inertia is kept.
    ///
    /// The centres of lowest inertia become the initial means
    /// (scikit-learn's `n_init`). At least 1; default [`DEFAULT_N_INIT`].
    #[arg(long, default_value_t = DEFAULT_N_INIT, long_help = None)]
    pub n_init: usize,
}

impl FitOptions {
    /// Default [`FitOptions::n_iter`] (hmmlearn's).
    pub const DEFAULT_N_ITER: usize = 20;
    /// Default [`FitOptions::tol`] (hmmlearn's).
    pub const DEFAULT_TOL: f64 = 1e-2;
    /// Default [`FitOptions::min_covar`].
    pub const DEFAULT_MIN_COVAR: f64 = 1e-3;

    /// At least one state and one k-means restart; `tol`, `covariance_prior`
    /// and `min_covar` finite and ≥ 0. The error names the field and its
    /// `jphmm hmm fit` flag.
    pub fn check(&self) -> std::result::Result<(), OptionError> {
        if self.n_states == 0 {
            return Err(OptionError::flag(
                "states",
                "the number of states (n_states) must be at least 1",
            ));
        }
        if self.n_init == 0 {
            return Err(OptionError::flag(
                "n-init",
                "the number of k-means restarts (n_init) must be at least 1",
            ));
        }
        for (flag, field, v) in [
            ("tol", "tol", self.tol),
            (
                "covariance-prior",
                "covariance_prior",
                self.covariance_prior,
            ),
            ("min-covar", "min_covar", self.min_covar),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(OptionError::flag(
                    flag,
                    format!("{field} must be finite and ≥ 0, got {v}"),
                ));
            }
        }
        Ok(())
    }
}

/// Default [`FitOptions::n_init`]: 5 restarts. On 6-state, 8-dimensional
/// problems of 6,000 observations from random ground truths (three of them,
/// 20 seeds each, 50 iterations; `benches/hmm_init_vs_hmmlearn.sh`), 5
/// restarts reach the best held-out optimum in 60 of 60 fits, 3 in 58, 1 in
/// 42, and hmmlearn (10 restarts of scikit-learn's k-means) in 57. Each
/// restart costs one seeding and one Lloyd run, so 5 halves the cost of 10
/// at no loss on this measure.
pub const DEFAULT_N_INIT: usize = 5;

impl Default for FitOptions {
    /// 8 states, 20 iterations, `tol` 1e-2 (hmmlearn's defaults), `min_covar` 1e-3,
    /// no covariance prior, seed 0, [`DEFAULT_N_INIT`] k-means restarts.
    fn default() -> Self {
        FitOptions {
            n_states: 8,
            n_iter: Self::DEFAULT_N_ITER,
            tol: Self::DEFAULT_TOL,
            min_covar: Self::DEFAULT_MIN_COVAR,
            covariance_prior: 0.0,
            seed: 0,
            n_init: DEFAULT_N_INIT,
        }
    }
}

/// What happened during [`GaussianHmm::fit`].
#[derive(Clone, Debug, serde::Serialize)]
pub struct FitReport {
    /// Training log-likelihood computed in each iteration's E-step, i.e. of the
    /// parameters *before* that iteration's M-step (hmmlearn's convention).
    pub log_likelihoods: Vec<f64>,
    /// EM iterations run (each an E-step and an M-step).
    pub iterations: usize,
    /// Whether the gain fell below `tol` before `n_iter` iterations.
    pub converged: bool,
    /// Wall-clock seconds of the whole fit, initialisation included.
    pub seconds: f64,
    /// Wall-clock seconds of the k-means initialisation alone.
    pub init_seconds: f64,
    /// Inertia `Σₙ minₖ ‖xₙ − cₖ‖²` of the k-means centres kept as the
    /// initial means (the lowest over the restarts).
    pub init_inertia: f64,
}

/// A Gaussian HMM with full covariances, in hmmlearn's parameterisation.
///
/// The fields are public for inspection and for building models by hand; call
/// [`GaussianHmm::validate`] after changing them (every method that evaluates
/// the model factorises the covariances afresh and fails on a bad one).
#[derive(Clone, Debug, serde::Serialize, serde::Deserialize)]
pub struct GaussianHmm {
    /// `πₖ = P(q₁ = k)`.
    pub startprob: Vec<f64>,
    /// `A[i][j] = P(qₙ₊₁ = j | qₙ = i)`; rows sum to 1.
    pub transmat: Vec<Vec<f64>>,
    /// State means `μₖ` (`K × D`).
    pub means: Vec<Vec<f64>>,
    /// State covariances `Σₖ` (`K × D × D`), symmetric positive definite.
    pub covars: Vec<Vec<Vec<f64>>>,
}

impl GaussianHmm {
    /// Fits a model by Baum–Welch (EM) to all `seqs` at once: k-means
    /// initialisation of the means (greedy k-means++ seeding and Lloyd
    /// iterations, the best of `opts.n_init` restarts, seeded by `opts.seed`;
    /// see the `kmeans` module), the pooled data
    /// covariance plus `min_covar·I` for every state, uniform start and
    /// transition probabilities; then up to `n_iter` iterations of scaled
    /// forward–backward and closed-form M-steps (covariances floored by
    /// `min_covar` on the diagonal). `progress(iteration, log_likelihood)` is
    /// called after every E-step.
    pub fn fit(
        seqs: &Sequences,
        opts: &FitOptions,
        progress: &mut dyn FnMut(usize, f64),
    ) -> Result<(GaussianHmm, FitReport)> {
        em::fit(seqs, opts, progress)
    }

    /// Number of states `K`.
    pub fn n_states(&self) -> usize {
        self.startprob.len()
    }

    /// Observation dimension `D`.
    pub fn dim(&self) -> usize {
        self.means.first().map_or(0, |m| m.len())
    }

    /// State `k`'s covariance as a matrix.
    pub(crate) fn cov_matrix(&self, k: usize) -> DMatrix<f64> {
        let d = self.dim();
        DMatrix::from_fn(d, d, |i, j| self.covars[k][i][j])
    }

    fn compiled_for(&self, seqs: &Sequences) -> Result<Compiled> {
        seqs.check()?;
        if seqs.dim != self.dim() {
            return Err(Error::invalid(format!(
                "data have {} dimensions but the model has {}",
                seqs.dim,
                self.dim()
            )));
        }
        self.validate()?;
        Compiled::new(self)
    }

    /// Emission log-densities of all observations (`N × K`, row-major).
    pub fn log_densities(&self, seqs: &Sequences) -> Result<Vec<f64>> {
        let c = self.compiled_for(seqs)?;
        let mut out = vec![0.0; seqs.n_obs() * c.k];
        emission::log_densities(&c, seqs.data, &mut out);
        Ok(out)
    }

    /// Total forward log-likelihood `Σₛ ln p(Xₛ)` over the sequences (`−∞` if
    /// some sequence is impossible under the model).
    pub fn score(&self, seqs: &Sequences) -> Result<f64> {
        let c = self.compiled_for(seqs)?;
        let k = c.k;
        let mut logb = vec![0.0; seqs.n_obs() * k];
        emission::log_densities(&c, seqs.data, &mut logb);
        let spans = seqs.spans();
        let lls: Vec<f64> = spans
            .par_iter()
            .map(|&(s, l)| forward_backward::forward_log_likelihood(&c, &logb[s * k..(s + l) * k]))
            .collect();
        Ok(lls.iter().sum())
    }

    /// Viterbi decoding of each sequence: the total log-probability of the best
    /// paths and the paths (0-based states), concatenated in sequence order.
    pub fn decode(&self, seqs: &Sequences) -> Result<(f64, Vec<usize>)> {
        let c = self.compiled_for(seqs)?;
        let k = c.k;
        let n = seqs.n_obs();
        let mut logb = vec![0.0; n * k];
        emission::log_densities(&c, seqs.data, &mut logb);
        let mut path = vec![0usize; n];
        let mut parts: Vec<(&mut [usize], &[f64])> = Vec::new();
        let mut rest: &mut [usize] = &mut path;
        for &(s, l) in &seqs.spans() {
            let (a, b) = rest.split_at_mut(l);
            parts.push((a, &logb[s * k..(s + l) * k]));
            rest = b;
        }
        let lp: Vec<f64> = parts
            .into_par_iter()
            .map(|(p, lb)| forward_backward::viterbi(&c, lb, p))
            .collect();
        Ok((lp.iter().sum(), path))
    }

    /// State posteriors `γₙₖ = P(qₙ = k | X)` (`N × K`, row-major). Errors if a
    /// sequence is impossible under the model.
    pub fn posteriors(&self, seqs: &Sequences) -> Result<Vec<f64>> {
        let c = self.compiled_for(seqs)?;
        let k = c.k;
        let n = seqs.n_obs();
        let mut logb = vec![0.0; n * k];
        emission::log_densities(&c, seqs.data, &mut logb);
        let mut gamma = vec![0.0; n * k];
        let mut e = vec![0.0; n * k];
        let mut beta = vec![0.0; n * k];
        let lls: Vec<f64> =
            em::split_buffers(&seqs.spans(), k, &logb, &mut e, &mut gamma, &mut beta)
                .into_par_iter()
                .map(|b| {
                    let mut xi = vec![0.0; k * k];
                    forward_backward::forward_backward(&c, b, &mut xi)
                })
                .collect();
        if let Some(i) = lls.iter().position(|v| !v.is_finite()) {
            return Err(Error::invalid(format!(
                "sequence {} has zero probability under the model",
                i + 1
            )));
        }
        Ok(gamma)
    }

    /// Expected number of observations in each state, `Γₖ = Σₙ γₙₖ` (the
    /// state occupancies of the E-step). Errors like [`Self::posteriors`].
    pub fn state_occupancy(&self, seqs: &Sequences) -> Result<Vec<f64>> {
        let k = self.n_states();
        let gamma = self.posteriors(seqs)?;
        let mut occ = vec![0.0; k];
        for row in gamma.chunks_exact(k) {
            for (o, g) in occ.iter_mut().zip(row) {
                *o += g;
            }
        }
        Ok(occ)
    }

    /// Makes the states in `states` unreachable: every transition into them and
    /// their start probability become 0, and each row of `A` (and `π`) is
    /// renormalised over the remaining states. A row left with no mass (a
    /// state that only led into removed states) becomes uniform over the
    /// remaining states. The removed states keep their emissions and their own
    /// rows, so the state numbering and the file layout are unchanged. Errors if
    /// `states` names every state or one out of range.
    pub fn make_unreachable(&mut self, states: &[usize]) -> Result<()> {
        let k = self.n_states();
        let mut gone = vec![false; k];
        for &s in states {
            if s >= k {
                return Err(Error::invalid(format!(
                    "state {s} does not exist (the model has {k})"
                )));
            }
            gone[s] = true;
        }
        let kept = gone.iter().filter(|g| !**g).count();
        if kept == 0 {
            return Err(Error::invalid("cannot make every state unreachable"));
        }
        let renormalise = |row: &mut Vec<f64>| {
            for (v, &g) in row.iter_mut().zip(&gone) {
                if g {
                    *v = 0.0;
                }
            }
            let tot: f64 = row.iter().sum();
            if tot > 0.0 {
                row.iter_mut().for_each(|v| *v /= tot);
            } else {
                for (v, &g) in row.iter_mut().zip(&gone) {
                    *v = if g { 0.0 } else { 1.0 / kept as f64 };
                }
            }
        };
        for row in self.transmat.iter_mut() {
            renormalise(row);
        }
        renormalise(&mut self.startprob);
        Ok(())
    }

    /// Draws one sequence of `n` observations: returns the `n × D` row-major
    /// observations and the hidden states.
    pub fn sample<R: rand::Rng + ?Sized>(&self, n: usize, rng: &mut R) -> (Vec<f64>, Vec<usize>) {
        let k = self.n_states();
        let d = self.dim();
        let chols: Vec<DMatrix<f64>> = (0..k)
            .map(|s| {
                let mut c = self.cov_matrix(s);
                gaussian::symmetrise(&mut c);
                gaussian::cholesky_lower(&c)
                    .expect("sample: covariance not positive definite (validate the model)")
            })
            .collect();
        let mut x = Vec::with_capacity(n * d);
        let mut states = Vec::with_capacity(n);
        let mut q = 0usize;
        for t in 0..n {
            let probs = if t == 0 {
                &self.startprob
            } else {
                &self.transmat[q]
            };
            q = categorical(probs, rng);
            states.push(q);
            let z: Vec<f64> = (0..d).map(|_| StandardNormal.sample(rng)).collect();
            let l = &chols[q];
            for i in 0..d {
                let mut v = self.means[q][i];
                for (j, zj) in z.iter().enumerate().take(i + 1) {
                    v += l[(i, j)] * zj;
                }
                x.push(v);
            }
        }
        (x, states)
    }

    /// The stationary distribution `p = p A` of the transition matrix: the
    /// state occupancy of a window cut from the middle of a long run of
    /// behaviour, as opposed to `π`, the distribution of the *first* state of
    /// a training sequence.
    ///
    /// Solved directly (LU) from `(Aᵀ − I) p = 0` with one equation replaced
    /// by `Σ p = 1`. When that system is singular or its solution is not a
    /// distribution (a reducible `A`), falls back to power iteration of the
    /// lazy chain `½(I + A)` (same stationary distribution, aperiodic) from
    /// the uniform distribution, until the L1 change is below 1e-13 or after
    /// 20,000 iterations: the mixture of the closed classes reached from the
    /// uniform start.
    pub fn stationary_distribution(&self) -> Vec<f64> {
        let k = self.n_states();
        let mut m = DMatrix::from_fn(k, k, |i, j| {
            self.transmat[j][i] - if i == j { 1.0 } else { 0.0 }
        });
        for j in 0..k {
            m[(k - 1, j)] = 1.0;
        }
        let mut rhs = nalgebra::DVector::zeros(k);
        rhs[k - 1] = 1.0;
        if let Some(p) = m.lu().solve(&rhs) {
            if p.iter().all(|v| v.is_finite() && *v > -1e-9) {
                let p: Vec<f64> = p.iter().map(|v| v.max(0.0)).collect();
                let tot: f64 = p.iter().sum();
                // accept only a solution that really is stationary
                let resid: f64 = (0..k)
                    .map(|j| ((0..k).map(|i| p[i] * self.transmat[i][j]).sum::<f64>() - p[j]).abs())
                    .sum::<f64>()
                    / tot;
                if tot > 0.0 && resid < 1e-9 {
                    return p.iter().map(|v| v / tot).collect();
                }
            }
        }
        self.stationary_by_iteration()
    }

    fn stationary_by_iteration(&self) -> Vec<f64> {
        let k = self.n_states();
        let mut p = vec![1.0 / k as f64; k];
        let mut next = vec![0.0; k];
        for _ in 0..20_000 {
            next.iter_mut().zip(&p).for_each(|(n, &pi)| *n = 0.5 * pi);
            for (i, row) in self.transmat.iter().enumerate() {
                let h = 0.5 * p[i];
                for (n, &a) in next.iter_mut().zip(row) {
                    *n += h * a;
                }
            }
            let tot: f64 = next.iter().sum();
            let mut change = 0.0;
            for (pi, n) in p.iter_mut().zip(&next) {
                let v = n / tot;
                change += (v - *pi).abs();
                *pi = v;
            }
            if change < 1e-13 {
                break;
            }
        }
        p
    }

    /// State `k`'s emission density `N(μₖ, Σₖ)`. Panics if `k` is out of range
    /// or the covariance is not positive definite (call [`Self::validate`]).
    pub fn state_gaussian(&self, k: usize) -> Gaussian {
        Gaussian::new(self.means[k].clone(), self.cov_matrix(k))
            .unwrap_or_else(|e| panic!("state {k} of the HMM is invalid: {e}"))
    }

    /// Checks the model: at least one state and dimension; consistent shapes;
    /// finite values; `startprob` and every `transmat` row non-negative and
    /// summing to 1 (±1e-6); covariances symmetric and positive definite.
    pub fn validate(&self) -> Result<()> {
        io::validate_model(self)
    }

    /// Writes the model as JSON (hmmlearn key names plus format metadata), atomically.
    pub fn save_json(&self, path: &std::path::Path) -> Result<()> {
        io::save_model(self, path)
    }

    /// Reads and validates a model JSON; errors name the file.
    pub fn load_json(path: &std::path::Path) -> Result<GaussianHmm> {
        io::load_model(path)
    }
}

/// Index drawn with the given probabilities (which sum to 1 up to round-off).
pub(crate) fn categorical<R: rand::Rng + ?Sized>(p: &[f64], rng: &mut R) -> usize {
    let u: f64 = rng.gen::<f64>() * p.iter().sum::<f64>();
    let mut acc = 0.0;
    for (i, v) in p.iter().enumerate() {
        acc += v;
        if u < acc {
            return i;
        }
    }
    p.iter().rposition(|v| *v > 0.0).unwrap_or(0)
}
