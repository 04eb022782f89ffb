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

use std::path::{Path, PathBuf};

use quick_xml::NsReader;
use quick_xml::events::Event;
use quick_xml::name::ResolveResult;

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
    /// The unit of a Real connector (`ssc:Real unit=`).
    pub unit: Option<String>,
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
    /// The lines of `DefaultExperiment` and of the step's annotation (0: absent), for errors.
    pub experiment_line: usize,
    pub step_line: usize,
}

/// The namespaces of SSP 1.0 whose elements are structure.
const SSP_NAMESPACES: [(&[u8], Ns); 5] = [
    (
        b"http://ssp-standard.org/SSP1/SystemStructureDescription",
        Ns::Ssd,
    ),
    (
        b"http://ssp-standard.org/SSP1/SystemStructureCommon",
        Ns::Ssc,
    ),
    (
        b"http://ssp-standard.org/SSP1/SystemStructureParameterValues",
        Ns::Ssv,
    ),
    (
        b"http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
        Ns::Ssm,
    ),
    (
        b"http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
        Ns::Ssb,
    ),
];

/// The annotation types whose content the master reads (the step); any other annotation is
/// skipped whole.
const READ_ANNOTATIONS: [&str; 2] = ["com.opensimulationplatform", "org.openmodelica"];

/// Where an element of the tree comes from: an SSP namespace, or the inside of an
/// annotation the master reads (any namespace).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Ns {
    Ssd,
    Ssc,
    Ssv,
    Ssm,
    Ssb,
    Annotation,
}

/// An element kept from the file: its namespace, local name, unprefixed attributes,
/// children and line.
#[derive(Clone, Debug)]
struct Node {
    ns: Ns,
    name: String,
    attrs: Vec<(String, String)>,
    children: Vec<Node>,
    line: usize,
}

impl Node {
    fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    fn is(&self, ns: Ns, name: &str) -> bool {
        self.ns == ns && self.name == name
    }

    /// Every child `ns:name`, and every such child of a child `ns:wrapper` (SSP wraps lists:
    /// `Elements`, `Connectors`, `Connections`, `ParameterBindings`, ...).
    fn children_in<'a>(
        &'a self,
        wrapper: &'a str,
        ns: Ns,
        name: &'a str,
    ) -> impl Iterator<Item = &'a Node> + 'a {
        self.children
            .iter()
            .filter(move |w| w.ns == Ns::Ssd && w.name == wrapper)
            .flat_map(|w| w.children.iter())
            .filter(move |c| c.is(ns, name))
    }
}

