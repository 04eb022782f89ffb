//! Heatmaps of a figure over a grid of two parameters: one coloured cell per grid point,
//! a colour bar per panel, cells without a value (NaN: e.g. a run that never settled)
//! drawn in a colour of their own and named in the bar.

use std::path::Path;

use anyhow::{Result, anyhow};
use plotters::prelude::*;

use super::{DARK, register_font, tick_decimals, tick_label};

/// One heatmap: `values[iy][ix]` at (`x[ix]`, `y[iy]`).
#[derive(Clone, Debug)]
pub struct HeatPanel<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub values: Vec<Vec<f64>>,
    /// Colours by log10 of the value (values at or below 0 take the bar's low end).
    pub log: bool,
    /// The colour range; default: the finite values' range. Shared ranges make panels
    /// comparable.
    pub range: Option<(f64, f64)>,
    /// What a NaN cell means, for the colour bar.
    pub nan_label: &'a str,
}

/// The colour of NaN cells.
pub const NAN_COLOR: RGBColor = RGBColor(200, 200, 200);

/// A perceptually ordered map from dark blue through green to yellow (five stops of
/// viridis, linearly interpolated).
pub fn color_at(f: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let f = if f.is_finite() {
        f.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let pos = f * (STOPS.len() - 1) as f64;
    let i = (pos.floor() as usize).min(STOPS.len() - 2);
    let w = pos - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * w).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

impl HeatPanel<'_> {
    /// The colour scale's ends, in the scale's own units (log10 when `log`).
    fn scale(&self) -> (f64, f64) {
        let t = |v: f64| {
            if self.log {
                v.max(f64::MIN_POSITIVE).log10()
            } else {
                v
            }
        };
        let (lo, hi) = self.range.unwrap_or_else(|| {
            let finite = self
                .values
                .iter()
                .flatten()
                .copied()
                .filter(|v| v.is_finite());
            let lo = finite.clone().fold(f64::INFINITY, f64::min);
            let hi = finite.fold(f64::NEG_INFINITY, f64::max);
            if lo.is_finite() { (lo, hi) } else { (0.0, 1.0) }
        });
        let (lo, hi) = (t(lo), t(hi));
        if hi > lo {
            (lo, hi)
        } else {
            (lo - 0.5, lo + 0.5)
        }
    }

    fn fraction(&self, v: f64) -> f64 {
        let (lo, hi) = self.scale();
        let v = if self.log {
            v.max(f64::MIN_POSITIVE).log10()
        } else {
            v
        };
        (v - lo) / (hi - lo)
    }
}

/// The cell edges around grid points: midpoints between neighbours, half a spacing out at
/// the ends.
fn edges(points: &[f64]) -> Vec<f64> {
    match points.len() {
        0 => Vec::new(),
        1 => vec![points[0] - 0.5, points[0] + 0.5],
        n => {
            let mut e = Vec::with_capacity(n + 1);
            e.push(points[0] - (points[1] - points[0]) / 2.0);
            for w in points.windows(2) {
                e.push((w[0] + w[1]) / 2.0);
            }
            e.push(points[n - 1] + (points[n - 1] - points[n - 2]) / 2.0);
            e
        }
    }
}

