//! The `jphmm structure` table: the long-run temporal structure of each
//! model's behaviour, which ten-second stimuli cannot show.
//!
//! Every model in a models directory generates `seconds` of behaviour per
//! seed. Each run is compared with the held-out footage `H` (the end of the
//! training track, never trained on) in the perceptual space of
//! [`features::Space`] fitted to `H`, as in [`super::realism`]:
//!
//! | measure | definition | like `H` |
//! |---|---|---|
//! | `acf_distance` | `Σ_j Σ_{τ=1}^{max_lag} (ρ_j(τ) − ρ_j^H(τ))²` over the perceptual components `j`, `ρ` the autocorrelation | small |
//! | `episode_ks` | KS distance of the episode durations to `H`'s (an episode is a run of a leading component above its held-out upper quartile, [`features::episode_durations`]) | small |
//! | `episodes_per_minute` | episodes of the leading components per minute | `H`'s |
//! | `mean_episode_seconds` | their mean duration | `H`'s |
//! | `occupancy_kl` | JPHMM only: `KL(o ‖ p_∞)` of the generated state occupancy `o` to the stationary distribution of `A` | 0 |
//! | `largest_state_share` | JPHMM only: the largest entry of `o` | `max p_∞` |
//!
//! The first row, `training_data`, is the first `seconds` of the training
//! part of the track: real behaviour, so its distances are the floor set by
//! sampling noise. Each model's summary row is the median over its seeds.

use super::features::{self, episode_durations, episode_thresholds, ks_distance, Clip, Space};
use crate::error::{Error, Result};
use crate::models::{self, jphmm::Jphmm, BehaviourModel, ModelName};
use crate::track::Track;
use serde::Serialize;
use std::path::Path;

/// What [`structure_table`] measures (also `jphmm structure`'s flags).
#[derive(Debug, Clone, clap::Args)]
pub struct StructureOptions {
    /// Seconds generated per run.
    #[arg(long, default_value_t = 600.0)]
    pub seconds: f64,
    /// Seeds, one run each (comma-separated).
    #[arg(long, default_value = "1,2,3", value_delimiter = ',')]
    pub seeds: Vec<u64>,
    /// Largest autocorrelation lag, in frames.
    #[arg(long, default_value_t = 50)]
    pub max_lag: usize,
}

impl Default for StructureOptions {
    fn default() -> Self {
        StructureOptions {
            seconds: 600.0,
            seeds: vec![1, 2, 3],
            max_lag: 50,
        }
    }
}

/// What a row or a curve measures: the held-out footage, the training data,
/// or a model's output (written as `heldout`, `training_data` or the
/// model's name).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// The held-out end of the track.
    Heldout,
    /// The start of the training part of the track.
    TrainingData,
    /// A model's generated behaviour.
    Model(ModelName),
}

impl Source {
    /// The written form.
    pub const fn as_str(self) -> &'static str {
        match self {
            Source::Heldout => "heldout",
            Source::TrainingData => "training_data",
            Source::Model(m) => m.as_str(),
        }
    }
}

impl std::fmt::Display for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.pad(self.as_str())
    }
}

impl Serialize for Source {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

/// One run's measures (or the median of a model's runs).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct StructureRow {
    /// A model, or the training data.
    pub model: Source,
    /// The seed (`None` for the per-model median and for `training_data`).
    pub seed: Option<u64>,
    /// Seconds of behaviour measured.
    pub seconds: f64,
    /// See the module table.
    pub acf_distance: f64,
    /// See the module table.
    pub episode_ks: f64,
    /// See the module table.
    pub episodes_per_minute: f64,
    /// See the module table.
    pub mean_episode_seconds: f64,
    /// JPHMM only.
    pub occupancy_kl: Option<f64>,
    /// JPHMM only.
    pub largest_state_share: Option<f64>,
}

/// An autocorrelation curve, for the figure.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct AcfCurve {
    /// The held-out footage, the training data or a model (its first seed's run).
    pub source: Source,
    /// Perceptual component.
    pub component: usize,
    /// `ρ(τ)` for `τ = 1..=max_lag`.
    pub values: Vec<f64>,
}

