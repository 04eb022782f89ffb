//! Reading an SSP 1.0 system: `SystemStructure.ssd` with its components, connectors,
//! connections, parameter bindings and default experiment. Errors name the file and line.
//!
//! The file is read with its XML namespaces: only elements of the SSP namespaces (ssd, ssc,
//! ssv, ssm, ssb) are structure. An element of any other namespace is skipped with
//! everything inside it, and so is an `ssc:Annotation` of a type the master does not read;
//! the annotations it reads are the communication step of OSP
//! (`com.opensimulationplatform`: `FixedStepAlgorithm baseStepSize`) and of OMSimulator
//! (`org.openmodelica`: `FixedStepMaster stepSize`).
//!
//! The file must be well-formed XML to its end: a file cut short (its root element not
//! closed) is refused, not read as far as it goes. Times and steps must be finite and not
//! negative, the stop after the start, the step positive; Real parameter values finite.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::params::*;
use super::tree::*;

#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
    /// An `ssv:Enumeration` value: the name of an item of the variable's Enumeration type.
    Enumeration(String),
}

/// A bound parameter value: the name the component sees, the value, the line that binds
/// it and the unit an `ssv:Real` gives it in (`unit=`), converted to the variable's unit
/// when the system is checked.
pub type BoundValue = (String, ParamValue, usize, Option<String>);

