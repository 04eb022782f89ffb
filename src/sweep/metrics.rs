//! The per-run figures of a sweep, computed as the rows arrive (nothing of the trajectory
//! is kept unless asked).
//!
//! The loop metrics read the signals of this project's loop systems (components `robot`,
//! `reference`, `navigator`, and the wheel controllers' inputs through the navigator);
//! the generic ones (`final:`, `min:`, `max:`, `max_abs:`, `mean:`, `rms:` followed by
//! `component.variable`) work on any system.

use anyhow::{Result, bail};

use crate::models::navigator::posture_error;
use crate::output::RowSink;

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

/// What a metric computes, read from its name once so that a row dispatches on it without
/// comparing strings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Kind {
    FinalPosition,
    FinalHeading,
    Settling,
    TurnAfterStop,
    RmsV,
    RmsOmega,
    RmsWheel,
    PeakCurrent,
    RmsCurrent,
    AtBounds,
    Energy,
    Final,
    Min,
    Max,
    MaxAbs,
    Mean,
    Rms,
}

fn kind_of(name: &str) -> Option<Kind> {
    Some(match name.split_once(':').map_or(name, |(k, _)| k) {
        "final_position_error" => Kind::FinalPosition,
        "final_heading_error" => Kind::FinalHeading,
        "settling_time" => Kind::Settling,
        "turn_after_stop" => Kind::TurnAfterStop,
        "rms_v_error" => Kind::RmsV,
        "rms_omega_error" => Kind::RmsOmega,
        "rms_wheel_error" => Kind::RmsWheel,
        "peak_current" => Kind::PeakCurrent,
        "rms_current" => Kind::RmsCurrent,
        "time_at_voltage_bounds" => Kind::AtBounds,
        "energy" => Kind::Energy,
        "final" => Kind::Final,
        "min" => Kind::Min,
        "max" => Kind::Max,
        "max_abs" => Kind::MaxAbs,
        "mean" => Kind::Mean,
        "rms" => Kind::Rms,
        _ => return None,
    })
}

/// The metrics of a sweep and the variables they need recorded.
#[derive(Clone, Debug)]
pub struct MetricSet {
    pub names: Vec<String>,
    /// The variables to record, each once.
    pub record: Vec<String>,
    settle_threshold: f64,
    /// Per metric: what it computes and the row columns of what it reads (its loop
    /// signals in `loop_signals` order, or its one variable).
    kinds: Vec<Kind>,
    cols: Vec<Vec<usize>>,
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
        // The row has time first, then `record`.
        let col = |v: &str| 1 + record.iter().position(|r| r == v).expect("recorded above");
        let mut kinds = Vec::with_capacity(names.len());
        let mut cols = Vec::with_capacity(names.len());
        for n in &names {
            kinds.push(kind_of(n).expect("checked above"));
            cols.push(match n.split_once(':') {
                Some((_, var)) => vec![col(var)],
                None => loop_signals(n).iter().map(|v| col(v)).collect(),
            });
        }
        Ok(MetricSet {
            names,
            record,
            settle_threshold,
            kinds,
            cols,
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
        // The interval since the previous row counts for the values of that row's
        // successor: a sample-and-hold view of each recorded signal.
        let dt = if self.n == 0 {
            0.0
        } else {
            row[0] - self.t_prev
        };
        let a = &mut self.acc;
        for ((kind, cols), stat) in s.kinds.iter().zip(&s.cols).zip(&mut self.generic) {
            // The j-th signal of the metric (see `loop_signals`).
            let get = |j: usize| row[cols[j]];
            match kind {
                Kind::Settling => {
                    if get(0) >= s.settle_threshold {
                        a.settled_from = f64::NAN;
                    } else if a.settled_from.is_nan() {
                        a.settled_from = row[0];
                    }
                }
                Kind::TurnAfterStop if a.phi_at_stop.is_nan() && row[0] >= get(1) => {
                    a.phi_at_stop = get(0);
                }
                Kind::RmsV => a.sq_v += (get(0) - get(1)).powi(2),
                Kind::RmsOmega => a.sq_omega += (get(0) - get(1)).powi(2),
                Kind::RmsWheel => {
                    a.sq_wheel += (get(0) - get(2)).powi(2) + (get(1) - get(3)).powi(2)
                }
                Kind::PeakCurrent => a.peak_i = a.peak_i.max(get(0).abs()).max(get(1).abs()),
                Kind::RmsCurrent => a.sq_i += get(0).powi(2) + get(1).powi(2),
                Kind::AtBounds => {
                    let (lo, hi) = (get(2), get(3));
                    let tol = 1e-9 * (1.0 + lo.abs().max(hi.abs()));
                    let at = |u: f64| u <= lo + tol || u >= hi - tol;
                    if at(get(0)) || at(get(1)) {
                        a.at_bounds += dt;
                    }
                }
                Kind::Energy => {
                    let p = (get(0) * get(2)).max(0.0) + (get(1) * get(3)).max(0.0);
                    a.energy += p * dt;
                }
                Kind::Min | Kind::Max | Kind::MaxAbs | Kind::Mean | Kind::Rms => {
                    let x = get(0);
                    stat.min = stat.min.min(x);
                    stat.max = stat.max.max(x);
                    stat.max_abs = stat.max_abs.max(x.abs());
                    stat.sum += x;
                    stat.sq += x * x;
                }
                _ => {}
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
        let n = self.n as f64;
        let a = &self.acc;
        // Signals 0..6 of the posture metrics: x, y, phi, x_ref, y_ref, phi_ref at the
        // end, nav_offset (a parameter) from the first row.
        let posture = |c: &[usize]| {
            let (x, y, phi) = (last[c[0]], last[c[1]], last[c[2]]);
            let off = first[c[6]];
            posture_error(
                (x + off * libm::cos(phi), y + off * libm::sin(phi), phi),
                (last[c[3]], last[c[4]], last[c[5]]),
            )
        };
        s.kinds
            .iter()
            .zip(&s.cols)
            .zip(&self.generic)
            .map(|((kind, c), stat)| match kind {
                Kind::FinalPosition => posture(c).2,
                Kind::FinalHeading => posture(c).3.abs(),
                Kind::Settling => {
                    let duration = first[c[1]];
                    // NaN (never settled) stays NaN: f64::max would drop it.
                    let t = a.settled_from - duration;
                    if t < 0.0 { 0.0 } else { t }
                }
                Kind::TurnAfterStop => (last[c[0]] - a.phi_at_stop).abs(),
                Kind::RmsV => (a.sq_v / n).sqrt(),
                Kind::RmsOmega => (a.sq_omega / n).sqrt(),
                Kind::RmsWheel => (a.sq_wheel / (2.0 * n)).sqrt(),
                Kind::PeakCurrent => a.peak_i,
                Kind::RmsCurrent => (a.sq_i / (2.0 * n)).sqrt(),
                Kind::AtBounds => a.at_bounds,
                Kind::Energy => a.energy,
                Kind::Final => last[c[0]],
                Kind::Min => stat.min,
                Kind::Max => stat.max,
                Kind::MaxAbs => stat.max_abs,
                Kind::Mean => stat.sum / n,
                Kind::Rms => (stat.sq / n).sqrt(),
            })
            .collect()
    }
}
