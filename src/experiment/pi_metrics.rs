//! The metrics of the PI-loop run and of the wheel step comparison, declared as data: each
//! group is a table of `Metric`s with named fields (what is measured, how it is computed
//! from the run, its unit, what the paper publishes or the design predicts, a note), in
//! the order of `results/metrics.md`.

use anyhow::{Result, anyhow};

use super::comparison::{Controller, PEAK_CURRENTS, not_nan};
use super::pi_loop::{EQ36_T1, EQ36_T2, EQ36_Z, StepComparison, TABLE2_R_1, TABLE2_R0, TABLE2_TS};
use super::report::{Metric, fmt_num, fmt_short};
use super::signals::{Columns, mean_between, min_max_between, overshoot_undershoot, value_at};
use crate::models::navigator::{Posture, navigated_point, posture_error};
use crate::output::Recording;
use crate::sweep::metrics::{
    RMS_OMEGA_ERROR, RMS_V_ERROR, SETTLING_TIME, Side, measure, measure_figures,
};

/// The recorded PI-loop run the metrics are computed from.
struct Run<'a> {
    rec: &'a Recording,
    c: Columns<'a>,
    t: Vec<f64>,
    t_end: f64,
}

impl Run<'_> {
    /// The value of `name` at the last communication point.
    fn last(&self, name: &str) -> Result<f64> {
        self.c
            .get(name)?
            .last()
            .copied()
            .ok_or_else(|| anyhow!("the PI-loop run is empty"))
    }

    /// `t = <end> s`.
    fn at_end(&self) -> String {
        format!("t = {} s", fmt_short(self.t_end))
    }
}

/// Every metric of the PI-loop run and of the step comparison.
pub fn pi_loop_metrics(rec: &Recording, step: &StepComparison) -> Result<Vec<Metric>> {
    let c = Columns::new(rec, "the PI-loop run");
    let t = c.get("time")?;
    let t_end = *t
        .last()
        .ok_or_else(|| anyhow!("the PI-loop run is empty"))?;
    let run = Run { rec, c, t, t_end };
    let mut m = final_posture(&run)?;
    m.extend(polar_errors(&run)?);
    m.extend(line_following(&run)?);
    m.extend(velocity_tracking(&run)?);
    m.extend(currents(&run)?);
    m.extend(voltage_bounds(&run)?);
    m.extend(pi_design(&run)?);
    m.extend(wheel_step(step));
    Ok(m)
}

/// Where the robot and the navigated point (the axle midpoint) end against the reference.
fn final_posture(run: &Run) -> Result<Vec<Metric>> {
    let (x, y, phi) = (
        run.last("robot.x")?,
        run.last("robot.y")?,
        run.last("robot.phi")?,
    );
    let a = run.c.first("navigator.nav_offset")?;
    let (xn, yn) = navigated_point(&Posture { x, y, phi }, a);
    let (xr, yr, phr) = (
        run.last("reference.x_ref")?,
        run.last("reference.y_ref")?,
        run.last("reference.phi_ref")?,
    );
    let (ex, ey, dist, eph) = posture_error((xn, yn, phi), (xr, yr, phr));
    let group = "final posture";
    let nav_note = format!(
        "the navigated point, P + ({} m) along the heading",
        fmt_short(a)
    );
    Ok(vec![
        Metric {
            group,
            quantity: "x of P (CoG)".into(),
            value: Some(x),
            unit: "m",
            note: run.at_end(),
            ..Metric::default()
        },
        Metric {
            group,
            quantity: "y of P (CoG)".into(),
            value: Some(y),
            unit: "m",
            note: run.at_end(),
            ..Metric::default()
        },
        Metric {
            group,
            quantity: "phi".into(),
            value: Some(phi),
            unit: "rad",
            reference: fmt_num(phr),
            note: "reference phi_ref".into(),
        },
        Metric {
            group,
            quantity: "x of the axle midpoint".into(),
            value: Some(xn),
            unit: "m",
            reference: fmt_num(xr),
            note: nav_note.clone(),
        },
        Metric {
            group,
            quantity: "y of the axle midpoint".into(),
            value: Some(yn),
            unit: "m",
            reference: fmt_num(yr),
            note: nav_note,
        },
        Metric {
            group,
            quantity: "x error (midpoint - x_ref)".into(),
            value: Some(ex),
            unit: "m",
            reference: "0".into(),
            ..Metric::default()
        },
        Metric {
            group,
            quantity: "y error (midpoint - y_ref)".into(),
            value: Some(ey),
            unit: "m",
            reference: "0".into(),
            ..Metric::default()
        },
        Metric {
            group,
            quantity: "position error |midpoint - ref|".into(),
            value: Some(dist),
            unit: "m",
            reference: "0".into(),
            note: "equals rho at the end".into(),
        },
        Metric {
            group,
            quantity: "heading error phi - phi_ref".into(),
            value: Some(eph),
            unit: "rad",
            reference: "0".into(),
            note: "wrapped to (-pi, pi]".into(),
        },
    ])
}

