//! One FMU instance as safe Rust: the co-simulation state machine, value dispatch through
//! the variable table, time keeping, logging filters and FMU state. The C shims in
//! `ffi.rs` only convert pointers and call into this.

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use super::description;
use super::model::{
    Access, Causality, InstantiateContext, Log, Model, Start, StepError, VarType, Variability,
    Variable,
};
use super::types::Status;

/// The states of the FMI 2.0 co-simulation state machine (spec section 4.2.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum State {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
}

impl State {
    const fn bit(self) -> u8 {
        1 << self as u8
    }
}

/// A set of states in which a call is legal.
#[derive(Clone, Copy)]
pub struct Mask(u8);

impl Mask {
    const fn of(states: &[State]) -> Mask {
        let mut bits = 0;
        let mut i = 0;
        while i < states.len() {
            bits |= states[i].bit();
            i += 1;
        }
        Mask(bits)
    }
    pub fn contains(self, state: State) -> bool {
        self.0 & state.bit() != 0
    }
}

use State::*;
pub const ANY: Mask = Mask::of(&[
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
]);
pub const SETUP: Mask = Mask::of(&[Instantiated]);
pub const EXIT_INIT: Mask = Mask::of(&[InitializationMode]);
pub const TERMINATE: Mask = Mask::of(&[StepComplete, StepFailed]);
pub const SET: Mask = Mask::of(&[Instantiated, InitializationMode, StepComplete]);
pub const GET: Mask = Mask::of(&[
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
]);
pub const GET_STATE: Mask = Mask::of(&[InitializationMode, StepComplete, StepFailed, Terminated]);
pub const DO_STEP: Mask = Mask::of(&[StepComplete]);
pub const STATUS: Mask = Mask::of(&[StepComplete, StepFailed, Terminated]);
pub const INPUT_DERIVATIVES: Mask = Mask::of(&[Instantiated, InitializationMode, StepComplete]);

/// The log categories every FMU of this project declares, in description order.
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    (
        "logEvents",
        "Events: initialization, parameter changes, sampling notes",
    ),
    (
        "logStatusWarning",
        "Messages of calls that return fmi2Warning",
    ),
    (
        "logStatusDiscard",
        "Messages of calls that return fmi2Discard (always logged)",
    ),
    (
        "logStatusError",
        "Messages of calls that return fmi2Error (always logged)",
    ),
    (
        "logStatusFatal",
        "Messages of calls that return fmi2Fatal (always logged)",
    ),
    ("logFmiCalls", "Every call into the FMU with its arguments"),
    ("logAll", "All of the above"),
];
const EVENTS: usize = 0;
const WARNING: usize = 1;
const DISCARD: usize = 2;
const ERROR: usize = 3;
const CALLS: usize = 5;
const ALL: usize = 6;

/// Where an instance's messages go (the importer's logger, behind the C boundary).
pub trait LogSink {
    fn log(&self, status: Status, category: &str, message: &str);
}

/// Which messages pass to the sink: errors and discards always, the rest only when
/// debug logging is on for their category.
#[derive(Clone, Copy, Debug)]
struct LogFilter {
    logging_on: bool,
    enabled: [bool; LOG_CATEGORIES.len()],
}

impl LogFilter {
    fn new(logging_on: bool) -> Self {
        LogFilter {
            logging_on,
            enabled: [logging_on; LOG_CATEGORIES.len()],
        }
    }
    fn passes(&self, status: Status, category: usize) -> bool {
        status >= Status::Discard
            || (self.logging_on && (self.enabled[category] || self.enabled[ALL]))
    }
}

struct ModelLog<'a> {
    sink: &'a dyn LogSink,
    filter: LogFilter,
}

