//! The modelDescription.xml, the GUID and the documentation page, all derived from a
//! model's `ModelInfo` and variable table, plus the checks that keep a table legal.
//!
//! Model exchange is derived from the same table: the derivative rows give the states
//! (`derivative=`), `ModelStructure/Derivatives` and their `InitialUnknowns`, the
//! nominals give `nominal=`, and the model's event-indicator names give
//! `numberOfEventIndicators`. All of it is written for a model whose
//! `supports_model_exchange()` is true (every FMU of the project); for another the
//! description is the co-simulation one alone.

use std::collections::{HashMap, HashSet};
use std::io::Cursor;

use quick_xml::Writer;
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};

use super::instance::LOG_CATEGORIES;
use super::model::{
    AUTHOR, COPYRIGHT, Causality, GENERATION_TOOL, Initial, LICENSE, Model, Start, VarType,
    Variability, Variable,
};

/// A unit an importer may show a value in instead of its unit; FMI 2.0 (fmi2Unit.xsd):
/// `DisplayUnit_value = factor * Unit_value + offset`.
pub struct DisplayUnit {
    pub name: &'static str,
    pub factor: f64,
    pub offset: f64,
}

/// A unit a variable may name: its SI base-unit exponents (kg, m, s, A, rad) and the
/// display units an importer may offer for it.
pub struct UnitDef {
    pub name: &'static str,
    pub exponents: [i32; 5],
    pub display: &'static [DisplayUnit],
}

const fn unit(name: &'static str, exponents: [i32; 5]) -> UnitDef {
    UnitDef {
        name,
        exponents,
        display: &[],
    }
}

const fn scaled(name: &'static str, factor: f64) -> DisplayUnit {
    DisplayUnit {
        name,
        factor,
        offset: 0.0,
    }
}

/// Degrees per radian; a revolution per minute is 2 pi rad per 60 s.
const DEG: f64 = 180.0 / std::f64::consts::PI;
const RPM: f64 = 60.0 / (2.0 * std::f64::consts::PI);

/// Every unit a variable may name, with its display units: deg for angles, rpm (wheel
/// speeds) and deg/s (the body's turn rate) for rates, mm for the robot's dimensions and
/// distances to the goal, ms for sample periods and time constants.
pub const UNITS: &[UnitDef] = &[
    UnitDef {
        display: &[scaled("mm", 1e3)],
        ..unit("m", [0, 1, 0, 0, 0])
    },
    UnitDef {
        display: &[scaled("ms", 1e3)],
        ..unit("s", [0, 0, 1, 0, 0])
    },
    UnitDef {
        display: &[scaled("deg", DEG)],
        ..unit("rad", [0, 0, 0, 0, 1])
    },
    unit("kg", [1, 0, 0, 0, 0]),
    unit("A", [0, 0, 0, 1, 0]),
    unit("V", [1, 2, -3, -1, 0]),
    unit("Ohm", [1, 2, -3, -2, 0]),
    unit("H", [1, 2, -2, -2, 0]),
    unit("m/s", [0, 1, -1, 0, 0]),
    UnitDef {
        display: &[scaled("rpm", RPM), scaled("deg/s", DEG)],
        ..unit("rad/s", [0, 0, -1, 0, 1])
    },
    unit("N.m", [1, 2, -2, 0, 0]),
    unit("N.m/A", [1, 2, -2, -1, 0]),
    unit("N.m.s/rad", [1, 2, -1, 0, -1]),
    unit("kg.m2", [1, 2, 0, 0, 0]),
    unit("1/s", [0, 0, -1, 0, 0]),
    unit("V.s/rad", [1, 2, -2, -1, -1]),
    unit("V/rad", [1, 2, -3, -1, -1]),
    unit("rad/(s.V)", [-1, -2, 2, 1, 1]),
    UnitDef {
        display: &[scaled("deg/s2", DEG)],
        ..unit("rad/s2", [0, 0, -2, 0, 1])
    },
    unit("m/s2", [0, 1, -2, 0, 0]),
    unit("A/s", [0, 0, -1, 1, 0]),
];

/// The unit table's entry of `name`.
pub fn unit_def(name: &str) -> Option<&'static UnitDef> {
    UNITS.iter().find(|u| u.name == name)
}

/// The namespace of this project's GUIDs (UUID v5 over the description).
const GUID_NAMESPACE: uuid::Uuid = uuid::Uuid::from_u128(0x6d1f_4c2a_8b3e_4f5a_9c7d_2e1b_0a9f_8e7d);

/// The GUID: a UUID v5 of the description written with an empty GUID, so that the
/// same source always gives the same GUID and any change of the interface a new one.
pub fn guid<M: Model>() -> String {
    let xml = write_xml::<M>("");
    format!(
        "{{{}}}",
        uuid::Uuid::new_v5(&GUID_NAMESPACE, xml.as_bytes())
    )
}