/// Reads `xml` into a tree of the elements that are structure; errors name `file` and the
/// line. Checks that the file is well-formed to its end and its root is `root` (local name)
/// in the namespace `root_ns`.
fn read_tree(xml: &str, file: &Path, root: &str, root_ns: Ns) -> Result<Node, String> {
    let line_of = |pos: u64| {
        xml.as_bytes()[..(pos as usize).min(xml.len())]
            .iter()
            .filter(|&&b| b == b'\n')
            .count()
            + 1
    };
    let at = |line: usize| format!("{}:{line}", file.display());
    let root_qname = format!("{}:{root}", prefix_of(root_ns));
    let mut reader = NsReader::from_str(xml);
    // The open elements: qualified name, line, and the kept node (None: skipped), with
    // whether it is inside an annotation the master reads.
    let mut open: Vec<(String, usize, Option<Node>, bool)> = Vec::new();
    let mut tree: Option<Node> = None;
    loop {
        let pos = reader.buffer_position();
        let (resolved, event) = match reader.read_resolved_event() {
            Ok(r) => r,
            Err(e) => {
                let line = line_of(reader.buffer_position());
                return Err(format!("{}: not well-formed XML: {e}", at(line)));
            }
        };
        let ns = match resolved {
            ResolveResult::Bound(ns) => SSP_NAMESPACES
                .iter()
                .find(|(uri, _)| *uri == ns.as_ref())
                .map(|(_, n)| *n),
            ResolveResult::Unbound => None,
            ResolveResult::Unknown(prefix) => {
                return Err(format!(
                    "{}: not well-formed XML: the namespace prefix '{}' is not declared",
                    at(line_of(pos)),
                    String::from_utf8_lossy(&prefix)
                ));
            }
        };
        let line = line_of(pos);
        match event {
            Event::Start(ref e) | Event::Empty(ref e) => {
                let empty = matches!(event, Event::Empty(_));
                let qname = String::from_utf8_lossy(e.name().as_ref()).into_owned();
                let local = String::from_utf8_lossy(e.local_name().as_ref()).into_owned();
                let (parent_kept, in_annotation) = match open.last() {
                    Some((_, _, node, inside)) => (node.is_some(), *inside),
                    None => {
                        if tree.is_some() {
                            return Err(format!(
                                "{}: not well-formed XML: <{qname}> after the root element ended",
                                at(line)
                            ));
                        }
                        if local != root || ns != Some(root_ns) {
                            return Err(format!(
                                "{}: the root element is <{qname}>, not <{root_qname}> of SSP 1.0 \
                                 (namespace {})",
                                at(line),
                                String::from_utf8_lossy(namespace_of(root_ns))
                            ));
                        }
                        (true, false)
                    }
                };
                let node_ns = match ns {
                    Some(n) if parent_kept && !in_annotation => Some(n),
                    _ if parent_kept && in_annotation => Some(Ns::Annotation),
                    _ => None,
                };
                let mut node = None;
                let mut inside = in_annotation;
                if let Some(node_ns) = node_ns {
                    let mut attrs = Vec::new();
                    for a in e.attributes() {
                        let a = a.map_err(|e| {
                            format!("{}: not well-formed XML (attribute): {e}", at(line))
                        })?;
                        // SSP's attributes have no prefix; namespace declarations and
                        // other vendors' attributes are not structure.
                        if a.key.prefix().is_some() || a.key.as_ref() == b"xmlns" {
                            continue;
                        }
                        let value = a
                            .unescape_value()
                            .map_err(|e| {
                                format!("{}: not well-formed XML (attribute value): {e}", at(line))
                            })?
                            .into_owned();
                        attrs.push((String::from_utf8_lossy(a.key.as_ref()).into_owned(), value));
                    }
                    let n = Node {
                        ns: node_ns,
                        name: local,
                        attrs,
                        children: Vec::new(),
                        line,
                    };
                    if n.is(Ns::Ssc, "Annotation") {
                        if n.attr("type")
                            .is_some_and(|t| READ_ANNOTATIONS.contains(&t))
                        {
                            inside = true;
                            node = Some(n);
                        }
                    } else {
                        node = Some(n);
                    }
                }
                if empty {
                    match (node, open.last_mut()) {
                        (Some(n), Some((_, _, Some(parent), _))) => parent.children.push(n),
                        (Some(n), None) => tree = Some(n),
                        _ => {}
                    }
                } else {
                    open.push((qname, line, node, inside));
                }
            }
            Event::End(_) => {
                let (_, _, node, _) = open.pop().expect("quick-xml checks end tags");
                match (node, open.last_mut()) {
                    (Some(n), Some((_, _, Some(parent), _))) => parent.children.push(n),
                    (Some(n), None) => tree = Some(n),
                    _ => {}
                }
            }
            Event::Eof => {
                if let Some((name, opened, _, _)) = open.last() {
                    return Err(format!(
                        "{}: the file ends inside <{name}> (opened at line {opened}): it is \
                         truncated or not well-formed XML",
                        at(line_of(xml.trim_end().len() as u64))
                    ));
                }
                return tree.ok_or_else(|| {
                    format!(
                        "{}: no <{root_qname}> element: the file is empty or not an SSP file",
                        at(line_of(xml.len() as u64))
                    )
                });
            }
            _ => {}
        }
    }
}

fn prefix_of(ns: Ns) -> &'static str {
    match ns {
        Ns::Ssd => "ssd",
        Ns::Ssc => "ssc",
        Ns::Ssv => "ssv",
        Ns::Ssm => "ssm",
        Ns::Ssb => "ssb",
        Ns::Annotation => "",
    }
}