/// Draws `panels` in a grid of `columns` columns under `title` into a PNG.
pub fn heatmaps(
    path: &Path,
    title: &str,
    panels: &[HeatPanel],
    columns: usize,
    size: (u32, u32),
) -> Result<()> {
    register_font();
    let err = |e: &dyn std::fmt::Display| anyhow!("plotting {}: {e}", path.display());
    if panels.is_empty() || columns == 0 {
        return Err(anyhow!("plotting {}: no panel", path.display()));
    }
    for p in panels {
        if p.values.len() != p.y.len() || p.values.iter().any(|r| r.len() != p.x.len()) {
            return Err(anyhow!(
                "plotting {}: panel '{}' has {} x {} values for a {} x {} grid",
                path.display(),
                p.title,
                p.values.first().map_or(0, Vec::len),
                p.values.len(),
                p.x.len(),
                p.y.len()
            ));
        }
    }
    let root = BitMapBackend::new(path, size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let body = root
        .titled(title, ("sans-serif", 24))
        .map_err(|e| err(&e))?;
    let rows = panels.len().div_ceil(columns);
    for (area, p) in body.split_evenly((rows, columns)).iter().zip(panels) {
        let (w, _) = area.dim_in_pixel();
        let (map_area, bar_area) = area.split_horizontally(w.saturating_sub(110));
        let (xe, ye) = (edges(&p.x), edges(&p.y));
        let (x0, x1) = (xe[0], *xe.last().unwrap());
        let (y0, y1) = (ye[0], *ye.last().unwrap());
        let mut chart = ChartBuilder::on(&map_area)
            .caption(p.title, ("sans-serif", 18))
            .margin(8)
            .x_label_area_size(42)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| err(&e))?;
        let (dx, dy) = (tick_decimals(x0, x1), tick_decimals(y0, y1));
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc(p.x_label)
            .y_desc(p.y_label)
            .label_style(("sans-serif", 13))
            .axis_desc_style(("sans-serif", 14))
            .x_label_formatter(&|v| tick_label(*v, dx))
            .y_label_formatter(&|v| tick_label(*v, dy))
            .draw()
            .map_err(|e| err(&e))?;
        let cells = p.values.iter().enumerate().flat_map(|(iy, row)| {
            let (xe, ye) = (&xe, &ye);
            row.iter().enumerate().map(move |(ix, v)| {
                let color = if v.is_nan() {
                    NAN_COLOR
                } else {
                    color_at(p.fraction(*v))
                };
                Rectangle::new([(xe[ix], ye[iy]), (xe[ix + 1], ye[iy + 1])], color.filled())
            })
        });
        chart.draw_series(cells).map_err(|e| err(&e))?;
        draw_bar(&bar_area, p, &err)?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

fn draw_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    p: &HeatPanel,
    err: &dyn Fn(&dyn std::fmt::Display) -> anyhow::Error,
) -> Result<()> {
    let (lo, hi) = p.scale();
    let mut chart = ChartBuilder::on(area)
        .margin_top(34)
        .margin_bottom(50)
        .margin_right(8)
        .y_label_area_size(62)
        .build_cartesian_2d(0.0..1.0, lo..hi)
        .map_err(|e| err(&e))?;
    let d = tick_decimals(lo, hi);
    let label = |v: &f64| {
        if p.log {
            format!("{:.0e}", 10f64.powf(*v))
        } else {
            tick_label(*v, d)
        }
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .disable_x_axis()
        .y_labels(6)
        .y_label_style(("sans-serif", 13))
        .y_label_formatter(&label)
        .draw()
        .map_err(|e| err(&e))?;
    let n = 64;
    chart
        .draw_series((0..n).map(|i| {
            let (a, b) = (i as f64 / n as f64, (i + 1) as f64 / n as f64);
            Rectangle::new(
                [(0.0, lo + (hi - lo) * a), (1.0, lo + (hi - lo) * b)],
                color_at((a + b) / 2.0).filled(),
            )
        }))
        .map_err(|e| err(&e))?;
    if p.values.iter().flatten().any(|v| v.is_nan()) {
        let (_, h) = area.dim_in_pixel();
        area.draw(&Rectangle::new(
            [(8, h as i32 - 40), (22, h as i32 - 26)],
            NAN_COLOR.filled(),
        ))
        .map_err(|e| err(&e))?;
        area.draw(&Text::new(
            p.nan_label.to_string(),
            (26, h as i32 - 40),
            ("sans-serif", 13).into_font().color(&DARK),
        ))
        .map_err(|e| err(&e))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cell_edges_lie_halfway_between_points() {
        assert_eq!(edges(&[0.0, 1.0, 3.0]), vec![-0.5, 0.5, 2.0, 4.0]);
        assert_eq!(edges(&[2.0]), vec![1.5, 2.5]);
    }

    #[test]
    fn the_colour_map_runs_from_its_first_to_its_last_stop() {
        assert_eq!(color_at(0.0), RGBColor(68, 1, 84));
        assert_eq!(color_at(1.0), RGBColor(253, 231, 37));
        assert_eq!(color_at(2.0), color_at(1.0));
        assert_eq!(color_at(f64::NAN), color_at(0.0));
    }

    #[test]
    fn a_grid_of_heatmaps_with_nan_cells_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("h.png");
        let panel = HeatPanel {
            title: "t",
            x_label: "x",
            y_label: "y",
            x: vec![0.0, 1.0, 2.0],
            y: vec![10.0, 20.0],
            values: vec![vec![1e-6, 1e-3, f64::NAN], vec![0.1, 1.0, 0.0]],
            log: true,
            range: None,
            nan_label: "never",
        };
        heatmaps(&path, "T", &[panel.clone(), panel.clone()], 2, (900, 400)).unwrap();
        assert!(std::fs::metadata(&path).unwrap().len() > 1000);
        let mut bad = panel;
        bad.values.pop();
        assert!(heatmaps(&path, "T", &[bad], 1, (400, 400)).is_err());
    }
}
