//! The per-run figures of a sweep, computed as the rows arrive (nothing of the trajectory
//! is kept unless asked).
//!
//! The loop metrics read the signals of this project's loop systems (components `robot`,
//! `reference`, `navigator`, and the wheel controllers' inputs through the navigator);
//! the generic ones (`final:`, `min:`, `max:`, `max_abs:`, `mean:`, `rms:` followed by
//! `component.variable`) work on any system.

use anyhow::{Result, bail};

use crate::experiment::signals::posture_error;
use crate::master::RowSink;

/// The loop metrics: name, unit, what it is.
pub const LOOP_METRICS: [(&str, &str, &str); 11] = [
    (
        "final_position_error",
        "m",
        "distance of the navigated point from the reference posture at the stop time",
    ),
    (
        "final_heading_error",
        "rad",
        "|heading - reference heading| at the stop time, wrapped to [0, pi]",
    ),
    (
        "settling_time",
        "s",
        "time after the reference stops until rho stays below settle_threshold (NaN: never)",
    ),
    (
        "turn_after_stop",
        "rad",
        "|heading change| from the reference's stop to the stop time: above 2 pi, the robot circles",
    ),
    ("rms_v_error", "m/s", "RMS of v - v_ref"),
    ("rms_omega_error", "rad/s", "RMS of omega - omega_ref"),
    (
        "rms_wheel_error",
        "rad/s",
        "RMS over both wheels of omega_wheel - omega_wheel_ref",
    ),
    ("peak_current", "A", "largest |i_R|, |i_L|"),
    ("rms_current", "A", "RMS over both armature currents"),
    (
        "time_at_voltage_bounds",
        "s",
        "time either driver's applied voltage is at U_min or U_max",
    ),
    (
        "energy",
        "J",
        "electrical energy drawn by both motors: the integral of max(0, u i)",
    ),
];

/// What each loop metric reads.
fn loop_signals(metric: &str) -> &'static [&'static str] {
    match metric {
        "final_position_error" | "final_heading_error" => &[
            "robot.x",
            "robot.y",
            "robot.phi",
            "reference.x_ref",
            "reference.y_ref",
            "reference.phi_ref",
            "navigator.nav_offset",
        ],
        "settling_time" => &["navigator.rho", "reference.duration"],
        "turn_after_stop" => &["robot.phi", "reference.duration"],
        "rms_v_error" => &["robot.v", "navigator.v_ref"],
        "rms_omega_error" => &["robot.omega", "navigator.omega_ref"],
        "rms_wheel_error" => &[
            "robot.omega_R",
            "robot.omega_L",
            "navigator.omega_Rref",
            "navigator.omega_Lref",
        ],
        "peak_current" | "rms_current" => &["robot.i_R", "robot.i_L"],
        "time_at_voltage_bounds" => &[
            "robot.u_R_applied",
            "robot.u_L_applied",
            "robot.U_min",
            "robot.U_max",
        ],
        "energy" => &[
            "robot.u_R_applied",
            "robot.u_L_applied",
            "robot.i_R",
            "robot.i_L",
        ],
        _ => &[],
    }
}

const GENERIC: [&str; 6] = ["final", "min", "max", "max_abs", "mean", "rms"];

/// The metrics of a sweep and the variables they need recorded.
#[derive(Clone, Debug)]
pub struct MetricSet {
    pub names: Vec<String>,
    /// The variables to record, each once.
    pub record: Vec<String>,
    settle_threshold: f64,
}