pub fn model_description<M: Model>() -> String {
    write_xml::<M>(&guid::<M>())
}

fn number(v: f64) -> String {
    format!("{v}")
}

fn start_text(start: &Start) -> String {
    match start {
        Start::Real(v) => number(*v),
        Start::Integer(v) => v.to_string(),
        Start::Boolean(v) => v.to_string(),
        Start::String(v) => v.to_string(),
    }
}

/// The variables the description declares and an instance dispatches: the table, without
/// its derivative rows for a model without model exchange.
pub fn declared_variables<M: Model>() -> Vec<Variable<M>> {
    variables_for::<M>(M::supports_model_exchange())
}

fn variables_for<M: Model>(me: bool) -> Vec<Variable<M>> {
    M::variables()
        .into_iter()
        .filter(|v| me || v.derivative.is_none())
        .collect()
}

/// The 1-based indices of the variables, as ModelStructure refers to them.
fn indices<M>(vars: &[Variable<M>]) -> HashMap<u32, usize> {
    vars.iter()
        .enumerate()
        .map(|(i, v)| (v.vr, i + 1))
        .collect()
}

/// The value references of the continuous states, in state-vector order.
fn state_refs<M>(vars: &[Variable<M>]) -> Vec<u32> {
    vars.iter()
        .filter_map(|v| v.derivative.map(|d| d.of))
        .collect()
}

/// The variables of ModelStructure/InitialUnknowns, with their dependencies: outputs and
/// calculated parameters, and (model exchange, when the table has derivative rows) the
/// states that are not exact and the derivatives. A derivative's initial value depends
/// on its inputs, on each state it depends on (the state itself when exact, else what
/// the state's initial value is computed from) and on its own `initial_deps`.
pub fn initial_unknowns<M>(vars: &[Variable<M>]) -> Vec<(usize, Vec<usize>)> {
    let index = indices(vars);
    let by_vr: HashMap<u32, &Variable<M>> = vars.iter().map(|v| (v.vr, v)).collect();
    let states = state_refs(vars);
    let calculated = |v: &Variable<M>| {
        v.initial.is_none() || matches!(v.initial, Some(Initial::Approx | Initial::Calculated))
    };
    vars.iter()
        .enumerate()
        .filter(|(_, v)| {
            (v.causality == Causality::Output
                && matches!(v.initial, Some(Initial::Approx | Initial::Calculated)))
                || v.causality == Causality::CalculatedParameter
                || (states.contains(&v.vr) && calculated(v))
                || v.derivative.is_some()
        })
        .map(|(i, v)| {
            let mut refs: Vec<u32> = v
                .feedthrough
                .iter()
                .chain(v.initial_deps)
                .copied()
                .collect();
            for dep in v.derivative.iter().flat_map(|d| d.depends_on) {
                match by_vr.get(dep) {
                    Some(s) if states.contains(dep) && calculated(s) => refs.extend(s.initial_deps),
                    _ => refs.push(*dep),
                }
            }
            let mut deps: Vec<usize> = refs
                .iter()
                .filter_map(|vr| index.get(vr).copied())
                .collect();
            deps.sort_unstable();
            deps.dedup();
            (i + 1, deps)
        })
        .collect()
}

struct Xml(Writer<Cursor<Vec<u8>>>);

impl Xml {
    fn open(&mut self, name: &str, attrs: &[(&str, String)]) {
        let el = BytesStart::new(name).with_attributes(attrs.iter().map(|(k, v)| (*k, v.as_str())));
        self.0
            .write_event(Event::Start(el))
            .expect("write to memory");
    }
    fn empty(&mut self, name: &str, attrs: &[(&str, String)]) {
        let el = BytesStart::new(name).with_attributes(attrs.iter().map(|(k, v)| (*k, v.as_str())));
        self.0
            .write_event(Event::Empty(el))
            .expect("write to memory");
    }
    fn close(&mut self, name: &str) {
        self.0
            .write_event(Event::End(BytesEnd::new(name)))
            .expect("write to memory");
    }
}

fn write_xml<M: Model>(guid: &str) -> String {
    write_description::<M>(guid, M::supports_model_exchange())
}

