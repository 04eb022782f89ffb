//! The figures: Fig. 8, 9, 11 and 12 of the PI loop, the wheel step response, and the
//! overlays of the neural loop on the PI loop (Fig. 10-12).

use std::path::{Path, PathBuf};

use anyhow::Result;

use super::pi_loop::StepComparison;
use super::report::fmt_short;
use super::signals::{Columns, settled_below, value_at, window};
use crate::master::Recording;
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

pub(super) fn write_pi_loop_figures(out: &Path, rec: &Recording) -> Result<Vec<PathBuf>> {
    let c = Columns::new(rec, "the PI-loop run");
    let t = c.get("time")?;
    let t_range = Some((t[0], *t.last().unwrap()));
    let stop = c.first("reference.duration")?;
    let (x, y, phi) = (c.get("robot.x")?, c.get("robot.y")?, c.get("robot.phi")?);
    let a = c.first("navigator.nav_offset")?;
    let xn: Vec<f64> = x.iter().zip(&phi).map(|(x, p)| x + a * p.cos()).collect();
    let yn: Vec<f64> = y.iter().zip(&phi).map(|(y, p)| y + a * p.sin()).collect();
    let (xr, yr) = (c.get("reference.x_ref")?, c.get("reference.y_ref")?);
    let mut written = Vec::new();

    // Fig. 8: the path.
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
            value_at(&t, &xn, tq),
            value_at(&t, &yn, tq),
            value_at(&t, &xr, tq),
            value_at(&t, &yr, tq),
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
    let mut fig = Figure::new(
        "Fig. 8: navigation to the moving line reference with stop (PI velocity loops)",
        vec![path],
    );
    fig.size = (1000, 900);
    let p = out.join("fig8_path.png");
    line_plot(&p, &fig)?;
    written.push(p);

    // Fig. 9: velocities.
    let (v, v_ref) = (c.get("robot.v")?, c.get("navigator.v_ref")?);
    let (om, om_ref) = (c.get("robot.omega")?, c.get("navigator.omega_ref")?);
    let mut pv = Panel::new("t [s]", "v [m/s]");
    pv.title = "linear velocity";
    pv.x_range = t_range;
    let yv = span(&[&v, &v_ref]);
    pv.y_range = Some(yv);
    pv.series
        .push(Series::new("v (robot)", zip(&t, &v)).color(BLUE));
    pv.series.push(
        Series::new("v_ref (navigator)", zip(&t, &v_ref))
            .dashed()
            .color(DARK),
    );
    pv.series.push(vline("reference stops", stop, yv));
    let mut po = Panel::new("t [s]", "omega [rad/s]");
    po.title = "angular velocity";
    po.x_range = t_range;
    let yo = span(&[&om, &om_ref]);
    po.y_range = Some(yo);
    po.legend = Legend::LowerRight;
    po.series
        .push(Series::new("omega (robot)", zip(&t, &om)).color(RED));
    po.series.push(
        Series::new("omega_ref (navigator)", zip(&t, &om_ref))
            .dashed()
            .color(DARK),
    );
    po.series.push(vline("reference stops", stop, yo));
    let p = out.join("fig9_velocities.png");
    line_plot(
        &p,
        &Figure::new(
            "Fig. 9: velocity tracking of the PI velocity loops",
            vec![pv, po],
        ),
    )?;
    written.push(p);

    // Fig. 11: polar errors.
    let speed = c.first("reference.speed")?;
    let k_rho = c.first("navigator.k_rho")?;
    let mut panels = Vec::new();
    for (name, unit, color) in [
        ("rho", "m", BLUE),
        ("alpha", "rad", RED),
        ("beta", "rad", GREEN),
    ] {
        let col = c.get(&format!("navigator.{name}"))?;
        let mut p = Panel::new("t [s]", "");
        p.title = match name {
            "rho" => "rho: distance to the reference, eq. (27)",
            "alpha" => "alpha: heading error, eq. (28)",
            _ => "beta: final-heading error, eq. (29)",
        };
        p.y_label = match unit {
            "m" => "rho [m]",
            _ if name == "alpha" => "alpha [rad]",
            _ => "beta [rad]",
        };
        p.x_range = t_range;
        let yr = if name == "rho" {
            span(&[&col, &[0.0, speed / k_rho]])
        } else {
            span(&[&col, &[0.0]])
        };
        p.y_range = Some(yr);
        p.series.push(Series::new(name, zip(&t, &col)).color(color));
        if name == "rho" {
            p.series.push(
                Series::new(
                    "v/k_rho = 0.25 m (kinematic prediction, line following)",
                    vec![(0.0, speed / k_rho), (stop, speed / k_rho)],
                )
                .dashed()
                .color(DARK),
            );
        } else {
            p.series.push(
                Series::new("", vec![(t[0], 0.0), (*t.last().unwrap(), 0.0)])
                    .color(GRAY)
                    .width(1),
            );
        }
        p.series.push(vline("reference stops", stop, yr));
        panels.push(p);
    }
    // rho after the stop on a logarithmic axis, with the settling threshold.
    let threshold = 1e-3;
    let rho = c.get("navigator.rho")?;
    let w = window(&t, stop, f64::INFINITY);
    let mut p = Panel::new("t [s]", "rho [m] (log scale)");
    p.title = "rho after the reference stops, logarithmic axis";
    p.y_log = true;
    p.x_range = Some((stop, *t.last().unwrap()));
    let lo = rho[w.clone()]
        .iter()
        .copied()
        .filter(|v| *v > 0.0)
        .fold(f64::INFINITY, f64::min);
    let hi = rho[w.clone()].iter().copied().fold(threshold, f64::max);
    p.y_range = Some((lo / 3.0, hi * 3.0));
    p.series
        .push(Series::new("rho", zip(&t[w.clone()], &rho[w.clone()])).color(BLUE));
    p.series.push(
        Series::new(
            "1 mm",
            vec![(stop, threshold), (*t.last().unwrap(), threshold)],
        )
        .dashed()
        .color(DARK)
        .width(1),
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
    let mut fig = Figure::new(
        "Fig. 11: polar posture errors of the navigated point (PI velocity loops)",
        panels,
    );
    fig.size = (1000, 1450);
    let p = out.join("fig11_polar_errors.png");
    line_plot(&p, &fig)?;
    written.push(p);

    // Fig. 12: currents.
    let i_max = c.first("robot.I_max")?;
    let mut panels = Vec::new();
    for (wheel, col, color) in [("right", "robot.i_R", BLUE), ("left", "robot.i_L", RED)] {
        let i = c.get(col)?;
        let mut p = Panel::new(
            "t [s]",
            if wheel == "right" {
                "i_R [A]"
            } else {
                "i_L [A]"
            },
        );
        p.title = if wheel == "right" {
            "right wheel armature current"
        } else {
            "left wheel armature current"
        };
        p.x_range = t_range;
        let yr = span(&[&i, &[i_max, -i_max]]);
        p.y_range = Some(yr);
        let label = if wheel == "right" { "i_R" } else { "i_L" };
        p.series
            .push(Series::new(label, zip(&t, &i)).color(color).width(1));
        p.series.push(
            Series::new(
                "+-I_max (driver's current limit)",
                vec![(t[0], i_max), (*t.last().unwrap(), i_max)],
            )
            .dashed()
            .color(DARK)
            .width(1),
        );
        p.series.push(
            Series::new("", vec![(t[0], -i_max), (*t.last().unwrap(), -i_max)])
                .dashed()
                .color(DARK)
                .width(1),
        );
        p.series.push(vline("reference stops", stop, yr));
        panels.push(p);
    }
    let p = out.join("fig12_currents.png");
    line_plot(
        &p,
        &Figure::new("Fig. 12: armature currents (PI velocity loops)", panels),
    )?;
    written.push(p);
    Ok(written)
}

pub(super) fn write_step_figure(out: &Path, s: &StepComparison) -> Result<PathBuf> {
    let mut pw = Panel::new("t [s]", "omega [rad/s]");
    pw.title = "wheel angular velocity";
    pw.legend = Legend::LowerRight;
    let t_show = 0.6;
    pw.x_range = Some((0.0, t_show));
    let target = s.omega_ref;
    pw.series.push(
        Series::new("omega_ref", vec![(0.0, target), (t_show, target)])
            .dashed()
            .color(DARK)
            .width(1),
    );
    for (sign, label) in [(1.0, "2 % band"), (-1.0, "")] {
        let level = target * (1.0 + sign * 0.02);
        pw.series.push(
            Series::new(label, vec![(0.0, level), (t_show, level)])
                .dotted()
                .color(GRAY)
                .width(1),
        );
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
    let path = out.join("pi_step_response.png");
    let mut fig = Figure::new(
        "Single-wheel PI loop: step response against the pole-placement design",
        vec![pw, pu],
    );
    fig.size = (1000, 850);
    line_plot(&path, &fig)?;
    Ok(path)
}

pub(super) fn comparison_figures(
    out: &Path,
    pi: &Recording,
    nn: &Recording,
) -> Result<Vec<PathBuf>> {
    let cp = Columns::new(pi, "the PI-loop run");
    let cn = Columns::new(nn, "the neural-loop run");
    let (tp, tn) = (cp.get("time")?, cn.get("time")?);
    let t_range = Some((tn[0], *tn.last().unwrap()));
    let stop = cn.first("reference.duration")?;
    let mut written = Vec::new();

    // Fig. 10: the neural loop's velocities with the PI loop's overlaid.
    let mut panels = Vec::new();
    for (var, reference, unit_label, title, color, labels) in [
        (
            "robot.v",
            "navigator.v_ref",
            "v [m/s]",
            "linear velocity",
            BLUE,
            [
                "v (neural loop)",
                "v_ref (neural loop's navigator)",
                "v (PI loop)",
            ],
        ),
        (
            "robot.omega",
            "navigator.omega_ref",
            "omega [rad/s]",
            "angular velocity",
            RED,
            [
                "omega (neural loop)",
                "omega_ref (neural loop's navigator)",
                "omega (PI loop)",
            ],
        ),
    ] {
        let (yn, yr, yp) = (cn.get(var)?, cn.get(reference)?, cp.get(var)?);
        let mut p = Panel::new("t [s]", unit_label);
        p.title = title;
        p.x_range = t_range;
        let yrange = span(&[&yn, &yr, &yp]);
        p.y_range = Some(yrange);
        if var == "robot.omega" {
            p.legend = Legend::LowerRight;
        }
        p.series
            .push(Series::new(labels[2], zip(&tp, &yp)).color(GRAY).width(2));
        p.series
            .push(Series::new(labels[0], zip(&tn, &yn)).color(color).width(2));
        p.series
            .push(Series::new(labels[1], zip(&tn, &yr)).dashed().color(DARK));
        p.series.push(vline("reference stops", stop, yrange));
        panels.push(p);
    }
    let p = out.join("fig10_velocities.png");
    line_plot(
        &p,
        &Figure::new(
            "Fig. 10: velocity tracking of the inverse neural velocity loops (PI overlaid)",
            panels,
        ),
    )?;
    written.push(p);

    // Fig. 11: polar errors, PI vs neural.
    let mut panels = Vec::new();
    for (name, label) in [
        ("rho", "rho [m]"),
        ("alpha", "alpha [rad]"),
        ("beta", "beta [rad]"),
    ] {
        let col = format!("navigator.{name}");
        let (yp, yn) = (cp.get(&col)?, cn.get(&col)?);
        let mut p = Panel::new("t [s]", label);
        p.x_range = t_range;
        let yrange = span(&[&yp, &yn, &[0.0]]);
        p.y_range = Some(yrange);
        p.series
            .push(Series::new("PI loop", zip(&tp, &yp)).color(BLUE).width(2));
        p.series.push(
            Series::new("neural loop", zip(&tn, &yn))
                .color(ORANGE)
                .width(2),
        );
        p.series.push(vline("reference stops", stop, yrange));
        panels.push(p);
    }
    let (rp, rn) = (cp.get("navigator.rho")?, cn.get("navigator.rho")?);
    let (wp, wn) = (
        window(&tp, stop, f64::INFINITY),
        window(&tn, stop, f64::INFINITY),
    );
    let positive = |v: &[f64]| {
        v.iter()
            .copied()
            .filter(|v| *v > 0.0)
            .fold(f64::INFINITY, f64::min)
    };
    let lo = positive(&rp[wp.clone()]).min(positive(&rn[wn.clone()]));
    let hi = rp[wp.clone()]
        .iter()
        .chain(&rn[wn.clone()])
        .copied()
        .fold(1e-2, f64::max);
    let mut p = Panel::new("t [s]", "rho [m] (log scale)");
    p.title = "rho after the reference stops, logarithmic axis";
    p.y_log = true;
    p.x_range = Some((stop, *tn.last().unwrap()));
    p.y_range = Some((lo / 3.0, hi * 3.0));
    p.series.push(
        Series::new("PI loop", zip(&tp[wp.clone()], &rp[wp]))
            .color(BLUE)
            .width(2),
    );
    p.series.push(
        Series::new("neural loop", zip(&tn[wn.clone()], &rn[wn]))
            .color(ORANGE)
            .width(2),
    );
    for (thr, label) in [(1e-2, "1 cm"), (1e-3, "1 mm")] {
        p.series.push(
            Series::new(label, vec![(stop, thr), (*tn.last().unwrap(), thr)])
                .dashed()
                .color(DARK)
                .width(1),
        );
    }
    panels.push(p);
    let mut fig = Figure::new(
        "Fig. 11: polar posture errors, PI vs inverse neural velocity loops",
        panels,
    );
    fig.size = (1000, 1450);
    let p = out.join("fig11_polar_errors_compare.png");
    line_plot(&p, &fig)?;
    written.push(p);

    // Fig. 12: currents, PI vs neural.
    let i_max = cn.first("robot.I_max")?;
    let mut panels = Vec::new();
    for (col, label) in [("robot.i_R", "i_R [A]"), ("robot.i_L", "i_L [A]")] {
        let (yp, yn) = (cp.get(col)?, cn.get(col)?);
        let mut p = Panel::new("t [s]", label);
        p.x_range = t_range;
        let yrange = span(&[&yp, &yn, &[i_max, -i_max]]);
        p.y_range = Some(yrange);
        p.series
            .push(Series::new("PI loop", zip(&tp, &yp)).color(BLUE).width(1));
        p.series.push(
            Series::new("neural loop", zip(&tn, &yn))
                .color(ORANGE)
                .width(1),
        );
        for level in [i_max, -i_max] {
            p.series.push(
                Series::new(
                    if level > 0.0 { "+-I_max" } else { "" },
                    vec![(tn[0], level), (*tn.last().unwrap(), level)],
                )
                .dashed()
                .color(DARK)
                .width(1),
            );
        }
        panels.push(p);
    }
    let p = out.join("fig12_currents_compare.png");
    line_plot(
        &p,
        &Figure::new(
            "Fig. 12: armature currents, PI vs inverse neural velocity loops",
            panels,
        ),
    )?;
    written.push(p);
    Ok(written)
}
