//! What of a system file is structure and how the master reads it, on the C test FMU
//! (tests/common/test_fmu.rs): only SSP elements are structure, the communication step
//! from the option, the OSP or OpenModelica annotation or the FMUs' hints, and nested
//! systems with their connectors flattened.

mod common;
#[path = "common/test_fmu.rs"]
mod test_fmu;

use diffdrive::master::{Options, Simulation};
use test_fmu::{Declared, EX_NS, component, last, run, step, system, system_with, two_components};

#[test]
fn only_ssp_elements_are_structure() {
    // A vendor annotation holding an element named Connection, a foreign element among the
    // components and a prefixed attribute named like an SSP one: none of them is structure.
    let annotation = r#"<ssd:Annotations><ssc:Annotation type="com.example.wiring">
        <ex:Connection startElement="a" startConnector="y" endElement="b" endConnector="u"/>
      </ssc:Annotation></ssd:Annotations>"#;
    let body = two_components("", annotation)
        .replace(
            "<ssd:Elements>",
            "<ssd:Elements><ex:Component name=\"ghost\" source=\"resources/missing.fmu\"/>",
        )
        .replace(
            "<ssd:Component name=\"b\"",
            "<ssd:Component name=\"b\" ex:name=\"zzz\"",
        );
    let sys = system_with(EX_NS, &body, &Declared::default());
    let rec = run(&sys, step(0.1));
    assert!((last(&rec, "b.x") - 1.0).abs() < 1e-12, "b.u stays 1");
    assert!((last(&rec, "a.x") - 2.0).abs() < 1e-12);
    // The same connection as SSP structure is one.
    let body = two_components(
        r#"<ssd:Connection startElement="a" startConnector="y" endElement="b" endConnector="u"/>"#,
        "",
    );
    let rec = run(&system_with(EX_NS, &body, &Declared::default()), step(0.1));
    assert!((last(&rec, "b.x") - 6.0).abs() < 1e-12, "b.u = a.y = 6");
}

#[test]
fn step_annotations_of_osp_and_omsimulator_are_read() {
    let oms = r#"<ssd:Annotations><ssc:Annotation type="org.openmodelica"><oms:Annotations>
        <oms:SimulationInformation><oms:FixedStepMaster description="oms-ma" stepSize="0.25"/>
        </oms:SimulationInformation></oms:Annotations></ssc:Annotation></ssd:Annotations>"#;
    let osp = r#"<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="0.125"/></osp:Algorithm>
        </ssc:Annotation></ssd:Annotations>"#;
    for (annotation, h) in [(oms, 0.25), (osp, 0.125)] {
        let sys = system_with(EX_NS, &two_components("", annotation), &Declared::default());
        let sim =
            Simulation::load(&sys.ssd, Options::default()).unwrap_or_else(|e| panic!("{e:#}"));
        assert_eq!(sim.step(), h);
    }
    // The same element in an annotation of another type is not read.
    let other = osp.replace("com.opensimulationplatform", "com.example");
    let sys = system_with(EX_NS, &two_components("", &other), &Declared::default());
    let e = format!(
        "{:#}",
        Simulation::load(&sys.ssd, Options::default())
            .err()
            .unwrap()
    );
    assert!(e.contains("no communication step"), "{e}");
    // An undeclared prefix is an error of the file.
    let sys = system(&two_components("", "<zz:Thing/>"));
    let e = format!("{:#}", Simulation::load(&sys.ssd, step(0.1)).err().unwrap());
    assert!(
        e.contains("SystemStructure.ssd:") && e.contains("prefix 'zz' is not declared"),
        "{e}"
    );
}

