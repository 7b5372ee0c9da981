//! From realism scores to choices and response times: the simulated
//! subject's psychometric function.
//!
//! A person is not an ideal observer. Each observer gives every stimulus a
//! realism score `S` (a log-likelihood or a log-odds, in nats); on a trial the
//! simulated subject perceives each side's score with independent Gaussian
//! internal noise of standard deviation `σ` (Thurstone's case V) and chooses
//! the side that looks more realistic:
//!
//! `P(choose left) = Φ((S_L − S_R) / (σ √2))`
//!
//! so two identical stimuli are chosen half the time each, and a difference
//! of `σ √2` nats is chosen correctly 84 % of the time. The default
//! `σ = 1 nat` ([`DEFAULT_NOISE`]) was fixed before any pilot was run: one
//! e-fold of likelihood ratio is about what a subject resolves reliably. It
//! is the same for every observer and every comparison, and the command line
//! can change it (`--noise`).
//!
//! Response times follow a descriptive model (not fitted to data): a motor
//! and non-decision time, a base decision time that even obvious choices
//! need (moving to and clicking a button), and a part that grows as the
//! decision gets harder,
//! `rt = 300 ms + 400 ms · LogNormal(0, 0.5) + 1200 ms · exp(−|S_L − S_R| / (σ √2)) · LogNormal(0, 0.4)`,
//! and a response later than the response window is recorded as a timeout.
//! (Without the base term the easy comparisons of a pilot would all be
//! answered at the 250 ms floor, which no person does.)

use crate::results::Side;
use rand::Rng;
use rand_distr::{Distribution, LogNormal, Normal};

/// Default internal noise σ, nats per stimulus.
pub const DEFAULT_NOISE: f64 = 1.0;

/// A simulated subject's decision: a choice (or timeout) and its response time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Decision {
    /// The side chosen; `None` when the response came after the window (timeout).
    pub response: Option<Side>,
    /// Response time, ms from the response window's onset; `None` on timeout.
    pub rt_ms: Option<f64>,
}

/// The psychometric function with internal noise σ.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Psychometric {
    /// Internal noise σ per stimulus, in the observer's score units (> 0).
    pub sigma: f64,
}

impl Default for Psychometric {
    fn default() -> Self {
        Psychometric {
            sigma: DEFAULT_NOISE,
        }
    }
}

impl Psychometric {
    /// The probability of choosing the left stimulus, `Φ((S_L − S_R)/(σ√2))`.
    pub fn p_left(&self, s_left: f64, s_right: f64) -> f64 {
        let z = (s_left - s_right) / (self.sigma * std::f64::consts::SQRT_2);
        phi(z)
    }

    /// One trial: perceived scores `S + N(0, σ²)` per side, the higher wins
    /// (ties to a fair coin), then a response time; `window_ms` is the
    /// response window. Equal scores give each side with probability ½.
    pub fn decide(
        &self,
        s_left: f64,
        s_right: f64,
        window_ms: f64,
        rng: &mut impl Rng,
    ) -> Decision {
        let n = Normal::new(0.0, self.sigma).expect("sigma is positive");
        let l = s_left + n.sample(rng);
        let r = s_right + n.sample(rng);
        let side = if l > r {
            Side::Left
        } else if r > l {
            Side::Right
        } else if rng.gen::<bool>() {
            Side::Left
        } else {
            Side::Right
        };
        let ease = ((s_left - s_right).abs() / (self.sigma * std::f64::consts::SQRT_2)).min(50.0);
        let base = LogNormal::new(0.0, 0.5).expect("valid lognormal");
        let ln = LogNormal::new(0.0, 0.4).expect("valid lognormal");
        let rt = 300.0 + 400.0 * base.sample(rng) + 1200.0 * (-ease).exp() * ln.sample(rng);
        if rt > window_ms {
            Decision {
                response: None,
                rt_ms: None,
            }
        } else {
            Decision {
                response: Some(side),
                rt_ms: Some((rt * 10.0).round() / 10.0),
            }
        }
    }
}

/// Standard normal CDF Φ(z), via `erfc` (statrs).
pub fn phi(z: f64) -> f64 {
    0.5 * statrs::function::erf::erfc(-z / std::f64::consts::SQRT_2)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn probit_values() {
        let p = Psychometric { sigma: 1.0 };
        assert!((p.p_left(0.0, 0.0) - 0.5).abs() < 1e-12);
        assert!((p.p_left(std::f64::consts::SQRT_2, 0.0) - 0.841_344_746).abs() < 1e-6);
        assert!((p.p_left(0.0, std::f64::consts::SQRT_2) - 0.158_655_254).abs() < 1e-6);
    }

    #[test]
    fn decisions_follow_the_probit() {
        let p = Psychometric { sigma: 1.0 };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let n = 20000;
        let mut left = 0;
        for _ in 0..n {
            if p.decide(1.0, 0.0, 1e9, &mut rng).response == Some(Side::Left) {
                left += 1;
            }
        }
        let expect = p.p_left(1.0, 0.0);
        let f = left as f64 / n as f64;
        // 4 binomial standard errors.
        assert!((f - expect).abs() < 4.0 * (expect * (1.0 - expect) / n as f64).sqrt());
    }

    #[test]
    fn easy_choices_still_take_a_person_like_time() {
        let p = Psychometric { sigma: 1.0 };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(9);
        let mut easy: Vec<f64> = (0..2000)
            .map(|_| p.decide(60.0, 0.0, 1e9, &mut rng).rt_ms.unwrap())
            .collect();
        let mut hard: Vec<f64> = (0..2000)
            .map(|_| p.decide(0.0, 0.0, 1e9, &mut rng).rt_ms.unwrap())
            .collect();
        easy.sort_by(f64::total_cmp);
        hard.sort_by(f64::total_cmp);
        let (me, mh) = (easy[1000], hard[1000]);
        assert!((600.0..800.0).contains(&me), "easy median {me}");
        assert!(mh > me + 800.0, "hard median {mh} vs easy {me}");
        assert!(
            easy[100] > easy[0] + 50.0,
            "easy RTs must spread, not sit at a floor"
        );
    }

    #[test]
    fn late_responses_time_out() {
        let p = Psychometric { sigma: 1.0 };
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let d = p.decide(0.0, 0.0, 100.0, &mut rng);
        assert_eq!(d.response, None);
        assert_eq!(d.rt_ms, None);
        let d = p.decide(0.0, 0.0, 1e6, &mut rng);
        assert!(d.rt_ms.unwrap() >= 300.0);
    }
}
