//! The figures: Fig. 8, 9, 11 and 12 of the PI loop, the wheel step response, and the
//! overlays of the neural loop on the PI loop (Fig. 10-12). The figures and the panels
//! that repeat a pattern are declared as data (`FigureSpec`, `VELOCITIES`, `POLAR`,
//! `CURRENTS`) and drawn by one function per pattern.

use std::path::{Path, PathBuf};

use anyhow::Result;
use plotters::style::RGBColor;

use super::pi_loop::StepComparison;
use super::report::fmt_short;
use super::signals::{Columns, settled_below, value_at, window};
use crate::output::Recording;
use crate::plot::{
    BLUE, DARK, Figure, GRAY, GREEN, Legend, Marker, MarkerShape, ORANGE, PURPLE, Panel, RED,
    Series, line_plot,
};

fn zip(a: &[f64], b: &[f64]) -> Vec<(f64, f64)> {
    a.iter().copied().zip(b.iter().copied()).collect()
}

/// A vertical dotted line at `t` across `(lo, hi)`, unlabelled unless `label` is given.
fn vline(label: &str, t: f64, (lo, hi): (f64, f64)) -> Series<'_> {
    Series::new(label, vec![(t, lo), (t, hi)])
        .dotted()
        .color(GRAY)
        .width(2)
}

/// A horizontal line at `level` from `t0` to `t1` (style it with the builder methods).
fn hline(label: &str, level: f64, (t0, t1): (f64, f64)) -> Series<'_> {
    Series::new(label, vec![(t0, level), (t1, level)])
}

fn span(cols: &[&[f64]]) -> (f64, f64) {
    let mut lo = f64::INFINITY;
    let mut hi = f64::NEG_INFINITY;
    for c in cols {
        for &v in *c {
            if v.is_finite() {
                lo = lo.min(v);
                hi = hi.max(v);
            }
        }
    }
    let pad = ((hi - lo) * 0.06).max(1e-6);
    (lo - pad, hi + pad)
}

/// A figure file: its name in the results directory, its title and, when not the default
/// for its panels, its size in pixels.
struct FigureSpec {
    file: &'static str,
    title: &'static str,
    size: Option<(u32, u32)>,
}

const FIG8: FigureSpec = FigureSpec {
    file: "fig8_path.png",
    title: "Fig. 8: navigation to the moving line reference with stop (PI velocity loops)",
    size: Some((1000, 900)),
};
const FIG9: FigureSpec = FigureSpec {
    file: "fig9_velocities.png",
    title: "Fig. 9: velocity tracking of the PI velocity loops",
    size: None,
};
const FIG11: FigureSpec = FigureSpec {
    file: "fig11_polar_errors.png",
    title: "Fig. 11: polar posture errors of the navigated point (PI velocity loops)",
    size: Some((1000, 1450)),
};
const FIG12: FigureSpec = FigureSpec {
    file: "fig12_currents.png",
    title: "Fig. 12: armature currents (PI velocity loops)",
    size: None,
};
const STEP: FigureSpec = FigureSpec {
    file: "pi_step_response.png",
    title: "Single-wheel PI loop: step response against the pole-placement design",
    size: Some((1000, 850)),
};
const FIG10_COMPARE: FigureSpec = FigureSpec {
    file: "fig10_velocities.png",
    title: "Fig. 10: velocity tracking of the inverse neural velocity loops (PI overlaid)",
    size: None,
};
const FIG11_COMPARE: FigureSpec = FigureSpec {
    file: "fig11_polar_errors_compare.png",
    title: "Fig. 11: polar posture errors, PI vs inverse neural velocity loops",
    size: Some((1000, 1450)),
};
const FIG12_COMPARE: FigureSpec = FigureSpec {
    file: "fig12_currents_compare.png",
    title: "Fig. 12: armature currents, PI vs inverse neural velocity loops",
    size: None,
};

/// Draws `panels` as the figure `spec` in `out`; returns the file.
fn write_figure(out: &Path, spec: &FigureSpec, panels: Vec<Panel>) -> Result<PathBuf> {
    let mut fig = Figure::new(spec.title, panels);
    if let Some(size) = spec.size {
        fig.size = size;
    }
    let path = out.join(spec.file);
    line_plot(&path, &fig)?;
    Ok(path)
}

