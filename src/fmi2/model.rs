//! What a model gives the export layer: its metadata, its variable table and its equations.
//! A model knows nothing of C or XML; the layer derives the modelDescription.xml, the
//! get/set dispatch and the documentation page from the table.

use serde::{Serialize, de::DeserializeOwned};

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Causality {
    Parameter,
    CalculatedParameter,
    Input,
    Output,
    Local,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Variability {
    Constant,
    Fixed,
    Tunable,
    Discrete,
    Continuous,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum Initial {
    Exact,
    Approx,
    Calculated,
}

impl Causality {
    pub fn as_str(self) -> &'static str {
        match self {
            Causality::Parameter => "parameter",
            Causality::CalculatedParameter => "calculatedParameter",
            Causality::Input => "input",
            Causality::Output => "output",
            Causality::Local => "local",
        }
    }
}

impl Variability {
    pub fn as_str(self) -> &'static str {
        match self {
            Variability::Constant => "constant",
            Variability::Fixed => "fixed",
            Variability::Tunable => "tunable",
            Variability::Discrete => "discrete",
            Variability::Continuous => "continuous",
        }
    }
}

impl Initial {
    pub fn as_str(self) -> &'static str {
        match self {
            Initial::Exact => "exact",
            Initial::Approx => "approx",
            Initial::Calculated => "calculated",
        }
    }
}

/// The FMI type of a variable, with the field it is bound to.
pub enum Access<M> {
    Real(fn(&mut M) -> &mut f64),
    Integer(fn(&mut M) -> &mut i32),
    Boolean(fn(&mut M) -> &mut bool),
    String(fn(&mut M) -> &mut String),
}

impl<M> Clone for Access<M> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<M> Copy for Access<M> {}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VarType {
    Real,
    Integer,
    Boolean,
    String,
}

impl VarType {
    pub fn as_str(self) -> &'static str {
        match self {
            VarType::Real => "Real",
            VarType::Integer => "Integer",
            VarType::Boolean => "Boolean",
            VarType::String => "String",
        }
    }
}

/// A start value; its type must match the variable's.
#[derive(Clone, Debug, PartialEq)]
pub enum Start {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(&'static str),
}

/// One declared variable: everything the description, the dispatch and the docs need.
pub struct Variable<M> {
    pub name: &'static str,
    pub vr: u32,
    pub access: Access<M>,
    pub causality: Causality,
    pub variability: Variability,
    pub initial: Option<Initial>,
    pub start: Option<Start>,
    pub unit: Option<&'static str>,
    /// The unit an importer shows the value in, one of `unit`'s display units in the unit
    /// table (`displayUnit=`).
    pub display_unit: Option<&'static str>,
    pub min: Option<f64>,
    pub max: Option<f64>,
    pub description: &'static str,
    /// Inputs (by value reference) this output depends on without delay within a step.
    pub feedthrough: &'static [u32],
    /// Exact parameters (by value reference) this initial unknown is computed from.
    pub initial_deps: &'static [u32],
    /// Set on a state derivative (model exchange): the state it is the derivative of.
    pub derivative: Option<Derivative>,
    /// The nominal value of a continuous state, for the solver's error scaling.
    pub nominal: Option<f64>,
}

/// What a state-derivative row of the table declares: its state, and the states and
/// inputs (by value reference) it depends on, for `ModelStructure/Derivatives`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Derivative {
    pub of: u32,
    pub depends_on: &'static [u32],
}

impl<M> Variable<M> {
    fn new(name: &'static str, vr: u32, access: Access<M>) -> Self {
        Variable {
            name,
            vr,
            access,
            causality: Causality::Local,
            variability: Variability::Continuous,
            initial: None,
            start: None,
            unit: None,
            display_unit: None,
            min: None,
            max: None,
            description: "",
            feedthrough: &[],
            initial_deps: &[],
            derivative: None,
            nominal: None,
        }
    }
    pub fn real(name: &'static str, vr: u32, field: fn(&mut M) -> &mut f64) -> Self {
        Self::new(name, vr, Access::Real(field))
    }
    pub fn integer(name: &'static str, vr: u32, field: fn(&mut M) -> &mut i32) -> Self {
        Self::new(name, vr, Access::Integer(field)).variability(Variability::Discrete)
    }
    pub fn boolean(name: &'static str, vr: u32, field: fn(&mut M) -> &mut bool) -> Self {
        Self::new(name, vr, Access::Boolean(field)).variability(Variability::Discrete)
    }
    pub fn string(name: &'static str, vr: u32, field: fn(&mut M) -> &mut String) -> Self {
        Self::new(name, vr, Access::String(field)).variability(Variability::Discrete)
    }

