//! A co-simulation master for FMI 2.0 co-simulation FMUs wired by an SSP 1.0 system.
//!
//! At every communication point it sets inputs and reads outputs in an order derived from
//! the FMUs' declared feedthrough (ModelStructure/Outputs dependencies), so a controller's
//! output at t uses the plant's output at t with no artificial step of delay; then it steps
//! every FMU from t to t + h. A cycle of feedthrough is an algebraic loop and is reported.

pub mod interrupt;
mod plan;
pub mod ssd;
mod time;

use std::collections::{HashMap, HashSet};
use std::path::{Path, PathBuf};
use std::rc::Rc;

use anyhow::{Context, Result, anyhow, bail};

use crate::fmi2::types::{Status, fmi2Warning};
use crate::importer::description::VarType;
use crate::importer::{Fmu, Slave};
use crate::output::number as num;
use interrupt::Polling;
use ssd::{ParamValue, SystemDesc};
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
    },
}

/// A loaded, wired system, ready to run.
pub struct Simulation {
    pub desc: SystemDesc,
    components: Vec<Component>,
    plan: Vec<Action>,
    slots: Vec<f64>,
    /// Scratch space for one Get or Set batch, so a communication point allocates nothing.
    batch: Vec<f64>,
    /// The slot of each recorded column, in `record_names` order.
    record_slots: Vec<usize>,
    /// Recorded variables no Get of the plan can carry, read before a row is taken.
    record_gets: Vec<RecordGet>,
    pub record_names: Vec<String>,
    /// The inputs (`component.variable`) neither connected nor bound: they keep their
    /// start values.
    pub unconnected: Vec<String>,
    /// The outputs whose connections take the previous point's value (`delay_loops`).
    pub delayed: Vec<String>,
    /// Reads of those outputs in Initialization Mode, before the first evaluation.
    seed_gets: Vec<RecordGet>,
    /// (output slot, delayed slot) copied at the end of each evaluation.
    delay_copies: Vec<(usize, usize)>,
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

/// Where [`Simulation::run`] puts each recorded row: time, then the recorded variables
/// ([`Simulation::header`]). A file streams them ([`crate::output::CsvStream`]); a
/// [`Recording`] keeps them in memory.
pub trait RowSink {
    fn row(&mut self, row: &[f64]) -> Result<()>;
}

/// The rows of a run: time, then `record_names`.
pub struct Recording {
    pub header: Vec<String>,
    pub rows: Vec<Vec<f64>>,
}

impl RowSink for Recording {
    fn row(&mut self, row: &[f64]) -> Result<()> {
        self.rows.push(row.to_vec());
        Ok(())
    }
}

impl Recording {
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.header.iter().position(|h| h == name)?;
        Some(self.rows.iter().map(|r| r[i]).collect())
    }
}

/// A recorded batch read on its own: (component, type, value references, slots).
type RecordGet = (usize, VarType, Vec<u32>, Vec<usize>);

/// One Get batch: the values `vrs` of type `kind` of `component` into the value slots
/// `targets` (Integers and Booleans as numbers), through the scratch spaces.
#[inline]
fn read_into_slots(
    component: &mut Component,
    kind: VarType,
    vrs: &[u32],
    targets: &[usize],
    batch: &mut [f64],
    slots: &mut [f64],
) -> Result<()> {
    if kind != VarType::Real {
        return read_discrete(component, kind, vrs, targets, slots);
    }
    let batch = &mut batch[..vrs.len()];
    component
        .instance
        .get_real_into(vrs, batch)
        .with_context(|| format!("component '{}'", component.name))?;
    for (&s, &v) in targets.iter().zip(batch.iter()) {
        slots[s] = v;
    }
    Ok(())
}

