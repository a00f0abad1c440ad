//! PNG plots of a probe against its reference data (plotters, bitmap backend).
//!
//! Text is drawn with plotters' pure-Rust `ab_glyph` path from DejaVu Sans, shipped in
//! `spillway-infra/assets/fonts/` (Bitstream Vera licence beside it), so plotting needs no system font
//! library or installed font.

use std::path::Path;
use std::sync::Once;

use plotters::prelude::*;

use super::reference::ReferenceSeries;

/// DejaVu Sans, embedded in the binary.
static FONT: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Registers the embedded font as plotters' `sans-serif` family (once per process).
fn register_fonts() -> Result<(), String> {
    static REGISTER: Once = Once::new();
    let mut result = Ok(());
    REGISTER.call_once(|| {
        result = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT)
            .map_err(|_| "plot: the embedded font DejaVuSans.ttf is not a valid font".to_string());
    });
    result
}

/// Plots the simulated series as a line and each reference as markers; writes `path` (PNG).
pub fn plot_probe(
    path: &Path,
    title: &str,
    y_label: &str,
    sim_label: &str,
    sim: (&[f64], &[f64]),
    refs: &[ReferenceSeries],
) -> Result<(), String> {
    draw(
        path,
        title,
        y_label,
        &[(sim_label.to_string(), sim.0, sim.1)],
        refs,
    )
}

/// Plots several series `(label, t, v)` as lines of different colours on one chart; writes `path`
/// (PNG). For comparing runs (`coupler compare`).
pub fn plot_series(
    path: &Path,
    title: &str,
    y_label: &str,
    series: &[(String, &[f64], &[f64])],
) -> Result<(), String> {
    draw(path, title, y_label, series, &[])
}

/// One chart: `lines` as lines (blue first), `refs` as markers, axes fitted to both.
fn draw(
    path: &Path,
    title: &str,
    y_label: &str,
    lines: &[(String, &[f64], &[f64])],
    refs: &[ReferenceSeries],
) -> Result<(), String> {
    register_fonts()?;
    let err = |e: &dyn std::fmt::Display| format!("plot {}: {e}", path.display());
    let points = lines
        .iter()
        .flat_map(|(_, t, v)| t.iter().zip(v.iter()))
        .chain(refs.iter().flat_map(|r| r.t.iter().zip(&r.v)));
    let (mut t_max, mut y_min, mut y_max) = (0.0f64, f64::INFINITY, f64::NEG_INFINITY);
    for (t, v) in points {
        t_max = t_max.max(*t);
        y_min = y_min.min(*v);
        y_max = y_max.max(*v);
    }
    if !y_min.is_finite() || !y_max.is_finite() {
        (y_min, y_max) = (0.0, 1.0);
    }
    if t_max <= 0.0 {
        t_max = 1.0;
    }
    let pad = ((y_max - y_min) * 0.05).max(1e-12);
    let root = BitMapBackend::new(path, (900, 600)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..t_max * 1.02, (y_min - pad)..(y_max + pad))
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("t [s]")
        .y_desc(y_label)
        .draw()
        .map_err(|e| err(&e))?;
    let line_colours = [BLUE, RED, BLACK, GREEN, MAGENTA, CYAN];
    for (k, (label, t, v)) in lines.iter().enumerate() {
        let c = line_colours[k % line_colours.len()];
        chart
            .draw_series(LineSeries::new(
                t.iter().copied().zip(v.iter().copied()),
                c.stroke_width(2),
            ))
            .map_err(|e| err(&e))?
            .label(label.as_str())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2)));
    }
    let marker_colours = [RED, BLACK, GREEN, MAGENTA];
    for (k, r) in refs.iter().enumerate() {
        let c = marker_colours[k % marker_colours.len()];
        chart
            .draw_series(
                r.t.iter()
                    .zip(&r.v)
                    .map(move |(t, v)| Circle::new((*t, *v), 4, c.filled())),
            )
            .map_err(|e| err(&e))?
            .label(r.label.as_str())
            .legend(move |(x, y)| Circle::new((x + 10, y), 4, c.filled()));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperLeft)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

/// Writes `dir/<probe>.png`, the probe `(t, v)` against `refs`, when there is something to compare;
/// a plotting failure is logged, never fatal (the numbers are in `summary.json`).
pub fn plot_probe_file(
    dir: &Path,
    case: &str,
    probe: &str,
    unit: &str,
    t: &[f64],
    v: &[f64],
    refs: &[ReferenceSeries],
) {
    if refs.is_empty() || t.is_empty() {
        return;
    }
    if let Err(e) = plot_probe(
        &dir.join(format!("{probe}.png")),
        &format!("{case}: {probe}"),
        &format!("{probe} [{unit}]"),
        "Spillway",
        (t, v),
        refs,
    ) {
        tracing::warn!("{e}");
    }
}
