//! The SSD as a tree of the elements that are structure: SSP-namespace elements and the
//! inside of the annotations the master reads, each with its line; and the typed reads of
//! attributes, with errors naming file and line.

use std::path::Path;

use quick_xml::NsReader;
use quick_xml::events::{BytesStart, Event};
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

/// How deep the elements of an SSP file may nest: ample for [`super::MAX_SYSTEM_DEPTH`]
/// systems (two levels each) with their annotations, and far below what XML readers and
/// the stack allow.
pub const MAX_XML_DEPTH: usize = 1000;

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
    let mut tree = TreeReader {
        xml,
        file,
        root,
        root_ns,
        root_qname: format!("{}:{root}", prefix_of(root_ns)),
        open: Vec::new(),
        tree: None,
        counted: std::cell::Cell::new((0, 1)),
    };
    let mut reader = NsReader::from_str(xml);
    let mut events = 0u64;
    loop {
        events += 1;
        // A file of hundreds of megabytes takes seconds: Ctrl-C must not wait for it.
        if events.is_multiple_of(4096) && crate::interrupt::interrupted() {
            return Err(format!("{}: interrupted while reading it", file.display()));
        }
        let pos = reader.buffer_position();
        let (resolved, event) = match reader.read_resolved_event() {
            Ok(r) => r,
            Err(e) => {
                let line = tree.line_of(reader.buffer_position());
                return Err(format!("{}: not well-formed XML: {e}", tree.at(line)));
            }
        };
        let ns = tree.namespace(resolved, pos)?;
        let line = tree.line_of(pos);
        match event {
            Event::Start(ref e) => tree.start(e, ns, line, false)?,
            Event::Empty(ref e) => tree.start(e, ns, line, true)?,
            Event::End(_) => {
                let open = tree.open.pop().expect("quick-xml checks end tags");
                tree.close(open.node);
            }
            Event::Eof => return tree.finish(),
            _ => {}
        }
    }
}

/// An element not yet closed: its qualified name and line (a file cut short names them),
/// the node kept of it (None: skipped with everything inside), and whether it is inside an
/// annotation the master reads.
struct Open {
    qname: String,
    line: usize,
    node: Option<Node>,
    in_annotation: bool,
}

/// The state of `read_tree`: what the file must be, and the tree read so far.
struct TreeReader<'a> {
    xml: &'a str,
    file: &'a Path,
    root: &'a str,
    root_ns: Ns,
    root_qname: String,
    open: Vec<Open>,
    tree: Option<Node>,
    /// (position, its line): lines are counted from the last position asked for, so a
    /// file is counted once, not once per element.
    counted: std::cell::Cell<(usize, usize)>,
}