impl Log for ModelLog<'_> {
    fn event(&mut self, message: &str) {
        if self.filter.passes(Status::Ok, EVENTS) {
            self.sink.log(Status::Ok, LOG_CATEGORIES[EVENTS].0, message);
        }
    }
    fn warning(&mut self, message: &str) {
        if self.filter.passes(Status::Warning, WARNING) {
            self.sink
                .log(Status::Warning, LOG_CATEGORIES[WARNING].0, message);
        }
    }
}

/// Communication time as `anchor + n h` while the step size stays the same, so that a
/// long run at a fixed step does not accumulate rounding.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    anchor: f64,
    step: f64,
    n: u64,
    pub time: f64,
}

impl Clock {
    fn at(time: f64) -> Self {
        Clock {
            anchor: time,
            step: 0.0,
            n: 0,
            time,
        }
    }
    fn tolerance(&self) -> f64 {
        1e-9 * self.time.abs().max(1.0)
    }
    fn matches(&self, t: f64) -> bool {
        (t - self.time).abs() <= self.tolerance()
    }
    fn next(&self, h: f64) -> Clock {
        if h.to_bits() == self.step.to_bits() {
            let n = self.n + 1;
            Clock {
                n,
                time: self.anchor + n as f64 * h,
                ..*self
            }
        } else {
            Clock {
                anchor: self.time,
                step: h,
                n: 1,
                time: self.time + h,
            }
        }
    }
}

/// Everything an FMU state captures: the model and the layer's own bookkeeping.
#[derive(Clone, Serialize, Deserialize)]
#[serde(bound = "")]
pub struct Core<M: Model> {
    pub state: State,
    pub model: M,
    pub outputs_stale: bool,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    pub clock: Clock,
    pub terminated: bool,
}

/// A saved FMU state, as `fmi2GetFMUstate` hands it out (boxed behind the pointer).
pub struct SavedState<M: Model> {
    /// Marks a live state of this model type; cleared when freed.
    pub tag: u64,
    pub core: Core<M>,
}

pub const SAVED_STATE_TAG: u64 = 0x4444_4653_5441_5445;

/// One instance. Every public method returns the status of the call and logs why when it
/// is not OK; an error moves the instance to the Error state.
pub struct Instance<M: Model> {
    pub name: String,
    guid: String,
    resource_dir: Option<PathBuf>,
    sink: Box<dyn LogSink>,
    filter: LogFilter,
    initial_logging: bool,
    vars: Vec<Variable<M>>,
    /// Index into `vars` by value reference (`NO_VAR` where none): a table, not a hash map,
    /// because every Get and Set looks values up.
    by_vr: Vec<usize>,
    /// The Real variables by value reference, packed for the hot path of fmi2GetReal and
    /// fmi2SetReal (`None` where no Real variable has that reference).
    reals: Vec<Option<RealSlot<M>>>,
    pub core: Core<M>,
}

/// When fmi2Set* may change a variable.
#[derive(Clone, Copy, PartialEq, Eq)]
enum SetRule {
    Never,
    Always,
    /// Fixed parameters: until initialization is left.
    BeforeStepping,
}

impl SetRule {
    fn of<M>(var: &Variable<M>) -> SetRule {
        match (var.causality, var.variability) {
            (_, Variability::Constant) => SetRule::Never,
            (Causality::Input, _) | (Causality::Parameter, Variability::Tunable) => SetRule::Always,
            (Causality::Parameter, _) => SetRule::BeforeStepping,
            _ => SetRule::Never,
        }
    }
    fn allows(self, state: State) -> bool {
        match self {
            SetRule::Never => false,
            SetRule::Always => true,
            SetRule::BeforeStepping => state != State::StepComplete,
        }
    }
}

/// What fmi2SetReal and fmi2GetReal need of a Real variable, in 32 bytes.
struct RealSlot<M> {
    access: fn(&mut M) -> &mut f64,
    rule: SetRule,
    parameter: bool,
    /// The declared range, infinite where none is declared.
    min: f64,
    max: f64,
}

