//! PNG line plots. Text is drawn with a font compiled into the binary (DejaVu Sans from
//! the `dejavu` crate through plotters' ab_glyph backend), so plotting needs no system
//! font library on a fresh machine.
//!
//! A [`Figure`] is a title over one or more [`Panel`]s stacked vertically; a panel holds
//! curves ([`Series`], solid, dashed or dotted) and point [`Marker`]s, each with an
//! optional legend entry.

mod heatmap;

use std::path::Path;
use std::sync::Once;

use anyhow::{Result, anyhow};
use plotters::chart::SeriesLabelPosition;
use plotters::coord::Shift;
use plotters::coord::cartesian::Cartesian2d;
use plotters::coord::ranged1d::{Ranged, ValueFormatter};
use plotters::coord::types::RangedCoordf64;
use plotters::element::DashedPathElement;
use plotters::prelude::*;
use plotters::style::FontStyle;

pub use heatmap::{HeatPanel, heatmaps};
pub use plotters::style::RGBColor;

fn register_font() {
    static FONT: Once = Once::new();
    FONT.call_once(|| {
        plotters::style::register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
            .unwrap_or_else(|_| panic!("the bundled DejaVu font is valid"));
    });
}

pub const BLUE: RGBColor = RGBColor(31, 119, 180);
pub const RED: RGBColor = RGBColor(214, 39, 40);
pub const GREEN: RGBColor = RGBColor(44, 160, 44);
pub const ORANGE: RGBColor = RGBColor(255, 127, 14);
pub const PURPLE: RGBColor = RGBColor(148, 103, 189);
pub const DARK: RGBColor = RGBColor(0, 0, 0);
pub const GRAY: RGBColor = RGBColor(128, 128, 128);

/// The colours curves get, in order, when they name none.
pub const PALETTE: [RGBColor; 6] = [BLUE, RED, GREEN, ORANGE, PURPLE, DARK];

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum LineStyle {
    #[default]
    Solid,
    Dashed,
    Dotted,
}

/// One curve. An empty label keeps it out of the legend.
#[derive(Clone, Debug)]
pub struct Series<'a> {
    pub label: &'a str,
    pub points: Vec<(f64, f64)>,
    pub style: LineStyle,
    /// Default: the palette colour of the curve's index in its panel.
    pub color: Option<RGBColor>,
    pub width: u32,
}

impl<'a> Series<'a> {
    pub fn new(label: &'a str, points: Vec<(f64, f64)>) -> Self {
        Series {
            label,
            points,
            style: LineStyle::Solid,
            color: None,
            width: 2,
        }
    }

    pub fn dashed(mut self) -> Self {
        self.style = LineStyle::Dashed;
        self
    }

    pub fn dotted(mut self) -> Self {
        self.style = LineStyle::Dotted;
        self
    }

    pub fn color(mut self, color: RGBColor) -> Self {
        self.color = Some(color);
        self
    }

    pub fn width(mut self, width: u32) -> Self {
        self.width = width;
        self
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MarkerShape {
    Circle,
    Square,
    Triangle,
    Cross,
}

/// A point marked with a shape. An empty label keeps it out of the legend.
#[derive(Clone, Debug)]
pub struct Marker<'a> {
    pub label: &'a str,
    pub at: (f64, f64),
    pub shape: MarkerShape,
    pub color: RGBColor,
    /// Half the size in pixels.
    pub size: u32,
}

impl<'a> Marker<'a> {
    pub fn new(label: &'a str, at: (f64, f64), shape: MarkerShape, color: RGBColor) -> Self {
        Marker {
            label,
            at,
            shape,
            color,
            size: 6,
        }
    }
}

/// Where a panel's legend goes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Legend {
    #[default]
    UpperRight,
    UpperLeft,
    LowerRight,
    LowerLeft,
    MiddleRight,
    Hidden,
}

/// One set of axes.
#[derive(Clone, Debug)]
pub struct Panel<'a> {
    /// Shown above the axes when not empty.
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
    pub series: Vec<Series<'a>>,
    pub markers: Vec<Marker<'a>>,
    /// Same scale on both axes (for x-y paths): the range of one axis is widened.
    pub equal_axes: bool,
    /// Fixed ranges; default: the data with 5 % padding.
    pub x_range: Option<(f64, f64)>,
    pub y_range: Option<(f64, f64)>,
    /// Logarithmic y axis; points at or below zero are left out.
    pub y_log: bool,
    pub legend: Legend,
}

impl<'a> Panel<'a> {
    pub fn new(x_label: &'a str, y_label: &'a str) -> Self {
        Panel {
            title: "",
            x_label,
            y_label,
            series: Vec::new(),
            markers: Vec::new(),
            equal_axes: false,
            x_range: None,
            y_range: None,
            y_log: false,
            legend: Legend::default(),
        }
    }
}

