//! The SSD as a tree of the elements that are structure: SSP-namespace elements and the
//! inside of the annotations the master reads, each with its line; and the typed reads of
//! attributes, with errors naming file and line.

use std::path::Path;

use quick_xml::NsReader;
use quick_xml::events::Event;
use quick_xml::name::ResolveResult;

/// The namespaces of SSP 1.0 whose elements are structure.
pub(super) const SSP_NAMESPACES: [(&[u8], Ns); 5] = [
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
pub(super) const READ_ANNOTATIONS: [&str; 2] = ["com.opensimulationplatform", "org.openmodelica"];

/// Where an element of the tree comes from: an SSP namespace, or the inside of an
/// annotation the master reads (any namespace).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Ns {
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
pub(super) struct Node {
    pub(super) ns: Ns,
    pub(super) name: String,
    pub(super) attrs: Vec<(String, String)>,
    pub(super) children: Vec<Node>,
    pub(super) line: usize,
}

impl Node {
    pub(super) fn attr(&self, key: &str) -> Option<&str> {
        self.attrs
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }

    pub(super) fn is(&self, ns: Ns, name: &str) -> bool {
        self.ns == ns && self.name == name
    }

    /// Every child `ns:name`, and every such child of a child `ns:wrapper` (SSP wraps lists:
    /// `Elements`, `Connectors`, `Connections`, `ParameterBindings`, ...).
    pub(super) fn children_in<'a>(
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
pub(super) fn read_tree(xml: &str, file: &Path, root: &str, root_ns: Ns) -> Result<Node, String> {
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

pub(super) fn prefix_of(ns: Ns) -> &'static str {
    match ns {
        Ns::Ssd => "ssd",
        Ns::Ssc => "ssc",
        Ns::Ssv => "ssv",
        Ns::Ssm => "ssm",
        Ns::Ssb => "ssb",
        Ns::Annotation => "",
    }
}

pub(super) fn namespace_of(ns: Ns) -> &'static [u8] {
    SSP_NAMESPACES
        .iter()
        .find(|(_, n)| *n == ns)
        .map_or(b"", |(uri, _)| uri)
}

/// A finite Real attribute, `default` when absent.
pub(super) fn real_attr(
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
pub(super) fn time_attr(
    node: &Node,
    key: &str,
    at: &dyn Fn(usize) -> String,
) -> Result<Option<f64>, String> {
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

pub(super) fn need<'a>(
    node: &'a Node,
    key: &str,
    at: &dyn Fn(usize) -> String,
) -> Result<&'a str, String> {
    node.attr(key).ok_or_else(|| {
        format!(
            "{}: <{}:{}> has no {key} attribute",
            at(node.line),
            prefix_of(node.ns),
            node.name
        )
    })
}
