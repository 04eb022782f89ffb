//! The systems (SSD) the experiment writes or edits, with the XML library so that names
//! and values are escaped: a small system written from a description (`system_ssd`), and
//! a parameter binding added to one component of an existing SSD (`bind_parameters`).
//! The prefixes are those of SSP 1.0 as the master reads them: `ssd:` for the structure,
//! `ssc:` for the common types, `ssv:` for the parameter values.

use std::io;
use std::path::Path;

use anyhow::{Context, Result, anyhow};
use quick_xml::events::{BytesDecl, BytesEnd, BytesStart, BytesText, Event};
use quick_xml::{Reader, Writer};

use crate::ssp::ParamValue;

pub const SSD_NS: &str = "http://ssp-standard.org/SSP1/SystemStructureDescription";
pub const SSC_NS: &str = "http://ssp-standard.org/SSP1/SystemStructureCommon";
pub const SSV_NS: &str = "http://ssp-standard.org/SSP1/SystemStructureParameterValues";

/// A component of a system to write.
pub struct ComponentSpec<'a> {
    /// The instance name.
    pub name: &'a str,
    /// The FMU relative to the system's directory, e.g. `resources/WheelDrive.fmu`.
    pub source: &'a str,
    /// The parameter values bound to it (none: no binding).
    pub parameters: &'a [(&'a str, ParamValue)],
}

/// A connection from `(component, connector)` to `(component, connector)`.
pub struct ConnectionSpec<'a> {
    pub from: (&'a str, &'a str),
    pub to: (&'a str, &'a str),
}

/// A system of FMU components to write as `SystemStructure.ssd`.
pub struct SystemSpec<'a> {
    pub name: &'a str,
    /// A comment at the top of the file.
    pub comment: &'a str,
    pub components: &'a [ComponentSpec<'a>],
    pub connections: &'a [ConnectionSpec<'a>],
    /// The DefaultExperiment's stop time (it starts at 0).
    pub stop_time: f64,
}

/// The `SystemStructure.ssd` of `sys`.
pub fn system_ssd(sys: &SystemSpec) -> Result<String> {
    let mut w = Writer::new_with_indent(Vec::new(), b' ', 2);
    write_system(&mut w, sys).context("writing the SSD")?;
    String::from_utf8(w.into_inner()).context("the SSD is not UTF-8")
}

fn write_system(w: &mut Writer<Vec<u8>>, sys: &SystemSpec) -> io::Result<()> {
    w.write_event(Event::Decl(BytesDecl::new("1.0", Some("UTF-8"), None)))?;
    w.write_event(Event::Comment(BytesText::new(&format!(
        " {} ",
        sys.comment
    ))))?;
    let root = BytesStart::new("ssd:SystemStructureDescription").with_attributes([
        ("version", "1.0"),
        ("name", sys.name),
        ("xmlns:ssd", SSD_NS),
        ("xmlns:ssc", SSC_NS),
        ("xmlns:ssv", SSV_NS),
    ]);
    w.write_event(Event::Start(root))?;
    w.create_element("ssd:System")
        .with_attribute(("name", sys.name))
        .write_inner_content(|w| {
            w.create_element("ssd:Elements").write_inner_content(|w| {
                for c in sys.components {
                    w.create_element("ssd:Component")
                        .with_attributes([
                            ("name", c.name),
                            ("type", "application/x-fmu-sharedlibrary"),
                            ("source", c.source),
                        ])
                        .write_inner_content(|w| {
                            if c.parameters.is_empty() {
                                return Ok(());
                            }
                            write_bindings(w, "ssd", "p", c.parameters, false)
                        })?;
                }
                Ok(())
            })?;
            w.create_element("ssd:Connections")
                .write_inner_content(|w| {
                    for c in sys.connections {
                        w.create_element("ssd:Connection")
                            .with_attributes([
                                ("startElement", c.from.0),
                                ("startConnector", c.from.1),
                                ("endElement", c.to.0),
                                ("endConnector", c.to.1),
                            ])
                            .write_empty()?;
                    }
                    Ok(())
                })?;
            Ok(())
        })?;
    let stop = sys.stop_time.to_string();
    w.create_element("ssd:DefaultExperiment")
        .with_attributes([("startTime", "0"), ("stopTime", stop.as_str())])
        .write_empty()?;
    w.write_event(Event::End(BytesEnd::new("ssd:SystemStructureDescription")))
}

/// `<ssd:ParameterBindings>` holding one binding of `params` (see `write_binding`).
fn write_bindings<W: io::Write>(
    w: &mut Writer<W>,
    ssd: &str,
    set: &str,
    params: &[(&str, ParamValue)],
    declare_ssv: bool,
) -> io::Result<()> {
    w.create_element(format!("{ssd}:ParameterBindings"))
        .write_inner_content(|w| write_binding(w, ssd, set, params, declare_ssv))?;
    Ok(())
}

