//! `--plot FILE.png`: % JPHMM per comparison with 95 % Wilson intervals and
//! the 50 % (no preference) line; one panel per experiment.

use super::Analysis;
use crate::error::{Error, Result};
use plotters::prelude::*;
use plotters::style::FontStyle;
use std::path::Path;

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
pub fn render_rgb(a: &Analysis) -> Result<(u32, u32, Vec<u8>)> {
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
