//! A run: Initialization Mode with the first evaluation, then at each communication point
//! the plan, the row to the sink and a DoStep of every FMU, then fmi2Terminate.

use anyhow::{Context, Result, anyhow, bail};

use super::exchange::AtPoint;
use super::reset::bind_component;
use super::{MAX_IN_MEMORY_BYTES, Simulation, Stopped};
use crate::fmi2::types::{Status, fmi2Warning};
use crate::importer::Interface;
use crate::interrupt;
use crate::output::{Recording, RowSink};

impl Simulation {
    /// Runs from the start to the stop time and keeps what was recorded in memory (at
    /// most [`MAX_IN_MEMORY_BYTES`]).
    pub fn run_in_memory(&mut self) -> Result<Recording> {
        let rows = self.recorded_rows();
        let width = self.recorder.names.len() + 1;
        // Each row: its values, the Vec and the allocator's overhead.
        let bytes = rows as f64 * (width as f64 * 8.0 + 40.0);
        if bytes > MAX_IN_MEMORY_BYTES {
            bail!(
                "recording {rows} rows of {width} values in memory needs {:.1} GB; at most {} GB \
                 are allowed: record fewer variables or every n-th point",
                bytes / 1e9,
                MAX_IN_MEMORY_BYTES / 1e9
            );
        }
        let mut rec = Recording {
            header: self.header(),
            rows: Vec::with_capacity(rows as usize),
        };
        self.run(&mut rec)?;
        Ok(rec)
    }

    /// Runs from the start to the stop time, handing each recorded row to `sink` as it is
    /// taken. Returns `Err("interrupted")` soon after Ctrl-C or SIGTERM.
    pub fn run(&mut self, sink: &mut dyn RowSink) -> Result<()> {
        interrupt::check()?;
        let h = self.times.step;
        let (t0, stop) = self.times.experiment();
        let n = self.steps();
        self.stopped = None;
        self.initialize(t0, stop)?;
        // A model-exchange component may ask to end the run in its initial event: the
        // first point is recorded, and the run ends.
        if self.stopped.is_some() {
            self.settle(t0)?;
            self.sample(t0, sink)?;
            return self.terminate(None);
        }
        let has_exchange = self.exchange.is_some();
        let bar = self.progress_bar(n);
        let every = self.options.record_every.max(1) as u64;
        let full = self.times.full_steps;
        let mut stopped_index = None;
        // Countdowns to the next recorded point and the next poll (at k = 0, then every
        // 1000 points), instead of a division at every point.
        let (mut to_record, mut to_poll) = (0, 1);
        for k in 0..=n {
            // The grid t0 + k h, then the stop time itself after a shorter last step.
            let t = if k <= full { t0 + k as f64 * h } else { stop };
            // The loop-free case without the call: it is every point of most systems.
            if self.eval.loops.is_none() {
                self.eval.evaluate(&mut self.components)?;
            } else {
                self.settle(t)?;
            }
            if has_exchange && self.exchange_events(t)? {
                stopped_index = Some(usize::MAX);
                self.sample(t, sink)?;
                break;
            }
            if to_record == 0 || k == n {
                self.sample(t, sink)?;
                to_record = every;
            }
            to_record -= 1;
            if k == n {
                break;
            }
            let h = if k < full { h } else { stop - t };
            stopped_index = self.step_all(t, h)?;
            if has_exchange && stopped_index.is_none() {
                stopped_index = self.advance_exchange(t, h)?;
            }
            if stopped_index.is_some() {
                break;
            }
            self.eval.stepped();
            to_poll -= 1;
            if to_poll == 0 {
                to_poll = 1000;
                if interrupt::interrupted() {
                    bail!("interrupted at t = {t} s");
                }
                self.drain_log();
                if let Some(bar) = &bar {
                    bar.set_position(k);
                }
            }
        }
        if let Some(bar) = bar {
            bar.finish_and_clear();
        }
        self.terminate(stopped_index)
    }

