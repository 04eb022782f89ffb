//! The main job: the paper's experiment (Section 5) with the PI velocity loops, run through
//! the co-simulation master on the packaged SSP, its figures (8, 9, 11, 12) and a metrics
//! table; the single-wheel PI step response against the pole-placement design; and the
//! open-loop demo of the robot FMU through the importer.
//!
//! The metric computations are plain functions on sampled signals (`t`, `y` slices of the
//! same length, `t` increasing), unit-tested on signals whose answer is known.

use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};

use crate::importer::Fmu;
use crate::master::{Options, Recording, Simulation};
use crate::models::navigator::wrap_angle;
use crate::package::{fmu_path, ssp_dir};
use crate::plot::{
    BLUE, DARK, Figure, GRAY, GREEN, Legend, Marker, MarkerShape, ORANGE, PURPLE, Panel, RED,
    Series, line_plot,
};

// ---------------------------------------------------------------------------------------
// Metrics on sampled signals
// ---------------------------------------------------------------------------------------

/// `y` at time `tq` by linear interpolation; `None` outside `[t[0], t[last]]`.
pub fn value_at(t: &[f64], y: &[f64], tq: f64) -> Option<f64> {
    let n = t.len().min(y.len());
    if n == 0 || !(tq >= t[0] && tq <= t[n - 1]) {
        return None;
    }
    let k = t[..n].partition_point(|&s| s < tq);
    if k < n && t[k] == tq {
        return Some(y[k]);
    }
    let (t0, t1, y0, y1) = (t[k - 1], t[k], y[k - 1], y[k]);
    Some(y0 + (y1 - y0) * (tq - t0) / (t1 - t0))
}

/// Indices of the samples with `t0 <= t <= t1`.
fn window(t: &[f64], t0: f64, t1: f64) -> std::ops::Range<usize> {
    let a = t.partition_point(|&s| s < t0);
    let b = t.partition_point(|&s| s <= t1);
    a..b.max(a)
}

/// The time average of `y` over the samples in `[t0, t1]` (trapezoidal rule); a single
/// sample is its own mean; `None` when the window holds no sample.
pub fn mean_between(t: &[f64], y: &[f64], t0: f64, t1: f64) -> Option<f64> {
    let w = window(t, t0, t1);
    match w.len() {
        0 => None,
        1 => Some(y[w.start]),
        _ => {
            let mut area = 0.0;
            for k in w.start..w.end - 1 {
                area += 0.5 * (y[k] + y[k + 1]) * (t[k + 1] - t[k]);
            }
            Some(area / (t[w.end - 1] - t[w.start]))
        }
    }
}

/// Smallest and largest `y` over the samples in `[t0, t1]`.
pub fn min_max_between(t: &[f64], y: &[f64], t0: f64, t1: f64) -> Option<(f64, f64)> {
    let w = window(t, t0, t1);
    y[w].iter().fold(None, |acc, &v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// Root mean square of `a - b` over the samples (equally weighted).
pub fn rms_difference(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len());
    if n == 0 {
        return 0.0;
    }
    let sum: f64 = a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum();
    (sum / n as f64).sqrt()
}

/// The largest `|y|` and the time of its first occurrence.
pub fn peak_abs(t: &[f64], y: &[f64]) -> (f64, f64) {
    let mut best = (0.0, t.first().copied().unwrap_or(0.0));
    for (&tk, &yk) in t.iter().zip(y) {
        if yk.abs() > best.0 {
            best = (yk.abs(), tk);
        }
    }
    best
}

/// The first sample time `t_s >= after` from which `|y| < threshold` at every later
/// sample; `None` when the last sample is not below the threshold.
pub fn settled_below(t: &[f64], y: &[f64], after: f64, threshold: f64) -> Option<f64> {
    let start = t.partition_point(|&s| s < after);
    let mut settled = None;
    for k in (start..t.len().min(y.len())).rev() {
        if y[k].abs() < threshold {
            settled = Some(t[k]);
        } else {
            break;
        }
    }
    settled
}

/// Seconds a held (piecewise-constant) signal spends at its lower and at its upper bound:
/// sample `k` counts for `t[k+1] - t[k]` when `u[k]` is within `tol` of the bound.
pub fn time_at_bounds(t: &[f64], u: &[f64], lo: f64, hi: f64, tol: f64) -> (f64, f64) {
    let (mut at_lo, mut at_hi) = (0.0, 0.0);
    for k in 0..t.len().min(u.len()).saturating_sub(1) {
        let dt = t[k + 1] - t[k];
        if (u[k] - lo).abs() <= tol {
            at_lo += dt;
        }
        if (u[k] - hi).abs() <= tol {
            at_hi += dt;
        }
    }
    (at_lo, at_hi)
}

/// What a step response shows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepMetrics {
    /// Largest value in the direction of the step.
    pub peak: f64,
    /// Time of the peak from the first sample.
    pub peak_time: f64,
    /// `(peak - final) / (final - initial)` in percent, 0 when the response never passes
    /// the final value.
    pub overshoot_percent: f64,
    /// Time from the first sample after which `|y - final|` stays within `band` times the
    /// step size; `None` when the last sample is outside.
    pub settling_time: Option<f64>,
}

/// Overshoot and settling of a step from `initial` to `final_value` sampled at `t`.
pub fn step_metrics(
    t: &[f64],
    y: &[f64],
    initial: f64,
    final_value: f64,
    band: f64,
) -> StepMetrics {
    let n = t.len().min(y.len());
    let step = final_value - initial;
    let sign = if step < 0.0 { -1.0 } else { 1.0 };
    let (mut peak, mut peak_time) = (initial, t.first().copied().unwrap_or(0.0));
    for k in 0..n {
        if sign * y[k] > sign * peak {
            peak = y[k];
            peak_time = t[k];
        }
    }
    let overshoot_percent = if step == 0.0 {
        0.0
    } else {
        ((peak - final_value) / step * 100.0).max(0.0)
    };
    let tol = band * step.abs();
    let mut settling_time = None;
    for k in (0..n).rev() {
        if (y[k] - final_value).abs() <= tol {
            settling_time = Some(t[k] - t[0]);
        } else {
            break;
        }
    }
    StepMetrics {
        peak,
        peak_time: peak_time - t.first().copied().unwrap_or(0.0),
        overshoot_percent,
        settling_time,
    }
}