/// `<ssd:ParameterBinding>` with the inline ParameterSet `set` of `params`; the `ssv`
/// prefix declared on the set when `declare_ssv` (the document does not declare it).
fn write_binding<W: io::Write>(
    w: &mut Writer<W>,
    ssd: &str,
    set: &str,
    params: &[(&str, ParamValue)],
    declare_ssv: bool,
) -> io::Result<()> {
    w.create_element(format!("{ssd}:ParameterBinding"))
        .write_inner_content(|w| {
            w.create_element(format!("{ssd}:ParameterValues"))
                .write_inner_content(|w| {
                    let mut el = w
                        .create_element("ssv:ParameterSet")
                        .with_attributes([("version", "1.0"), ("name", set)]);
                    if declare_ssv {
                        el = el.with_attribute(("xmlns:ssv", SSV_NS));
                    }
                    el.write_inner_content(|w| {
                        w.create_element("ssv:Parameters")
                            .write_inner_content(|w| {
                                params
                                    .iter()
                                    .try_for_each(|(name, value)| write_parameter(w, name, value))
                            })?;
                        Ok(())
                    })?;
                    Ok(())
                })?;
            Ok(())
        })?;
    Ok(())
}

fn write_parameter<W: io::Write>(
    w: &mut Writer<W>,
    name: &str,
    value: &ParamValue,
) -> io::Result<()> {
    let (element, text) = match value {
        ParamValue::Real(v) => ("ssv:Real", v.to_string()),
        ParamValue::Integer(v) => ("ssv:Integer", v.to_string()),
        ParamValue::Boolean(v) => ("ssv:Boolean", v.to_string()),
        ParamValue::String(v) => ("ssv:String", v.clone()),
        ParamValue::Enumeration(v) => ("ssv:Enumeration", v.clone()),
    };
    w.create_element("ssv:Parameter")
        .with_attribute(("name", name))
        .write_inner_content(|w| {
            w.create_element(element)
                .with_attribute(("value", text.as_str()))
                .write_empty()?;
            Ok(())
        })?;
    Ok(())
}

/// Where the edit of `bind_parameters` stands.
enum Edit {
    /// Before the component.
    Searching,
    /// Inside it: the document depth of its children, the prefix of its elements, and
    /// whether inside its ParameterBindings.
    Inside {
        depth: usize,
        prefix: String,
        in_bindings: bool,
    },
    Done,
}

/// The local name of an element (`Component` of `ssd:Component`).
fn local(e: &BytesStart) -> Vec<u8> {
    e.local_name().as_ref().to_vec()
}

/// `ssd` with the ParameterSet `set` of `params` bound to the component named
/// `component`: inside its ParameterBindings if it has some, otherwise in new
/// ParameterBindings after its Connectors (and ElementGeometry). Everything else of the
/// document is kept as it is.
pub fn bind_parameters(
    ssd: &str,
    component: &str,
    set: &str,
    params: &[(&str, ParamValue)],
) -> Result<String> {
    let mut reader = Reader::from_str(ssd);
    let mut w = Writer::new(Vec::new());
    let mut binding = Binding {
        component,
        set,
        params,
        declare_ssv: true,
    };
    let mut depth = 0usize;
    let mut edit = Edit::Searching;
    loop {
        let event = reader
            .read_event()
            .with_context(|| format!("the system at byte {}", reader.buffer_position()))?;
        match &event {
            Event::Eof => break,
            Event::Start(e) | Event::Empty(e) if depth == 0 => {
                binding.declare_ssv = e.try_get_attribute("xmlns:ssv")?.is_none();
            }
            _ => {}
        }
        let (next, keep) = binding.edit(edit, &event, depth, &mut w)?;
        edit = next;
        if !keep {
            continue;
        }
        match &event {
            Event::Start(_) => depth += 1,
            Event::End(_) => depth = depth.saturating_sub(1),
            _ => {}
        }
        w.write_event(event)?;
    }
    if !matches!(edit, Edit::Done) {
        return Err(anyhow!("no component {component} in the system"));
    }
    String::from_utf8(w.into_inner()).context("the edited system is not UTF-8")
}

/// The binding `bind_parameters` adds to the component named `component`.
struct Binding<'a> {
    component: &'a str,
    set: &'a str,
    params: &'a [(&'a str, ParamValue)],
    /// Whether the set declares the `ssv` prefix (the document's root does not).
    declare_ssv: bool,
}

