//! SVG plots of learning curves with plotters: one mean line and 95% band per method, dashed
//! reference lines (the expert, a "solved" threshold), the thesis's axis names.

use std::path::Path;

use anyhow::anyhow;
use plotters::prelude::*;

use crate::curves::Band;
use crate::files::write_atomically;

/// One method's curve on a panel.
pub struct Curve<'a> {
    /// Legend text.
    pub label: &'a str,
    /// Mean and band over seeds.
    pub band: &'a Band,
}

/// A horizontal reference line.
pub struct Line {
    /// Legend text.
    pub label: String,
    /// Its y value.
    pub y: f64,
}

/// Everything one SVG shows.
pub struct PanelPlot<'a> {
    /// Caption.
    pub title: &'a str,
    /// X axis name.
    pub x_label: &'a str,
    /// Y axis name.
    pub y_label: &'a str,
    /// The methods.
    pub curves: Vec<Curve<'a>>,
    /// Reference lines.
    pub lines: Vec<Line>,
}

const COLORS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// Writes the panel as an SVG at `path`, atomically (drawn in memory first).
pub fn draw(panel: &PanelPlot<'_>, path: &Path) -> anyhow::Result<()> {
    let mut svg = String::new();
    render(panel, path, &mut svg)?;
    write_atomically(path, svg.as_bytes())
}

/// Draws the panel into `svg`; `path` only names it in errors.
fn render(panel: &PanelPlot<'_>, path: &Path, svg: &mut String) -> anyhow::Result<()> {
    let err = |e: String| anyhow!("cannot draw {}: {e}", path.display());
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for c in &panel.curves {
        for i in 0..c.band.x.len() {
            x0 = x0.min(c.band.x[i]);
            x1 = x1.max(c.band.x[i]);
            y0 = y0.min(c.band.low[i]);
            y1 = y1.max(c.band.high[i]);
        }
    }
    for l in &panel.lines {
        y0 = y0.min(l.y);
        y1 = y1.max(l.y);
    }
    if !x0.is_finite() || !y0.is_finite() {
        return Err(err("no data".into()));
    }
    if x1 <= x0 {
        x1 = x0 + 1.0;
    }
    let pad = ((y1 - y0) * 0.05).max(1e-6);
    let (y0, y1) = (y0 - pad, y1 + pad);

    let root = SVGBackend::with_string(svg, (900, 560)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(e.to_string()))?;
    let mut chart = ChartBuilder::on(&root)
        .caption(panel.title, ("sans-serif", 22))
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(x0..x1, y0..y1)
        .map_err(|e| err(e.to_string()))?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label)
        .y_desc(panel.y_label)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(WHITE.mix(0.0))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    for (k, c) in panel.curves.iter().enumerate() {
        let color = COLORS[k % COLORS.len()];
        let b = c.band;
        if b.seeds > 1 {
            let outline: Vec<(f64, f64)> =
                b.x.iter()
                    .zip(&b.high)
                    .map(|(&x, &y)| (x, y))
                    .chain(b.x.iter().zip(&b.low).rev().map(|(&x, &y)| (x, y)))
                    .collect();
            chart
                .draw_series(std::iter::once(Polygon::new(outline, color.mix(0.18).filled())))
                .map_err(|e| err(e.to_string()))?;
        }
        // A step curve: each value holds until the next evaluation.
        let mut steps = Vec::with_capacity(2 * b.x.len());
        for i in 0..b.x.len() {
            if i > 0 {
                steps.push((b.x[i], b.mean[i - 1]));
            }
            steps.push((b.x[i], b.mean[i]));
        }
        chart
            .draw_series(LineSeries::new(steps, color.stroke_width(2)))
            .map_err(|e| err(e.to_string()))?
            .label(format!("{} (n = {})", c.label, b.seeds))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(2)));
    }
    for (k, l) in panel.lines.iter().enumerate() {
        let color = if k == 0 { BLACK } else { RGBColor(110, 110, 110) };
        chart
            .draw_series(DashedLineSeries::new(
                vec![(x0, l.y), (x1, l.y)],
                8,
                6,
                color.stroke_width(1),
            ))
            .map_err(|e| err(e.to_string()))?
            .label(l.label.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], color.stroke_width(1)));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK.mix(0.4))
        .label_font(("sans-serif", 15))
        .draw()
        .map_err(|e| err(e.to_string()))?;
    root.present().map_err(|e| err(e.to_string()))?;
    Ok(())
}
