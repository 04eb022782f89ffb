//! A co-simulation master for FMI 2.0 co-simulation FMUs wired by an SSP 1.0 system.
//!
//! At every communication point it sets inputs and reads outputs in an order derived from
//! the FMUs' declared feedthrough (ModelStructure/Outputs dependencies), so a controller's
//! output at t uses the plant's output at t with no artificial step of delay; then it steps
//! every FMU from t to t + h. A cycle of feedthrough is an algebraic loop and is reported.

mod batch;
mod build;
mod connect;
mod iterate;
mod plan;
mod reset;
mod time;

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::rc::Rc;

use anyhow::{Context, Result, anyhow, bail};

use crate::fmi2::types::{Status, fmi2Warning};
use crate::importer::description::VarType;
use crate::importer::{Fmu, Slave};
use crate::interrupt::{self, Polling};
use crate::output::{Recording, RowSink, number as num};
use crate::ssp::{self as ssd, ParamValue, SystemDesc};
use batch::*;
use connect::with_article;
pub use iterate::Iterate;
use iterate::LoopSolver;
pub use reset::Setting;
pub use time::common_step;

/// The most communication points a run may have (at about 2 us each for the PI loop, over
/// half an hour of computing); more is a mistyped step or stop time.
pub const MAX_POINTS: u64 = 1_000_000_000;
/// The most memory [`Simulation::run_in_memory`] may hold in recorded rows.
pub const MAX_IN_MEMORY_BYTES: f64 = 4e9;

/// What a run should do beyond the system file's defaults.
#[derive(Clone, Debug, Default)]
pub struct Options {
    pub stop_time: Option<f64>,
    /// Communication step; default: the system file's step annotation, else the largest
    /// step dividing every FMU's DefaultExperiment stepSize.
    pub step: Option<f64>,
    /// `component.variable` names to record; default: every output.
    pub record: Option<Vec<String>>,
    /// Record every n-th communication point (0 or 1: every point).
    pub record_every: usize,
    pub progress: bool,
    /// Refuse inputs that are neither connected nor bound (by default they keep their
    /// start values, listed in [`Simulation::unconnected`]).
    pub strict: bool,
    /// Break algebraic loops: every connection inside a loop takes the value of the
    /// previous communication point (by default a loop is refused).
    pub delay_loops: bool,
    /// Solve algebraic loops by fixed-point iteration at each communication point (see
    /// [`Iterate`]); it takes precedence over `delay_loops`. Every FMU on a loop must be
    /// able to get and set its state.
    pub iterate_loops: Option<Iterate>,
}

struct Component {
    name: String,
    /// Freed before `fmu` (fields drop in order), so an FMU's unpacked files outlive its
    /// instance.
    instance: Slave,
    /// Shared by the components of one source (unpacked and loaded once) unless the FMU
    /// can be instantiated only once per process.
    fmu: Rc<Fmu>,
    period: f64,
}

/// One batch of the evaluation plan at a communication point.
#[derive(Clone, Debug, PartialEq)]
enum Action {
    /// Read these outputs of a component into value slots.
    Get {
        kind: VarType,
        component: usize,
        vrs: Vec<u32>,
        slots: Vec<usize>,
    },
    /// Write value slots into these inputs of a component. `last` holds what was written last
    /// time: a batch whose values did not change is not sent again (setting an input to
    /// its current value changes nothing in an FMU).
    Set {
        kind: VarType,
        component: usize,
        vrs: Vec<u32>,
        slots: Vec<usize>,
        last: Vec<f64>,
        /// (factor, offset) per value when any connection converts its value.
        scale: Option<Vec<(f64, f64)>>,
        /// An Integer, Boolean or Enumeration batch: per value, its connection's mapping
        /// (source, target) entries (empty: unchanged).
        maps: Vec<Vec<(f64, f64)>>,
        /// A String batch: what was sent last (None: nothing yet); its slots index the
        /// text slots.
        last_text: Vec<Option<String>>,
    },
}