    /// Setup and Initialization Mode, with the first evaluation (iterated where loops are).
    /// The bindings and the reset's settings, set when the components were loaded or
    /// reset, are set again after fmi2SetupExperiment (as FMPy sets start values after it,
    /// and libcosim again in Initialization Mode): some FMUs (20-sim's) return every
    /// parameter to its start value in fmi2SetupExperiment.
    fn initialize(&mut self, t0: f64, stop: f64) -> Result<()> {
        for (i, u) in self.components.iter_mut().enumerate() {
            u.instance
                .setup_experiment(t0, Some(stop))
                .with_context(|| format!("component '{}'", u.name))?;
            bind_component(u, i, &self.system, &self.settings)?;
            u.instance
                .enter_initialization_mode()
                .with_context(|| format!("component '{}'", u.name))?;
        }
        let eval = &mut self.eval;
        super::batch::read_gets(
            &eval.seed_gets,
            &mut self.components,
            &mut eval.batch,
            &mut eval.slots,
            &mut eval.texts,
        )?;
        self.eval.initializing = true;
        let settled = self.settle(t0);
        self.eval.initializing = false;
        settled?;
        for u in &mut self.components {
            u.instance
                .exit_initialization_mode()
                .with_context(|| format!("component '{}'", u.name))?;
        }
        if let Some(ex) = &mut self.exchange {
            self.stopped = ex.start(&mut self.components, &mut self.eval, t0)?;
        }
        Ok(())
    }

    /// The model-exchange events at the communication point `t`, after its evaluation;
    /// the point evaluated again after one. Whether a component asked to end the run.
    fn exchange_events(&mut self, t: f64) -> Result<bool> {
        let Some(ex) = &mut self.exchange else {
            return Ok(false);
        };
        match ex.events_at(&mut self.components, &mut self.eval, t)? {
            AtPoint::Nothing => Ok(false),
            AtPoint::Event => {
                self.settle(t)?;
                Ok(false)
            }
            AtPoint::Stopped(stopped) => {
                self.stopped = Some(stopped);
                Ok(true)
            }
        }
    }

    /// The recorded row at `t` to the sink.
    #[inline]
    fn sample(&mut self, t: f64, sink: &mut dyn RowSink) -> Result<()> {
        let eval = &mut self.eval;
        self.recorder.sample(
            t,
            &mut self.components,
            &mut eval.batch,
            &mut eval.slots,
            &mut eval.texts,
            sink,
        )
    }

    /// A DoStep of every FMU from `t`; the index of the component that asked to end the
    /// run (its Discard or Error with fmi2Terminated), if one did.
    fn step_all(&mut self, t: f64, h: f64) -> Result<Option<usize>> {
        for (i, u) in self.components.iter_mut().enumerate() {
            let Some(slave) = u.instance.as_slave() else {
                continue;
            };
            if let Err(e) = slave.do_step(t, h) {
                let asks_to_end = matches!(e.status, Status::Discard | Status::Error)
                    && slave.terminated().unwrap_or(false);
                if !asks_to_end {
                    return Err(anyhow!(e))
                        .with_context(|| format!("component '{}' at t = {t}", u.name));
                }
                self.stopped = Some(Stopped {
                    component: u.name.clone(),
                    time: t,
                    status: e.status,
                    messages: e.messages,
                    interface: Interface::CoSimulation,
                });
                return Ok(Some(i));
            }
        }
        Ok(None)
    }

    /// The model-exchange components from `t` to `t + h`; `Some` when one of them asked
    /// to end the run.
    fn advance_exchange(&mut self, t: f64, h: f64) -> Result<Option<usize>> {
        let Some(ex) = &mut self.exchange else {
            return Ok(None);
        };
        let stopped = ex.advance(&mut self.components, &mut self.eval, t, t + h)?;
        let asked = stopped.is_some();
        self.stopped = stopped.or(self.stopped.take());
        Ok(asked.then_some(usize::MAX))
    }

    /// fmi2Terminate of every FMU but one that ended the run with fmi2Error (it takes no
    /// more calls but fmi2FreeInstance).
    fn terminate(&mut self, stopped_index: Option<usize>) -> Result<()> {
        self.free_loop_states();
        let failed = self
            .stopped
            .as_ref()
            .is_some_and(|s| s.status == Status::Error);
        for (i, u) in self.components.iter_mut().enumerate() {
            if failed && stopped_index == Some(i) {
                continue;
            }
            u.instance
                .terminate()
                .with_context(|| format!("component '{}'", u.name))?;
        }
        self.drain_log();
        Ok(())
    }

    fn progress_bar(&self, n: u64) -> Option<indicatif::ProgressBar> {
        if !(self.options.progress && n > 10_000) {
            return None;
        }
        let bar = indicatif::ProgressBar::new(n);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} steps, {elapsed} ({eta} left)",
            )
            .unwrap(),
        );
        Some(bar)
    }

    /// Prints what the FMUs logged at warning level or worse, with their names.
    fn drain_log(&mut self) {
        for u in &self.components {
            for m in u.instance.take_messages() {
                if m.status >= fmi2Warning {
                    let status = Status::from_c(m.status).unwrap_or(Status::Fatal);
                    eprintln!("{}: {status:?}: {}", u.name, m.message);
                }
            }
        }
    }
}