fn write_description<M: Model>(guid: &str, me: bool) -> String {
    let info = M::info();
    let vars = variables_for::<M>(me);
    let event_indicators = if me {
        M::event_indicator_names().len()
    } else {
        0
    };
    let mut w = Xml(Writer::new_with_indent(Cursor::new(Vec::new()), b' ', 2));
    w.0.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))
        .expect("write to memory");
    w.open(
        "fmiModelDescription",
        &[
            ("fmiVersion", "2.0".into()),
            ("modelName", info.model_name.into()),
            ("guid", guid.into()),
            ("description", info.description.into()),
            ("author", AUTHOR.into()),
            ("version", info.version.into()),
            ("copyright", COPYRIGHT.into()),
            ("license", LICENSE.into()),
            ("generationTool", GENERATION_TOOL.into()),
            ("generationDateAndTime", info.generation_date.into()),
            ("variableNamingConvention", "flat".into()),
            ("numberOfEventIndicators", event_indicators.to_string()),
        ],
    );
    let t = "true".to_string();
    let f = "false".to_string();
    if me {
        w.empty(
            "ModelExchange",
            &[
                ("modelIdentifier", info.model_identifier.into()),
                ("needsExecutionTool", f.clone()),
                // fmi2CompletedIntegratorStep neither changes the model nor asks for events.
                ("completedIntegratorStepNotNeeded", t.clone()),
                ("canBeInstantiatedOnlyOncePerProcess", f.clone()),
                ("canNotUseMemoryManagementFunctions", t.clone()),
                ("canGetAndSetFMUstate", t.clone()),
                ("canSerializeFMUstate", t.clone()),
                (
                    "providesDirectionalDerivative",
                    M::provides_directional_derivative().to_string(),
                ),
            ],
        );
    }
    w.empty(
        "CoSimulation",
        &[
            ("modelIdentifier", info.model_identifier.into()),
            ("needsExecutionTool", f.clone()),
            ("canHandleVariableCommunicationStepSize", t.clone()),
            ("canInterpolateInputs", f.clone()),
            ("maxOutputDerivativeOrder", "0".into()),
            ("canRunAsynchronuously", f.clone()),
            ("canBeInstantiatedOnlyOncePerProcess", f.clone()),
            ("canNotUseMemoryManagementFunctions", t.clone()),
            ("canGetAndSetFMUstate", t.clone()),
            ("canSerializeFMUstate", t),
            ("providesDirectionalDerivative", f),
        ],
    );
    let used: HashSet<&str> = vars.iter().filter_map(|v| v.unit).collect();
    if !used.is_empty() {
        w.open("UnitDefinitions", &[]);
        for def in UNITS.iter().filter(|u| used.contains(u.name)) {
            w.open("Unit", &[("name", def.name.to_string())]);
            let base: Vec<(&str, String)> = ["kg", "m", "s", "A", "rad"]
                .iter()
                .zip(def.exponents)
                .filter(|(_, e)| *e != 0)
                .map(|(k, e)| (*k, e.to_string()))
                .collect();
            w.empty("BaseUnit", &base);
            // Every display unit of a used unit, so an importer can offer the others too.
            for d in def.display {
                let mut attrs = vec![("name", d.name.to_string()), ("factor", number(d.factor))];
                if d.offset != 0.0 {
                    attrs.push(("offset", number(d.offset)));
                }
                w.empty("DisplayUnit", &attrs);
            }
            w.close("Unit");
        }
        w.close("UnitDefinitions");
    }
    w.open("LogCategories", &[]);
    for (name, description) in LOG_CATEGORIES {
        w.empty(
            "Category",
            &[
                ("name", name.to_string()),
                ("description", description.to_string()),
            ],
        );
    }
    w.close("LogCategories");
    let de = info.default_experiment;
    w.empty(
        "DefaultExperiment",
        &[
            ("startTime", number(de.start_time)),
            ("stopTime", number(de.stop_time)),
            ("tolerance", number(de.tolerance)),
            ("stepSize", number(de.step_size)),
        ],
    );
    let index = indices(&vars);
    w.open("ModelVariables", &[]);
    for (i, v) in vars.iter().enumerate() {
        w.0.write_event(Event::Comment(BytesText::new(&format!(
            " index {} ",
            i + 1
        ))))
        .expect("write to memory");
        let mut attrs = vec![
            ("name", v.name.to_string()),
            ("valueReference", v.vr.to_string()),
        ];
        if !v.description.is_empty() {
            attrs.push(("description", v.description.to_string()));
        }
        attrs.push(("causality", v.causality.as_str().to_string()));
        attrs.push(("variability", v.variability.as_str().to_string()));
        if let Some(initial) = v.initial {
            attrs.push(("initial", initial.as_str().to_string()));
        }
        w.open("ScalarVariable", &attrs);
        let mut type_attrs = Vec::new();
        if let Some(start) = &v.start {
            type_attrs.push(("start", start_text(start)));
        }
        if let Some(unit) = v.unit {
            type_attrs.push(("unit", unit.to_string()));
        }
        if let Some(display) = v.display_unit {
            type_attrs.push(("displayUnit", display.to_string()));
        }
        if let Some(min) = v.min {
            type_attrs.push(("min", number(min)));
        }
        if let Some(max) = v.max {
            type_attrs.push(("max", number(max)));
        }
        if let Some(nominal) = v.nominal.filter(|_| me) {
            type_attrs.push(("nominal", number(nominal)));
        }
        if let Some(i) = v.derivative.and_then(|d| index.get(&d.of)) {
            type_attrs.push(("derivative", i.to_string()));
        }
        w.empty(v.var_type().as_str(), &type_attrs);
        w.close("ScalarVariable");
    }
    w.close("ModelVariables");
    w.open("ModelStructure", &[]);
    let states: Vec<usize> = state_refs(&vars)
        .iter()
        .filter_map(|vr| index.get(vr).copied())
        .collect();
    /// A ModelStructure `Unknown`: the variable's 1-based index and those it depends on.
    fn unknown(w: &mut Xml, index: usize, deps: &[usize]) {
        let list: Vec<String> = deps.iter().map(|d| d.to_string()).collect();
        w.empty(
            "Unknown",
            &[
                ("index", index.to_string()),
                ("dependencies", list.join(" ")),
                ("dependenciesKind", vec!["dependent"; deps.len()].join(" ")),
            ],
        );
    }
    let outputs: Vec<_> = vars
        .iter()
        .enumerate()
        .filter(|(_, v)| v.causality == Causality::Output)
        .collect();
    if !outputs.is_empty() {
        w.open("Outputs", &[]);
        for (i, v) in outputs {
            // In model exchange an output may depend on every state: the table does not
            // say which, so all are declared (over-declaring costs an importer sparsity,
            // never correctness).
            let mut deps: Vec<usize> = v.feedthrough.iter().map(|vr| index[vr]).collect();
            deps.extend(&states);
            deps.sort_unstable();
            deps.dedup();
            unknown(&mut w, i + 1, &deps);
        }
        w.close("Outputs");
    }
    let derivatives: Vec<_> = vars
        .iter()
        .enumerate()
        .filter_map(|(i, v)| v.derivative.map(|d| (i, d)))
        .collect();
    if !derivatives.is_empty() {
        w.open("Derivatives", &[]);
        for (i, d) in derivatives {
            let mut deps: Vec<usize> = d
                .depends_on
                .iter()
                .filter_map(|vr| index.get(vr).copied())
                .collect();
            deps.sort_unstable();
            deps.dedup();
            unknown(&mut w, i + 1, &deps);
        }
        w.close("Derivatives");
    }
    let initial = initial_unknowns(&vars);
    if !initial.is_empty() {
        w.open("InitialUnknowns", &[]);
        for (i, deps) in initial {
            unknown(&mut w, i, &deps);
        }
        w.close("InitialUnknowns");
    }
    w.close("ModelStructure");
    w.close("fmiModelDescription");
    let mut text = String::from_utf8(w.0.into_inner().into_inner()).expect("UTF-8 by construction");
    text.push('\n');
    text
}