impl<M> Clone for RealSlot<M> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<M> Copy for RealSlot<M> {}

impl<M> RealSlot<M> {
    fn of(var: &Variable<M>) -> Option<Self> {
        match var.access {
            Access::Real(access) => Some(RealSlot {
                access,
                rule: SetRule::of(var),
                parameter: var.causality == Causality::Parameter,
                min: var.min.unwrap_or(f64::NEG_INFINITY),
                max: var.max.unwrap_or(f64::INFINITY),
            }),
            _ => None,
        }
    }
    /// Whether `value` may be stored in `state`; a refusal is explained by `check_settable`.
    fn accepts(&self, value: f64, state: State) -> bool {
        self.rule.allows(state) && value.is_finite() && value >= self.min && value <= self.max
    }
}

fn fresh_core<M: Model>(vars: &[Variable<M>], ctx: &InstantiateContext) -> Result<Core<M>, String> {
    let mut model = M::default();
    for var in vars {
        match (&var.start, var.access) {
            (None, _) => {}
            (Some(Start::Real(v)), Access::Real(f)) => *f(&mut model) = *v,
            (Some(Start::Integer(v)), Access::Integer(f)) => *f(&mut model) = *v,
            (Some(Start::Boolean(v)), Access::Boolean(f)) => *f(&mut model) = *v,
            (Some(Start::String(v)), Access::String(f)) => *f(&mut model) = v.to_string(),
            (Some(start), _) => {
                return Err(format!(
                    "the start value {start:?} of '{}' does not match its type",
                    var.name
                ));
            }
        }
    }
    model.instantiate(ctx)?;
    Ok(Core {
        state: State::Instantiated,
        model,
        outputs_stale: true,
        start_time: 0.0,
        stop_time: None,
        clock: Clock::at(0.0),
        terminated: false,
    })
}

const NO_VAR: usize = usize::MAX;

/// A value as it crosses the API, before it is checked against the declaration.
#[derive(Clone, Copy, Debug)]
pub enum Value<'a> {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(&'a str),
}

impl Value<'_> {
    fn var_type(&self) -> VarType {
        match self {
            Value::Real(_) => VarType::Real,
            Value::Integer(_) => VarType::Integer,
            Value::Boolean(_) => VarType::Boolean,
            Value::String(_) => VarType::String,
        }
    }
}

/// Why a value was refused: a bad value is discarded, a bad call is an error.
enum Refusal {
    Discard(String),
    Error(String),
}

impl<M: Model> Instance<M> {
    /// `fmi2Instantiate` after the C arguments were read.
    pub fn new(
        name: &str,
        guid: &str,
        resource_dir: Option<PathBuf>,
        logging_on: bool,
        sink: Box<dyn LogSink>,
    ) -> Result<Self, String> {
        let info = M::info();
        let expected = description::guid::<M>();
        if guid != expected {
            return Err(format!(
                "GUID '{guid}' does not match this {} binary's GUID '{expected}': the \
                 modelDescription.xml and the binary come from different builds",
                info.model_identifier
            ));
        }
        if info.needs_resources && resource_dir.is_none() {
            return Err(format!(
                "{} needs its resources, but no usable fmuResourceLocation was given",
                info.model_identifier
            ));
        }
        let vars = M::variables();
        let mut by_vr = vec![NO_VAR; vars.iter().map(|v| v.vr as usize + 1).max().unwrap_or(0)];
        let mut reals = vec![None; by_vr.len()];
        for (i, v) in vars.iter().enumerate() {
            by_vr[v.vr as usize] = i;
            reals[v.vr as usize] = RealSlot::of(v);
        }
        let ctx = InstantiateContext {
            instance_name: name,
            resource_dir: resource_dir.as_deref(),
        };
        let core = fresh_core(&vars, &ctx)?;
        Ok(Instance {
            name: name.to_string(),
            guid: expected,
            resource_dir,
            sink,
            filter: LogFilter::new(logging_on),
            initial_logging: logging_on,
            vars,
            by_vr,
            reals,
            core,
        })
    }

