//! The parts of a modelDescription.xml the importer needs, read with quick-xml.

use quick_xml::Reader;
use quick_xml::events::Event;

pub use crate::fmi2::model::{Causality, VarType, Variability};

#[derive(Clone, Debug, PartialEq)]
pub struct ScalarVariable {
    pub name: String,
    pub value_reference: u32,
    pub causality: Causality,
    pub variability: Variability,
    /// The type at the C API: an Enumeration is an Integer there (`enumeration` is set).
    pub type_name: VarType,
    /// Declared as an Enumeration (its values are Integers).
    pub enumeration: bool,
    /// The unit of a Real, as declared.
    pub unit: Option<String>,
    pub start: Option<String>,
    /// The declared range of a Real or Integer.
    pub min: Option<f64>,
    pub max: Option<f64>,
    /// The declared type (`declaredType`), the name of an Enumeration's type.
    pub declared_type: Option<String>,
    /// A Real's `derivative=`: the index in `variables` of the state it is the
    /// derivative of.
    pub derivative: Option<usize>,
    /// A Real's `nominal=`.
    pub nominal: Option<f64>,
}

/// The type of a variable as its description declares it: the C API's types, and an
/// Enumeration (an Integer at the C API).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ValueType {
    Real,
    Integer,
    Boolean,
    String,
    Enumeration,
}

impl ValueType {
    pub fn as_str(self) -> &'static str {
        match self {
            ValueType::Real => "Real",
            ValueType::Integer => "Integer",
            ValueType::Boolean => "Boolean",
            ValueType::String => "String",
            ValueType::Enumeration => "Enumeration",
        }
    }
}

impl ScalarVariable {
    /// The declared type: Real, Integer, Boolean, String or Enumeration.
    pub fn type_label(&self) -> ValueType {
        match (self.enumeration, self.type_name) {
            (true, _) => ValueType::Enumeration,
            (false, VarType::Real) => ValueType::Real,
            (false, VarType::Integer) => ValueType::Integer,
            (false, VarType::Boolean) => ValueType::Boolean,
            (false, VarType::String) => ValueType::String,
        }
    }
}

/// A C identifier, as the model identifier must be (FMI 2.0: it prefixes the function
/// names and names the binary).
fn is_identifier(s: &str) -> bool {
    let mut chars = s.chars();
    chars
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_')
        && chars.all(|c| c.is_ascii_alphanumeric() || c == '_')
}

fn causality(s: &str) -> Result<Causality, String> {
    Ok(match s {
        "parameter" => Causality::Parameter,
        "calculatedParameter" => Causality::CalculatedParameter,
        "input" => Causality::Input,
        "output" => Causality::Output,
        "local" => Causality::Local,
        // Independent (the time of Model Exchange) is nothing a co-simulation master touches.
        "independent" => Causality::Local,
        _ => return Err(format!("unknown causality '{s}'")),
    })
}

fn variability(s: &str) -> Result<Variability, String> {
    Ok(match s {
        "constant" => Variability::Constant,
        "fixed" => Variability::Fixed,
        "tunable" => Variability::Tunable,
        "discrete" => Variability::Discrete,
        "continuous" => Variability::Continuous,
        _ => return Err(format!("unknown variability '{s}'")),
    })
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct DeclaredExperiment {
    pub start_time: Option<f64>,
    pub stop_time: Option<f64>,
    pub step_size: Option<f64>,
    pub tolerance: Option<f64>,
}

/// The `<ModelExchange>` element.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ModelExchange {
    pub model_identifier: String,
    pub can_get_and_set_fmu_state: bool,
    pub provides_directional_derivative: bool,
    /// fmi2CompletedIntegratorStep may be left out.
    pub completed_integrator_step_not_needed: bool,
}

/// One continuous state: the indices in `variables` of the state and of its derivative.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct ContinuousState {
    pub state: usize,
    pub derivative: usize,
}