/// The problems of a model's declaration; empty when it is legal. The packager refuses a
/// model with problems and the tests run this for every model.
pub fn problems<M: Model>() -> Vec<String> {
    let info = M::info();
    let vars = M::variables();
    let mut out = Vec::new();
    if info.model_identifier.is_empty()
        || !info
            .model_identifier
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '_')
        || info
            .model_identifier
            .starts_with(|c: char| c.is_ascii_digit())
    {
        out.push(format!(
            "modelIdentifier '{}' must be letters, digits and '_', not starting with a digit",
            info.model_identifier
        ));
    }
    let mut names = HashSet::new();
    let mut vrs = HashSet::new();
    let by_vr: HashMap<u32, &Variable<M>> = vars.iter().map(|v| (v.vr, v)).collect();
    let states = state_refs(&vars);
    for v in &vars {
        let n = v.name;
        if !names.insert(n) {
            out.push(format!("variable name '{n}' is declared twice"));
        }
        if v.vr >= 65536 {
            out.push(format!(
                "value reference {} ('{n}') must be below 65536 (the dispatch is a table)",
                v.vr
            ));
        }
        if !vrs.insert(v.vr) {
            out.push(format!("value reference {} ('{n}') is used twice", v.vr));
        }
        use Causality as C;
        use Variability as V;
        let legal_initial: &[Option<Initial>] = match (v.causality, v.variability) {
            (C::Parameter, V::Fixed | V::Tunable) => &[Some(Initial::Exact)],
            (C::CalculatedParameter, V::Fixed | V::Tunable) => {
                &[Some(Initial::Calculated), Some(Initial::Approx)]
            }
            (C::Input, V::Discrete | V::Continuous) => &[None],
            (C::Output, V::Constant) => &[Some(Initial::Exact)],
            (C::Output, V::Discrete | V::Continuous) => &[
                Some(Initial::Exact),
                Some(Initial::Approx),
                Some(Initial::Calculated),
            ],
            (C::Local, V::Constant) => &[Some(Initial::Exact)],
            (C::Local, V::Fixed | V::Tunable) => {
                &[Some(Initial::Calculated), Some(Initial::Approx)]
            }
            (C::Local, V::Discrete | V::Continuous) => &[
                None,
                Some(Initial::Exact),
                Some(Initial::Approx),
                Some(Initial::Calculated),
            ],
            _ => &[],
        };
        if !legal_initial.contains(&v.initial) {
            out.push(format!(
                "'{n}': causality {} with variability {} and initial {:?} is not a legal combination",
                v.causality.as_str(),
                v.variability.as_str(),
                v.initial.map(Initial::as_str)
            ));
        }
        if v.variability == V::Continuous && v.var_type() != VarType::Real {
            out.push(format!("'{n}': only Real variables may be continuous"));
        }
        let needs_start =
            v.causality == C::Input || matches!(v.initial, Some(Initial::Exact | Initial::Approx));
        let start_ok = match (&v.start, v.var_type()) {
            (None, _) => !needs_start,
            (Some(Start::Real(x)), VarType::Real) => x.is_finite() && needs_start,
            (Some(Start::Integer(_)), VarType::Integer) => needs_start,
            (Some(Start::Boolean(_)), VarType::Boolean) => needs_start,
            (Some(Start::String(_)), VarType::String) => needs_start,
            _ => false,
        };
        if !start_ok {
            out.push(format!(
                "'{n}': a start value is {} and must match the type and be finite",
                if needs_start {
                    "required"
                } else {
                    "not allowed"
                }
            ));
        }
        if let Some(unit) = v.unit
            && unit_def(unit).is_none()
        {
            out.push(format!("'{n}': unit '{unit}' is not in the unit table"));
        }
        if let Some(display) = v.display_unit
            && !v
                .unit
                .and_then(unit_def)
                .is_some_and(|u| u.display.iter().any(|d| d.name == display))
        {
            out.push(match v.unit {
                Some(unit) => format!(
                    "'{n}': display unit '{display}' is not declared under its unit '{unit}' \
                     in the unit table"
                ),
                None => format!("'{n}': display unit '{display}' without a unit"),
            });
        }
        if v.unit.is_some() && v.var_type() != VarType::Real {
            out.push(format!("'{n}': only Real variables carry a unit"));
        }
        if let (Some(min), Some(max)) = (v.min, v.max)
            && min > max
        {
            out.push(format!("'{n}': min {min} exceeds max {max}"));
        }
        if let Some(Start::Real(s)) = v.start
            && (v.min.is_some_and(|m| s < m) || v.max.is_some_and(|m| s > m))
        {
            out.push(format!("'{n}': start {s} is outside [min, max]"));
        }
        for dep in v.feedthrough {
            match by_vr.get(dep) {
                Some(d) if d.causality == C::Input => {}
                _ => out.push(format!(
                    "'{n}': feedthrough value reference {dep} is not an input"
                )),
            }
        }
        if !v.feedthrough.is_empty() && v.causality != C::Output {
            out.push(format!("'{n}': only outputs declare feedthrough"));
        }
        for dep in v.initial_deps {
            match by_vr.get(dep) {
                Some(d) if d.initial == Some(Initial::Exact) => {}
                _ => out.push(format!(
                    "'{n}': initial dependency {dep} is not a variable with initial=\"exact\""
                )),
            }
        }
        out.extend(exchange_problems(v, &by_vr, &states));
    }
    let names = M::event_indicator_names();
    for (k, name) in names.iter().enumerate() {
        if name.is_empty() || names[..k].contains(name) {
            out.push(format!(
                "event indicator {k} '{name}' is empty or named twice"
            ));
        }
    }
    out
}

