//! Heatmaps of a figure over a grid of two parameters: one coloured cell per grid point,
//! a colour bar per panel, cells without a value (NaN: e.g. a run that never settled)
//! drawn in a colour of their own and named in the bar.

use std::path::Path;

use anyhow::{Result, anyhow};
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::{DARK, register_font, tick_decimals, tick_label};

/// One heatmap: `values[iy][ix]` at (`x[ix]`, `y[iy]`).
#[derive(Clone, Debug)]
pub struct HeatPanel<'a> {
    pub title: &'a str,
    /// The colour bar's quantity and unit, read along the bar ("settling time [s]").
    pub bar_label: &'a str,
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

/// The width of each panel's colour-bar column, in pixels: the bar, its tick labels, its
/// quantity read upwards, and the legend of NaN cells under it.
const BAR_COLUMN: u32 = 130;
/// The bar's own width and its distance from the column's left edge.
const BAR_WIDTH: i32 = 18;
const BAR_LEFT: i32 = 6;
/// The font size of every colour-bar text.
const BAR_FONT: f64 = 13.0;

/// Draws `panels` in a grid of `columns` columns under `title` into a PNG.
pub fn heatmaps(
    path: &Path,
    title: &str,
    panels: &[HeatPanel],
    columns: usize,
    size: (u32, u32),
) -> Result<()> {
    let root = BitMapBackend::new(path, size).into_drawing_area();
    draw_heatmaps(&root, title, panels, columns)
        .and_then(|_| root.present().map_err(|e| anyhow!("{e}")))
        .map_err(|e| anyhow!("plotting {}: {e}", path.display()))?;
    Ok(())
}

/// [`heatmaps`] on any backend; gives each panel's colour-bar layout in the root's pixels.
fn draw_heatmaps<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    panels: &[HeatPanel],
    columns: usize,
) -> Result<Vec<BarLayout>> {
    register_font();
    let err = |e: &dyn std::fmt::Display| anyhow!("{e}");
    if panels.is_empty() || columns == 0 {
        return Err(anyhow!("no panel"));
    }
    for p in panels {
        if p.values.len() != p.y.len() || p.values.iter().any(|r| r.len() != p.x.len()) {
            return Err(anyhow!(
                "panel '{}' has {} x {} values for a {} x {} grid",
                p.title,
                p.values.first().map_or(0, Vec::len),
                p.values.len(),
                p.x.len(),
                p.y.len()
            ));
        }
    }
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let body = root
        .titled(title, ("sans-serif", 24))
        .map_err(|e| err(&e))?;
    let rows = panels.len().div_ceil(columns);
    let mut layouts = Vec::new();
    for (area, p) in body.split_evenly((rows, columns)).iter().zip(panels) {
        let (w, _) = area.dim_in_pixel();
        let (map_area, bar_area) = area.split_horizontally(w.saturating_sub(BAR_COLUMN));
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
        // The bar spans the map's plotting area, so its ends line up with the map's.
        let (_, plot_rows) = chart.plotting_area().get_pixel_range();
        let layout = bar_layout(&bar_area, p, (plot_rows.start, plot_rows.end))?;
        draw_bar(&bar_area, &layout).map_err(|e| err(&e))?;
        layouts.push(layout);
    }
    Ok(layouts)
}

/// A rectangle of pixels in the root's coordinates, `x1` and `y1` exclusive.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct PixelBox {
    x0: i32,
    y0: i32,
    x1: i32,
    y1: i32,
}

impl PixelBox {
    fn shifted(self, (dx, dy): (i32, i32)) -> PixelBox {
        PixelBox {
            x0: self.x0 + dx,
            y0: self.y0 + dy,
            x1: self.x1 + dx,
            y1: self.y1 + dy,
        }
    }
    #[cfg(test)]
    fn contains(&self, other: &PixelBox) -> bool {
        self.x0 <= other.x0 && self.y0 <= other.y0 && other.x1 <= self.x1 && other.y1 <= self.y1
    }
    #[cfg(test)]
    fn overlaps(&self, other: &PixelBox) -> bool {
        self.x0 < other.x1 && other.x0 < self.x1 && self.y0 < other.y1 && other.y0 < self.y1
    }
}

/// One text of a colour bar: where it is drawn (top-left anchor) and the box its ink
/// covers there.
#[derive(Clone, Debug)]
struct Label {
    text: String,
    anchor: (i32, i32),
    ink: PixelBox,
    vertical: bool,
}

