//! Reading an SSP 1.0 system: `SystemStructure.ssd` with its components, connectors,
//! connections, parameter bindings and default experiment. Errors name the file and line.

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
            let (el, empty) = match &event {
                Event::Start(e) => (e.clone(), false),
                Event::Empty(e) => (e.clone(), true),
                Event::End(e) => {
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
                Event::Eof => break,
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
            let number = |k: &str| -> Result<Option<f64>, String> {
                attrs
                    .get(k)
                    .map(|v| {
                        v.parse::<f64>()
                            .map_err(|_| format!("{}: {k}=\"{v}\" is not a number", at(line)))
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
                        "Real" => ParamValue::Real(raw.parse().map_err(|_| bad())?),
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
                }
                "FixedStepAlgorithm" => sys.step_size = number("baseStepSize")?,
                _ => {}
            }
        }
        if sys.components.is_empty() {
            return Err(format!("{}: the system has no components", file.display()));
        }
        Ok(sys)
    }
}