    pub fn guid(&self) -> &str {
        &self.guid
    }

    pub fn state(&self) -> State {
        self.core.state
    }

    fn emit(&self, status: Status, category: usize, message: &str) {
        if self.filter.passes(status, category) {
            self.sink.log(status, LOG_CATEGORIES[category].0, message);
        }
    }

    /// Logs an fmi2Error and moves to the Error state.
    pub fn error(&mut self, message: &str) -> Status {
        self.emit(Status::Error, ERROR, message);
        self.core.state = State::Error;
        Status::Error
    }

    pub fn discard(&mut self, message: &str) -> Status {
        self.emit(Status::Discard, DISCARD, message);
        Status::Discard
    }

    /// Logs a call when `logFmiCalls` is on; the message is built only then.
    pub fn trace(&self, message: impl FnOnce() -> String) {
        if self.filter.passes(Status::Ok, CALLS) {
            self.sink
                .log(Status::Ok, LOG_CATEGORIES[CALLS].0, &message());
        }
    }

    /// The state check at the top of every call.
    #[inline]
    pub fn allowed(&mut self, function: &str, mask: Mask) -> Result<(), Status> {
        if mask.contains(self.core.state) {
            Ok(())
        } else {
            Err(self.illegal_call(function))
        }
    }

    #[cold]
    fn illegal_call(&mut self, function: &str) -> Status {
        let state = self.core.state;
        self.error(&format!(
            "illegal call sequence: {function} is not allowed in state {state:?}"
        ))
    }

    pub fn set_debug_logging(&mut self, on: bool, categories: &[&str]) -> Status {
        let mut filter = self.filter;
        if categories.is_empty() {
            filter = LogFilter::new(on);
        } else {
            for name in categories {
                let Some(index) = LOG_CATEGORIES.iter().position(|(c, _)| c == name) else {
                    let known: Vec<_> = LOG_CATEGORIES.iter().map(|(c, _)| *c).collect();
                    return self.error(&format!(
                        "fmi2SetDebugLogging: unknown log category '{name}'; this FMU declares {}",
                        known.join(", ")
                    ));
                };
                filter.enabled[index] = on;
            }
            if on {
                filter.logging_on = true;
            }
        }
        self.filter = filter;
        Status::Ok
    }

    pub fn setup_experiment(
        &mut self,
        tolerance: Option<f64>,
        start: f64,
        stop: Option<f64>,
    ) -> Status {
        if let Err(s) = self.allowed("fmi2SetupExperiment", SETUP) {
            return s;
        }
        if !start.is_finite() {
            return self.error(&format!(
                "fmi2SetupExperiment: startTime {start} is not finite"
            ));
        }
        if let Some(stop) = stop
            && !(stop.is_finite() && stop >= start)
        {
            return self.error(&format!(
                "fmi2SetupExperiment: stopTime {stop} is before startTime {start} or not finite"
            ));
        }
        if let Some(tol) = tolerance
            && !(tol.is_finite() && tol > 0.0)
        {
            return self.error(&format!(
                "fmi2SetupExperiment: tolerance {tol} is not positive"
            ));
        }
        self.core.start_time = start;
        self.core.stop_time = stop;
        self.core.clock = Clock::at(start);
        Status::Ok
    }

    pub fn enter_initialization_mode(&mut self) -> Status {
        if let Err(s) = self.allowed("fmi2EnterInitializationMode", SETUP) {
            return s;
        }
        self.core.state = State::InitializationMode;
        self.core.outputs_stale = true;
        Status::Ok
    }