/// Everything a colour bar draws, in the root's pixels: its column, the bar, the tick
/// marks, the labels (ticks, the quantity, the NaN legend) and the NaN swatch.
#[derive(Clone, Debug)]
struct BarLayout {
    /// The column the bar has to itself, which its tests hold every label inside.
    #[cfg_attr(not(test), allow(dead_code))]
    column: PixelBox,
    bar: PixelBox,
    ticks: Vec<PixelBox>,
    labels: Vec<Label>,
    swatch: Option<PixelBox>,
}

fn bar_style(vertical: bool) -> TextStyle<'static> {
    let style = ("sans-serif", BAR_FONT)
        .into_font()
        .color(&DARK)
        .pos(Pos::new(HPos::Left, VPos::Top));
    if vertical {
        style.transform(FontTransform::Rotate270)
    } else {
        style
    }
}

/// The box the ink of `text` covers, relative to its top-left anchor: found by drawing it
/// into a scratch bitmap with the very style the bar draws it with, since the font
/// backend's layout box leaves out ascenders and descenders.
fn ink_box(text: &str, vertical: bool) -> Result<PixelBox> {
    let style = bar_style(vertical);
    let side = (BAR_FONT as usize) * (text.chars().count() + 8);
    let mut buf = vec![255u8; side * side * 3];
    let origin = (side / 2) as i32;
    {
        let area =
            BitMapBackend::with_buffer(&mut buf, (side as u32, side as u32)).into_drawing_area();
        area.draw(&Text::new(text.to_string(), (origin, origin), style))
            .map_err(|e| anyhow!("measuring '{text}': {e}"))?;
        area.present()
            .map_err(|e| anyhow!("measuring '{text}': {e}"))?;
    }
    let mut ink: Option<PixelBox> = None;
    for (i, px) in buf.chunks_exact(3).enumerate() {
        if px.iter().all(|&c| c == 255) {
            continue;
        }
        let (x, y) = ((i % side) as i32 - origin, (i / side) as i32 - origin);
        let b = ink.get_or_insert(PixelBox {
            x0: x,
            y0: y,
            x1: x + 1,
            y1: y + 1,
        });
        b.x0 = b.x0.min(x);
        b.y0 = b.y0.min(y);
        b.x1 = b.x1.max(x + 1);
        b.y1 = b.y1.max(y + 1);
    }
    ink.ok_or_else(|| anyhow!("'{text}' draws no ink"))
}

/// A label whose ink's left edge is at `x` and whose ink is centred on `y`, in the
/// column's pixels.
fn place(text: &str, vertical: bool, x: i32, y: i32) -> Result<Label> {
    let ink = ink_box(text, vertical)?;
    let ax = x - ink.x0;
    let ay = y - (ink.y0 + ink.y1) / 2;
    Ok(Label {
        text: text.to_string(),
        anchor: (ax, ay),
        ink: ink.shifted((ax, ay)),
        vertical,
    })
}

/// The tick values of a scale from `lo` to `hi` and their labels: powers of ten on a log
/// scale (at most six), else a 1-2-5 step giving three to six ticks.
fn bar_ticks(p: &HeatPanel, lo: f64, hi: f64) -> Vec<(f64, String)> {
    if p.log {
        let (first, last) = (lo.ceil() as i32, hi.floor() as i32);
        if last > first {
            let every = ((last - first) / 6 + 1) as usize;
            return (first..=last)
                .rev()
                .step_by(every)
                .map(|e| (e as f64, format!("1e{e}")))
                .collect();
        }
        return [lo, hi]
            .iter()
            .map(|&v| (v, format!("{:.1e}", 10f64.powf(v))))
            .collect();
    }
    let raw = (hi - lo) / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let decimals = (-step.log10().floor()).clamp(0.0, 12.0) as usize;
    let mut v = (lo / step).ceil() * step;
    let mut out = Vec::new();
    while v <= hi + step * 1e-9 {
        out.push((v, tick_label(v, decimals)));
        v += step;
    }
    out
}