/// The unit-step response of `(b1 s + b0) / (a2 s^2 + a1 s + a0)` from rest, by the
/// classical Runge-Kutta method at step `dt` on the controllable canonical form
/// (`x1' = x2`, `x2' = (u - a0 x1 - a1 x2) / a2`, `y = b0 x1 + b1 x2`): (t, y) from 0 to
/// `t_end`.
pub fn tf2_step_response(
    (b1, b0): (f64, f64),
    (a2, a1, a0): (f64, f64, f64),
    dt: f64,
    t_end: f64,
) -> (Vec<f64>, Vec<f64>) {
    let f = |x: [f64; 2]| [x[1], (1.0 - a0 * x[0] - a1 * x[1]) / a2];
    let n = (t_end / dt).round() as usize;
    let (mut t, mut y) = (Vec::with_capacity(n + 1), Vec::with_capacity(n + 1));
    let mut x = [0.0, 0.0];
    for k in 0..=n {
        t.push(k as f64 * dt);
        y.push(b0 * x[0] + b1 * x[1]);
        let add = |x: [f64; 2], k: [f64; 2], s: f64| [x[0] + s * k[0], x[1] + s * k[1]];
        let k1 = f(x);
        let k2 = f(add(x, k1, dt / 2.0));
        let k3 = f(add(x, k2, dt / 2.0));
        let k4 = f(add(x, k3, dt));
        for i in 0..2 {
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    (t, y)
}

/// The closed loop of the continuous PI `r0 + r_1/s` on `Z / (T2 s + 1)`:
/// `Z (r0 s + r_1) / (T2 s^2 + (1 + Z r0) s + Z r_1)` as (numerator, denominator).
pub fn pi_closed_loop(z: f64, t2: f64, r0: f64, r_1: f64) -> ((f64, f64), (f64, f64, f64)) {
    ((z * r0, z * r_1), (t2, 1.0 + z * r0, z * r_1))
}

/// The overshoot in percent of a second-order system with poles `re +- j im` and no zero.
pub fn poles_only_overshoot(re: f64, im: f64) -> f64 {
    if im == 0.0 {
        0.0
    } else {
        100.0 * (-PI * re.abs() / im.abs()).exp()
    }
}

/// For a tracking error `e = y - y_ref` that starts negative (a step up from rest): the
/// index where `e` first reaches 0, the index of the largest `e` after it (the overshoot)
/// and of the smallest `e` after that (the undershoot). `None` when `e` never reaches 0.
pub fn overshoot_undershoot(e: &[f64]) -> Option<(usize, usize, usize)> {
    let reach = e.iter().position(|&v| v >= 0.0)?;
    let over = (reach..e.len()).max_by(|&i, &j| e[i].total_cmp(&e[j]).then(j.cmp(&i)))?;
    let under = (over..e.len()).min_by(|&i, &j| e[i].total_cmp(&e[j]).then(j.cmp(&i)))?;
    Some((reach, over, under))
}

/// The error of the navigated point `(x_nav, y_nav)` with heading `phi` against the
/// reference posture: (x error, y error, distance, heading error wrapped to (-pi, pi]).
pub fn posture_error(
    (x_nav, y_nav, phi): (f64, f64, f64),
    (x_ref, y_ref, phi_ref): (f64, f64, f64),
) -> (f64, f64, f64, f64) {
    let (ex, ey) = (x_nav - x_ref, y_nav - y_ref);
    (ex, ey, ex.hypot(ey), wrap_angle(phi - phi_ref))
}

// ---------------------------------------------------------------------------------------
// The metrics table
// ---------------------------------------------------------------------------------------

/// One row of the metrics table.
#[derive(Clone, Debug, PartialEq)]
pub struct Metric {
    pub group: &'static str,
    pub quantity: String,
    /// `None`: not reached (explained in the note).
    pub value: Option<f64>,
    pub unit: &'static str,
    /// What the paper publishes or the design predicts, as text ("" when nothing).
    pub reference: String,
    pub note: String,
}

fn metric(
    group: &'static str,
    quantity: impl Into<String>,
    value: Option<f64>,
    unit: &'static str,
    reference: impl Into<String>,
    note: impl Into<String>,
) -> Metric {
    Metric {
        group,
        quantity: quantity.into(),
        value,
        unit,
        reference: reference.into(),
        note: note.into(),
    }
}

/// A number with four significant digits, in scientific notation when very small or large.
pub fn fmt_num(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    if !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor() as i32;
    if (-3..5).contains(&mag) {
        let decimals = (3 - mag).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.3e}")
    }
}

/// A parameter value for running text: at most six significant digits, no trailing zeros.
pub fn fmt_short(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-4..6).contains(&mag) {
        return format!("{v:e}");
    }
    let decimals = (5 - mag).max(0) as usize;
    let s = format!("{v:.decimals$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

fn value_text(m: &Metric) -> String {
    m.value.map(fmt_num).unwrap_or_else(|| "not reached".into())
}

/// The table as GitHub markdown, columns padded so it also reads as plain text.
pub fn metrics_markdown(metrics: &[Metric]) -> String {
    let header = [
        "group",
        "quantity",
        "measured",
        "unit",
        "paper / prediction",
        "note",
    ];
    let rows: Vec<[String; 6]> = metrics
        .iter()
        .map(|m| {
            [
                m.group.to_string(),
                m.quantity.clone(),
                value_text(m),
                m.unit.to_string(),
                m.reference.clone(),
                m.note.clone(),
            ]
            .map(|cell| cell.replace('|', "\\|"))
        })
        .collect();
    let mut width = header.map(|h| h.chars().count());
    for r in &rows {
        for (w, c) in width.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |cells: &[String]| {
        let mut s = String::from("|");
        for (c, w) in cells.iter().zip(width) {
            let pad = w - c.chars().count();
            write!(s, " {c}{} |", " ".repeat(pad)).unwrap();
        }
        s.push('\n');
        s
    };
    let mut out = line(&header.map(String::from));
    out.push('|');
    for w in width {
        write!(out, "{}|", "-".repeat(w + 2)).unwrap();
    }
    out.push('\n');
    for r in &rows {
        out.push_str(&line(r));
    }
    out
}

fn write_metrics_csv(path: &Path, metrics: &[Metric]) -> Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("creating {}", path.display()))?;
    w.write_record(["group", "quantity", "value", "unit", "reference", "note"])
        .with_context(|| format!("writing {}", path.display()))?;
    for m in metrics {
        let value = m.value.map(|v| format!("{v:?}")).unwrap_or_default();
        w.write_record([
            m.group,
            m.quantity.as_str(),
            value.as_str(),
            m.unit,
            m.reference.as_str(),
            m.note.as_str(),
        ])
        .with_context(|| format!("writing {}", path.display()))?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

// ---------------------------------------------------------------------------------------
// The PI loop of Section 5
// ---------------------------------------------------------------------------------------

/// The time-varying variables of the PI loop that go into `pi_loop.csv`.
pub const PI_LOOP_SIGNALS: &[&str] = &[
    "robot.x",
    "robot.y",
    "robot.phi",
    "robot.v",
    "robot.omega",
    "robot.omega_R",
    "robot.omega_L",
    "robot.i_R",
    "robot.i_L",
    "robot.u_R",
    "robot.u_L",
    "robot.u_R_applied",
    "robot.u_L_applied",
    "reference.x_ref",
    "reference.y_ref",
    "reference.phi_ref",
    "navigator.v_ref",
    "navigator.omega_ref",
    "navigator.omega_Rref",
    "navigator.omega_Lref",
    "navigator.rho",
    "navigator.alpha",
    "navigator.beta",
    "pi_R.u",
    "pi_L.u",
];

/// The parameters (and calculated parameters) the metrics use; constant, so they go into
/// `pi_loop_parameters.csv` rather than into every row.
pub const PI_LOOP_PARAMETERS: &[&str] = &[
    "robot.d",
    "robot.I_max",
    "robot.U_min",
    "robot.U_max",
    "reference.speed",
    "reference.duration",
    "reference.heading",
    "navigator.k_rho",
    "navigator.k_alpha",
    "navigator.k_beta",
    "navigator.nav_offset",
    "navigator.v_max",
    "navigator.omega_max",
    "navigator.Ts",
    "pi_R.Ts",
    "pi_R.r0",
    "pi_R.r_1",
    "pi_R.q0",
    "pi_R.q1",
    "pi_R.Z",
    "pi_R.T1",
    "pi_R.T2",
    "pi_R.pole_re",
    "pi_R.pole_im",
    "pi_R.U_min",
    "pi_R.U_max",
    "pi_L.r0",
    "pi_L.r_1",
    "pi_L.q0",
    "pi_L.q1",
    "pi_L.U_min",
    "pi_L.U_max",
];

/// Table 2 and eq. (36) as published.
const TABLE2_R0: f64 = 0.1598;
const TABLE2_R_1: f64 = 2.9529;
const TABLE2_TS: f64 = 0.002;
const EQ36_Z: f64 = 21.23;
const EQ36_T1: f64 = 2.3216e-5;
const EQ36_T2: f64 = 0.1394;

/// The stored columns of a recording by name.
pub struct Columns<'a> {
    rec: &'a Recording,
    source: String,
}

impl<'a> Columns<'a> {
    pub fn new(rec: &'a Recording, source: impl Into<String>) -> Self {
        Columns {
            rec,
            source: source.into(),
        }
    }

    pub fn get(&self, name: &str) -> Result<Vec<f64>> {
        self.rec
            .column(name)
            .ok_or_else(|| anyhow!("{}: no recorded variable '{name}'", self.source))
    }

    /// A parameter: the value at the first communication point.
    pub fn first(&self, name: &str) -> Result<f64> {
        self.get(name)?
            .first()
            .copied()
            .ok_or_else(|| anyhow!("{}: the recording is empty", self.source))
    }
}

/// Runs the PI loop system (10 s at 1 ms) recording the signals and the parameters.
pub fn run_pi_loop(ssp: &Path) -> Result<Recording> {
    let record = PI_LOOP_SIGNALS
        .iter()
        .chain(PI_LOOP_PARAMETERS)
        .map(|s| s.to_string())
        .collect();
    let options = Options {
        record: Some(record),
        ..Options::default()
    };
    let mut sim =
        Simulation::load(ssp, options).with_context(|| format!("loading {}", ssp.display()))?;
    sim.run()
        .with_context(|| format!("running {}", ssp.display()))
}

/// The single-wheel loop: `WheelDrive` and `PiWheelController` with `pi.u -> wheel.u`,
/// `wheel.omega -> pi.omega`, and a step of `omega_ref` bound as a value; run for
/// `stop` s at communication step `step`.
pub fn run_wheel_step(omega_ref: f64, stop: f64, step: f64) -> Result<Recording> {
    let dir = tempfile::Builder::new()
        .prefix("diffdrive-step-")
        .tempdir()
        .context("creating a temporary directory for the step-response system")?;
    let res = dir.path().join("resources");
    std::fs::create_dir(&res).with_context(|| format!("creating {}", res.display()))?;
    for name in ["WheelDrive", "PiWheelController"] {
        let from = fmu_path(name);
        let to = res.join(format!("{name}.fmu"));
        std::fs::copy(&from, &to)
            .with_context(|| format!("copying {} to {}", from.display(), to.display()))?;
    }
    let ssd = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<!-- One wheel under its PI controller: a step of omega_ref from rest. -->
<ssd:SystemStructureDescription version="1.0" name="PiStep"
  xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="PiStep">
    <ssd:Elements>
      <ssd:Component name="wheel" type="application/x-fmu-sharedlibrary" source="resources/WheelDrive.fmu">
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
            <ssv:Parameter name="tau_z"><ssv:Real value="0"/></ssv:Parameter>
          </ssv:Parameters></ssv:ParameterSet>
        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      </ssd:Component>
      <ssd:Component name="pi" type="application/x-fmu-sharedlibrary" source="resources/PiWheelController.fmu">
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
            <ssv:Parameter name="omega_ref"><ssv:Real value="{omega_ref}"/></ssv:Parameter>
          </ssv:Parameters></ssv:ParameterSet>
        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
      <ssd:Connection startElement="pi" startConnector="u" endElement="wheel" endConnector="u"/>
      <ssd:Connection startElement="wheel" startConnector="omega" endElement="pi" endConnector="omega"/>
    </ssd:Connections>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="{stop}"/>
</ssd:SystemStructureDescription>
"#
    );
    let path = dir.path().join("SystemStructure.ssd");
    std::fs::write(&path, ssd).with_context(|| format!("writing {}", path.display()))?;
    let record = [
        "wheel.omega",
        "wheel.i",
        "wheel.u_applied",
        "pi.u",
        "pi.omega_ref",
        "pi.r0",
        "pi.r_1",
        "pi.Z",
        "pi.T2",
        "pi.pole_re",
        "pi.pole_im",
        "pi.U_min",
        "pi.U_max",
        "wheel.I_max",
    ]
    .map(String::from)
    .to_vec();
    let options = Options {
        stop_time: Some(stop),
        step: Some(step),
        record: Some(record),
        ..Options::default()
    };
    let mut sim = Simulation::load(&path, options)
        .with_context(|| format!("loading the step-response system {}", path.display()))?;
    sim.run()
        .with_context(|| format!("running the step-response system {}", path.display()))
}

/// The step response of the discrete loop (FMUs) and of the continuous design.
pub struct StepComparison {
    pub omega_ref: f64,
    pub measured: StepMetrics,
    pub predicted: StepMetrics,
    pub poles_only_overshoot: f64,
    /// The design's closed-loop poles re +- j im.
    pub poles: (f64, f64),
    /// (t, omega) of the FMUs, (t, omega_ref * y) of the design.
    pub measured_curve: Vec<(f64, f64)>,
    pub predicted_curve: Vec<(f64, f64)>,
    pub voltage: Vec<(f64, f64)>,
    pub u_bounds: (f64, f64),
    /// Seconds the PI output spent at a voltage bound.
    pub u_bounds_hit: f64,
    pub peak_current: f64,
    pub i_max: f64,
}

pub fn wheel_step_comparison(omega_ref: f64) -> Result<(StepComparison, Recording)> {
    let (stop, step) = (1.0, 1e-4);
    let rec = run_wheel_step(omega_ref, stop, step)?;
    let c = Columns::new(&rec, "the step-response run");
    let t = c.get("time")?;
    let omega = c.get("wheel.omega")?;
    let measured = step_metrics(&t, &omega, 0.0, omega_ref, 0.02);
    let (z, t2, r0, r_1) = (
        c.first("pi.Z")?,
        c.first("pi.T2")?,
        c.first("pi.r0")?,
        c.first("pi.r_1")?,
    );
    let (num, den) = pi_closed_loop(z, t2, r0, r_1);
    let (tp, yp) = tf2_step_response(num, den, 1e-5, stop);
    let predicted = step_metrics(&tp, &yp, 0.0, 1.0, 0.02);
    let u = c.get("pi.u")?;
    let (u_min, u_max) = (c.first("pi.U_min")?, c.first("pi.U_max")?);
    let (at_lo, at_hi) = time_at_bounds(&t, &u, u_min, u_max, 1e-9);
    if at_lo + at_hi > 0.0 {
        eprintln!(
            "warning: the PI output reached a voltage bound in the step to {omega_ref} rad/s; \
             the response is not the linear one"
        );
    }
    let i = c.get("wheel.i")?;
    let (pole_re, pole_im) = (c.first("pi.pole_re")?, c.first("pi.pole_im")?);
    let comparison = StepComparison {
        omega_ref,
        measured,
        predicted,
        poles_only_overshoot: poles_only_overshoot(pole_re, pole_im),
        poles: (pole_re, pole_im),
        measured_curve: t.iter().copied().zip(omega.iter().copied()).collect(),
        predicted_curve: tp
            .iter()
            .zip(&yp)
            .step_by(10)
            .map(|(&t, &y)| (t, omega_ref * y))
            .collect(),
        voltage: t.iter().copied().zip(u.iter().copied()).collect(),
        u_bounds: (u_min, u_max),
        u_bounds_hit: at_lo + at_hi,
        peak_current: peak_abs(&t, &i).0,
        i_max: c.first("wheel.I_max")?,
    };
    Ok((comparison, rec))
}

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

// ---------------------------------------------------------------------------------------
// Figures
// ---------------------------------------------------------------------------------------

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

fn write_pi_loop_figures(out: &Path, rec: &Recording) -> Result<Vec<PathBuf>> {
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

fn write_step_figure(out: &Path, s: &StepComparison) -> Result<PathBuf> {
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

// ---------------------------------------------------------------------------------------
// Output files and the whole job
// ---------------------------------------------------------------------------------------

/// Writes rows of numbers as CSV under `header`, each number in the shortest form that
/// reads back exactly (scientific notation when very small or large).
pub fn write_csv(path: &Path, header: &[&str], rows: &[Vec<f64>]) -> Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("creating {}", path.display()))?;
    w.write_record(header)
        .with_context(|| format!("writing {}", path.display()))?;
    // Shortest round-trip digits, formatted without an allocation per value.
    let mut digits: Vec<ryu::Buffer> = Vec::new();
    for row in rows {
        digits.resize_with(row.len(), ryu::Buffer::new);
        let fields = row
            .iter()
            .zip(digits.iter_mut())
            .map(|(v, d)| d.format(*v).as_bytes());
        w.write_record(fields)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

/// Writes `pi_loop.csv` (signals and the navigated point) and `pi_loop_parameters.csv`.
fn write_pi_loop_csv(out: &Path, rec: &Recording) -> Result<Vec<PathBuf>> {
    let c = Columns::new(rec, "the PI-loop run");
    let mut names: Vec<String> = vec!["time".into()];
    names.extend(PI_LOOP_SIGNALS.iter().map(|s| s.to_string()));
    let mut cols: Vec<Vec<f64>> = names.iter().map(|n| c.get(n)).collect::<Result<_>>()?;
    let (x, y, phi) = (c.get("robot.x")?, c.get("robot.y")?, c.get("robot.phi")?);
    let a = c.first("navigator.nav_offset")?;
    cols.push(x.iter().zip(&phi).map(|(x, p)| x + a * p.cos()).collect());
    cols.push(y.iter().zip(&phi).map(|(y, p)| y + a * p.sin()).collect());
    names.push("midpoint.x".into());
    names.push("midpoint.y".into());
    let rows: Vec<Vec<f64>> = (0..rec.rows.len())
        .map(|k| cols.iter().map(|col| col[k]).collect())
        .collect();
    let header: Vec<&str> = names.iter().map(String::as_str).collect();
    let data = out.join("pi_loop.csv");
    write_csv(&data, &header, &rows)?;
    let params = out.join("pi_loop_parameters.csv");
    let mut w = csv::Writer::from_path(&params)
        .with_context(|| format!("creating {}", params.display()))?;
    w.write_record(["variable", "value"])
        .with_context(|| format!("writing {}", params.display()))?;
    for name in PI_LOOP_PARAMETERS {
        w.write_record([name.to_string(), format!("{:?}", c.first(name)?)])
            .with_context(|| format!("writing {}", params.display()))?;
    }
    w.flush()
        .with_context(|| format!("writing {}", params.display()))?;
    Ok(vec![data, params])
}

/// The paper's experiment with the PI loops: run, CSV, figures, metrics; prints the table
/// and a summary. Returns the files written.
pub fn paper_experiment(out: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let ssp = ssp_dir().join("pi_loop.ssp");
    if !ssp.is_file() {
        bail!(
            "{}: not found; run `diffdrive package` first",
            ssp.display()
        );
    }
    let started = Instant::now();
    let rec = run_pi_loop(&ssp)?;
    let run_time = started.elapsed().as_secs_f64();
    let simulated =
        fmt_short(rec.rows.last().map_or(0.0, |r| r[0]) - rec.rows.first().map_or(0.0, |r| r[0]));
    let mut written = write_pi_loop_csv(out, &rec)?;
    written.extend(write_pi_loop_figures(out, &rec)?);

    let (step, step_rec) = wheel_step_comparison(10.0)?;
    let step_csv = out.join("pi_step.csv");
    let header: Vec<&str> = step_rec.header.iter().map(String::as_str).collect();
    let keep: Vec<usize> = header
        .iter()
        .enumerate()
        .filter(|(_, h)| {
            [
                "time",
                "wheel.omega",
                "wheel.i",
                "wheel.u_applied",
                "pi.u",
                "pi.omega_ref",
            ]
            .contains(h)
        })
        .map(|(k, _)| k)
        .collect();
    let rows: Vec<Vec<f64>> = step_rec
        .rows
        .iter()
        .map(|r| keep.iter().map(|&k| r[k]).collect())
        .collect();
    let kept: Vec<&str> = keep.iter().map(|&k| header[k]).collect();
    write_csv(&step_csv, &kept, &rows)?;
    written.push(step_csv);
    written.push(write_step_figure(out, &step)?);

    let metrics = pi_loop_metrics(&rec, &step)?;
    let table = metrics_markdown(&metrics);
    let md = format!(
        "# Metrics: the paper's experiment with the PI velocity loops\n\n\
         Section 5 of the paper: the robot starts at [0.5 0 pi] at rest; the reference moves \
         from the origin along heading pi/4 at 0.5 m/s and stops after 3 s; navigation \
         k_rho = 2, k_alpha = 5, k_beta = -1 at 10 ms; PI wheel loops at 2 ms. Run through the \
         co-simulation master on `target/ssp/pi_loop.ssp`, 10 s at a 1 ms communication step \
         ({} points). The navigated point is the axle midpoint. Written by \
         `cargo run --release -- experiment`.\n\n{table}",
        rec.rows.len()
    );
    let md_path = out.join("metrics.md");
    write_text(&md_path, &md)?;
    let csv_path = out.join("metrics.csv");
    write_metrics_csv(&csv_path, &metrics)?;
    written.push(md_path);
    written.push(csv_path);

    println!();
    println!("{table}");
    let c = Columns::new(&rec, "the PI-loop run");
    let predicted_rho = c.first("reference.speed")? / c.first("navigator.k_rho")?;
    let find = |q: &str| metrics.iter().find(|m| m.quantity.starts_with(q));
    let show = |q: &str| find(q).map(value_text).unwrap_or_default();
    println!(
        "PI loop (paper Section 5): {simulated} s through the master in {run_time:.2} s; final \
         position error of the axle midpoint {} m, heading error {} rad; mean rho while following \
         the line {} m (v/k_rho = {} m); settled (rho < 1 mm) {} s after the reference stops; \
         peak currents {} / {} A.",
        show("position error"),
        show("heading error"),
        show("mean rho"),
        fmt_num(predicted_rho),
        show("settling after"),
        show("peak |i_R|"),
        show("peak |i_L|"),
    );
    println!(
        "wheel PI step to {} rad/s: overshoot {} % (design {} %), 2 % settling {} s (design {} s); \
         gains r0 = {}, r_-1 = {} (Table 2: 0.1598, 2.9529).",
        fmt_num(step.omega_ref),
        fmt_num(step.measured.overshoot_percent),
        fmt_num(step.predicted.overshoot_percent),
        step.measured
            .settling_time
            .map(fmt_num)
            .unwrap_or("-".into()),
        step.predicted
            .settling_time
            .map(fmt_num)
            .unwrap_or("-".into()),
        show("r0"),
        show("r_-1"),
    );
    Ok(written)
}

// ---------------------------------------------------------------------------------------
// The open-loop demo
// ---------------------------------------------------------------------------------------

/// The voltage schedule of the open-loop demo: (from time, u_R, u_L).
pub const OPEN_LOOP_SCHEDULE: &[(f64, f64, f64)] = &[
    (0.0, 2.0, 2.0),
    (1.0, 2.4, 2.0),
    (2.5, 4.0, 4.0),
    (3.5, 1.6, 2.2),
    (5.0, 0.0, 0.0),
];

pub fn voltages_at(t: f64) -> (f64, f64) {
    let mut u = (0.0, 0.0);
    for &(from, ur, ul) in OPEN_LOOP_SCHEDULE {
        if t + 1e-12 >= from {
            u = (ur, ul);
        }
    }
    u
}

pub const RECORDED: &[&str] = &[
    "x",
    "y",
    "phi",
    "v",
    "omega",
    "omega_R",
    "omega_L",
    "i_R",
    "i_L",
    "u_R_applied",
    "u_L_applied",
];

/// Runs the robot for 6 s at 1 ms and returns the rows (t, then `RECORDED`).
pub fn run_open_loop(fmu: &Fmu) -> Result<Vec<Vec<f64>>> {
    let h = 1e-3;
    let n = 6000;
    let mut robot = fmu.instantiate("robot", false).map_err(|e| anyhow!(e))?;
    let inputs = [
        fmu.vr("u_R").map_err(|e| anyhow!(e))?,
        fmu.vr("u_L").map_err(|e| anyhow!(e))?,
    ];
    let outputs: Vec<u32> = RECORDED
        .iter()
        .map(|n| fmu.vr(n))
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow!(e))?;
    robot.setup_experiment(0.0, Some(n as f64 * h))?;
    robot.enter_initialization_mode()?;
    robot.exit_initialization_mode()?;
    let mut rows = Vec::with_capacity(n + 1);
    for k in 0..=n {
        let t = k as f64 * h;
        let (ur, ul) = voltages_at(t);
        robot.set_real(&inputs, &[ur, ul])?;
        let mut row = vec![t];
        row.extend(robot.get_real(&outputs)?);
        rows.push(row);
        if k < n {
            robot.do_step(t, h)?;
        }
    }
    robot.terminate()?;
    Ok(rows)
}

pub fn open_loop(out: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let path = fmu_path("DiffDriveRobot");
    let fmu = Fmu::open(&path).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    let rows = run_open_loop(&fmu).with_context(|| format!("running {}", path.display()))?;
    let mut header = vec!["t"];
    header.extend_from_slice(RECORDED);
    let csv_path = out.join("open_loop.csv");
    write_csv(&csv_path, &header, &rows)?;
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let series = |x: &str, y: &str, label: &'static str| {
        Series::new(label, rows.iter().map(|r| (r[col(x)], r[col(y)])).collect())
    };
    let t_range = Some((0.0, 6.0));
    let mut written = vec![csv_path];

    let mut p = Panel::new("x [m]", "y [m]");
    p.equal_axes = true;
    p.series.push(series("x", "y", "robot reference point P"));
    let start = (rows[0][col("x")], rows[0][col("y")]);
    p.markers
        .push(Marker::new("start", start, MarkerShape::Square, GREEN));
    let file = out.join("open_loop_path.png");
    line_plot(&file, &Figure::new("Open loop: path of the robot", vec![p]))?;
    written.push(file);

    let mut p = Panel::new("t [s]", "i [A]");
    p.x_range = t_range;
    p.series.push(series("t", "i_R", "i_R"));
    p.series.push(series("t", "i_L", "i_L"));
    let file = out.join("open_loop_currents.png");
    line_plot(&file, &Figure::new("Open loop: armature currents", vec![p]))?;
    written.push(file);

    let mut pv = Panel::new("t [s]", "v [m/s]");
    pv.x_range = t_range;
    pv.series.push(series("t", "v", "v"));
    let mut po = Panel::new("t [s]", "omega [rad/s]");
    po.x_range = t_range;
    po.series.push(series("t", "omega", "omega").color(RED));
    let file = out.join("open_loop_velocities.png");
    line_plot(&file, &Figure::new("Open loop: velocities", vec![pv, po]))?;
    written.push(file);

    let last = rows.last().unwrap();
    println!(
        "open-loop demo: 6 s at 1 ms; final x = {:.4} m, y = {:.4} m, phi = {:.4} rad; wrote {}",
        last[col("x")],
        last[col("y")],
        last[col("phi")],
        out.display()
    );
    Ok(written)
}

// ---------------------------------------------------------------------------------------
// The neural loop against the PI loop (Fig. 10-12 overlays, the paper's claims) and the
// uneven load of the Conclusions
// ---------------------------------------------------------------------------------------

/// The sum of `|y(k+1) - y(k)|`: how much a signal moves in all (its smoothness).
pub fn total_variation(y: &[f64]) -> f64 {
    y.windows(2).map(|w| (w[1] - w[0]).abs()).sum()
}

/// How often `y` crosses from below `-deadband` to above `deadband` or back: sign changes
/// that a band of `deadband` around 0 does not hide (noise-free chatter counting).
pub fn sign_changes(y: &[f64], deadband: f64) -> usize {
    let mut last: Option<bool> = None;
    let mut n = 0;
    for &v in y {
        let side = if v > deadband {
            Some(true)
        } else if v < -deadband {
            Some(false)
        } else {
            None
        };
        if let Some(s) = side {
            if last.is_some_and(|l| l != s) {
                n += 1;
            }
            last = Some(s);
        }
    }
    n
}

/// The RMS of `y` minus its centred moving average over `2 half + 1` samples: the
/// high-frequency part of a signal (the moving average keeps the slow part).
pub fn high_frequency_rms(y: &[f64], half: usize) -> f64 {
    let n = y.len();
    if n == 0 {
        return 0.0;
    }
    let mut prefix = vec![0.0; n + 1];
    for k in 0..n {
        prefix[k + 1] = prefix[k] + y[k];
    }
    let sum: f64 = (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(half), (k + half + 1).min(n));
            let mean = (prefix[b] - prefix[a]) / (b - a) as f64;
            (y[k] - mean).powi(2)
        })
        .sum();
    (sum / n as f64).sqrt()
}