    pub fn exit_initialization_mode(&mut self) -> Status {
        if let Err(s) = self.allowed("fmi2ExitInitializationMode", EXIT_INIT) {
            return s;
        }
        if let Err(e) = self.core.model.check_parameters() {
            return self.error(&format!("fmi2ExitInitializationMode: {e}"));
        }
        let mut log = ModelLog {
            sink: &*self.sink,
            filter: self.filter,
        };
        if let Err(e) = self
            .core
            .model
            .exit_initialization(self.core.start_time, &mut log)
        {
            return self.error(&format!("fmi2ExitInitializationMode: {e}"));
        }
        self.core.state = State::StepComplete;
        self.core.outputs_stale = true;
        self.emit(
            Status::Ok,
            EVENTS,
            &format!("initialized at t = {}", self.core.start_time),
        );
        Status::Ok
    }

    pub fn terminate(&mut self) -> Status {
        if let Err(s) = self.allowed("fmi2Terminate", TERMINATE) {
            return s;
        }
        self.core.state = State::Terminated;
        Status::Ok
    }

    pub fn reset(&mut self) -> Status {
        let ctx = InstantiateContext {
            instance_name: &self.name,
            resource_dir: self.resource_dir.as_deref(),
        };
        match fresh_core(&self.vars, &ctx) {
            Ok(core) => {
                self.core = core;
                self.filter = LogFilter::new(self.initial_logging);
                Status::Ok
            }
            Err(e) => self.error(&format!("fmi2Reset: {e}")),
        }
    }

    fn lookup(&self, vr: u32, expected: VarType) -> Result<&Variable<M>, String> {
        let var = self
            .by_vr
            .get(vr as usize)
            .and_then(|&i| self.vars.get(i))
            .ok_or_else(|| format!("unknown value reference {vr}"))?;
        if var.var_type() != expected {
            return Err(format!(
                "value reference {vr} ('{}') is a {}, not a {}",
                var.name,
                var.var_type().as_str(),
                expected.as_str()
            ));
        }
        Ok(var)
    }

    fn check_settable(&self, var: &Variable<M>, value: Value) -> Result<(), Refusal> {
        if !SetRule::of(var).allows(self.core.state) {
            let what = if var.is_settable() {
                format!(
                    "'{}' is a {} {} and cannot change after initialization",
                    var.name,
                    var.variability.as_str(),
                    var.causality.as_str()
                )
            } else {
                format!(
                    "'{}' is a {} {} and cannot be set",
                    var.name,
                    var.variability.as_str(),
                    var.causality.as_str()
                )
            };
            return Err(Refusal::Error(what));
        }
        let number = match value {
            Value::Real(v) => v,
            Value::Integer(v) => v as f64,
            _ => return Ok(()),
        };
        if !number.is_finite() {
            return Err(Refusal::Discard(format!(
                "refused {number} for '{}': values must be finite; the value is unchanged",
                var.name
            )));
        }
        let below = var.min.is_some_and(|min| number < min);
        let above = var.max.is_some_and(|max| number > max);
        if below || above {
            let range = format!(
                "[{}, {}]",
                var.min.map_or("-inf".into(), |v| v.to_string()),
                var.max.map_or("inf".into(), |v| v.to_string())
            );
            return Err(Refusal::Discard(format!(
                "refused {number} for '{}': outside its range {range}; the value is unchanged",
                var.name
            )));
        }
        Ok(())
    }

    /// Explains why a value was refused, with the status that goes with it.
    #[cold]
    fn refuse(&mut self, function: &str, vr: u32, value: Value) -> Status {
        let checked = self
            .lookup(vr, value.var_type())
            .map_err(Refusal::Error)
            .and_then(|var| self.check_settable(var, value));
        match checked {
            Err(Refusal::Error(e)) => self.error(&format!("{function}: {e}")),
            Err(Refusal::Discard(e)) => self.discard(&format!("{function}: {e}")),
            Ok(()) => self.error(&format!("{function}: value reference {vr} was refused")),
        }
    }