/// Lays out the colour bar of `p` in `area`, the bar spanning the rows `top..bottom` of
/// the root: ticks and their labels right of the bar, the quantity read upwards right of
/// them, the NaN legend under the bar.
fn bar_layout<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    p: &HeatPanel,
    (top, bottom): (i32, i32),
) -> Result<BarLayout> {
    let base = area.get_base_pixel();
    let (w, h) = area.dim_in_pixel();
    let (w, h) = (w as i32, h as i32);
    let (top, bottom) = (top - base.1, bottom - base.1);
    let bar = PixelBox {
        x0: BAR_LEFT,
        y0: top,
        x1: BAR_LEFT + BAR_WIDTH,
        y1: bottom,
    };
    let (lo, hi) = p.scale();
    let mut ticks = Vec::new();
    let mut labels = Vec::new();
    for (v, text) in bar_ticks(p, lo, hi) {
        let y = bottom - 1 - ((v - lo) / (hi - lo) * f64::from(bottom - 1 - top)).round() as i32;
        ticks.push(PixelBox {
            x0: bar.x1,
            y0: y,
            x1: bar.x1 + 4,
            y1: y + 1,
        });
        labels.push(place(&text, false, bar.x1 + 7, y)?);
    }
    if !p.bar_label.is_empty() {
        let right_of_ticks = labels.iter().map(|l| l.ink.x1).max().unwrap_or(bar.x1);
        labels.push(place(
            p.bar_label,
            true,
            right_of_ticks + 8,
            (top + bottom) / 2,
        )?);
    }
    let mut swatch = None;
    if p.values.iter().flatten().any(|v| v.is_nan()) {
        let s = PixelBox {
            x0: BAR_LEFT,
            y0: bottom + 16,
            x1: BAR_LEFT + 14,
            y1: bottom + 30,
        };
        labels.push(place(p.nan_label, false, s.x1 + 4, (s.y0 + s.y1) / 2)?);
        swatch = Some(s);
    }
    let origin = (base.0, base.1);
    Ok(BarLayout {
        column: PixelBox {
            x0: 0,
            y0: 0,
            x1: w,
            y1: h,
        }
        .shifted(origin),
        bar: bar.shifted(origin),
        ticks: ticks.into_iter().map(|t| t.shifted(origin)).collect(),
        labels: labels
            .into_iter()
            .map(|mut l| {
                l.ink = l.ink.shifted(origin);
                l
            })
            .collect(),
        swatch: swatch.map(|s| s.shifted(origin)),
    })
}

