//! The metrics' computation: each [`Rule`] with its signals resolved to row columns and its
//! running state ([`MetricSink`]), fed row by row during a run or over a recording.

use anyhow::{Result, bail};

use super::*;
use crate::models::navigator::{self, navigated_point, posture_error};
use crate::output::{Recording, RowSink};

/// A rule with its row columns and its running state for one run.
#[derive(Clone, Debug)]
pub(super) enum Acc {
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
