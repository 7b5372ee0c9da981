//! The `jphmm realism` table: objective measures per model type, side by
//! side, so a researcher sees why a model loses.
//!
//! Unlike the observers, this table *does* group stimuli by the manifest's
//! `model` field (it is the researcher's view, not a subject's). Every
//! measure compares a model's stimuli, pooled, with the held-out footage `H`
//! (the end of the training track no model was trained on), in the
//! perceptual space of [`features::Space`]:
//!
//! | measure | definition | held-out-like value |
//! |---|---|---|
//! | `velocity_ks` | KS distance of the speeds ‖v_t‖ to `H`'s | small (≈ sampling noise) |
//! | `acceleration_ks` | KS distance of ‖a_t‖ to `H`'s | small |
//! | `velocity_rms_ratio` | rms ‖v_t‖ / `H`'s | 1 |
//! | `acceleration_rms_ratio` | rms ‖a_t‖ / `H`'s (jerkiness) | 1 |
//! | `jump_ratio` | fraction of steps with ‖v_t‖ above `H`'s 99th percentile, / 0.01 | 1 |
//! | `spectral_distance` | RMS over bands of `ln f_b − ln f_b(H)`, band fractions pooled per model | 0 |
//! | `episode_ks` | KS distance of the leading components' episode durations to `H`'s | small |
//! | `novelty` | median nearest-neighbour distance of 2 s windows to the *training* part's windows, divided by the same for `H`'s windows | 1 (≪ 1: copies of training data) |
//! | `dynamics_score` | mean dynamics-observer score (nats) | ≈ 0 … −4 |
//! | `discriminator_logit` | mean discriminator log-odds "real" | > 0 |
//!
//! Each row also lists the discriminator's strongest evidence against the
//! model (`discriminator_evidence`): the window features whose mean
//! contribution to the log-odds falls furthest below the same feature's
//! contribution on held-out footage, e.g. `speed_0 -1.6` (component 0 moves
//! unlike held-out footage) or `max_jump -0.9`.
//!
//! `--features` adds the whole picture behind that evidence: for every
//! window feature, the shift of the model's mean window from the held-out
//! footage's mean window, in held-out windows' standard deviations
//! (`feature_shift_sd`; windows of the discriminator's length, stride half a
//! window), and its contribution to the log-odds relative to the footage's
//! (`feature_nats`). A shift earns or costs nats by the sign of the
//! discriminator's weight, which is linear: a feature pushed *beyond* the
//! footage, away from the surrogates' side, earns credit.
//!
//! `jump_ratio` is the blind form of the join-discontinuity ratio of
//! `tests/models.rs` (`jphmm_joins_are_continuous_and_pathlet_hmm_joins_are_not`):
//! the observer cannot know where a model joined its pathlets, but joins that
//! jump show up as an excess of unusually large steps.
//!
//! Nearest-neighbour windows: 2 s (or the stimulus length if shorter), every
//! second frame, all perceptual components, concatenated into one vector;
//! every training window (stride 1 frame); exact Euclidean nearest neighbour.

use super::discriminator::DiscriminatorObserver;
use super::dynamics::{DynamicsObserver, STATISTICS};
use super::features::{
    band_fractions, episode_durations, episode_thresholds, ks_distance, mean_sd, norms, quantile,
    window_features, Clip, Projected, Space,
};
use crate::error::{Error, Result};
use crate::models::ModelName;
use crate::stimuli::manifest::Manifest;
use crate::track::Track;
use rayon::prelude::*;
use serde::Serialize;
use std::path::Path;

/// Measure names, in table column order.
pub(crate) const MEASURES: [&str; 10] = [
    "velocity_ks",
    "acceleration_ks",
    "velocity_rms_ratio",
    "acceleration_rms_ratio",
    "jump_ratio",
    "spectral_distance",
    "episode_ks",
    "novelty",
    "dynamics_score",
    "discriminator_logit",
];