#[derive(Clone, Debug, Default)]
pub struct ModelDescription {
    pub fmi_version: String,
    pub model_name: String,
    pub guid: String,
    /// The co-simulation model identifier; None when the FMU has no CoSimulation element.
    pub model_identifier: Option<String>,
    /// None when the FMU has no ModelExchange element.
    pub model_exchange: Option<ModelExchange>,
    /// `numberOfEventIndicators` (0 when absent).
    pub number_of_event_indicators: usize,
    /// The continuous states in the order of ModelStructure/Derivatives, the order of the
    /// model-exchange state vector.
    pub continuous_states: Vec<ContinuousState>,
    pub can_get_and_set_fmu_state: bool,
    /// The FMU accepts a DoStep of another size than the one before.
    pub can_handle_variable_step: bool,
    /// A second instance needs a second copy of the binary in the process.
    pub can_be_instantiated_only_once_per_process: bool,
    pub log_categories: Vec<String>,
    /// The Enumeration types of TypeDefinitions: name, then its items (name, value).
    pub enumerations: Vec<(String, Vec<(String, i32)>)>,
    pub default_experiment: DeclaredExperiment,
    pub variables: Vec<ScalarVariable>,
    /// For each output (by index into `variables`), the inputs it depends on, or None when
    /// the description leaves it unspecified (which means: every input).
    pub output_dependencies: Vec<(usize, Option<Vec<usize>>)>,
    /// Each variable's index in `variables`, by name (names are unique).
    by_name: std::collections::HashMap<String, usize>,
}

impl ModelDescription {
    /// The value of item `item` of the Enumeration type of `var`.
    pub fn enumeration_value(&self, var: &ScalarVariable, item: &str) -> Option<i32> {
        let t = var.declared_type.as_deref()?;
        let (_, items) = self.enumerations.iter().find(|(n, _)| n == t)?;
        items.iter().find(|(n, _)| n == item).map(|(_, v)| *v)
    }

    pub fn variable(&self, name: &str) -> Option<&ScalarVariable> {
        self.index_of(name).map(|i| &self.variables[i])
    }