/// A loaded, wired system, ready to run.
pub struct Simulation {
    pub desc: SystemDesc,
    components: Vec<Component>,
    plan: Vec<Action>,
    slots: Vec<f64>,
    /// The text slots of String values, indexed like `slots` (a String's numeric slot is
    /// unused), so the numeric path carries no text.
    texts: Vec<String>,
    /// Scratch space for one Get or Set batch, so a communication point allocates nothing.
    batch: Vec<f64>,
    /// The slot of each recorded column, in `record_names` order.
    record_slots: Vec<usize>,
    /// Recorded variables no Get of the plan can carry, read before a row is taken.
    record_gets: Vec<RecordGet>,
    /// The numeric recorded columns after time.
    pub record_names: Vec<String>,
    /// The recorded String columns, handed to [`RowSink::text_row`] after each row.
    pub text_names: Vec<String>,
    /// The text slot of each String column, in `text_names` order.
    record_text_slots: Vec<usize>,
    /// One recorded row of Strings, handed to the sink.
    text_row: Vec<String>,
    /// The inputs (`component.variable`) neither connected nor bound: they keep their
    /// start values.
    pub unconnected: Vec<String>,
    /// The inputs a connection drives (`component.variable`), sorted.
    connected_inputs: Vec<String>,
    /// The outputs whose connections take the previous point's value (`delay_loops`).
    pub delayed: Vec<String>,
    /// The loop variables solved by iteration (`iterate_loops`): the outputs of the
    /// connections inside the loops.
    pub iterated: Vec<String>,
    /// Reads of those outputs in Initialization Mode, before the first evaluation.
    seed_gets: Vec<RecordGet>,
    /// (output slot, delayed slot) copied at the end of each evaluation.
    delay_copies: Vec<(usize, usize)>,
    /// The loops solved by iteration (`iterate_loops`).
    loops: Option<LoopSolver>,
    /// Set by [`Simulation::run`] when an FMU asked to end the run before the stop time.
    pub stopped: Option<Stopped>,
    /// One recorded row (time, then the recorded values), handed to the sink.
    row: Vec<f64>,
    pub step: f64,
    /// The steps of size `step` from the start, then `last_step` when the stop time is not
    /// on the step grid (every FMU can handle a variable step then).
    full_steps: u64,
    last_step: Option<f64>,
    pub start_time: f64,
    pub stop_time: f64,
    options: Options,
    _unpacked: Option<tempfile::TempDir>,
    /// A signal while the system is loaded sets the interrupt flag that [`Simulation::run`]
    /// polls, so the unpacked files are removed before the process ends.
    _polling: Polling,
}

/// An FMU that ended the run early: its DoStep from `time` returned fmi2Discard or
/// fmi2Error and its fmi2Terminated status is true. The rows up to `time` are recorded.
#[derive(Clone, Debug, PartialEq)]
pub struct Stopped {
    pub component: String,
    pub time: f64,
    pub status: Status,
    /// What the FMU logged with its status.
    pub messages: Vec<String>,
}

impl std::fmt::Display for Stopped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "component '{}' asked to end the simulation in its step from t = {} s (fmi2{:?}, \
             fmi2Terminated)",
            self.component,
            num(self.time),
            self.status
        )?;
        if !self.messages.is_empty() {
            write!(f, ": {}", self.messages.join("; "))?;
        }
        write!(f, "; the run ends at t = {} s", num(self.time))
    }
}

/// A recorded batch read on its own: (component, type, value references, slots).
type RecordGet = (usize, VarType, Vec<u32>, Vec<usize>);

fn component_index(components: &[Component], name: &str) -> Option<usize> {
    components.iter().position(|u| u.name == name)
}

impl Simulation {
    /// Loads an `.ssp` archive (or a `SystemStructure.ssd` beside its `resources/`).
    pub fn load(path: &Path, options: Options) -> Result<Simulation> {
        let _polling = Polling::new();
        let (ssd_path, unpacked) = if path.extension().is_some_and(|e| e == "ssd") {
            (path.to_path_buf(), None)
        } else {
            let file = std::fs::File::open(path).with_context(|| format!("{}", path.display()))?;
            let mut zip = zip::ZipArchive::new(file)
                .with_context(|| format!("{}: not an SSP archive (ZIP)", path.display()))?;
            let dir = tempfile::Builder::new()
                .prefix("diffdrive-ssp-")
                .tempdir()?;
            zip.extract(dir.path())
                .with_context(|| format!("{}: cannot unpack", path.display()))?;
            interrupt::check()?;
            (dir.path().join("SystemStructure.ssd"), Some(dir))
        };
        let xml = std::fs::read_to_string(&ssd_path)
            .with_context(|| format!("{}: no SystemStructure.ssd", path.display()))?;
        let display = if unpacked.is_some() {
            path.join("SystemStructure.ssd")
        } else {
            ssd_path.clone()
        };
        let base = ssd_path.parent().map(Path::to_path_buf).unwrap_or_default();
        let desc = SystemDesc::parse_in(&xml, &display, &base).map_err(|e| anyhow!(e))?;
        let mut sim = Self::build(desc, &base, options)?;
        sim._unpacked = unpacked;
        Ok(sim)
    }