/// One model's row.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RealismRow {
    /// The model.
    pub model: ModelName,
    /// Number of stimuli measured.
    pub stimuli: usize,
    /// Values in [`MEASURES`] order.
    pub values: Vec<f64>,
    /// The discriminator's strongest evidence that this model's stimuli are
    /// artificial: the (up to) [`EVIDENCE_FEATURES`] window features whose
    /// mean contribution `β_i f_i` (nats, mean over the stimuli,
    /// [`DiscriminatorObserver::contributions`]) falls furthest below the
    /// same feature's mean contribution on the held-out footage; most
    /// negative first.
    pub discriminator_evidence: Vec<Evidence>,
    /// Per window feature ([`RealismTable::feature_names`]): the stimuli's
    /// mean window minus the held-out footage's, in held-out windows'
    /// standard deviations.
    pub feature_shift_sd: Vec<f64>,
    /// Per window feature: mean contribution to the discriminator's log-odds
    /// minus the held-out footage's, nats.
    pub feature_nats: Vec<f64>,
    /// Per dynamics-observer statistic ([`RealismTable::dynamics_statistics`]):
    /// the stimuli's mean standardised value `z_j`
    /// ([`DynamicsObserver::z_scores`]): its sign says in which direction
    /// the stimuli are atypical.
    pub dynamics_z: Vec<f64>,
    /// Per dynamics-observer statistic: its share `−½ mean(z_j²)` of the
    /// score (nats); they sum to `dynamics_score`.
    pub dynamics_nats: Vec<f64>,
}

/// One feature's mean contribution to the discriminator's log-odds "real".
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Evidence {
    /// Feature name ([`crate::pilot::features::window_feature_names`]).
    pub feature: String,
    /// Mean contribution, nats (negative: evidence of "artificial").
    pub nats: f64,
}

/// How many features [`RealismRow::discriminator_evidence`] lists.
pub(crate) const EVIDENCE_FEATURES: usize = 3;

/// The whole table.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct RealismTable {
    /// Table format version (3; version 2 had no dynamics statistics,
    /// version 1 no feature names, shifts or nats).
    pub version: u32,
    /// Experiment name.
    pub experiment: String,
    /// Held-out frames the measures compare against.
    pub heldout_frames: usize,
    /// Training-part frames the novelty is measured against.
    pub training_frames: usize,
    /// Column names.
    pub measures: Vec<String>,
    /// The discriminator's window features, in the order of each row's
    /// `feature_shift_sd` and `feature_nats`.
    pub feature_names: Vec<String>,
    /// The dynamics observer's statistics, in the order of each row's
    /// `dynamics_z` and `dynamics_nats` ([`super::dynamics::STATISTICS`]).
    pub dynamics_statistics: Vec<String>,
    /// One row per model present in the pool, in [`ModelName::ALL`] order.
    pub rows: Vec<RealismRow>,
}

/// The pool's training track split into (training part, held-out part).
pub(crate) fn split_training_track(manifest: &Manifest, pool_dir: &Path) -> Result<(Clip, Clip)> {
    let held = super::heldout_footage(manifest, pool_dir)?;
    let track = Track::read(&manifest.training_track_path(pool_dir))?;
    let (train, _) = super::split_clips(&track, manifest.holdout_fraction);
    Ok((train, held))
}

fn nn_vectors(p: &Projected, w: usize, stride: usize) -> Vec<Vec<f32>> {
    p.window_starts(w, stride)
        .into_iter()
        .map(|s| {
            (s..s + w)
                .step_by(2)
                .flat_map(|t| p.row(t).iter().map(|&v| v as f32))
                .collect()
        })
        .collect()
}

