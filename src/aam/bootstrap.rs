//! The bootstrapped AAM tracker of paper section 6.1: "Several frames from
//! the sequence were marked up initially … and used to train an AAM. The
//! trained AAM was then used to match to each frame in the sequence … The
//! mean square matching errors were then analysed to determine on which
//! frames the AAM failed. The 10 worst frames were marked up and included in
//! the set used to train the AAM … This process was iterated until the worst
//! frames achieved acceptable tracking performance."
//!
//! Each round `N` ([`run`]):
//! 1. build an AAM ([`Aam::build`]) from every frame annotated so far (the
//!    annotation directory, [`crate::video::annotations`]), all of them as
//!    build frames;
//! 2. fit the whole video with it ([`super::fit`]), annotated frames as anchors;
//! 3. rank the other frames by matching error and write the `worst` ones to
//!    `OUT/round_N/` as `NNNNNN.png` plus the fitted points as a 1-based
//!    `NNNNNN.pts`, for correction (`jphmm annotate … --start OUT/round_N`).
//!    The worst frames are taken at least [`BootstrapOptions::spacing`]
//!    frames apart (worst first, skipping frames near one already taken;
//!    [`spaced`]):
//!    a failure lasts many frames, and ten neighbours of one failure add one
//!    example ten times where ten failures add ten;
//! 4. record the round in `OUT/rounds.csv`, the per-frame errors in
//!    `OUT/round_N/fit.csv`, and redraw `OUT/rounds.png` (error per frame,
//!    round by round: [`plot`]);
//! 5. stop when the worst frame's error is below `accept`, or after
//!    `max_rounds`; otherwise the annotator marks up the worst frames (an
//!    *oracle* — ground-truth landmarks — does so at once; a person does it
//!    with `jphmm annotate` and reruns the command, which continues from the
//!    annotations then present).
//!
//! When the loop ends, the model, track and landmarks of the round with the
//! lowest worst-frames matching error are written to `OUT/aam/`,
//! `OUT/track.track` and `OUT/landmarks.csv` (the matching error, not the
//! oracle, chooses: a real video has no oracle).
//!
//! `OUT/rounds.csv` columns: `round,annotated,median_error,worst_error,max_error,lost,`
//! `restarted,point_error_median,point_error_p99,point_error_max,seconds`
//! (`worst_error` is the mean of the `worst` largest errors; point errors,
//! fractions of the inter-ocular distance against the oracle, are empty
//! without one). With an oracle, `OUT/round_N/point_error.csv`
//! (`frame,point_error`) holds every frame's point error.

pub mod clips;

use super::fit::{self, Fitter, SearchOptions, VideoFit};
use super::{Aam, BuildOptions};
use crate::error::{Error, OptionError, Result};
use crate::stats::{median, quantile};
use crate::video::annotations;
use crate::video::file::Landmarked;
use crate::video::FrameSource;
use crate::video::Landmarks;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Options of [`run`]; `worst`, `spacing`, `max_rounds` and `accept` are
/// also `jphmm aam bootstrap`'s flags (each field's doc its `--help` line);
/// `variance` and `fit` are not flags and keep their defaults there.
#[derive(Debug, Clone, clap::Args)]
pub struct BootstrapOptions {
    /// Frames marked up per round.
    #[arg(long, default_value_t = 10)]
    pub worst: usize,
    /// The worst frames of a round are at least this many frames apart.
    #[arg(long, default_value_t = 25)]
    pub spacing: usize,
    /// Rounds at most.
    #[arg(long, default_value_t = 10)]
    pub max_rounds: usize,
    /// Stop when the worst frame's matching error is below this.
    #[arg(long, default_value_t = 0.03)]
    pub accept: f64,
    /// Combined variance the AAM keeps.
    #[arg(skip = BootstrapOptions::default().variance)]
    pub variance: f64,
    /// Fitting options.
    #[arg(skip)]
    pub fit: SearchOptions,
}

impl Default for BootstrapOptions {
    fn default() -> Self {
        BootstrapOptions {
            worst: 10,
            spacing: 25,
            max_rounds: 10,
            accept: 0.03,
            variance: 0.98,
            fit: SearchOptions::default(),
        }
    }
}

impl BootstrapOptions {
    /// At least one frame per round and one round; a finite `accept` ≥ 0.
    /// The error names the flag and the `[source]` key.
    pub fn check(&self) -> std::result::Result<(), OptionError> {
        if self.worst == 0 {
            return Err(OptionError::keyed(
                "worst",
                "source.worst",
                "needs at least 1 frame per round",
            ));
        }
        if self.max_rounds == 0 {
            return Err(OptionError::keyed(
                "max-rounds",
                "source.max_rounds",
                "needs at least 1 round",
            ));
        }
        let a = self.accept;
        if !(a.is_finite() && a >= 0.0) {
            return Err(OptionError::keyed(
                "accept",
                "source.accept",
                format!("{a} must be a number ≥ 0"),
            ));
        }
        Ok(())
    }
}

