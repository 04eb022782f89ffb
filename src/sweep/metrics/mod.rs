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

mod accumulate;
#[cfg(test)]
mod tests;

use accumulate::Acc;
pub use accumulate::{MetricSet, MetricSink, measure, measure_figures};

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
