//! The dynamics observer: how typical of held-out footage are a stimulus's
//! short-term motion and its longer-term structure?
//!
//! Calibrated only on the held-out footage `H` (the end of the training track
//! that no model was trained on), in the perceptual space of
//! [`features::Space`]. It fits
//!
//! * a Gaussian `N(μ_v, Σ_v)` to the frame-to-frame velocities `v_t` of `H`
//!   and a Gaussian `N(μ_a, Σ_a)` to its accelerations `a_t`;
//! * the 99th percentiles `q_v`, `q_a` of the squared Mahalanobis distances
//!   of `H`'s velocities and accelerations (the heavy tail: jumps, jitter);
//! * the mean log band fractions of `H`'s windows ([`features::band_fractions`],
//!   the rhythm of movement over seconds);
//! * the episode durations of `H`'s leading components ([`features::episode_durations`]).
//!
//! For a clip it computes seven statistics ([`STATISTICS`]):
//!
//! 1. `velocity_loglik` — mean `log N(v_t; μ_v, Σ_v)`;
//! 2. `acceleration_loglik` — mean `log N(a_t; μ_a, Σ_a)`;
//! 3. `velocity_tail_rate` — fraction of `v_t` with Mahalanobis² above `q_v` (jumps);
//! 4. `acceleration_tail_rate` — fraction of `a_t` above `q_a` (jitter);
//! 5. `spectral_distance` — RMS over bands of `ln f_b − mean_H ln f_b`;
//! 6. `episode_ks` — Kolmogorov–Smirnov distance of the clip's episode
//!    durations to `H`'s;
//! 7. `episode_rate` — episodes per second.
//!
//! The *null distribution* of each statistic is measured on windows of `H` of
//! the stimulus length (stride a tenth of it): mean `m_j` and standard
//! deviation `s_j` (floored, see [`DynamicsObserver::fit`]). The clip's
//! realism score is the log-density of its standardised statistics under
//! independent Gaussians, up to a constant:
//!
//! `S = −½ Σ_j ((x_j − m_j) / s_j)²`  (nats).
//!
//! This is a *typicality* test, two-sided on purpose: a plain likelihood of
//! velocities would rank a frozen or over-smoothed face as the most realistic
//! (velocity 0 is the density's mode), whereas a frozen face is as atypical of
//! real footage as a jumpy one. Jumps lower (1)–(2) and raise (3); jitter
//! raises (4); over-smoothing raises (1)–(2) above their typical values and
//! shifts (5); lost long-term structure shows in (5)–(7).

use super::features::{
    band_fractions, episode_durations, episode_thresholds, ks_distance, mean_sd, quantile, Clip,
    Gaussian, Projected, Space,
};
use super::observer::{Observer, ObserverKind};
use crate::error::{Error, Result};

/// Names of the statistics, in order.
pub(crate) const STATISTICS: [&str; 7] = [
    "velocity_loglik",
    "acceleration_loglik",
    "velocity_tail_rate",
    "acceleration_tail_rate",
    "spectral_distance",
    "episode_ks",
    "episode_rate",
];

/// Tail quantile of the held-out squared Mahalanobis distances.
pub(crate) const TAIL_QUANTILE: f64 = 0.99;

/// The dynamics observer (see the module docs).
#[derive(Debug, Clone)]
pub struct DynamicsObserver {
    space: Space,
    vel: Gaussian,
    acc: Gaussian,
    q_vel: f64,
    q_acc: f64,
    log_bands: [f64; 3],
    thresholds: Vec<f64>,
    durations: Vec<f64>,
    /// Null mean and standard deviation of each statistic.
    null: Vec<(f64, f64)>,
    window: usize,
}

