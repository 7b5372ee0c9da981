//! `--plot FILE.png`: % JPHMM per comparison with 95 % Wilson intervals and
//! the 50 % (no preference) line; one panel per experiment.

use super::Analysis;
use crate::error::{Error, OptionError, Result};
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;

/// Checks a plot file given as `--flag`: its name ends in `.png`, and it is
/// not inside the results directory `results` (the analysis never writes
/// there). A results directory that cannot be resolved is left to the
/// analysis to report.
pub fn check_path(
    results: Option<&Path>,
    plot: &Path,
    flag: &'static str,
) -> std::result::Result<(), OptionError> {
    if !plot
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("png"))
    {
        return Err(OptionError::flag(
            flag,
            format!(
                "{}: the plot is written as PNG; give a file name ending in .png",
                plot.display()
            ),
        ));
    }
    let Some(dir) = results.and_then(|d| std::fs::canonicalize(d).ok()) else {
        return Ok(());
    };
    let parent = match plot.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    };
    if let Ok(parent) = std::fs::canonicalize(parent) {
        if parent.starts_with(&dir) {
            return Err(OptionError::flag(
                flag,
                format!(
                    "{}: refusing to write inside the results directory {} (analyse never writes there)",
                    plot.display(),
                    dir.display()
                ),
            ));
        }
    }
    Ok(())
}

/// Panel size in pixels.
const PANEL: (u32, u32) = (900, 520);

fn register_fonts() -> Result<()> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE.get_or_init(|| {
        plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            epaint_default_fonts::UBUNTU_LIGHT,
        )
        .is_ok()
    });
    if ok {
        Ok(())
    } else {
        Err(Error::invalid("cannot load the embedded plot font"))
    }
}

fn draw_err<E: std::fmt::Display>(e: E) -> Error {
    Error::invalid(format!("cannot draw the plot: {e}"))
}

/// Renders the plot as an RGB buffer of `width × height` pixels.
pub(crate) fn render_rgb(a: &Analysis) -> Result<(u32, u32, Vec<u8>)> {
    register_fonts()?;
    let k = a.experiments.len().max(1) as u32;
    let (w, h) = (PANEL.0, PANEL.1 * k);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let panels = root.split_evenly((k as usize, 1));
        for (e, area) in a.experiments.iter().zip(panels.iter()) {
            let labels: Vec<String> = e
                .rows
                .iter()
                .map(|r| format!("{} (n={})", r.label, r.total))
                .collect();
            let n = e.rows.len().max(1) as f64;
            let mut chart = ChartBuilder::on(area)
                .caption(
                    format!(
                        "JPHMM preference per comparison — experiment {}",
                        e.experiment
                    ),
                    ("sans-serif", 24),
                )
                .margin(16)
                .x_label_area_size(44)
                .y_label_area_size(64)
                .build_cartesian_2d(-0.5f64..(n - 0.5), 0f64..100f64)
                .map_err(draw_err)?;
            chart
                .configure_mesh()
                .disable_x_mesh()
                .x_labels(e.rows.len().max(1))
                .x_label_formatter(&|x| {
                    let i = x.round();
                    if (x - i).abs() < 1e-6 && i >= 0.0 {
                        labels.get(i as usize).cloned().unwrap_or_default()
                    } else {
                        String::new()
                    }
                })
                .y_labels(11)
                .y_label_formatter(&|y| format!("{y:.0}"))
                .max_light_lines(1)
                .light_line_style(RGBColor(235, 235, 235))
                .y_desc("% JPHMM chosen (95% Wilson interval)")
                .label_style(("sans-serif", 16))
                .axis_desc_style(("sans-serif", 17))
                .draw()
                .map_err(draw_err)?;
            let grey = RGBColor(110, 110, 110);
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(-0.5, 50.0), (n - 0.5, 50.0)],
                    8,
                    6,
                    grey.stroke_width(2),
                ))
                .map_err(draw_err)?
                .label("50%: no preference")
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 24, y)], grey.stroke_width(2))
                });
            let blue = RGBColor(31, 90, 180);
            for (i, r) in e.rows.iter().enumerate() {
                let x = i as f64;
                let cap = 0.08;
                let style = blue.stroke_width(2);
                chart
                    .draw_series([
                        PathElement::new(vec![(x, r.wilson_low), (x, r.wilson_high)], style),
                        PathElement::new(
                            vec![(x - cap, r.wilson_low), (x + cap, r.wilson_low)],
                            style,
                        ),
                        PathElement::new(
                            vec![(x - cap, r.wilson_high), (x + cap, r.wilson_high)],
                            style,
                        ),
                    ])
                    .map_err(draw_err)?;
            }
            chart
                .draw_series(
                    e.rows
                        .iter()
                        .enumerate()
                        .map(|(i, r)| Circle::new((i as f64, r.percent_jphmm), 6, blue.filled())),
                )
                .map_err(draw_err)?
                .label("% JPHMM")
                .legend(move |(x, y)| Circle::new((x + 12, y), 5, blue.filled()));
            chart
                .draw_series(e.rows.iter().enumerate().map(|(i, r)| {
                    Text::new(
                        format!("{:.0}%", r.percent_jphmm),
                        (i as f64 + 0.1, r.percent_jphmm),
                        ("sans-serif", 16).into_font().color(&BLACK),
                    )
                }))
                .map_err(draw_err)?;
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::LowerRight)
                .background_style(WHITE.mix(0.9))
                .border_style(BLACK)
                .label_font(("sans-serif", 16))
                .draw()
                .map_err(draw_err)?;
        }
        root.present().map_err(draw_err)?;
    }
    Ok((w, h, buf))
}

