//! The paper's figures about pathlet space and the JPHMM, as PNG (plotters)
//! plus the numbers behind each as CSV.
//!
//! * **Figure 3(a)** — fraction of total pathlet variance retained against the
//!   number of PCA dimensions, for pathlet lengths 1, 2, 5, 10, 15, 20
//!   (`fig3a.png`, `fig3a.csv`: `length,dims,fraction`).
//! * **Figure 3(b)** — dimensions needed for 99 % of the variance against the
//!   pathlet length, for the data and for random data of the same variance
//!   (independent Gaussian points with each column's variance equal to the
//!   data's; `fig3b.png`, `fig3b.csv`: `length,data_dims,random_dims,full_dims`).
//! * **Figure 1(a)** — the training pathlets of one JPHMM state in the first
//!   three pathlet dimensions, marked by the Viterbi destination state
//!   (`o`, `+`, `.` for the three most frequent; `fig1a.png`,
//!   `fig1a.csv`: `state,destination,marker,l1,l2,l3`). The state shown is
//!   the one whose third most frequent destination has the most samples.
//!
//! Figure 3 uses the training part of the track (hold-out excluded), with the
//! offset-0 pathlets of at most [`FIG3_MAX_POINTS`] points (covariances up to
//! `20·(D+1)` square).

use crate::error::{Error, Result};
use crate::models::jphmm::Jphmm;
use crate::models::{BehaviourModel, ModelName};
use crate::pathlet::{pathlet_spectrum, pathlet_spectrum_in, scaled_points};
use crate::progress::Progress;
use crate::track::Track;
use plotters::prelude::*;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::path::{Path, PathBuf};

/// Pathlet lengths of Figure 3.
pub(crate) const FIG3_LENGTHS: [usize; 6] = [1, 2, 5, 10, 15, 20];
/// The progress units [`write_figures`] reports in all: one per Figure 3
/// length, and one for the end.
pub const WRITE_FIGURES_WORK: u64 = FIG3_LENGTHS.len() as u64 + 1;
/// Points used for Figure 3 (the start of the training part).
pub(crate) const FIG3_MAX_POINTS: usize = 30_000;

/// Registers the embedded font as plotters' `sans-serif` (once).
pub(crate) fn ensure_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            plotters::style::FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        );
    });
}

/// The numbers of Figure 3.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Figure3 {
    /// Pathlet lengths.
    pub lengths: Vec<usize>,
    /// For each length, the cumulative variance fraction for 1, 2, … dims.
    pub cumulative: Vec<Vec<f64>>,
    /// Dims needed for `fraction` of the variance, data.
    pub data_dims: Vec<usize>,
    /// Same for random data of the same per-column variance.
    pub random_dims: Vec<usize>,
    /// Full pathlet dimension `l·(D+1)`.
    pub full_dims: Vec<usize>,
    /// Variance fraction of panel (b).
    pub fraction: f64,
}

fn cumulative(vals: &[f64]) -> Vec<f64> {
    let tot: f64 = vals.iter().sum::<f64>().max(1e-300);
    let mut acc = 0.0;
    vals.iter()
        .map(|v| {
            acc += v;
            acc / tot
        })
        .collect()
}