    /// A continuous input with a start value.
    pub fn input(mut self, start: Start) -> Self {
        self.causality = Causality::Input;
        self.start = Some(start);
        self
    }
    /// A parameter (fixed or tunable) with a start value.
    pub fn parameter(mut self, variability: Variability, start: Start) -> Self {
        self.causality = Causality::Parameter;
        self.variability = variability;
        self.initial = Some(Initial::Exact);
        self.start = Some(start);
        self
    }
    /// A parameter the model computes from other parameters.
    pub fn calculated_parameter(mut self, variability: Variability) -> Self {
        self.causality = Causality::CalculatedParameter;
        self.variability = variability;
        self.initial = Some(Initial::Calculated);
        self
    }
    /// A start value the model begins from (`initial = "exact"`), as a local state has.
    pub fn exact_start(mut self, start: Start) -> Self {
        self.initial = Some(Initial::Exact);
        self.start = Some(start);
        self
    }
    /// An output the model computes (`initial = "calculated"`).
    pub fn output(mut self) -> Self {
        self.causality = Causality::Output;
        self.initial = Some(Initial::Calculated);
        self
    }
    pub fn variability(mut self, variability: Variability) -> Self {
        self.variability = variability;
        self
    }
    pub fn unit(mut self, unit: &'static str) -> Self {
        self.unit = Some(unit);
        self
    }
    /// The unit an importer shows the value in, a display unit of its `unit`.
    pub fn display_unit(mut self, display_unit: &'static str) -> Self {
        self.display_unit = Some(display_unit);
        self
    }
    pub fn min(mut self, min: f64) -> Self {
        self.min = Some(min);
        self
    }
    pub fn max(mut self, max: f64) -> Self {
        self.max = Some(max);
        self
    }
    pub fn describe(mut self, description: &'static str) -> Self {
        self.description = description;
        self
    }
    pub fn feedthrough(mut self, inputs: &'static [u32]) -> Self {
        self.feedthrough = inputs;
        self
    }
    pub fn initial_deps(mut self, params: &'static [u32]) -> Self {
        self.initial_deps = params;
        self
    }
    /// The derivative of the continuous state `state`, depending on `depends_on` (states
    /// and inputs). The rows of the derivatives, in table order, give the order of the
    /// state vector of model exchange.
    pub fn derivative_of(mut self, state: u32, depends_on: &'static [u32]) -> Self {
        self.derivative = Some(Derivative {
            of: state,
            depends_on,
        });
        self
    }
    pub fn nominal(mut self, nominal: f64) -> Self {
        self.nominal = Some(nominal);
        self
    }

    pub fn var_type(&self) -> VarType {
        match self.access {
            Access::Real(_) => VarType::Real,
            Access::Integer(_) => VarType::Integer,
            Access::Boolean(_) => VarType::Boolean,
            Access::String(_) => VarType::String,
        }
    }

    /// Whether fmi2Set* may change it at all (in some state).
    pub fn is_settable(&self) -> bool {
        self.variability != Variability::Constant
            && matches!(self.causality, Causality::Input | Causality::Parameter)
    }
}

/// The experiment a tool should run by default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DefaultExperiment {
    pub start_time: f64,
    pub stop_time: f64,
    pub step_size: f64,
    pub tolerance: f64,
}

impl DefaultExperiment {
    /// From t = 0 to `stop_time` at `step_size`, tolerance 1e-6.
    pub const fn from_zero(stop_time: f64, step_size: f64) -> Self {
        DefaultExperiment {
            start_time: 0.0,
            stop_time,
            step_size,
            tolerance: 1e-6,
        }
    }
}

/// Metadata of a model, written into the description.
#[derive(Clone, Debug)]
pub struct ModelInfo {
    /// Letters, digits and `_` only: the binary's name and the export symbol prefix.
    pub model_identifier: &'static str,
    pub model_name: &'static str,
    pub description: &'static str,
    pub version: &'static str,
    /// A fixed date, so the same source gives the same description (and GUID).
    pub generation_date: &'static str,
    pub default_experiment: DefaultExperiment,
    /// Whether fmi2Instantiate needs a usable resource location.
    pub needs_resources: bool,
    /// Longer documentation (HTML fragment) for the documentation page.
    pub documentation: &'static str,
}

/// The date every description of this project carries: fixed, so that the same source
/// gives the same description and GUID; bump it with the version.
pub const GENERATION_DATE: &str = "2026-12-13T00:00:00Z";