#[test]
fn the_step_comes_from_the_option_then_the_annotation_then_the_fmus() {
    let hinted = Declared {
        step_size: Some(0.05),
        ..Declared::default()
    };
    let osp = r#"<ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">
        <osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="0.125"/></osp:Algorithm>
        </ssc:Annotation></ssd:Annotations>"#;
    let step_of = |annotation: &str, options: Options| {
        let sys = system_with(EX_NS, &two_components("", annotation), &hinted);
        Simulation::load(&sys.ssd, options)
            .unwrap_or_else(|e| panic!("{e:#}"))
            .step()
    };
    assert_eq!(step_of(osp, step(0.1)), 0.1);
    assert_eq!(
        step_of(osp, Options::default()),
        0.125,
        "the annotation beats the FMUs' hints"
    );
    assert_eq!(step_of("", Options::default()), 0.05);
    // A bound parameter named Ts is the FMU's business, not a sample period.
    let body = two_components("", "").replace(
        "<ssv:Parameter name=\"k\">",
        "<ssv:Parameter name=\"Ts\"><ssv:Real value=\"0.3\"/></ssv:Parameter><ssv:Parameter name=\"k\">",
    );
    let sys = system_with(EX_NS, &body, &hinted);
    let sim = Simulation::load(&sys.ssd, Options::default()).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(sim.step(), 0.05);
}

#[test]
fn the_shipped_systems_step_at_one_millisecond_with_or_without_their_annotation() {
    let dir = tempfile::tempdir().unwrap();
    let file = std::fs::File::open(common::ssp_file("pi_loop")).unwrap();
    zip::ZipArchive::new(file)
        .unwrap()
        .extract(dir.path())
        .unwrap();
    let ssd = dir.path().join("SystemStructure.ssd");
    let with = Simulation::load(&ssd, Options::default()).unwrap();
    assert_eq!(with.step(), 1e-3);
    drop(with);
    // Every annotation block: OSP's and OpenModelica's each carry the step.
    let mut stripped = std::fs::read_to_string(&ssd).unwrap();
    while let Some(start) = stripped.find("<ssd:Annotations>") {
        let end = stripped[start..].find("</ssd:Annotations>").unwrap()
            + start
            + "</ssd:Annotations>".len();
        stripped.replace_range(start..end, "");
    }
    assert!(!stripped.contains("baseStepSize") && !stripped.contains("stepSize=\"0.001\""));
    std::fs::write(&ssd, stripped).unwrap();
    // The robot's 1 ms, the PIs' 2 ms and the navigator's 10 ms.
    let without = Simulation::load(&ssd, Options::default()).unwrap();
    assert_eq!(without.step(), 1e-3);
}

#[test]
fn nested_systems_and_system_connectors_are_flattened() {
    // a.y (= 6) -> sub.u_in -> sub.b.u (doubled on the way in); a.x -> the root's own
    // output connector; the root's input connector ext -> sub.c.u with nothing feeding it.
    let (b, c) = (component("b", &[]), component("c", &[]));
    let body = format!(
        r#"<ssd:System name="root">
  <ssd:Connectors>
    <ssd:Connector name="out" kind="output"><ssc:Real/></ssd:Connector>
    <ssd:Connector name="ext" kind="input"><ssc:Real/></ssd:Connector>
  </ssd:Connectors>
  <ssd:Elements>
{a}
    <ssd:System name="sub">
      <ssd:Connectors>
        <ssd:Connector name="u_in" kind="input"><ssc:Real/></ssd:Connector>
        <ssd:Connector name="ext_in" kind="input"><ssc:Real/></ssd:Connector>
      </ssd:Connectors>
      <ssd:Elements>
{b}
{c}
      </ssd:Elements>
      <ssd:Connections>
        <ssd:Connection startConnector="u_in" endElement="b" endConnector="u"><ssc:LinearTransformation factor="2"/></ssd:Connection>
        <ssd:Connection startConnector="ext_in" endElement="c" endConnector="u"/>
      </ssd:Connections>
    </ssd:System>
  </ssd:Elements>
  <ssd:Connections>
    <ssd:Connection startElement="a" startConnector="y" endElement="sub" endConnector="u_in"/>
    <ssd:Connection startElement="a" startConnector="x" endConnector="out"/>
    <ssd:Connection startConnector="ext" endElement="sub" endConnector="ext_in"/>
  </ssd:Connections>
</ssd:System>
<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
        a = component("a", &[("u", "2"), ("gain", "3")]),
    );
    let sys = system(&body);
    let options = Options {
        step: Some(0.1),
        record: Some(
            ["sub.b.u", "sub.b.x", "sub.c.u", "a.y"]
                .map(String::from)
                .to_vec(),
        ),
        ..Options::default()
    };
    let mut sim = Simulation::load(&sys.ssd, options).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(sim.unconnected(), vec!["sub.c.u"]);
    let rec = sim.run_in_memory().unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(last(&rec, "sub.b.u"), 12.0, "a.y = 6, doubled");
    assert!((last(&rec, "sub.b.x") - 12.0).abs() < 1e-12);
    assert_eq!(
        last(&rec, "sub.c.u"),
        1.0,
        "ext is fed by nothing: the start value"
    );
}