fn namespace_of(ns: Ns) -> &'static [u8] {
    SSP_NAMESPACES
        .iter()
        .find(|(_, n)| *n == ns)
        .map_or(b"", |(uri, _)| uri)
}

/// A finite Real attribute, `default` when absent.
fn real_attr(
    node: &Node,
    key: &str,
    default: f64,
    at: &dyn Fn(usize) -> String,
) -> Result<f64, String> {
    match node.attr(key) {
        None => Ok(default),
        Some(v) => match v.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => Ok(x),
            _ => Err(format!(
                "{}: {key}=\"{v}\" is not a finite number",
                at(node.line)
            )),
        },
    }
}

/// A time or step attribute: a finite number, not negative.
fn time_attr(node: &Node, key: &str, at: &dyn Fn(usize) -> String) -> Result<Option<f64>, String> {
    node.attr(key)
        .map(|v| match v.trim().parse::<f64>() {
            Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
            Ok(_) => Err(format!(
                "{}: {key}=\"{v}\" must be a finite number of seconds, not negative",
                at(node.line)
            )),
            Err(_) => Err(format!("{}: {key}=\"{v}\" is not a number", at(node.line))),
        })
        .transpose()
}

fn need<'a>(node: &'a Node, key: &str, at: &dyn Fn(usize) -> String) -> Result<&'a str, String> {
    node.attr(key).ok_or_else(|| {
        format!(
            "{}: <{}:{}> has no {key} attribute",
            at(node.line),
            prefix_of(node.ns),
            node.name
        )
    })
}

/// The step annotations among the `ssd:Annotations` of `node`: (value, what gave it, line).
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

fn parameter_value(
    p: &Node,
    pname: &str,
    at: &dyn Fn(usize) -> String,
) -> Result<ParamValue, String> {
    let Some(v) = p.children.iter().find(|c| {
        c.ns == Ns::Ssv
            && matches!(
                c.name.as_str(),
                "Real" | "Integer" | "Boolean" | "String" | "Enumeration"
            )
    }) else {
        return Err(format!(
            "{}: parameter '{pname}' has no ssv:Real, ssv:Integer, ssv:Boolean, ssv:String or \
             ssv:Enumeration value",
            at(p.line)
        ));
    };
    let raw = need(v, "value", at)?;
    let bad = || {
        format!(
            "{}: parameter '{pname}': '{raw}' is not a valid {}",
            at(v.line),
            v.name
        )
    };
    Ok(match v.name.as_str() {
        "Real" => match raw.trim().parse::<f64>() {
            Ok(x) if x.is_finite() => ParamValue::Real(x),
            Ok(_) => {
                return Err(format!(
                    "{}: parameter '{pname}': '{raw}' is not a finite number",
                    at(v.line)
                ));
            }
            Err(_) => return Err(bad()),
        },
        "Integer" => ParamValue::Integer(raw.trim().parse().map_err(|_| bad())?),
        "Boolean" => ParamValue::Boolean(match raw.trim() {
            "true" | "1" => true,
            "false" | "0" => false,
            _ => return Err(bad()),
        }),
        // An Enumeration's value is the name of its item: the master looks it up in the
        // FMU's type of the variable.
        _ => ParamValue::String(raw.to_string()),
    })
}