/// rho, alpha and beta at 5, 8 and 10 s.
fn polar_errors(run: &Run) -> Result<Vec<Metric>> {
    let mut m = Vec::new();
    for (name, unit) in [("rho", "m"), ("alpha", "rad"), ("beta", "rad")] {
        let col = run.c.get(&format!("navigator.{name}"))?;
        for tq in [5.0, 8.0, 10.0] {
            m.push(Metric {
                group: "polar errors",
                quantity: format!("{name} at t = {tq} s"),
                value: value_at(&run.t, &col, tq),
                unit,
                ..Metric::default()
            });
        }
    }
    Ok(m)
}

/// rho while the reference moves (against the kinematic prediction v/k_rho) and the
/// settling after it stops.
fn line_following(run: &Run) -> Result<Vec<Metric>> {
    let (c, t) = (&run.c, &run.t);
    let rho = c.get("navigator.rho")?;
    let speed = c.first("reference.speed")?;
    let k_rho = c.first("navigator.k_rho")?;
    let duration = c.first("reference.duration")?;
    let (w0, w1) = (1.5, duration);
    let (lo, hi) = min_max_between(t, &rho, w0, w1).unwrap_or((f64::NAN, f64::NAN));
    let threshold = 1e-3;
    let mm = fmt_short(threshold * 1e3);
    let settled = not_nan(measure_figures(run.rec, &[SETTLING_TIME.rule], threshold)?[0]);
    Ok(vec![
        Metric {
            group: "line following",
            quantity: format!("mean rho over {} .. {} s", fmt_short(w0), fmt_short(w1)),
            value: mean_between(t, &rho, w0, w1),
            unit: "m",
            reference: format!("{} (v/k_rho)", fmt_num(speed / k_rho)),
            note: format!(
                "v = {} m/s, k_rho = {}; rho in {} .. {} m",
                fmt_short(speed),
                fmt_short(k_rho),
                fmt_num(lo),
                fmt_num(hi)
            ),
        },
        Metric {
            group: "line following",
            quantity: format!("settling after the reference stops (rho < {mm} mm)"),
            value: settled,
            unit: "s",
            note: match settled {
                Some(after) => format!(
                    "rho < {mm} mm from t = {} s on; the reference stops at {} s",
                    fmt_short(duration + after),
                    fmt_short(duration)
                ),
                None => format!("rho is not below {mm} mm at t = {} s", fmt_short(run.t_end)),
            },
            ..Metric::default()
        },
    ])
}