/// The whole table.
#[derive(Debug, Clone, Serialize)]
pub struct StructureReport {
    /// `"jphmm-structure"`.
    pub format: String,
    /// Format version (1).
    pub version: u32,
    /// Held-out footage compared against.
    pub heldout_seconds: f64,
    /// Its episodes per minute.
    pub heldout_episodes_per_minute: f64,
    /// Its mean episode duration.
    pub heldout_mean_episode_seconds: f64,
    /// Largest lag, in frames.
    pub max_lag: usize,
    /// Frame rate.
    pub fps: f64,
    /// `training_data`, then every run.
    pub runs: Vec<StructureRow>,
    /// `training_data`, then the median per model.
    pub summary: Vec<StructureRow>,
    /// Autocorrelations of the leading two components.
    pub acf: Vec<AcfCurve>,
}

/// Format identifier of the `--json` output.
pub(crate) const FORMAT: &str = "jphmm-structure";

/// `ρ(τ)` for `τ = 1..=max_lag` of one series (0 for a constant series).
pub fn autocorrelation(x: &[f64], max_lag: usize) -> Vec<f64> {
    autocorrelation_in(x, &[0], max_lag)
}

/// [`autocorrelation`] of a series cut at `segments` (first frames of its
/// segments): the lagged products pair frames of one segment only, over the
/// whole series' mean and variance.
pub fn autocorrelation_in(x: &[f64], segments: &[usize], max_lag: usize) -> Vec<f64> {
    let n = x.len();
    let mu = x.iter().sum::<f64>() / n.max(1) as f64;
    let var: f64 = x.iter().map(|v| (v - mu).powi(2)).sum();
    let ranges = crate::track::segment_ranges(segments, n);
    (1..=max_lag)
        .map(|lag| {
            if lag >= n || var <= 0.0 {
                return 0.0;
            }
            ranges
                .iter()
                .filter(|r| r.len() > lag)
                .map(|r| {
                    (r.start..r.end - lag)
                        .map(|i| (x[i] - mu) * (x[i + lag] - mu))
                        .sum::<f64>()
                })
                .sum::<f64>()
                / var
        })
        .collect()
}

struct Reference {
    space: Space,
    thresholds: Vec<f64>,
    durations: Vec<f64>,
    acf: Vec<Vec<f64>>,
    max_lag: usize,
}

impl Reference {
    fn acfs(&self, p: &features::Projected) -> Vec<Vec<f64>> {
        (0..p.k)
            .map(|j| autocorrelation_in(&p.series(j), &p.segments, self.max_lag))
            .collect()
    }

    fn row(
        &self,
        model: Source,
        seed: Option<u64>,
        track: &Track,
    ) -> Result<(StructureRow, Vec<Vec<f64>>)> {
        let p = self.space.project(&Clip::from_track(track))?;
        let acf = self.acfs(&p);
        let acf_distance = acf
            .iter()
            .zip(&self.acf)
            .map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).powi(2)).sum::<f64>())
            .sum();
        let d = episode_durations(&p, &self.thresholds);
        let seconds = track.seconds();
        Ok((
            StructureRow {
                model,
                seed,
                seconds,
                acf_distance,
                episode_ks: ks_distance(&self.durations, &d),
                episodes_per_minute: d.len() as f64 / seconds * 60.0,
                mean_episode_seconds: mean(&d),
                occupancy_kl: None,
                largest_state_share: None,
            },
            acf,
        ))
    }
}

fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Median of the values that are not NaN (NaN if there are none).
fn median(v: Vec<f64>) -> f64 {
    crate::stats::median_ignoring_nan(&v)
}

/// `KL(o ‖ p)` of a state sequence's occupancy to `p`, and its largest share.
pub fn occupancy_kl(states: &[usize], p: &[f64]) -> (f64, f64) {
    let mut o = vec![0.0; p.len()];
    for &s in states {
        o[s] += 1.0 / states.len() as f64;
    }
    let kl = o
        .iter()
        .zip(p)
        .filter(|(a, _)| **a > 0.0)
        .map(|(a, b)| a * (a / b).ln())
        .sum();
    (kl, o.iter().copied().fold(0.0, f64::max))
}