    /// fmi2Set*: all values are checked before any is stored, so a refused call changes
    /// nothing.
    pub fn set<'v>(
        &mut self,
        function: &str,
        vrs: &[u32],
        value: impl Fn(usize) -> Value<'v>,
    ) -> Status {
        if let Err(s) = self.allowed(function, SET) {
            return s;
        }
        let mut touched_parameter = false;
        for (k, &vr) in vrs.iter().enumerate() {
            let value = value(k);
            let checked = self
                .lookup(vr, value.var_type())
                .map_err(Refusal::Error)
                .and_then(|var| self.check_settable(var, value).map(|_| var));
            match checked {
                Ok(var) => touched_parameter |= var.causality == Causality::Parameter,
                Err(_) => return self.refuse(function, vr, value),
            }
        }
        let before = self.snapshot_if_stepping(touched_parameter);
        for (k, &vr) in vrs.iter().enumerate() {
            let access = self.vars[self.by_vr[vr as usize]].access;
            match (access, value(k)) {
                (Access::Real(f), Value::Real(v)) => *f(&mut self.core.model) = v,
                (Access::Integer(f), Value::Integer(v)) => *f(&mut self.core.model) = v,
                (Access::Boolean(f), Value::Boolean(v)) => *f(&mut self.core.model) = v,
                (Access::String(f), Value::String(v)) => *f(&mut self.core.model) = v.to_string(),
                _ => unreachable!("types were checked above"),
            }
        }
        self.finish_set(function, touched_parameter, before)
    }

    /// fmi2SetReal: [`Self::set`] through the packed Real table.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Status {
        const F: &str = "fmi2SetReal";
        if let Err(s) = self.allowed(F, SET) {
            return s;
        }
        let state = self.core.state;
        let mut touched_parameter = false;
        for (&vr, &v) in vrs.iter().zip(values) {
            match self.reals.get(vr as usize) {
                Some(Some(slot)) if slot.accepts(v, state) => touched_parameter |= slot.parameter,
                _ => return self.refuse(F, vr, Value::Real(v)),
            }
        }
        let before = self.snapshot_if_stepping(touched_parameter);
        for (&vr, &v) in vrs.iter().zip(values) {
            if let Some(slot) = self.reals[vr as usize] {
                *(slot.access)(&mut self.core.model) = v;
            }
        }
        self.finish_set(F, touched_parameter, before)
    }

    /// The model before a parameter change while stepping, to roll an inconsistent set back.
    fn snapshot_if_stepping(&self, touched_parameter: bool) -> Option<M> {
        (touched_parameter && self.core.state == State::StepComplete)
            .then(|| self.core.model.clone())
    }

    /// After the values of a Set are stored: the model hears of a parameter change, and a
    /// change while stepping that breaks a relation between parameters is rolled back.
    fn finish_set(&mut self, function: &str, touched_parameter: bool, before: Option<M>) -> Status {
        if touched_parameter {
            self.core.model.parameters_changed();
        }
        if let Some(before) = before {
            if let Err(e) = self.core.model.check_parameters() {
                self.core.model = before;
                return self.discard(&format!("{function}: {e}; the parameters are unchanged"));
            }
            self.emit(
                Status::Ok,
                EVENTS,
                &format!(
                    "{function}: parameters changed at t = {}",
                    self.core.clock.time
                ),
            );
        }
        self.core.outputs_stale = true;
        Status::Ok
    }

    /// fmi2Get*: brings the outputs up to date first (lazy evaluation), except in the
    /// Error state where the model may be inconsistent; `read(k, ..)` takes the k-th value.
    pub fn get(
        &mut self,
        function: &str,
        ty: VarType,
        vrs: &[u32],
        mut read: impl FnMut(usize, Access<M>, &mut M),
    ) -> Status {
        if let Err(s) = self.allowed(function, GET) {
            return s;
        }
        for &vr in vrs {
            if let Err(e) = self.lookup(vr, ty) {
                return self.error(&format!("{function}: {e}"));
            }
        }
        self.refresh_outputs();
        for (k, &vr) in vrs.iter().enumerate() {
            read(
                k,
                self.vars[self.by_vr[vr as usize]].access,
                &mut self.core.model,
            );
        }
        Status::Ok
    }

    /// fmi2GetReal: [`Self::get`] through the packed Real table.
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Status {
        const F: &str = "fmi2GetReal";
        if let Err(s) = self.allowed(F, GET) {
            return s;
        }
        if let Some(&vr) = vrs
            .iter()
            .find(|&&vr| !matches!(self.reals.get(vr as usize), Some(Some(_))))
        {
            return self.unreadable(F, vr, VarType::Real);
        }
        self.refresh_outputs();
        for (o, &vr) in out.iter_mut().zip(vrs) {
            if let Some(slot) = self.reals[vr as usize] {
                *o = *(slot.access)(&mut self.core.model);
            }
        }
        Status::Ok
    }

    #[cold]
    fn unreadable(&mut self, function: &str, vr: u32, ty: VarType) -> Status {
        let why = match self.lookup(vr, ty) {
            Err(e) => e,
            Ok(_) => format!("value reference {vr} cannot be read"),
        };
        self.error(&format!("{function}: {why}"))
    }

    /// Lazy evaluation: the outputs are computed when read after a change, except in the
    /// Error state where the model may be inconsistent.
    fn refresh_outputs(&mut self) {
        if self.core.outputs_stale && self.core.state != State::Error {
            self.core.model.calculate();
            self.core.outputs_stale = false;
        }
    }

    pub fn do_step(&mut self, tc: f64, h: f64) -> Status {
        if let Err(s) = self.allowed("fmi2DoStep", DO_STEP) {
            return s;
        }
        self.trace(|| {
            format!("fmi2DoStep(currentCommunicationPoint = {tc}, communicationStepSize = {h})")
        });
        if !(h.is_finite() && h > 0.0) {
            return self.error(&format!(
                "fmi2DoStep: communicationStepSize {h} must be positive and finite"
            ));
        }
        if !self.core.clock.matches(tc) {
            let t = self.core.clock.time;
            return self.error(&format!(
                "fmi2DoStep: currentCommunicationPoint {tc} does not match the instance's time {t}"
            ));
        }
        let next = self.core.clock.next(h);
        if let Some(stop) = self.core.stop_time
            && next.time > stop + next.tolerance()
        {
            return self.error(&format!(
                "fmi2DoStep: a step to {} goes past the stop time {stop}",
                next.time
            ));
        }
        let mut log = ModelLog {
            sink: &*self.sink,
            filter: self.filter,
        };
        let t = self.core.clock.time;
        match self.core.model.do_step(t, h, &mut log) {
            Ok(()) => {
                self.core.clock = next;
                self.core.outputs_stale = true;
                Status::Ok
            }
            Err(StepError::Discard(e)) => {
                self.core.state = State::StepFailed;
                self.core.terminated = true;
                self.discard(&format!(
                    "fmi2DoStep from t = {t} with h = {h} failed: {e}; the state stays at t = {t}"
                ))
            }
            Err(StepError::Error(e)) => self.error(&format!("fmi2DoStep at t = {t}: {e}")),
        }
    }

    pub fn last_successful_time(&self) -> f64 {
        self.core.clock.time
    }

    pub fn status_unavailable(&mut self, function: &str, kind: &str) -> Status {
        self.discard(&format!(
            "{function}: the status '{kind}' is not provided by this FMU"
        ))
    }

    pub fn unsupported(&mut self, function: &str) -> Status {
        self.error(&format!(
            "{function} is not supported by this FMU (see its capability flags)"
        ))
    }

    pub fn save_state(&self) -> Core<M> {
        self.core.clone()
    }

    pub fn restore_state(&mut self, core: &Core<M>) {
        self.core = core.clone();
        self.core.outputs_stale = true;
    }

    pub fn serialize_state(&self, core: &Core<M>) -> Result<Vec<u8>, String> {
        super::state::serialize(&self.guid, core)
    }

    pub fn deserialize_state(&mut self, bytes: &[u8]) -> Result<Core<M>, Status> {
        super::state::deserialize(&self.guid, bytes)
            .map_err(|e| self.error(&format!("fmi2DeSerializeFMUstate: {e}")))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmus::posture_navigator::PostureNavigator;
    use proptest::prelude::*;
    use std::sync::{Arc, Mutex};

    #[derive(Clone, Default)]
    struct Messages(Arc<Mutex<Vec<String>>>);
    impl LogSink for Messages {
        fn log(&self, status: Status, category: &str, message: &str) {
            let line = format!("{status:?} {category} {message}");
            self.0.lock().unwrap().push(line);
        }
    }

    fn instance(log: &Messages, stepping: bool) -> Instance<PostureNavigator> {
        let guid = description::guid::<PostureNavigator>();
        let mut inst = Instance::new("n", &guid, None, false, Box::new(log.clone())).unwrap();
        if stepping {
            assert_eq!(inst.setup_experiment(None, 0.0, None), Status::Ok);
            assert_eq!(inst.enter_initialization_mode(), Status::Ok);
            assert_eq!(inst.exit_initialization_mode(), Status::Ok);
        }
        inst
    }

    /// Value references to try: every declared one and some that do not exist.
    fn references() -> Vec<u32> {
        let mut vrs: Vec<u32> = PostureNavigator::variables().iter().map(|v| v.vr).collect();
        vrs.extend([9999, 65535]);
        vrs
    }

    fn value() -> impl Strategy<Value = f64> {
        prop_oneof![
            -5.0..5.0f64,
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(-1e9),
            Just(0.0),
        ]
    }

    proptest! {
        /// The packed fast path of fmi2SetReal/fmi2GetReal answers every call exactly as
        /// the general path does: the same status, messages and resulting state.
        #[test]
        fn packed_real_path_agrees_with_the_general_path(
            stepping in any::<bool>(),
            calls in prop::collection::vec(
                prop::collection::vec((0..40usize, value()), 1..4), 1..6),
        ) {
            let vrs = references();
            let (fast_log, general_log) = (Messages::default(), Messages::default());
            let mut fast = instance(&fast_log, stepping);
            let mut general = instance(&general_log, stepping);
            for call in calls {
                let refs: Vec<u32> = call.iter().map(|(i, _)| vrs[i % vrs.len()]).collect();
                let values: Vec<f64> = call.iter().map(|(_, v)| *v).collect();
                let a = fast.set_real(&refs, &values);
                let b = general.set("fmi2SetReal", &refs, |k| Value::Real(values[k]));
                prop_assert_eq!(a, b);
                let mut out_fast = vec![0.0; refs.len()];
                let a = fast.get_real(&refs, &mut out_fast);
                let mut out_general = vec![0.0; refs.len()];
                let b = general.get("fmi2GetReal", VarType::Real, &refs, |k, access, m| {
                    if let Access::Real(f) = access {
                        out_general[k] = *f(m);
                    }
                });
                prop_assert_eq!(a, b);
                if a == Status::Ok {
                    let same = out_fast.iter().zip(&out_general).all(|(x, y)| x.to_bits() == y.to_bits());
                    prop_assert!(same, "{:?} != {:?}", out_fast, out_general);
                }
                prop_assert_eq!(fast.state(), general.state());
            }
            prop_assert_eq!(&*fast_log.0.lock().unwrap(), &*general_log.0.lock().unwrap());
            let (a, b) = (fast.save_state(), general.save_state());
            prop_assert_eq!(
                fast.serialize_state(&a).unwrap(),
                general.serialize_state(&b).unwrap()
            );
        }
    }
}