#[derive(Clone, Debug, PartialEq)]
pub struct ConnectorDesc {
    pub name: String,
    pub kind: String,
    pub type_name: Option<String>,
    /// The unit of a Real connector (`ssc:Real unit=`).
    pub unit: Option<String>,
    pub line: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ComponentDesc {
    pub name: String,
    pub source: String,
    /// SSP's `implementation`: `any` (also when absent), `CoSimulation` or
    /// `ModelExchange`, as written.
    pub implementation: Option<String>,
    pub connectors: Vec<ConnectorDesc>,
    pub parameters: Vec<BoundValue>,
    pub line: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ConnectionDesc {
    pub start_element: String,
    pub start_connector: String,
    pub end_element: String,
    pub end_connector: String,
    /// `ssc:LinearTransformation`: the end gets factor * start + offset (no unit conversion
    /// then: the transformation is the conversion).
    pub transformation: Option<(f64, f64)>,
    /// `suppressUnitConversion="true"`.
    pub suppress_unit_conversion: bool,
    /// An Integer, Boolean or Enumeration mapping transformation.
    pub mapping: Option<MappingDesc>,
    pub line: usize,
}

/// `ssc:IntegerMappingTransformation`, `ssc:BooleanMappingTransformation` or
/// `ssc:EnumerationMappingTransformation`: its kind ("Integer", "Boolean", "Enumeration")
/// and its `ssc:MapEntry` source and target values, as written; values without an entry
/// pass unchanged.
#[derive(Clone, Debug, PartialEq)]
pub struct MappingDesc {
    pub kind: String,
    pub entries: Vec<(String, String)>,
    pub line: usize,
}

/// A unit of `ssd:Units`: the exponents of its SI base units (kg, m, s, A, K, mol, cd,
/// rad) and its factor and offset: value in SI = factor * value + offset.
#[derive(Clone, Debug, PartialEq)]
pub struct UnitDesc {
    pub name: String,
    pub exponents: [i32; 8],
    pub factor: f64,
    pub offset: f64,
    pub line: usize,
}

/// The base units of `ssc:BaseUnit`, in `UnitDesc::exponents` order.
pub const BASE_UNITS: [&str; 8] = ["kg", "m", "s", "A", "K", "mol", "cd", "rad"];

#[derive(Clone, Debug, Default, PartialEq)]
pub struct SystemDesc {
    pub name: String,
    pub file: PathBuf,
    /// The parameter files (`.ssv`, `.ssm`) its bindings read.
    pub parameter_files: Vec<PathBuf>,
    pub components: Vec<ComponentDesc>,
    pub connections: Vec<ConnectionDesc>,
    /// The units the system defines (`ssd:Units`).
    pub units: Vec<UnitDesc>,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    /// A fixed step from an annotation (OSP `FixedStepAlgorithm baseStepSize`, OMSimulator
    /// `FixedStepMaster stepSize`).
    pub step_size: Option<f64>,
    /// Which annotation attribute gave `step_size`, for messages.
    pub step_from: String,
    /// The model-exchange solver's relative tolerance from an annotation (OMSimulator's
    /// `SimulationInformation/VariableStepSolver relativeTolerance`).
    pub relative_tolerance: Option<f64>,
    /// The lines of `DefaultExperiment` and of the step's annotation (0: absent), for errors.
    pub experiment_line: usize,
    pub step_line: usize,
}

/// The step annotations among the `ssd:Annotations` of `node`: (value, what gave it, line);
/// the tolerance ones (OMSimulator's `VariableStepSolver relativeTolerance`) apart, with
/// `tolerance` in what gave them.
fn step_annotations(
    node: &Node,
    at: &dyn Fn(usize) -> String,
    found: &mut Vec<(f64, String, usize)>,
) -> Result<(), String> {
    fn walk(
        n: &Node,
        kind: &str,
        at: &dyn Fn(usize) -> String,
        found: &mut Vec<(f64, String, usize)>,
    ) -> Result<(), String> {
        let key = match (kind, n.name.as_str()) {
            ("com.opensimulationplatform", "FixedStepAlgorithm") => Some("baseStepSize"),
            ("org.openmodelica", "FixedStepMaster") => Some("stepSize"),
            ("org.openmodelica", "VariableStepSolver") => Some(TOLERANCE),
            _ => None,
        };
        if let Some(key) = key
            && let Some(h) = time_attr(n, key, at)?
        {
            if h == 0.0 {
                return Err(format!("{}: {key} must be positive", at(n.line)));
            }
            found.push((h, format!("{} {key}", n.name), n.line));
        }
        n.children.iter().try_for_each(|c| walk(c, kind, at, found))
    }
    for a in node.children_in("Annotations", Ns::Ssc, "Annotation") {
        let kind = a.attr("type").unwrap_or_default();
        a.children
            .iter()
            .try_for_each(|c| walk(c, kind, at, found))?;
    }
    Ok(())
}

/// The annotation attribute of a model-exchange tolerance.
const TOLERANCE: &str = "relativeTolerance";

fn component(
    c: &Node,
    at: &dyn Fn(usize) -> String,
    dir: &Within,
) -> Result<ComponentDesc, String> {
    let mut desc = ComponentDesc {
        name: need(c, "name", at)?.to_string(),
        source: need(c, "source", at)?.to_string(),
        implementation: c.attr("implementation").map(str::to_string),
        connectors: Vec::new(),
        parameters: Vec::new(),
        line: c.line,
    };
    for con in c.children_in("Connectors", Ns::Ssd, "Connector") {
        let type_node = con.children.iter().find(|t| {
            t.ns == Ns::Ssc
                && matches!(
                    t.name.as_str(),
                    "Real" | "Integer" | "Boolean" | "String" | "Enumeration" | "Binary"
                )
        });
        desc.connectors.push(ConnectorDesc {
            name: need(con, "name", at)?.to_string(),
            kind: need(con, "kind", at)?.to_string(),
            type_name: type_node.map(|t| t.name.clone()),
            unit: type_node.and_then(|t| t.attr("unit")).map(str::to_string),
            line: con.line,
        });
    }
    for binding in c.children_in("ParameterBindings", Ns::Ssd, "ParameterBinding") {
        desc.parameters.extend(binding_values(binding, at, dir)?);
    }
    Ok(desc)
}

/// The values of one `ssd:ParameterBinding` (a `source=` file, then its inline sets), named
/// as the bound element sees them: renamed by its `ssd:ParameterMapping`, and every name no
/// mapping entry renamed with the binding's `prefix` in front (SSP 1.0: the prefix is
/// prepended to the names of the parameter source to form the element's names).
fn binding_values(
    binding: &Node,
    at: &dyn Fn(usize) -> String,
    dir: &Within,
) -> Result<Vec<BoundValue>, String> {
    let mut values = Vec::new();
    let mut mapped = Vec::new();
    if let Some(source) = binding.attr("source") {
        // A parameter file beside the system file: its errors name it and its lines;
        // later errors name the binding's line.
        let (set, file_at) = read_file(dir, source, "ParameterSet", Ns::Ssv, binding, at)?;
        parameter_set(&set, &file_at, &mut values)?;
        for v in &mut values {
            v.2 = binding.line;
        }
    }
    let sets = binding
        .children
        .iter()
        .filter(|v| v.is(Ns::Ssd, "ParameterValues"))
        .flat_map(|v| v.children.iter())
        .filter(|s| s.is(Ns::Ssv, "ParameterSet"));
    for set in sets {
        parameter_set(set, at, &mut values)?;
    }
    if let Some(m) = binding
        .children
        .iter()
        .find(|m| m.is(Ns::Ssd, "ParameterMapping"))
    {
        let file;
        let (mapping, map_at): (&Node, Box<dyn Fn(usize) -> String>) =
            if let Some(source) = m.attr("source") {
                let (node, file_at) = read_file(dir, source, "ParameterMapping", Ns::Ssm, m, at)?;
                file = node;
                (&file, Box::new(file_at))
            } else {
                let inline = m
                    .children
                    .iter()
                    .find(|n| n.is(Ns::Ssm, "ParameterMapping"))
                    .ok_or_else(|| {
                        format!(
                            "{}: ssd:ParameterMapping has neither source= nor an \
                             ssm:ParameterMapping",
                            at(m.line)
                        )
                    })?;
                (inline, Box::new(at))
            };
        mapped = apply_mapping(mapping, &*map_at, &mut values)?;
    }
    if let Some(prefix) = binding.attr("prefix") {
        for (i, (name, ..)) in values.iter_mut().enumerate() {
            if !mapped.get(i).copied().unwrap_or(false) {
                *name = format!("{prefix}{name}");
            }
        }
    }
    Ok(values)
}

/// An end of a connection: a component's connector, or a system's own connector (the
/// system by its qualified prefix: "" for the root, "sub." for a nested system `sub`).
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
enum End {
    Component(String, String),
    System(String, String),
}

/// A connection as written in one system, its ends qualified.
struct RawConnection {
    from: End,
    to: End,
    transformation: Option<(f64, f64)>,
    mapping: Option<MappingDesc>,
    suppress: bool,
    line: usize,
}

/// How many systems deep a system may nest others: far beyond any system made by hand or
/// by a tool, and far below what the threads' stacks (a sweep's workers' too) can hold.
pub const MAX_SYSTEM_DEPTH: usize = 64;

/// The components and connections of `system` and of the systems nested in it (`depth`
/// levels below the root), named with their systems' names as prefixes (`sub.b` for
/// component `b` of nested system `sub`).
fn collect(
    system: &Node,
    prefix: &str,
    depth: usize,
    at: &dyn Fn(usize) -> String,
    dir: &Within,
    components: &mut Vec<ComponentDesc>,
    raw: &mut Vec<RawConnection>,
) -> Result<(), String> {
    let first = components.len();
    let mut nested = Vec::new();
    for e in system
        .children
        .iter()
        .filter(|w| w.is(Ns::Ssd, "Elements"))
        .flat_map(|w| w.children.iter())
    {
        if e.is(Ns::Ssd, "Component") {
            refuse_unsupported_type(e, at)?;
            let mut c = component(e, at, dir)?;
            c.name = format!("{prefix}{}", c.name);
            components.push(c);
        } else if e.is(Ns::Ssd, "System") {
            let name = need(e, "name", at)?;
            if depth >= MAX_SYSTEM_DEPTH {
                return Err(format!(
                    "{}: system '{}' is nested more than {MAX_SYSTEM_DEPTH} systems deep, the \
                     bound of the master",
                    at(e.line),
                    crate::quote::clip(name)
                ));
            }
            nested.push(name.to_string());
            let inner = format!("{prefix}{name}.");
            collect(e, &inner, depth + 1, at, dir, components, raw)?;
        }
    }
    system_bindings(system, prefix, at, dir, &mut components[first..])?;
    let system_name = system.attr("name").unwrap_or_default();
    // A system's own connectors, and those of the systems nested in it, by name.
    let declared = |s: &Node| -> Vec<String> {
        s.children_in("Connectors", Ns::Ssd, "Connector")
            .filter_map(|k| k.attr("name").map(str::to_string))
            .collect()
    };
    let own = declared(system);
    let inner: HashMap<&str, Vec<String>> = system
        .children
        .iter()
        .filter(|w| w.is(Ns::Ssd, "Elements"))
        .flat_map(|w| w.children.iter())
        .filter(|e| e.is(Ns::Ssd, "System"))
        .filter_map(|e| Some((e.attr("name")?, declared(e))))
        .collect();
    // A system connector that the system does not declare is refused by name: the
    // connection would otherwise lead nowhere, or to a connector of another name.
    let end = |element: Option<&str>, connector: &str, line: usize| {
        let undeclared = |of: &str| {
            Err(format!(
                "{}: the connection names connector '{}' of system '{}', which that system \
                 does not declare in its ssd:Connectors",
                at(line),
                crate::quote::clip(connector),
                crate::quote::clip(of)
            ))
        };
        match element {
            None | Some("") if !own.iter().any(|k| k == connector) => undeclared(system_name),
            None | Some("") => Ok(End::System(prefix.to_string(), connector.to_string())),
            Some(e) if nested.iter().any(|n| n == e) => {
                if !inner
                    .get(e)
                    .is_some_and(|ks| ks.iter().any(|k| k == connector))
                {
                    return undeclared(e);
                }
                Ok(End::System(format!("{prefix}{e}."), connector.to_string()))
            }
            Some(e) => Ok(End::Component(
                format!("{prefix}{e}"),
                connector.to_string(),
            )),
        }
    };
    for con in system.children_in("Connections", Ns::Ssd, "Connection") {
        let t = transformations(con, at)?;
        raw.push(RawConnection {
            from: end(
                con.attr("startElement"),
                need(con, "startConnector", at)?,
                con.line,
            )?,
            to: end(
                con.attr("endElement"),
                need(con, "endConnector", at)?,
                con.line,
            )?,
            transformation: t.linear,
            mapping: t.mapping,
            suppress: con.attr("suppressUnitConversion") == Some("true"),
            line: con.line,
        });
    }
    Ok(())
}

/// The type of component the master runs: an FMU (`application/x-fmu-sharedlibrary`, the
/// default). An SSD used as a component (`application/x-ssp-definition`) or an SSP package
/// (`application/x-ssp-package`) is refused by name and type, before its source is read.
fn refuse_unsupported_type(c: &Node, at: &dyn Fn(usize) -> String) -> Result<(), String> {
    let kind = c.attr("type").unwrap_or("application/x-fmu-sharedlibrary");
    if kind == "application/x-fmu-sharedlibrary" {
        return Ok(());
    }
    let name = crate::quote::clip(c.attr("name").unwrap_or_default());
    let hint = match kind {
        "application/x-ssp-definition" | "application/x-ssp-package" => {
            ": the master runs FMU components only; write that system as an ssd:System \
             nested in this one"
        }
        _ => ": the master runs FMU components only (application/x-fmu-sharedlibrary)",
    };
    Err(format!(
        "{}: component '{name}' is of type {}{hint}",
        at(c.line),
        crate::quote::clip(kind)
    ))
}

/// The parameter bindings of `system` itself, given to its `components` (those of the
/// system and of its nested systems). A system's bindings name `element.variable` relative
/// to the system (the prefix in front, e.g. "robot." for a set of the component robot's own
/// names); they come after the components' own bindings, so the enclosing system's value
/// is the one set.
fn system_bindings(
    system: &Node,
    prefix: &str,
    at: &dyn Fn(usize) -> String,
    dir: &Within,
    components: &mut [ComponentDesc],
) -> Result<(), String> {
    for binding in system.children_in("ParameterBindings", Ns::Ssd, "ParameterBinding") {
        for (name, value, line, unit) in binding_values(binding, at, dir)? {
            let full = format!("{prefix}{name}");
            let owner = components
                .iter_mut()
                .filter(|c| {
                    full.len() > c.name.len() + 1 && full.starts_with(&format!("{}.", c.name))
                })
                .max_by_key(|c| c.name.len());
            let Some(owner) = owner else {
                let via = binding
                    .attr("prefix")
                    .map(|p| format!(" (ParameterBinding prefix=\"{p}\")"))
                    .unwrap_or_default();
                return Err(format!(
                    "{}: parameter '{full}'{via} of system '{}' names no component of it \
                     (a system's parameter is element.variable)",
                    at(line),
                    need(system, "name", at)?
                ));
            };
            let variable = full[owner.name.len() + 1..].to_string();
            owner.parameters.push((variable, value, line, unit));
        }
    }
    Ok(())
}

/// The transformations of a connection (either may be absent).
#[derive(Default)]
struct Transformations {
    linear: Option<(f64, f64)>,
    mapping: Option<MappingDesc>,
}

/// The last `ssc:LinearTransformation` and the last mapping transformation among the
/// children of `con`.
fn transformations(con: &Node, at: &dyn Fn(usize) -> String) -> Result<Transformations, String> {
    let mut found = Transformations::default();
    for t in con.children.iter().filter(|t| t.ns == Ns::Ssc) {
        match t.name.as_str() {
            "LinearTransformation" => {
                let factor = real_attr(t, "factor", 1.0, at)?;
                let offset = real_attr(t, "offset", 0.0, at)?;
                found.linear = Some((factor, offset));
            }
            "BooleanMappingTransformation"
            | "IntegerMappingTransformation"
            | "EnumerationMappingTransformation" => found.mapping = Some(mapping_of(t, at)?),
            _ => {}
        }
    }
    Ok(found)
}

/// A mapping transformation with its `ssc:MapEntry` children.
fn mapping_of(t: &Node, at: &dyn Fn(usize) -> String) -> Result<MappingDesc, String> {
    let mut entries = Vec::new();
    for e in t.children.iter().filter(|e| e.is(Ns::Ssc, "MapEntry")) {
        entries.push((
            need(e, "source", at)?.to_string(),
            need(e, "target", at)?.to_string(),
        ));
    }
    Ok(MappingDesc {
        kind: t.name.trim_end_matches("MappingTransformation").to_string(),
        entries,
        line: t.line,
    })
}

/// The connections between components, each traced back through the systems' own
/// connectors to the component output it starts at (transformations composed along the
/// way). A chain that starts at a system connector nothing feeds is left out: its input
/// keeps its start value. Each system connector is traced once (linear in the number of
/// connections, however long the chains).
fn flatten(
    raw: &[RawConnection],
    at: &dyn Fn(usize) -> String,
) -> Result<Vec<ConnectionDesc>, String> {
    // The connections that end at each system connector, so each hop is one lookup.
    let mut feeding_of: HashMap<&End, Vec<&RawConnection>> = HashMap::new();
    for r in raw.iter().filter(|r| matches!(r.to, End::System(..))) {
        feeding_of.entry(&r.to).or_default().push(r);
    }
    let mut traced: HashMap<&End, Traced> = HashMap::new();
    let mut out = Vec::new();
    for c in raw {
        let End::Component(end_element, end_connector) = &c.to else {
            continue;
        };
        let own = Traced {
            start: None,
            transformation: c.transformation,
            mapping: c.mapping.clone(),
            suppress: c.suppress,
        };
        let path = trace(&c.from, &feeding_of, &mut traced, c.line, at)?;
        let whole = path.then(&own, c.line, at)?;
        if let Some((start_element, start_connector)) = whole.start {
            out.push(ConnectionDesc {
                start_element,
                start_connector,
                end_element: end_element.clone(),
                end_connector: end_connector.clone(),
                transformation: whole.transformation,
                suppress_unit_conversion: whole.suppress,
                mapping: whole.mapping,
                line: c.line,
            });
        }
    }
    Ok(out)
}

/// Where the value at an end comes from: the component output a chain of connections
/// starts at (None: a system connector nothing feeds), and what the chain does to it.
#[derive(Clone)]
struct Traced {
    start: Option<(String, String)>,
    transformation: Option<(f64, f64)>,
    mapping: Option<MappingDesc>,
    suppress: bool,
}

impl Traced {
    /// This path followed by `next` (a connection, or a path): value = t_next(t_self(x));
    /// one mapping at most. `line`: the connection that errors name.
    fn then(
        &self,
        next: &Traced,
        line: usize,
        at: &dyn Fn(usize) -> String,
    ) -> Result<Traced, String> {
        let transformation = match (self.transformation, next.transformation) {
            (None, t) | (t, None) => t,
            (Some((f1, o1)), Some((f2, o2))) => Some((f2 * f1, f2 * o1 + o2)),
        };
        let mapping = match (&self.mapping, &next.mapping) {
            (Some(m), Some(_)) => {
                return Err(format!(
                    "{}: two mapping transformations on one path through system connectors \
                     are not supported (the other at line {})",
                    at(line),
                    m.line
                ));
            }
            (m, None) | (None, m) => m.clone(),
        };
        Ok(Traced {
            start: self.start.clone(),
            transformation,
            mapping,
            suppress: self.suppress || next.suppress,
        })
    }
}

/// The path to `end`: followed back hop by hop (no recursion: a chain may be as long as
/// the file) until a component, a traced end or an end nothing feeds, then each end of the
/// chain remembered in `traced`.
fn trace<'a>(
    end: &'a End,
    feeding_of: &HashMap<&'a End, Vec<&'a RawConnection>>,
    traced: &mut HashMap<&'a End, Traced>,
    line: usize,
    at: &dyn Fn(usize) -> String,
) -> Result<Traced, String> {
    let mut chain: Vec<(&End, &RawConnection)> = Vec::new();
    let mut on_chain: std::collections::HashSet<&End> = std::collections::HashSet::new();
    let mut from = end;
    let mut path = loop {
        if let End::Component(e, k) = from {
            break Traced {
                start: Some((e.clone(), k.clone())),
                transformation: None,
                mapping: None,
                suppress: false,
            };
        }
        if let Some(t) = traced.get(from) {
            break t.clone();
        }
        if !on_chain.insert(from) {
            return Err(format!(
                "{}: the connections through system connectors form a cycle",
                at(line)
            ));
        }
        let feeding = feeding_of.get(from).map(Vec::as_slice).unwrap_or_default();
        match feeding {
            [] => {
                break Traced {
                    start: None,
                    transformation: None,
                    mapping: None,
                    suppress: false,
                };
            }
            [f] => {
                chain.push((from, f));
                from = &f.from;
            }
            [f, g, ..] => {
                return Err(format!(
                    "{}: a system connector is connected twice (also at line {})",
                    at(g.line),
                    f.line
                ));
            }
        }
    };
    for (end, f) in chain.into_iter().rev() {
        let hop = Traced {
            start: None,
            transformation: f.transformation,
            mapping: f.mapping.clone(),
            suppress: f.suppress,
        };
        path = path.then(&hop, line, at)?;
        traced.insert(end, path.clone());
    }
    Ok(path)
}

/// The units of `ssd:Units`, each defined once.
fn units(root: &Node, at: &dyn Fn(usize) -> String) -> Result<Vec<UnitDesc>, String> {
    let mut units: Vec<UnitDesc> = Vec::new();
    for node in root.children_in("Units", Ns::Ssc, "Unit") {
        let desc = unit(node, at)?;
        if units.iter().any(|u| u.name == desc.name) {
            return Err(format!(
                "{}: unit '{}' is defined twice",
                at(node.line),
                desc.name
            ));
        }
        units.push(desc);
    }
    Ok(units)
}

/// An `ssc:Unit`; without an `ssc:BaseUnit` it is dimensionless, factor 1, offset 0.
fn unit(unit: &Node, at: &dyn Fn(usize) -> String) -> Result<UnitDesc, String> {
    let mut desc = UnitDesc {
        name: need(unit, "name", at)?.to_string(),
        exponents: [0; 8],
        factor: 1.0,
        offset: 0.0,
        line: unit.line,
    };
    if let Some(base) = unit.children.iter().find(|b| b.is(Ns::Ssc, "BaseUnit")) {
        for (e, key) in desc.exponents.iter_mut().zip(BASE_UNITS) {
            if let Some(v) = base.attr(key) {
                *e = v.trim().parse().map_err(|_| {
                    format!(
                        "{}: {key}=\"{v}\" is not an integer exponent",
                        at(base.line)
                    )
                })?;
            }
        }
        desc.factor = real_attr(base, "factor", 1.0, at)?;
        desc.offset = real_attr(base, "offset", 0.0, at)?;
        if desc.factor == 0.0 {
            return Err(format!("{}: a unit's factor cannot be 0", at(base.line)));
        }
    }
    Ok(desc)
}

impl SystemDesc {
    /// `file:line`, the place an error names.
    pub fn at(&self, line: usize) -> String {
        format!("{}:{line}", self.file.display())
    }

