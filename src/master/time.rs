//! The time of a run: the default step from the components' periods, and the start and
//! stop checked against the step and the bound on communication points.

use anyhow::{Result, anyhow, bail};

use super::{MAX_POINTS, Options};
use crate::output::number as num;
use crate::ssp::{System, SystemDesc};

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

/// The times of a run.
pub(super) struct Times {
    pub(super) step: f64,
    /// The steps of size `step` from the start, then `last_step` when the stop time is not
    /// on the step grid (every FMU can handle a variable step then).
    pub(super) full_steps: u64,
    pub(super) last_step: Option<f64>,
    pub(super) start_time: f64,
    pub(super) stop_time: f64,
}

impl Times {
    /// The step (`--step`, the system's annotation, else the components' common step), the
    /// start and stop checked, and the steps of the run.
    pub(super) fn of(system: &System, options: &Options) -> Result<Times> {
        let desc = &system.desc;
        let periods: Vec<f64> = (0..system.components.len())
            .map(|u| {
                // The FMU's own hint of its period; the master reads no parameter for it.
                let experiment = &system.description(u).default_experiment;
                experiment.step_size.unwrap_or(f64::NAN)
            })
            .collect();
        // The step and where it came from, for the errors.
        let (step, step_is) = if let Some(h) = options.step {
            (h, format!("--step {}", num(h)))
        } else if let Some(h) = desc.step_size {
            let at = format!("{}:{}", desc.file.display(), desc.step_line);
            (h, format!("{at}: {} {}", desc.step_from, num(h)))
        } else if let Some(h) = common_step(&periods) {
            (
                h,
                format!(
                    "the components' common step {} s (from their DefaultExperiment stepSize)",
                    num(h)
                ),
            )
        } else if let Some(h) = Self::exchange_only_step(system, options) {
            (
                h,
                format!(
                    "the step {} s of a model-exchange system: 1/500 of the run (FMPy's output \
                     interval)",
                    num(h)
                ),
            )
        } else {
            bail!(
                "no communication step: give --step, a step annotation in the system file, or \
                 FMUs with a DefaultExperiment stepSize"
            );
        };
        let (start_time, stop_time) = Self::check_times(desc, options, step, &step_is)?;
        let (full_steps, last_step) =
            Self::last_step(system, start_time, stop_time, step, &step_is)?;
        Ok(Times {
            step,
            full_steps,
            last_step,
            start_time,
            stop_time,
        })
    }

    /// A system of model-exchange components only has no step of its own: its points are
    /// where the results are recorded, 500 over the run as FMPy records them.
    fn exchange_only_step(system: &System, options: &Options) -> Option<f64> {
        let all = system.model_exchange_components().count() == system.components.len();
        let stop = options.stop_time.or(system.desc.stop_time)?;
        let span = stop - system.desc.start_time;
        (all && span > 0.0 && span.is_finite()).then_some(span / 500.0)
    }

    /// The start and stop times given to fmi2SetupExperiment: the stop time itself after a
    /// shorter last step, else the end of the last full step.
    pub(super) fn experiment(&self) -> (f64, f64) {
        let stop = match self.last_step {
            Some(_) => self.stop_time,
            None => self.start_time + self.full_steps as f64 * self.step,
        };
        (self.start_time, stop)
    }

    /// The communication points after the start.
    pub(super) fn steps(&self) -> u64 {
        self.full_steps + u64::from(self.last_step.is_some())
    }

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
        system: &System,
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
        let rigid: Vec<&str> = system
            .components
            .iter()
            .enumerate()
            .filter(|(u, _)| !system.description(*u).can_handle_variable_step)
            .map(|(_, c)| c.name.as_str())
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
