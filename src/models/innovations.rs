//! The innovations of the JPHMM's conditional draw (eqs. 10–11), Gaussian or
//! with the training footage's own radial law.
//!
//! Generation draws the next pathlet from `p(λ_{n+1} | λ_n, q_{n+1} = k)`,
//! `λ_{n+1} = μ₂|₁(λ_n) + L_k z` with `L_k` the Cholesky factor of eq. 11's
//! `K₂|₁` and, in the paper, `z ~ N(0, I_m)`. A Gaussian innovation gives every
//! step about the same size: `‖z‖² ~ χ²_m`, concentrated at `m ± √(2m)`.
//! Real talking-head footage is not like that: it is mostly near-still, with
//! rare large steps (a turn of the head, a tracker snapping back), so the
//! training pathlets' whitened innovations `z_i = L_k⁻¹(λ_{i+1} − μ₂|₁(λ_i))`
//! have a heavy-tailed norm: most are far below `√m`, a few far above.
//!
//! With [`Innovations::Empirical`] the innovation keeps the Gaussian's
//! direction and the footage's radius: `z = r · g/‖g‖` with `g ~ N(0, I_m)`
//! (a uniform direction) and `r` drawn from the empirical distribution of
//! `‖z_i‖` over the training long pathlets aligned (Viterbi) to state `k`
//! ([`RadialLaw`]). The draw is an elliptical distribution with the
//! conditional's mean and shape `K₂|₁`, whose radial law is the data's, the
//! Gaussian scale mixture of e.g. Wainwright & Simoncelli (NIPS 2000) with a
//! nonparametric mixing law. A state with fewer than [`MIN_STATE_SAMPLES`]
//! aligned pathlets uses the law pooled over all states.

use crate::error::{Error, Result};
use rand::Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// How the JPHMM draws the innovation of its conditional (see the module docs).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Innovations {
    /// The paper: `z ~ N(0, I_m)`.
    #[default]
    Gaussian,
    /// A uniform direction with the radius drawn from the training
    /// innovations' norms of the state ([`RadialLaw`]).
    Empirical,
}

impl Innovations {
    /// Both, in option order.
    pub const ALL: [Innovations; 2] = [Innovations::Gaussian, Innovations::Empirical];
    /// The file and command-line spelling.
    pub const fn as_str(self) -> &'static str {
        match self {
            Innovations::Gaussian => "gaussian",
            Innovations::Empirical => "empirical",
        }
    }
    /// Parses `gaussian` or `empirical`.
    pub fn parse(s: &str) -> Result<Innovations> {
        Innovations::ALL
            .into_iter()
            .find(|k| k.as_str() == s.trim())
            .ok_or_else(|| {
                Error::invalid(format!(
                    "unknown innovations {s:?}: expected gaussian or empirical"
                ))
            })
    }
}

impl std::fmt::Display for Innovations {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.as_str())
    }
}

impl std::str::FromStr for Innovations {
    type Err = Error;
    fn from_str(s: &str) -> Result<Innovations> {
        Innovations::parse(s)
    }
}

/// Aligned training pathlets below which a state's radial law is the pooled one.
pub const MIN_STATE_SAMPLES: usize = 20;
/// Quantiles kept per law: the file stays small at any training length.
pub const LAW_QUANTILES: usize = 256;

/// The empirical distribution of innovation norms `‖z‖`, stored as
/// [`LAW_QUANTILES`] (or fewer) equally spaced quantiles and sampled by
/// inverting the piecewise-linear quantile function.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RadialLaw {
    /// Aligned training pathlets the law was estimated from.
    pub count: usize,
    /// Quantiles at probabilities `i/(n−1)`, ascending, finite, ≥ 0.
    pub quantiles: Vec<f64>,
}

impl RadialLaw {
    /// The law of the given norms (at least two, every one finite and ≥ 0).
    pub fn fit(norms: &[f64]) -> Result<RadialLaw> {
        if norms.len() < 2 {
            return Err(Error::invalid(
                "innovations: a radial law needs at least two training innovations",
            ));
        }
        if norms.iter().any(|r| !(r.is_finite() && *r >= 0.0)) {
            return Err(Error::invalid(
                "innovations: an innovation norm is not a finite number ≥ 0",
            ));
        }
        let mut s = norms.to_vec();
        s.sort_by(f64::total_cmp);
        let q = s.len().min(LAW_QUANTILES);
        let quantiles = (0..q)
            .map(|i| quantile(&s, i as f64 / (q - 1) as f64))
            .collect();
        Ok(RadialLaw {
            count: norms.len(),
            quantiles,
        })
    }

    /// Checks a law read from a file.
    pub fn check(&self) -> Result<()> {
        let q = &self.quantiles;
        if q.len() < 2
            || q.iter().any(|r| !(r.is_finite() && *r >= 0.0))
            || q.windows(2).any(|w| w[1] < w[0])
        {
            return Err(Error::invalid(
                "innovations: a radial law needs at least two ascending finite quantiles ≥ 0",
            ));
        }
        Ok(())
    }