/// Computes Figure 3 from a training track.
///
/// `time_share` weights the pathlets' time column as the models' pathlet
/// space does ([`crate::pathlet::DEFAULT_TIME_SHARE`]; `None`: the paper's).
pub fn figure3(
    train: &Track,
    lengths: &[usize],
    fraction: f64,
    time_share: Option<f64>,
    seed: u64,
) -> Result<Figure3> {
    let (mut pts, _, _) = scaled_points(train, time_share)?;
    let p = train.dims() + 1;
    pts.truncate(FIG3_MAX_POINTS * p);
    let m = pts.len() / p;
    // the clips' points up to the truncation (no pathlet spans a cut)
    let mut seg_points = Vec::new();
    let mut left = m;
    for k in crate::pathlet::point_lengths(train) {
        if left > 0 {
            seg_points.push(k.min(left));
            left -= k.min(left);
        }
    }
    // random data with the same per-column variance
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let sd: Vec<f64> = (0..p)
        .map(|j| {
            let mu = (0..m).map(|i| pts[i * p + j]).sum::<f64>() / m as f64;
            ((0..m).map(|i| (pts[i * p + j] - mu).powi(2)).sum::<f64>() / m as f64).sqrt()
        })
        .collect();
    let rnd: Vec<f64> = (0..m * p)
        .map(|i| {
            let z: f64 = StandardNormal.sample(&mut rng);
            sd[i % p] * z
        })
        .collect();
    let mut out = Figure3 {
        lengths: vec![],
        cumulative: vec![],
        data_dims: vec![],
        random_dims: vec![],
        full_dims: vec![],
        fraction,
    };
    for &l in lengths {
        if m / l < 2 {
            return Err(Error::invalid(format!(
                "track too short for pathlets of length {l}"
            )));
        }
        let cd = cumulative(&pathlet_spectrum_in(&pts, &seg_points, p, l, false)?);
        let cr = cumulative(&pathlet_spectrum(&rnd, p, l, false)?);
        let need = |c: &[f64]| {
            c.iter()
                .position(|&v| v >= fraction - 1e-12)
                .map_or(c.len(), |i| i + 1)
        };
        out.lengths.push(l);
        out.data_dims.push(need(&cd));
        out.random_dims.push(need(&cr));
        out.full_dims.push(l * p);
        out.cumulative.push(cd);
    }
    Ok(out)
}

fn plot_err(path: &Path, e: impl std::fmt::Display) -> Error {
    Error::parse(path, format!("cannot draw the figure: {e}"))
}

/// Writes `fig3a.png/csv` and `fig3b.png/csv` into `dir`.
pub fn write_figure3(f: &Figure3, dir: &Path) -> Result<Vec<PathBuf>> {
    ensure_font();
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let a_csv = dir.join("fig3a.csv");
    crate::io::write_atomic(&a_csv, |w| {
        writeln!(w, "length,dims,fraction")?;
        for (l, c) in f.lengths.iter().zip(&f.cumulative) {
            for (i, v) in c.iter().enumerate() {
                writeln!(w, "{l},{},{v}", i + 1)?;
            }
        }
        Ok(())
    })?;
    let b_csv = dir.join("fig3b.csv");
    crate::io::write_atomic(&b_csv, |w| {
        writeln!(w, "length,data_dims,random_dims,full_dims")?;
        for i in 0..f.lengths.len() {
            writeln!(
                w,
                "{},{},{},{}",
                f.lengths[i], f.data_dims[i], f.random_dims[i], f.full_dims[i]
            )?;
        }
        Ok(())
    })?;
    let a_png = dir.join("fig3a.png");
    {
        let xmax = 60usize.min(f.cumulative.iter().map(|c| c.len()).max().unwrap_or(1));
        let root = BitMapBackend::new(&a_png, (800, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(&a_png, e))?;
        let lo = f
            .cumulative
            .iter()
            .filter_map(|c| c.first())
            .copied()
            .fold(1.0f64, f64::min);
        let mut ch = ChartBuilder::on(&root)
            .caption(
                "Figure 3(a): variance retained vs PCA dimensions",
                ("sans-serif", 22),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..xmax as f64, (lo - 0.05).max(0.0)..1.0f64)
            .map_err(|e| plot_err(&a_png, e))?;
        ch.configure_mesh()
            .x_desc("number of pathlet PCA dimensions")
            .y_desc("fraction of total variance")
            .draw()
            .map_err(|e| plot_err(&a_png, e))?;
        for (i, (l, c)) in f.lengths.iter().zip(&f.cumulative).enumerate() {
            let col = Palette99::pick(i).to_rgba();
            let pts: Vec<(f64, f64)> = std::iter::once((0.0, 0.0))
                .chain(
                    c.iter()
                        .enumerate()
                        .take(xmax)
                        .map(|(k, v)| ((k + 1) as f64, *v)),
                )
                .filter(|p| p.1 >= lo - 0.05)
                .collect();
            ch.draw_series(LineSeries::new(pts, col.stroke_width(2)))
                .map_err(|e| plot_err(&a_png, e))?
                .label(format!("l = {l}"))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                });
        }
        ch.configure_series_labels()
            .position(SeriesLabelPosition::LowerRight)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| plot_err(&a_png, e))?;
        root.present().map_err(|e| plot_err(&a_png, e))?;
    }
    let b_png = dir.join("fig3b.png");
    {
        let ymax = f
            .random_dims
            .iter()
            .chain(&f.data_dims)
            .copied()
            .max()
            .unwrap_or(1) as f64
            * 1.05;
        let xmax = *f.lengths.iter().max().unwrap_or(&1) as f64 + 1.0;
        let root = BitMapBackend::new(&b_png, (800, 560)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| plot_err(&b_png, e))?;
        let mut ch = ChartBuilder::on(&root)
            .caption(
                format!(
                    "Figure 3(b): dimensions for {:.0}% of variance",
                    f.fraction * 100.0
                ),
                ("sans-serif", 22),
            )
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..xmax, 0f64..ymax)
            .map_err(|e| plot_err(&b_png, e))?;
        ch.configure_mesh()
            .x_desc("pathlet length l")
            .y_desc("PCA dimensions")
            .draw()
            .map_err(|e| plot_err(&b_png, e))?;
        for (name, dims, col) in [
            ("behaviour data", &f.data_dims, BLUE),
            ("random data", &f.random_dims, RED),
        ] {
            let pts: Vec<(f64, f64)> = f
                .lengths
                .iter()
                .zip(dims.iter())
                .map(|(&l, &d)| (l as f64, d as f64))
                .collect();
            ch.draw_series(LineSeries::new(pts.clone(), col.stroke_width(2)))
                .map_err(|e| plot_err(&b_png, e))?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(2))
                });
            ch.draw_series(pts.iter().map(|&p| Circle::new(p, 4, col.filled())))
                .map_err(|e| plot_err(&b_png, e))?;
        }
        ch.configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()
            .map_err(|e| plot_err(&b_png, e))?;
        root.present().map_err(|e| plot_err(&b_png, e))?;
    }
    Ok(vec![a_png, a_csv, b_png, b_csv])
}