/// A title over panels stacked top to bottom.
#[derive(Clone, Debug)]
pub struct Figure<'a> {
    pub title: &'a str,
    pub panels: Vec<Panel<'a>>,
    /// Width and height in pixels.
    pub size: (u32, u32),
}

impl<'a> Figure<'a> {
    /// 1000 pixels wide, 620 high for one panel, 330 more per further panel.
    pub fn new(title: &'a str, panels: Vec<Panel<'a>>) -> Self {
        let n = panels.len().max(1) as u32;
        Figure {
            title,
            panels,
            size: (1000, 620 + 330 * (n - 1)),
        }
    }
}

/// The range of the finite points of every curve and marker, padded by 5 % (x and y).
fn bounds(panel: &Panel) -> ((f64, f64), (f64, f64)) {
    let pts = panel
        .series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .chain(panel.markers.iter().map(|m| m.at))
        .filter(|p| p.0.is_finite() && p.1.is_finite());
    let (mut x0, mut x1, mut y0, mut y1) = (
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    );
    for (x, y) in pts {
        x0 = x0.min(x);
        x1 = x1.max(x);
        y0 = y0.min(y);
        y1 = y1.max(y);
    }
    if !x0.is_finite() {
        return ((0.0, 1.0), (0.0, 1.0));
    }
    let pad = |a: f64, b: f64| {
        let m = ((b - a) * 0.05).max(1e-9 * (1.0 + a.abs().max(b.abs())));
        (a - m, b + m)
    };
    (pad(x0, x1), pad(y0, y1))
}

/// Widens one of the ranges so that a unit on x and on y take the same number of pixels
/// in a plotting area `width` x `height`.
pub fn equalize(
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
    width: u32,
    height: u32,
) -> ((f64, f64), (f64, f64)) {
    let (w, h) = (f64::from(width.max(1)), f64::from(height.max(1)));
    let per_px = ((x1 - x0) / w).max((y1 - y0) / h);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    (
        (cx - per_px * w / 2.0, cx + per_px * w / 2.0),
        (cy - per_px * h / 2.0, cy + per_px * h / 2.0),
    )
}

fn dash(style: LineStyle) -> Option<(u32, u32)> {
    match style {
        LineStyle::Solid => None,
        LineStyle::Dashed => Some((10, 6)),
        LineStyle::Dotted => Some((2, 5)),
    }
}

const MARGIN: u32 = 14;
const MARGIN_RIGHT: u32 = 36;
const X_LABEL_AREA: u32 = 50;
const Y_LABEL_AREA: u32 = 78;

/// Decimals that show every tick of a linear axis over `(lo, hi)`: plotters puts about
/// ten ticks at steps of 1, 2 or 5 times a power of ten, never finer than a tenth of
/// the range.
pub fn tick_decimals(lo: f64, hi: f64) -> usize {
    let raw = (hi - lo).abs() / 10.0;
    if !(raw.is_finite() && raw > 0.0) {
        return 1;
    }
    (-raw.log10().floor()).clamp(0.0, 12.0) as usize
}

/// A tick label with `decimals` decimals, never "-0".
pub fn tick_label(v: f64, decimals: usize) -> String {
    let s = format!("{v:.decimals$}");
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

/// A tick label of a logarithmic axis: 1e-3.
fn log_tick_label(v: f64) -> String {
    format!("{v:.0e}")
}

type ErrFn<'e> = &'e dyn Fn(&dyn std::fmt::Display) -> anyhow::Error;

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    err: ErrFn,
) -> Result<()> {
    let area = if panel.title.is_empty() {
        area.clone()
    } else {
        area.titled(panel.title, ("sans-serif", 19))
            .map_err(|e| err(&e))?
    };
    let log_panel;
    let panel = if panel.y_log {
        // Only positive values have a place on a logarithmic axis.
        let mut p = panel.clone();
        for s in &mut p.series {
            s.points.retain(|q| q.1 > 0.0);
        }
        p.markers.retain(|m| m.at.1 > 0.0);
        log_panel = p;
        &log_panel
    } else {
        panel
    };
    let ((dx0, dx1), (dy0, dy1)) = bounds(panel);
    let mut xr = panel.x_range.unwrap_or((dx0, dx1));
    let mut yr = panel.y_range.unwrap_or((dy0, dy1));
    let builder = || {
        let mut b = ChartBuilder::on(&area);
        b.margin(MARGIN)
            .margin_right(MARGIN_RIGHT)
            .x_label_area_size(X_LABEL_AREA)
            .y_label_area_size(Y_LABEL_AREA);
        b
    };
    let xd = tick_decimals(xr.0, xr.1);
    let x_fmt = move |v: &f64| tick_label(*v, xd);
    if panel.y_log {
        if yr.0 <= 0.0 {
            yr.0 = yr.1 * 1e-9;
        }
        let mut chart = builder()
            .build_cartesian_2d(xr.0..xr.1, (yr.0..yr.1).log_scale())
            .map_err(|e| err(&e))?;
        let y_fmt = |v: &f64| log_tick_label(*v);
        fill_chart(&mut chart, panel, &x_fmt, &y_fmt, err)
    } else {
        if panel.equal_axes {
            // Building without a caption draws nothing: it only lays out the areas.
            let probe = builder()
                .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
                .map_err(|e| err(&e))?;
            let (w, h) = probe.plotting_area().dim_in_pixel();
            (xr, yr) = equalize(xr, yr, w, h);
        }
        let mut chart = builder()
            .build_cartesian_2d(xr.0..xr.1, yr.0..yr.1)
            .map_err(|e| err(&e))?;
        let xd = tick_decimals(xr.0, xr.1);
        let x_fmt = move |v: &f64| tick_label(*v, xd);
        let yd = tick_decimals(yr.0, yr.1);
        let y_fmt = move |v: &f64| tick_label(*v, yd);
        fill_chart(&mut chart, panel, &x_fmt, &y_fmt, err)
    }
}

