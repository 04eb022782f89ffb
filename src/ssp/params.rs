//! Parameter values: inline `ssv` values of every type, `.ssv` files, `.ssm` mappings and
//! percent-encoded sources.

use std::path::Path;

use super::ParamValue;
use super::tree::*;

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
        // An Enumeration's value is the name of its item: the master looks it up in the
        // FMU's type of the variable.
        _ => ParamValue::String(raw.to_string()),
    })
}

/// The parameters of an `ssv:ParameterSet` node, in order.
pub(super) fn parameter_set(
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
pub(super) fn read_file(
    dir: &Path,
    source: &str,
    root: &str,
    ns: Ns,
    node: &Node,
    at: &dyn Fn(usize) -> String,
) -> Result<(Node, impl Fn(usize) -> String + 'static), String> {
    let path = dir.join(decode_source(source, at(node.line))?);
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
/// an ssc:LinearTransformation; unmapped values keep their names. Returns, per value,
/// whether an entry renamed it.
pub(super) fn apply_mapping(
    mapping: &Node,
    at: &dyn Fn(usize) -> String,
    values: &mut [(String, ParamValue, usize)],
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
        for (i, (name, value, _)) in values.iter_mut().enumerate() {
            // An entry maps a name of the source: not one another entry produced.
            if mapped[i] || name != source {
                continue;
            }
            mapped[i] = true;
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
    Ok(mapped)
}

/// A `source=` reference as a relative path: percent-decoded (a space is `%20`), a bad
/// escape refused naming where it was written.
pub(super) fn decode_source(source: &str, at: String) -> Result<String, String> {
    crate::percent::decode(source).map_err(|e| format!("{at}: source=\"{source}\" {e}"))
}
