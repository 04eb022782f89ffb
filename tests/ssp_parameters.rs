//! Parameters of a system of C test FMUs (tests/common/test_fmu.rs): parameter files and
//! percent-encoded sources, range and type errors, parameter mappings, and the prefixes
//! of parameter bindings on components and systems.

#[path = "common/test_fmu.rs"]
mod test_fmu;

use diffdrive::master::Simulation;
use test_fmu::{component, in_system, last, run, step, system};

#[test]
fn parameter_files_percent_encoded_sources_and_clear_parameter_errors() {
    let ssv = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet version="1.0" name="from_file"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssv:Parameters>
    <ssv:Parameter name="u"><ssv:Real value="2"/></ssv:Parameter>
    <ssv:Parameter name="gain"><ssv:Real value="3"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"#;
    let a = r#"<ssd:Component name="a" source="resources/test%20copy.fmu">
  <ssd:ParameterBindings><ssd:ParameterBinding source="resources/a%20params.ssv"/></ssd:ParameterBindings>
</ssd:Component>"#;
    let sys = system(&in_system(
        a,
        "",
        r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
    ));
    let res = sys.dir.path().join("resources");
    std::fs::copy(res.join("test.fmu"), res.join("test copy.fmu")).unwrap();
    std::fs::write(res.join("a params.ssv"), ssv).unwrap();
    let rec = run(&sys, step(0.1));
    assert_eq!(last(&rec, "a.y"), 6.0, "u and gain from the file");
    // A broken parameter file: its own name and line.
    std::fs::write(
        res.join("a params.ssv"),
        ssv.replace("value=\"3\"", "value=\"x\""),
    )
    .unwrap();
    let e = format!("{:#}", Simulation::load(&sys.ssd, step(0.1)).err().unwrap());
    assert!(
        e.contains("a params.ssv:6: parameter 'gain': 'x' is not a valid Real"),
        "{e}"
    );
    // Out of the declared range, or of the wrong type: component, variable and value.
    let refused = |params: &[(&str, &str)], needle: &str| {
        let sys = system(&in_system(
            &component("a", params),
            "",
            r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
        ));
        let e = format!("{:#}", Simulation::load(&sys.ssd, step(0.1)).err().unwrap());
        assert!(
            e.contains(needle) && e.contains("SystemStructure.ssd:"),
            "{needle}: {e}"
        );
    };
    refused(
        &[("gain", "20")],
        "parameter 'a.gain' = 20 is outside its declared range [0, 10]",
    );
    refused(
        &[("gain", "-1")],
        "parameter 'a.gain' = -1 is outside its declared range [0, 10]",
    );
    refused(
        &[("stop_status", "1.5")],
        "parameter 'a.stop_status' is an Integer, but the binding gives a Real 1.5",
    );
}

#[test]
fn parameter_mappings_rename_and_transform_bound_values() {
    let ssm = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssm:ParameterMapping version="1.0"
  xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"
  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssm:MappingEntry source="k_u" target="u"/>
  <ssm:MappingEntry source="k_gain" target="gain"><ssc:LinearTransformation factor="2"/></ssm:MappingEntry>
</ssm:ParameterMapping>
"#;
    let values = r#"<ssd:ParameterValues><ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
      <ssv:Parameter name="k_u"><ssv:Real value="2"/></ssv:Parameter>
      <ssv:Parameter name="k_gain"><ssv:Real value="1.5"/></ssv:Parameter>
    </ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>"#;
    // The same mapping inline (its root declares its namespaces).
    let inline_map = ssm.split_once("?>\n").unwrap().1;
    for mapping in [
        format!("<ssd:ParameterMapping>{inline_map}</ssd:ParameterMapping>"),
        "<ssd:ParameterMapping source=\"resources/map.ssm\"/>".to_string(),
    ] {
        let a = format!(
            r#"<ssd:Component name="a" source="resources/test.fmu">
  <ssd:ParameterBindings><ssd:ParameterBinding>{values}{mapping}</ssd:ParameterBinding></ssd:ParameterBindings>
</ssd:Component>"#
        );
        let sys = system(&in_system(
            &a,
            "",
            r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
        ));
        std::fs::write(sys.dir.path().join("resources/map.ssm"), ssm).unwrap();
        let rec = run(&sys, step(0.1));
        assert_eq!(last(&rec, "a.y"), 6.0, "u = 2, gain = 2 * 1.5: {mapping}");
    }
}

/// A ParameterBinding (its attributes, e.g. `prefix="a."`) of inline Real values.
fn binding(attrs: &str, params: &[(&str, &str)]) -> String {
    let params: String = params
        .iter()
        .map(|(n, v)| {
            format!("<ssv:Parameter name=\"{n}\"><ssv:Real value=\"{v}\"/></ssv:Parameter>")
        })
        .collect();
    format!(
        r#"<ssd:ParameterBindings><ssd:ParameterBinding {attrs}><ssd:ParameterValues>
    <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>{params}</ssv:Parameters></ssv:ParameterSet>
  </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"#
    )
}