/// The numbers of Figure 1(a).
#[derive(Debug, Clone, serde::Serialize)]
pub struct Figure1a {
    /// The state shown.
    pub state: usize,
    /// The three destination states marked `o`, `+`, `.`.
    pub destinations: Vec<usize>,
    /// `(destination, first three pathlet coordinates)` of every sample.
    pub samples: Vec<(usize, [f64; 3])>,
    /// Leave-one-out nearest-class-mean accuracy of predicting the destination
    /// (among the three) from the pathlet's full coordinates, and its chance level.
    pub nearest_mean_accuracy: f64,
    /// Accuracy of always guessing the most frequent of the three.
    pub chance_accuracy: f64,
}

/// Computes Figure 1(a): Viterbi-aligns the offset-0 long pathlets of the
/// training part of `track` with the JPHMM and collects, for one state `j`,
/// the pathlets `λ_n` with `q_n = j` and their destination `q_{n+1}`.
pub fn figure1a(model: &Jphmm, track: &Track) -> Result<Figure1a> {
    use crate::models::BehaviourModel;
    model.check_track(track)?;
    let info = model.training();
    let train = if track.frames() == info.track_frames {
        info.train_part(track)
    } else {
        track.clone()
    };
    let space = model.space();
    let pts = space.points(&train)?;
    let long = space
        .pathlets_in(&pts, &crate::pathlet::point_lengths(&train), false, 2)
        .long();
    if long.len() < 4 {
        return Err(Error::invalid("track too short for Figure 1(a)"));
    }
    let (_, path) = model.hmm().decode(&long.view())?;
    let m = space.dim();
    let k = model.hmm().n_states();
    let mut counts = vec![vec![0usize; k]; k];
    for n in 0..path.len() - 1 {
        counts[path[n]][path[n + 1]] += 1;
    }
    let top3 = |j: usize| {
        let mut d: Vec<usize> = (0..k).collect();
        d.sort_by(|&a, &b| counts[j][b].cmp(&counts[j][a]).then(a.cmp(&b)));
        d.truncate(3);
        d
    };
    let state = (0..k)
        .max_by_key(|&j| {
            let t = top3(j);
            (
                t.get(2).map_or(0, |&d| counts[j][d]),
                t.get(1).map_or(0, |&d| counts[j][d]),
            )
        })
        .unwrap_or(0);
    let dests = top3(state);
    let mut samples = Vec::new();
    let mut full: Vec<(usize, Vec<f64>)> = Vec::new();
    for n in 0..path.len() - 1 {
        if path[n] == state && dests.contains(&path[n + 1]) && counts[state][path[n + 1]] > 0 {
            let lam = &long.row(n)[m..];
            let c = [
                lam[0],
                *lam.get(1).unwrap_or(&0.0),
                *lam.get(2).unwrap_or(&0.0),
            ];
            samples.push((path[n + 1], c));
            full.push((path[n + 1], lam.to_vec()));
        }
    }
    // leave-one-out nearest class mean
    let mut correct = 0usize;
    let classes: Vec<usize> = dests
        .iter()
        .copied()
        .filter(|&d| counts[state][d] > 0)
        .collect();
    let sums: Vec<(Vec<f64>, usize)> = classes
        .iter()
        .map(|&c| {
            let mut s = vec![0.0; m];
            let mut n = 0;
            for (d, v) in &full {
                if *d == c {
                    s.iter_mut().zip(v).for_each(|(a, b)| *a += b);
                    n += 1;
                }
            }
            (s, n)
        })
        .collect();
    for (d, v) in &full {
        let mut best = (f64::INFINITY, usize::MAX);
        for (ci, &c) in classes.iter().enumerate() {
            let (s, n) = &sums[ci];
            let n_eff = if c == *d { n - 1 } else { *n };
            if n_eff == 0 {
                continue;
            }
            let dist: f64 = (0..m)
                .map(|i| {
                    let mu = (s[i] - if c == *d { v[i] } else { 0.0 }) / n_eff as f64;
                    (v[i] - mu).powi(2)
                })
                .sum();
            if dist < best.0 {
                best = (dist, c);
            }
        }
        if best.1 == *d {
            correct += 1;
        }
    }
    let n = full.len().max(1) as f64;
    let most = sums.iter().map(|s| s.1).max().unwrap_or(0) as f64;
    Ok(Figure1a {
        state,
        destinations: dests,
        samples,
        nearest_mean_accuracy: correct as f64 / n,
        chance_accuracy: most / n,
    })
}