/// The model-exchange rules of one row: a derivative is a continuous local Real of a
/// continuous local or output Real state that no other row differentiates, depending on inputs and
/// states only; a nominal sits on a state and is positive.
fn exchange_problems<M>(
    v: &Variable<M>,
    by_vr: &HashMap<u32, &Variable<M>>,
    states: &[u32],
) -> Vec<String> {
    let n = v.name;
    let mut out = Vec::new();
    if let Some(nominal) = v.nominal
        && !(nominal.is_finite() && nominal > 0.0 && states.contains(&v.vr))
    {
        out.push(format!(
            "'{n}': nominal {nominal} must be positive and finite, on a continuous state"
        ));
    }
    let Some(d) = v.derivative else {
        return out;
    };
    let continuous_real =
        |x: &Variable<M>| x.var_type() == VarType::Real && x.variability == Variability::Continuous;
    if !continuous_real(v) || v.causality != Causality::Local {
        out.push(format!(
            "'{n}': a derivative must be a continuous local Real variable"
        ));
    }
    let state_causality =
        |s: &Variable<M>| matches!(s.causality, Causality::Local | Causality::Output);
    match by_vr.get(&d.of) {
        Some(s) if continuous_real(s) && state_causality(s) && s.derivative.is_none() => {}
        _ => out.push(format!(
            "'{n}': its state {} is not a continuous local or output Real variable",
            d.of
        )),
    }
    if states.iter().filter(|&&s| s == d.of).count() > 1 {
        out.push(format!(
            "'{n}': state {} has more than one derivative",
            d.of
        ));
    }
    for dep in d.depends_on {
        match by_vr.get(dep) {
            Some(x) if x.causality == Causality::Input || states.contains(dep) => {}
            _ => out.push(format!(
                "'{n}': dependency {dep} is neither an input nor a continuous state"
            )),
        }
    }
    out
}