fn median_nn(queries: &[Vec<f32>], refs: &[Vec<f32>], k: usize) -> f64 {
    if queries.is_empty() || refs.is_empty() {
        return f64::NAN;
    }
    let d: Vec<f64> = queries
        .par_iter()
        .map(|q| {
            // Exhaustive search with early abandoning: a reference is dropped
            // as soon as its partial distance (checked once per frame of k
            // values) exceeds the best so far — exact, and much faster.
            let mut best = f32::INFINITY;
            for r in refs {
                let mut acc = 0.0f32;
                for (qc, rc) in q.chunks(k).zip(r.chunks(k)) {
                    acc += qc
                        .iter()
                        .zip(rc)
                        .map(|(a, b)| (a - b) * (a - b))
                        .sum::<f32>();
                    if acc >= best {
                        break;
                    }
                }
                best = best.min(acc);
            }
            (best as f64).sqrt()
        })
        .collect();
    quantile(&d, 0.5)
}

/// Computes the table for a pool. `on_stimulus` is called once per stimulus
/// measured (for a progress bar).
pub fn realism_table(
    experiment: &crate::experiment::Experiment,
    pool_dir: &Path,
    on_stimulus: &(dyn Fn() + Sync),
) -> Result<RealismTable> {
    let manifest = Manifest::read(pool_dir)?;
    let (train, held) = split_training_track(&manifest, pool_dir)?;
    let frames = experiment.stimulus_frames();
    let space = Space::fit(&held)?;
    let ph = space.project(&held)?;
    let pt = space.project(&train)?;
    let dyn_obs = DynamicsObserver::fit(&held, frames)?;
    let disc = DiscriminatorObserver::fit(&held, frames, experiment.models.hmm.seed)?;
    let names = disc.feature_names();
    // what held-out footage itself contributes, so the evidence is relative to real footage
    let held_contrib = disc.contributions(&held)?;
    let hv = ph.diff();
    let ha = hv.diff();
    let h_speed = norms(&hv);
    let h_acc = norms(&ha);
    let rms = |v: &[f64]| (v.iter().map(|x| x * x).sum::<f64>() / v.len().max(1) as f64).sqrt();
    let q99 = quantile(&h_speed, 0.99);
    let thresholds = episode_thresholds(&ph);
    let h_dur = episode_durations(&ph, &thresholds);
    let nn_w = ((2.0 * held.fps).round() as usize).min(frames).max(2);
    let h_bands = pooled_bands(std::slice::from_ref(&ph), frames);
    let win = disc.window();
    let h_windows = window_feature_rows(&ph, win);
    let nf = names.len();
    let h_stats: Vec<(f64, f64)> = (0..nf).map(|j| mean_sd(&column(&h_windows, j))).collect();
    let train_vecs = nn_vectors(&pt, nn_w, 1);
    let held_nn = median_nn(&nn_vectors(&ph, nn_w, nn_w), &train_vecs, ph.k);

    let mut rows = Vec::new();
    for model in ModelName::ALL {
        let entries: Vec<_> = manifest.of_model(model).collect();
        if entries.is_empty() {
            continue;
        }
        let clips: Vec<Clip> = entries
            .par_iter()
            .map(|e| {
                let c = Clip::from_track(&Track::read(&Manifest::track_path(pool_dir, e))?);
                on_stimulus();
                Ok(c)
            })
            .collect::<Result<_>>()?;
        let projected: Vec<Projected> = clips
            .iter()
            .map(|c| space.project(c))
            .collect::<Result<_>>()?;
        let mut speeds = Vec::new();
        let mut accs = Vec::new();
        let mut durs = Vec::new();
        let mut vecs = Vec::new();
        let mut windows = Vec::new();
        for p in &projected {
            windows.extend(window_feature_rows(p, win));
            let v = p.diff();
            speeds.extend(norms(&v));
            accs.extend(norms(&v.diff()));
            durs.extend(episode_durations(p, &thresholds));
            vecs.extend(nn_vectors(p, nn_w, nn_w));
        }
        let bands = pooled_bands(&projected, frames);
        let spectral = (bands
            .iter()
            .zip(&h_bands)
            .map(|(a, b)| (a.max(1e-6).ln() - b.max(1e-6).ln()).powi(2))
            .sum::<f64>()
            / bands.len() as f64)
            .sqrt();
        let jump =
            speeds.iter().filter(|&&s| s > q99).count() as f64 / speeds.len().max(1) as f64 / 0.01;
        let scores: Vec<([f64; 7], f64, Vec<f64>)> = clips
            .par_iter()
            .map(|c| Ok((dyn_obs.z_scores(c)?, disc.score(c)?, disc.contributions(c)?)))
            .collect::<Result<_>>()?;
        let n = scores.len() as f64;
        let dynamics_z: Vec<f64> = (0..STATISTICS.len())
            .map(|j| scores.iter().map(|s| s.0[j]).sum::<f64>() / n)
            .collect();
        let dynamics_nats: Vec<f64> = (0..STATISTICS.len())
            .map(|j| -0.5 * scores.iter().map(|s| s.0[j] * s.0[j]).sum::<f64>() / n)
            .collect();
        let mut contrib: Vec<f64> = held_contrib.iter().map(|v| -v).collect();
        for (_, _, con) in &scores {
            for (a, b) in contrib.iter_mut().zip(con) {
                *a += b / n;
            }
        }
        let mut order: Vec<usize> = (0..names.len()).collect();
        order.sort_by(|&a, &b| contrib[a].total_cmp(&contrib[b]));
        let evidence = order
            .into_iter()
            .take(EVIDENCE_FEATURES)
            .filter(|&i| contrib[i] < 0.0)
            .map(|i| Evidence {
                feature: names[i].clone(),
                nats: contrib[i],
            })
            .collect();
        rows.push(RealismRow {
            model,
            stimuli: clips.len(),
            values: vec![
                ks_distance(&speeds, &h_speed),
                ks_distance(&accs, &h_acc),
                rms(&speeds) / rms(&h_speed),
                rms(&accs) / rms(&h_acc),
                jump,
                spectral,
                ks_distance(&durs, &h_dur),
                median_nn(&vecs, &train_vecs, ph.k) / held_nn,
                dynamics_nats.iter().sum(),
                scores.iter().map(|s| s.1).sum::<f64>() / n,
            ],
            discriminator_evidence: evidence,
            feature_shift_sd: h_stats
                .iter()
                .enumerate()
                .map(|(j, &(h, sd))| (mean_sd(&column(&windows, j)).0 - h) / sd.max(1e-12))
                .collect(),
            feature_nats: contrib,
            dynamics_z,
            dynamics_nats,
        });
    }
    if rows.is_empty() {
        return Err(Error::parse(
            pool_dir.join(crate::stimuli::manifest::MANIFEST_FILE),
            "the pool lists no stimuli",
        ));
    }
    Ok(RealismTable {
        version: 3,
        experiment: experiment.name.clone(),
        heldout_frames: held.frames(),
        training_frames: train.frames(),
        measures: MEASURES.iter().map(|s| s.to_string()).collect(),
        feature_names: names,
        dynamics_statistics: STATISTICS.iter().map(|s| s.to_string()).collect(),
        rows,
    })
}

