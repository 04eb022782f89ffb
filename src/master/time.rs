//! The time of a run: the default step from the components' periods, and the start and
//! stop checked against the step and the bound on communication points.

use anyhow::{Result, anyhow, bail};

use super::{Component, MAX_POINTS, Options, Simulation};
use crate::output::number as num;
use crate::ssp::SystemDesc;

fn gcd(a: u64, b: u64) -> u64 {
    if b == 0 { a } else { gcd(b, a % b) }
}

/// The largest step (to the nanosecond) that divides every period.
pub fn common_step(periods: &[f64]) -> Option<f64> {
    let ns: Vec<u64> = periods
        .iter()
        .filter(|p| p.is_finite() && **p > 0.0)
        .map(|p| (p * 1e9).round().max(1.0) as u64)
        .collect();
    ns.into_iter().reduce(gcd).map(|g| g as f64 * 1e-9)
}

impl Simulation {
    /// The start and stop time, once the step, the stop and the number of communication
    /// points are known to be sound; the errors name the option or the file and line.
    pub(super) fn check_times(
        desc: &SystemDesc,
        options: &Options,
        step: f64,
        step_is: &str,
    ) -> Result<(f64, f64)> {
        let file = desc.file.display();
        if !(step.is_finite() && step > 0.0) {
            bail!(
                "{}: the communication step must be a positive, finite number of seconds",
                step_is
            );
        }
        let start_time = desc.start_time;
        let stop_time = options.stop_time.or(desc.stop_time).ok_or_else(|| {
            anyhow!("{file}: no stop time: give --stop or a DefaultExperiment stopTime")
        })?;
        let stop_is = || match options.stop_time {
            Some(t) => format!("--stop {}", num(t)),
            None => format!(
                "{file}:{}: stopTime {}",
                desc.experiment_line,
                num(stop_time)
            ),
        };
        if !stop_time.is_finite() {
            bail!(
                "{}: the stop time must be a finite number of seconds",
                stop_is()
            );
        }
        if stop_time <= start_time {
            bail!(
                "{}: the stop time is not after the start time {start_time} s",
                stop_is()
            );
        }
        let span = stop_time - start_time;
        let points = (span / step).round();
        if points < 1.0 {
            bail!(
                "{}: the communication step is longer than the run ({span} s from {start_time} s)",
                step_is
            );
        }
        if points > MAX_POINTS as f64 {
            let what = if options.step.is_some() {
                format!("{} over {} s", step_is, num(span))
            } else {
                format!("{} at a communication step of {} s", stop_is(), num(step))
            };
            bail!(
                "{what} is {points:e} communication points; at most {:e} are allowed",
                MAX_POINTS as f64
            );
        }
        Ok((start_time, stop_time))
    }

    /// The number of full steps from the start, and the shorter last step that meets the
    /// stop time when it is not on the step grid (within a millionth of a step). A shorter
    /// step is taken only when every FMU declares canHandleVariableCommunicationStepSize;
    /// otherwise the run is refused, with the grid's nearest stop times.
    pub(super) fn last_step(
        components: &[Component],
        start: f64,
        stop: f64,
        step: f64,
        step_is: &str,
    ) -> Result<(u64, Option<f64>)> {
        let q = (stop - start) / step;
        if (q - q.round()).abs() <= 1e-6 {
            return Ok((q.round() as u64, None));
        }
        let full = q.floor();
        let rigid: Vec<&str> = components
            .iter()
            .filter(|u| !u.fmu.description.can_handle_variable_step)
            .map(|u| u.name.as_str())
            .collect();
        if !rigid.is_empty() {
            bail!(
                "the stop time {} s is not a whole number of steps from the start {} s ({step_is}), \
                 and a shorter last step is not possible: component(s) {} do not declare \
                 canHandleVariableCommunicationStepSize; stop at {} s or {} s, or give a step \
                 that divides the run",
                num(stop),
                num(start),
                rigid.join(", "),
                num(start + full * step),
                num(start + (full + 1.0) * step)
            );
        }
        Ok((full as u64, Some(stop - (start + full * step))))
    }
}
