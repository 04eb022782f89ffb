//! Reading an SSP 1.0 system: `SystemStructure.ssd` with its components, connectors,
//! connections, parameter bindings and default experiment. Errors name the file and line.
//!
//! The file must be well-formed XML to its end: a file cut short (its root element not
//! closed) is refused, not read as far as it goes. Times and steps must be finite and not
//! negative, the stop after the start, the step positive; Real parameter values finite.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use quick_xml::Reader;
use quick_xml::events::Event;

#[derive(Clone, Debug, PartialEq)]
pub enum ParamValue {
    Real(f64),
    Integer(i32),
    Boolean(bool),
    String(String),
}

#[derive(Clone, Debug, PartialEq)]
pub struct ConnectorDesc {
    pub name: String,
    pub kind: String,
    pub type_name: Option<String>,
    pub line: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ComponentDesc {
    pub name: String,
    pub source: String,
    pub connectors: Vec<ConnectorDesc>,
    pub parameters: Vec<(String, ParamValue, usize)>,
    pub line: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ConnectionDesc {
    pub start_element: String,
    pub start_connector: String,
    pub end_element: String,
    pub end_connector: String,
    pub line: usize,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct SystemDesc {
    pub name: String,
    pub file: PathBuf,
    pub components: Vec<ComponentDesc>,
    pub connections: Vec<ConnectionDesc>,
    pub start_time: f64,
    pub stop_time: Option<f64>,
    /// A fixed step from an OSP annotation (`osp:FixedStepAlgorithm baseStepSize`).
    pub step_size: Option<f64>,
    /// The lines of `DefaultExperiment` and of the step's annotation (0: absent), for errors.
    pub experiment_line: usize,
    pub step_line: usize,
}

fn local(name: &[u8]) -> String {
    let name = String::from_utf8_lossy(name);
    name.rsplit(':').next().unwrap_or_default().to_string()
}

impl SystemDesc {
    pub fn parse(xml: &str, file: &Path) -> Result<SystemDesc, String> {
        let line_of = |pos: u64| {
            xml.as_bytes()[..(pos as usize).min(xml.len())]
                .iter()
                .filter(|&&b| b == b'\n')
                .count()
                + 1
        };
        let mut reader = Reader::from_str(xml);
        let mut sys = SystemDesc {
            file: file.to_path_buf(),
            ..Default::default()
        };
        let mut depth_system = 0usize;
        let mut component: Option<ComponentDesc> = None;
        let mut connector: Option<ConnectorDesc> = None;
        let mut parameter: Option<(String, usize)> = None;
        // The open elements (name, line), to notice a file that ends inside one.
        let mut open: Vec<(String, usize)> = Vec::new();
        let mut root_seen = false;
        let at = |line: usize| format!("{}:{line}", file.display());
        loop {
            let pos = reader.buffer_position();
            let event = reader.read_event().map_err(|e| {
                format!(
                    "{}: not well-formed XML: {e}",
                    at(line_of(reader.buffer_position()))
                )
            })?;
            let line = line_of(pos);
            if let Event::Start(e) | Event::Empty(e) = &event {
                let qname = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                if open.is_empty() {
                    if root_seen {
                        return Err(format!(
                            "{}: not well-formed XML: <{qname}> after the root element ended",
                            at(line)
                        ));
                    }
                    root_seen = true;
                    if local(qname.as_bytes()) != "SystemStructureDescription" {
                        return Err(format!(
                            "{}: the root element is <{qname}>, not <ssd:SystemStructureDescription>",
                            at(line)
                        ));
                    }
                }
                if matches!(event, Event::Start(_)) {
                    open.push((qname, line));
                }
            }
            let (el, empty) = match &event {
                Event::Start(e) => (e.clone(), false),
                Event::Empty(e) => (e.clone(), true),
                Event::End(e) => {
                    open.pop();
                    match local(e.name().as_ref()).as_str() {
                        "Component" => sys.components.extend(component.take()),
                        "Connector" => {
                            if let (Some(c), Some(comp)) = (connector.take(), component.as_mut()) {
                                comp.connectors.push(c);
                            }
                        }
                        "Parameter" => parameter = None,
                        "System" => depth_system = depth_system.saturating_sub(1),
                        _ => {}
                    }
                    continue;
                }
                Event::Eof => {
                    if let Some((name, opened)) = open.last() {
                        return Err(format!(
                            "{}: the file ends inside <{name}> (opened at line {opened}): it is \
                             truncated or not well-formed XML",
                            at(line_of(xml.trim_end().len() as u64))
                        ));
                    }
                    if !root_seen {
                        return Err(format!(
                            "{}: no <ssd:SystemStructureDescription> element: the file is empty \
                             or not an SSD",
                            at(line_of(xml.len() as u64))
                        ));
                    }
                    break;
                }
                _ => continue,
            };
            let name = local(el.name().as_ref());
            let mut attrs = HashMap::new();
            for a in el.attributes() {
                let a =
                    a.map_err(|e| format!("{}: not well-formed XML (attribute): {e}", at(line)))?;
                let value = a
                    .unescape_value()
                    .map_err(|e| {
                        format!("{}: not well-formed XML (attribute value): {e}", at(line))
                    })?
                    .into_owned();
                attrs.insert(local(a.key.as_ref()), value);
            }
            let need = |k: &str| {
                attrs
                    .get(k)
                    .cloned()
                    .ok_or_else(|| format!("{}: <{name}> has no {k} attribute", at(line)))
            };
            // A time or step: a finite number, not negative.
            let number = |k: &str| -> Result<Option<f64>, String> {
                attrs
                    .get(k)
                    .map(|v| match v.trim().parse::<f64>() {
                        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
                        Ok(_) => Err(format!(
                            "{}: {k}=\"{v}\" must be a finite number of seconds, not negative",
                            at(line)
                        )),
                        Err(_) => Err(format!("{}: {k}=\"{v}\" is not a number", at(line))),
                    })
                    .transpose()
            };
            match name.as_str() {
                "SystemStructureDescription" => {
                    sys.name = attrs.get("name").cloned().unwrap_or_default()
                }
                "System" => {
                    depth_system += 1;
                    if depth_system > 1 {
                        return Err(format!("{}: nested systems are not supported", at(line)));
                    }
                }
                "Component" => {
                    let c = ComponentDesc {
                        name: need("name")?,
                        source: need("source")?,
                        connectors: Vec::new(),
                        parameters: Vec::new(),
                        line,
                    };
                    if empty {
                        sys.components.push(c);
                    } else {
                        component = Some(c);
                    }
                }
                "Connector" if component.is_some() => {
                    let c = ConnectorDesc {
                        name: need("name")?,
                        kind: need("kind")?,
                        type_name: None,
                        line,
                    };
                    if empty {
                        component.as_mut().unwrap().connectors.push(c);
                    } else {
                        connector = Some(c);
                    }
                }
                "Connector" => {
                    return Err(format!(
                        "{}: connector '{}' on the system itself: only component connectors are supported",
                        at(line),
                        attrs.get("name").cloned().unwrap_or_default()
                    ));
                }
                "Real" | "Integer" | "Boolean" | "String" if connector.is_some() => {
                    connector.as_mut().unwrap().type_name = Some(name.clone());
                }
                "ParameterBinding" => {
                    if let Some(source) = attrs.get("source") {
                        return Err(format!(
                            "{}: parameter files (source=\"{source}\") are not supported; put the values inline",
                            at(line)
                        ));
                    }
                }
                "Parameter" => parameter = Some((need("name")?, line)),
                "Real" | "Integer" | "Boolean" | "String" if parameter.is_some() => {
                    let (pname, pline) = parameter.clone().unwrap();
                    let raw = need("value")?;
                    let bad = || {
                        format!(
                            "{}: parameter '{pname}': '{raw}' is not a valid {name}",
                            at(line)
                        )
                    };
                    let value = match name.as_str() {
                        "Real" => match raw.trim().parse::<f64>() {
                            Ok(x) if x.is_finite() => ParamValue::Real(x),
                            Ok(_) => {
                                return Err(format!(
                                    "{}: parameter '{pname}': '{raw}' is not a finite number",
                                    at(line)
                                ));
                            }
                            Err(_) => return Err(bad()),
                        },
                        "Integer" => ParamValue::Integer(raw.parse().map_err(|_| bad())?),
                        "Boolean" => ParamValue::Boolean(match raw.as_str() {
                            "true" | "1" => true,
                            "false" | "0" => false,
                            _ => return Err(bad()),
                        }),
                        _ => ParamValue::String(raw.clone()),
                    };
                    let Some(comp) = component.as_mut() else {
                        return Err(format!(
                            "{}: parameter '{pname}' outside a component",
                            at(line)
                        ));
                    };
                    comp.parameters.push((pname, value, pline));
                }
                "Connection" => sys.connections.push(ConnectionDesc {
                    start_element: need("startElement")?,
                    start_connector: need("startConnector")?,
                    end_element: need("endElement")?,
                    end_connector: need("endConnector")?,
                    line,
                }),
                "DefaultExperiment" => {
                    sys.start_time = number("startTime")?.unwrap_or(0.0);
                    sys.stop_time = number("stopTime")?;
                    sys.experiment_line = line;
                    if let Some(stop) = sys.stop_time
                        && stop <= sys.start_time
                    {
                        return Err(format!(
                            "{}: stopTime {stop} is not after startTime {}",
                            at(line),
                            sys.start_time
                        ));
                    }
                }
                "FixedStepAlgorithm" => {
                    sys.step_size = number("baseStepSize")?;
                    sys.step_line = line;
                    if sys.step_size == Some(0.0) {
                        return Err(format!("{}: baseStepSize must be positive", at(line)));
                    }
                }
                _ => {}
            }
        }
        if sys.components.is_empty() {
            return Err(format!("{}: the system has no components", file.display()));
        }
        Ok(sys)
    }
}