/// The Integer or Boolean case of [`read_into_slots`], off the Real path.
#[cold]
#[inline(never)]
fn read_discrete(
    component: &mut Component,
    kind: VarType,
    vrs: &[u32],
    targets: &[usize],
    slots: &mut [f64],
) -> Result<()> {
    let mut ints = vec![0; vrs.len()];
    let got = match kind {
        VarType::Integer => component.instance.get_integer_into(vrs, &mut ints),
        _ => component.instance.get_boolean_into(vrs, &mut ints),
    };
    got.with_context(|| format!("component '{}'", component.name))?;
    for (&s, &v) in targets.iter().zip(ints.iter()) {
        slots[s] = if kind == VarType::Boolean {
            f64::from(u8::from(v != 0))
        } else {
            f64::from(v)
        };
    }
    Ok(())
}

/// The mapping entries of the non-Real connections, by their end (component, index).
type MapOf = HashMap<(usize, u32), Vec<(f64, f64)>>;

/// The Integer or Boolean case of a Set, off the Real path: each value through its
/// connection's mapping first.
#[cold]
#[inline(never)]
fn write_discrete(
    component: &mut Component,
    kind: VarType,
    vrs: &[u32],
    values: &[f64],
    maps: &[Vec<(f64, f64)>],
) -> Result<()> {
    let ints: Vec<i32> = values
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let mapped = maps
                .get(i)
                .and_then(|m| m.iter().find(|(from, _)| from == v))
                .map_or(*v, |(_, to)| *to);
            mapped as i32
        })
        .collect();
    let set = if kind == VarType::Integer {
        component.instance.set_integer(vrs, &ints)
    } else {
        component.instance.set_boolean_raw(vrs, &ints)
    };
    set.with_context(|| format!("component '{}'", component.name))?;
    Ok(())
}

/// Splits variable indices (with their slots, and their scales for a Set) into batches of
/// one type each, Real first: (type, value references, slots, scales).
type Batch = (VarType, Vec<u32>, Vec<usize>, Vec<(f64, f64)>);

fn by_type(component: &Component, indices: &[u32], slots: &[usize]) -> Vec<Batch> {
    let vars = &component.fmu.description.variables;
    [VarType::Real, VarType::Integer, VarType::Boolean]
        .into_iter()
        .filter_map(|kind| {
            let (mut vrs, mut ss) = (Vec::new(), Vec::new());
            for (&i, &s) in indices.iter().zip(slots) {
                if vars[i as usize].type_name == kind {
                    vrs.push(vars[i as usize].value_reference);
                    ss.push(s);
                }
            }
            (!vrs.is_empty()).then_some((kind, vrs, ss, Vec::new()))
        })
        .collect()
}