/// The window features of a projected clip, windows of `w` frames (the
/// clip's length if shorter) at stride `w/2`, as the discriminator scores.
fn window_feature_rows(p: &Projected, w: usize) -> Vec<Vec<f64>> {
    let w = w.min(p.frames());
    p.window_starts(w, (w / 2).max(1))
        .into_iter()
        .map(|s| window_features(&p.slice(s, s + w)))
        .collect()
}

/// Column `j` of `rows`.
fn column(rows: &[Vec<f64>], j: usize) -> Vec<f64> {
    rows.iter().map(|r| r[j]).collect()
}

/// Band fractions pooled over clips: the mean of each clip's windows of `w` frames.
fn pooled_bands(clips: &[Projected], w: usize) -> [f64; 3] {
    let mut acc = [0.0; 3];
    let mut n = 0usize;
    for p in clips {
        let w = w.min(p.frames());
        for s in p.window_starts(w, w) {
            let b = band_fractions(&p.slice(s, s + w));
            for (a, v) in acc.iter_mut().zip(b) {
                *a += v;
            }
            n += 1;
        }
    }
    if n > 0 {
        for a in &mut acc {
            *a /= n as f64;
        }
    }
    acc
}

impl RealismTable {
    /// The table as aligned text, one row per model.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "Realism measures for experiment {} (vs {} held-out frames; novelty vs {} training frames)\n",
            self.experiment, self.heldout_frames, self.training_frames
        );
        let w0 = self
            .rows
            .iter()
            .map(|r| r.model.as_str().len())
            .max()
            .unwrap_or(5)
            .max(5);
        s += &format!("{:<w0$} {:>7}", "model", "stimuli");
        for m in &self.measures {
            s += &format!(" {:>w$}", m, w = m.len().max(8));
        }
        s.push('\n');
        for r in &self.rows {
            s += &format!("{:<w0$} {:>7}", r.model, r.stimuli);
            for (m, v) in self.measures.iter().zip(&r.values) {
                s += &format!(" {:>w$.3}", v, w = m.len().max(8));
            }
            s.push('\n');
        }
        s += "\nThe discriminator's strongest evidence of \"artificial\" (mean contribution to its log-odds minus held-out footage's, nats):\n";
        for r in &self.rows {
            let e: Vec<String> = r
                .discriminator_evidence
                .iter()
                .map(|e| format!("{} {:.2}", e.feature, e.nats))
                .collect();
            let e = if e.is_empty() {
                "none".to_string()
            } else {
                e.join(", ")
            };
            s += &format!("{:<w0$} {e}\n", r.model);
        }
        s += "\nThe dynamics observer's largest penalties (each statistic's share −½ mean z² of the score, nats; in brackets the mean z, its direction):\n";
        for r in &self.rows {
            let mut order: Vec<usize> = (0..r.dynamics_nats.len()).collect();
            order.sort_by(|&a, &b| r.dynamics_nats[a].total_cmp(&r.dynamics_nats[b]));
            let e: Vec<String> = order
                .into_iter()
                .take(EVIDENCE_FEATURES)
                .map(|j| {
                    format!(
                        "{} {:.2} ({:+.2})",
                        self.dynamics_statistics[j], r.dynamics_nats[j], r.dynamics_z[j]
                    )
                })
                .collect();
            s += &format!("{:<w0$} {}\n", r.model, e.join(", "));
        }
        s
    }

    /// Per window feature and model: the shift from the held-out footage (sd)
    /// and the contribution to the discriminator's log-odds (nats), as text.
    pub fn features_text(&self) -> String {
        let mut s = String::from(
            "\nWindow features, each model against the held-out footage: shift of the mean window (held-out sd) / contribution to the discriminator's log-odds (nats)\n",
        );
        let w0 = self
            .feature_names
            .iter()
            .map(|n| n.len())
            .max()
            .unwrap_or(7)
            .max(7);
        s += &format!("{:<w0$}", "feature");
        let widths: Vec<usize> = self
            .rows
            .iter()
            .map(|r| r.model.as_str().len().max(13))
            .collect();
        for (r, w) in self.rows.iter().zip(&widths) {
            s += &format!(" {:>w$}", r.model);
        }
        s.push('\n');
        for (j, name) in self.feature_names.iter().enumerate() {
            s += &format!("{name:<w0$}");
            for (r, w) in self.rows.iter().zip(&widths) {
                let cell = format!("{:+.2} / {:+.2}", r.feature_shift_sd[j], r.feature_nats[j]);
                s += &format!(" {cell:>w$}");
            }
            s.push('\n');
        }
        s
    }
}