/// Measures every model found in `models_dir` against the held-out part of
/// `track`, the track the models were trained on. `progress` receives one
/// unit per generated run.
pub fn structure_table(
    models_dir: &Path,
    track: &Track,
    opts: &StructureOptions,
    progress: crate::progress::Progress,
) -> Result<StructureReport> {
    if !(opts.seconds.is_finite() && opts.seconds > 0.0) {
        return Err(Error::invalid(format!(
            "seconds must be a positive number, got {}",
            opts.seconds
        )));
    }
    if opts.seeds.is_empty() || opts.max_lag == 0 {
        return Err(Error::invalid(
            "give at least one seed and a lag of at least 1 frame",
        ));
    }
    let present: Vec<ModelName> = ModelName::ALL
        .into_iter()
        .filter(|m| models_dir.join(m.file_name()).is_file())
        .collect();
    if present.is_empty() {
        return Err(Error::parse(
            models_dir,
            "no model files here (make them with `jphmm train`)",
        ));
    }
    // The JPHMM is loaded as itself (its state sequence is measured too), the
    // others through the shared trait; each file is read once.
    let mut jphmm: Option<Jphmm> = None;
    let mut others: Vec<Box<dyn BehaviourModel>> = Vec::new();
    for &name in &present {
        if name == ModelName::Jphmm {
            jphmm = Some(Jphmm::load(&models_dir.join(name.file_name()))?);
        } else {
            others.push(models::load(models_dir, name)?);
        }
    }
    let loaded: Vec<&dyn BehaviourModel> = jphmm
        .iter()
        .map(|j| j as &dyn BehaviourModel)
        .chain(others.iter().map(|m| m.as_ref()))
        .collect();
    let info = loaded[0].training().clone();
    models::check_track_against(&info, track)?;
    if info.track_frames != track.frames()
        || info.track_sha256 != crate::io::sha256_hex(&track.to_bytes())
    {
        return Err(Error::invalid(format!(
            "the track is not the one the models in {} were trained on (its hash differs): pass the training track",
            models_dir.display()
        )));
    }
    let held = info.holdout_part(track);
    let train = info.train_part(track);
    if (held.frames() as f64) < 4.0 * opts.max_lag as f64 {
        return Err(Error::invalid(format!(
            "the held-out footage has {} frames, too few for lags up to {}: train with a larger --holdout",
            held.frames(),
            opts.max_lag
        )));
    }
    let hc = Clip::from_track(&held);
    let space = Space::fit(&hc)?;
    let ph = space.project(&hc)?;
    let thresholds = episode_thresholds(&ph);
    let durations = episode_durations(&ph, &thresholds);
    let mut reference = Reference {
        space,
        thresholds,
        durations,
        acf: Vec::new(),
        max_lag: opts.max_lag,
    };
    reference.acf = reference.acfs(&ph);
    let mut acf: Vec<AcfCurve> = Vec::new();
    let mut curves = |source: Source, a: &[Vec<f64>]| {
        for (component, values) in a.iter().enumerate().take(2) {
            acf.push(AcfCurve {
                source,
                component,
                values: values.clone(),
            });
        }
    };
    curves(Source::Heldout, &reference.acf);

    let frames = ((opts.seconds * track.fps).round() as usize).min(train.frames());
    let (data_row, data_acf) =
        reference.row(Source::TrainingData, None, &train.slice(0, frames))?;
    curves(Source::TrainingData, &data_acf);
    let mut runs = vec![data_row.clone()];
    let mut summary = vec![data_row];
    for model in loaded {
        let name = model.name();
        let mut mine = Vec::new();
        for (i, &seed) in opts.seeds.iter().enumerate() {
            let (g, states) = match jphmm.as_ref().filter(|_| name == ModelName::Jphmm) {
                Some(j) => {
                    let (g, states) = j.generate_with_states(opts.seconds, seed)?;
                    (g, Some(states))
                }
                None => (model.generate(opts.seconds, seed)?, None),
            };
            let (mut row, a) = reference.row(Source::Model(name), Some(seed), &g)?;
            if let (Some(j), Some(states)) = (&jphmm, states) {
                let (kl, top) = occupancy_kl(&states, &j.hmm().stationary_distribution());
                row.occupancy_kl = Some(kl);
                row.largest_state_share = Some(top);
            }
            if i == 0 {
                curves(Source::Model(name), &a);
            }
            mine.push(row);
            progress(1);
        }
        let med = |f: &dyn Fn(&StructureRow) -> f64| median(mine.iter().map(f).collect());
        let opt_med = |f: &dyn Fn(&StructureRow) -> Option<f64>| {
            mine[0]
                .occupancy_kl
                .map(|_| median(mine.iter().filter_map(f).collect()))
        };
        summary.push(StructureRow {
            model: Source::Model(name),
            seed: None,
            seconds: opts.seconds,
            acf_distance: med(&|r| r.acf_distance),
            episode_ks: med(&|r| r.episode_ks),
            episodes_per_minute: med(&|r| r.episodes_per_minute),
            mean_episode_seconds: med(&|r| r.mean_episode_seconds),
            occupancy_kl: opt_med(&|r| r.occupancy_kl),
            largest_state_share: opt_med(&|r| r.largest_state_share),
        });
        runs.extend(mine);
    }
    Ok(StructureReport {
        format: FORMAT.to_string(),
        version: 1,
        heldout_seconds: held.seconds(),
        heldout_episodes_per_minute: reference.durations.len() as f64 / held.seconds() * 60.0,
        heldout_mean_episode_seconds: mean(&reference.durations),
        max_lag: opts.max_lag,
        fps: track.fps,
        runs,
        summary,
        acf,
    })
}