impl Binding<'_> {
    /// The edit at `event`, at document depth `depth`, as it stands at `edit`: what it
    /// writes before the event, where it stands then, and whether the event is still to be
    /// written (false: the edit wrote what replaces it).
    fn edit(
        &self,
        edit: Edit,
        event: &Event,
        depth: usize,
        w: &mut Writer<Vec<u8>>,
    ) -> Result<(Edit, bool)> {
        match (event, edit) {
            (Event::Start(e) | Event::Empty(e), Edit::Searching)
                if local(e) == b"Component" && has_name(e, self.component)? =>
            {
                self.enter(event, e, depth, w)
            }
            (
                Event::Start(e) | Event::Empty(e),
                Edit::Inside {
                    depth: d,
                    prefix,
                    in_bindings: false,
                },
            ) if depth == d => self.child(event, e, d, prefix, w),
            (
                Event::End(_),
                Edit::Inside {
                    depth: d,
                    prefix,
                    in_bindings,
                },
            ) if depth == d + usize::from(in_bindings) => {
                if in_bindings {
                    write_binding(w, &prefix, self.set, self.params, self.declare_ssv)?;
                } else {
                    self.write_bindings(w, &prefix)?;
                }
                Ok((Edit::Done, true))
            }
            (_, edit) => Ok((edit, true)),
        }
    }

    /// The component found (its start tag `e`, at depth `depth`): the edit goes inside it,
    /// or, when it is empty, writes it anew with the binding as its content.
    fn enter(
        &self,
        event: &Event,
        e: &BytesStart,
        depth: usize,
        w: &mut Writer<Vec<u8>>,
    ) -> Result<(Edit, bool)> {
        let prefix = e
            .name()
            .prefix()
            .map(|p| String::from_utf8_lossy(p.as_ref()).into_owned())
            .unwrap_or_else(|| "ssd".into());
        if let Event::Empty(e) = event {
            w.write_event(Event::Start(e.clone()))?;
            self.write_bindings(w, &prefix)?;
            w.write_event(Event::End(e.to_end()))?;
            return Ok((Edit::Done, false));
        }
        let inside = Edit::Inside {
            depth: depth + 1,
            prefix,
            in_bindings: false,
        };
        Ok((inside, true))
    }

    /// A child `e` of the component (at `depth`, its elements' prefix `prefix`) before its
    /// ParameterBindings: the binding goes after the Connectors and ElementGeometry, into
    /// ParameterBindings the component has, or new ones before any other child.
    fn child(
        &self,
        event: &Event,
        e: &BytesStart,
        depth: usize,
        prefix: String,
        w: &mut Writer<Vec<u8>>,
    ) -> Result<(Edit, bool)> {
        match local(e).as_slice() {
            b"Connectors" | b"ElementGeometry" => {
                let inside = Edit::Inside {
                    depth,
                    prefix,
                    in_bindings: false,
                };
                Ok((inside, true))
            }
            b"ParameterBindings" if matches!(event, Event::Start(_)) => {
                let inside = Edit::Inside {
                    depth,
                    prefix,
                    in_bindings: true,
                };
                Ok((inside, true))
            }
            b"ParameterBindings" => {
                // `<ssd:ParameterBindings/>`: replaced by one holding the binding.
                self.write_bindings(w, &prefix)?;
                Ok((Edit::Done, false))
            }
            _ => {
                self.write_bindings(w, &prefix)?;
                Ok((Edit::Done, true))
            }
        }
    }

    /// New ParameterBindings holding the binding.
    fn write_bindings(&self, w: &mut Writer<Vec<u8>>, prefix: &str) -> io::Result<()> {
        write_bindings(w, prefix, self.set, self.params, self.declare_ssv)
    }
}

/// Whether the element's `name` attribute is `name`.
fn has_name(e: &BytesStart, name: &str) -> Result<bool> {
    Ok(match e.try_get_attribute("name")? {
        Some(a) => a.unescape_value()? == name,
        None => false,
    })
}