fn escape(s: &str) -> String {
    quick_xml::escape::escape(s).into_owned()
}

/// `documentation/index.html`: the model's text and its variable table.
/// The page's account of model exchange: the state vector in its order, the event
/// indicators, and whether the Jacobian is given.
fn model_exchange_section<M: Model>(vars: &[Variable<M>]) -> String {
    let name_of = |vr: u32| vars.iter().find(|v| v.vr == vr).map_or("?", |v| v.name);
    let mut html = String::from("<h2>Model exchange</h2>\n");
    let states: Vec<&Variable<M>> = vars.iter().filter(|v| v.derivative.is_some()).collect();
    if states.is_empty() {
        html.push_str(
            "<p>No continuous states: the outputs change only at events (the time events \
             the FMU schedules through <code>nextEventTime</code> in fmi2NewDiscreteStates) \
             and are held in between.</p>\n",
        );
    } else {
        html.push_str(
            "<p>The continuous states, in the order of fmi2GetContinuousStates:</p>\n<table>\n\
             <tr><th>#</th><th>state</th><th>derivative</th><th>nominal</th></tr>\n",
        );
        for (k, d) in states.iter().enumerate() {
            let of = d.derivative.map_or(0, |der| der.of);
            let nominal = vars
                .iter()
                .find(|v| v.vr == of)
                .and_then(|v| v.nominal)
                .unwrap_or(1.0);
            html.push_str(&format!(
                "<tr><td>{k}</td><td><code>{}</code></td><td><code>{}</code></td><td>{}</td></tr>\n",
                escape(name_of(of)),
                escape(d.name),
                number(nominal)
            ));
        }
        html.push_str("</table>\n");
    }
    let indicators = M::event_indicator_names();
    if !indicators.is_empty() {
        html.push_str(
            "<p>Event indicators (each changes sign where the right-hand side switches, so \
             that the solver locates the switch):</p>\n<ol start=\"0\">\n",
        );
        for name in indicators {
            html.push_str(&format!("<li>{}</li>\n", escape(name)));
        }
        html.push_str("</ol>\n");
    }
    html.push_str(if M::provides_directional_derivative() {
        "<p>fmi2GetDirectionalDerivative gives the exact Jacobian of the derivatives and \
         outputs with respect to the states and inputs, for implicit solvers.</p>\n"
    } else {
        "<p>No directional derivatives (providesDirectionalDerivative = false).</p>\n"
    });
    html
}

/// The display units of the units the variables use, with their conversions, as the
/// description declares them.
fn display_units_section<M>(vars: &[Variable<M>]) -> String {
    let used: HashSet<&str> = vars.iter().filter_map(|v| v.unit).collect();
    let items: Vec<String> = UNITS
        .iter()
        .filter(|u| used.contains(u.name))
        .flat_map(|u| {
            u.display.iter().map(move |d| {
                let offset = if d.offset == 0.0 {
                    String::new()
                } else {
                    format!(" + {}", number(d.offset))
                };
                format!(
                    "<li><code>{}</code>: the value in <code>{}</code> &times; {}{offset}</li>\n",
                    escape(d.name),
                    escape(u.name),
                    number(d.factor)
                )
            })
        })
        .collect();
    if items.is_empty() {
        return String::new();
    }
    format!(
        "<h2>Display units</h2>\n<p>Values are exchanged in the unit column's units; an \
         importer may show them in these display units (the description's \
         <code>DisplayUnit</code>s), the <em>display unit</em> column naming the one each \
         variable suggests:</p>\n<ul>\n{}</ul>\n",
        items.concat()
    )
}