impl StructureReport {
    /// The table as text: the summary, then every run.
    pub fn to_text(&self) -> String {
        let mut s = format!(
            "Long-run structure against {:.0} s of held-out footage ({:.1} episodes/min, mean {:.2} s; ACF lags 1–{} frames)\n",
            self.heldout_seconds,
            self.heldout_episodes_per_minute,
            self.heldout_mean_episode_seconds,
            self.max_lag
        );
        let header = format!(
            "{:<22} {:>6} {:>8} {:>12} {:>10} {:>12} {:>14} {:>12} {:>13}\n",
            "model",
            "seed",
            "seconds",
            "acf_distance",
            "episode_ks",
            "episodes/min",
            "mean_episode_s",
            "occupancy_kl",
            "largest_share"
        );
        let line = |r: &StructureRow| {
            let opt = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
            format!(
                "{:<22} {:>6} {:>8.0} {:>12.3} {:>10.3} {:>12.1} {:>14.3} {:>12} {:>13}\n",
                r.model,
                r.seed.map_or("median".to_string(), |x| x.to_string()),
                r.seconds,
                r.acf_distance,
                r.episode_ks,
                r.episodes_per_minute,
                r.mean_episode_seconds,
                opt(r.occupancy_kl),
                opt(r.largest_state_share)
            )
        };
        s.push_str(&header);
        for r in &self.summary {
            let mut l = line(r);
            if r.model == Source::TrainingData {
                l = l.replacen("median", "     -", 1);
            }
            s.push_str(&l);
        }
        s.push_str("\nEvery run:\n");
        s.push_str(&header);
        for r in self.runs.iter().filter(|r| r.seed.is_some()) {
            s.push_str(&line(r));
        }
        s
    }