/// Writes `fig1a.png` and `fig1a.csv` into `dir`.
pub fn write_figure1a(f: &Figure1a, dir: &Path) -> Result<Vec<PathBuf>> {
    ensure_font();
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let marker = |d: usize| match f.destinations.iter().position(|&x| x == d) {
        Some(0) => "o",
        Some(1) => "+",
        _ => ".",
    };
    let csv = dir.join("fig1a.csv");
    crate::io::write_atomic(&csv, |w| {
        writeln!(w, "state,destination,marker,l1,l2,l3")?;
        for (d, c) in &f.samples {
            writeln!(
                w,
                "{},{d},{},{},{},{}",
                f.state,
                marker(*d),
                c[0],
                c[1],
                c[2]
            )?;
        }
        Ok(())
    })?;
    let png = dir.join("fig1a.png");
    let range = |i: usize| {
        let lo = f
            .samples
            .iter()
            .map(|s| s.1[i])
            .fold(f64::INFINITY, f64::min);
        let hi = f
            .samples
            .iter()
            .map(|s| s.1[i])
            .fold(f64::NEG_INFINITY, f64::max);
        if lo.is_finite() && hi > lo {
            let pad = 0.05 * (hi - lo);
            (lo - pad)..(hi + pad)
        } else {
            -1.0..1.0
        }
    };
    draw_figure1a(f, &png, &range, &marker)?;
    Ok(vec![png, csv])
}