/// `ssd` with a `weights_file` binding on the component `component`.
pub fn bind_weights_file(ssd: &str, component: &str, weights: &Path) -> Result<String> {
    let path = weights
        .to_str()
        .ok_or_else(|| anyhow!("{}: the path is not UTF-8", weights.display()))?;
    bind_parameters(
        ssd,
        component,
        "weights",
        &[("weights_file", ParamValue::String(path.to_string()))],
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ssp::SystemDesc;

    #[test]
    fn weights_file_binding_goes_into_the_named_component() {
        let ssd = "<ssd:Component name=\"nn_R\" source=\"a\">\n<ssd:Connectors>\n</ssd:Connectors>\n\
                   </ssd:Component><ssd:Component name=\"nn_L\" source=\"a\">\n\
                   <ssd:Connectors></ssd:Connectors></ssd:Component>";
        let out = bind_weights_file(ssd, "nn_L", Path::new("/w/l.json")).unwrap();
        let at = out.find("weights_file").unwrap();
        assert!(at > out.find("name=\"nn_L\"").unwrap());
        assert!(out.contains("<ssv:String value=\"/w/l.json\"/>"));
        assert_eq!(out.matches("ParameterBindings>").count(), 2);
        assert!(bind_weights_file(ssd, "nn_X", Path::new("/w")).is_err());
        // A path with XML special characters is escaped, not refused.
        let out = bind_weights_file(ssd, "nn_R", Path::new("/a\"b")).unwrap();
        assert!(out.contains("<ssv:String value=\"/a&quot;b\"/>"), "{out}");
    }

    fn shipped(name: &str) -> String {
        let path = crate::package::workspace_root()
            .join("systems")
            .join(name)
            .join("SystemStructure.ssd");
        std::fs::read_to_string(&path).unwrap()
    }

    /// A shipped system's text read as the packaged archive holds it: its shared
    /// parameter files under `resources/parameters/` of a folder.
    fn parse_shipped(xml: &str) -> SystemDesc {
        let dir = tempfile::tempdir().unwrap();
        crate::package::copy_shared_parameters(dir.path()).unwrap();
        let within = crate::ssp::Within::folder(dir.path().to_path_buf(), false);
        SystemDesc::parse_in(xml, Path::new("SystemStructure.ssd"), &within).unwrap()
    }

    fn parameters(sys: &SystemDesc, component: &str) -> Vec<(String, ParamValue)> {
        let c = sys.components.iter().find(|c| c.name == component).unwrap();
        c.parameters
            .iter()
            .map(|(n, v, ..)| (n.clone(), v.clone()))
            .collect()
    }

    #[test]
    fn bound_weights_read_back_through_the_master() {
        let ssd = shipped("uneven_neural_shared");
        let right = "/w/<R> & \"R\".json";
        let out = bind_weights_file(&ssd, "nn_R", Path::new(right)).unwrap();
        let out = bind_weights_file(&out, "nn_L", Path::new("/w/L.json")).unwrap();
        let sys = parse_shipped(&out);
        let file = |v: &str| vec![("weights_file".to_string(), ParamValue::String(v.into()))];
        assert_eq!(parameters(&sys, "nn_R"), file(right));
        assert_eq!(parameters(&sys, "nn_L"), file("/w/L.json"));
        // The robot's own bindings are untouched; binding it again adds to them.
        let before = parse_shipped(&ssd);
        assert_eq!(parameters(&sys, "robot"), parameters(&before, "robot"));
        assert_eq!(sys.connections, before.connections);
        let robot = bind_parameters(&ssd, "robot", "more", &[("k", ParamValue::Real(2.5))]);
        let robot = parse_shipped(&robot.unwrap());
        let mut expected = parameters(&before, "robot");
        expected.push(("k".into(), ParamValue::Real(2.5)));
        assert_eq!(parameters(&robot, "robot"), expected);
        // The robot's and the navigator's, and the two new ones.
        assert_eq!(out.matches("<ssd:ParameterBindings>").count(), 4);
    }

    #[test]
    fn a_written_system_reads_back_through_the_master() {
        let wheel = [("tau_z", ParamValue::Real(0.0))];
        let pi = [("omega_ref", ParamValue::Real(10.0))];
        let ssd = system_ssd(&SystemSpec {
            name: "A<B>",
            comment: "a test",
            components: &[
                ComponentSpec {
                    name: "wheel",
                    source: "resources/WheelDrive.fmu",
                    parameters: &wheel,
                },
                ComponentSpec {
                    name: "pi",
                    source: "resources/PiWheelController.fmu",
                    parameters: &pi,
                },
            ],
            connections: &[ConnectionSpec {
                from: ("pi", "u"),
                to: ("wheel", "u"),
            }],
            stop_time: 1.5,
        })
        .unwrap();
        assert!(ssd.contains("<ssv:Real value=\"10\"/>"), "{ssd}");
        let sys = SystemDesc::parse(&ssd, Path::new("s.ssd")).unwrap();
        assert_eq!(sys.name, "A<B>");
        assert_eq!(sys.stop_time, Some(1.5));
        assert_eq!(
            parameters(&sys, "pi"),
            vec![("omega_ref".to_string(), ParamValue::Real(10.0))]
        );
        assert_eq!(sys.connections.len(), 1);
        assert_eq!(sys.connections[0].start_element, "pi");
        assert_eq!(sys.components[0].source, "resources/WheelDrive.fmu");
    }
}