impl MetricSet {
    /// Checks the names (default: every loop metric).
    pub fn new(names: Option<&[String]>, settle_threshold: f64) -> Result<MetricSet> {
        let names: Vec<String> = match names {
            Some(n) => n.to_vec(),
            None => LOOP_METRICS.iter().map(|m| m.0.to_string()).collect(),
        };
        if names.is_empty() {
            bail!("metrics is empty: name at least one");
        }
        let mut record: Vec<String> = Vec::new();
        let mut add = |v: &str| {
            if !record.iter().any(|r| r == v) {
                record.push(v.to_string());
            }
        };
        for n in &names {
            if names.iter().filter(|m| *m == n).count() > 1 {
                bail!("metric '{n}' is named twice");
            }
            if let Some((kind, var)) = n.split_once(':') {
                if !GENERIC.contains(&kind) || !var.contains('.') {
                    bail!(
                        "metric '{n}': write one of {}, a colon and component.variable",
                        GENERIC.join(", ")
                    );
                }
                add(var);
            } else if LOOP_METRICS.iter().any(|m| m.0 == n) {
                loop_signals(n).iter().for_each(|v| add(v));
            } else {
                bail!(
                    "unknown metric '{n}': the loop metrics are {}; any variable takes {}",
                    LOOP_METRICS.map(|m| m.0).join(", "),
                    GENERIC
                        .map(|g| format!("{g}:component.variable"))
                        .join(", ")
                );
            }
        }
        Ok(MetricSet {
            names,
            record,
            settle_threshold,
        })
    }

    /// A sink for one run whose rows are `time` then `record` (the master's header).
    pub fn sink(&self) -> MetricSink<'_> {
        MetricSink {
            set: self,
            n: 0,
            t_prev: f64::NAN,
            first: Vec::new(),
            last: Vec::new(),
            acc: Acc::default(),
            generic: vec![Stat::default(); self.names.len()],
        }
    }

    fn col(&self, name: &str) -> usize {
        // `new` recorded every variable a metric reads; the row has time first.
        1 + self
            .record
            .iter()
            .position(|r| r == name)
            .expect("a recorded variable")
    }
}

#[derive(Clone, Debug, Default)]
struct Acc {
    /// The first time of the rows since which rho is below the threshold (NaN: above at
    /// the last row).
    settled_from: f64,
    /// The heading at the first row at or after the reference's stop (NaN: not yet).
    phi_at_stop: f64,
    sq_v: f64,
    sq_omega: f64,
    sq_wheel: f64,
    peak_i: f64,
    sq_i: f64,
    at_bounds: f64,
    energy: f64,
}

#[derive(Clone, Debug)]
struct Stat {
    min: f64,
    max: f64,
    max_abs: f64,
    sum: f64,
    sq: f64,
}

impl Default for Stat {
    fn default() -> Stat {
        Stat {
            min: f64::INFINITY,
            max: f64::NEG_INFINITY,
            max_abs: 0.0,
            sum: 0.0,
            sq: 0.0,
        }
    }
}

/// Accumulates the metrics of one run over its rows.
pub struct MetricSink<'a> {
    set: &'a MetricSet,
    n: u64,
    t_prev: f64,
    first: Vec<f64>,
    last: Vec<f64>,
    acc: Acc,
    generic: Vec<Stat>,
}