impl TreeReader<'_> {
    fn line_of(&self, pos: u64) -> usize {
        let pos = (pos as usize).min(self.xml.len());
        let (mut from, mut line) = self.counted.get();
        if pos < from {
            (from, line) = (0, 1);
        }
        line += self.xml.as_bytes()[from..pos]
            .iter()
            .filter(|&&b| b == b'\n')
            .count();
        self.counted.set((pos, line));
        line
    }

    fn at(&self, line: usize) -> String {
        format!("{}:{line}", self.file.display())
    }

    /// The SSP namespace of an element (None: another namespace, or none); an undeclared
    /// prefix makes the file not well-formed.
    fn namespace(&self, resolved: ResolveResult, pos: u64) -> Result<Option<Ns>, String> {
        match resolved {
            ResolveResult::Bound(ns) => Ok(SSP_NAMESPACES
                .iter()
                .find(|(uri, _)| *uri == ns.as_ref())
                .map(|(_, n)| *n)),
            ResolveResult::Unbound => Ok(None),
            ResolveResult::Unknown(prefix) => Err(format!(
                "{}: not well-formed XML: the namespace prefix '{}' is not declared",
                self.at(self.line_of(pos)),
                String::from_utf8_lossy(&prefix)
            )),
        }
    }

    /// A start tag (`empty`: an element without content, closed at once).
    fn start(
        &mut self,
        e: &BytesStart,
        ns: Option<Ns>,
        line: usize,
        empty: bool,
    ) -> Result<(), String> {
        let qname = String::from_utf8_lossy(e.name().as_ref()).into_owned();
        if self.open.len() >= MAX_XML_DEPTH {
            return Err(format!(
                "{}: <{}> is nested more than {MAX_XML_DEPTH} elements deep, the bound of an \
                 SSP file",
                self.at(line),
                crate::quote::clip(&qname)
            ));
        }
        let local = String::from_utf8_lossy(e.local_name().as_ref()).into_owned();
        let (parent_kept, in_annotation) = match self.open.last() {
            Some(open) => (open.node.is_some(), open.in_annotation),
            None => {
                self.check_root(&qname, &local, ns, line)?;
                (true, false)
            }
        };
        let node_ns = match ns {
            Some(n) if parent_kept && !in_annotation => Some(n),
            _ if parent_kept && in_annotation => Some(Ns::Annotation),
            _ => None,
        };
        let (node, inside) = match node_ns {
            Some(node_ns) => self.kept(e, node_ns, local, line, in_annotation)?,
            None => (None, in_annotation),
        };
        if empty {
            self.close(node);
        } else {
            self.open.push(Open {
                qname,
                line,
                node,
                in_annotation: inside,
            });
        }
        Ok(())
    }

    /// The first element of the file must be the one root; nothing may follow it.
    fn check_root(
        &self,
        qname: &str,
        local: &str,
        ns: Option<Ns>,
        line: usize,
    ) -> Result<(), String> {
        if self.tree.is_some() {
            return Err(format!(
                "{}: not well-formed XML: <{qname}> after the root element ended",
                self.at(line)
            ));
        }
        if local != self.root || ns != Some(self.root_ns) {
            return Err(format!(
                "{}: the root element is <{qname}>, not <{}> of SSP 1.0 (namespace {})",
                self.at(line),
                self.root_qname,
                String::from_utf8_lossy(namespace_of(self.root_ns))
            ));
        }
        Ok(())
    }

    /// The node of an element under a kept parent, and whether what it holds is inside an
    /// annotation the master reads. An annotation of another type is skipped (None).
    fn kept(
        &self,
        e: &BytesStart,
        ns: Ns,
        name: String,
        line: usize,
        in_annotation: bool,
    ) -> Result<(Option<Node>, bool), String> {
        let node = Node {
            ns,
            name,
            attrs: self.attributes(e, line)?,
            children: Vec::new(),
            line,
        };
        if !node.is(Ns::Ssc, "Annotation") {
            Ok((Some(node), in_annotation))
        } else if node
            .attr("type")
            .is_some_and(|t| READ_ANNOTATIONS.contains(&t))
        {
            Ok((Some(node), true))
        } else {
            Ok((None, in_annotation))
        }
    }

    /// The unprefixed attributes of an element, unescaped. SSP's attributes have no
    /// prefix; namespace declarations and other vendors' attributes are not structure.
    fn attributes(&self, e: &BytesStart, line: usize) -> Result<Vec<(String, String)>, String> {
        let mut attrs = Vec::new();
        for a in e.attributes() {
            let a =
                a.map_err(|e| format!("{}: not well-formed XML (attribute): {e}", self.at(line)))?;
            if a.key.prefix().is_some() || a.key.as_ref() == b"xmlns" {
                continue;
            }
            let value = a
                .unescape_value()
                .map_err(|e| {
                    format!(
                        "{}: not well-formed XML (attribute value): {e}",
                        self.at(line)
                    )
                })?
                .into_owned();
            attrs.push((String::from_utf8_lossy(a.key.as_ref()).into_owned(), value));
        }
        Ok(attrs)
    }

    /// An element closed: its node, if kept, goes to its parent, or is the tree.
    fn close(&mut self, node: Option<Node>) {
        match (node, self.open.last_mut()) {
            (
                Some(n),
                Some(Open {
                    node: Some(parent), ..
                }),
            ) => parent.children.push(n),
            (Some(n), None) => self.tree = Some(n),
            _ => {}
        }
    }

    /// The end of the file: the root must have been read and closed.
    fn finish(self) -> Result<Node, String> {
        if let Some(open) = self.open.last() {
            return Err(format!(
                "{}: the file ends inside <{}> (opened at line {}): it is truncated or not \
                 well-formed XML",
                self.at(self.line_of(self.xml.trim_end().len() as u64)),
                open.qname,
                open.line
            ));
        }
        match self.tree {
            Some(tree) => Ok(tree),
            None => Err(format!(
                "{}: no <{}> element: the file is empty or not an SSP file",
                self.at(self.line_of(self.xml.len() as u64)),
                self.root_qname
            )),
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