/// A velocity of the robot against the navigator's command (Fig. 9 and 10).
struct Velocity {
    signal: &'static str,
    command: &'static str,
    y_label: &'static str,
    title: &'static str,
    color: RGBColor,
    legend: Legend,
    /// The curve and the command in Fig. 9.
    pi_labels: [&'static str; 2],
    /// The neural loop's curve, its command and the PI loop's curve in Fig. 10.
    compare_labels: [&'static str; 3],
}

const VELOCITIES: [Velocity; 2] = [
    Velocity {
        signal: "robot.v",
        command: "navigator.v_ref",
        y_label: "v [m/s]",
        title: "linear velocity",
        color: BLUE,
        legend: Legend::UpperRight,
        pi_labels: ["v (robot)", "v_ref (navigator)"],
        compare_labels: [
            "v (neural loop)",
            "v_ref (neural loop's navigator)",
            "v (PI loop)",
        ],
    },
    Velocity {
        signal: "robot.omega",
        command: "navigator.omega_ref",
        y_label: "omega [rad/s]",
        title: "angular velocity",
        color: RED,
        legend: Legend::LowerRight,
        pi_labels: ["omega (robot)", "omega_ref (navigator)"],
        compare_labels: [
            "omega (neural loop)",
            "omega_ref (neural loop's navigator)",
            "omega (PI loop)",
        ],
    },
];

/// A polar posture error of the navigated point (Fig. 11).
struct Polar {
    signal: &'static str,
    label: &'static str,
    y_label: &'static str,
    title: &'static str,
    color: RGBColor,
    /// Drawn with the kinematic prediction v/k_rho of line following, not the zero line.
    with_prediction: bool,
}

const POLAR: [Polar; 3] = [
    Polar {
        signal: "navigator.rho",
        label: "rho",
        y_label: "rho [m]",
        title: "rho: distance to the reference, eq. (27)",
        color: BLUE,
        with_prediction: true,
    },
    Polar {
        signal: "navigator.alpha",
        label: "alpha",
        y_label: "alpha [rad]",
        title: "alpha: heading error, eq. (28)",
        color: RED,
        with_prediction: false,
    },
    Polar {
        signal: "navigator.beta",
        label: "beta",
        y_label: "beta [rad]",
        title: "beta: final-heading error, eq. (29)",
        color: GREEN,
        with_prediction: false,
    },
];

/// A wheel's armature current against the driver's limit (Fig. 12).
struct Current {
    signal: &'static str,
    label: &'static str,
    y_label: &'static str,
    title: &'static str,
    color: RGBColor,
}

const CURRENTS: [Current; 2] = [
    Current {
        signal: "robot.i_R",
        label: "i_R",
        y_label: "i_R [A]",
        title: "right wheel armature current",
        color: BLUE,
    },
    Current {
        signal: "robot.i_L",
        label: "i_L",
        y_label: "i_L [A]",
        title: "left wheel armature current",
        color: RED,
    },
];

/// The lines at `+-i_max` over `times`, the upper one labelled.
fn current_limits<'a>(label: &'a str, i_max: f64, times: (f64, f64)) -> [Series<'a>; 2] {
    [(label, i_max), ("", -i_max)]
        .map(|(label, level)| hline(label, level, times).dashed().color(DARK).width(1))
}

/// The PI loop's and the neural loop's curves of one signal.
fn pi_and_neural<'a>(pi: (&[f64], &[f64]), nn: (&[f64], &[f64]), width: u32) -> [Series<'a>; 2] {
    [
        Series::new("PI loop", zip(pi.0, pi.1))
            .color(BLUE)
            .width(width),
        Series::new("neural loop", zip(nn.0, nn.1))
            .color(ORANGE)
            .width(width),
    ]
}

