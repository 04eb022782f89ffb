//! The declarations behind every FMU: legal, current in git, and with a GUID that follows
//! the description.

use std::collections::{HashMap, HashSet};

use diffdrive::fmu_models::ALL;

#[test]
fn every_declaration_is_legal() {
    for fmu in ALL {
        let problems = (fmu.problems)();
        assert!(
            problems.is_empty(),
            "{}: {problems:#?}",
            (fmu.info)().model_name
        );
    }
}

#[test]
fn committed_model_descriptions_are_current() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("modelDescription");
    for fmu in ALL {
        let name = (fmu.info)().model_name;
        let path = dir.join(format!("{name}.xml"));
        let committed = std::fs::read_to_string(&path).unwrap_or_else(|e| {
            panic!(
                "{}: {e}; run `cargo run --release -- package`",
                path.display()
            )
        });
        assert!(
            committed == (fmu.model_description)(),
            "{} is stale: run `cargo run --release -- package` and commit it",
            path.display()
        );
    }
}

#[test]
fn guids_are_deterministic_distinct_and_in_the_description() {
    let guids: Vec<String> = ALL.iter().map(|u| (u.guid)()).collect();
    for (fmu, guid) in ALL.iter().zip(&guids) {
        assert_eq!(&(fmu.guid)(), guid);
        assert!((fmu.model_description)().contains(&format!("guid=\"{guid}\"")));
        assert_eq!(guid.len(), 38, "braced UUID: {guid}");
    }
    assert_ne!(guids[0], guids[1]);
}

#[test]
fn documentation_lists_every_variable() {
    for fmu in ALL {
        let html = (fmu.documentation)();
        let xml = (fmu.model_description)();
        for name in xml
            .split("name=\"")
            .skip(1)
            .filter_map(|s| s.split('"').next())
        {
            if xml.contains(&format!("ScalarVariable\n    name=\"{name}\""))
                || xml.contains(&format!("<ScalarVariable name=\"{name}\""))
            {
                assert!(
                    html.contains(&format!("<code>{name}</code>")),
                    "{name} documented"
                );
            }
        }
        assert!(html.contains((fmu.guid)().as_str()));
    }
}

/// The units of a description as FMI 2.0 declares them, each with its display units'
/// (name, factor, offset), and every Real's (variable, description, unit, displayUnit).
#[allow(clippy::type_complexity)]
fn units_and_reals(
    xml: &str,
) -> (
    HashMap<String, Vec<(String, f64, f64)>>,
    Vec<(String, String, Option<String>, Option<String>)>,
) {
    use quick_xml::events::Event;
    let mut reader = quick_xml::Reader::from_str(xml);
    let (mut units, mut reals) = (HashMap::new(), Vec::new());
    let (mut unit, mut variable) = (String::new(), (String::new(), String::new()));
    loop {
        match reader.read_event().unwrap() {
            Event::Start(e) | Event::Empty(e) => {
                let attr = |key: &str| {
                    e.try_get_attribute(key)
                        .unwrap()
                        .map(|a| a.unescape_value().unwrap().into_owned())
                };
                match e.name().as_ref() {
                    b"Unit" => {
                        unit = attr("name").unwrap();
                        units.insert(unit.clone(), Vec::new());
                    }
                    b"DisplayUnit" => {
                        let number =
                            |key, default| attr(key).map_or(default, |s| s.parse().unwrap());
                        units.get_mut(&unit).unwrap().push((
                            attr("name").unwrap(),
                            number("factor", 1.0),
                            number("offset", 0.0),
                        ));
                    }
                    b"ScalarVariable" => {
                        variable = (
                            attr("name").unwrap(),
                            attr("description").unwrap_or_default(),
                        )
                    }
                    b"Real" => reals.push((
                        variable.0.clone(),
                        variable.1.clone(),
                        attr("unit"),
                        attr("displayUnit"),
                    )),
                    _ => {}
                }
            }
            Event::Eof => return (units, reals),
            _ => {}
        }
    }
}

/// FMI 2.0's convention (fmi2Unit.xsd): display value = factor * value + offset, so a
/// quarter turn reads 90 deg and one revolution per minute (2 pi / 60 rad/s) reads 1 rpm.
#[test]
fn display_units_are_declared_with_their_factors() {
    use std::f64::consts::PI;
    let expected = [
        ("rad", "deg", 180.0 / PI),
        ("rad/s", "rpm", 60.0 / (2.0 * PI)),
        ("rad/s", "deg/s", 180.0 / PI),
        ("rad/s2", "deg/s2", 180.0 / PI),
        ("m", "mm", 1e3),
        ("s", "ms", 1e3),
    ];
    let mut seen = HashSet::new();
    for fmu in ALL {
        let name = (fmu.info)().model_name;
        let (units, reals) = units_and_reals(&(fmu.model_description)());
        for (unit, displays) in &units {
            for (display, factor, offset) in displays {
                let &(_, _, want) = expected
                    .iter()
                    .find(|(u, d, _)| u == unit && d == display)
                    .unwrap_or_else(|| {
                        panic!("{name}: display unit {display} of {unit} unexpected")
                    });
                assert!(
                    (factor - want).abs() <= 1e-15 * want && *offset == 0.0,
                    "{name}: {display} = {factor} {unit} + {offset}, expected {want}"
                );
                seen.insert((unit.clone(), display.clone()));
            }
        }
        for (var, _, unit, display) in &reals {
            if let Some(display) = display {
                let unit = unit
                    .as_ref()
                    .unwrap_or_else(|| panic!("{name}.{var}: no unit"));
                assert!(
                    units[unit].iter().any(|(d, ..)| d == display),
                    "{name}.{var}: display unit {display} is not declared under {unit}"
                );
            }
        }
    }
    let conversions = [(PI / 2.0, "deg", 90.0), (2.0 * PI / 60.0, "rpm", 1.0)];
    for (value, display, reads) in conversions {
        let &(_, _, factor) = expected.iter().find(|(_, d, _)| *d == display).unwrap();
        assert!((factor * value - reads).abs() < 1e-12, "{display}");
    }
    assert_eq!(
        seen.len(),
        expected.len(),
        "every display unit is used: {seen:?}"
    );
}

/// What a reader of the paper's figures reads: angles in deg, a wheel's speed in rpm, the
/// body's turn rate in deg/s.
#[test]
fn angles_and_angular_speeds_show_in_display_units() {
    for fmu in ALL {
        let name = (fmu.info)().model_name;
        let html = (fmu.documentation)();
        for (var, description, unit, display) in units_and_reals(&(fmu.model_description)()).1 {
            let want = match unit.as_deref() {
                Some("rad") => "deg",
                Some("rad/s") if description.to_lowercase().contains("wheel") => "rpm",
                Some("rad/s") => "deg/s",
                _ => continue,
            };
            assert_eq!(
                display.as_deref(),
                Some(want),
                "{name}.{var} ({description})"
            );
            let row = format!("<td>{}</td><td>{want}</td>", unit.unwrap());
            let at = html.find(&format!("<code>{var}</code>")).unwrap();
            assert!(
                html[at..].split("</tr>").next().unwrap().contains(&row),
                "{name}.{var}: the documentation's row shows {want}"
            );
        }
    }
}