    pub fn parse(xml: &str, file: &Path) -> Result<SystemDesc, String> {
        let dir = file.parent().unwrap_or(Path::new(".")).to_path_buf();
        Self::parse_in(xml, file, &Within::folder(dir, false))
    }

    /// Reads a system whose relative references (parameter files) resolve `within` a
    /// folder; `file` is the name its errors give.
    pub fn parse_in(xml: &str, file: &Path, within: &Within) -> Result<SystemDesc, String> {
        let root = read_tree(xml, file, "SystemStructureDescription", Ns::Ssd)?;
        let at = |line: usize| format!("{}:{line}", file.display());
        let mut sys = SystemDesc {
            name: root.attr("name").unwrap_or_default().to_string(),
            file: file.to_path_buf(),
            ..Default::default()
        };
        let mut systems = root.children.iter().filter(|c| c.is(Ns::Ssd, "System"));
        let system = systems
            .next()
            .ok_or_else(|| format!("{}: the file has no <ssd:System>", at(root.line)))?;
        if let Some(s) = systems.next() {
            return Err(format!("{}: a second <ssd:System>", at(s.line)));
        }
        let mut raw = Vec::new();
        collect(system, "", 0, &at, within, &mut sys.components, &mut raw)?;
        sys.connections = flatten(&raw, &at)?;
        sys.parameter_files = within.read.take();
        sys.units = units(&root, &at)?;
        sys.experiment(&root, system, &at)?;
        if sys.components.is_empty() {
            return Err(format!("{}: the system has no components", file.display()));
        }
        Ok(sys)
    }