fn draw_figure1a(
    f: &Figure1a,
    png: &Path,
    range: &dyn Fn(usize) -> std::ops::Range<f64>,
    marker: &dyn Fn(usize) -> &'static str,
) -> Result<()> {
    let png = png.to_path_buf();
    let root = BitMapBackend::new(&png, (800, 700)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| plot_err(&png, e))?;
    let mut ch = ChartBuilder::on(&root)
        .caption(
            format!(
                "Figure 1(a): training pathlets of state {}, by destination state",
                f.state
            ),
            ("sans-serif", 20),
        )
        .margin(20)
        .build_cartesian_3d(range(0), range(1), range(2))
        .map_err(|e| plot_err(&png, e))?;
    ch.with_projection(|mut p| {
        p.pitch = 0.5;
        p.yaw = 0.6;
        p.scale = 0.85;
        p.into_matrix()
    });
    ch.configure_axes()
        .light_grid_style(BLACK.mix(0.1))
        .max_light_lines(4)
        .draw()
        .map_err(|e| plot_err(&png, e))?;
    let cols = [BLUE, RED, BLACK];
    for (i, &d) in f.destinations.iter().enumerate() {
        let pts: Vec<(f64, f64, f64)> = f
            .samples
            .iter()
            .filter(|s| s.0 == d)
            .map(|s| (s.1[0], s.1[1], s.1[2]))
            .collect();
        let col = cols[i.min(2)];
        let label = format!("{} to state {d} ({} samples)", marker(d), pts.len());
        let anno = match i {
            0 => ch.draw_series(
                pts.iter()
                    .map(|&p| Circle::new(p, 4, col.stroke_width(1)).into_dyn()),
            ),
            1 => ch.draw_series(
                pts.iter()
                    .map(|&p| Cross::new(p, 4, col.stroke_width(1)).into_dyn()),
            ),
            _ => ch.draw_series(
                pts.iter()
                    .map(|&p| Circle::new(p, 1, col.filled()).into_dyn()),
            ),
        }
        .map_err(|e| plot_err(&png, e))?;
        anno.label(label)
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, col.filled()));
    }
    ch.configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| plot_err(&png, e))?;
    root.present().map_err(|e| plot_err(&png, e))?;
    Ok(())
}

/// Draws Figures 3(a), 3(b) and (with a models directory) 1(a) into `out`;
/// returns the JSON summary (`files`, `fig3b`, `fig1a`). `progress` receives
/// [`WRITE_FIGURES_WORK`] units in all, except that 1(a), drawn only with a
/// models directory, reports none. Shared by `jphmm figures` and `jphmm demo`.
pub fn write_figures(
    track_path: &Path,
    models_dir: Option<&Path>,
    out: &Path,
    holdout: f64,
    seed: u64,
    progress: Progress,
) -> crate::Result<serde_json::Value> {
    let track = Track::read(track_path)?;
    let jphmm = match models_dir {
        Some(dir) => Some(
            Jphmm::load(&dir.join(ModelName::Jphmm.file_name())).map_err(|e| {
                crate::Error::invalid(format!(
                    "{e}; Figure 1(a) needs the JPHMM (train it with `jphmm train --only jphmm`)"
                ))
            })?,
        ),
        None => None,
    };
    let train = match &jphmm {
        Some(m) => {
            m.check_track(&track)?;
            if track.frames() != m.training().track_frames {
                return Err(crate::Error::parse(
                    track_path,
                    format!(
                        "track has {} frames but the models were trained on a track of {}",
                        track.frames(),
                        m.training().track_frames
                    ),
                ));
            }
            m.training().train_part(&track)
        }
        None => crate::models::split_holdout(&track, holdout)?.0,
    };
    // the models' own time share when they are given, else the default
    let time_share = jphmm
        .as_ref()
        .map_or(Some(crate::pathlet::DEFAULT_TIME_SHARE), |m| {
            m.space().time_share
        });
    let f3 = figure3(&train, &FIG3_LENGTHS, 0.99, time_share, seed)?;
    progress(FIG3_LENGTHS.len() as u64);
    let mut files = write_figure3(&f3, out)?;
    let mut f1 = None;
    if let Some(m) = &jphmm {
        let f = figure1a(m, &track)?;
        files.extend(write_figure1a(&f, out)?);
        f1 = Some(f);
    }
    let summary = serde_json::json!({
        "files": files.iter().map(|f| f.display().to_string()).collect::<Vec<_>>(),
        "fig3b": {"lengths": f3.lengths, "data_dims": f3.data_dims, "random_dims": f3.random_dims, "full_dims": f3.full_dims},
        "fig1a": f1.as_ref().map(|f| serde_json::json!({
            "state": f.state, "destinations": f.destinations, "samples": f.samples.len(),
            "nearest_mean_accuracy": f.nearest_mean_accuracy, "chance_accuracy": f.chance_accuracy,
        })),
    });
    Ok(summary)
}