#[test]
fn an_ssd_used_as_a_component_is_refused_by_name_and_type() {
    for kind in ["application/x-ssp-definition", "application/x-ssp-package"] {
        let sub =
            format!(r#"<ssd:Component name="sub" type="{kind}" source="resources/sub.ssd"/>"#);
        let body =
            two_components("", "").replace("</ssd:Elements>", &format!("{sub}\n</ssd:Elements>"));
        let sys = system(&body);
        // A real SSD beside it, so it is the type that is refused, not a missing file.
        std::fs::copy(&sys.ssd, sys.dir.path().join("resources/sub.ssd")).unwrap();
        let e = format!("{:#}", Simulation::load(&sys.ssd, step(0.1)).err().unwrap());
        assert!(
            e.contains(&format!("component 'sub' is of type {kind}"))
                && e.contains("the master runs FMU components only")
                && e.contains("SystemStructure.ssd:"),
            "{e}"
        );
        assert!(!e.contains("ZIP"), "{e}");
    }
}

#[test]
fn a_connection_to_an_undeclared_system_connector_is_refused_by_name() {
    // The root declares `out`, the nested system `u_in`; each connection names one it
    // does not declare.
    let body = |connection: &str| {
        format!(
            r#"<ssd:System name="root">
  <ssd:Connectors><ssd:Connector name="out" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>
  <ssd:Elements>
{a}
    <ssd:System name="sub">
      <ssd:Connectors><ssd:Connector name="u_in" kind="input"><ssc:Real/></ssd:Connector></ssd:Connectors>
      <ssd:Elements>
{b}
      </ssd:Elements>
      <ssd:Connections>
        <ssd:Connection startConnector="u_in" endElement="b" endConnector="u"/>
      </ssd:Connections>
    </ssd:System>
  </ssd:Elements>
  <ssd:Connections>
    {connection}
  </ssd:Connections>
</ssd:System>
<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
            a = component("a", &[("u", "2"), ("gain", "3")]),
            b = component("b", &[]),
        )
    };
    let declared = r#"<ssd:Connection startElement="a" startConnector="y" endElement="sub" endConnector="u_in"/>
    <ssd:Connection startElement="a" startConnector="x" endConnector="out"/>"#;
    let sys = system(&body(declared));
    assert_eq!(
        last(&run(&sys, step(0.1)), "sub.b.y"),
        6.0,
        "a.y reaches b through sub.u_in"
    );
    for (connection, connector, system_name) in [
        (
            r#"<ssd:Connection startElement="a" startConnector="y" endElement="sub" endConnector="u_typo"/>"#,
            "u_typo",
            "sub",
        ),
        (
            r#"<ssd:Connection startElement="a" startConnector="x" endConnector="result"/>"#,
            "result",
            "root",
        ),
        (
            r#"<ssd:Connection startConnector="ext" endElement="a" endConnector="u"/>"#,
            "ext",
            "root",
        ),
    ] {
        let sys = system(&body(connection));
        let e = format!("{:#}", Simulation::load(&sys.ssd, step(0.1)).err().unwrap());
        let line = std::fs::read_to_string(&sys.ssd)
            .unwrap()
            .lines()
            .position(|l| l.contains(connection))
            .unwrap()
            + 1;
        assert!(
            e.contains(&format!(
                "SystemStructure.ssd:{line}: the connection names connector '{connector}' of \
                 system '{system_name}', which that system does not declare"
            )),
            "{e}"
        );
    }
}
