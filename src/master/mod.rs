//! A co-simulation master for FMI 2.0 co-simulation FMUs wired by an SSP 1.0 system, in
//! layers: the structure ([`crate::ssp::System`]: the system file checked against its FMUs'
//! descriptions, no binary loaded), the execution here (load the binaries for a system,
//! plan each communication point, run), and the observers ([`crate::output::RowSink`]).
//!
//! At every communication point it sets inputs and reads outputs in an order derived from
//! the FMUs' declared feedthrough (ModelStructure/Outputs dependencies), so a controller's
//! output at t uses the plant's output at t with no artificial step of delay; then it steps
//! every FMU from t to t + h. A cycle of feedthrough is an algebraic loop and is reported.
//!
//! One file per stage: load.rs (instances and their bindings), plan.rs (the order),
//! evaluation.rs (the plan's batches and value slots, and one evaluation), batch.rs (the
//! typed Get and Set calls), record.rs (what is recorded), iterate.rs (`--loops iterate`),
//! time.rs (the step and the stop), run.rs (a run), reset.rs (runs of a sweep).

mod batch;
mod evaluation;
mod exchange;
mod iterate;
mod load;
mod plan;
mod record;
mod reset;
mod run;
mod solver;
mod time;

use std::path::Path;
use std::sync::Arc;

use anyhow::{Result, bail};

use crate::fmi2::types::Status;
use crate::importer::description::VarType;
use crate::importer::{Fmu, Instance, Interface};
use crate::output::number as num;
use crate::ssp::{System, SystemDesc};
use evaluation::Evaluation;
use exchange::Exchange;
pub use exchange::{ExchangeStats, JacobianSource, describe_stats};
pub use iterate::Iterate;
use record::Recorder;
pub use reset::Setting;
pub use solver::{Method, SolverOptions, SolverStats};
use time::Times;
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
    /// An unpacked `.ssd` may name FMUs and parameter files outside its folder.
    pub sources_outside: bool,
    /// How the model-exchange components are integrated.
    pub solver: SolverOptions,
}

/// A live instance of one component of the system.
struct Component {
    name: String,
    /// Freed before `fmu` (fields drop in order), so an FMU's binary outlives its instance.
    /// Of the interface its component runs (`as_slave`, `as_exchange`).
    instance: Instance,
    /// Shared by the components of one source (loaded once) unless the FMU can be
    /// instantiated only once per process.
    fmu: Arc<Fmu>,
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

/// A system loaded and planned, ready to run (and to run again after [`Simulation::reset`]).
pub struct Simulation {
    /// Holds the interrupt polling of the unpacked files (see `System`) for as long as the
    /// instances live, so a signal frees them before the process ends.
    system: Arc<System>,
    components: Vec<Component>,
    eval: Evaluation,
    /// The model-exchange components, integrated together; None without any.
    exchange: Option<Exchange>,
    recorder: Recorder,
    times: Times,
    options: Options,
    /// The values of the last [`Simulation::reset`], set again after fmi2SetupExperiment.
    settings: Vec<Setting>,
    /// Set by [`Simulation::run`] when an FMU asked to end the run before the stop time.
    pub stopped: Option<Stopped>,
}

// A Simulation moves to another thread with all it owns: the Python package's objects
// are used and dropped on whichever thread has them.
const _: fn() = || {
    fn send<T: Send>() {}
    send::<Simulation>();
};

/// An FMU that ended the run early. Co-simulation: its DoStep from `time` returned
/// fmi2Discard or fmi2Error and its fmi2Terminated status is true; the rows up to `time`
/// are recorded. Model exchange: it set terminateSimulation at `time` (in
/// fmi2NewDiscreteStates or fmi2CompletedIntegratorStep); the rows up to the last
/// communication point before it are recorded.
#[derive(Clone, Debug, PartialEq)]
pub struct Stopped {
    pub component: String,
    pub time: f64,
    pub status: Status,
    /// What the FMU logged with its status.
    pub messages: Vec<String>,
    pub interface: Interface,
}

impl std::fmt::Display for Stopped {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.interface {
            Interface::CoSimulation => write!(
                f,
                "component '{}' asked to end the simulation in its step from t = {} s \
                 (fmi2{:?}, fmi2Terminated)",
                self.component,
                num(self.time),
                self.status
            )?,
            Interface::ModelExchange => write!(
                f,
                "component '{}' asked to end the simulation at t = {} s \
                 (terminateSimulation)",
                self.component,
                num(self.time)
            )?,
        }
        if !self.messages.is_empty() {
            write!(f, ": {}", self.messages.join("; "))?;
        }
        write!(f, "; the run ends at t = {} s", num(self.time))
    }
}