/// How the robot's velocities follow the navigator's: RMS errors, overshoot and
/// undershoot of v.
fn velocity_tracking(run: &Run) -> Result<Vec<Metric>> {
    let (c, t) = (&run.c, &run.t);
    let group = "velocity tracking";
    let (v, v_ref) = (c.get("robot.v")?, c.get("navigator.v_ref")?);
    let rms = measure_figures(run.rec, &[RMS_V_ERROR.rule, RMS_OMEGA_ERROR.rule], 0.0)?;
    let whole = format!("over 0 .. {} s", fmt_short(run.t_end));
    let mut m = vec![
        Metric {
            group,
            quantity: "RMS of v_ref - v".into(),
            value: Some(rms[0]),
            unit: "m/s",
            note: whole.clone(),
            ..Metric::default()
        },
        Metric {
            group,
            quantity: "RMS of omega_ref - omega".into(),
            value: Some(rms[1]),
            unit: "rad/s",
            note: whole,
            ..Metric::default()
        },
    ];
    let dv: Vec<f64> = v.iter().zip(&v_ref).map(|(a, b)| a - b).collect();
    match overshoot_undershoot(&dv) {
        Some((reach, k_over, k_under)) => m.extend([
            Metric {
                group,
                quantity: "overshoot: largest v - v_ref".into(),
                value: Some(dv[k_over]),
                unit: "m/s",
                note: format!(
                    "at t = {} s, after v first reaches v_ref (t = {} s)",
                    fmt_short(t[k_over]),
                    fmt_short(t[reach])
                ),
                ..Metric::default()
            },
            Metric {
                group,
                quantity: "undershoot: smallest v - v_ref".into(),
                value: Some(dv[k_under]),
                unit: "m/s",
                note: format!("at t = {} s, after the overshoot", fmt_short(t[k_under])),
                ..Metric::default()
            },
        ]),
        None => m.push(Metric {
            group,
            quantity: "overshoot of v".into(),
            value: None,
            unit: "m/s",
            note: "v never reaches v_ref".into(),
            ..Metric::default()
        }),
    }
    Ok(m)
}

/// The peak armature currents against the driver's limit.
fn currents(run: &Run) -> Result<Vec<Metric>> {
    let i_max = run.c.first("robot.I_max")?;
    let peaks = measure(run.rec, &PEAK_CURRENTS, 0.0)?;
    let values = peaks.finish();
    Ok(["|i_R|", "|i_L|"]
        .into_iter()
        .enumerate()
        .map(|(k, name)| Metric {
            group: "currents",
            quantity: format!("peak {name}"),
            value: Some(values[k]),
            unit: "A",
            reference: format!("I_max = {}", fmt_short(i_max)),
            note: format!("first at t = {} s", fmt_short(peaks.peak_time(k))),
        })
        .collect())
}

/// Seconds each PI output spends at its lower and at its upper voltage bound.
fn voltage_bounds(run: &Run) -> Result<Vec<Metric>> {
    let [lo_r, lo_l] = Controller::Pi.at_bounds(Side::Lower);
    let [hi_r, hi_l] = Controller::Pi.at_bounds(Side::Upper);
    let times = measure_figures(run.rec, &[lo_r, hi_r, lo_l, hi_l], 0.0)?;
    let mut m = Vec::new();
    for (k, wheel) in ["R", "L"].into_iter().enumerate() {
        let (lo, hi) = (
            run.c.first(&format!("pi_{wheel}.U_min"))?,
            run.c.first(&format!("pi_{wheel}.U_max"))?,
        );
        for (bound, level, time) in [("U_min", lo, times[2 * k]), ("U_max", hi, times[2 * k + 1])] {
            m.push(Metric {
                group: "voltage bounds",
                quantity: format!("pi_{wheel}.u at {bound} = {} V", fmt_short(level)),
                value: Some(time),
                unit: "s",
                note: format!("of {} s", fmt_short(run.t_end)),
                ..Metric::default()
            });
        }
    }
    Ok(m)
}