    /// The index in `variables` of the variable `name`.
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.by_name.get(name).copied()
    }

    /// Whether variable `var` (an index into `variables`) may change without delay when
    /// input `input` (an index too) does: as declared for an output with dependencies, and
    /// yes for anything the description says nothing about.
    pub fn depends_on(&self, var: usize, input: usize) -> bool {
        let declared = self.output_dependencies.iter().find(|(i, _)| *i == var);
        match declared {
            Some((_, Some(deps))) if self.variables[var].causality == Causality::Output => {
                deps.contains(&input)
            }
            _ => true,
        }
    }

    /// What the rest of the importer relies on: unique names, a model identifier that is
    /// a plain identifier (it names the binary to load, so `../x` must not reach a library
    /// elsewhere), and ModelStructure indices that name variables.
    fn check(&mut self) -> Result<(), String> {
        if let Some(id) = &self.model_identifier
            && !is_identifier(id)
        {
            return Err(format!(
                "modelIdentifier=\"{}\" is not a plain identifier (letters, digits and '_', \
                 not starting with a digit): it names the FMU's binary",
                crate::quote::clip(id)
            ));
        }
        self.by_name.reserve(self.variables.len());
        for (i, v) in self.variables.iter().enumerate() {
            if self.by_name.insert(v.name.clone(), i).is_some() {
                return Err(format!(
                    "two variables are named '{}'",
                    crate::quote::clip(&v.name)
                ));
            }
        }
        if let Some(me) = &self.model_exchange
            && !is_identifier(&me.model_identifier)
        {
            return Err(format!(
                "ModelExchange: modelIdentifier=\"{}\" is not a plain identifier (letters, \
                 digits and '_', not starting with a digit): it names the FMU's binary",
                crate::quote::clip(&me.model_identifier)
            ));
        }
        let n = self.variables.len();
        self.check_states()?;
        for (index, deps) in &self.output_dependencies {
            let bad = deps.iter().flatten().find(|&&d| d >= n);
            if *index >= n || bad.is_some() {
                return Err(format!(
                    "ModelStructure: an output Unknown names variable {} of {n}",
                    if *index >= n {
                        *index
                    } else {
                        *bad.unwrap_or(&0)
                    } + 1
                ));
            }
        }
        Ok(())
    }

    /// Each Derivatives Unknown names a Real with `derivative=` naming a Real state, no
    /// state twice, and every `derivative=` is listed there (FMI 2.0.4 section 2.2.8).
    fn check_states(&self) -> Result<(), String> {
        let n = self.variables.len();
        let real = |i: usize| self.variables[i].type_name == VarType::Real;
        let mut seen = vec![false; n];
        for s in &self.continuous_states {
            if s.derivative >= n {
                return Err(format!(
                    "ModelStructure/Derivatives: an Unknown names variable {} of {n}",
                    s.derivative + 1
                ));
            }
            let der = &self.variables[s.derivative];
            if s.state >= n || !real(s.derivative) || !real(s.state) {
                return Err(format!(
                    "ModelStructure/Derivatives: '{}' (index {}) is not a Real whose \
                     derivative= names a Real variable",
                    crate::quote::clip(&der.name),
                    s.derivative + 1
                ));
            }
            if std::mem::replace(&mut seen[s.state], true) {
                return Err(format!(
                    "ModelStructure/Derivatives: the state '{}' has two derivatives",
                    crate::quote::clip(&self.variables[s.state].name)
                ));
            }
        }
        let listed = |i: usize| self.continuous_states.iter().any(|s| s.derivative == i);
        if let Some(i) = (0..n).find(|&i| self.variables[i].derivative.is_some() && !listed(i)) {
            return Err(format!(
                "'{}' (index {}) has derivative= but is not an Unknown of \
                 ModelStructure/Derivatives",
                crate::quote::clip(&self.variables[i].name),
                i + 1
            ));
        }
        Ok(())
    }

    /// The value references of the states, in the order of the state vector.
    pub fn state_references(&self) -> Vec<u32> {
        self.continuous_states
            .iter()
            .map(|s| self.variables[s.state].value_reference)
            .collect()
    }

    /// The value references of the state derivatives, in the same order.
    pub fn derivative_references(&self) -> Vec<u32> {
        self.continuous_states
            .iter()
            .map(|s| self.variables[s.derivative].value_reference)
            .collect()
    }

    pub fn parse(xml: &str) -> Result<Self, String> {
        let mut reader = Reader::from_str(xml);
        let mut md = ModelDescription::default();
        let mut current: Option<ScalarVariable> = None;
        let mut section = String::new();
        loop {
            let event = reader.read_event().map_err(|e| {
                format!(
                    "modelDescription.xml at byte {}: {e}",
                    reader.buffer_position()
                )
            })?;
            let (el, is_empty) = match &event {
                Event::Start(e) => (e.clone(), false),
                Event::Empty(e) => (e.clone(), true),
                Event::End(e) => {
                    let name = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                    if name == "ScalarVariable"
                        && let Some(v) = current.take()
                    {
                        md.variables.push(v);
                    }
                    if name == section {
                        section.clear();
                    }
                    continue;
                }
                Event::Eof => break,
                _ => continue,
            };
            let name = String::from_utf8_lossy(el.name().as_ref()).into_owned();
            let mut attrs = std::collections::HashMap::new();
            for a in el.attributes() {
                let a =
                    a.map_err(|e| format!("modelDescription.xml: bad attribute in <{name}>: {e}"))?;
                let key = String::from_utf8_lossy(a.key.as_ref()).into_owned();
                let value = a
                    .unescape_value()
                    .map_err(|e| {
                        format!("modelDescription.xml: bad value of {key} in <{name}>: {e}")
                    })?
                    .into_owned();
                attrs.insert(key, value);
            }
            let get = |k: &str| attrs.get(k).cloned();
            let num = |k: &str| attrs.get(k).and_then(|v| v.parse::<f64>().ok());
            match name.as_str() {
                "fmiModelDescription" => {
                    md.fmi_version = get("fmiVersion").unwrap_or_default();
                    md.model_name = get("modelName").unwrap_or_default();
                    md.guid = get("guid").unwrap_or_default();
                    md.number_of_event_indicators = match get("numberOfEventIndicators") {
                        None => 0,
                        Some(v) => v.trim().parse().map_err(|_| {
                            format!(
                                "numberOfEventIndicators=\"{}\" is not a count",
                                crate::quote::clip(&v)
                            )
                        })?,
                    };
                }
                "ModelExchange" => {
                    md.model_exchange = Some(ModelExchange {
                        model_identifier: get("modelIdentifier").unwrap_or_default(),
                        can_get_and_set_fmu_state: get("canGetAndSetFMUstate").as_deref()
                            == Some("true"),
                        provides_directional_derivative: get("providesDirectionalDerivative")
                            .as_deref()
                            == Some("true"),
                        completed_integrator_step_not_needed: get(
                            "completedIntegratorStepNotNeeded",
                        )
                        .as_deref()
                            == Some("true"),
                    });
                }
                "CoSimulation" => {
                    md.model_identifier = get("modelIdentifier");
                    md.can_get_and_set_fmu_state =
                        get("canGetAndSetFMUstate").as_deref() == Some("true");
                    md.can_handle_variable_step =
                        get("canHandleVariableCommunicationStepSize").as_deref() == Some("true");
                    md.can_be_instantiated_only_once_per_process =
                        get("canBeInstantiatedOnlyOncePerProcess").as_deref() == Some("true");
                }
                "Category" => md.log_categories.extend(get("name")),
                "DefaultExperiment" => {
                    md.default_experiment = DeclaredExperiment {
                        start_time: num("startTime"),
                        stop_time: num("stopTime"),
                        step_size: num("stepSize"),
                        tolerance: num("tolerance"),
                    }
                }
                "ScalarVariable" => {
                    let value_reference = get("valueReference")
                        .and_then(|v| v.parse().ok())
                        .ok_or_else(|| {
                            format!("variable {:?} has no valid valueReference", get("name"))
                        })?;
                    let vname = get("name").unwrap_or_default();
                    let bad = |e: String| format!("variable '{vname}': {e}");
                    current = Some(ScalarVariable {
                        causality: causality(get("causality").as_deref().unwrap_or("local"))
                            .map_err(bad)?,
                        variability: variability(
                            get("variability").as_deref().unwrap_or("continuous"),
                        )
                        .map_err(bad)?,
                        name: vname.clone(),
                        value_reference,
                        type_name: VarType::Real,
                        enumeration: false,
                        unit: None,
                        start: None,
                        min: None,
                        max: None,
                        declared_type: None,
                        derivative: None,
                        nominal: None,
                    });
                    if is_empty {
                        md.variables.extend(current.take());
                    }
                }
                "Real" | "Integer" | "Boolean" | "String" | "Enumeration" => {
                    if let Some(v) = current.as_mut() {
                        v.type_name = match name.as_str() {
                            "Real" => VarType::Real,
                            "Integer" | "Enumeration" => VarType::Integer,
                            "Boolean" => VarType::Boolean,
                            _ => VarType::String,
                        };
                        v.enumeration = name == "Enumeration";
                        v.unit = get("unit");
                        v.start = get("start");
                        v.min = num("min");
                        v.max = num("max");
                        v.declared_type = get("declaredType");
                        v.nominal = num("nominal");
                        v.derivative = match get("derivative") {
                            None => None,
                            Some(d) => Some(
                                d.trim()
                                    .parse::<usize>()
                                    .ok()
                                    .and_then(|d| d.checked_sub(1))
                                    .ok_or_else(|| {
                                        format!(
                                            "variable '{}': derivative=\"{}\" is not an index \
                                             (indices count from 1)",
                                            crate::quote::clip(&v.name),
                                            crate::quote::clip(&d)
                                        )
                                    })?,
                            ),
                        };
                    }
                }
                "SimpleType" => md
                    .enumerations
                    .push((get("name").unwrap_or_default(), Vec::new())),
                "Item" => {
                    let value = get("value").and_then(|v| v.trim().parse::<i32>().ok());
                    if let (Some((_, items)), Some(name), Some(value)) =
                        (md.enumerations.last_mut(), get("name"), value)
                    {
                        items.push((name, value));
                    }
                }
                "Outputs" | "InitialUnknowns" | "Derivatives" if !is_empty => {
                    section = name.clone();
                }
                "Unknown" if section == "Outputs" => {
                    let index: usize = get("index")
                        .and_then(|v| v.parse().ok())
                        .ok_or("an output Unknown has no valid index")?;
                    let deps = get("dependencies").map(|d| {
                        d.split_whitespace()
                            .filter_map(|x| x.parse::<usize>().ok()?.checked_sub(1))
                            .collect()
                    });
                    let index = index
                        .checked_sub(1)
                        .ok_or("an output Unknown has index 0 (indices count from 1)")?;
                    md.output_dependencies.push((index, deps));
                }
                "Unknown" if section == "Derivatives" => {
                    let derivative = get("index")
                        .and_then(|v| v.trim().parse::<usize>().ok())
                        .and_then(|i| i.checked_sub(1))
                        .ok_or("a Derivatives Unknown has no valid index (indices count from 1)")?;
                    // The state is read from the derivative's `derivative=` once all
                    // variables are known (ModelStructure comes after them).
                    md.continuous_states.push(ContinuousState {
                        state: usize::MAX,
                        derivative,
                    });
                }
                _ => {}
            }
        }
        if md.fmi_version != "2.0" {
            return Err(format!(
                "fmiVersion is '{}'; this importer reads FMI 2.0 only",
                md.fmi_version
            ));
        }
        for s in &mut md.continuous_states {
            if let Some(v) = md.variables.get(s.derivative) {
                s.state = v.derivative.unwrap_or(usize::MAX);
            }
        }
        md.check()?;
        Ok(md)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A description with two Reals `x` and `der(x)`, the ModelStructure given.
    fn with(derivative_attr: &str, structure: &str) -> Result<ModelDescription, String> {
        ModelDescription::parse(&format!(
            r#"<fmiModelDescription fmiVersion="2.0" modelName="m" guid="g" numberOfEventIndicators="2">
  <ModelExchange modelIdentifier="m" providesDirectionalDerivative="true"/>
  <ModelVariables>
    <ScalarVariable name="x" valueReference="1"><Real nominal="3"/></ScalarVariable>
    <ScalarVariable name="der(x)" valueReference="2"><Real {derivative_attr}/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>{structure}</ModelStructure>
</fmiModelDescription>"#
        ))
    }

    #[test]
    fn the_states_come_from_derivatives_and_their_derivative_attributes() {
        let md = with(
            r#"derivative="1""#,
            r#"<Derivatives><Unknown index="2"/></Derivatives>"#,
        )
        .unwrap();
        let me = md.model_exchange.as_ref().unwrap();
        assert!(me.provides_directional_derivative && !me.can_get_and_set_fmu_state);
        assert_eq!(md.number_of_event_indicators, 2);
        assert_eq!(
            md.continuous_states,
            [ContinuousState {
                state: 0,
                derivative: 1
            }]
        );
        assert_eq!(
            (md.state_references(), md.derivative_references()),
            (vec![1], vec![2])
        );
        assert_eq!(md.variables[0].nominal, Some(3.0));
    }

    #[test]
    fn inconsistent_states_are_refused_with_the_variable_named() {
        for (attr, structure, expected) in [
            (
                r#"derivative="1""#,
                "",
                "'der(x)' (index 2) has derivative= but is not an Unknown",
            ),
            (
                "",
                r#"<Derivatives><Unknown index="2"/></Derivatives>"#,
                "'der(x)' (index 2) is not a Real whose derivative= names",
            ),
            (
                r#"derivative="9""#,
                r#"<Derivatives><Unknown index="2"/></Derivatives>"#,
                "'der(x)' (index 2) is not a Real whose derivative= names",
            ),
            (r#"derivative="0""#, "", "derivative=\"0\" is not an index"),
            (
                r#"derivative="1""#,
                r#"<Derivatives><Unknown index="7"/></Derivatives>"#,
                "an Unknown names variable 7 of 2",
            ),
            (
                r#"derivative="1""#,
                r#"<Derivatives><Unknown index="2"/><Unknown index="2"/></Derivatives>"#,
                "the state 'x' has two derivatives",
            ),
        ] {
            let e = with(attr, structure).unwrap_err();
            assert!(e.contains(expected), "{attr} {structure}: {e}");
        }
        let e = ModelDescription::parse(
            r#"<fmiModelDescription fmiVersion="2.0" numberOfEventIndicators="-1"/>"#,
        )
        .unwrap_err();
        assert!(
            e.contains("numberOfEventIndicators=\"-1\" is not a count"),
            "{e}"
        );
    }
}
