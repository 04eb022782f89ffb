//! Parameter values: inline `ssv` values of every type, `.ssv` files, `.ssm` mappings and
//! percent-encoded sources.

use std::path::{Path, PathBuf};

use super::tree::*;
use super::{BoundValue, ParamValue};

pub(super) fn parameter_value(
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
        "String" => ParamValue::String(raw.to_string()),
        // An Enumeration's value is the name of its item: the master looks it up in the
        // FMU's type of the variable.
        _ => ParamValue::Enumeration(raw.to_string()),
    })
}

/// The parameters of an `ssv:ParameterSet` node, in order.
pub(super) fn parameter_set(
    set: &Node,
    at: &dyn Fn(usize) -> String,
    out: &mut Vec<BoundValue>,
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
        // SSP 1.0: an ssv:Real's unit= is the unit its value is given in.
        let unit = p
            .children
            .iter()
            .find(|c| c.is(Ns::Ssv, "Real"))
            .and_then(|r| r.attr("unit"))
            .map(str::to_string);
        out.push((pname, value, p.line, unit));
    }
    Ok(())
}

/// Reads a file that a `source=` attribute of `node` names, relative to `dir`, as a tree
/// whose root is `root` in `ns`; also how its errors name its lines.
pub(super) fn read_file(
    dir: &Within,
    source: &str,
    root: &str,
    ns: Ns,
    node: &Node,
    at: &dyn Fn(usize) -> String,
) -> Result<(Node, impl Fn(usize) -> String + 'static), String> {
    let path = dir.resolve(source, &at(node.line))?;
    dir.read.borrow_mut().push(path.clone());
    let xml = read_bounded(&path).map_err(|e| {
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

/// A parameter of a standalone parameter file: its name as the file gives it, its value,
/// its line and the `unit=` of a Real.
#[derive(Clone, Debug, PartialEq)]
pub struct FileParameter {
    pub name: String,
    pub value: ParamValue,
    pub line: usize,
    pub unit: Option<String>,
}

/// The parameters of a `.ssv` file read on its own (a sweep's or a Python simulation's
/// base set), in order; a malformed file, a value not of its type and a name given twice
/// are refused naming the file and the line.
pub fn read_parameter_file(path: &Path) -> Result<Vec<FileParameter>, String> {
    let xml = read_bounded(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let set = read_tree(&xml, path, "ParameterSet", Ns::Ssv)?;
    let at = |line: usize| format!("{}:{line}", path.display());
    let mut values = Vec::new();
    parameter_set(&set, &at, &mut values)?;
    let mut out: Vec<FileParameter> = Vec::with_capacity(values.len());
    for (name, value, line, unit) in values {
        if let Some(first) = out.iter().find(|p| p.name == name) {
            return Err(format!(
                "{}: parameter '{name}' is given a second time (first at line {})",
                at(line),
                first.line
            ));
        }
        out.push(FileParameter {
            name,
            value,
            line,
            unit,
        });
    }
    Ok(out)
}

/// Renames (and for Reals, transforms) bound values by an `ssm:ParameterMapping`: an entry
/// maps a name of the parameter source to a parameter of the component, optionally through
/// an ssc:LinearTransformation; unmapped values keep their names. Returns, per value,
/// whether an entry renamed it.
pub(super) fn apply_mapping(
    mapping: &Node,
    at: &dyn Fn(usize) -> String,
    values: &mut [BoundValue],
) -> Result<Vec<bool>, String> {
    let mut mapped = vec![false; values.len()];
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
        for (i, (name, value, _, unit)) in values.iter_mut().enumerate() {
            // An entry maps a name of the source: not one another entry produced.
            if mapped[i] || name != source {
                continue;
            }
            mapped[i] = true;
            *name = target.to_string();
            if let Some((f, o)) = transformation {
                match value {
                    // The transformation is the conversion: its result is in the
                    // parameter's own unit.
                    ParamValue::Real(x) => {
                        *x = f * *x + o;
                        *unit = None;
                    }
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
    Ok(mapped)
}

/// Where the `source=` references of a system file resolve: the folder of its SSD (an
/// unpacked archive's, or the user's own), and whether they may name files outside it.
#[derive(Clone, Debug)]
pub struct Within {
    pub dir: PathBuf,
    /// Any file of this machine may be named (`--allow-outside-sources`).
    pub outside: bool,
    /// The archive the folder was unpacked from, for messages.
    pub archive: Option<PathBuf>,
    /// The parameter files read so far.
    pub(super) read: std::cell::RefCell<Vec<PathBuf>>,
}

impl Within {
    /// The user's folder `dir`.
    pub fn folder(dir: PathBuf, outside: bool) -> Within {
        Within {
            dir,
            outside,
            archive: None,
            read: Default::default(),
        }
    }

    /// The folder `dir` that `archive` was unpacked into: its references stay inside.
    pub fn unpacked(dir: PathBuf, archive: PathBuf) -> Within {
        Within {
            archive: Some(archive),
            ..Within::folder(dir, false)
        }
    }

    /// A `source=` reference as a path: percent-decoded (a space is `%20`), and inside the
    /// folder, lexically and, for a file that exists, through its links too, unless
    /// `outside`. A bad escape or a path that leaves is refused naming where it was
    /// written (`at`).
    pub fn resolve(&self, source: &str, at: &str) -> Result<PathBuf, String> {
        let quoted = crate::quote::clip(source);
        let decoded =
            crate::percent::decode(source).map_err(|e| format!("{at}: source=\"{quoted}\" {e}"))?;
        if self.outside {
            return Ok(self.dir.join(decoded));
        }
        let leaves = || match &self.archive {
            Some(archive) => format!(
                "{at}: source=\"{quoted}\" leaves the archive {}",
                archive.display()
            ),
            None => format!(
                "{at}: source=\"{quoted}\" leaves the system's folder {} \
                 (--allow-outside-sources, allow_outside_sources=True in Python, lets a system \
                 file name files outside its folder)",
                self.dir.display()
            ),
        };
        let path = crate::archive::inside(&self.dir, &decoded).ok_or_else(leaves)?;
        if let (Ok(real), Ok(root)) = (path.canonicalize(), self.dir.canonicalize())
            && !real.starts_with(&root)
        {
            return Err(leaves());
        }
        Ok(path)
    }
}

/// The largest system or parameter file read, in bytes: far beyond any real one.
pub const MAX_FILE_BYTES: u64 = 256 << 20;

/// The text of a system or parameter file: a regular file (not a device or a pipe) of at
/// most [`MAX_FILE_BYTES`].
pub fn read_bounded(path: &Path) -> std::io::Result<String> {
    use std::io::{Error, Read};
    let file = std::fs::File::open(path)?;
    let meta = file.metadata()?;
    if !meta.is_file() {
        return Err(Error::other("not a regular file"));
    }
    let mut text = String::new();
    file.take(MAX_FILE_BYTES + 1).read_to_string(&mut text)?;
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(Error::other(format!(
            "larger than the bound of {} MiB for a system or parameter file",
            MAX_FILE_BYTES >> 20
        )));
    }
    Ok(text)
}