/// The mesh, the curves, the markers and the legend of a panel.
fn fill_chart<'a, DB, Y>(
    chart: &mut ChartContext<'a, DB, Cartesian2d<RangedCoordf64, Y>>,
    panel: &Panel,
    x_fmt: &dyn Fn(&f64) -> String,
    y_fmt: &dyn Fn(&f64) -> String,
    err: ErrFn,
) -> Result<()>
where
    DB: DrawingBackend + 'a,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    chart
        .configure_mesh()
        .x_desc(panel.x_label)
        .y_desc(panel.y_label)
        .x_label_formatter(x_fmt)
        .y_label_formatter(y_fmt)
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(RGBColor(238, 238, 238))
        .bold_line_style(RGBColor(205, 205, 205))
        .draw()
        .map_err(|e| err(&e))?;
    for (k, s) in panel.series.iter().enumerate() {
        let color = s.color.unwrap_or(PALETTE[k % PALETTE.len()]);
        let style = color.stroke_width(s.width);
        let points = s
            .points
            .iter()
            .copied()
            .filter(|p| p.0.is_finite() && p.1.is_finite());
        let annotation = match dash(s.style) {
            None => chart
                .draw_series(LineSeries::new(points, style))
                .map_err(|e| err(&e))?,
            Some((on, off)) => chart
                .draw_series(DashedLineSeries::new(points, on, off, style))
                .map_err(|e| err(&e))?,
        };
        if !s.label.is_empty() {
            let line_style = s.style;
            annotation.label(s.label).legend(move |(x, y)| {
                let (on, off) = dash(line_style).unwrap_or((24, 0));
                DashedPathElement::new(vec![(x, y), (x + 24, y)], on, off.max(1), style)
            });
        }
    }
    for m in &panel.markers {
        let (shape, size, color) = (m.shape, m.size as i32, m.color);
        let glyph = move |at: (i32, i32)| -> DynElement<'static, DB, (i32, i32)> {
            let fill = color.filled();
            match shape {
                MarkerShape::Circle => Circle::new(at, size, fill).into_dyn(),
                MarkerShape::Square => Rectangle::new(
                    [(at.0 - size, at.1 - size), (at.0 + size, at.1 + size)],
                    fill,
                )
                .into_dyn(),
                MarkerShape::Triangle => TriangleMarker::new(at, size + 2, fill).into_dyn(),
                MarkerShape::Cross => Cross::new(at, size, color.stroke_width(3)).into_dyn(),
            }
        };
        let annotation = chart
            .draw_series(std::iter::once(EmptyElement::at(m.at) + glyph((0, 0))))
            .map_err(|e| err(&e))?;
        if !m.label.is_empty() {
            annotation
                .label(m.label)
                .legend(move |(x, y)| glyph((x + 12, y)));
        }
    }
    let has_legend = panel.series.iter().any(|s| !s.label.is_empty())
        || panel.markers.iter().any(|m| !m.label.is_empty());
    let position = match panel.legend {
        Legend::UpperRight => Some(SeriesLabelPosition::UpperRight),
        Legend::UpperLeft => Some(SeriesLabelPosition::UpperLeft),
        Legend::LowerRight => Some(SeriesLabelPosition::LowerRight),
        Legend::LowerLeft => Some(SeriesLabelPosition::LowerLeft),
        Legend::MiddleRight => Some(SeriesLabelPosition::MiddleRight),
        Legend::Hidden => None,
    };
    if let (true, Some(position)) = (has_legend, position) {
        chart
            .configure_series_labels()
            .position(position)
            .background_style(WHITE.mix(0.85))
            .border_style(RGBColor(160, 160, 160))
            .label_font(("sans-serif", 15))
            .legend_area_size(36)
            .margin(10)
            .draw()
            .map_err(|e| err(&e))?;
    }
    Ok(())
}