/// One round's numbers.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Round {
    /// Round number (0-based).
    pub round: usize,
    /// Annotated frames the AAM was built from.
    pub annotated: usize,
    /// Median matching error over all frames.
    pub median_error: f64,
    /// Mean matching error of the `worst` worst unannotated frames.
    pub worst_error: f64,
    /// Largest matching error.
    pub max_error: f64,
    /// Lost frames.
    pub lost: usize,
    /// Frames whose search was restarted after an error jump.
    pub restarted: usize,
    /// The worst unannotated frames, worst first.
    pub worst_frames: Vec<usize>,
    /// Point errors against the oracle (median, p99, max), if there is one.
    pub point_error: Option<[f64; 3]>,
    /// Wall-clock seconds of the round.
    pub seconds: f64,
}

/// How the loop ended.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// The worst frames' error fell below `accept`.
    Accepted,
    /// `max_rounds` were run.
    MaxRounds,
    /// The worst frames need mark-up: they are in this directory.
    NeedsMarkup(PathBuf),
}

/// Everything the loop produced.
#[derive(Debug, Clone)]
pub struct Report {
    /// Every round.
    pub rounds: Vec<Round>,
    /// Per-frame matching errors of every round.
    pub errors: Vec<Vec<f64>>,
    /// Per-frame point errors (vs the oracle) of every round, if there is one.
    pub point_errors: Vec<Vec<f64>>,
    /// How it ended.
    pub outcome: Outcome,
}

/// Directory of round `n`'s frames for mark-up.
pub fn round_dir(out: &Path, n: usize) -> PathBuf {
    out.join(format!("round_{n}"))
}

fn write_rounds_csv(path: &Path, rounds: &[Round]) -> Result<()> {
    crate::io::write_atomic(path, |w| {
        writeln!(w, "round,annotated,median_error,worst_error,max_error,lost,restarted,point_error_median,point_error_p99,point_error_max,seconds")?;
        for r in rounds {
            let p = r.point_error.map_or(",,".to_string(), |p| {
                format!("{:.6},{:.6},{:.6}", p[0], p[1], p[2])
            });
            writeln!(
                w,
                "{},{},{:.6},{:.6},{:.6},{},{},{p},{:.1}",
                r.round,
                r.annotated,
                r.median_error,
                r.worst_error,
                r.max_error,
                r.lost,
                r.restarted,
                r.seconds
            )?;
        }
        Ok(())
    })
}