/// The velocity controller of a loop system: its instance names are `<prefix>_R`, `<prefix>_L`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Controller {
    /// `pi_R`, `pi_L`: PiWheelController.
    Pi,
    /// `nn_R`, `nn_L`: InverseNeuralController.
    Neural,
}

impl Controller {
    pub fn prefix(self) -> &'static str {
        match self {
            Controller::Pi => "pi",
            Controller::Neural => "nn",
        }
    }
}

/// The signals and parameters a loop comparison records for a controller.
pub fn loop_record(ctrl: Controller) -> Vec<String> {
    let p = ctrl.prefix();
    let mut names: Vec<String> = PI_LOOP_SIGNALS
        .iter()
        .filter(|s| !s.starts_with("pi_"))
        .map(|s| s.to_string())
        .collect();
    for wheel in ["R", "L"] {
        for var in ["u", "U_min", "U_max"] {
            names.push(format!("{p}_{wheel}.{var}"));
        }
    }
    names.extend(
        [
            "robot.I_max",
            "robot.tau_zR",
            "robot.tau_zL",
            "reference.speed",
            "reference.duration",
            "navigator.k_rho",
            "navigator.nav_offset",
        ]
        .map(String::from),
    );
    names
}

/// Runs a loop system (the Section 5 schedule, 10 s) at a 1 ms communication step.
pub fn run_loop(ssp: &Path, ctrl: Controller) -> Result<Recording> {
    if !ssp.is_file() {
        bail!(
            "{}: not found; run `diffdrive package` first",
            ssp.display()
        );
    }
    let options = Options {
        step: Some(1e-3),
        record: Some(loop_record(ctrl)),
        ..Options::default()
    };
    let mut sim =
        Simulation::load(ssp, options).with_context(|| format!("loading {}", ssp.display()))?;
    sim.run()
        .with_context(|| format!("running {}", ssp.display()))
}