    /// One draw of the radius.
    pub fn sample_radius<R: Rng + ?Sized>(&self, rng: &mut R) -> f64 {
        quantile(&self.quantiles, rng.gen::<f64>())
    }

    /// One innovation `z = r · g/‖g‖` in `m` dimensions.
    pub fn sample<R: Rng + ?Sized>(&self, m: usize, rng: &mut R) -> Vec<f64> {
        let mut g: Vec<f64> = (0..m).map(|_| StandardNormal.sample(rng)).collect();
        let norm = g.iter().map(|v| v * v).sum::<f64>().sqrt();
        let r = self.sample_radius(rng);
        let f = if norm > 0.0 { r / norm } else { 0.0 };
        g.iter_mut().for_each(|v| *v *= f);
        g
    }

    /// Mean of `r²` (`m` for a Gaussian innovation in `m` dimensions).
    pub fn mean_square(&self) -> f64 {
        // trapezoid rule over the piecewise-linear quantile function
        let q = &self.quantiles;
        let n = (q.len() - 1) as f64;
        q.windows(2)
            .map(|w| (w[0] * w[0] + w[0] * w[1] + w[1] * w[1]) / 3.0)
            .sum::<f64>()
            / n
    }
}

/// The `p`-quantile of ascending `s` by linear interpolation.
fn quantile(s: &[f64], p: f64) -> f64 {
    let x = p.clamp(0.0, 1.0) * (s.len() - 1) as f64;
    let i = (x.floor() as usize).min(s.len() - 2);
    let f = x - i as f64;
    s[i] + f * (s[i + 1] - s[i])
}

/// Per-state radial laws from each aligned training pathlet's state and
/// innovation norm; states with fewer than [`MIN_STATE_SAMPLES`] get the law
/// pooled over every state.
pub fn fit_laws(states: usize, samples: &[(usize, f64)]) -> Result<Vec<RadialLaw>> {
    let all: Vec<f64> = samples.iter().map(|s| s.1).collect();
    let pooled = RadialLaw::fit(&all)?;
    (0..states)
        .map(|k| {
            let own: Vec<f64> = samples.iter().filter(|s| s.0 == k).map(|s| s.1).collect();
            if own.len() >= MIN_STATE_SAMPLES {
                RadialLaw::fit(&own)
            } else {
                Ok(pooled.clone())
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn spelling_round_trips_and_bad_names_are_refused() {
        for k in Innovations::ALL {
            assert_eq!(Innovations::parse(k.as_str()).unwrap(), k);
        }
        assert!(Innovations::parse("laplace").is_err());
    }

    #[test]
    fn radii_follow_the_training_norms() {
        // a heavy-tailed training law: mostly 0.1, one in ten 5.0
        let norms: Vec<f64> = (0..1000)
            .map(|i| if i % 10 == 0 { 5.0 } else { 0.1 })
            .collect();
        let law = RadialLaw::fit(&norms).unwrap();
        law.check().unwrap();
        assert_eq!(law.quantiles.len(), LAW_QUANTILES);
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let r: Vec<f64> = (0..20_000).map(|_| law.sample_radius(&mut rng)).collect();
        let big = r.iter().filter(|&&x| x > 2.0).count() as f64 / r.len() as f64;
        assert!((big - 0.1).abs() < 0.02, "share of large radii {big}");
        let mut sorted = r.clone();
        sorted.sort_by(f64::total_cmp);
        assert!((sorted[r.len() / 2] - 0.1).abs() < 1e-9);
        let z = law.sample(7, &mut rng);
        let n = z.iter().map(|v| v * v).sum::<f64>().sqrt();
        assert!(law.quantiles.iter().any(|q| (q - n).abs() < 5.0));
        assert!(n <= 5.0 + 1e-9);
    }

    #[test]
    fn mean_square_of_a_constant_law_is_its_square() {
        let law = RadialLaw::fit(&[3.0; 50]).unwrap();
        assert!((law.mean_square() - 9.0).abs() < 1e-12);
    }

    #[test]
    fn small_states_use_the_pooled_law_and_bad_laws_are_refused() {
        let mut samples: Vec<(usize, f64)> = (0..40).map(|i| (0, 1.0 + i as f64)).collect();
        samples.push((1, 100.0));
        let laws = fit_laws(2, &samples).unwrap();
        assert_eq!(laws[0].count, 40);
        assert_eq!(laws[1].count, 41, "state 1 has one sample: pooled");
        assert!(RadialLaw::fit(&[1.0]).is_err());
        assert!(RadialLaw::fit(&[1.0, f64::NAN]).is_err());
        let bad = RadialLaw {
            count: 2,
            quantiles: vec![2.0, 1.0],
        };
        assert!(bad.check().is_err());
    }
}