impl DynamicsObserver {
    /// Calibrates on held-out footage for stimuli of `window` frames. Needs at
    /// least `window + 1` held-out frames and `window ≥ 8`.
    ///
    /// Null standard deviations are floored at `10⁻³·|m_j| + 10⁻⁶`, and the
    /// tail rates' at the binomial `√(0.01·0.99 / window)`, so that a
    /// statistic that happens to be constant over the held-out windows does
    /// not turn the smallest deviation into an infinite penalty.
    pub fn fit(heldout: &Clip, window: usize) -> Result<DynamicsObserver> {
        if window < 8 {
            return Err(Error::invalid(format!(
                "stimuli of {window} frames are too short for the dynamics observer (at least 8)"
            )));
        }
        if heldout.frames() <= window {
            return Err(Error::invalid(format!(
                "the held-out footage has {} frames, not more than one stimulus ({window} frames): \
                 hold out more of the training track (models.holdout)",
                heldout.frames()
            )));
        }
        let space = Space::fit(heldout)?;
        let p = space.project(heldout)?;
        let v = p.diff();
        let a = v.diff();
        let vel = Gaussian::fit(&v)?;
        let acc = Gaussian::fit(&a)?;
        let mv: Vec<f64> = (0..v.frames()).map(|t| vel.mahal2(v.row(t))).collect();
        let ma: Vec<f64> = (0..a.frames()).map(|t| acc.mahal2(a.row(t))).collect();
        let thresholds = episode_thresholds(&p);
        let durations = episode_durations(&p, &thresholds);
        let starts = p.window_starts(window, (window / 10).max(1));
        if starts.is_empty() {
            return Err(Error::invalid(format!(
                "no held-out clip has {window} frames (one stimulus): hold out more of the training track (models.holdout)"
            )));
        }
        let mut obs = DynamicsObserver {
            space,
            vel,
            acc,
            q_vel: quantile(&mv, TAIL_QUANTILE),
            q_acc: quantile(&ma, TAIL_QUANTILE),
            log_bands: [0.0; 3],
            thresholds,
            durations,
            null: Vec::new(),
            window,
        };
        let windows: Vec<Projected> = starts.iter().map(|&s| p.slice(s, s + window)).collect();
        let bands: Vec<[f64; 3]> = windows.iter().map(band_fractions).collect();
        for b in 0..3 {
            let lb: Vec<f64> = bands.iter().map(|f| f[b].max(1e-6).ln()).collect();
            obs.log_bands[b] = mean_sd(&lb).0;
        }
        let stats: Vec<[f64; 7]> = windows.iter().map(|w| obs.statistics(w)).collect();
        let tail_floor = (0.01f64 * 0.99 / window as f64).sqrt();
        obs.null = (0..STATISTICS.len())
            .map(|j| {
                let col: Vec<f64> = stats.iter().map(|s| s[j]).collect();
                let (m, sd) = mean_sd(&col);
                let mut floor = 1e-3 * m.abs() + 1e-6;
                if j == 2 || j == 3 {
                    floor = floor.max(tail_floor);
                }
                (m, sd.max(floor))
            })
            .collect();
        Ok(obs)
    }

    /// Stimulus length (frames) the null distribution was measured for.
    pub fn window(&self) -> usize {
        self.window
    }

    /// The seven raw statistics of a projected clip (at least 3 frames).
    fn statistics(&self, p: &Projected) -> [f64; 7] {
        let v = p.diff();
        let a = v.diff();
        let mean = |xs: &mut dyn Iterator<Item = f64>, n: usize| -> f64 {
            if n == 0 {
                0.0
            } else {
                xs.sum::<f64>() / n as f64
            }
        };
        let nv = v.frames();
        let na = a.frames();
        let ll_v = mean(&mut (0..nv).map(|t| self.vel.logpdf(v.row(t))), nv);
        let ll_a = mean(&mut (0..na).map(|t| self.acc.logpdf(a.row(t))), na);
        let tail_v = mean(
            &mut (0..nv).map(|t| (self.vel.mahal2(v.row(t)) > self.q_vel) as u8 as f64),
            nv,
        );
        let tail_a = mean(
            &mut (0..na).map(|t| (self.acc.mahal2(a.row(t)) > self.q_acc) as u8 as f64),
            na,
        );
        let bands = band_fractions(p);
        let spec = (bands
            .iter()
            .zip(&self.log_bands)
            .map(|(f, r)| (f.max(1e-6).ln() - r).powi(2))
            .sum::<f64>()
            / 3.0)
            .sqrt();
        let d = episode_durations(p, &self.thresholds);
        let ks = ks_distance(&d, &self.durations);
        let rate = d.len() as f64 / (p.frames() as f64 / p.fps);
        [ll_v, ll_a, tail_v, tail_a, spec, ks, rate]
    }