/// What the comparison measures on one loop run.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopSummary {
    pub final_position_error: f64,
    pub final_heading_error: f64,
    pub rho_5: Option<f64>,
    pub rho_8: Option<f64>,
    pub rho_10: Option<f64>,
    /// Mean rho while following the line (1.5 s .. the reference stop).
    pub line_rho: Option<f64>,
    /// Seconds after the reference stops until rho stays below 1 cm / 1 mm.
    pub settle_1cm: Option<f64>,
    pub settle_1mm: Option<f64>,
    pub rms_v: f64,
    pub rms_omega: f64,
    /// Sign changes of omega - omega_ref beyond a 0.01 rad/s band, and the RMS of its part
    /// faster than a 50 ms moving average.
    pub omega_sign_changes: usize,
    pub omega_hf_rms: f64,
    pub peak_i: (f64, f64),
    pub i_max: f64,
    /// Seconds at either voltage bound, right and left controller.
    pub bound_time: (f64, f64),
    /// Total variation of i_R and i_L.
    pub current_tv: (f64, f64),
    pub t_end: f64,
}

pub const OMEGA_DEADBAND: f64 = 0.01;

pub fn summarize_loop(rec: &Recording, ctrl: Controller, source: &str) -> Result<LoopSummary> {
    let c = Columns::new(rec, source);
    let t = c.get("time")?;
    let t_end = *t.last().ok_or_else(|| anyhow!("{source}: empty"))?;
    let last = |name: &str| -> Result<f64> {
        c.get(name)?
            .last()
            .copied()
            .ok_or_else(|| anyhow!("{source}: empty"))
    };
    let (x, y, phi) = (last("robot.x")?, last("robot.y")?, last("robot.phi")?);
    let a = c.first("navigator.nav_offset")?;
    let (_, _, dist, eph) = posture_error(
        (x + a * phi.cos(), y + a * phi.sin(), phi),
        (
            last("reference.x_ref")?,
            last("reference.y_ref")?,
            last("reference.phi_ref")?,
        ),
    );
    let rho = c.get("navigator.rho")?;
    let duration = c.first("reference.duration")?;
    let settle = |thr: f64| settled_below(&t, &rho, duration, thr).map(|ts| ts - duration);
    let (v, v_ref) = (c.get("robot.v")?, c.get("navigator.v_ref")?);
    let (om, om_ref) = (c.get("robot.omega")?, c.get("navigator.omega_ref")?);
    let e_om: Vec<f64> = om.iter().zip(&om_ref).map(|(a, b)| a - b).collect();
    let dt = if t.len() > 1 { t[1] - t[0] } else { 1e-3 };
    let half = ((0.025 / dt).round() as usize).max(1);
    let (i_r, i_l) = (c.get("robot.i_R")?, c.get("robot.i_L")?);
    let p = ctrl.prefix();
    let mut bound = [0.0; 2];
    for (k, wheel) in ["R", "L"].iter().enumerate() {
        let u = c.get(&format!("{p}_{wheel}.u"))?;
        let (lo, hi) = (
            c.first(&format!("{p}_{wheel}.U_min"))?,
            c.first(&format!("{p}_{wheel}.U_max"))?,
        );
        let tol = 1e-9 * (1.0 + lo.abs().max(hi.abs()));
        let (at_lo, at_hi) = time_at_bounds(&t, &u, lo, hi, tol);
        bound[k] = at_lo + at_hi;
    }
    Ok(LoopSummary {
        final_position_error: dist,
        final_heading_error: eph,
        rho_5: value_at(&t, &rho, 5.0),
        rho_8: value_at(&t, &rho, 8.0),
        rho_10: value_at(&t, &rho, 10.0),
        line_rho: mean_between(&t, &rho, 1.5, duration),
        settle_1cm: settle(1e-2),
        settle_1mm: settle(1e-3),
        rms_v: rms_difference(&v_ref, &v),
        rms_omega: rms_difference(&om_ref, &om),
        omega_sign_changes: sign_changes(&e_om, OMEGA_DEADBAND),
        omega_hf_rms: high_frequency_rms(&e_om, half),
        peak_i: (peak_abs(&t, &i_r).0, peak_abs(&t, &i_l).0),
        i_max: c.first("robot.I_max")?,
        bound_time: (bound[0], bound[1]),
        current_tv: (total_variation(&i_r), total_variation(&i_l)),
        t_end,
    })
}