/// rho after the reference stops on a logarithmic axis: the curves `(label, colour, t, rho)`
/// from `stop` to `t_end` and dashed lines at the `(threshold, label)`s.
fn rho_after_stop<'a>(
    stop: f64,
    t_end: f64,
    curves: &[(&'a str, RGBColor, &[f64], &[f64])],
    thresholds: &[(f64, &'a str)],
) -> Panel<'a> {
    let after: Vec<(&[f64], &[f64])> = curves
        .iter()
        .map(|&(_, _, t, rho)| {
            let w = window(t, stop, f64::INFINITY);
            (&t[w.clone()], &rho[w])
        })
        .collect();
    let lo = after
        .iter()
        .flat_map(|(_, rho)| rho.iter().copied())
        .filter(|v| *v > 0.0)
        .fold(f64::INFINITY, f64::min);
    let top = thresholds.iter().map(|t| t.0).fold(f64::MIN, f64::max);
    let hi = after
        .iter()
        .flat_map(|(_, rho)| rho.iter().copied())
        .fold(top, f64::max);
    let mut p = Panel::new("t [s]", "rho [m] (log scale)");
    p.title = "rho after the reference stops, logarithmic axis";
    p.y_log = true;
    p.x_range = Some((stop, t_end));
    p.y_range = Some((lo / 3.0, hi * 3.0));
    for (&(label, color, _, _), &(t, rho)) in curves.iter().zip(&after) {
        p.series.push(Series::new(label, zip(t, rho)).color(color));
    }
    for &(threshold, label) in thresholds {
        p.series.push(
            hline(label, threshold, (stop, t_end))
                .dashed()
                .color(DARK)
                .width(1),
        );
    }
    p
}

/// Fig. 8, 9, 11 and 12 of the PI-loop run.
pub(super) fn write_pi_loop_figures(out: &Path, rec: &Recording) -> Result<Vec<PathBuf>> {
    let c = Columns::new(rec, "the PI-loop run");
    let t = c.get("time")?;
    let times = (t[0], *t.last().unwrap());
    let t_range = Some(times);
    let stop = c.first("reference.duration")?;
    let mut written = vec![write_figure(out, &FIG8, vec![path_panel(&c, &t)?])?];

    // Fig. 9: velocities.
    let mut panels = Vec::new();
    for spec in &VELOCITIES {
        let (y, y_ref) = (c.get(spec.signal)?, c.get(spec.command)?);
        let mut p = Panel::new("t [s]", spec.y_label);
        p.title = spec.title;
        p.x_range = t_range;
        let yr = span(&[&y, &y_ref]);
        p.y_range = Some(yr);
        p.legend = spec.legend;
        let [label, command] = spec.pi_labels;
        p.series
            .push(Series::new(label, zip(&t, &y)).color(spec.color));
        p.series
            .push(Series::new(command, zip(&t, &y_ref)).dashed().color(DARK));
        p.series.push(vline("reference stops", stop, yr));
        panels.push(p);
    }
    written.push(write_figure(out, &FIG9, panels)?);

    // Fig. 11: polar errors, and rho after the stop on a logarithmic axis with the
    // settling threshold.
    let prediction = c.first("reference.speed")? / c.first("navigator.k_rho")?;
    let mut panels = Vec::new();
    for spec in &POLAR {
        let col = c.get(spec.signal)?;
        let mut p = Panel::new("t [s]", spec.y_label);
        p.title = spec.title;
        p.x_range = t_range;
        let yr = if spec.with_prediction {
            span(&[&col, &[0.0, prediction]])
        } else {
            span(&[&col, &[0.0]])
        };
        p.y_range = Some(yr);
        p.series
            .push(Series::new(spec.label, zip(&t, &col)).color(spec.color));
        p.series.push(if spec.with_prediction {
            hline(
                "v/k_rho = 0.25 m (kinematic prediction, line following)",
                prediction,
                (0.0, stop),
            )
            .dashed()
            .color(DARK)
        } else {
            hline("", 0.0, times).color(GRAY).width(1)
        });
        p.series.push(vline("reference stops", stop, yr));
        panels.push(p);
    }
    let threshold = 1e-3;
    let rho = c.get("navigator.rho")?;
    let mut p = rho_after_stop(
        stop,
        times.1,
        &[("rho", BLUE, &t, &rho)],
        &[(threshold, "1 mm")],
    );
    if let Some(ts) = settled_below(&t, &rho, stop, threshold) {
        p.markers.push(Marker::new(
            "settled: below 1 mm from here on",
            (ts, threshold),
            MarkerShape::Circle,
            RED,
        ));
    }
    panels.push(p);
    written.push(write_figure(out, &FIG11, panels)?);

    // Fig. 12: currents.
    let i_max = c.first("robot.I_max")?;
    let mut panels = Vec::new();
    for spec in &CURRENTS {
        let i = c.get(spec.signal)?;
        let mut p = Panel::new("t [s]", spec.y_label);
        p.title = spec.title;
        p.x_range = t_range;
        let yr = span(&[&i, &[i_max, -i_max]]);
        p.y_range = Some(yr);
        p.series.push(
            Series::new(spec.label, zip(&t, &i))
                .color(spec.color)
                .width(1),
        );
        p.series.extend(current_limits(
            "+-I_max (driver's current limit)",
            i_max,
            times,
        ));
        p.series.push(vline("reference stops", stop, yr));
        panels.push(p);
    }
    written.push(write_figure(out, &FIG12, panels)?);
    Ok(written)
}

/// Fig. 8: the reference path, the robot's and the navigated point's paths, and where
/// the navigated point is against the reference at 1, 2 and 3 s.
fn path_panel<'a>(c: &Columns, t: &[f64]) -> Result<Panel<'a>> {
    let (x, y, phi) = (c.get("robot.x")?, c.get("robot.y")?, c.get("robot.phi")?);
    let a = c.first("navigator.nav_offset")?;
    let xn: Vec<f64> = x.iter().zip(&phi).map(|(x, p)| x + a * p.cos()).collect();
    let yn: Vec<f64> = y.iter().zip(&phi).map(|(y, p)| y + a * p.sin()).collect();
    let (xr, yr) = (c.get("reference.x_ref")?, c.get("reference.y_ref")?);
    let goal = (*xr.last().unwrap(), *yr.last().unwrap());
    let mut path = Panel::new("x [m]", "y [m]");
    path.equal_axes = true;
    path.legend = Legend::LowerRight;
    path.series.push(
        Series::new(
            "reference path (x_ref, y_ref), 0.5 m/s for 3 s",
            zip(&xr, &yr),
        )
        .dashed()
        .color(DARK),
    );
    path.series
        .push(Series::new("robot reference point P (x, y)", zip(&x, &y)).color(BLUE));
    path.series.push(
        Series::new(
            "navigated axle midpoint (x - d cos phi, y - d sin phi)",
            zip(&xn, &yn),
        )
        .color(ORANGE)
        .width(1),
    );
    let mut first = true;
    for tq in [1.0, 2.0, 3.0] {
        let (Some(px), Some(py), Some(rx), Some(ry)) = (
            value_at(t, &xn, tq),
            value_at(t, &yn, tq),
            value_at(t, &xr, tq),
            value_at(t, &yr, tq),
        ) else {
            continue;
        };
        let (lr, lm) = if first {
            ("reference at t = 1, 2, 3 s", "midpoint at t = 1, 2, 3 s")
        } else {
            ("", "")
        };
        first = false;
        path.series.push(
            Series::new("", vec![(px, py), (rx, ry)])
                .dashed()
                .color(GRAY)
                .width(1),
        );
        path.markers.push(Marker {
            size: 4,
            ..Marker::new(lr, (rx, ry), MarkerShape::Circle, DARK)
        });
        path.markers.push(Marker {
            size: 4,
            ..Marker::new(lm, (px, py), MarkerShape::Circle, ORANGE)
        });
    }
    path.markers.push(Marker::new(
        "robot start [0.5 0 pi]",
        (x[0], y[0]),
        MarkerShape::Square,
        GREEN,
    ));
    path.markers.push(Marker::new(
        "reference start (0, 0)",
        (xr[0], yr[0]),
        MarkerShape::Triangle,
        PURPLE,
    ));
    path.markers.push(Marker {
        size: 8,
        ..Marker::new(
            "goal: the reference stops at t = 3 s",
            goal,
            MarkerShape::Cross,
            RED,
        )
    });
    Ok(path)
}

/// The wheel step response of the FMUs against the design, and the PI output.
pub(super) fn write_step_figure(out: &Path, s: &StepComparison) -> Result<PathBuf> {
    let mut pw = Panel::new("t [s]", "omega [rad/s]");
    pw.title = "wheel angular velocity";
    pw.legend = Legend::LowerRight;
    let t_show = 0.6;
    pw.x_range = Some((0.0, t_show));
    let target = s.omega_ref;
    let shown = (0.0, t_show);
    pw.series.push(
        hline("omega_ref", target, shown)
            .dashed()
            .color(DARK)
            .width(1),
    );
    for (sign, label) in [(1.0, "2 % band"), (-1.0, "")] {
        let level = target * (1.0 + sign * 0.02);
        pw.series
            .push(hline(label, level, shown).dotted().color(GRAY).width(1));
    }
    pw.series.push(
        Series::new(
            "FMUs: WheelDrive + PiWheelController (Ts = 2 ms)",
            s.measured_curve.clone(),
        )
        .color(BLUE)
        .width(3),
    );
    let design = format!(
        "design: continuous PI on Z/(T2 s + 1), poles {} +- {}j",
        fmt_short(s.poles.0),
        fmt_short(s.poles.1)
    );
    pw.series.push(
        Series::new(&design, s.predicted_curve.clone())
            .dashed()
            .color(RED),
    );
    let mut pu = Panel::new("t [s]", "u [V]");
    pu.title = "PI output (motor voltage)";
    pu.x_range = Some((0.0, t_show));
    pu.series
        .push(Series::new("u (PI output)", s.voltage.clone()).color(GREEN));
    write_figure(out, &STEP, vec![pw, pu])
}

/// The overlays of the neural loop on the PI loop: Fig. 10, 11 and 12.
pub(super) fn comparison_figures(
    out: &Path,
    pi: &Recording,
    nn: &Recording,
) -> Result<Vec<PathBuf>> {
    let cp = Columns::new(pi, "the PI-loop run");
    let cn = Columns::new(nn, "the neural-loop run");
    let (tp, tn) = (cp.get("time")?, cn.get("time")?);
    let times = (tn[0], *tn.last().unwrap());
    let t_range = Some(times);
    let stop = cn.first("reference.duration")?;
    let mut written = Vec::new();

    // Fig. 10: the neural loop's velocities with the PI loop's overlaid.
    let mut panels = Vec::new();
    for spec in &VELOCITIES {
        let (yn, yr, yp) = (
            cn.get(spec.signal)?,
            cn.get(spec.command)?,
            cp.get(spec.signal)?,
        );
        let mut p = Panel::new("t [s]", spec.y_label);
        p.title = spec.title;
        p.x_range = t_range;
        let yrange = span(&[&yn, &yr, &yp]);
        p.y_range = Some(yrange);
        p.legend = spec.legend;
        let [neural, command, pi_label] = spec.compare_labels;
        p.series
            .push(Series::new(pi_label, zip(&tp, &yp)).color(GRAY).width(2));
        p.series.push(
            Series::new(neural, zip(&tn, &yn))
                .color(spec.color)
                .width(2),
        );
        p.series
            .push(Series::new(command, zip(&tn, &yr)).dashed().color(DARK));
        p.series.push(vline("reference stops", stop, yrange));
        panels.push(p);
    }
    written.push(write_figure(out, &FIG10_COMPARE, panels)?);

    // Fig. 11: polar errors, PI vs neural, and rho after the stop on a logarithmic axis.
    let mut panels = Vec::new();
    for spec in &POLAR {
        let (yp, yn) = (cp.get(spec.signal)?, cn.get(spec.signal)?);
        let mut p = Panel::new("t [s]", spec.y_label);
        p.x_range = t_range;
        let yrange = span(&[&yp, &yn, &[0.0]]);
        p.y_range = Some(yrange);
        p.series.extend(pi_and_neural((&tp, &yp), (&tn, &yn), 2));
        p.series.push(vline("reference stops", stop, yrange));
        panels.push(p);
    }
    let (rp, rn) = (cp.get("navigator.rho")?, cn.get("navigator.rho")?);
    panels.push(rho_after_stop(
        stop,
        times.1,
        &[
            ("PI loop", BLUE, &tp, &rp),
            ("neural loop", ORANGE, &tn, &rn),
        ],
        &[(1e-2, "1 cm"), (1e-3, "1 mm")],
    ));
    written.push(write_figure(out, &FIG11_COMPARE, panels)?);

    // Fig. 12: currents, PI vs neural.
    let i_max = cn.first("robot.I_max")?;
    let mut panels = Vec::new();
    for spec in &CURRENTS {
        let (yp, yn) = (cp.get(spec.signal)?, cn.get(spec.signal)?);
        let mut p = Panel::new("t [s]", spec.y_label);
        p.x_range = t_range;
        let yrange = span(&[&yp, &yn, &[i_max, -i_max]]);
        p.y_range = Some(yrange);
        p.series.extend(pi_and_neural((&tp, &yp), (&tn, &yn), 1));
        p.series.extend(current_limits("+-I_max", i_max, times));
        panels.push(p);
    }
    written.push(write_figure(out, &FIG12_COMPARE, panels)?);
    Ok(written)
}
