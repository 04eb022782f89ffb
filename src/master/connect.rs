//! What a connection does to a value on its way: mapping transformations and unit
//! conversion through the system's units.

use super::*;

impl Simulation {
    /// The (source, target) values of a connection's mapping transformation, checked
    /// against the type of its ends; Enumeration items by name in each end's type.
    pub(super) fn mapping(
        desc: &SystemDesc,
        components: &[Component],
        con: &ssd::ConnectionDesc,
        m: &ssd::MappingDesc,
        from: &crate::importer::description::ScalarVariable,
        to: &crate::importer::description::ScalarVariable,
    ) -> Result<Vec<(f64, f64)>> {
        let at = format!("{}:{}", desc.file.display(), m.line);
        if m.kind != from.type_label() {
            bail!(
                "{at}: ssc:{}MappingTransformation on a connection of {} variables",
                m.kind,
                from.type_label()
            );
        }
        let md = |element: &str| {
            component_index(components, element).map(|u| &components[u].fmu.description)
        };
        let value = |text: &str,
                     var: &crate::importer::description::ScalarVariable,
                     element: &str|
         -> Result<f64> {
            let v = match m.kind.as_str() {
                "Integer" => text.trim().parse::<i32>().ok(),
                "Boolean" => match text.trim() {
                    "true" | "1" => Some(1),
                    "false" | "0" => Some(0),
                    _ => None,
                },
                _ => md(element).and_then(|d| d.enumeration_value(var, text.trim())),
            };
            v.map(f64::from).ok_or_else(|| {
                anyhow!(
                    "{at}: map entry value '{text}' is not {} of '{element}.{}'",
                    if m.kind == "Enumeration" {
                        "an item of the type"
                    } else {
                        "a valid value"
                    },
                    var.name
                )
            })
        };
        m.entries
            .iter()
            .map(|(s, t)| {
                Ok((
                    value(s, from, &con.start_element)?,
                    value(t, to, &con.end_element)?,
                ))
            })
            .collect()
    }

    /// What a connection does to its value: (factor, offset) from its LinearTransformation,
    /// else from the units of its two ends (the SSD connector's unit, else the FMU
    /// variable's), converted through the system's `ssd:Units` unless suppressed. Units of
    /// other base units are refused by name.
    pub(super) fn conversion(
        desc: &SystemDesc,
        components: &[Component],
        con: &ssd::ConnectionDesc,
    ) -> Result<(f64, f64)> {
        if let Some(t) = con.transformation {
            return Ok(t);
        }
        if con.suppress_unit_conversion {
            return Ok((1.0, 0.0));
        }
        // The unit, and whether the system file declares it (else the FMU does).
        let unit = |element: &str, connector: &str| -> Option<(String, bool)> {
            let declared = desc
                .components
                .iter()
                .find(|c| c.name == element)
                .and_then(|c| c.connectors.iter().find(|k| k.name == connector))
                .and_then(|k| k.unit.clone());
            match declared {
                Some(d) => Some((d, true)),
                None => {
                    let u = component_index(components, element)?;
                    let var = components[u].fmu.description.variable(connector)?;
                    var.unit.clone().map(|d| (d, false))
                }
            }
        };
        let (Some((from, from_ssd)), Some((to, to_ssd))) = (
            unit(&con.start_element, &con.start_connector),
            unit(&con.end_element, &con.end_connector),
        ) else {
            return Ok((1.0, 0.0));
        };
        if from == to {
            return Ok((1.0, 0.0));
        }
        let known = |name: &str| desc.units.iter().any(|u| u.name == name);
        // Units only the FMUs name, and the system does not define, are taken as they are.
        if !(from_ssd || to_ssd || known(&from) && known(&to)) {
            return Ok((1.0, 0.0));
        }
        let at = format!("{}:{}", desc.file.display(), con.line);
        let ends = format!(
            "'{}.{}' [{from}] -> '{}.{}' [{to}]",
            con.start_element, con.start_connector, con.end_element, con.end_connector
        );
        let defined = |name: &str| {
            desc.units.iter().find(|u| u.name == name).ok_or_else(|| {
                anyhow!(
                    "{at}: {ends}: unit '{name}' is not defined in the system's ssd:Units, so \
                     it cannot be converted"
                )
            })
        };
        let (a, b) = (defined(&from)?, defined(&to)?);
        if a.exponents != b.exponents {
            bail!(
                "{at}: {ends}: the units '{from}' and '{to}' are incompatible (other base units)"
            );
        }
        // SI = f_a x + o_a = f_b y + o_b.
        Ok((a.factor / b.factor, (a.offset - b.offset) / b.factor))
    }
}

pub(super) fn with_article(word: &str) -> String {
    let article = if word.starts_with(['a', 'e', 'i', 'o', 'u', 'A', 'E', 'I', 'O', 'U']) {
        "an"
    } else {
        "a"
    };
    format!("{article} {word}")
}