/// A markdown table with padded columns.
pub fn markdown_table(header: &[&str], rows: &[Vec<String>]) -> String {
    let esc = |s: &str| s.replace('|', "\\|");
    let header: Vec<String> = header.iter().map(|h| esc(h)).collect();
    let rows: Vec<Vec<String>> = rows
        .iter()
        .map(|r| r.iter().map(|c| esc(c)).collect())
        .collect();
    let mut width: Vec<usize> = header.iter().map(|h| h.chars().count()).collect();
    for r in &rows {
        for (w, c) in width.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |cells: &[String]| {
        let mut s = String::from("|");
        for (c, w) in cells.iter().zip(&width) {
            write!(s, " {c}{} |", " ".repeat(w - c.chars().count())).unwrap();
        }
        s.push('\n');
        s
    };
    let mut out = line(&header);
    out.push('|');
    for w in &width {
        write!(out, "{}|", "-".repeat(w + 2)).unwrap();
    }
    out.push('\n');
    for r in &rows {
        out.push_str(&line(r));
    }
    out
}

fn opt(v: Option<f64>) -> String {
    v.map(fmt_num).unwrap_or_else(|| "not reached".into())
}

/// (quantity, unit, value per summary) rows of the comparison.
pub fn comparison_rows(s: &[&LoopSummary]) -> Vec<(String, &'static str, Vec<String>)> {
    let row = |q: &str, unit: &'static str, f: &dyn Fn(&LoopSummary) -> String| {
        (q.to_string(), unit, s.iter().map(|x| f(x)).collect())
    };
    vec![
        row("final position error |midpoint - ref|", "m", &|x| {
            fmt_num(x.final_position_error)
        }),
        row("final heading error", "rad", &|x| {
            fmt_num(x.final_heading_error)
        }),
        row("rho at t = 5 s", "m", &|x| opt(x.rho_5)),
        row("rho at t = 8 s", "m", &|x| opt(x.rho_8)),
        row("rho at t = 10 s", "m", &|x| opt(x.rho_10)),
        row(
            "mean rho while following the line (1.5 .. 3 s)",
            "m",
            &|x| opt(x.line_rho),
        ),
        row("settling after the stop: rho < 1 cm", "s", &|x| {
            opt(x.settle_1cm)
        }),
        row("settling after the stop: rho < 1 mm", "s", &|x| {
            opt(x.settle_1mm)
        }),
        row("RMS of v_ref - v", "m/s", &|x| fmt_num(x.rms_v)),
        row("RMS of omega_ref - omega", "rad/s", &|x| {
            fmt_num(x.rms_omega)
        }),
        row(
            "sign changes of omega - omega_ref (beyond +-0.01 rad/s)",
            "",
            &|x| x.omega_sign_changes.to_string(),
        ),
        row(
            "high-frequency RMS of omega - omega_ref (minus 50 ms moving mean)",
            "rad/s",
            &|x| fmt_num(x.omega_hf_rms),
        ),
        row("peak |i_R|", "A", &|x| fmt_num(x.peak_i.0)),
        row("peak |i_L|", "A", &|x| fmt_num(x.peak_i.1)),
        row("time of u_R at a voltage bound", "s", &|x| {
            fmt_num(x.bound_time.0)
        }),
        row("time of u_L at a voltage bound", "s", &|x| {
            fmt_num(x.bound_time.1)
        }),
        row(
            "total variation of i_R (sum of |i(k+1) - i(k)|)",
            "A",
            &|x| fmt_num(x.current_tv.0),
        ),
        row("total variation of i_L", "A", &|x| fmt_num(x.current_tv.1)),
    ]
}

/// One of the paper's claims and what the measurements say about it.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    pub claim: &'static str,
    pub confirmed: Option<bool>,
    pub evidence: String,
}

impl Verdict {
    pub fn word(&self) -> &'static str {
        match self.confirmed {
            Some(true) => "confirmed",
            Some(false) => "not confirmed",
            None => "partly confirmed",
        }
    }
}

/// `Some(true)` when every check holds, `Some(false)` when none does, `None` otherwise.
fn all_or_none(checks: &[bool]) -> Option<bool> {
    if checks.iter().all(|&c| c) {
        Some(true)
    } else if checks.iter().all(|&c| !c) {
        Some(false)
    } else {
        None
    }
}

/// `a < b` where "not reached" counts as infinitely late.
fn earlier(a: Option<f64>, b: Option<f64>) -> bool {
    a.unwrap_or(f64::INFINITY) < b.unwrap_or(f64::INFINITY)
}