impl ModelInfo {
    /// An FMU of this project: named after its identifier, versioned with the crate, and
    /// without resources (set `needs_resources` on the result when it has them).
    pub fn of_project(
        model_identifier: &'static str,
        description: &'static str,
        default_experiment: DefaultExperiment,
        documentation: &'static str,
    ) -> Self {
        ModelInfo {
            model_identifier,
            model_name: model_identifier,
            description,
            version: env!("CARGO_PKG_VERSION"),
            generation_date: GENERATION_DATE,
            default_experiment,
            needs_resources: false,
            documentation,
        }
    }
}

pub const AUTHOR: &str = "diffdrive-fmu contributors";
pub const COPYRIGHT: &str = "Copyright (c) 2026 diffdrive-fmu contributors";
pub const LICENSE: &str = "MIT OR Apache-2.0";
pub const GENERATION_TOOL: &str = concat!("diffdrive-fmu ", env!("CARGO_PKG_VERSION"));

/// Where an instance's resources live and who it is, for `Model::instantiate`.
pub struct InstantiateContext<'a> {
    pub instance_name: &'a str,
    pub resource_dir: Option<&'a std::path::Path>,
}

/// Why a step did not complete.
#[derive(Debug, Clone, PartialEq)]
pub enum StepError {
    /// A numerical failure: the state is left as before the step (fmi2Discard).
    Discard(String),
    /// The instance cannot go on (fmi2Error).
    Error(String),
}

/// Messages a model logs during a call; the layer filters them by category.
pub use crate::log::Log;

/// What fmi2NewDiscreteStates reports after the model's event update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EventUpdate {
    /// Another round of fmi2NewDiscreteStates is needed at this instant.
    pub discrete_states_need_update: bool,
    pub terminate_simulation: bool,
    pub nominals_changed: bool,
    /// The event changed the continuous states (a reinit); the solver must read them again.
    pub values_changed: bool,
    /// The next time event, if one is scheduled.
    pub next_event_time: Option<f64>,
}

/// The Jacobian a model writes for fmi2GetDirectionalDerivative: one row per state
/// derivative and Real output, one column per continuous state and Real input, addressed
/// by value reference.
#[derive(Clone, Debug)]
pub struct Jacobian {
    /// Row (column) number by value reference, `usize::MAX` where the reference is none.
    row_of: Vec<usize>,
    column_of: Vec<usize>,
    columns: usize,
    values: Vec<f64>,
}

impl Jacobian {
    /// A zero Jacobian of the unknowns `rows` with respect to the knowns `columns`.
    pub fn new(rows: &[u32], columns: &[u32]) -> Self {
        let index = |vrs: &[u32]| {
            let mut of = vec![usize::MAX; vrs.iter().map(|&v| v as usize + 1).max().unwrap_or(0)];
            for (k, &v) in vrs.iter().enumerate() {
                of[v as usize] = k;
            }
            of
        };
        Jacobian {
            row_of: index(rows),
            column_of: index(columns),
            columns: columns.len(),
            values: vec![0.0; rows.len() * columns.len()],
        }
    }

    fn position(&self, unknown: u32, known: u32) -> Option<usize> {
        let row = *self.row_of.get(unknown as usize)?;
        let column = *self.column_of.get(known as usize)?;
        (row != usize::MAX && column != usize::MAX).then(|| row * self.columns + column)
    }

    /// Whether `unknown` is a row of this Jacobian (a derivative or a Real output).
    pub fn has_row(&self, unknown: u32) -> bool {
        self.row_of
            .get(unknown as usize)
            .is_some_and(|&r| r != usize::MAX)
    }

    /// Whether `known` is a column (a continuous state or a Real input).
    pub fn has_column(&self, known: u32) -> bool {
        self.column_of
            .get(known as usize)
            .is_some_and(|&c| c != usize::MAX)
    }

    /// d unknown / d known. A pair outside the Jacobian is a model's mistake, caught by
    /// the plants' tests; in a release build it is ignored rather than a crash.
    pub fn set(&mut self, unknown: u32, known: u32, value: f64) {
        match self.position(unknown, known) {
            Some(k) => self.values[k] = value,
            None => debug_assert!(false, "({unknown}, {known}) is not in the Jacobian"),
        }
    }

    /// d unknown / d known; 0 for a pair outside the Jacobian.
    pub fn get(&self, unknown: u32, known: u32) -> f64 {
        self.position(unknown, known)
            .map_or(0.0, |k| self.values[k])
    }

    pub fn clear(&mut self) {
        self.values.fill(0.0);
    }
}