/// The loop (see the module docs). `oracle(frame)` gives ground-truth points
/// for a frame; `on_round` is called after each round; `progress` receives
/// one unit per frame fitted.
#[allow(clippy::too_many_arguments)]
pub fn run(
    frames: &dyn FrameSource,
    annotations_dir: &Path,
    out: &Path,
    opts: &BootstrapOptions,
    oracle: Option<&(dyn Fn(usize) -> Result<Landmarks> + Sync)>,
    on_round: &dyn Fn(&Round),
    progress: super::Progress,
) -> Result<Report> {
    opts.check()?;
    let n = frames.len();
    std::fs::create_dir_all(out).map_err(|e| Error::io(out, e))?;
    let mut rounds: Vec<Round> = Vec::new();
    let mut errors = Vec::new();
    let mut point_errors = Vec::new();
    // The round with the lowest worst-frames error so far: (error, model, fit).
    let mut best: Option<(f64, Aam, VideoFit)> = None;
    let mut outcome = Outcome::MaxRounds;
    for round in 0..opts.max_rounds {
        let t0 = std::time::Instant::now();
        let ann = read_annotations(annotations_dir, n, frames.size())?;
        let aam = build_from(frames, &ann, annotations_dir, opts)?;
        let fitter = Fitter::new(&aam, &opts.fit)?;
        let vf = fitter.fit_video(frames, &ann, None, progress)?;
        let e: Vec<f64> = vf.frames.iter().map(|f| f.error).collect();
        let mut ranked: Vec<usize> = (0..n).filter(|i| !ann.contains_key(i)).collect();
        ranked.sort_by(|&a, &b| e[b].total_cmp(&e[a]).then(a.cmp(&b)));
        let worst = spaced(&ranked, opts.worst, opts.spacing);
        let dir = round_dir(out, round);
        std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
        vf.write_errors_csv(&dir.join("fit.csv"))?;
        write_for_markup(&dir, frames, &vf, &worst)?;
        let pe = match oracle {
            Some(o) => {
                let (v, summary) = oracle_point_errors(&dir, &vf, &ranked, o)?;
                point_errors.push(v);
                Some(summary)
            }
            None => None,
        };
        let r = Round {
            round,
            annotated: ann.len(),
            median_error: median(&e),
            worst_error: worst.iter().map(|&f| e[f]).sum::<f64>() / worst.len().max(1) as f64,
            max_error: worst.first().map_or(0.0, |&f| e[f]),
            lost: vf.lost(),
            restarted: vf.restarted(),
            worst_frames: worst.clone(),
            point_error: pe,
            seconds: t0.elapsed().as_secs_f64(),
        };
        on_round(&r);
        let accepted = r.max_error < opts.accept;
        let score = r.worst_error;
        rounds.push(r);
        errors.push(e);
        write_rounds_csv(&out.join("rounds.csv"), &rounds)?;
        plot(
            &Report {
                rounds: rounds.clone(),
                errors: errors.clone(),
                point_errors: point_errors.clone(),
                outcome: Outcome::MaxRounds,
            },
            &out.join("rounds.png"),
        )?;
        if best.as_ref().map_or(true, |b| score < b.0) {
            best = Some((score, aam, vf));
        }
        if accepted {
            outcome = Outcome::Accepted;
            break;
        }
        if round + 1 == opts.max_rounds {
            break;
        }
        match oracle {
            Some(o) => {
                for &f in &worst {
                    annotations::write_pts(&annotations::pts_path(annotations_dir, f), &o(f)?)?;
                }
            }
            None => {
                outcome = Outcome::NeedsMarkup(dir);
                break;
            }
        }
    }
    let (_, aam, vf) = best.expect("at least one round");
    aam.save(&out.join("aam"))?;
    fit::write_landmarks_csv(&out.join("landmarks.csv"), &vf.landmarks())?;
    let all = Landmarked::all(frames, vf.landmarks(), "fitted landmarks")?;
    let track = aam.project(&all, &|_| {})?;
    track.write(&out.join("track.track"))?;
    let report = Report {
        rounds,
        errors,
        point_errors,
        outcome,
    };
    Ok(report)
}

/// The annotations in `dir`, checked: one point count, frames and points
/// inside a video of `n` frames of `size`, and at least 2 frames.
fn read_annotations(dir: &Path, n: usize, size: (u32, u32)) -> Result<BTreeMap<usize, Landmarks>> {
    let ann = annotations::read_dir(dir, None, false)?;
    let np = ann.values().next().map_or(0, |l| l.len());
    if let Some((&f, l)) = ann.iter().find(|(_, l)| l.len() != np) {
        return Err(Error::parse(
            annotations::pts_path(dir, f),
            format!("{} points, but the other annotations have {np}", l.len()),
        ));
    }
    annotations::check_against_video(dir, &ann, n, size)?;
    if ann.len() < 2 {
        return Err(Error::parse(
            dir,
            format!(
                "{} annotated frame(s): building an AAM needs at least 2",
                ann.len()
            ),
        ));
    }
    Ok(ann)
}

/// A round's AAM, built from every annotated frame of `frames`.
fn build_from(
    frames: &dyn FrameSource,
    ann: &BTreeMap<usize, Landmarks>,
    annotations_dir: &Path,
    opts: &BootstrapOptions,
) -> Result<Aam> {
    let view = Landmarked::new(frames, ann, &annotations_dir.display().to_string())?;
    let (aam, _) = Aam::build(
        &view,
        &BuildOptions {
            frames: ann.len(),
            variance: opts.variance,
            held_out: 0,
            ..Default::default()
        },
        &|_| {},
    )?;
    Ok(aam)
}

/// Writes the image and the fitted points of each of the `worst` frames to
/// the round directory `dir`, for mark-up.
fn write_for_markup(
    dir: &Path,
    frames: &dyn FrameSource,
    vf: &VideoFit,
    worst: &[usize],
) -> Result<()> {
    for &f in worst {
        let img = frames.image(f)?;
        write_png(&annotations::png_path(dir, f), &img)?;
        annotations::write_pts(&annotations::pts_path(dir, f), &vf.frames[f].landmarks)?;
    }
    Ok(())
}

/// Every frame's point error against the `oracle`, written to
/// `dir/point_error.csv`, with the median, 99th percentile and maximum over
/// the frames not annotated (`ranked`).
fn oracle_point_errors(
    dir: &Path,
    vf: &VideoFit,
    ranked: &[usize],
    oracle: &(dyn Fn(usize) -> Result<Landmarks> + Sync),
) -> Result<(Vec<f64>, [f64; 3])> {
    let v: Vec<f64> = (0..vf.frames.len())
        .map(|i| Ok(fit::point_error(&vf.frames[i].landmarks, &oracle(i)?)))
        .collect::<Result<_>>()?;
    let un: Vec<f64> = ranked.iter().map(|&i| v[i]).collect();
    crate::io::write_atomic(&dir.join("point_error.csv"), |w| {
        writeln!(w, "frame,point_error")?;
        for (i, e) in v.iter().enumerate() {
            writeln!(w, "{i},{e:.6}")?;
        }
        Ok(())
    })?;
    let summary = [
        median(&un),
        quantile(&un, 0.99),
        un.iter().copied().fold(0.0, f64::max),
    ];
    Ok((v, summary))
}