    /// The communication points after the start: the run samples `n + 1` instants.
    pub fn steps(&self) -> u64 {
        self.full_steps + u64::from(self.last_step.is_some())
    }

    /// The header of a CSV file of the run: [`Simulation::header`], then `text_names`.
    pub fn csv_header(&self) -> Vec<String> {
        let mut header = self.header();
        header.extend(self.text_names.iter().cloned());
        header
    }

    /// The recorded rows' header: time, then `record_names`.
    pub fn header(&self) -> Vec<String> {
        let mut header = vec!["time".to_string()];
        header.extend(self.record_names.iter().cloned());
        header
    }

    /// How many rows a run records.
    pub fn recorded_rows(&self) -> u64 {
        let n = self.steps();
        let every = self.options.record_every.max(1) as u64;
        n / every + 1 + u64::from(!n.is_multiple_of(every))
    }

    /// How many FMU binaries are loaded: one per source, or one per component for FMUs
    /// that can be instantiated only once per process.
    pub fn loaded_fmus(&self) -> usize {
        let mut seen: Vec<*const Fmu> =
            self.components.iter().map(|u| Rc::as_ptr(&u.fmu)).collect();
        seen.sort();
        seen.dedup();
        seen.len()
    }

    /// The components, in the order of the system file.
    pub fn components(&self) -> usize {
        self.components.len()
    }