/// Renders the plot and writes it to `path` as PNG, atomically.
pub fn write_png(a: &Analysis, path: &Path) -> Result<()> {
    let (w, h, buf) = render_rgb(a)?;
    let img = image::RgbImage::from_raw(w, h, buf)
        .ok_or_else(|| Error::invalid("plot buffer has the wrong size"))?;
    let mut png = std::io::Cursor::new(Vec::new());
    img.write_to(&mut png, image::ImageFormat::Png)
        .map_err(|e| Error::invalid(format!("cannot encode the plot as PNG: {e}")))?;
    crate::io::write_bytes_atomic(path, png.get_ref())
}

/// Effects panel size in pixels.
const EFFECT_PANEL: (u32, u32) = (520, 340);

fn to_png(path: &Path, w: u32, h: u32, buf: Vec<u8>) -> Result<()> {
    let img = image::RgbImage::from_raw(w, h, buf)
        .ok_or_else(|| Error::invalid("plot buffer has the wrong size"))?;
    crate::plot::write_png(path, &img)
}

/// `--plot-effects FILE.png`: the mixed model's random effects — one row of
/// panels per comparison (per experiment), one panel per factor (subject,
/// JPHMM stimulus, comparison stimulus). Each panel is a caterpillar plot:
/// the conditional modes sorted, with ±1.96 conditional SDs; levels whose
/// interval excludes 0 are drawn in red and named.
pub(crate) fn render_effects_rgb(a: &Analysis) -> Result<(u32, u32, Vec<u8>)> {
    register_fonts()?;
    let rows: Vec<(&str, &super::mixed::MixedComparison)> = a
        .experiments
        .iter()
        .flat_map(|e| {
            e.mixed
                .iter()
                .flatten()
                .map(move |c| (e.experiment.as_str(), c))
        })
        .collect();
    if rows.is_empty() {
        return Err(Error::invalid(
            "--plot-effects: no mixed-model fit to draw (no comparison has trials)",
        ));
    }
    let cols = super::mixed::FACTORS.len();
    let (w, h) = (
        EFFECT_PANEL.0 * cols as u32,
        EFFECT_PANEL.1 * rows.len() as u32,
    );
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let panels = root.split_evenly((rows.len(), cols));
        for (ri, (exp, c)) in rows.iter().enumerate() {
            for (k, factor) in super::mixed::FACTORS.iter().enumerate() {
                let area = &panels[ri * cols + k];
                let title = if a.experiments.len() > 1 {
                    format!("{exp}: {} — {factor}", c.label)
                } else {
                    format!("{} — {factor}", c.label)
                };
                let Some(eff) = c.effects.iter().find(|e| e.factor == *factor) else {
                    let area = area.titled(&title, ("sans-serif", 17)).map_err(draw_err)?;
                    let why = if c.row.model == "none" {
                        "no fit: every response alike (see the notes)"
                    } else {
                        "not in the model (see the notes)"
                    };
                    area.draw(&Text::new(
                        why,
                        (30, 60),
                        ("sans-serif", 16)
                            .into_font()
                            .color(&RGBColor(110, 110, 110)),
                    ))
                    .map_err(draw_err)?;
                    continue;
                };
                let mut order: Vec<usize> = (0..eff.modes.len()).collect();
                order.sort_by(|&x, &y| eff.modes[x].total_cmp(&eff.modes[y]));
                let half = |i: usize| 1.96 * eff.mode_sds.get(i).copied().unwrap_or(0.0);
                let lim = order
                    .iter()
                    .map(|&i| eff.modes[i].abs() + half(i))
                    .fold(0.25f64, f64::max)
                    * 1.1;
                let n = order.len().max(1) as f64;
                let mut chart = ChartBuilder::on(area)
                    .caption(format!("{title} (SD {:.2})", eff.sd), ("sans-serif", 17))
                    .margin(10)
                    .x_label_area_size(30)
                    .y_label_area_size(52)
                    .build_cartesian_2d(-0.5f64..(n - 0.5), -lim..lim)
                    .map_err(draw_err)?;
                chart
                    .configure_mesh()
                    .disable_x_mesh()
                    .x_labels(0)
                    .x_desc(format!("{} levels, sorted", order.len()))
                    .y_desc("log-odds (±1.96 cond. SD)")
                    .y_labels(7)
                    .y_label_formatter(&|y| format!("{y:.1}"))
                    .light_line_style(RGBColor(235, 235, 235))
                    .label_style(("sans-serif", 13))
                    .axis_desc_style(("sans-serif", 14))
                    .draw()
                    .map_err(draw_err)?;
                let grey = RGBColor(110, 110, 110);
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(-0.5, 0.0), (n - 0.5, 0.0)],
                        6,
                        5,
                        grey.stroke_width(1),
                    ))
                    .map_err(draw_err)?;
                let blue = RGBColor(31, 90, 180);
                let red = RGBColor(200, 30, 30);
                for (rank, &i) in order.iter().enumerate() {
                    let (x, m, hw) = (rank as f64, eff.modes[i], half(i));
                    let out = hw > 0.0 && (m - hw > 0.0 || m + hw < 0.0);
                    let col = if out { red } else { blue };
                    chart
                        .draw_series([PathElement::new(
                            vec![(x, m - hw), (x, m + hw)],
                            col.stroke_width(1),
                        )])
                        .map_err(draw_err)?;
                    chart
                        .draw_series([Circle::new((x, m), 3, col.filled())])
                        .map_err(draw_err)?;
                    if out {
                        let y = if m > 0.0 { m + hw } else { m - hw };
                        chart
                            .draw_series([Text::new(
                                eff.levels[i].clone(),
                                (x, y),
                                ("sans-serif", 12).into_font().color(&red),
                            )])
                            .map_err(draw_err)?;
                    }
                }
            }
        }
        root.present().map_err(draw_err)?;
    }
    Ok((w, h, buf))
}