/// An action of the plan on variable indices as actions on value references, one per type.
fn typed(components: &[Component], action: Action, map_of: &MapOf) -> Vec<Action> {
    match action {
        Action::Get {
            component,
            vrs,
            slots,
            ..
        } => by_type(&components[component], &vrs, &slots)
            .into_iter()
            .map(|(kind, vrs, slots, _)| Action::Get {
                kind,
                component,
                vrs,
                slots,
            })
            .collect(),
        Action::Set {
            component,
            vrs,
            slots,
            scale,
            ..
        } => {
            let vars = &components[component].fmu.description.variables;
            by_type(&components[component], &vrs, &slots)
                .into_iter()
                .map(|(kind, typed_vrs, slots, _)| {
                    // Only Real connections convert; their scales in the batch's order.
                    let scale = scale.as_ref().filter(|_| kind == VarType::Real).map(|sc| {
                        vrs.iter()
                            .zip(sc)
                            .filter(|(i, _)| vars[**i as usize].type_name == VarType::Real)
                            .map(|(_, s)| *s)
                            .collect()
                    });
                    let maps = if kind == VarType::Real {
                        Vec::new()
                    } else {
                        vrs.iter()
                            .filter(|i| vars[**i as usize].type_name == kind)
                            .map(|i| map_of.get(&(component, *i)).cloned().unwrap_or_default())
                            .collect()
                    };
                    Action::Set {
                        kind,
                        component,
                        last: vec![f64::NAN; typed_vrs.len()],
                        vrs: typed_vrs,
                        slots,
                        scale,
                        maps,
                    }
                })
                .collect()
        }
    }
}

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

    fn build(desc: SystemDesc, base: &Path, options: Options) -> Result<Simulation> {
        let at = |line: usize| format!("{}:{line}", desc.file.display());
        let mut components = Vec::new();
        let mut loaded: HashMap<PathBuf, Rc<Fmu>> = HashMap::new();
        for c in &desc.components {
            if components.iter().any(|u: &Component| u.name == c.name) {
                bail!("{}: component name '{}' is used twice", at(c.line), c.name);
            }
            let source: PathBuf = base.join(ssd::decode_uri(&c.source));
            if !source.is_file() {
                bail!(
                    "{}: component '{}': FMU '{}' not found",
                    at(c.line),
                    c.name,
                    c.source
                );
            }
            let fmu = match loaded.get(&source) {
                Some(fmu) if !fmu.description.can_be_instantiated_only_once_per_process => {
                    Rc::clone(fmu)
                }
                _ => {
                    let fmu = Rc::new(
                        Fmu::open(&source)
                            .map_err(|e| anyhow!("{}: component '{}': {e}", at(c.line), c.name))?,
                    );
                    loaded.insert(source.clone(), Rc::clone(&fmu));
                    interrupt::check()?;
                    fmu
                }
            };
            for con in &c.connectors {
                let var = fmu.description.variable(&con.name).ok_or_else(|| {
                    anyhow!(
                        "{}: component '{}' has no variable '{}' (its FMU is {})",
                        at(con.line),
                        c.name,
                        con.name,
                        c.source
                    )
                })?;
                let kind_ok = match con.kind.as_str() {
                    "input" | "output" => var.causality == con.kind.as_str(),
                    "parameter" => matches!(var.causality.as_str(), "parameter" | "input"),
                    "calculatedParameter" => var.causality == "calculatedParameter",
                    _ => true,
                };
                if !kind_ok {
                    bail!(
                        "{}: connector '{}.{}' is declared {} but the FMU's variable is a {}",
                        at(con.line),
                        c.name,
                        con.name,
                        con.kind,
                        var.causality.as_str()
                    );
                }
                if let Some(t) = &con.type_name
                    && t != var.type_label()
                {
                    bail!(
                        "{}: connector '{}.{}' is declared {t} but the FMU's variable is {}",
                        at(con.line),
                        c.name,
                        con.name,
                        var.type_label()
                    );
                }
            }
            let mut instance = fmu
                .instantiate(&c.name, false)
                .map_err(|e| anyhow!("{}: component '{}': {e}", at(c.line), c.name))?;
            if fmu
                .description
                .log_categories
                .iter()
                .any(|n| n == "logStatusWarning")
            {
                instance.set_debug_logging(true, &["logStatusWarning"])?;
            }
            // The FMU's own hint of its period; the master reads no parameter for it.
            let period = fmu
                .description
                .default_experiment
                .step_size
                .unwrap_or(f64::NAN);
            for (name, value, line) in &c.parameters {
                let var = fmu.description.variable(name).ok_or_else(|| {
                    anyhow!(
                        "{}: component '{}' has no parameter '{name}'",
                        at(*line),
                        c.name
                    )
                })?;
                let vr = [var.value_reference];
                let number = match value {
                    ParamValue::Real(v) => Some(*v),
                    ParamValue::Integer(v) => Some(f64::from(*v)),
                    _ => None,
                };
                if let Some(x) = number
                    && (var.min.is_some_and(|m| x < m) || var.max.is_some_and(|m| x > m))
                {
                    let bound = |b: Option<f64>, none: &str| b.map_or(none.to_string(), num);
                    bail!(
                        "{}: parameter '{}.{name}' = {} is outside its declared range [{}, {}]",
                        at(*line),
                        c.name,
                        num(x),
                        bound(var.min, "-inf"),
                        bound(var.max, "inf")
                    );
                }
                let result = match (value, var.type_label()) {
                    (ParamValue::Real(v), "Real") => instance.set_real(&vr, &[*v]),
                    (ParamValue::Integer(v), "Integer" | "Enumeration") => {
                        instance.set_integer(&vr, &[*v])
                    }
                    (ParamValue::Boolean(v), "Boolean") => instance.set_boolean(&vr, &[*v]),
                    (ParamValue::String(item), "Enumeration") => {
                        let v = fmu
                            .description
                            .enumeration_value(var, item)
                            .ok_or_else(|| {
                                anyhow!(
                                    "{}: parameter '{}.{name}': '{item}' is no item of its \
                                 Enumeration type {}",
                                    at(*line),
                                    c.name,
                                    var.declared_type.as_deref().unwrap_or("(undeclared)")
                                )
                            })?;
                        instance.set_integer(&vr, &[v])
                    }
                    (ParamValue::String(v), "String") => instance.set_string(&vr, &[v.as_str()]),
                    (v, t) => {
                        let (given, text) = match v {
                            ParamValue::Real(x) => ("Real", num(*x)),
                            ParamValue::Integer(x) => ("Integer", x.to_string()),
                            ParamValue::Boolean(x) => ("Boolean", x.to_string()),
                            ParamValue::String(x) => ("String", format!("{x:?}")),
                        };
                        bail!(
                            "{}: parameter '{}.{name}' is {}, but the binding gives {} {text}",
                            at(*line),
                            c.name,
                            with_article(t),
                            with_article(given)
                        )
                    }
                };
                result.map_err(|e| anyhow!("{}: parameter '{}.{name}': {e}", at(*line), c.name))?;
            }
            components.push(Component {
                name: c.name.clone(),
                fmu,
                instance,
                period,
            });
        }

        // Nodes: connected outputs and inputs, by (component, index of the variable in its
        // FMU's ModelVariables): value references are unique only within a type.
        let mut source_of: HashMap<(usize, u32), (usize, u32)> = HashMap::new();
        // The end of each connection whose value is not the start's: end = factor * start +
        // offset (an ssc:LinearTransformation, or a conversion between units).
        let mut scale_of: HashMap<(usize, u32), (f64, f64)> = HashMap::new();
        let mut map_of: MapOf = HashMap::new();
        let mut outputs: Vec<(usize, u32)> = Vec::new();
        for con in &desc.connections {
            let find = |element: &str, connector: &str, want: &str| -> Result<(usize, u32)> {
                let u = component_index(&components, element).ok_or_else(|| {
                    anyhow!(
                        "{}: connection names unknown component '{element}'",
                        at(con.line)
                    )
                })?;
                let var = components[u]
                    .fmu
                    .description
                    .variable(connector)
                    .ok_or_else(|| {
                        anyhow!(
                            "{}: component '{element}' has no connector '{connector}'",
                            at(con.line)
                        )
                    })?;
                if var.causality != want {
                    let end = if want == "output" { "start" } else { "end" };
                    bail!(
                        "{}: a connection must {end} at an {want}, but '{element}.{connector}' is {}",
                        at(con.line),
                        with_article(var.causality.as_str())
                    );
                }
                if var.type_name == VarType::String {
                    bail!(
                        "{}: '{element}.{connector}' is a String; String connections are not \
                         supported (Real, Integer, Boolean and Enumeration are)",
                        at(con.line)
                    );
                }
                let index = components[u]
                    .fmu
                    .description
                    .variables
                    .iter()
                    .position(|v| std::ptr::eq(v, var))
                    .unwrap();
                Ok((u, index as u32))
            };
            let from = find(&con.start_element, &con.start_connector, "output")?;
            let to = find(&con.end_element, &con.end_connector, "input")?;
            let var_of =
                |(u, i): (usize, u32)| &components[u].fmu.description.variables[i as usize];
            let (a, b) = (var_of(from), var_of(to));
            if a.type_label() != b.type_label() {
                bail!(
                    "{}: '{}.{}' is {} but '{}.{}' is {}: a connection joins variables of one type",
                    at(con.line),
                    con.start_element,
                    con.start_connector,
                    with_article(a.type_label()),
                    con.end_element,
                    con.end_connector,
                    with_article(b.type_label())
                );
            }
            if let Some(m) = &con.mapping {
                let entries = Self::mapping(&desc, &components, con, m, a, b)?;
                map_of.insert(to, entries);
            }
            let scale = if a.type_name == VarType::Real {
                Self::conversion(&desc, &components, con)?
            } else if con.transformation.is_some() {
                bail!(
                    "{}: an ssc:LinearTransformation applies to Real connections; '{}.{}' is {}",
                    at(con.line),
                    con.start_element,
                    con.start_connector,
                    with_article(a.type_label())
                );
            } else {
                (1.0, 0.0)
            };
            if scale != (1.0, 0.0) {
                scale_of.insert(to, scale);
            }
            if source_of.insert(to, from).is_some() {
                bail!(
                    "{}: input '{}.{}' is connected twice",
                    at(con.line),
                    con.end_element,
                    con.end_connector
                );
            }
            if !outputs.contains(&from) {
                outputs.push(from);
            }
        }
        // Inputs neither connected nor given a value keep their start values.
        let mut unconnected = Vec::new();
        for (u, c) in components.iter().zip(&desc.components) {
            let ui = component_index(&components, &u.name).unwrap();
            for (i, v) in u
                .fmu
                .description
                .variables
                .iter()
                .enumerate()
                .filter(|(_, v)| v.causality == "input")
            {
                let bound = c.parameters.iter().any(|(n, _, _)| *n == v.name);
                if !bound && !source_of.contains_key(&(ui, i as u32)) {
                    unconnected.push(format!("{}.{}", u.name, v.name));
                }
            }
        }
        if options.strict && !unconnected.is_empty() {
            bail!(
                "{}: unconnected input(s) {} (--strict): connect them or bind a value in the \
                 component's ParameterBindings",
                desc.file.display(),
                unconnected.join(", ")
            );
        }
        let (plan, delayed) = Self::plan(&components, &source_of, &outputs, options.delay_loops)?;
        let slot_of: HashMap<(usize, u32), usize> =
            outputs.iter().enumerate().map(|(i, o)| (*o, i)).collect();
        // A delayed connection reads a slot of its own, a copy of its output's slot taken
        // at the end of each evaluation.
        let mut delayed_outputs: Vec<(usize, u32)> = Vec::new();
        for (from, _) in &delayed {
            if !delayed_outputs.contains(from) {
                delayed_outputs.push(*from);
            }
        }
        let delayed_slot: HashMap<(usize, u32), usize> = delayed_outputs
            .iter()
            .enumerate()
            .map(|(i, o)| (*o, outputs.len() + i))
            .collect();
        let delayed_inputs: HashSet<(usize, u32)> = delayed.iter().map(|(_, to)| *to).collect();
        let delay_copies: Vec<(usize, usize)> = delayed_outputs
            .iter()
            .map(|o| (slot_of[o], delayed_slot[o]))
            .collect();
        let mut plan: Vec<Action> = plan
            .into_iter()
            .map(|a| match a {
                Action::Get {
                    kind,
                    component,
                    vrs,
                    ..
                } => {
                    let slots = vrs.iter().map(|vr| slot_of[&(component, *vr)]).collect();
                    Action::Get {
                        kind,
                        component,
                        vrs,
                        slots,
                    }
                }
                Action::Set {
                    kind,
                    component,
                    vrs,
                    ..
                } => {
                    let slots = vrs
                        .iter()
                        .map(|vr| {
                            let from = source_of[&(component, *vr)];
                            if delayed_inputs.contains(&(component, *vr)) {
                                delayed_slot[&from]
                            } else {
                                slot_of[&from]
                            }
                        })
                        .collect();
                    let last = vec![f64::NAN; vrs.len()];
                    let scale: Vec<(f64, f64)> = vrs
                        .iter()
                        .map(|vr| {
                            scale_of
                                .get(&(component, *vr))
                                .copied()
                                .unwrap_or((1.0, 0.0))
                        })
                        .collect();
                    let scale = scale.iter().any(|s| *s != (1.0, 0.0)).then_some(scale);
                    Action::Set {
                        kind,
                        component,
                        vrs,
                        slots,
                        last,
                        scale,
                        maps: Vec::new(),
                    }
                }
            })
            .collect();

        let mut record = Vec::new();
        let mut record_names = Vec::new();
        match &options.record {
            Some(names) => {
                for full in names {
                    // The longest component name before a dot: components of nested systems
                    // have dotted names, and so may variables.
                    let (c, _) = full
                        .split_once('.')
                        .ok_or_else(|| anyhow!("record '{full}': write component.variable"))?;
                    let (u, c, v) = components
                        .iter()
                        .enumerate()
                        .filter(|(_, k)| {
                            full.len() > k.name.len() + 1
                                && full.starts_with(&k.name)
                                && full.as_bytes()[k.name.len()] == b'.'
                        })
                        .max_by_key(|(_, k)| k.name.len())
                        .map(|(u, k)| (u, k.name.as_str(), &full[k.name.len() + 1..]))
                        .ok_or_else(|| anyhow!("record '{full}': no component '{c}'"))?;
                    let md = &components[u].fmu.description;
                    let index = md
                        .variables
                        .iter()
                        .position(|x| x.name == v)
                        .ok_or_else(|| {
                            anyhow!("record '{full}': component '{c}' has no variable '{v}'")
                        })?;
                    if md.variables[index].type_name == VarType::String {
                        bail!(
                            "record '{full}': a String is not recorded (the recorded rows are \
                             numbers: Real, Integer, Boolean as 0/1, Enumeration)"
                        );
                    }
                    record.push((u, index as u32));
                    record_names.push(full.clone());
                }
            }
            None => {
                for (u, component) in components.iter().enumerate() {
                    for (i, v) in component
                        .fmu
                        .description
                        .variables
                        .iter()
                        .enumerate()
                        .filter(|(_, v)| v.causality == "output" && v.type_name != VarType::String)
                    {
                        record.push((u, i as u32));
                        record_names.push(format!("{}.{}", component.name, v.name));
                    }
                }
            }
        }
        // A recorded variable rides on a Get of the plan where one reads its component after
        // every input it depends on is set: no FMI call of its own at each point.
        let mut slot_count = outputs.len() + delayed_outputs.len();
        let mut record_slots = Vec::with_capacity(record.len());
        let mut record_gets: Vec<(usize, Vec<u32>, Vec<usize>)> = Vec::new();
        for (u, vr) in record {
            if let Some(&s) = slot_of.get(&(u, vr)) {
                record_slots.push(s);
                continue;
            }
            let s = slot_count;
            slot_count += 1;
            record_slots.push(s);
            match Self::settled_get(&mut plan, &components[u], u, vr) {
                Some(Action::Get { vrs, slots, .. }) => {
                    vrs.push(vr);
                    slots.push(s);
                }
                _ => match record_gets.last_mut() {
                    Some((last, vrs, slots)) if *last == u => {
                        vrs.push(vr);
                        slots.push(s);
                    }
                    _ => record_gets.push((u, vec![vr], vec![s])),
                },
            }
        }
        // From variable indices to batches of value references of one type each.
        let plan: Vec<Action> = plan
            .into_iter()
            .flat_map(|a| typed(&components, a, &map_of))
            .collect();
        let record_gets: Vec<RecordGet> = record_gets
            .into_iter()
            .flat_map(|(u, indices, slots)| {
                by_type(&components[u], &indices, &slots)
                    .into_iter()
                    .map(move |(kind, vrs, slots, _)| (u, kind, vrs, slots))
            })
            .collect();
        // The outputs of delayed connections are read once in Initialization Mode, so their
        // inputs start from the FMUs' initial outputs.
        let mut delayed_names = Vec::new();
        let mut seed_gets: Vec<RecordGet> = Vec::new();
        for &(u, index) in &delayed_outputs {
            let var = &components[u].fmu.description.variables[index as usize];
            delayed_names.push(format!("{}.{}", components[u].name, var.name));
            let slot = delayed_slot[&(u, index)];
            for (kind, vrs, slots, _) in by_type(&components[u], &[index], &[slot]) {
                seed_gets.push((u, kind, vrs, slots));
            }
        }
        let periods: Vec<f64> = components.iter().map(|u| u.period).collect();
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
        } else {
            bail!(
                "no communication step: give --step, a step annotation in the system file, or \
                 FMUs with a DefaultExperiment stepSize"
            );
        };
        let (start_time, stop_time) = Self::check_times(&desc, &options, step, &step_is)?;
        let (full_steps, last_step) =
            Self::last_step(&components, start_time, stop_time, step, &step_is)?;
        let width = record_slots.len() + 1;
        Ok(Simulation {
            slots: vec![0.0; slot_count],
            batch: vec![0.0; slot_count + source_of.len()],
            desc,
            components,
            plan,
            record_slots,
            record_gets,
            record_names,
            unconnected,
            delayed: delayed_names,
            seed_gets,
            delay_copies,
            stopped: None,
            row: Vec::with_capacity(width),
            step,
            full_steps,
            last_step,
            start_time,
            stop_time,
            options,
            _unpacked: None,
            _polling: Polling::new(),
        })
    }

    /// The communication points after the start: the run samples `n + 1` instants.
    pub fn steps(&self) -> u64 {
        self.full_steps + u64::from(self.last_step.is_some())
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
                )?,
                Action::Set {
                    kind,
                    component,
                    vrs,
                    slots,
                    last,
                    scale,
                    maps,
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
        }
        Ok(())
    }

    fn sample(&mut self, t: f64, sink: &mut dyn RowSink) -> Result<()> {
        for (component, kind, vrs, slots) in &self.record_gets {
            read_into_slots(
                &mut self.components[*component],
                *kind,
                vrs,
                slots,
                &mut self.batch,
                &mut self.slots,
            )?;
        }
        self.row.clear();
        self.row.push(t);
        self.row
            .extend(self.record_slots.iter().map(|&s| self.slots[s]));
        sink.row(&self.row)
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
        for (component, kind, vrs, slots) in &self.seed_gets {
            read_into_slots(
                &mut self.components[*component],
                *kind,
                vrs,
                slots,
                &mut self.batch,
                &mut self.slots,
            )?;
        }
        self.evaluate()?;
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
            self.evaluate()?;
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

impl Simulation {
    /// The (source, target) values of a connection's mapping transformation, checked
    /// against the type of its ends; Enumeration items by name in each end's type.
    fn mapping(
        desc: &SystemDesc,
        components: &[Component],
        con: &ssd::ConnectionDesc,
        m: &ssd::MappingDesc,
        from: &crate::importer::description::ScalarVariable,
        to: &crate::importer::description::ScalarVariable,
    ) -> Result<Vec<(f64, f64)>> {
        let at = format!("{}:{}", desc.file.display(), m.line);
        if m.kind != from.type_label() {
            bail!(
                "{at}: ssc:{}MappingTransformation on a connection of {} variables",
                m.kind,
                from.type_label()
            );
        }
        let md = |element: &str| {
            component_index(components, element).map(|u| &components[u].fmu.description)
        };
        let value = |text: &str,
                     var: &crate::importer::description::ScalarVariable,
                     element: &str|
         -> Result<f64> {
            let v = match m.kind.as_str() {
                "Integer" => text.trim().parse::<i32>().ok(),
                "Boolean" => match text.trim() {
                    "true" | "1" => Some(1),
                    "false" | "0" => Some(0),
                    _ => None,
                },
                _ => md(element).and_then(|d| d.enumeration_value(var, text.trim())),
            };
            v.map(f64::from).ok_or_else(|| {
                anyhow!(
                    "{at}: map entry value '{text}' is not {} of '{element}.{}'",
                    if m.kind == "Enumeration" {
                        "an item of the type"
                    } else {
                        "a valid value"
                    },
                    var.name
                )
            })
        };
        m.entries
            .iter()
            .map(|(s, t)| {
                Ok((
                    value(s, from, &con.start_element)?,
                    value(t, to, &con.end_element)?,
                ))
            })
            .collect()
    }

    /// What a connection does to its value: (factor, offset) from its LinearTransformation,
    /// else from the units of its two ends (the SSD connector's unit, else the FMU
    /// variable's), converted through the system's `ssd:Units` unless suppressed. Units of
    /// other base units are refused by name.
    fn conversion(
        desc: &SystemDesc,
        components: &[Component],
        con: &ssd::ConnectionDesc,
    ) -> Result<(f64, f64)> {
        if let Some(t) = con.transformation {
            return Ok(t);
        }
        if con.suppress_unit_conversion {
            return Ok((1.0, 0.0));
        }
        // The unit, and whether the system file declares it (else the FMU does).
        let unit = |element: &str, connector: &str| -> Option<(String, bool)> {
            let declared = desc
                .components
                .iter()
                .find(|c| c.name == element)
                .and_then(|c| c.connectors.iter().find(|k| k.name == connector))
                .and_then(|k| k.unit.clone());
            match declared {
                Some(d) => Some((d, true)),
                None => {
                    let u = component_index(components, element)?;
                    let var = components[u].fmu.description.variable(connector)?;
                    var.unit.clone().map(|d| (d, false))
                }
            }
        };
        let (Some((from, from_ssd)), Some((to, to_ssd))) = (
            unit(&con.start_element, &con.start_connector),
            unit(&con.end_element, &con.end_connector),
        ) else {
            return Ok((1.0, 0.0));
        };
        if from == to {
            return Ok((1.0, 0.0));
        }
        let known = |name: &str| desc.units.iter().any(|u| u.name == name);
        // Units only the FMUs name, and the system does not define, are taken as they are.
        if !(from_ssd || to_ssd || known(&from) && known(&to)) {
            return Ok((1.0, 0.0));
        }
        let at = format!("{}:{}", desc.file.display(), con.line);
        let ends = format!(
            "'{}.{}' [{from}] -> '{}.{}' [{to}]",
            con.start_element, con.start_connector, con.end_element, con.end_connector
        );
        let defined = |name: &str| {
            desc.units.iter().find(|u| u.name == name).ok_or_else(|| {
                anyhow!(
                    "{at}: {ends}: unit '{name}' is not defined in the system's ssd:Units, so \
                     it cannot be converted"
                )
            })
        };
        let (a, b) = (defined(&from)?, defined(&to)?);
        if a.exponents != b.exponents {
            bail!(
                "{at}: {ends}: the units '{from}' and '{to}' are incompatible (other base units)"
            );
        }
        // SI = f_a x + o_a = f_b y + o_b.
        Ok((a.factor / b.factor, (a.offset - b.offset) / b.factor))
    }
}

fn with_article(word: &str) -> String {
    let article = if word.starts_with(['a', 'e', 'i', 'o', 'u', 'A', 'E', 'I', 'O', 'U']) {
        "an"
    } else {
        "a"
    };
    format!("{article} {word}")
}
