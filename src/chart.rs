//! Plain x–y figures for the batch protocols (range against a parameter, scatter plots
//! against range), PNG and SVG, in the style of the throw's figures (src/plots.rs).

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::plots::{colour, register_font, FAMILY};

/// One series: points joined by lines, or a scatter.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub joined: bool,
}

/// One set of axes.
pub struct Panel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
}

fn err<E: std::fmt::Display>(e: E) -> String {
    e.to_string()
}

fn bounds(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !(lo.is_finite() && hi.is_finite()) {
        return (-1.0, 1.0);
    }
    let pad = if hi > lo {
        0.06 * (hi - lo)
    } else {
        0.5 * lo.abs().max(1.0)
    };
    (lo - pad, hi + pad)
}

fn draw<DB: DrawingBackend>(
    title: &str,
    panels: &[Panel],
    root: &DrawingArea<DB, Shift>,
) -> Result<(), String> {
    root.fill(&WHITE).map_err(err)?;
    let area = root.titled(title, (FAMILY, 22)).map_err(err)?;
    let cols = panels.len().clamp(1, 2);
    let rows = panels.len().div_ceil(cols);
    let areas = area.split_evenly((rows, cols));
    for (p, area) in panels.iter().zip(&areas) {
        let (x0, x1) = bounds(p.series.iter().flat_map(|s| s.points.iter().map(|q| q.0)));
        let (y0, y1) = bounds(p.series.iter().flat_map(|s| s.points.iter().map(|q| q.1)));
        let mut chart = ChartBuilder::on(area)
            .caption(&p.title, (FAMILY, 16))
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(62)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc(p.x_label.as_str())
            .y_desc(p.y_label.as_str())
            .label_style((FAMILY, 13))
            .axis_desc_style((FAMILY, 14))
            .light_line_style(RGBColor(240, 240, 240))
            .bold_line_style(RGBColor(215, 215, 215))
            .draw()
            .map_err(err)?;
        for (i, s) in p.series.iter().enumerate() {
            let c = colour(i);
            let anno = if s.joined {
                chart
                    .draw_series(LineSeries::new(s.points.iter().copied(), c.stroke_width(2)))
                    .map_err(err)?;
                chart
                    .draw_series(s.points.iter().map(|&q| Circle::new(q, 3, c.filled())))
                    .map_err(err)?
            } else {
                chart
                    .draw_series(s.points.iter().map(|&q| Circle::new(q, 3, c.filled())))
                    .map_err(err)?
            };
            anno.label(s.label.as_str())
                .legend(move |(x, y)| Circle::new((x + 8, y), 4, c.filled()));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(200, 200, 200))
            .label_font((FAMILY, 13))
            .position(SeriesLabelPosition::UpperLeft)
            .draw()
            .map_err(err)?;
    }
    root.present().map_err(err)
}

/// Write `<dir>/<stem>.png` and `.svg`; returns the paths.
pub fn write(
    dir: &Path,
    stem: &str,
    title: &str,
    panels: &[Panel],
) -> Result<Vec<PathBuf>, String> {
    register_font()?;
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let rows = panels.len().div_ceil(2).max(1) as u32;
    let size = (if panels.len() > 1 { 1200 } else { 800 }, 120 + 420 * rows);
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    draw(
        title,
        panels,
        &BitMapBackend::new(&png, size).into_drawing_area(),
    )?;
    draw(
        title,
        panels,
        &SVGBackend::new(&svg, size).into_drawing_area(),
    )?;
    Ok(vec![png, svg])
}