#[test]
fn parameter_binding_prefixes_form_the_names_of_components_and_systems() {
    // On a component: prefix "p." makes the set's "gain" the FMU's variable "p.gain" (an
    // alias of gain). A mapping's target is a name of the component already: no prefix.
    let a = format!(
        r#"<ssd:Component name="a" source="resources/test.fmu">{}</ssd:Component>"#,
        binding(r#"prefix="p.""#, &[("gain", "4")]).replace(
            "</ssd:ParameterValues>",
            r#"</ssd:ParameterValues><ssd:ParameterMapping><ssm:ParameterMapping version="1.0" xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping"><ssm:MappingEntry source="uu" target="u"/></ssm:ParameterMapping></ssd:ParameterMapping>"#
        ).replace("</ssv:Parameters>", r#"<ssv:Parameter name="uu"><ssv:Real value="2"/></ssv:Parameter></ssv:Parameters>"#),
    );
    // On systems: the root's binding with prefix "b." sets b's own names, its binding
    // without a prefix names element.variable (into the nested system too); the nested
    // system's binding with prefix "c." sets sub.c's names. A system's binding comes after
    // the component's own, so b.gain is 5, not 0.5.
    let body = format!(
        r#"<ssd:System name="root"><ssd:Elements>
{a}
{b}
<ssd:System name="sub"><ssd:Elements>{c}{d}</ssd:Elements>{sub_binding}</ssd:System>
</ssd:Elements>
{root_bindings}
</ssd:System>
<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
        b = component("b", &[("u", "1"), ("gain", "0.5")]),
        c = component("c", &[("u", "1")]),
        d = component("d", &[("u", "1")]),
        sub_binding = binding(r#"prefix="c.""#, &[("gain", "6")]),
        root_bindings = binding(r#"prefix="b.""#, &[("gain", "5")]).replace(
            "</ssd:ParameterBindings>",
            &binding("", &[("sub.d.gain", "7")]).replace("<ssd:ParameterBindings>", "")
        ),
    );
    let sys = system(&body);
    let rec = run(&sys, step(0.5));
    assert_eq!(
        last(&rec, "a.y"),
        8.0,
        "p.gain = 4, u = 2 through the mapping"
    );
    assert_eq!(
        last(&rec, "b.y"),
        5.0,
        "b.gain from the root's prefixed binding"
    );
    assert_eq!(
        last(&rec, "sub.c.y"),
        6.0,
        "sub.c.gain from sub's prefixed binding"
    );
    assert_eq!(
        last(&rec, "sub.d.y"),
        7.0,
        "sub.d.gain from the root's binding"
    );

    // A prefixed name that matches no variable: file, line and the name formed.
    let bad = in_system(
        &format!(
            r#"<ssd:Component name="a" source="resources/test.fmu">{}</ssd:Component>"#,
            binding(r#"prefix="q.""#, &[("gain", "4")])
        ),
        "",
        r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
    );
    let sys = system(&bad);
    let e = format!("{:#}", Simulation::load(&sys.ssd, step(0.5)).err().unwrap());
    assert!(
        e.contains("SystemStructure.ssd:") && e.contains("has no parameter 'q.gain'"),
        "{e}"
    );
    // On a system, a prefixed name that names no component of it.
    let bad = format!(
        r#"<ssd:System name="root"><ssd:Elements>{}</ssd:Elements>{}</ssd:System>
<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
        component("a", &[]),
        binding(r#"prefix="robot.""#, &[("gain", "4")])
    );
    let sys = system(&bad);
    let e = format!("{:#}", Simulation::load(&sys.ssd, step(0.5)).err().unwrap());
    assert!(
        e.contains("SystemStructure.ssd:")
            && e.contains("parameter 'robot.gain' (ParameterBinding prefix=\"robot.\")")
            && e.contains("names no component"),
        "{e}"
    );
    let line = e.split("SystemStructure.ssd:").nth(1).unwrap();
    assert!(line.starts_with(|c: char| c.is_ascii_digit()), "{e}");
    // On a system, the variable part must exist in the component.
    let bad = format!(
        r#"<ssd:System name="root"><ssd:Elements>{}</ssd:Elements>{}</ssd:System>
<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
        component("a", &[]),
        binding(r#"prefix="a.""#, &[("gainz", "4")])
    );
    let sys = system(&bad);
    let e = format!("{:#}", Simulation::load(&sys.ssd, step(0.5)).err().unwrap());
    assert!(
        e.contains("SystemStructure.ssd:") && e.contains("component 'a' has no parameter 'gainz'"),
        "{e}"
    );
}

/// The test FMU as `dir/resources/test.fmu` with `offset` declared in metres (SSP 1.0
/// converts a bound value given in another unit to it).
fn offset_in_metres(dir: &std::path::Path) {
    use std::io::Write as _;
    let md = test_fmu::model_description(&Default::default()).replace(
        r#"<ScalarVariable name="offset" valueReference="13" causality="parameter" variability="tunable"><Real start="0"/>"#,
        r#"<ScalarVariable name="offset" valueReference="13" causality="parameter" variability="tunable"><Real start="0" unit="m"/>"#,
    );
    assert!(md.contains("unit=\"m\""));
    let mut zip =
        zip::ZipWriter::new(std::fs::File::create(dir.join("resources/test.fmu")).unwrap());
    let opts = zip::write::SimpleFileOptions::default();
    zip.start_file("modelDescription.xml", opts).unwrap();
    zip.write_all(md.as_bytes()).unwrap();
    zip.start_file("binaries/linux64/test_fmu.so", opts)
        .unwrap();
    zip.write_all(&std::fs::read(test_fmu::test_fmu_binary()).unwrap())
        .unwrap();
    zip.finish().unwrap();
}

#[test]
fn parameter_values_in_another_unit_are_converted_through_the_systems_units() {
    let units = r#"<ssd:Units>
  <ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>
  <ssc:Unit name="km"><ssc:BaseUnit m="1" factor="1000"/></ssc:Unit>
  <ssc:Unit name="ft"><ssc:BaseUnit m="1" factor="0.3048"/></ssc:Unit>
  <ssc:Unit name="s"><ssc:BaseUnit s="1"/></ssc:Unit>
</ssd:Units>"#;
    let with_offset = |value: &str, unit: &str, units: &str| {
        let a = component("a", &[("u", "2"), ("gain", "3")]).replace(
            "</ssv:Parameters>",
            &format!(
                r#"<ssv:Parameter name="offset"><ssv:Real value="{value}" unit="{unit}"/></ssv:Parameter></ssv:Parameters>"#
            ),
        );
        let sys = system(&in_system(
            &a,
            "",
            &format!(r#"{units}<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#),
        ));
        offset_in_metres(sys.dir.path());
        sys
    };
    // 0.002 km is 2 m, 10 ft 3.048 m, 4 m is 4 m: y = 3 * 2 + offset.
    for (value, unit, offset) in [("0.002", "km", 2.0), ("10", "ft", 3.048), ("4", "m", 4.0)] {
        let rec = run(&with_offset(value, unit, units), step(0.1));
        let y = last(&rec, "a.y");
        assert!((y - 6.0 - offset).abs() < 1e-12, "{value} {unit}: y = {y}");
    }
    // From a parameter file too: the unit travels with its value.
    let sys = with_offset("1", "km", units);
    let ssd = std::fs::read_to_string(&sys.ssd).unwrap().replace(
        r#"<ssv:Parameter name="offset"><ssv:Real value="1" unit="km"/></ssv:Parameter>"#,
        "",
    );
    let ssd = ssd.replace(
        "</ssd:ParameterBindings>",
        r#"<ssd:ParameterBinding source="resources/offset.ssv"/></ssd:ParameterBindings>"#,
    );
    std::fs::write(&sys.ssd, ssd).unwrap();
    std::fs::write(
        sys.dir.path().join("resources/offset.ssv"),
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet version="1.0" name="offsets" xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssv:Parameters><ssv:Parameter name="offset"><ssv:Real value="0.5" unit="km"/></ssv:Parameter></ssv:Parameters>
</ssv:ParameterSet>
"#,
    )
    .unwrap();
    assert_eq!(last(&run(&sys, step(0.1)), "a.y"), 506.0);

    // A unit of another dimension, or one the system does not define: refused naming the
    // parameter, both units and the file and line of the binding.
    let refused = |sys: test_fmu::System, needles: &[&str]| {
        let e = format!("{:#}", Simulation::load(&sys.ssd, step(0.1)).err().unwrap());
        for needle in needles {
            assert!(e.contains(needle), "{needle}: {e}");
        }
        assert!(e.contains("SystemStructure.ssd:"), "{e}");
    };
    refused(
        with_offset("3", "s", units),
        &[
            "parameter 'a.offset' = 3 s",
            "the value's unit 's' and the variable's unit 'm' are of other dimensions",
        ],
    );
    refused(
        with_offset("3", "mi", units),
        &[
            "parameter 'a.offset' = 3 mi",
            "the value's unit 'mi' is not defined in the system's ssd:Units",
        ],
    );
    refused(
        with_offset("3", "km", ""),
        &[
            "the value's unit 'km' is not defined in the system's ssd:Units",
            "from 'km' to 'm'",
        ],
    );
}

#[test]
fn an_enumeration_value_bound_to_a_real_is_refused_naming_both() {
    let a = component("a", &[("u", "2")]).replace(
        "</ssv:Parameters>",
        r#"<ssv:Parameter name="gain"><ssv:Enumeration value="high"/></ssv:Parameter></ssv:Parameters>"#,
    );
    let sys = system(&in_system(
        &a,
        "",
        r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
    ));
    let e = format!("{:#}", Simulation::load(&sys.ssd, step(0.1)).err().unwrap());
    assert!(
        e.contains(
            "parameter 'a.gain' is a Real, but the binding gives the Enumeration item \"high\" \
             (ssv:Enumeration), which has no value as a Real: bind an ssv:Real value"
        ) && e.contains("SystemStructure.ssd:"),
        "{e}"
    );
    assert!(!e.contains("String"), "{e}");
}