/// Renders the random-effects plot and writes it to `path` as PNG, atomically.
pub fn write_effects_png(a: &Analysis, path: &Path) -> Result<()> {
    let (w, h, buf) = render_effects_rgb(a)?;
    to_png(path, w, h, buf)
}

/// Power panel size in pixels.
const POWER_PANEL: (u32, u32) = (620, 420);

/// `jphmm power --plot FILE.png`: power against subjects, one panel per
/// comparison, one colour per pool size; solid lines the mixed model's LR
/// test, dashed the paper's χ²; the dotted line at 80 %.
pub(crate) fn render_power_rgb(rows: &[super::power::PowerRow]) -> Result<(u32, u32, Vec<u8>)> {
    register_fonts()?;
    let mut comps: Vec<(&str, &str, f64)> = Vec::new();
    for r in rows {
        if !comps.iter().any(|c| c.0 == r.comparison) {
            comps.push((&r.comparison, &r.label, r.percent));
        }
    }
    if comps.is_empty() {
        return Err(Error::invalid("power plot: nothing to draw"));
    }
    let ncol = comps.len().min(2);
    let nrow = comps.len().div_ceil(ncol);
    let (w, h) = (POWER_PANEL.0 * ncol as u32, POWER_PANEL.1 * nrow as u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    let palette = [
        RGBColor(31, 90, 180),
        RGBColor(200, 80, 20),
        RGBColor(40, 150, 60),
        RGBColor(150, 50, 160),
        RGBColor(120, 120, 20),
        RGBColor(20, 140, 150),
    ];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_err)?;
        let panels = root.split_evenly((nrow, ncol));
        for (ci, (comp, label, pct)) in comps.iter().enumerate() {
            let mine: Vec<&super::power::PowerRow> =
                rows.iter().filter(|r| r.comparison == *comp).collect();
            let smax = mine.iter().map(|r| r.subjects).max().unwrap_or(1) as f64;
            let smin = mine.iter().map(|r| r.subjects).min().unwrap_or(0) as f64;
            let pad = ((smax - smin) * 0.05).max(1.0);
            let mut chart = ChartBuilder::on(&panels[ci])
                .caption(
                    format!("{label}: {pct:.1}% JPHMM assumed"),
                    ("sans-serif", 19),
                )
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(52)
                .build_cartesian_2d((smin - pad)..(smax + pad), 0f64..1f64)
                .map_err(draw_err)?;
            chart
                .configure_mesh()
                .x_desc("subjects")
                .y_desc("power (p < 0.05)")
                .y_labels(6)
                .x_label_formatter(&|x| format!("{x:.0}"))
                .y_label_formatter(&|y| format!("{:.0}%", 100.0 * y))
                .light_line_style(RGBColor(235, 235, 235))
                .label_style(("sans-serif", 14))
                .axis_desc_style(("sans-serif", 15))
                .draw()
                .map_err(draw_err)?;
            let grey = RGBColor(110, 110, 110);
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(smin - pad, 0.8), (smax + pad, 0.8)],
                    2,
                    4,
                    grey.stroke_width(1),
                ))
                .map_err(draw_err)?
                .label("80%")
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], grey));
            let mut pools: Vec<u32> = mine.iter().map(|r| r.stimuli).collect();
            pools.sort_unstable();
            pools.dedup();
            for (pi, &pool) in pools.iter().enumerate() {
                let col = palette[pi % palette.len()];
                let mut pts: Vec<&&super::power::PowerRow> =
                    mine.iter().filter(|r| r.stimuli == pool).collect();
                pts.sort_by_key(|r| r.subjects);
                let mixed: Vec<(f64, f64)> = pts
                    .iter()
                    .map(|r| (r.subjects as f64, r.power_mixed))
                    .collect();
                let chi: Vec<(f64, f64)> = pts
                    .iter()
                    .map(|r| (r.subjects as f64, r.power_chi2))
                    .collect();
                chart
                    .draw_series(LineSeries::new(mixed.clone(), col.stroke_width(2)))
                    .map_err(draw_err)?
                    .label(format!("{pool} stimuli: mixed model"))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 24, y)], col.stroke_width(2))
                    });
                chart
                    .draw_series(mixed.iter().map(|&p| Circle::new(p, 4, col.filled())))
                    .map_err(draw_err)?;
                chart
                    .draw_series(DashedLineSeries::new(
                        chi.clone(),
                        7,
                        5,
                        col.stroke_width(2),
                    ))
                    .map_err(draw_err)?
                    .label(format!("{pool} stimuli: χ²"))
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 8, y)], col.stroke_width(2))
                    });
                chart
                    .draw_series(chi.iter().map(|&p| Circle::new(p, 4, col.stroke_width(1))))
                    .map_err(draw_err)?;
            }
            crate::plot::draw_legend(&mut chart).map_err(draw_err)?;
        }
        root.present().map_err(draw_err)?;
    }
    Ok((w, h, buf))
}

/// Renders the power plot and writes it to `path` as PNG, atomically.
pub fn write_power_png(rows: &[super::power::PowerRow], path: &Path) -> Result<()> {
    let (w, h, buf) = render_power_rgb(rows)?;
    to_png(path, w, h, buf)
}