/// A model that the export layer can turn into an FMI 2.0 co-simulation FMU, and into a
/// model-exchange one where [`Model::supports_model_exchange`] says so.
///
/// `Default` gives the raw struct; the layer then writes every declared start value into
/// it, so the variable table is the one place start values live.
pub trait Model: Default + Clone + Serialize + DeserializeOwned + Send + 'static {
    fn info() -> ModelInfo;
    fn variables() -> Vec<Variable<Self>>;

    /// After the start values are applied: load resources, derive internal data.
    fn instantiate(&mut self, _ctx: &InstantiateContext) -> Result<(), String> {
        Ok(())
    }

    /// Checks relations between parameters that min/max cannot express.
    fn check_parameters(&self) -> Result<(), String> {
        Ok(())
    }

    /// Checks a state read back from bytes (fmi2DeSerializeFMUstate) before it is used:
    /// the model's internal data consistent and in range (the export layer has checked
    /// the declared variables' ranges and its own clock already). Bytes with a valid
    /// checksum may still have been edited, so nothing in them is trusted.
    fn check_state(&self) -> Result<(), String> {
        Ok(())
    }

    /// After fmi2Set* stored a parameter value (in any state), so that a model can drop
    /// what it derived from its parameters instead of comparing them on every call.
    fn parameters_changed(&mut self) {}

    /// Leaving Initialization Mode: set the initial state from the parameters.
    fn exit_initialization(&mut self, _start_time: f64, _log: &mut dyn Log) -> Result<(), String> {
        Ok(())
    }

    /// Brings every output and calculated variable up to date with the current inputs,
    /// parameters and state. Called lazily, before a Get after something changed.
    fn calculate(&mut self);

    /// Advances from `t` by `h`. On `Err(StepError::Discard)` the state must be unchanged.
    fn do_step(&mut self, t: f64, h: f64, log: &mut dyn Log) -> Result<(), StepError>;

    // Model exchange. The continuous states are the variables the table's derivative rows
    // name (`Variable::derivative_of`), read and written through their fields; the
    // derivatives are those rows, brought up to date by `calculate`. The defaults fit a
    // model without states, event indicators or time events.

    /// Whether the model's description carries `<ModelExchange>` and fmi2Instantiate
    /// accepts fmi2ModelExchange (every FMU of the project does). With it off, the
    /// description is the co-simulation one alone (no derivative rows, no nominals).
    fn supports_model_exchange() -> bool {
        true
    }

    /// Whether [`Model::partial_derivatives`] gives the exact Jacobian, so that model
    /// exchange declares `providesDirectionalDerivative` and serves
    /// fmi2GetDirectionalDerivative.
    fn provides_directional_derivative() -> bool {
        false
    }

    /// The partial derivatives of the state derivatives and the Real outputs with respect
    /// to the continuous states and the Real inputs at the current point (after
    /// `calculate`), written into `jacobian` by value reference; what is not written is 0.
    fn partial_derivatives(&mut self, _jacobian: &mut Jacobian) {}

    /// The names of the event indicators (their number is `numberOfEventIndicators`).
    fn event_indicator_names() -> &'static [&'static str] {
        &[]
    }

    /// The importer set the time (fmi2SetTime); a model whose equations read `t` keeps it
    /// (a sampled controller commits a sample it leaves). An error is an fmi2Error.
    fn set_time(&mut self, _t: f64, _log: &mut dyn Log) -> Result<(), String> {
        Ok(())
    }

    /// fmi2EnterEventMode at time `t`: an event begins (a sampled controller at its
    /// sample instant shows the sample from now on). An error is an fmi2Error.
    fn enter_event_mode(&mut self, _t: f64, _log: &mut dyn Log) -> Result<(), String> {
        Ok(())
    }

    /// fmi2EnterContinuousTimeMode at time `t`: the event iteration is over (a sampled
    /// controller takes its sample with the inputs it converged to). An error is an
    /// fmi2Error.
    fn enter_continuous_time_mode(&mut self, _t: f64, _log: &mut dyn Log) -> Result<(), String> {
        Ok(())
    }

    /// After fmi2SetContinuousStates wrote the state variables' fields, so that a model
    /// that keeps its state elsewhere (a plant) takes them over.
    fn continuous_states_changed(&mut self) {}

    /// The event indicators at the current time, inputs and states (after `calculate`);
    /// `z` has one element per [`Model::event_indicator_names`].
    fn event_indicators(&mut self, _z: &mut [f64]) {}

    /// fmi2NewDiscreteStates: the discrete update at an event at time `t`.
    fn update_discrete_states(
        &mut self,
        _t: f64,
        _log: &mut dyn Log,
    ) -> Result<EventUpdate, String> {
        Ok(EventUpdate::default())
    }
}