/// The PI gains and the first-order plant they were placed on, against Table 2 and
/// eq. (36).
fn pi_design(run: &Run) -> Result<Vec<Metric>> {
    let c = &run.c;
    let group = "PI design";
    let ts = c.first("pi_R.Ts")?;
    let (r0, r_1) = (c.first("pi_R.r0")?, c.first("pi_R.r_1")?);
    let same_left =
        (c.first("pi_L.r0")? - r0).abs() < 1e-12 && (c.first("pi_L.r_1")? - r_1).abs() < 1e-12;
    let both = if same_left {
        "pi_R and pi_L alike"
    } else {
        "pi_R (pi_L differs!)"
    };
    let (pre, pim) = (c.first("pi_R.pole_re")?, c.first("pi_R.pole_im")?);
    Ok(vec![
        Metric {
            group,
            quantity: "r0".into(),
            value: Some(r0),
            unit: "V.s/rad",
            reference: format!("{TABLE2_R0} (Table 2)"),
            note: "(30 T2 - 1)/Z; Table 2's 0.1598 is a typo for 0.1498".into(),
        },
        Metric {
            group,
            quantity: "r_-1".into(),
            value: Some(r_1),
            unit: "V/rad",
            reference: format!("{TABLE2_R_1} (Table 2)"),
            note: format!("poles {} +- {}j; {both}", fmt_short(pre), fmt_short(pim)),
        },
        Metric {
            group,
            quantity: "q0".into(),
            value: Some(c.first("pi_R.q0")?),
            unit: "V.s/rad",
            reference: format!(
                "{} (from Table 2)",
                fmt_num(TABLE2_R0 + TABLE2_R_1 * TABLE2_TS)
            ),
            note: format!("backward rectangle: r0 + r_-1 Ts, Ts = {} s", fmt_short(ts)),
        },
        Metric {
            group,
            quantity: "q1".into(),
            value: Some(c.first("pi_R.q1")?),
            unit: "V.s/rad",
            reference: format!("{} (from Table 2)", fmt_num(-TABLE2_R0)),
            note: "q1 = -r0".into(),
        },
        Metric {
            group,
            quantity: "Z".into(),
            value: Some(c.first("pi_R.Z")?),
            unit: "rad/(s.V)",
            reference: format!("{EQ36_Z} (eq. 36)"),
            note: "eq. (19) from the drive parameters".into(),
        },
        Metric {
            group,
            quantity: "T1".into(),
            value: Some(c.first("pi_R.T1")?),
            unit: "s",
            reference: format!("{EQ36_T1:e} (eq. 36)"),
            ..Metric::default()
        },
        Metric {
            group,
            quantity: "T2".into(),
            value: Some(c.first("pi_R.T2")?),
            unit: "s",
            reference: format!("{EQ36_T2} (eq. 36)"),
            ..Metric::default()
        },
    ])
}

/// The single-wheel step response of the FMUs against the continuous design.
fn wheel_step(s: &StepComparison) -> Vec<Metric> {
    let group = "wheel PI step";
    vec![
        Metric {
            group,
            quantity: format!("overshoot, omega_ref 0 -> {} rad/s", fmt_short(s.omega_ref)),
            value: Some(s.measured.overshoot_percent),
            unit: "%",
            reference: format!("{} (design)", fmt_num(s.predicted.overshoot_percent)),
            note: format!(
                "FMUs (2 ms PI) vs continuous PI on Z/(T2 s + 1); the poles alone: {} %",
                fmt_num(s.poles_only_overshoot)
            ),
        },
        Metric {
            group,
            quantity: "peak time".into(),
            value: Some(s.measured.peak_time),
            unit: "s",
            reference: format!("{} (design)", fmt_num(s.predicted.peak_time)),
            ..Metric::default()
        },
        Metric {
            group,
            quantity: "2 % settling time".into(),
            value: s.measured.settling_time,
            unit: "s",
            reference: s
                .predicted
                .settling_time
                .map(|v| format!("{} (design)", fmt_num(v)))
                .unwrap_or_else(|| "not reached (design)".into()),
            note: "|omega - omega_ref| within 2 % of the step from then on".into(),
        },
        Metric {
            group,
            quantity: "peak |i|".into(),
            value: Some(s.peak_current),
            unit: "A",
            reference: format!("I_max = {}", fmt_short(s.i_max)),
            note: if s.peak_current < s.i_max && s.u_bounds_hit == 0.0 {
                "no limit reached: the linear response"
            } else {
                "a limit was reached: not the linear response"
            }
            .into(),
        },
    ]
}