/// A relative URI reference as a path: `%XX` escapes decoded (`file:` URIs are not
/// relative and are refused by the caller's lookup).
pub fn decode_uri(uri: &str) -> String {
    let bytes = uri.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i] == b'%'
            && i + 2 < bytes.len()
            && bytes[i + 1].is_ascii_hexdigit()
            && bytes[i + 2].is_ascii_hexdigit()
            && let Ok(b) = u8::from_str_radix(&uri[i + 1..i + 3], 16)
        {
            out.push(b);
            i += 3;
            continue;
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// The parameters of an `ssv:ParameterSet` node, in order.
fn parameter_set(
    set: &Node,
    at: &dyn Fn(usize) -> String,
    out: &mut Vec<(String, ParamValue, usize)>,
) -> Result<(), String> {
    let params = set
        .children
        .iter()
        .filter(|w| w.is(Ns::Ssv, "Parameters"))
        .flat_map(|w| w.children.iter())
        .filter(|p| p.is(Ns::Ssv, "Parameter"));
    for p in params {
        let pname = need(p, "name", at)?.to_string();
        let value = parameter_value(p, &pname, at)?;
        out.push((pname, value, p.line));
    }
    Ok(())
}

/// Reads a file that a `source=` attribute of `node` names, relative to `dir`, as a tree
/// whose root is `root` in `ns`; also how its errors name its lines.
fn read_file(
    dir: &Path,
    source: &str,
    root: &str,
    ns: Ns,
    node: &Node,
    at: &dyn Fn(usize) -> String,
) -> Result<(Node, impl Fn(usize) -> String + 'static), String> {
    let path = dir.join(decode_uri(source));
    let xml = std::fs::read_to_string(&path).map_err(|e| {
        format!(
            "{}: source=\"{source}\": {}: {e}",
            at(node.line),
            path.display()
        )
    })?;
    let tree = read_tree(&xml, &path, root, ns)?;
    Ok((tree, move |line: usize| {
        format!("{}:{line}", path.display())
    }))
}

/// Renames (and for Reals, transforms) bound values by an `ssm:ParameterMapping`: an entry
/// maps a name of the parameter source to a parameter of the component, optionally through
/// an ssc:LinearTransformation; unmapped values keep their names.
fn apply_mapping(
    mapping: &Node,
    at: &dyn Fn(usize) -> String,
    values: &mut [(String, ParamValue, usize)],
) -> Result<(), String> {
    for entry in mapping
        .children
        .iter()
        .filter(|e| e.is(Ns::Ssm, "MappingEntry"))
    {
        let source = need(entry, "source", at)?;
        let target = need(entry, "target", at)?;
        let mut transformation = None;
        for t in entry.children.iter().filter(|t| t.ns == Ns::Ssc) {
            match t.name.as_str() {
                "LinearTransformation" => {
                    transformation = Some((
                        real_attr(t, "factor", 1.0, at)?,
                        real_attr(t, "offset", 0.0, at)?,
                    ))
                }
                "BooleanMappingTransformation"
                | "IntegerMappingTransformation"
                | "EnumerationMappingTransformation" => {
                    return Err(format!(
                        "{}: ssc:{} is not supported (only ssc:LinearTransformation)",
                        at(t.line),
                        t.name
                    ));
                }
                _ => {}
            }
        }
        for (name, value, _) in values.iter_mut().filter(|(n, _, _)| n == source) {
            *name = target.to_string();
            if let Some((f, o)) = transformation {
                match value {
                    ParamValue::Real(x) => *x = f * *x + o,
                    other => {
                        return Err(format!(
                            "{}: a LinearTransformation maps Real values, but '{source}' is {other:?}",
                            at(entry.line)
                        ));
                    }
                }
            }
        }
    }
    Ok(())
}

fn component(c: &Node, at: &dyn Fn(usize) -> String, dir: &Path) -> Result<ComponentDesc, String> {
    let mut desc = ComponentDesc {
        name: need(c, "name", at)?.to_string(),
        source: need(c, "source", at)?.to_string(),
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
        if let Some(p) = binding.attr("prefix") {
            return Err(format!(
                "{}: ParameterBinding prefix=\"{p}\" is not supported",
                at(binding.line)
            ));
        }
        let mut values = Vec::new();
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
            let (mapping, map_at): (&Node, Box<dyn Fn(usize) -> String>) = if let Some(source) =
                m.attr("source")
            {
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
            apply_mapping(mapping, &*map_at, &mut values)?;
        }
        desc.parameters.extend(values);
    }
    Ok(desc)
}

/// An end of a connection: a component's connector, or a system's own connector (the
/// system by its qualified prefix: "" for the root, "sub." for a nested system `sub`).
#[derive(Clone, Debug, PartialEq, Eq)]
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

/// The components and connections of `system` and of the systems nested in it, named with
/// their systems' names as prefixes (`sub.b` for component `b` of nested system `sub`).
fn collect(
    system: &Node,
    prefix: &str,
    at: &dyn Fn(usize) -> String,
    dir: &Path,
    components: &mut Vec<ComponentDesc>,
    raw: &mut Vec<RawConnection>,
) -> Result<(), String> {
    if let Some(b) = system
        .children_in("ParameterBindings", Ns::Ssd, "ParameterBinding")
        .next()
    {
        return Err(format!(
            "{}: parameter bindings on a system are not supported (bind them on its components)",
            at(b.line)
        ));
    }
    let mut nested = Vec::new();
    for e in system
        .children
        .iter()
        .filter(|w| w.is(Ns::Ssd, "Elements"))
        .flat_map(|w| w.children.iter())
    {
        if e.is(Ns::Ssd, "Component") {
            let mut c = component(e, at, dir)?;
            c.name = format!("{prefix}{}", c.name);
            components.push(c);
        } else if e.is(Ns::Ssd, "System") {
            let name = need(e, "name", at)?;
            nested.push(name.to_string());
            collect(e, &format!("{prefix}{name}."), at, dir, components, raw)?;
        }
    }
    let end = |element: Option<&str>, connector: &str| match element {
        None | Some("") => End::System(prefix.to_string(), connector.to_string()),
        Some(e) if nested.iter().any(|n| n == e) => {
            End::System(format!("{prefix}{e}."), connector.to_string())
        }
        Some(e) => End::Component(format!("{prefix}{e}"), connector.to_string()),
    };
    for con in system.children_in("Connections", Ns::Ssd, "Connection") {
        let mut transformation = None;
        let mut mapping = None;
        for t in con.children.iter().filter(|t| t.ns == Ns::Ssc) {
            match t.name.as_str() {
                "LinearTransformation" => {
                    let factor = real_attr(t, "factor", 1.0, at)?;
                    let offset = real_attr(t, "offset", 0.0, at)?;
                    transformation = Some((factor, offset));
                }
                "BooleanMappingTransformation"
                | "IntegerMappingTransformation"
                | "EnumerationMappingTransformation" => {
                    let mut entries = Vec::new();
                    for e in t.children.iter().filter(|e| e.is(Ns::Ssc, "MapEntry")) {
                        entries.push((
                            need(e, "source", at)?.to_string(),
                            need(e, "target", at)?.to_string(),
                        ));
                    }
                    mapping = Some(MappingDesc {
                        kind: t.name.trim_end_matches("MappingTransformation").to_string(),
                        entries,
                        line: t.line,
                    });
                }
                _ => {}
            }
        }
        raw.push(RawConnection {
            from: end(con.attr("startElement"), need(con, "startConnector", at)?),
            to: end(con.attr("endElement"), need(con, "endConnector", at)?),
            transformation,
            mapping,
            suppress: con.attr("suppressUnitConversion") == Some("true"),
            line: con.line,
        });
    }
    Ok(())
}

/// The connections between components, each traced back through the systems' own
/// connectors to the component output it starts at (transformations composed along the
/// way). A chain that starts at a system connector nothing feeds is left out: its input
/// keeps its start value.
fn flatten(
    raw: &[RawConnection],
    at: &dyn Fn(usize) -> String,
) -> Result<Vec<ConnectionDesc>, String> {
    let mut out = Vec::new();
    for c in raw {
        let End::Component(end_element, end_connector) = &c.to else {
            continue;
        };
        let mut from = c.from.clone();
        let mut transformation = c.transformation;
        let mut mapping = c.mapping.clone();
        let mut suppress = c.suppress;
        let mut hops = 0;
        let start = loop {
            match &from {
                End::Component(e, k) => break Some((e.clone(), k.clone())),
                End::System(..) => {
                    let mut feeding = raw.iter().filter(|r| r.to == from);
                    let Some(f) = feeding.next() else {
                        break None;
                    };
                    if let Some(g) = feeding.next() {
                        return Err(format!(
                            "{}: a system connector is connected twice (also at line {})",
                            at(g.line),
                            f.line
                        ));
                    }
                    hops += 1;
                    if hops > raw.len() {
                        return Err(format!(
                            "{}: the connections through system connectors form a cycle",
                            at(c.line)
                        ));
                    }
                    // This connection follows f: value = t_c(t_f(x)).
                    transformation = match (f.transformation, transformation) {
                        (None, t) | (t, None) => t,
                        (Some((f1, o1)), Some((f2, o2))) => Some((f2 * f1, f2 * o1 + o2)),
                    };
                    suppress |= f.suppress;
                    if let Some(m) = &f.mapping {
                        if mapping.is_some() {
                            return Err(format!(
                                "{}: two mapping transformations on one path through system \
                                 connectors are not supported (the other at line {})",
                                at(c.line),
                                m.line
                            ));
                        }
                        mapping = Some(m.clone());
                    }
                    from = f.from.clone();
                }
            }
        };
        if let Some((start_element, start_connector)) = start {
            out.push(ConnectionDesc {
                start_element,
                start_connector,
                end_element: end_element.clone(),
                end_connector: end_connector.clone(),
                transformation,
                suppress_unit_conversion: suppress,
                mapping,
                line: c.line,
            });
        }
    }
    Ok(out)
}

impl SystemDesc {
    pub fn parse(xml: &str, file: &Path) -> Result<SystemDesc, String> {
        Self::parse_in(xml, file, file.parent().unwrap_or(Path::new(".")))
    }

    /// Reads a system whose relative references (parameter files) resolve in `dir`; `file`
    /// is the name its errors give.
    pub fn parse_in(xml: &str, file: &Path, dir: &Path) -> Result<SystemDesc, String> {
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
        collect(system, "", &at, dir, &mut sys.components, &mut raw)?;
        sys.connections = flatten(&raw, &at)?;
        for unit in root.children_in("Units", Ns::Ssc, "Unit") {
            let name = need(unit, "name", &at)?.to_string();
            let mut desc = UnitDesc {
                name,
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
                desc.factor = real_attr(base, "factor", 1.0, &at)?;
                desc.offset = real_attr(base, "offset", 0.0, &at)?;
                if desc.factor == 0.0 {
                    return Err(format!("{}: a unit's factor cannot be 0", at(base.line)));
                }
            }
            if sys.units.iter().any(|u| u.name == desc.name) {
                return Err(format!(
                    "{}: unit '{}' is defined twice",
                    at(unit.line),
                    desc.name
                ));
            }
            sys.units.push(desc);
        }
        let mut steps = Vec::new();
        step_annotations(&root, &at, &mut steps)?;
        step_annotations(system, &at, &mut steps)?;
        if let Some(exp) = root
            .children
            .iter()
            .find(|c| c.is(Ns::Ssd, "DefaultExperiment"))
        {
            sys.start_time = time_attr(exp, "startTime", &at)?.unwrap_or(0.0);
            sys.stop_time = time_attr(exp, "stopTime", &at)?;
            sys.experiment_line = exp.line;
            if let Some(stop) = sys.stop_time
                && stop <= sys.start_time
            {
                return Err(format!(
                    "{}: stopTime {stop} is not after startTime {}",
                    at(exp.line),
                    sys.start_time
                ));
            }
            step_annotations(exp, &at, &mut steps)?;
        }
        if let Some((h, from, line)) = steps.first() {
            if let Some((other, from2, line2)) = steps.iter().find(|(x, _, _)| x != h) {
                return Err(format!(
                    "{}: {from2} {other} disagrees with {from} {h} at line {line}",
                    at(*line2)
                ));
            }
            sys.step_size = Some(*h);
            sys.step_from = from.clone();
            sys.step_line = *line;
        }
        if sys.components.is_empty() {
            return Err(format!("{}: the system has no components", file.display()));
        }
        Ok(sys)
    }
}