/// The claims (a)-(d) decided from the PI and neural summaries.
pub fn claims(pi: &LoopSummary, nn: &LoopSummary) -> Vec<Verdict> {
    let mut v = Vec::new();
    v.push(Verdict {
        claim: "(a) the neural loop tracks v_ref nearly ideally (better than PI)",
        confirmed: Some(nn.rms_v < pi.rms_v),
        evidence: format!(
            "RMS of v_ref - v: neural {} m/s vs PI {} m/s (ratio {})",
            fmt_num(nn.rms_v),
            fmt_num(pi.rms_v),
            fmt_num(nn.rms_v / pi.rms_v)
        ),
    });
    let osc = [
        nn.omega_sign_changes > pi.omega_sign_changes,
        nn.omega_hf_rms > pi.omega_hf_rms,
    ];
    v.push(Verdict {
        claim: "(b) omega oscillates around omega_ref in the neural loop",
        confirmed: all_or_none(&osc),
        evidence: format!(
            "sign changes of omega - omega_ref beyond +-{} rad/s: neural {} vs PI {}; \
             high-frequency RMS: neural {} vs PI {} rad/s; RMS of omega_ref - omega: neural {} \
             vs PI {} rad/s",
            fmt_short(OMEGA_DEADBAND),
            nn.omega_sign_changes,
            pi.omega_sign_changes,
            fmt_num(nn.omega_hf_rms),
            fmt_num(pi.omega_hf_rms),
            fmt_num(nn.rms_omega),
            fmt_num(pi.rms_omega)
        ),
    });
    let faster = [
        earlier(nn.settle_1cm, pi.settle_1cm),
        earlier(nn.settle_1mm, pi.settle_1mm),
        nn.rho_5.unwrap_or(f64::INFINITY) < pi.rho_5.unwrap_or(f64::INFINITY),
    ];
    v.push(Verdict {
        claim: "(c) the posture error decays faster with the neural loop",
        confirmed: all_or_none(&faster),
        evidence: format!(
            "after the reference stops, rho < 1 cm after neural {} s vs PI {} s; rho < 1 mm \
             after neural {} s vs PI {} s; rho at 5 s: neural {} m vs PI {} m",
            opt(nn.settle_1cm),
            opt(pi.settle_1cm),
            opt(nn.settle_1mm),
            opt(pi.settle_1mm),
            opt(nn.rho_5),
            opt(pi.rho_5)
        ),
    });
    let smoother = [
        pi.current_tv.0 < nn.current_tv.0,
        pi.current_tv.1 < nn.current_tv.1,
    ];
    v.push(Verdict {
        claim: "(d) the PI loop's currents are smoother",
        confirmed: all_or_none(&smoother),
        evidence: format!(
            "total variation of i_R: PI {} A vs neural {} A; of i_L: PI {} A vs neural {} A",
            fmt_num(pi.current_tv.0),
            fmt_num(nn.current_tv.0),
            fmt_num(pi.current_tv.1),
            fmt_num(nn.current_tv.1)
        ),
    });
    v
}

fn comparison_figures(out: &Path, pi: &Recording, nn: &Recording) -> Result<Vec<PathBuf>> {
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

fn write_comparison_csv(
    path: &Path,
    names: &[&str],
    rows: &[(String, &'static str, Vec<String>)],
) -> Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("creating {}", path.display()))?;
    let mut header = vec!["quantity", "unit"];
    header.extend_from_slice(names);
    w.write_record(&header)
        .with_context(|| format!("writing {}", path.display()))?;
    for (q, unit, values) in rows {
        let mut r = vec![q.as_str(), unit];
        r.extend(values.iter().map(String::as_str));
        w.write_record(&r)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))
}