/// Draws the figure into a PNG at `path`.
pub fn line_plot(path: &Path, fig: &Figure) -> Result<()> {
    register_font();
    let err = |e: &dyn std::fmt::Display| anyhow!("plotting {}: {e}", path.display());
    if fig.panels.is_empty() {
        return Err(anyhow!(
            "plotting {}: the figure has no panel",
            path.display()
        ));
    }
    let root = BitMapBackend::new(path, fig.size).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let body = root
        .titled(fig.title, ("sans-serif", 25))
        .map_err(|e| err(&e))?;
    for (area, panel) in body
        .split_evenly((fig.panels.len(), 1))
        .iter()
        .zip(&fig.panels)
    {
        draw_panel(area, panel, &err)?;
    }
    root.present().map_err(|e| err(&e))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_show_every_tick_and_no_negative_zero() {
        assert_eq!(tick_decimals(0.0, 10.0), 0);
        assert_eq!(tick_decimals(0.0, 0.5), 2);
        assert_eq!(tick_decimals(-2.5, 0.3), 1);
        assert_eq!(tick_label(-1e-17, 1), "0.0");
        assert_eq!(tick_label(-0.04, 1), "0.0");
        assert_eq!(tick_label(-0.25, 2), "-0.25");
        assert_eq!(tick_label(3.0, 0), "3");
        assert_eq!(log_tick_label(1e-3), "1e-3");
    }

    #[test]
    fn equalize_gives_both_axes_the_same_scale() {
        let ((x0, x1), (y0, y1)) = equalize((0.0, 1.0), (0.0, 1.0), 800, 400);
        assert!(((x1 - x0) / 800.0 - (y1 - y0) / 400.0).abs() < 1e-12);
        // The data stay inside, centred.
        assert!(x0 <= 0.0 && x1 >= 1.0 && y0 <= 0.0 && y1 >= 1.0);
        assert!(((x0 + x1) / 2.0 - 0.5).abs() < 1e-12);
        assert!(((y0 + y1) / 2.0 - 0.5).abs() < 1e-12);
    }

    #[test]
    fn bounds_include_markers_and_skip_non_finite_points() {
        let mut panel = Panel::new("x", "y");
        panel.series.push(Series::new(
            "a",
            vec![(0.0, 0.0), (f64::NAN, 5.0), (1.0, 1.0)],
        ));
        panel
            .markers
            .push(Marker::new("m", (2.0, -1.0), MarkerShape::Circle, RED));
        let ((x0, x1), (y0, y1)) = bounds(&panel);
        assert!(x0 < 0.0 && x1 > 2.0 && y0 < -1.0 && y1 > 1.0 && y1 < 2.0);
    }

    #[test]
    fn a_figure_with_panels_styles_and_markers_is_written() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("f.png");
        let line: Vec<(f64, f64)> = (0..50)
            .map(|k| (k as f64, (k as f64 / 5.0).sin()))
            .collect();
        let mut top = Panel::new("t [s]", "y [-]");
        top.title = "top";
        top.series.push(Series::new("solid", line.clone()));
        top.series
            .push(Series::new("dashed", line.clone()).dashed().color(DARK));
        let mut bottom = Panel::new("x [m]", "y [m]");
        bottom.equal_axes = true;
        bottom.series.push(Series::new("", line).dotted());
        for (k, shape) in [
            MarkerShape::Circle,
            MarkerShape::Square,
            MarkerShape::Triangle,
            MarkerShape::Cross,
        ]
        .into_iter()
        .enumerate()
        {
            bottom
                .markers
                .push(Marker::new("marker", (k as f64, 0.0), shape, GREEN));
        }
        let mut log = Panel::new("t [s]", "y [-]");
        log.y_log = true;
        log.series.push(Series::new(
            "decay",
            (0..50).map(|k| (k as f64, (-(k as f64)).exp())).collect(),
        ));
        log.series.push(Series::new(
            "zero is left out",
            vec![(0.0, 0.0), (1.0, 1.0)],
        ));
        line_plot(&path, &Figure::new("three panels", vec![top, bottom, log])).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
    }
}