fn draw_bar<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    layout: &BarLayout,
) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
    // The bitmap backend fills [x0, x1) x [y0, y1), the boxes' own convention.
    let (bx, by) = area.get_base_pixel();
    let local = |b: &PixelBox| [(b.x0 - bx, b.y0 - by), (b.x1 - bx, b.y1 - by)];
    let bar = layout.bar;
    let n = bar.y1 - bar.y0;
    for i in 0..n {
        let row = PixelBox {
            y0: bar.y1 - 1 - i,
            y1: bar.y1 - i,
            ..bar
        };
        let f = (f64::from(i) + 0.5) / f64::from(n);
        area.draw(&Rectangle::new(local(&row), color_at(f).filled()))?;
    }
    let [a, (x1, y1)] = local(&bar);
    area.draw(&Rectangle::new([a, (x1 - 1, y1 - 1)], DARK.stroke_width(1)))?;
    for t in &layout.ticks {
        area.draw(&Rectangle::new(local(t), DARK.filled()))?;
    }
    if let Some(s) = &layout.swatch {
        area.draw(&Rectangle::new(local(s), NAN_COLOR.filled()))?;
    }
    for l in &layout.labels {
        let at = (l.anchor.0, l.anchor.1);
        area.draw(&Text::new(l.text.clone(), at, bar_style(l.vertical)))?;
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
            bar_label: "q [m]",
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

    /// The experiment's figure (`robustness::map_figure`: 1300 x 1000, two columns, a log
    /// and a linear scale, NaN cells) and a narrow linear range with long labels.
    fn figure_panels() -> Vec<HeatPanel<'static>> {
        let grid = |f: &dyn Fn(usize, usize) -> f64| {
            (0..20)
                .map(|iy| (0..20).map(|ix| f(ix, iy)).collect())
                .collect::<Vec<Vec<f64>>>()
        };
        let panel = |bar_label, log, range, values| HeatPanel {
            title: "PI: final position error [m]",
            bar_label,
            x_label: "B_e [N.m.s/rad]",
            y_label: "U_max [V]",
            x: (0..20).map(|i| i as f64 * 1.5e-4).collect(),
            y: (0..20).map(|i| 0.5 + i as f64 * 0.29).collect(),
            values,
            log,
            range,
            nan_label: "never settled",
        };
        vec![
            panel(
                "final position error [m]",
                true,
                Some((1.3e-7, 0.9)),
                grid(&|ix, iy| 10f64.powf(-7.0 + (ix + iy) as f64 / 6.0)),
            ),
            panel(
                "settling time [s]",
                false,
                Some((1.52, 6.98)),
                grid(&|ix, iy| {
                    if ix > iy {
                        f64::NAN
                    } else {
                        1.5 + iy as f64 / 4.0
                    }
                }),
            ),
            panel(
                "final position error [m]",
                true,
                Some((1e-12, 1.0)),
                grid(&|ix, _| 10f64.powf(-(ix as f64) / 2.0)),
            ),
            panel(
                "time at the bounds [s]",
                false,
                None,
                grid(&|ix, iy| {
                    if ix == iy {
                        f64::NAN
                    } else {
                        2.5e-3 * ix as f64 / 19.0
                    }
                }),
            ),
        ]
    }

    /// Every colour-bar text is whole: its ink lies inside the image and its panel's bar
    /// column, apart from the bar and the other texts; and what the bar draws is what the
    /// layout says (no ink in a column outside the layout's boxes).
    #[test]
    fn colour_bar_labels_lie_inside_the_image() {
        let (w, h) = (1300u32, 1000u32);
        let mut buf = vec![0u8; (w * h * 3) as usize];
        let panels = figure_panels();
        let layouts = {
            let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            let layouts = draw_heatmaps(&root, "Robustness: test", &panels, 2).unwrap();
            root.present().unwrap();
            layouts
        };
        let image = PixelBox {
            x0: 0,
            y0: 0,
            x1: w as i32,
            y1: h as i32,
        };
        assert_eq!(layouts.len(), panels.len());
        for (layout, p) in layouts.iter().zip(&panels) {
            assert!(image.contains(&layout.column), "{:?}", layout.column);
            let texts: Vec<&str> = layout.labels.iter().map(|l| l.text.as_str()).collect();
            assert!(
                texts.contains(&p.bar_label),
                "the quantity is drawn: {texts:?}"
            );
            assert!(
                layout.labels.len() >= 4,
                "ticks and the quantity: {texts:?}"
            );
            for (i, l) in layout.labels.iter().enumerate() {
                assert!(
                    image.contains(&l.ink),
                    "'{}' {:?} inside the image",
                    l.text,
                    l.ink
                );
                assert!(
                    layout.column.contains(&l.ink),
                    "'{}' {:?} inside its column {:?}",
                    l.text,
                    l.ink,
                    layout.column
                );
                assert!(
                    !l.ink.overlaps(&layout.bar),
                    "'{}' clear of the bar",
                    l.text
                );
                for t in &layout.ticks {
                    assert!(!l.ink.overlaps(t), "'{}' clear of the ticks", l.text);
                }
                for other in &layout.labels[i + 1..] {
                    assert!(
                        !l.ink.overlaps(&other.ink),
                        "'{}' and '{}'",
                        l.text,
                        other.text
                    );
                }
            }
            // One pixel of antialiasing around every box.
            let grow = |b: &PixelBox| PixelBox {
                x0: b.x0 - 1,
                y0: b.y0 - 1,
                x1: b.x1 + 1,
                y1: b.y1 + 1,
            };
            let boxes: Vec<PixelBox> = [layout.bar]
                .iter()
                .chain(&layout.ticks)
                .chain(layout.swatch.iter())
                .copied()
                .chain(layout.labels.iter().map(|l| l.ink))
                .map(|b| grow(&b))
                .collect();
            let c = layout.column;
            for y in c.y0..c.y1 {
                for x in c.x0..c.x1 {
                    let at = 3 * (y as usize * w as usize + x as usize);
                    if buf[at..at + 3].iter().all(|&v| v == 255) {
                        continue;
                    }
                    let px = PixelBox {
                        x0: x,
                        y0: y,
                        x1: x + 1,
                        y1: y + 1,
                    };
                    assert!(
                        boxes.iter().any(|b| b.contains(&px)),
                        "ink at ({x}, {y}) outside the layout of '{}'",
                        p.bar_label
                    );
                }
            }
        }
    }

    #[test]
    fn bar_ticks_are_powers_of_ten_or_a_1_2_5_step() {
        let mut p = figure_panels().remove(0);
        let texts = |p: &HeatPanel, lo, hi| -> Vec<String> {
            bar_ticks(p, lo, hi).into_iter().map(|(_, t)| t).collect()
        };
        assert_eq!(texts(&p, -7.0, 0.0), ["1e0", "1e-2", "1e-4", "1e-6"]);
        assert_eq!(texts(&p, -2.5, -2.2), ["3.2e-3", "6.3e-3"]);
        p.log = false;
        assert_eq!(texts(&p, 1.52, 6.98), ["2", "4", "6"]);
        assert_eq!(
            texts(&p, 0.0, 0.0025),
            ["0.0000", "0.0005", "0.0010", "0.0015", "0.0020", "0.0025"]
        );
    }
}