fn table_of(names: &[&str], rows: &[(String, &'static str, Vec<String>)]) -> String {
    let mut header = vec!["quantity", "unit"];
    header.extend_from_slice(names);
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|(q, u, v)| {
            let mut r = vec![q.clone(), u.to_string()];
            r.extend(v.iter().cloned());
            r
        })
        .collect();
    markdown_table(&header, &cells)
}

/// The neural loop beside the PI loop: runs both, writes the overlay figures and
/// `comparison.md`/`.csv` with the claims, prints the table. Returns the files written.
pub fn neural_comparison(out: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let pi = run_loop(&ssp_dir().join("pi_loop.ssp"), Controller::Pi)?;
    let nn = run_loop(&ssp_dir().join("neural_loop.ssp"), Controller::Neural)?;
    let sp = summarize_loop(&pi, Controller::Pi, "the PI-loop run")?;
    let sn = summarize_loop(&nn, Controller::Neural, "the neural-loop run")?;
    let mut written = comparison_figures(out, &pi, &nn)?;
    let names = ["PI loop", "neural loop"];
    let rows = comparison_rows(&[&sp, &sn]);
    let table = table_of(&names, &rows);
    let verdicts = claims(&sp, &sn);
    let mut claims_md = String::new();
    for v in &verdicts {
        writeln!(
            claims_md,
            "- **{}**: {}. {}.",
            v.claim,
            v.word(),
            v.evidence
        )
        .unwrap();
    }
    let md = format!(
        "# PI vs inverse neural velocity loops\n\n\
         The Section 5 experiment through the co-simulation master on `target/ssp/pi_loop.ssp` \
         and `target/ssp/neural_loop.ssp` (one shipped model shared by both wheels), 10 s at a \
         1 ms communication step. Written by `cargo run --release -- experiment`.\n\n{table}\n\
         ## The paper's claims\n\nDecided by the code from the numbers above (\"partly\" when \
         some of the checks hold and some do not).\n\n{claims_md}"
    );
    let md_path = out.join("comparison.md");
    write_text(&md_path, &md)?;
    let csv_path = out.join("comparison.csv");
    write_comparison_csv(&csv_path, &names, &rows)?;
    written.push(md_path);
    written.push(csv_path);
    println!("\nPI vs neural velocity loops:\n\n{table}\n{claims_md}");
    Ok(written)
}

/// The data of `train generate` (Fig. 5, its defaults) on WheelDrive.fmu loaded by a
/// disturbance torque `tau_z`, written in the dataset format `train fit` reads.
pub fn generate_loaded_wheel_data(tau_z: f64, seed: u64, path: &Path) -> Result<()> {
    let (tau_z, seed) = (tau_z.to_string(), seed.to_string());
    run_train(&[
        "generate".as_ref(),
        "--tau-z".as_ref(),
        tau_z.as_ref(),
        "--data-seed".as_ref(),
        seed.as_ref(),
        "--out".as_ref(),
        path.as_os_str(),
    ])
}

/// Trains the inverse model on `data` with `train fit` (its defaults).
fn fit_weights(data: &Path, weights: &Path) -> Result<()> {
    run_train(&[
        "fit".as_ref(),
        "--data".as_ref(),
        data.as_os_str(),
        "--out".as_ref(),
        weights.as_os_str(),
        "--quiet".as_ref(),
    ])
}

/// Runs `diffdrive train ARGS` (this executable), so the experiment trains exactly as a
/// user would.
fn run_train(args: &[&std::ffi::OsStr]) -> Result<()> {
    let exe = std::env::current_exe().context("locating the diffdrive executable")?;
    let done = std::process::Command::new(&exe)
        .arg("train")
        .args(args)
        .output()
        .with_context(|| format!("running {} train", exe.display()))?;
    if !done.status.success() {
        bail!(
            "{} train {:?} failed: {}{}",
            exe.display(),
            args,
            String::from_utf8_lossy(&done.stdout),
            String::from_utf8_lossy(&done.stderr)
        );
    }
    Ok(())
}

/// `ssd` with a `weights_file` binding on the component `component`.
pub fn bind_weights_file(ssd: &str, component: &str, weights: &Path) -> Result<String> {
    let start = ssd
        .find(&format!("<ssd:Component name=\"{component}\""))
        .ok_or_else(|| anyhow!("no component {component} in the system"))?;
    let close = "</ssd:Connectors>";
    let at = start
        + ssd[start..]
            .find(close)
            .ok_or_else(|| anyhow!("component {component} has no connectors"))?
        + close.len();
    let path = weights.display().to_string();
    if path.contains(['"', '<', '&']) {
        bail!("{path}: a path with XML special characters");
    }
    let binding = format!(
        "\n        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>\n          \
         <ssv:ParameterSet version=\"1.0\" name=\"weights\"><ssv:Parameters>\n            \
         <ssv:Parameter name=\"weights_file\"><ssv:String value=\"{path}\"/></ssv:Parameter>\n          \
         </ssv:Parameters></ssv:ParameterSet>\n        \
         </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"
    );
    Ok(format!("{}{binding}{}", &ssd[..at], &ssd[at..]))
}

/// The uneven-load system with one model per wheel, each trained on its own wheel's data
/// (the right wheel loaded by the robot's tau_zR, the left by tau_zL); the data and the
/// weights go to `out`. Returns the recording.
fn run_per_wheel_models(out: &Path, tau: (f64, f64)) -> Result<Recording> {
    let out = std::path::absolute(out).with_context(|| format!("resolving {}", out.display()))?;
    let mut weights = Vec::new();
    for (wheel, tau_z) in [("R", tau.0), ("L", tau.1)] {
        let data = out.join(format!("uneven_wheel_{wheel}_data.csv"));
        generate_loaded_wheel_data(tau_z, 1, &data)?;
        let w = out.join(format!("uneven_wheel_{wheel}_weights.json"));
        fit_weights(&data, &w)?;
        weights.push(w);
    }
    let src = crate::package::workspace_root()
        .join("examples")
        .join("uneven_neural_shared")
        .join("SystemStructure.ssd");
    let ssd =
        std::fs::read_to_string(&src).with_context(|| format!("reading {}", src.display()))?;
    let ssd = bind_weights_file(&ssd, "nn_R", &weights[0])?;
    let ssd = bind_weights_file(&ssd, "nn_L", &weights[1])?;
    let dir = tempfile::Builder::new()
        .prefix("diffdrive-uneven-")
        .tempdir()
        .context("creating a temporary directory for the per-wheel system")?;
    let res = dir.path().join("resources");
    std::fs::create_dir(&res).with_context(|| format!("creating {}", res.display()))?;
    for name in [
        "DiffDriveRobot",
        "LineReference",
        "PostureNavigator",
        "InverseNeuralController",
    ] {
        let from = fmu_path(name);
        std::fs::copy(&from, res.join(format!("{name}.fmu")))
            .with_context(|| format!("copying {}", from.display()))?;
    }
    let path = dir.path().join("SystemStructure.ssd");
    write_text(&path, &ssd)?;
    run_loop(&path, Controller::Neural)
}

/// The uneven load: a disturbance torque on the right wheel, PI against the shared neural
/// model. Writes `uneven_load.md`/`.csv` and prints the table.
pub fn uneven_load(out: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let runs = [
        ("PI", "uneven_pi", Controller::Pi),
        (
            "neural, shared model",
            "uneven_neural_shared",
            Controller::Neural,
        ),
    ];
    let mut rows = Vec::new();
    let mut tau = (f64::NAN, f64::NAN);
    let row = |label: &str, system: &str, s: &LoopSummary| {
        vec![
            label.to_string(),
            system.to_string(),
            fmt_num(s.final_position_error),
            fmt_num(s.final_heading_error),
            opt(s.rho_5),
            opt(s.rho_10),
            opt(s.settle_1mm),
            fmt_num(s.peak_i.0),
            fmt_num(s.peak_i.1),
        ]
    };
    for (label, system, ctrl) in runs {
        let rec = run_loop(&ssp_dir().join(format!("{system}.ssp")), ctrl)?;
        let c = Columns::new(&rec, system);
        tau = (c.first("robot.tau_zR")?, c.first("robot.tau_zL")?);
        let s = summarize_loop(&rec, ctrl, system)?;
        rows.push(row(label, &format!("{system}.ssp"), &s));
    }
    let per_wheel = run_per_wheel_models(out, tau)?;
    let s = summarize_loop(&per_wheel, Controller::Neural, "the per-wheel system")?;
    rows.push(row(
        "neural, one model per wheel",
        "uneven_neural_shared + nn_R/nn_L.weights_file",
        &s,
    ));
    let (tau_r, tau_l) = tau;
    let header = [
        "velocity loops",
        "system",
        "final position error [m]",
        "final heading error [rad]",
        "rho at 5 s [m]",
        "rho at 10 s [m]",
        "rho < 1 mm after the stop [s]",
        "peak |i_R| [A]",
        "peak |i_L| [A]",
    ];
    let table = markdown_table(&header, &rows);
    let md = format!(
        "# Uneven load\n\nThe Section 5 experiment with a disturbance torque on one wheel \
         (the paper's Conclusions): tau_zR = {} N.m, tau_zL = {} N.m, bound in \
         `examples/uneven_*/SystemStructure.ssd`. 10 s at a 1 ms communication step through \
         the co-simulation master.\n\n{table}\n\
         The per-wheel models: the experiment generates the Fig. 5 data (random steps \
         0 .. 4 V, held 0.05 .. 0.5 s, 5 ms, 60 s, seed 1) on WheelDrive.fmu with each \
         wheel's own torque (`diffdrive train generate --tau-z`; \
         `uneven_wheel_R_data.csv`, `uneven_wheel_L_data.csv`), fits each with \
         `diffdrive train fit` (defaults) into `uneven_wheel_R_weights.json` / \
         `uneven_wheel_L_weights.json`, and binds them to nn_R.weights_file and \
         nn_L.weights_file.\n",
        fmt_short(tau_r),
        fmt_short(tau_l)
    );
    let md_path = out.join("uneven_load.md");
    write_text(&md_path, &md)?;
    let csv_path = out.join("uneven_load.csv");
    let mut w = csv::Writer::from_path(&csv_path)
        .with_context(|| format!("creating {}", csv_path.display()))?;
    w.write_record(header)
        .with_context(|| format!("writing {}", csv_path.display()))?;
    for r in &rows {
        w.write_record(r)
            .with_context(|| format!("writing {}", csv_path.display()))?;
    }
    w.flush()
        .with_context(|| format!("writing {}", csv_path.display()))?;
    println!(
        "\nuneven load (tau_zR = {} N.m, tau_zL = {} N.m):\n\n{table}",
        fmt_short(tau_r),
        fmt_short(tau_l)
    );
    let mut written = vec![md_path, csv_path];
    for wheel in ["R", "L"] {
        written.push(out.join(format!("uneven_wheel_{wheel}_data.csv")));
        written.push(out.join(format!("uneven_wheel_{wheel}_weights.json")));
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(t_end: f64, dt: f64) -> Vec<f64> {
        let n = (t_end / dt).round() as usize;
        (0..=n).map(|k| k as f64 * dt).collect()
    }

    #[test]
    fn value_at_interpolates_and_refuses_outside() {
        let t = [0.0, 1.0, 2.0];
        let y = [0.0, 10.0, 0.0];
        assert_eq!(value_at(&t, &y, 1.0), Some(10.0));
        assert_eq!(value_at(&t, &y, 0.25), Some(2.5));
        assert_eq!(value_at(&t, &y, 2.0), Some(0.0));
        assert_eq!(value_at(&t, &y, 0.0), Some(0.0));
        assert_eq!(value_at(&t, &y, 2.5), None);
        assert_eq!(value_at(&t, &y, -0.1), None);
        assert_eq!(value_at(&t, &y, f64::NAN), None);
    }

    #[test]
    fn mean_between_is_the_time_average() {
        let t = grid(4.0, 1e-3);
        let y: Vec<f64> = t.iter().map(|&t| 2.0 * t).collect();
        // The mean of 2t over [1, 3] is 4.
        assert!((mean_between(&t, &y, 1.0, 3.0).unwrap() - 4.0).abs() < 1e-9);
        assert_eq!(mean_between(&t, &y, 5.0, 6.0), None);
        assert_eq!(min_max_between(&t, &y, 1.0, 3.0), Some((2.0, 6.0)));
    }

    #[test]
    fn rms_and_peak() {
        assert!((rms_difference(&[3.0, 4.0], &[0.0, 0.0]) - 12.5f64.sqrt()).abs() < 1e-15);
        assert_eq!(rms_difference(&[1.0, 2.0], &[1.0, 2.0]), 0.0);
        let t = grid(1.0, 0.25);
        assert_eq!(peak_abs(&t, &[0.0, -3.0, 2.0, 3.0, 1.0]), (3.0, 0.25));
    }

    #[test]
    fn settling_below_finds_the_last_entry_into_the_band() {
        let t = grid(10.0, 1e-3);
        let y: Vec<f64> = t.iter().map(|&t| (-t).exp()).collect();
        // exp(-t) < 0.01 from t = ln 100 on.
        let ts = settled_below(&t, &y, 0.0, 0.01).unwrap();
        assert!((ts - 100f64.ln()).abs() < 1.5e-3, "{ts}");
        // A later excursion above the threshold moves the settling time past it.
        let mut bumped = y.clone();
        bumped[7000] = 0.5;
        let ts = settled_below(&t, &bumped, 0.0, 0.01).unwrap();
        assert!((ts - 7.001).abs() < 1e-9, "{ts}");
        // Already below at `after`: settled at `after`.
        assert!((settled_below(&t, &y, 6.0, 0.01).unwrap() - 6.0).abs() < 1e-9);
        // Never below.
        assert_eq!(settled_below(&t, &y, 0.0, 1e-9), None);
        // A negative signal counts by its magnitude.
        let neg: Vec<f64> = y.iter().map(|v| -v).collect();
        assert!((settled_below(&t, &neg, 0.0, 0.01).unwrap() - 100f64.ln()).abs() < 1.5e-3);
    }

    #[test]
    fn time_at_bounds_of_a_clamped_sine() {
        let dt = 1e-5;
        let t = grid(2.0, dt);
        let u: Vec<f64> = t
            .iter()
            .map(|&t| (2.0 * (2.0 * PI * t).sin()).clamp(0.0, 1.5))
            .collect();
        let (lo, hi) = time_at_bounds(&t, &u, 0.0, 1.5, 1e-12);
        // Two periods: half of each at 0; at 1.5 while sin >= 0.75.
        let expected_hi = 2.0 * (PI - 2.0 * 0.75f64.asin()) / (2.0 * PI);
        assert!((lo - 1.0).abs() < 1e-4, "{lo}");
        assert!((hi - expected_hi).abs() < 1e-4, "{hi} vs {expected_hi}");
        assert_eq!(
            time_at_bounds(&t, &vec![0.7; t.len()], 0.0, 1.5, 1e-12),
            (0.0, 0.0)
        );
    }

    #[test]
    fn step_metrics_of_known_responses() {
        let t = grid(10.0, 1e-4);
        // First order, tau = 0.5: no overshoot, 2 % settling at tau ln 50.
        let y: Vec<f64> = t.iter().map(|&t| 1.0 - (-t / 0.5).exp()).collect();
        let s = step_metrics(&t, &y, 0.0, 1.0, 0.02);
        assert_eq!(s.overshoot_percent, 0.0);
        assert!((s.settling_time.unwrap() - 0.5 * 50f64.ln()).abs() < 2e-4);
        // Second order, zeta = 0.5, wn = 4: overshoot exp(-pi zeta / sqrt(1 - zeta^2)) at
        // t = pi / wd.
        let (zeta, wn) = (0.5f64, 4.0f64);
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| {
                1.0 - (-zeta * wn * t).exp()
                    * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin())
            })
            .collect();
        let s = step_metrics(&t, &y, 0.0, 1.0, 0.02);
        let expected = 100.0 * (-PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        assert!((s.overshoot_percent - expected).abs() < 1e-3, "{s:?}");
        assert!((s.peak_time - PI / wd).abs() < 2e-4, "{s:?}");
        // The envelope exp(-zeta wn t) / sqrt(1 - zeta^2) enters the 2 % band at an upper
        // bound of the settling time; the sample just before it is outside the band.
        let ts = s.settling_time.unwrap();
        let bound = (1.0 / (0.02 * (1.0 - zeta * zeta).sqrt())).ln() / (zeta * wn);
        assert!(ts > 1.5 && ts <= bound, "{ts} vs {bound}");
        let k = t.iter().position(|&tk| tk >= ts).unwrap();
        assert!((y[k - 1] - 1.0).abs() > 0.02 && (y[k] - 1.0).abs() <= 0.02);
        // A downward step is measured the same way.
        let down: Vec<f64> = y.iter().map(|v| 5.0 - 2.0 * v).collect();
        let d = step_metrics(&t, &down, 5.0, 3.0, 0.02);
        assert!((d.overshoot_percent - expected).abs() < 1e-3, "{d:?}");
        assert_eq!(d.settling_time, s.settling_time);
        // Not settled at the end.
        let ramp: Vec<f64> = t.iter().map(|&t| t / 20.0).collect();
        assert_eq!(step_metrics(&t, &ramp, 0.0, 1.0, 0.02).settling_time, None);
    }

    #[test]
    fn tf2_step_response_matches_the_analytic_second_order() {
        let (zeta, wn) = (0.3f64, 10.0f64);
        let (t, y) = tf2_step_response((0.0, wn * wn), (1.0, 2.0 * zeta * wn, wn * wn), 1e-4, 3.0);
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        for (&t, &y) in t.iter().zip(&y).step_by(97) {
            let exact = 1.0
                - (-zeta * wn * t).exp()
                    * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin());
            assert!((y - exact).abs() < 1e-9, "t = {t}: {y} vs {exact}");
        }
    }

    #[test]
    fn the_pi_design_overshoots_about_12_percent() {
        // Eq. (36)'s first-order part and the gains placed at -15 +- 15j.
        let (z, t2) = (21.23, 0.1394);
        let (r0, r_1) = ((30.0 * t2 - 1.0) / z, 450.0 * t2 / z);
        let (num, den) = pi_closed_loop(z, t2, r0, r_1);
        // The characteristic polynomial is T2 (s^2 + 30 s + 450).
        assert!((den.1 / den.0 - 30.0).abs() < 1e-12 && (den.2 / den.0 - 450.0).abs() < 1e-9);
        let (t, y) = tf2_step_response(num, den, 1e-5, 1.0);
        let s = step_metrics(&t, &y, 0.0, 1.0, 0.02);
        assert!((s.overshoot_percent - 12.2).abs() < 0.3, "{s:?}");
        assert!((y.last().unwrap() - 1.0).abs() < 1e-6);
        // Without the zero the poles give exp(-pi) = 4.3 %.
        assert!((poles_only_overshoot(-15.0, 15.0) - 4.321).abs() < 1e-3);
    }

    #[test]
    fn overshoot_then_undershoot_after_the_first_reach() {
        // Starts below, reaches 0 at index 2, overshoots to 0.3 at 3, undershoots to -0.2
        // at 5; the initial -1 does not count as the undershoot.
        let e = [-1.0, -0.5, 0.0, 0.3, 0.1, -0.2, -0.1, 0.0];
        assert_eq!(overshoot_undershoot(&e), Some((2, 3, 5)));
        assert_eq!(overshoot_undershoot(&[-1.0, -0.5]), None);
    }

    #[test]
    fn smoothness_and_oscillation_measures() {
        assert_eq!(total_variation(&[0.0, 1.0, -1.0, -1.0, 2.0]), 6.0);
        assert_eq!(total_variation(&[]), 0.0);
        // Crossings inside the band do not count; one dip below it does (twice).
        assert_eq!(
            sign_changes(&[1.0, 0.05, -0.05, 0.5, -1.0, 0.0, 2.0], 0.1),
            2
        );
        assert_eq!(sign_changes(&[1.0, 2.0, 3.0], 0.1), 0);
        // A slow ramp has almost no high-frequency part; an alternating sign has all of it.
        let ramp: Vec<f64> = (0..1000).map(|k| k as f64 * 1e-3).collect();
        let alt: Vec<f64> = (0..1000)
            .map(|k| if k % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        assert!(high_frequency_rms(&ramp, 5) < 2e-3);
        assert!(high_frequency_rms(&alt, 5) > 0.9);
    }

    fn summary(rms_v: f64, settle: f64, tv: f64, changes: usize) -> LoopSummary {
        LoopSummary {
            final_position_error: 0.0,
            final_heading_error: 0.0,
            rho_5: Some(settle * 1e-3),
            rho_8: None,
            rho_10: None,
            line_rho: None,
            settle_1cm: Some(settle),
            settle_1mm: Some(2.0 * settle),
            rms_v,
            rms_omega: 0.1,
            omega_sign_changes: changes,
            omega_hf_rms: changes as f64,
            peak_i: (1.0, 1.0),
            i_max: 1.0,
            bound_time: (0.0, 0.0),
            current_tv: (tv, tv),
            t_end: 10.0,
        }
    }

    #[test]
    fn claims_follow_the_numbers() {
        let pi = summary(0.1, 2.0, 5.0, 3);
        let nn = summary(0.05, 1.0, 50.0, 30);
        let v = claims(&pi, &nn);
        assert!(v.iter().all(|v| v.confirmed == Some(true)), "{v:?}");
        let v = claims(&nn, &pi);
        assert!(v.iter().all(|v| v.confirmed == Some(false)), "{v:?}");
        let mut mixed = nn.clone();
        mixed.settle_1mm = None;
        assert_eq!(claims(&pi, &mixed)[2].confirmed, None);
        assert_eq!(claims(&pi, &mixed)[2].word(), "partly confirmed");
    }

    #[test]
    fn weights_file_binding_goes_into_the_named_component() {
        let ssd = "<ssd:Component name=\"nn_R\" source=\"a\">\n<ssd:Connectors>\n</ssd:Connectors>\n\
                   </ssd:Component><ssd:Component name=\"nn_L\" source=\"a\">\n\
                   <ssd:Connectors></ssd:Connectors></ssd:Component>";
        let out = bind_weights_file(ssd, "nn_L", Path::new("/w/l.json")).unwrap();
        let at = out.find("weights_file").unwrap();
        assert!(at > out.find("name=\"nn_L\"").unwrap());
        assert!(out.contains("<ssv:String value=\"/w/l.json\"/>"));
        assert_eq!(out.matches("ParameterBindings>").count(), 2);
        assert!(bind_weights_file(ssd, "nn_X", Path::new("/w")).is_err());
        assert!(bind_weights_file(ssd, "nn_R", Path::new("/a\"b")).is_err());
    }

    #[test]
    fn posture_error_wraps_the_heading() {
        let (ex, ey, d, eph) = posture_error((1.0, 2.0, PI - 0.1), (1.3, 1.6, -PI + 0.1));
        assert!((ex + 0.3).abs() < 1e-12 && (ey - 0.4).abs() < 1e-12);
        assert!((d - 0.5).abs() < 1e-12);
        assert!((eph + 0.2).abs() < 1e-12, "{eph}");
    }

    #[test]
    fn numbers_and_the_markdown_table() {
        assert_eq!(fmt_num(0.0), "0");
        assert_eq!(fmt_num(0.25), "0.2500");
        assert_eq!(fmt_num(12.2345), "12.23");
        assert_eq!(fmt_num(-2.9529), "-2.953");
        assert_eq!(fmt_num(2.3216e-5), "2.322e-5");
        assert_eq!(fmt_short(1.5), "1.5");
        assert_eq!(fmt_short(3.0), "3");
        assert_eq!(fmt_short(-0.005), "-0.005");
        assert_eq!(fmt_short(5.67), "5.67");
        assert_eq!(fmt_short(0.1), "0.1");
        let rows = vec![
            metric("g", "a", Some(1.0), "m", "2", "n"),
            metric("g", "longer quantity", None, "s", "", ""),
            metric("g", "peak |i|", Some(0.5), "A", "", "a | b"),
        ];
        let md = metrics_markdown(&rows);
        let lines: Vec<&str> = md.lines().collect();
        assert_eq!(lines.len(), 5);
        assert!(lines[1].starts_with("|--"));
        assert!(lines[3].contains("not reached"));
        // Every line has the same width and six columns.
        assert!(
            lines
                .iter()
                .all(|l| l.chars().count() == lines[0].chars().count())
        );
        // Pipes inside cells are escaped.
        assert!(lines[4].contains("peak \\|i\\|") && lines[4].contains("a \\| b"));
        assert!(
            lines
                .iter()
                .all(|l| l.replace("\\|", "").matches('|').count() == 7)
        );
    }
}