pub fn documentation_html<M: Model>() -> String {
    let info = M::info();
    let vars = declared_variables::<M>();
    let mut html = String::new();
    html.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    html.push_str(&format!("<title>{}</title>\n", escape(info.model_name)));
    html.push_str(
        "<style>body{font-family:sans-serif;max-width:60em;margin:2em auto;}\
         table{border-collapse:collapse;}td,th{border:1px solid #999;padding:2px 6px;}\
         th{background:#eee;}</style>\n</head>\n<body>\n",
    );
    html.push_str(&format!(
        "<h1>{}</h1>\n<p>{}</p>\n",
        escape(info.model_name),
        escape(info.description)
    ));
    html.push_str(info.documentation);
    // The packager writes the page beside this one (FMI-LS-REF recommends the link).
    html.push_str(
        "\n<h2>Reference result</h2>\n<p>A reference experiment and its result ship in \
         <code>extra/org.fmi-standard.fmi-ls-ref/</code>: see \
         <a href=\"fmi-ls-ref.html\">fmi-ls-ref.html</a>.</p>",
    );
    html.push_str(&format!(
        "\n<h2>Interface</h2>\n<p>FMI 2.0 {}, model identifier <code>{}</code>, \
         version {}, GUID <code>{}</code>. Default experiment: {} s to {} s, step {} s.</p>\n",
        if M::supports_model_exchange() {
            "co-simulation and model exchange"
        } else {
            "co-simulation"
        },
        info.model_identifier,
        escape(info.version),
        guid::<M>(),
        info.default_experiment.start_time,
        info.default_experiment.stop_time,
        info.default_experiment.step_size
    ));
    html.push_str(
        "<table>\n<tr><th>name</th><th>vr</th><th>causality</th><th>variability</th>\
         <th>type</th><th>start</th><th>unit</th><th>display unit</th><th>min</th><th>max</th>\
         <th>description</th></tr>\n",
    );
    for v in &vars {
        let opt = |x: Option<f64>| x.map(number).unwrap_or_default();
        html.push_str(&format!(
            "<tr><td><code>{}</code></td><td>{}</td><td>{}</td><td>{}</td><td>{}</td>\
             <td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
            escape(v.name),
            v.vr,
            v.causality.as_str(),
            v.variability.as_str(),
            v.var_type().as_str(),
            v.start
                .as_ref()
                .map(start_text)
                .map(|s| escape(&s))
                .unwrap_or_default(),
            v.unit.unwrap_or(""),
            v.display_unit.unwrap_or(""),
            opt(v.min),
            opt(v.max),
            escape(v.description)
        ));
    }
    html.push_str("</table>\n");
    html.push_str(&display_units_section(&vars));
    if M::supports_model_exchange() {
        html.push_str(&model_exchange_section::<M>(&vars));
    }
    html.push_str("<h2>Log categories</h2>\n<ul>\n");
    for (name, description) in LOG_CATEGORIES {
        html.push_str(&format!(
            "<li><code>{name}</code>: {}</li>\n",
            escape(description)
        ));
    }
    html.push_str("</ul>\n</body>\n</html>\n");
    html
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmi2::test_model::Decay;
    use quick_xml::events::Event;

    /// Every element of a description in document order: its name, its attributes.
    fn elements(xml: &str) -> Vec<(String, HashMap<String, String>)> {
        let mut reader = quick_xml::Reader::from_str(xml);
        let mut out = Vec::new();
        loop {
            match reader.read_event().unwrap() {
                Event::Start(e) | Event::Empty(e) => {
                    let attrs = e
                        .attributes()
                        .map(|a| {
                            let a = a.unwrap();
                            let key = String::from_utf8(a.key.as_ref().to_vec()).unwrap();
                            (key, a.unescape_value().unwrap().into_owned())
                        })
                        .collect();
                    out.push((
                        String::from_utf8(e.name().as_ref().to_vec()).unwrap(),
                        attrs,
                    ));
                }
                Event::Eof => return out,
                _ => {}
            }
        }
    }

    fn names(els: &[(String, HashMap<String, String>)]) -> Vec<&str> {
        els.iter().map(|(n, _)| n.as_str()).collect()
    }

    /// The `Unknown`s under `section` as (index, dependencies).
    fn unknowns(els: &[(String, HashMap<String, String>)], section: &str) -> Vec<(String, String)> {
        let start = els.iter().position(|(n, _)| n == section);
        start
            .map(|s| {
                els[s + 1..]
                    .iter()
                    .take_while(|(n, _)| n == "Unknown")
                    .map(|(_, a)| (a["index"].clone(), a["dependencies"].clone()))
                    .collect()
            })
            .unwrap_or_default()
    }

    fn variable<'a>(
        els: &'a [(String, HashMap<String, String>)],
        name: &str,
    ) -> (&'a HashMap<String, String>, &'a HashMap<String, String>) {
        let k = els
            .iter()
            .position(|(n, a)| n == "ScalarVariable" && a["name"] == name)
            .unwrap_or_else(|| panic!("no variable '{name}'"));
        (&els[k].1, &els[k + 1].1)
    }

    /// With model exchange on, the table gives the ME element (before CoSimulation, as the
    /// schema orders them), the derivative row with `derivative=` the state's index, the
    /// state's nominal, Derivatives with their dependencies, the derivative among the
    /// initial unknowns, the states among the outputs' dependencies, and the number of
    /// event indicators.
    #[test]
    fn model_exchange_is_derived_from_the_table() {
        assert_eq!(problems::<Decay<true>>(), Vec::<String>::new());
        let els = elements(&model_description::<Decay<true>>());
        assert_eq!(els[0].1["numberOfEventIndicators"], "1");
        let order = names(&els);
        let me = order
            .iter()
            .position(|n| *n == "ModelExchange")
            .expect("ModelExchange");
        assert_eq!(order[me + 1], "CoSimulation");
        assert_eq!(els[me].1["modelIdentifier"], "Decay");
        assert_eq!(els[me].1["canGetAndSetFMUstate"], "true");
        // Indices: u 1, y 2, events 3, x 4, der(x) 5, a 6.
        let (der, der_type) = variable(&els, "der(x)");
        assert_eq!(
            (der["causality"].as_str(), der["variability"].as_str()),
            ("local", "continuous")
        );
        assert_eq!(der_type["derivative"], "4");
        assert_eq!(variable(&els, "x").1["nominal"], "2");
        assert_eq!(unknowns(&els, "Derivatives"), [("5".into(), "1 4".into())]);
        assert_eq!(
            unknowns(&els, "Outputs"),
            [("2".into(), "4".into()), ("3".into(), "4".into())]
        );
        let initial = unknowns(&els, "InitialUnknowns");
        assert!(
            initial.contains(&("5".into(), "1 4 6".into())),
            "{initial:?}"
        );
        assert!(
            !initial.iter().any(|(i, _)| i == "4"),
            "an exact state is known: {initial:?}"
        );
        let structure: Vec<&str> = order
            .iter()
            .copied()
            .filter(|n| ["Outputs", "Derivatives", "InitialUnknowns"].contains(n))
            .collect();
        assert_eq!(structure, ["Outputs", "Derivatives", "InitialUnknowns"]);
        let page = documentation_html::<Decay<true>>();
        for expected in [
            "co-simulation and model exchange",
            "<h2>Model exchange</h2>",
            "<tr><td>0</td><td><code>x</code></td><td><code>der(x)</code></td><td>2</td></tr>",
            "<li>x - level</li>",
            "No directional derivatives",
        ] {
            assert!(page.contains(expected), "{expected} missing from the page");
        }
        assert!(!documentation_html::<Decay<false>>().contains("Model exchange"));
    }

    /// With it off the same table gives the co-simulation description alone: no ME
    /// element, no derivative row, no nominal, no event indicators, so that switching a
    /// model's table over to model exchange changes nothing its importers see until the
    /// flag is on.
    #[test]
    fn without_model_exchange_the_description_is_co_simulation_only() {
        let els = elements(&model_description::<Decay<false>>());
        let order = names(&els);
        assert!(!order.contains(&"ModelExchange") && !order.contains(&"Derivatives"));
        assert_eq!(els[0].1["numberOfEventIndicators"], "0");
        assert!(
            !els.iter()
                .any(|(_, a)| a.get("name").is_some_and(|n| n == "der(x)"))
        );
        assert!(
            !els.iter()
                .any(|(_, a)| a.contains_key("nominal") || a.contains_key("derivative"))
        );
        assert_eq!(
            unknowns(&els, "Outputs"),
            [("2".into(), "".into()), ("3".into(), "".into())]
        );
        assert_ne!(guid::<Decay<false>>(), guid::<Decay<true>>());
        assert!(!documentation_html::<Decay<false>>().contains("model exchange"));
    }

    /// A table whose model-exchange rows break the rules: each fault is named.
    #[derive(Clone, Default, serde::Serialize, serde::Deserialize)]
    struct Broken {
        u: f64,
        p: f64,
        d: f64,
        e: f64,
    }

    impl Model for Broken {
        fn info() -> crate::fmi2::model::ModelInfo {
            Decay::<true>::info()
        }
        fn variables() -> Vec<Variable<Self>> {
            use crate::fmi2::model::Start;
            vec![
                // A display unit of another unit.
                Variable::real("u", 1, |m: &mut Self| &mut m.u)
                    .input(Start::Real(0.0))
                    .unit("m")
                    .display_unit("deg"),
                // A display unit without a unit.
                Variable::real("p", 2, |m: &mut Self| &mut m.p)
                    .parameter(Variability::Fixed, Start::Real(1.0))
                    .display_unit("mm")
                    .nominal(-1.0),
                // The derivative of an input, depending on a parameter.
                Variable::real("d", 3, |m: &mut Self| &mut m.d).derivative_of(1, &[2]),
                // A second derivative of the same input.
                Variable::real("e", 4, |m: &mut Self| &mut m.e).derivative_of(1, &[]),
            ]
        }
        fn calculate(&mut self) {}
        fn do_step(
            &mut self,
            _t: f64,
            _h: f64,
            _log: &mut dyn crate::fmi2::model::Log,
        ) -> Result<(), crate::fmi2::model::StepError> {
            Ok(())
        }
    }

    #[test]
    fn broken_model_exchange_rows_are_problems() {
        let found = problems::<Broken>().join("\n");
        for expected in [
            "'p': nominal -1 must be positive and finite, on a continuous state",
            "'d': dependency 2 is neither an input nor a continuous state",
            "'d': state 1 has more than one derivative",
            "'d': its state 1 is not a continuous local or output Real variable",
            "'u': display unit 'deg' is not declared under its unit 'm' in the unit table",
            "'p': display unit 'mm' without a unit",
        ] {
            assert!(
                found.contains(expected),
                "missing '{expected}' in:\n{found}"
            );
        }
    }
}