    /// The evaluation order as text, for users and tests: `get robot[x, y]`, `set nav[x]`, ...
    pub fn plan_text(&self) -> Vec<String> {
        let names = |u: usize, kind: VarType, vrs: &[u32]| {
            let md = &self.components[u].fmu.description;
            vrs.iter()
                .map(|vr| {
                    md.variables
                        .iter()
                        .find(|v| v.value_reference == *vr && v.type_name == kind)
                        .map(|v| v.name.clone())
                        .unwrap_or_default()
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        self.plan
            .iter()
            .map(|a| {
                let (what, component, kind, vrs) = match a {
                    Action::Get {
                        component,
                        kind,
                        vrs,
                        ..
                    } => ("get", component, kind, vrs),
                    Action::Set {
                        component,
                        kind,
                        vrs,
                        ..
                    } => ("set", component, kind, vrs),
                };
                format!(
                    "{what} {}[{}]",
                    self.components[*component].name,
                    names(*component, *kind, vrs)
                )
            })
            .collect()
    }

    fn evaluate(&mut self) -> Result<()> {
        for action in &mut self.plan {
            match action {
                Action::Get {
                    kind,
                    component,
                    vrs,
                    slots,
                } => read_into_slots(
                    &mut self.components[*component],
                    *kind,
                    vrs,
                    slots,
                    &mut self.batch,
                    &mut self.slots,
                    &mut self.texts,
                )?,
                Action::Set {
                    kind,
                    component,
                    vrs,
                    slots,
                    last,
                    scale,
                    maps,
                    last_text,
                } => {
                    let mut changed = false;
                    match scale {
                        None => {
                            for (l, s) in last.iter_mut().zip(slots.iter()) {
                                let v = self.slots[*s];
                                changed |= v.to_bits() != l.to_bits();
                                *l = v;
                            }
                        }
                        Some(scale) => {
                            for ((l, s), (f, o)) in last.iter_mut().zip(slots.iter()).zip(scale) {
                                let v = *f * self.slots[*s] + *o;
                                changed |= v.to_bits() != l.to_bits();
                                *l = v;
                            }
                        }
                    }
                    if !changed {
                        // A String batch (no numbers, so never `changed`): write_texts
                        // sends what changed.
                        if !last_text.is_empty() {
                            let u = &mut self.components[*component];
                            write_texts(u, vrs, slots, &self.texts, last_text)?;
                        }
                        continue;
                    }
                    let u = &mut self.components[*component];
                    if *kind != VarType::Real {
                        write_discrete(u, *kind, vrs, last, maps)?;
                        continue;
                    }
                    u.instance
                        .set_real(vrs, last)
                        .with_context(|| format!("component '{}'", u.name))?;
                }
            }
        }
        for &(from, to) in &self.delay_copies {
            self.slots[to] = self.slots[from];
            // A String's text slot (both are empty for numbers: nothing to copy).
            if self.texts[to] != self.texts[from] {
                self.texts[to] = self.texts[from].clone();
            }
        }
        Ok(())
    }

    fn sample(&mut self, t: f64, sink: &mut dyn RowSink) -> Result<()> {
        read_gets(
            &self.record_gets,
            &mut self.components,
            &mut self.batch,
            &mut self.slots,
            &mut self.texts,
        )?;
        self.row.clear();
        self.row.push(t);
        self.row
            .extend(self.record_slots.iter().map(|&s| self.slots[s]));
        sink.row(&self.row)?;
        if self.record_text_slots.is_empty() {
            return Ok(());
        }
        self.text_row.clear();
        let texts = &self.texts;
        self.text_row
            .extend(self.record_text_slots.iter().map(|&s| texts[s].clone()));
        sink.text_row(&self.text_row)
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

    /// Runs from the start to the stop time and keeps what was recorded in memory (at
    /// most [`MAX_IN_MEMORY_BYTES`]).
    pub fn run_in_memory(&mut self) -> Result<Recording> {
        let rows = self.recorded_rows();
        let width = self.record_names.len() + 1;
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
        let (t0, h) = (self.start_time, self.step);
        let n = self.steps();
        let stop = match self.last_step {
            Some(_) => self.stop_time,
            None => t0 + n as f64 * h,
        };
        for u in &mut self.components {
            u.instance
                .setup_experiment(t0, Some(stop))
                .with_context(|| format!("component '{}'", u.name))?;
            u.instance
                .enter_initialization_mode()
                .with_context(|| format!("component '{}'", u.name))?;
        }
        read_gets(
            &self.seed_gets,
            &mut self.components,
            &mut self.batch,
            &mut self.slots,
            &mut self.texts,
        )?;
        self.settle(t0)?;
        for u in &mut self.components {
            u.instance
                .exit_initialization_mode()
                .with_context(|| format!("component '{}'", u.name))?;
        }
        let bar = if self.options.progress && n > 10_000 {
            let bar = indicatif::ProgressBar::new(n);
            bar.set_style(
                indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} steps, {elapsed} ({eta} left)",
                )
                .unwrap(),
            );
            Some(bar)
        } else {
            None
        };
        let every = self.options.record_every.max(1) as u64;
        let full = self.full_steps;
        self.stopped = None;
        let mut stopped_index = None;
        for k in 0..=n {
            // The grid t0 + k h, then the stop time itself after a shorter last step.
            let t = if k <= full { t0 + k as f64 * h } else { stop };
            // The loop-free case without the call: it is every point of most systems.
            if self.loops.is_none() {
                self.evaluate()?;
            } else {
                self.settle(t)?;
            }
            if k % every == 0 || k == n {
                self.sample(t, sink)?;
            }
            if k == n {
                break;
            }
            let h = if k < full { h } else { stop - t };
            for (i, u) in self.components.iter_mut().enumerate() {
                if let Err(e) = u.instance.do_step(t, h) {
                    // A Discard or Error with fmi2Terminated: the FMU asks to end the run.
                    let asks_to_end = matches!(e.status, Status::Discard | Status::Error)
                        && u.instance.terminated().unwrap_or(false);
                    if !asks_to_end {
                        return Err(anyhow!(e))
                            .with_context(|| format!("component '{}' at t = {t}", u.name));
                    }
                    self.stopped = Some(Stopped {
                        component: u.name.clone(),
                        time: t,
                        status: e.status,
                        messages: e.messages,
                    });
                    stopped_index = Some(i);
                    break;
                }
            }
            if stopped_index.is_some() {
                break;
            }
            if k % 1000 == 0 {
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
        self.free_loop_states();
        for (i, u) in self.components.iter_mut().enumerate() {
            // An FMU that ended the run with fmi2Error takes no more calls but
            // fmi2FreeInstance.
            let failed = self
                .stopped
                .as_ref()
                .is_some_and(|s| s.status == Status::Error);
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
}