/// A recorded batch read on its own: (component, type, value references, slots).
type RecordGet = (usize, VarType, Vec<u32>, Vec<usize>);

impl Simulation {
    /// Loads an `.ssp` archive (or a `SystemStructure.ssd` beside its `resources/`).
    pub fn load(path: &Path, options: Options) -> Result<Simulation> {
        let system = System::open_with(path, options.sources_outside)?;
        Self::new(Arc::new(system), options)
    }

    /// Loads the FMU binaries of a checked system, instantiates and binds its components
    /// and plans its run. Many simulations can share one system (a sweep's threads do).
    pub fn new(system: Arc<System>, options: Options) -> Result<Simulation> {
        if options.strict && !system.unconnected.is_empty() {
            bail!(
                "{}: unconnected input(s) {} (--strict): connect them or bind a value in the \
                 component's ParameterBindings",
                system.desc.file.display(),
                system.unconnected.join(", ")
            );
        }
        let components = load::components(&system)?;
        let (eval, recorder) = Evaluation::build(&system, &options)?;
        let times = Times::of(&system, &options)?;
        let exchange = Exchange::build(&system, &eval, options.solver, times.step)?;
        Ok(Simulation {
            system,
            components,
            eval,
            exchange,
            recorder,
            times,
            options,
            settings: Vec::new(),
            stopped: None,
        })
    }

    /// The checked system this simulation runs.
    pub fn system(&self) -> &Arc<System> {
        &self.system
    }

    /// The system file's description.
    pub fn desc(&self) -> &SystemDesc {
        &self.system.desc
    }

    /// The inputs (`component.variable`) neither connected nor bound: they keep their start
    /// values.
    pub fn unconnected(&self) -> &[String] {
        &self.system.unconnected
    }

    /// The outputs whose connections are delayed (`delay_loops`): each takes its output as
    /// the step to the point left it.
    pub fn delayed(&self) -> &[String] {
        &self.eval.delayed
    }

    /// The loop variables solved by iteration (`iterate_loops`): the outputs of the
    /// connections inside the loops.
    pub fn iterated(&self) -> &[String] {
        self.eval.loops.as_ref().map_or(&[], |l| &l.names)
    }

    /// The numeric recorded columns after time.
    pub fn record_names(&self) -> &[String] {
        &self.recorder.names
    }

    /// The recorded String columns, handed to [`crate::output::RowSink::text_row`] after
    /// each row.
    pub fn text_names(&self) -> &[String] {
        &self.recorder.text_names
    }

    /// The communication step.
    pub fn step(&self) -> f64 {
        self.times.step
    }

    pub fn start_time(&self) -> f64 {
        self.times.start_time
    }

    pub fn stop_time(&self) -> f64 {
        self.times.stop_time
    }

    /// The communication points after the start: the run samples `n + 1` instants.
    pub fn steps(&self) -> u64 {
        self.times.steps()
    }

    /// The header of a CSV file of the run: [`Simulation::header`], then `text_names`.
    pub fn csv_header(&self) -> Vec<String> {
        let mut header = self.header();
        header.extend(self.recorder.text_names.iter().cloned());
        header
    }

    /// The recorded rows' header: time, then `record_names`.
    pub fn header(&self) -> Vec<String> {
        let mut header = vec!["time".to_string()];
        header.extend(self.recorder.names.iter().cloned());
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
        let mut seen: Vec<*const Fmu> = self
            .components
            .iter()
            .map(|u| Arc::as_ptr(&u.fmu))
            .collect();
        seen.sort();
        seen.dedup();
        seen.len()
    }

    /// How many components the system has.
    pub fn component_count(&self) -> usize {
        self.components.len()
    }

    /// The evaluation order as text, for users and tests: `get robot[x, y]`, `set nav[x]`, ...
    pub fn plan_text(&self) -> Vec<String> {
        self.eval.text(&self.system)
    }

    /// How each component runs, for users and tests: `robot: ModelExchange`, with what
    /// `implementation="any"` chose and the integrator of the model-exchange ones.
    pub fn interfaces_text(&self) -> Vec<String> {
        let mut lines: Vec<String> = self
            .system
            .components
            .iter()
            .map(|c| {
                let chosen = if c.chosen_of_both {
                    " (implementation=\"any\": the FMU has both, co-simulation chosen)"
                } else {
                    ""
                };
                format!("{}: {}{chosen}", c.name, c.interface.name())
            })
            .collect();
        if let Some(ex) = &self.exchange {
            lines.push(ex.describe());
        }
        lines
    }

    /// What the model-exchange part of the last run did; None without model-exchange
    /// components.
    pub fn exchange_stats(&self) -> Option<ExchangeStats> {
        self.exchange.as_ref().map(|ex| ex.stats)
    }
}