    /// The `ssd:DefaultExperiment` of `root`, and the step of the annotations on `root`,
    /// on `system` and on the experiment: where several give one, they must agree.
    fn experiment(
        &mut self,
        root: &Node,
        system: &Node,
        at: &dyn Fn(usize) -> String,
    ) -> Result<(), String> {
        let mut steps = Vec::new();
        step_annotations(root, at, &mut steps)?;
        step_annotations(system, at, &mut steps)?;
        if let Some(exp) = root
            .children
            .iter()
            .find(|c| c.is(Ns::Ssd, "DefaultExperiment"))
        {
            self.start_time = time_attr(exp, "startTime", at)?.unwrap_or(0.0);
            self.stop_time = time_attr(exp, "stopTime", at)?;
            self.experiment_line = exp.line;
            if let Some(stop) = self.stop_time
                && stop <= self.start_time
            {
                return Err(format!(
                    "{}: stopTime {stop} is not after startTime {}",
                    at(exp.line),
                    self.start_time
                ));
            }
            step_annotations(exp, at, &mut steps)?;
        }
        let (tolerances, steps): (Vec<_>, Vec<_>) = steps
            .into_iter()
            .partition(|(_, from, _)| from.ends_with(TOLERANCE));
        self.relative_tolerance = tolerances.first().map(|(r, _, _)| *r);
        if let Some((h, from, line)) = steps.first() {
            if let Some((other, from2, line2)) = steps.iter().find(|(x, _, _)| x != h) {
                return Err(format!(
                    "{}: {from2} {other} disagrees with {from} {h} at line {line}",
                    at(*line2)
                ));
            }
            self.step_size = Some(*h);
            self.step_from = from.clone();
            self.step_line = *line;
        }
        Ok(())
    }
}
