//! The metrics of the PI-loop run and of the wheel step comparison.

use anyhow::{Result, anyhow};

use super::pi_loop::{EQ36_T1, EQ36_T2, EQ36_Z, StepComparison, TABLE2_R_1, TABLE2_R0, TABLE2_TS};
use super::report::{Metric, fmt_num, fmt_short, metric};
use super::signals::{
    Columns, mean_between, min_max_between, overshoot_undershoot, peak_abs, posture_error,
    rms_difference, settled_below, time_at_bounds, value_at,
};
use crate::master::Recording;

/// Every metric of the PI-loop run and of the step comparison.
pub fn pi_loop_metrics(rec: &Recording, step: &StepComparison) -> Result<Vec<Metric>> {
    let c = Columns::new(rec, "the PI-loop run");
    let t = c.get("time")?;
    let t_end = *t
        .last()
        .ok_or_else(|| anyhow!("the PI-loop run is empty"))?;
    let last = |name: &str| -> Result<f64> {
        c.get(name)?
            .last()
            .copied()
            .ok_or_else(|| anyhow!("the PI-loop run is empty"))
    };
    let mut m = Vec::new();

    // Final posture.
    let (x, y, phi) = (last("robot.x")?, last("robot.y")?, last("robot.phi")?);
    let a = c.first("navigator.nav_offset")?;
    let (xn, yn) = (x + a * phi.cos(), y + a * phi.sin());
    let (xr, yr, phr) = (
        last("reference.x_ref")?,
        last("reference.y_ref")?,
        last("reference.phi_ref")?,
    );
    let (ex, ey, dist, eph) = posture_error((xn, yn, phi), (xr, yr, phr));
    let g = "final posture";
    let at_end = format!("t = {} s", fmt_short(t_end));
    m.push(metric(g, "x of P (CoG)", Some(x), "m", "", at_end.clone()));
    m.push(metric(g, "y of P (CoG)", Some(y), "m", "", at_end.clone()));
    m.push(metric(
        g,
        "phi",
        Some(phi),
        "rad",
        fmt_num(phr),
        "reference phi_ref",
    ));
    let nav_note = format!(
        "the navigated point, P + ({} m) along the heading",
        fmt_short(a)
    );
    m.push(metric(
        g,
        "x of the axle midpoint",
        Some(xn),
        "m",
        fmt_num(xr),
        nav_note.clone(),
    ));
    m.push(metric(
        g,
        "y of the axle midpoint",
        Some(yn),
        "m",
        fmt_num(yr),
        nav_note,
    ));
    m.push(metric(
        g,
        "x error (midpoint - x_ref)",
        Some(ex),
        "m",
        "0",
        "",
    ));
    m.push(metric(
        g,
        "y error (midpoint - y_ref)",
        Some(ey),
        "m",
        "0",
        "",
    ));
    m.push(metric(
        g,
        "position error |midpoint - ref|",
        Some(dist),
        "m",
        "0",
        "equals rho at the end",
    ));
    m.push(metric(
        g,
        "heading error phi - phi_ref",
        Some(eph),
        "rad",
        "0",
        "wrapped to (-pi, pi]",
    ));

    // Polar errors at given times.
    let g = "polar errors";
    for name in ["rho", "alpha", "beta"] {
        let col = c.get(&format!("navigator.{name}"))?;
        for tq in [5.0, 8.0, 10.0] {
            let unit = if name == "rho" { "m" } else { "rad" };
            m.push(metric(
                g,
                format!("{name} at t = {tq} s"),
                value_at(&t, &col, tq),
                unit,
                "",
                "",
            ));
        }
    }

    // Line following.
    let rho = c.get("navigator.rho")?;
    let speed = c.first("reference.speed")?;
    let k_rho = c.first("navigator.k_rho")?;
    let duration = c.first("reference.duration")?;
    let (w0, w1) = (1.5, duration);
    let rho_mean = mean_between(&t, &rho, w0, w1);
    let (lo, hi) = min_max_between(&t, &rho, w0, w1).unwrap_or((f64::NAN, f64::NAN));
    m.push(metric(
        "line following",
        format!("mean rho over {} .. {} s", fmt_short(w0), fmt_short(w1)),
        rho_mean,
        "m",
        format!("{} (v/k_rho)", fmt_num(speed / k_rho)),
        format!(
            "v = {} m/s, k_rho = {}; rho in {} .. {} m",
            fmt_short(speed),
            fmt_short(k_rho),
            fmt_num(lo),
            fmt_num(hi)
        ),
    ));
    let threshold = 1e-3;
    let settled = settled_below(&t, &rho, duration, threshold);
    m.push(metric(
        "line following",
        format!(
            "settling after the reference stops (rho < {} mm)",
            fmt_short(threshold * 1e3)
        ),
        settled.map(|ts| ts - duration),
        "s",
        "",
        match settled {
            Some(ts) => format!(
                "rho < {} mm from t = {} s on; the reference stops at {} s",
                fmt_short(threshold * 1e3),
                fmt_short(ts),
                fmt_short(duration)
            ),
            None => format!(
                "rho is not below {} mm at t = {} s",
                fmt_short(threshold * 1e3),
                fmt_short(t_end)
            ),
        },
    ));

    // Velocity tracking.
    let g = "velocity tracking";
    let (v, v_ref) = (c.get("robot.v")?, c.get("navigator.v_ref")?);
    let (om, om_ref) = (c.get("robot.omega")?, c.get("navigator.omega_ref")?);
    let whole = format!("over 0 .. {} s", fmt_short(t_end));
    m.push(metric(
        g,
        "RMS of v_ref - v",
        Some(rms_difference(&v_ref, &v)),
        "m/s",
        "",
        whole.clone(),
    ));
    m.push(metric(
        g,
        "RMS of omega_ref - omega",
        Some(rms_difference(&om_ref, &om)),
        "rad/s",
        "",
        whole,
    ));
    let dv: Vec<f64> = v.iter().zip(&v_ref).map(|(a, b)| a - b).collect();
    match overshoot_undershoot(&dv) {
        Some((reach, k_over, k_under)) => {
            let after = format!(
                "after v first reaches v_ref (t = {} s)",
                fmt_short(t[reach])
            );
            m.push(metric(
                g,
                "overshoot: largest v - v_ref",
                Some(dv[k_over]),
                "m/s",
                "",
                format!("at t = {} s, {after}", fmt_short(t[k_over])),
            ));
            m.push(metric(
                g,
                "undershoot: smallest v - v_ref",
                Some(dv[k_under]),
                "m/s",
                "",
                format!("at t = {} s, after the overshoot", fmt_short(t[k_under])),
            ));
        }
        None => m.push(metric(
            g,
            "overshoot of v",
            None,
            "m/s",
            "",
            "v never reaches v_ref",
        )),
    }

    // Currents.
    let i_max = c.first("robot.I_max")?;
    for (name, col) in [("|i_R|", "robot.i_R"), ("|i_L|", "robot.i_L")] {
        let (peak, at) = peak_abs(&t, &c.get(col)?);
        m.push(metric(
            "currents",
            format!("peak {name}"),
            Some(peak),
            "A",
            format!("I_max = {}", fmt_short(i_max)),
            format!("first at t = {} s", fmt_short(at)),
        ));
    }

    // Voltage bounds.
    for wheel in ["R", "L"] {
        let u = c.get(&format!("pi_{wheel}.u"))?;
        let (lo, hi) = (
            c.first(&format!("pi_{wheel}.U_min"))?,
            c.first(&format!("pi_{wheel}.U_max"))?,
        );
        let tol = 1e-9 * (1.0 + lo.abs().max(hi.abs()));
        let (at_lo, at_hi) = time_at_bounds(&t, &u, lo, hi, tol);
        m.push(metric(
            "voltage bounds",
            format!("pi_{wheel}.u at U_min = {} V", fmt_short(lo)),
            Some(at_lo),
            "s",
            "",
            format!("of {} s", fmt_short(t_end)),
        ));
        m.push(metric(
            "voltage bounds",
            format!("pi_{wheel}.u at U_max = {} V", fmt_short(hi)),
            Some(at_hi),
            "s",
            "",
            format!("of {} s", fmt_short(t_end)),
        ));
    }

    // PI gains and the plant approximation.
    let g = "PI design";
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
    let poles = format!("poles {} +- {}j; {both}", fmt_short(pre), fmt_short(pim));
    m.push(metric(
        g,
        "r0",
        Some(r0),
        "V.s/rad",
        format!("{TABLE2_R0} (Table 2)"),
        "(30 T2 - 1)/Z; Table 2's 0.1598 is a typo for 0.1498",
    ));
    m.push(metric(
        g,
        "r_-1",
        Some(r_1),
        "V/rad",
        format!("{TABLE2_R_1} (Table 2)"),
        poles,
    ));
    m.push(metric(
        g,
        "q0",
        Some(c.first("pi_R.q0")?),
        "V.s/rad",
        format!(
            "{} (from Table 2)",
            fmt_num(TABLE2_R0 + TABLE2_R_1 * TABLE2_TS)
        ),
        format!("backward rectangle: r0 + r_-1 Ts, Ts = {} s", fmt_short(ts)),
    ));
    m.push(metric(
        g,
        "q1",
        Some(c.first("pi_R.q1")?),
        "V.s/rad",
        format!("{} (from Table 2)", fmt_num(-TABLE2_R0)),
        "q1 = -r0",
    ));
    m.push(metric(
        g,
        "Z",
        Some(c.first("pi_R.Z")?),
        "rad/(s.V)",
        format!("{EQ36_Z} (eq. 36)"),
        "eq. (19) from the drive parameters",
    ));
    m.push(metric(
        g,
        "T1",
        Some(c.first("pi_R.T1")?),
        "s",
        format!("{EQ36_T1:e} (eq. 36)"),
        "",
    ));
    m.push(metric(
        g,
        "T2",
        Some(c.first("pi_R.T2")?),
        "s",
        format!("{EQ36_T2} (eq. 36)"),
        "",
    ));

    // The single-wheel step response.
    let g = "wheel PI step";
    let s = step;
    m.push(metric(
        g,
        format!("overshoot, omega_ref 0 -> {} rad/s", fmt_short(s.omega_ref)),
        Some(s.measured.overshoot_percent),
        "%",
        format!("{} (design)", fmt_num(s.predicted.overshoot_percent)),
        format!(
            "FMUs (2 ms PI) vs continuous PI on Z/(T2 s + 1); the poles alone: {} %",
            fmt_num(s.poles_only_overshoot)
        ),
    ));
    m.push(metric(
        g,
        "peak time",
        Some(s.measured.peak_time),
        "s",
        format!("{} (design)", fmt_num(s.predicted.peak_time)),
        "",
    ));
    m.push(metric(
        g,
        "2 % settling time",
        s.measured.settling_time,
        "s",
        s.predicted
            .settling_time
            .map(|v| format!("{} (design)", fmt_num(v)))
            .unwrap_or_else(|| "not reached (design)".into()),
        "|omega - omega_ref| within 2 % of the step from then on",
    ));
    m.push(metric(
        g,
        "peak |i|",
        Some(s.peak_current),
        "A",
        format!("I_max = {}", fmt_short(s.i_max)),
        if s.peak_current < s.i_max && s.u_bounds_hit == 0.0 {
            "no limit reached: the linear response"
        } else {
            "a limit was reached: not the linear response"
        },
    ));
    Ok(m)
}