impl RowSink for MetricSink<'_> {
    fn row(&mut self, row: &[f64]) -> Result<()> {
        let s = self.set;
        if self.n == 0 {
            self.first = row.to_vec();
            self.acc.settled_from = f64::NAN;
            self.acc.phi_at_stop = f64::NAN;
        }
        let get = |name: &str| row[s.col(name)];
        // The interval since the previous row counts for the values of that row's
        // successor: a sample-and-hold view of each recorded signal.
        let dt = if self.n == 0 {
            0.0
        } else {
            row[0] - self.t_prev
        };
        let a = &mut self.acc;
        for name in &s.names {
            match name.as_str() {
                "settling_time" => {
                    if get("navigator.rho") >= s.settle_threshold {
                        a.settled_from = f64::NAN;
                    } else if a.settled_from.is_nan() {
                        a.settled_from = row[0];
                    }
                }
                "turn_after_stop"
                    if a.phi_at_stop.is_nan() && row[0] >= get("reference.duration") =>
                {
                    a.phi_at_stop = get("robot.phi");
                }
                "rms_v_error" => a.sq_v += (get("robot.v") - get("navigator.v_ref")).powi(2),
                "rms_omega_error" => {
                    a.sq_omega += (get("robot.omega") - get("navigator.omega_ref")).powi(2)
                }
                "rms_wheel_error" => {
                    a.sq_wheel += (get("robot.omega_R") - get("navigator.omega_Rref")).powi(2)
                        + (get("robot.omega_L") - get("navigator.omega_Lref")).powi(2)
                }
                "peak_current" => {
                    a.peak_i = a
                        .peak_i
                        .max(get("robot.i_R").abs())
                        .max(get("robot.i_L").abs())
                }
                "rms_current" => a.sq_i += get("robot.i_R").powi(2) + get("robot.i_L").powi(2),
                "time_at_voltage_bounds" => {
                    let (lo, hi) = (get("robot.U_min"), get("robot.U_max"));
                    let tol = 1e-9 * (1.0 + lo.abs().max(hi.abs()));
                    let at = |u: f64| u <= lo + tol || u >= hi - tol;
                    if at(get("robot.u_R_applied")) || at(get("robot.u_L_applied")) {
                        a.at_bounds += dt;
                    }
                }
                "energy" => {
                    let p = (get("robot.u_R_applied") * get("robot.i_R")).max(0.0)
                        + (get("robot.u_L_applied") * get("robot.i_L")).max(0.0);
                    a.energy += p * dt;
                }
                _ => {}
            }
        }
        for (stat, name) in self.generic.iter_mut().zip(&s.names) {
            if let Some((_, var)) = name.split_once(':') {
                let x = row[s.col(var)];
                stat.min = stat.min.min(x);
                stat.max = stat.max.max(x);
                stat.max_abs = stat.max_abs.max(x.abs());
                stat.sum += x;
                stat.sq += x * x;
            }
        }
        self.t_prev = row[0];
        self.n += 1;
        self.last.clear();
        self.last.extend_from_slice(row);
        Ok(())
    }
}

impl MetricSink<'_> {
    /// The metrics, in the set's order (NaN where the run recorded no row).
    pub fn finish(&self) -> Vec<f64> {
        let s = self.set;
        if self.n == 0 {
            return vec![f64::NAN; s.names.len()];
        }
        let (first, last) = (&self.first, &self.last);
        let end = |name: &str| last[s.col(name)];
        let n = self.n as f64;
        let a = &self.acc;
        let posture = || {
            let (x, y, phi) = (end("robot.x"), end("robot.y"), end("robot.phi"));
            let off = first[s.col("navigator.nav_offset")];
            posture_error(
                (x + off * libm::cos(phi), y + off * libm::sin(phi), phi),
                (
                    end("reference.x_ref"),
                    end("reference.y_ref"),
                    end("reference.phi_ref"),
                ),
            )
        };
        s.names
            .iter()
            .zip(&self.generic)
            .map(|(name, stat)| match name.as_str() {
                "final_position_error" => posture().2,
                "final_heading_error" => posture().3.abs(),
                "settling_time" => {
                    let duration = first[s.col("reference.duration")];
                    // NaN (never settled) stays NaN: f64::max would drop it.
                    let t = a.settled_from - duration;
                    if t < 0.0 { 0.0 } else { t }
                }
                "turn_after_stop" => (end("robot.phi") - a.phi_at_stop).abs(),
                "rms_v_error" => (a.sq_v / n).sqrt(),
                "rms_omega_error" => (a.sq_omega / n).sqrt(),
                "rms_wheel_error" => (a.sq_wheel / (2.0 * n)).sqrt(),
                "peak_current" => a.peak_i,
                "rms_current" => (a.sq_i / (2.0 * n)).sqrt(),
                "time_at_voltage_bounds" => a.at_bounds,
                "energy" => a.energy,
                other => match other.split_once(':') {
                    Some(("final", var)) => end(var),
                    Some(("min", _)) => stat.min,
                    Some(("max", _)) => stat.max,
                    Some(("max_abs", _)) => stat.max_abs,
                    Some(("mean", _)) => stat.sum / n,
                    Some(("rms", _)) => (stat.sq / n).sqrt(),
                    _ => f64::NAN,
                },
            })
            .collect()
    }
}