/// `k` frames of `ranked` (worst first): worst first, each at least
/// `spacing` frames from every frame already taken; when fewer than `k` are
/// that far apart (a short video), the next worst of the rest fill up.
/// Returned worst first.
pub fn spaced(ranked: &[usize], k: usize, spacing: usize) -> Vec<usize> {
    let mut taken = vec![false; ranked.len()];
    let mut out: Vec<usize> = Vec::with_capacity(k);
    for (j, &f) in ranked.iter().enumerate() {
        if out.len() == k {
            break;
        }
        if out.iter().all(|&g| f.abs_diff(g) >= spacing) {
            out.push(f);
            taken[j] = true;
        }
    }
    for (j, &f) in ranked.iter().enumerate() {
        if out.len() == k {
            break;
        }
        if !taken[j] {
            out.push(f);
        }
    }
    let rank: std::collections::HashMap<usize, usize> =
        ranked.iter().enumerate().map(|(j, &f)| (f, j)).collect();
    out.sort_by_key(|f| rank[f]);
    out
}

fn draw_err<E: std::fmt::Display>(e: E) -> Error {
    Error::invalid(format!("cannot draw the plot: {e}"))
}

/// Plots the error per frame, round by round (point error against the
/// oracle when there is one, else the matching error), to a PNG.
pub fn plot(r: &Report, path: &Path) -> Result<()> {
    use plotters::prelude::*;
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE.get_or_init(|| {
        plotters::style::register_font(
            "sans-serif",
            plotters::style::FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        )
        .is_ok()
    });
    if !ok {
        return Err(Error::invalid("cannot load the embedded plot font"));
    }
    let (series, ylabel, scale) = if r.point_errors.is_empty() {
        (
            &r.errors,
            "matching error (mean square, normalised texture)",
            1.0,
        )
    } else {
        (
            &r.point_errors,
            "point error (% of inter-ocular distance)",
            100.0,
        )
    };
    let n = series.first().map_or(1, |s| s.len()).max(2);
    let ymax = series
        .iter()
        .flatten()
        .map(|v| v * scale)
        .fold(0.0f64, f64::max)
        .max(1e-6)
        * 1.05;
    let (w, h) = (1000u32, 560u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Bootstrapped AAM tracking: error per frame, round by round",
                ("sans-serif", 24),
            )
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d(0f64..(n - 1) as f64, 0f64..ymax)
            .map_err(draw_err)?;
        chart
            .configure_mesh()
            .x_desc("frame")
            .y_desc(ylabel)
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(draw_err)?;
        let k = series.len().max(1);
        for (ri, s) in series.iter().enumerate() {
            let t = if k == 1 {
                1.0
            } else {
                ri as f64 / (k - 1) as f64
            };
            let col = RGBColor(
                (220.0 * (1.0 - t)) as u8 + 20,
                (60.0 + 80.0 * t) as u8,
                (60.0 + 180.0 * t) as u8,
            );
            // Thin out long videos to at most ~4000 points (max per bucket, so spikes stay).
            let step = s.len().div_ceil(4000).max(1);
            let pts: Vec<(f64, f64)> = s
                .chunks(step)
                .enumerate()
                .map(|(j, c)| {
                    (
                        (j * step) as f64,
                        c.iter().copied().fold(0.0, f64::max) * scale,
                    )
                })
                .collect();
            chart
                .draw_series(LineSeries::new(pts, col.stroke_width(1)))
                .map_err(draw_err)?
                .label(format!(
                    "round {} ({} annotated)",
                    r.rounds[ri].round, r.rounds[ri].annotated
                ))
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], col));
        }
        crate::plot::draw_legend(&mut chart).map_err(draw_err)?;
        root.present().map_err(draw_err)?;
    }
    let img = image::RgbImage::from_raw(w, h, buf).expect("w·h·3 buffer");
    write_png(path, &img)
}

/// Reads ground-truth landmarks for an oracle: a landmark CSV (every frame,
/// or sparse) or an annotation directory.
pub fn read_oracle(path: &Path) -> Result<BTreeMap<usize, Landmarks>> {
    crate::video::file::read_landmarks(path)
}

pub use crate::plot::write_png;
