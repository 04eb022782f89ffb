//! The per-run figures of a sweep, computed as the rows arrive (nothing of the trajectory
//! is kept unless asked).
//!
//! Each loop metric is declared once, in [`LOOP_METRICS`]: its name, unit, meaning and
//! [`Rule`], the computation over the signals it names. The names are resolved to row
//! columns once per sweep, so a row costs a few loads and adds per metric. The same rules
//! measure the experiment's recorded runs ([`measure`]). The loop metrics read the signals
//! of this project's loop systems (components `robot`, `reference`, `navigator`); the
//! generic ones (`final:`, `min:`, `max:`, `max_abs:`, `mean:`, `rms:` followed by
//! `component.variable`) work on any system.

use anyhow::{Result, bail};

use crate::models::navigator::{self, navigated_point, posture_error};
use crate::output::{Recording, RowSink};

/// A loop metric: its column name, unit, meaning and computation.
#[derive(Clone, Copy, Debug)]
pub struct LoopMetric {
    pub name: &'static str,
    pub unit: &'static str,
    pub meaning: &'static str,
    pub rule: Rule<'static>,
}

/// The robot's posture and the reference's, as the loop systems name them.
pub const LOOP_POSTURE: Posture<&str> = Posture {
    x: "robot.x",
    y: "robot.y",
    phi: "robot.phi",
    x_ref: "reference.x_ref",
    y_ref: "reference.y_ref",
    phi_ref: "reference.phi_ref",
    offset: "navigator.nav_offset",
};

// Each loop metric, declared once; the experiment reads some of them by these names.

pub const FINAL_POSITION_ERROR: LoopMetric = LoopMetric {
    name: "final_position_error",
    unit: "m",
    meaning: "distance of the navigated point from the reference posture at the stop time",
    rule: Rule::FinalPosture(LOOP_POSTURE, PostureFigure::Distance),
};

pub const FINAL_HEADING_ERROR: LoopMetric = LoopMetric {
    name: "final_heading_error",
    unit: "rad",
    meaning: "|heading - reference heading| at the stop time, wrapped to [0, pi]",
    rule: Rule::FinalPosture(LOOP_POSTURE, PostureFigure::HeadingMagnitude),
};

pub const SETTLING_TIME: LoopMetric = LoopMetric {
    name: "settling_time",
    unit: "s",
    meaning: "time after the reference stops until rho stays below settle_threshold (NaN: never)",
    rule: Rule::Settling {
        rho: "navigator.rho",
        stop: "reference.duration",
    },
};

pub const TURN_AFTER_STOP: LoopMetric = LoopMetric {
    name: "turn_after_stop",
    unit: "rad",
    meaning: "|heading change| from the reference's stop to the stop time: above 2 pi, the robot circles",
    rule: Rule::TurnAfterStop {
        phi: "robot.phi",
        stop: "reference.duration",
    },
};

pub const RMS_V_ERROR: LoopMetric = LoopMetric {
    name: "rms_v_error",
    unit: "m/s",
    meaning: "RMS of v - v_ref",
    rule: Rule::RmsError(&[("robot.v", "navigator.v_ref")]),
};

pub const RMS_OMEGA_ERROR: LoopMetric = LoopMetric {
    name: "rms_omega_error",
    unit: "rad/s",
    meaning: "RMS of omega - omega_ref",
    rule: Rule::RmsError(&[("robot.omega", "navigator.omega_ref")]),
};

pub const RMS_WHEEL_ERROR: LoopMetric = LoopMetric {
    name: "rms_wheel_error",
    unit: "rad/s",
    meaning: "RMS over both wheels of omega_wheel - omega_wheel_ref",
    rule: Rule::RmsError(&[
        ("robot.omega_R", "navigator.omega_Rref"),
        ("robot.omega_L", "navigator.omega_Lref"),
    ]),
};