    /// Writes the autocorrelation curves as a PNG (one panel per component)
    /// and as CSV (`source,component,lag,acf`), atomically.
    pub fn write_acf_figure(&self, png: &Path, csv: &Path) -> Result<()> {
        use plotters::prelude::*;
        crate::io::write_atomic(csv, |w| {
            writeln!(w, "source,component,lag,acf")?;
            for c in &self.acf {
                for (i, v) in c.values.iter().enumerate() {
                    writeln!(w, "{},{},{},{v}", c.source, c.component, i + 1)?;
                }
            }
            Ok(())
        })?;
        crate::figures::ensure_font();
        let (wd, ht) = (1000u32, 450u32);
        let mut buf = vec![0u8; (wd * ht * 3) as usize];
        let err =
            |e: &dyn std::fmt::Display| Error::parse(png, format!("cannot draw the figure: {e}"));
        {
            let root = BitMapBackend::with_buffer(&mut buf, (wd, ht)).into_drawing_area();
            root.fill(&WHITE).map_err(|e| err(&e))?;
            let panels = root.split_evenly((1, 2));
            let sources: Vec<Source> = {
                let mut v: Vec<Source> = Vec::new();
                for c in &self.acf {
                    if !v.contains(&c.source) {
                        v.push(c.source);
                    }
                }
                v
            };
            let secs = self.max_lag as f64 / self.fps;
            for (component, panel) in panels.iter().enumerate() {
                let lo = self
                    .acf
                    .iter()
                    .filter(|c| c.component == component)
                    .flat_map(|c| c.values.iter().copied())
                    .fold(0.0f64, f64::min);
                let mut ch = ChartBuilder::on(panel)
                    .caption(
                        format!("autocorrelation, perceptual component {component}"),
                        ("sans-serif", 18),
                    )
                    .margin(10)
                    .x_label_area_size(40)
                    .y_label_area_size(50)
                    .build_cartesian_2d(0f64..secs, (lo - 0.05).max(-1.0)..1.0f64)
                    .map_err(|e| err(&e))?;
                ch.configure_mesh()
                    .x_desc("lag (s)")
                    .y_desc("ρ")
                    .draw()
                    .map_err(|e| err(&e))?;
                for src in sources.iter() {
                    let Some(c) = self
                        .acf
                        .iter()
                        .find(|c| c.component == component && c.source == *src)
                    else {
                        continue;
                    };
                    let col = match *src {
                        Source::Heldout => BLACK.to_rgba(),
                        Source::TrainingData => RGBColor(140, 140, 140).to_rgba(),
                        Source::Model(m) => {
                            let [r, g, b] = m.colour();
                            RGBColor(r, g, b).to_rgba()
                        }
                    };
                    let width = if *src == Source::Heldout { 3 } else { 2 };
                    let pts: Vec<(f64, f64)> = c
                        .values
                        .iter()
                        .enumerate()
                        .map(|(l, v)| ((l + 1) as f64 / self.fps, *v))
                        .collect();
                    ch.draw_series(LineSeries::new(pts, col.stroke_width(width)))
                        .map_err(|e| err(&e))?
                        .label(src.to_string())
                        .legend(move |(x, y)| {
                            PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(width))
                        });
                }
                ch.configure_series_labels()
                    .position(SeriesLabelPosition::LowerLeft)
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 13))
                    .draw()
                    .map_err(|e| err(&e))?;
            }
            root.present().map_err(|e| err(&e))?;
        }
        let img = image::RgbImage::from_raw(wd, ht, buf)
            .ok_or_else(|| Error::parse(png, "figure buffer has the wrong size"))?;
        let mut bytes = Vec::new();
        img.write_to(
            &mut std::io::Cursor::new(&mut bytes),
            image::ImageFormat::Png,
        )
        .map_err(|e| err(&e))?;
        crate::io::write_bytes_atomic(png, &bytes)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn autocorrelation_of_known_series() {
        // alternating series: ρ(1) = −(n−1)/n, ρ(2) = (n−2)/n
        let x: Vec<f64> = (0..100)
            .map(|i| if i % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        let r = autocorrelation(&x, 2);
        assert!((r[0] + 0.99).abs() < 1e-12, "{r:?}");
        assert!((r[1] - 0.98).abs() < 1e-12, "{r:?}");
        assert_eq!(autocorrelation(&[2.0; 10], 3), vec![0.0; 3]);
        assert_eq!(autocorrelation(&[1.0, 2.0], 3)[2], 0.0);
    }

    #[test]
    fn autocorrelation_pairs_no_frames_across_a_cut() {
        // mean 6, Σ(x − 6)² = 154; lag-1 products within the clips 30 + 20 + 20 + 30,
        // across the cut (2 − 6)(10 − 6) = −16
        let x = [0.0, 1.0, 2.0, 10.0, 11.0, 12.0];
        let cut = autocorrelation_in(&x, &[0, 3], 1);
        let whole = autocorrelation(&x, 1);
        assert!((cut[0] - 100.0 / 154.0).abs() < 1e-12, "{cut:?}");
        assert!((whole[0] - 84.0 / 154.0).abs() < 1e-12, "{whole:?}");
        assert_eq!(autocorrelation_in(&x, &[0], 2), autocorrelation(&x, 2));
    }

    #[test]
    fn occupancy_kl_is_zero_at_the_stationary_distribution_and_grows_with_collapse() {
        let p = [0.5, 0.25, 0.25];
        let (kl, top) = occupancy_kl(&[0, 0, 1, 2], &p);
        assert!(kl.abs() < 1e-12);
        assert_eq!(top, 0.5);
        let (kl, top) = occupancy_kl(&[1, 1, 1, 1], &p);
        assert!((kl - 4f64.ln()).abs() < 1e-12);
        assert_eq!(top, 1.0);
    }

    #[test]
    fn medians_skip_missing_values() {
        assert_eq!(median(vec![3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(vec![4.0, 1.0, f64::NAN, 2.0, 3.0]), 2.5);
        assert!(median(vec![f64::NAN]).is_nan());
    }
}