    /// The standardised statistics `(x_j − m_j)/s_j` of a clip, in [`STATISTICS`] order.
    pub(crate) fn z_scores(&self, clip: &Clip) -> Result<[f64; 7]> {
        if clip.frames() < 8 {
            return Err(Error::invalid(format!(
                "a stimulus of {} frames is too short to judge (at least 8)",
                clip.frames()
            )));
        }
        let p = self.space.project(clip)?;
        let s = self.statistics(&p);
        let mut z = [0.0; 7];
        for (j, zj) in z.iter_mut().enumerate() {
            let (m, sd) = self.null[j];
            *zj = (s[j] - m) / sd;
        }
        Ok(z)
    }

    /// The realism score `S = −½ Σ_j z_j²` (nats; 0 is perfectly typical).
    pub fn score(&self, clip: &Clip) -> Result<f64> {
        Ok(-0.5 * self.z_scores(clip)?.iter().map(|z| z * z).sum::<f64>())
    }
}

/// The dynamics observer's entry in [`super::observer::OBSERVERS`].
pub const KIND: ObserverKind = ObserverKind::of::<DynamicsObserver>(
    "dynamics",
    "Likelihood of short-term motion and episode structure under held-out footage",
);

impl Observer for DynamicsObserver {
    /// [`DynamicsObserver::fit`] (no randomness: `seed` is unused).
    fn calibrate(heldout: &Clip, stimulus_frames: usize, _seed: u64) -> Result<Self> {
        DynamicsObserver::fit(heldout, stimulus_frames)
    }
    fn kind(&self) -> ObserverKind {
        KIND
    }
    fn score(&self, clip: &Clip) -> Result<f64> {
        DynamicsObserver::score(self, clip)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pilot::testdata::{jumped_every, smooth_clip};

    #[test]
    fn heldout_windows_are_typical_and_jumps_are_not() {
        let h = smooth_clip(2000, 4, 11);
        let obs = DynamicsObserver::fit(&h, 100).unwrap();
        let fresh = smooth_clip(100, 4, 12);
        let s_fresh = obs.score(&fresh).unwrap();
        let s_jump = obs.score(&jumped_every(&fresh, 10, 1.0, 3)).unwrap();
        assert!(s_fresh > -10.0, "fresh footage scored {s_fresh}");
        assert!(
            s_jump < s_fresh - 10.0,
            "jumped {s_jump} vs fresh {s_fresh}"
        );
        // A frozen face is atypical too.
        let frozen = Clip::new(25.0, 4, fresh.row(0).repeat(100)).unwrap();
        assert!(obs.score(&frozen).unwrap() < s_fresh - 10.0);
    }

    #[test]
    fn a_cut_between_held_out_clips_is_not_a_step() {
        // two recordings, the second far from the first: in either order the
        // observer sees the same velocities, windows and episodes
        let a = smooth_clip(600, 4, 21);
        let mut b = smooth_clip(600, 4, 22);
        b.data.iter_mut().for_each(|v| *v += 40.0);
        let join = |x: &Clip, y: &Clip| {
            let mut j = x.slice(0, 0);
            j.append_segment(x);
            j.append_segment(y);
            j
        };
        let (ab, ba) = (join(&a, &b), join(&b, &a));
        assert_eq!(ab.segments, vec![0, 600]);
        let probe = smooth_clip(100, 4, 23);
        let s_ab = DynamicsObserver::fit(&ab, 100)
            .unwrap()
            .score(&probe)
            .unwrap();
        let s_ba = DynamicsObserver::fit(&ba, 100)
            .unwrap()
            .score(&probe)
            .unwrap();
        assert!(
            (s_ab - s_ba).abs() < 1e-6 * s_ab.abs().max(1.0),
            "{s_ab} vs {s_ba}"
        );
        // read as one sequence, the cut is a step of 40 and the orders differ
        let (mut ab1, mut ba1) = (ab.clone(), ba.clone());
        ab1.segments = vec![0];
        ba1.segments = vec![0];
        let t_ab = DynamicsObserver::fit(&ab1, 100)
            .unwrap()
            .score(&probe)
            .unwrap();
        let t_ba = DynamicsObserver::fit(&ba1, 100)
            .unwrap()
            .score(&probe)
            .unwrap();
        assert!((t_ab - t_ba).abs() > 1e-3, "{t_ab} vs {t_ba}");
    }

    #[test]
    fn refuses_short_heldout() {
        let h = smooth_clip(50, 4, 1);
        let e = DynamicsObserver::fit(&h, 100).unwrap_err().to_string();
        assert!(e.contains("held-out footage has 50 frames"), "{e}");
    }
}