pub const PEAK_CURRENT: LoopMetric = LoopMetric {
    name: "peak_current",
    unit: "A",
    meaning: "largest |i_R|, |i_L|",
    rule: Rule::PeakAbs(&["robot.i_R", "robot.i_L"]),
};

pub const RMS_CURRENT: LoopMetric = LoopMetric {
    name: "rms_current",
    unit: "A",
    meaning: "RMS over both armature currents",
    rule: Rule::Rms(&["robot.i_R", "robot.i_L"]),
};

pub const TIME_AT_VOLTAGE_BOUNDS: LoopMetric = LoopMetric {
    name: "time_at_voltage_bounds",
    unit: "s",
    meaning: "time either driver's applied voltage is at U_min or U_max, each value held until the next row",
    rule: Rule::AtBounds {
        u: &["robot.u_R_applied", "robot.u_L_applied"],
        lo: "robot.U_min",
        hi: "robot.U_max",
        side: Side::Either,
    },
};

pub const ENERGY: LoopMetric = LoopMetric {
    name: "energy",
    unit: "J",
    meaning: "electrical energy drawn by both motors: the integral of max(0, u i)",
    rule: Rule::Energy(&[
        ("robot.u_R_applied", "robot.i_R"),
        ("robot.u_L_applied", "robot.i_L"),
    ]),
};

/// The metrics of the loop systems, in their default column order.
pub const LOOP_METRICS: [LoopMetric; 11] = [
    FINAL_POSITION_ERROR,
    FINAL_HEADING_ERROR,
    SETTLING_TIME,
    TURN_AFTER_STOP,
    RMS_V_ERROR,
    RMS_OMEGA_ERROR,
    RMS_WHEEL_ERROR,
    PEAK_CURRENT,
    RMS_CURRENT,
    TIME_AT_VOLTAGE_BOUNDS,
    ENERGY,
];

/// The metrics any system takes, each followed by a colon and `component.variable`.
const GENERIC: [&str; 6] = ["final", "min", "max", "max_abs", "mean", "rms"];

/// The metrics paragraph of `diffdrive sweep --help`, from [`LOOP_METRICS`].
pub fn help_text() -> String {
    let mut s = String::from("The loop metrics (the default: all of them):\n\n");
    for m in &LOOP_METRICS {
        s.push_str(&format!("  {} [{}]: {}\n", m.name, m.unit, m.meaning));
    }
    s.push_str(&format!(
        "\nOn any system: {} of a component.variable.",
        GENERIC.map(|g| format!("{g}:")).join(", ")
    ));
    s
}

/// The signals of a posture figure: the robot's posture, the reference's, and the
/// navigated point's offset along the heading (a parameter).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Posture<S> {
    pub x: S,
    pub y: S,
    pub phi: S,
    pub x_ref: S,
    pub y_ref: S,
    pub phi_ref: S,
    pub offset: S,
}

impl<S: Copy> Posture<S> {
    fn map<T>(&self, f: impl Fn(S) -> T) -> Posture<T> {
        Posture {
            x: f(self.x),
            y: f(self.y),
            phi: f(self.phi),
            x_ref: f(self.x_ref),
            y_ref: f(self.y_ref),
            phi_ref: f(self.phi_ref),
            offset: f(self.offset),
        }
    }

    fn signals(&self) -> [S; 7] {
        [
            self.x,
            self.y,
            self.phi,
            self.x_ref,
            self.y_ref,
            self.phi_ref,
            self.offset,
        ]
    }
}

/// Which figure of the final posture error.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PostureFigure {
    /// |navigated point - reference position|.
    Distance,
    /// heading - reference heading, wrapped to (-pi, pi].
    Heading,
    /// Its magnitude.
    HeadingMagnitude,
}

/// Which voltage bound counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Lower,
    Upper,
    Either,
}

/// How a figure is computed from the signals it names (`component.variable`). "Every
/// row" weighs the rows alike; a parameter is read at the first row.
#[derive(Clone, Copy, Debug)]
pub enum Rule<'a> {
    /// At the last row, the navigated point against the reference posture.
    FinalPosture(Posture<&'a str>, PostureFigure),
    /// From `stop` (a parameter) on, the time until `rho` stays below the settle
    /// threshold: 0 when already below; NaN when above at the last row.
    Settling {
        rho: &'a str,
        stop: &'a str,
    },
    /// |`phi` at the last row - `phi` at the first row at or after `stop`|.
    TurnAfterStop {
        phi: &'a str,
        stop: &'a str,
    },
    /// The RMS over every row and pair of `value - reference`.
    RmsError(&'a [(&'a str, &'a str)]),
    /// The largest magnitude over every row and signal.
    PeakAbs(&'a [&'a str]),
    /// The RMS over every row and signal.
    Rms(&'a [&'a str]),
    /// The time any of `u` is at the bound(s) [`lo`, `hi`] (within 1e-9 (1 + the larger
    /// |bound|), or beyond). A row's values hold until the next row, as the master holds
    /// a communication point's values over the step that follows it: row k counts for
    /// t(k+1) - t(k), and the last row for nothing.
    AtBounds {
        u: &'a [&'a str],
        lo: &'a str,
        hi: &'a str,
        side: Side,
    },
    /// The integral of the sum of max(0, u i) over the (voltage, current) pairs, each
    /// row's power counting for the interval since the previous row.
    Energy(&'a [(&'a str, &'a str)]),
    /// The value at the last row.
    Final(&'a str),
    Min(&'a str),
    Max(&'a str),
    /// The mean over every row.
    Mean(&'a str),
}

impl<'a> Rule<'a> {
    /// The signals the rule reads, each once in the order first named.
    pub fn signals(&self) -> Vec<&'a str> {
        let mut s: Vec<&'a str> = Vec::new();
        match *self {
            Rule::FinalPosture(p, _) => s.extend(p.signals()),
            Rule::Settling { rho, stop } => s.extend([rho, stop]),
            Rule::TurnAfterStop { phi, stop } => s.extend([phi, stop]),
            Rule::RmsError(pairs) | Rule::Energy(pairs) => {
                s.extend(pairs.iter().map(|p| p.0));
                s.extend(pairs.iter().map(|p| p.1));
            }
            Rule::PeakAbs(sig) | Rule::Rms(sig) => s.extend(sig),
            Rule::AtBounds { u, lo, hi, .. } => {
                s.extend(u);
                s.extend([lo, hi]);
            }
            Rule::Final(v) | Rule::Min(v) | Rule::Max(v) | Rule::Mean(v) => s.push(v),
        }
        let mut once = Vec::with_capacity(s.len());
        for v in s {
            if !once.contains(&v) {
                once.push(v);
            }
        }
        once
    }

    /// The accumulator of one run, the names resolved to row columns by `col`.
    fn resolve(&self, col: &dyn Fn(&str) -> usize, settle_threshold: f64) -> Acc {
        let cols = |sig: &[&str]| sig.iter().map(|v| col(v)).collect();
        let pairs = |p: &[(&str, &str)]| p.iter().map(|(a, b)| (col(a), col(b))).collect();
        match *self {
            Rule::FinalPosture(p, figure) => Acc::FinalPosture(p.map(col), figure),
            Rule::Settling { rho, stop } => Acc::Settling {
                rho: col(rho),
                stop: col(stop),
                threshold: settle_threshold,
                since: f64::NAN,
            },
            Rule::TurnAfterStop { phi, stop } => Acc::TurnAfterStop {
                phi: col(phi),
                stop: col(stop),
                at_stop: f64::NAN,
            },
            Rule::RmsError(p) => Acc::RmsError {
                pairs: pairs(p),
                sq: 0.0,
            },
            Rule::PeakAbs(sig) => Acc::PeakAbs {
                of: cols(sig),
                peak: 0.0,
                at: f64::NAN,
            },
            Rule::Rms(sig) => Acc::Rms {
                of: cols(sig),
                sq: 0.0,
            },
            Rule::AtBounds { u, lo, hi, side } => Acc::AtBounds {
                u: cols(u),
                lo: col(lo),
                hi: col(hi),
                side,
                held: false,
                time: 0.0,
            },
            Rule::Energy(p) => Acc::Energy {
                pairs: pairs(p),
                energy: 0.0,
            },
            Rule::Final(v) => Acc::Final(col(v)),
            Rule::Min(v) => Acc::Min {
                of: col(v),
                min: f64::INFINITY,
            },
            Rule::Max(v) => Acc::Max {
                of: col(v),
                max: f64::NEG_INFINITY,
            },
            Rule::Mean(v) => Acc::Mean {
                of: col(v),
                sum: 0.0,
            },
        }
    }
}

/// A rule with its row columns and its running state for one run.
#[derive(Clone, Debug)]
enum Acc {
    FinalPosture(Posture<usize>, PostureFigure),
    Settling {
        rho: usize,
        stop: usize,
        threshold: f64,
        /// The first time of the rows since which rho is below the threshold (NaN: above
        /// at the last row).
        since: f64,
    },
    TurnAfterStop {
        phi: usize,
        stop: usize,
        /// The heading at the first row at or after the stop (NaN: not yet).
        at_stop: f64,
    },
    RmsError {
        pairs: Vec<(usize, usize)>,
        sq: f64,
    },
    PeakAbs {
        of: Vec<usize>,
        peak: f64,
        /// The time of the peak's first row.
        at: f64,
    },
    Rms {
        of: Vec<usize>,
        sq: f64,
    },
    AtBounds {
        u: Vec<usize>,
        lo: usize,
        hi: usize,
        side: Side,
        /// Whether the previous row was at the bound.
        held: bool,
        time: f64,
    },
    Energy {
        pairs: Vec<(usize, usize)>,
        energy: f64,
    },
    Final(usize),
    Min {
        of: usize,
        min: f64,
    },
    Max {
        of: usize,
        max: f64,
    },
    Mean {
        of: usize,
        sum: f64,
    },
}

impl Acc {
    /// One row; `dt` is the time since the previous row (0 at the first).
    #[inline]
    fn row(&mut self, row: &[f64], dt: f64) {
        let t = row[0];
        match self {
            Acc::Settling {
                rho,
                threshold,
                since,
                ..
            } => {
                if row[*rho] >= *threshold {
                    *since = f64::NAN;
                } else if since.is_nan() {
                    *since = t;
                }
            }
            Acc::TurnAfterStop { phi, stop, at_stop } => {
                if at_stop.is_nan() && t >= row[*stop] {
                    *at_stop = row[*phi];
                }
            }
            Acc::RmsError { pairs, sq } => {
                *sq += pairs
                    .iter()
                    .map(|&(a, b)| (row[a] - row[b]).powi(2))
                    .sum::<f64>();
            }
            Acc::PeakAbs { of, peak, at } => {
                for &c in of.iter() {
                    if row[c].abs() > *peak {
                        *peak = row[c].abs();
                        *at = t;
                    }
                }
            }
            Acc::Rms { of, sq } => *sq += of.iter().map(|&c| row[c].powi(2)).sum::<f64>(),
            Acc::AtBounds {
                u,
                lo,
                hi,
                side,
                held,
                time,
            } => {
                if *held {
                    *time += dt;
                }
                let (lo, hi) = (row[*lo], row[*hi]);
                let tol = 1e-9 * (1.0 + lo.abs().max(hi.abs()));
                let at = |c: &usize| {
                    let v = row[*c];
                    match side {
                        Side::Lower => v <= lo + tol,
                        Side::Upper => v >= hi - tol,
                        Side::Either => v <= lo + tol || v >= hi - tol,
                    }
                };
                *held = u.iter().any(at);
            }
            Acc::Energy { pairs, energy } => {
                let p: f64 = pairs.iter().map(|&(u, i)| (row[u] * row[i]).max(0.0)).sum();
                *energy += p * dt;
            }
            Acc::Min { of, min } => *min = min.min(row[*of]),
            Acc::Max { of, max } => *max = max.max(row[*of]),
            Acc::Mean { of, sum } => *sum += row[*of],
            Acc::FinalPosture(..) | Acc::Final(_) => {}
        }
    }

    /// The figure after `n` rows (`n` > 0), the first and the last of them given.
    fn finish(&self, n: u64, first: &[f64], last: &[f64]) -> f64 {
        let n = n as f64;
        match self {
            Acc::FinalPosture(p, figure) => {
                let (x, y) = navigated_point(
                    &navigator::Posture {
                        x: last[p.x],
                        y: last[p.y],
                        phi: last[p.phi],
                    },
                    first[p.offset],
                );
                let (_, _, distance, heading) = posture_error(
                    (x, y, last[p.phi]),
                    (last[p.x_ref], last[p.y_ref], last[p.phi_ref]),
                );
                match figure {
                    PostureFigure::Distance => distance,
                    PostureFigure::Heading => heading,
                    PostureFigure::HeadingMagnitude => heading.abs(),
                }
            }
            Acc::Settling { stop, since, .. } => {
                // NaN (never settled) stays NaN: f64::max would drop it.
                let t = since - first[*stop];
                if t < 0.0 { 0.0 } else { t }
            }
            Acc::TurnAfterStop { phi, at_stop, .. } => (last[*phi] - at_stop).abs(),
            Acc::RmsError { pairs, sq } => (sq / (pairs.len() as f64 * n)).sqrt(),
            Acc::PeakAbs { peak, .. } => *peak,
            Acc::Rms { of, sq } => (sq / (of.len() as f64 * n)).sqrt(),
            Acc::AtBounds { time, .. } => *time,
            Acc::Energy { energy, .. } => *energy,
            Acc::Final(c) => last[*c],
            Acc::Min { min, .. } => *min,
            Acc::Max { max, .. } => *max,
            Acc::Mean { sum, .. } => sum / n,
        }
    }
}

/// The rule a metric name stands for: a loop metric, or `kind:component.variable` with
/// `var` its variable (borrowed so that one-signal rules can name it as a slice).
fn rule_of<'a>(name: &'a str, var: &'a &'a str) -> Result<Rule<'a>> {
    if let Some(m) = LOOP_METRICS.iter().find(|m| m.name == name) {
        return Ok(m.rule);
    }
    let Some((kind, _)) = name.split_once(':') else {
        bail!(
            "unknown metric '{name}': the loop metrics are {}; any variable takes {}",
            LOOP_METRICS.map(|m| m.name).join(", "),
            GENERIC
                .map(|g| format!("{g}:component.variable"))
                .join(", ")
        );
    };
    let rule = match kind {
        "final" => Some(Rule::Final(var)),
        "min" => Some(Rule::Min(var)),
        "max" => Some(Rule::Max(var)),
        "max_abs" => Some(Rule::PeakAbs(std::slice::from_ref(var))),
        "mean" => Some(Rule::Mean(var)),
        "rms" => Some(Rule::Rms(std::slice::from_ref(var))),
        _ => None,
    };
    match rule {
        Some(r) if var.contains('.') => Ok(r),
        _ => bail!(
            "metric '{name}': write one of {}, a colon and component.variable",
            GENERIC.join(", ")
        ),
    }
}

/// The metrics of a sweep and the variables they need recorded.
#[derive(Clone, Debug)]
pub struct MetricSet {
    pub names: Vec<String>,
    /// The variables to record, each once.
    pub record: Vec<String>,
    /// Per metric, its rule resolved to the row's columns (time first, then `record`),
    /// in its state before the first row.
    start: Vec<Acc>,
}

impl MetricSet {
    /// Checks the names (default: every loop metric).
    pub fn new(names: Option<&[String]>, settle_threshold: f64) -> Result<MetricSet> {
        let names: Vec<String> = match names {
            Some(n) => n.to_vec(),
            None => LOOP_METRICS.iter().map(|m| m.name.to_string()).collect(),
        };
        if names.is_empty() {
            bail!("metrics is empty: name at least one");
        }
        for n in &names {
            if names.iter().filter(|m| *m == n).count() > 1 {
                bail!("metric '{n}' is named twice");
            }
        }
        let vars: Vec<&str> = names
            .iter()
            .map(|n| n.split_once(':').map_or("", |(_, v)| v))
            .collect();
        let rules: Vec<Rule> = names
            .iter()
            .zip(&vars)
            .map(|(n, v)| rule_of(n, v))
            .collect::<Result<_>>()?;
        let mut record: Vec<String> = Vec::new();
        for v in rules.iter().flat_map(Rule::signals) {
            if !record.iter().any(|r| r == v) {
                record.push(v.to_string());
            }
        }
        let col = |v: &str| 1 + record.iter().position(|r| r == v).expect("recorded above");
        let start = rules
            .iter()
            .map(|r| r.resolve(&col, settle_threshold))
            .collect();
        Ok(MetricSet {
            names,
            record,
            start,
        })
    }

    /// A sink for one run whose rows are `time` then `record` (the master's header).
    pub fn sink(&self) -> MetricSink {
        MetricSink::new(self.start.clone())
    }
}

/// Accumulates the metrics of one run over its rows.
pub struct MetricSink {
    accs: Vec<Acc>,
    n: u64,
    t_prev: f64,
    first: Vec<f64>,
    last: Vec<f64>,
}

impl MetricSink {
    fn new(accs: Vec<Acc>) -> MetricSink {
        MetricSink {
            accs,
            n: 0,
            t_prev: f64::NAN,
            first: Vec::new(),
            last: Vec::new(),
        }
    }

    /// The metrics, in the set's order (NaN where the run recorded no row).
    pub fn finish(&self) -> Vec<f64> {
        if self.n == 0 {
            return vec![f64::NAN; self.accs.len()];
        }
        self.accs
            .iter()
            .map(|a| a.finish(self.n, &self.first, &self.last))
            .collect()
    }

    /// The time of the first row at which [`Rule::PeakAbs`] metric `k` took its value
    /// (NaN for other rules and when every value is 0).
    pub fn peak_time(&self, k: usize) -> f64 {
        match &self.accs[k] {
            Acc::PeakAbs { at, .. } => *at,
            _ => f64::NAN,
        }
    }
}

impl RowSink for MetricSink {
    fn row(&mut self, row: &[f64]) -> Result<()> {
        let dt = if self.n == 0 {
            self.first = row.to_vec();
            0.0
        } else {
            row[0] - self.t_prev
        };
        for a in &mut self.accs {
            a.row(row, dt);
        }
        self.t_prev = row[0];
        self.n += 1;
        self.last.clear();
        self.last.extend_from_slice(row);
        Ok(())
    }
}

/// `rules` over a recorded run whose header names the signals: the sweep's computation on
/// rows already kept, `settle_threshold` that of [`Rule::Settling`]. Returns the sink after
/// the last row (its figures in `rules` order).
pub fn measure(rec: &Recording, rules: &[Rule], settle_threshold: f64) -> Result<MetricSink> {
    for v in rules.iter().flat_map(Rule::signals) {
        if !rec.header.iter().any(|h| h == v) {
            bail!("no recorded variable '{v}'");
        }
    }
    let col = |v: &str| {
        rec.header
            .iter()
            .position(|h| h == v)
            .expect("checked above")
    };
    let mut sink = MetricSink::new(
        rules
            .iter()
            .map(|r| r.resolve(&col, settle_threshold))
            .collect(),
    );
    for row in &rec.rows {
        sink.row(row)?;
    }
    Ok(sink)
}

/// [`measure`]'s figures, in `rules` order.
pub fn measure_figures(rec: &Recording, rules: &[Rule], settle_threshold: f64) -> Result<Vec<f64>> {
    Ok(measure(rec, rules, settle_threshold)?.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A recording of `time` and the named signals, sampled on `t`.
    fn recording(names: &[&str], t: &[f64], f: impl Fn(f64) -> Vec<f64>) -> Recording {
        let mut header = vec!["time".to_string()];
        header.extend(names.iter().map(|n| n.to_string()));
        let rows = t
            .iter()
            .map(|&t| {
                let mut r = vec![t];
                r.extend(f(t));
                r
            })
            .collect();
        Recording { header, rows }
    }

    fn grid(t_end: f64, dt: f64) -> Vec<f64> {
        let n = (t_end / dt).round() as usize;
        (0..=n).map(|k| k as f64 * dt).collect()
    }

    #[test]
    fn time_at_bounds_holds_each_row_until_the_next() {
        let at = |side| Rule::AtBounds {
            u: &["c.u"],
            lo: "c.lo",
            hi: "c.hi",
            side,
        };
        // A clamped sine over two periods: half of each at 0; at 1.5 while sin >= 0.75.
        let t = grid(2.0, 1e-5);
        let rec = recording(&["c.u", "c.lo", "c.hi"], &t, |t| {
            let u = (2.0 * (2.0 * std::f64::consts::PI * t).sin()).clamp(0.0, 1.5);
            vec![u, 0.0, 1.5]
        });
        let f = measure_figures(
            &rec,
            &[at(Side::Lower), at(Side::Upper), at(Side::Either)],
            0.0,
        )
        .unwrap();
        let hi = 2.0 * (0.5 - 0.75f64.asin() / std::f64::consts::PI);
        assert!((f[0] - 1.0).abs() < 1e-4, "{f:?}");
        assert!((f[1] - hi).abs() < 1e-4, "{f:?} vs {hi}");
        assert_eq!(f[2], f[0] + f[1], "{f:?}");
        // At the bound at the first row only: its interval counts; at the last row only:
        // nothing follows it.
        let t = [0.0, 0.5, 1.5];
        let first = recording(&["c.u", "c.lo", "c.hi"], &t, |t| {
            vec![if t == 0.0 { 1.0 } else { 0.5 }, 0.0, 1.0]
        });
        assert_eq!(
            measure_figures(&first, &[at(Side::Either)], 0.0).unwrap(),
            [0.5]
        );
        let last = recording(&["c.u", "c.lo", "c.hi"], &t, |t| {
            vec![if t == 1.5 { 1.0 } else { 0.5 }, 0.0, 1.0]
        });
        assert_eq!(
            measure_figures(&last, &[at(Side::Either)], 0.0).unwrap(),
            [0.0]
        );
    }

    #[test]
    fn rms_peak_settling_and_posture_over_named_signals() {
        let t = grid(1.0, 0.25);
        // Columns deliberately out of the rules' order: they are found by name.
        let names = ["a.ref", "a.i", "a.v", "a.rho", "a.stop"];
        let values = [[0.0, -3.0, 2.0, 3.0, 1.0], [0.5, 0.5, 0.0, 0.0, 0.0]];
        let rec = recording(&names, &t, |t| {
            let k = (t / 0.25).round() as usize;
            vec![0.0, values[0][k], 1.0, values[1][k], 0.25]
        });
        let rules = [
            Rule::RmsError(&[("a.v", "a.ref")]),
            Rule::PeakAbs(&["a.i"]),
            Rule::Rms(&["a.i", "a.v"]),
            Rule::Settling {
                rho: "a.rho",
                stop: "a.stop",
            },
        ];
        let sink = measure(&rec, &rules, 0.1).unwrap();
        let f = sink.finish();
        assert_eq!(f[0], 1.0);
        assert_eq!(f[1], 3.0);
        assert_eq!(sink.peak_time(1), 0.25, "the first row of the peak");
        assert!((f[2] - ((9.0 + 4.0 + 9.0 + 1.0 + 5.0) / 10.0f64).sqrt()).abs() < 1e-15);
        assert_eq!(f[3], 0.25, "below from t = 0.5 s, the stop at 0.25 s");
        assert!(measure(&rec, &[Rule::Final("a.nope")], 0.1).is_err());
        // P at (0.2, 0) heading -0.1 rad; the navigated point 0.3 m ahead along it.
        let p = Posture {
            x: "p.x",
            y: "p.y",
            phi: "p.phi",
            x_ref: "r.x",
            y_ref: "r.y",
            phi_ref: "r.phi",
            offset: "p.a",
        };
        let rec = recording(
            &["p.x", "p.y", "p.phi", "r.x", "r.y", "r.phi", "p.a"],
            &[0.0, 1.0],
            |_| vec![0.2, 0.0, -0.1, 1.0, 0.0, 0.0, 0.3],
        );
        let f = measure_figures(
            &rec,
            &[
                Rule::FinalPosture(p, PostureFigure::Distance),
                Rule::FinalPosture(p, PostureFigure::Heading),
                Rule::FinalPosture(p, PostureFigure::HeadingMagnitude),
            ],
            0.0,
        )
        .unwrap();
        let (xn, yn) = (0.2 + 0.3 * 0.1f64.cos(), -0.3 * 0.1f64.sin());
        assert!((f[0] - (1.0 - xn).hypot(yn)).abs() < 1e-12, "{f:?}");
        assert!((f[1] + 0.1).abs() < 1e-15 && f[2] == -f[1], "{f:?}");
    }

    #[test]
    fn a_set_records_each_signal_once_and_reads_it_by_name() {
        let names: Vec<String> = ["rms_wheel_error", "max_abs:robot.omega_R", "energy"]
            .map(String::from)
            .to_vec();
        let set = MetricSet::new(Some(&names), 0.01).unwrap();
        assert_eq!(
            set.record,
            [
                "robot.omega_R",
                "robot.omega_L",
                "navigator.omega_Rref",
                "navigator.omega_Lref",
                "robot.u_R_applied",
                "robot.u_L_applied",
                "robot.i_R",
                "robot.i_L"
            ]
        );
        let mut sink = set.sink();
        // time, then `record`.
        sink.row(&[0.0, 1.0, 2.0, 0.0, 0.0, 1.0, 1.0, 1.0, -1.0])
            .unwrap();
        sink.row(&[0.5, -3.0, 2.0, 0.0, 0.0, 2.0, 1.0, 1.0, -1.0])
            .unwrap();
        let f = sink.finish();
        assert_eq!(f[0], ((1.0 + 4.0 + 9.0 + 4.0) / 4.0f64).sqrt());
        assert_eq!(f[1], 3.0);
        // The second row's power, 2 W (the left motor's is negative), over 0.5 s.
        assert_eq!(f[2], 1.0);
    }

    #[test]
    fn the_help_names_every_loop_metric_once_with_its_unit() {
        let help = help_text();
        for m in &LOOP_METRICS {
            let line = format!("  {} [{}]: {}\n", m.name, m.unit, m.meaning);
            assert_eq!(help.matches(&line).count(), 1, "{line}");
            assert_eq!(LOOP_METRICS.iter().filter(|o| o.name == m.name).count(), 1);
            assert!(!m.rule.signals().is_empty(), "{}", m.name);
        }
        let default = MetricSet::new(None, 0.01).unwrap();
        assert_eq!(default.names, LOOP_METRICS.map(|m| m.name));
    }
}
