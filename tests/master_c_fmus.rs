//! The master against FMUs written in C (tests/c/), built by the test with the system C
//! compiler and packaged with a modelDescription.xml of the test's own: the parts of the
//! standard the project's own FMUs do not exercise (memory callbacks, FMUs that ask to
//! stop, non-Real connections, ...).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use diffdrive::master::{Iterate, Options, Simulation};

/// tests/c/test_fmu.c compiled once per test process.
fn test_fmu_binary() -> &'static Path {
    static BINARY: OnceLock<PathBuf> = OnceLock::new();
    BINARY.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("master_c_fmus");
        std::fs::create_dir_all(&dir).unwrap();
        // Built under a name of this process, then renamed into place: test processes
        // running side by side each see a whole file.
        let out = dir.join(format!("test_fmu.{}.so", std::process::id()));
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/c/test_fmu.c");
        let status = Command::new("cc")
            .args([
                "-shared",
                "-fPIC",
                "-fvisibility=hidden",
                "-O1",
                "-Wall",
                "-o",
            ])
            .arg(&out)
            .arg(&src)
            .status()
            .expect("a C compiler (cc) is needed for these tests");
        assert!(status.success(), "cc failed on {}", src.display());
        let binary = dir.join("test_fmu.so");
        std::fs::rename(&out, &binary).unwrap();
        binary
    })
}

/// What a test FMU's modelDescription.xml declares beyond its fixed variables.
#[derive(Clone, Default)]
struct Declared {
    /// DefaultExperiment stepSize.
    step_size: Option<f64>,
    can_handle_variable_step: bool,
    /// Also `mode` and `mode_out`, Enumerations of type Mode, aliases of `k` and `n`.
    enumerations: bool,
    /// canGetAndSetFMUstate.
    can_get_and_set_state: bool,
}

fn model_description(d: &Declared) -> String {
    let (types, enum_vars, enum_outputs) = if d.enumerations {
        (
            r#"  <TypeDefinitions><SimpleType name="Mode"><Enumeration>
    <Item name="low" value="1"/><Item name="high" value="7"/>
  </Enumeration></SimpleType></TypeDefinitions>
"#,
            r#"    <ScalarVariable name="mode" valueReference="5" causality="input" variability="discrete"><Enumeration declaredType="Mode" start="1"/></ScalarVariable>
    <ScalarVariable name="mode_out" valueReference="6" causality="output" variability="discrete"><Enumeration declaredType="Mode"/></ScalarVariable>
"#,
            r#"      <Unknown index="16" dependencies="15"/>
"#,
        )
    } else {
        ("", "", "")
    };
    let experiment = d
        .step_size
        .map(|h| format!("  <DefaultExperiment stepSize=\"{h}\"/>\n"))
        .unwrap_or_default();
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="TestFmu" guid="{{test-fmu}}" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="test_fmu" canHandleVariableCommunicationStepSize="{var}" canGetAndSetFMUstate="{state}"/>
{types}{experiment}  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="x" valueReference="2" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="gain" valueReference="3" causality="parameter" variability="tunable"><Real start="1" min="0" max="10"/></ScalarVariable>
    <ScalarVariable name="stop_at" valueReference="4" causality="parameter" variability="fixed"><Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="k" valueReference="5" causality="input" variability="discrete"><Integer start="0"/></ScalarVariable>
    <ScalarVariable name="n" valueReference="6" causality="output" variability="discrete"><Integer/></ScalarVariable>
    <ScalarVariable name="b" valueReference="7" causality="input" variability="discrete"><Boolean start="false"/></ScalarVariable>
    <ScalarVariable name="nb" valueReference="8" causality="output" variability="discrete"><Boolean/></ScalarVariable>
    <ScalarVariable name="s" valueReference="9" causality="input" variability="discrete"><String start=""/></ScalarVariable>
    <ScalarVariable name="s_out" valueReference="10" causality="output" variability="discrete"><String/></ScalarVariable>
    <ScalarVariable name="t" valueReference="11" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="stop_status" valueReference="12" causality="parameter" variability="fixed"><Integer start="2"/></ScalarVariable>
    <ScalarVariable name="Ts" valueReference="3" causality="parameter" variability="tunable" description="an alias of gain: a parameter named Ts is no sample period to the master"><Real start="1"/></ScalarVariable>
{enum_vars}    <ScalarVariable name="p.gain" valueReference="3" causality="parameter" variability="tunable" description="an alias of gain with a dotted name"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="offset" valueReference="13" causality="parameter" variability="tunable"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="restores" valueReference="14" causality="local" variability="discrete" description="the fmi2SetFMUstate calls"><Integer/></ScalarVariable>
    <ScalarVariable name="string_sets" valueReference="15" causality="local" variability="discrete" description="the fmi2SetString calls"><Integer/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="1"/>
      <Unknown index="3" dependencies=""/>
      <Unknown index="7" dependencies="6"/>
      <Unknown index="9" dependencies="8"/>
      <Unknown index="11" dependencies="10"/>
      <Unknown index="12" dependencies=""/>
{enum_outputs}    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"#,
        var = d.can_handle_variable_step,
        state = d.can_get_and_set_state
    )
}

/// Writes the test FMU as `path` (a .fmu archive).
fn write_fmu(path: &Path, d: &Declared) {
    let file = std::fs::File::create(path).unwrap();
    let mut zip = zip::ZipWriter::new(file);
    let opts = zip::write::SimpleFileOptions::default();
    zip.start_file("modelDescription.xml", opts).unwrap();
    zip.write_all(model_description(d).as_bytes()).unwrap();
    zip.start_file("binaries/linux64/test_fmu.so", opts)
        .unwrap();
    zip.write_all(&std::fs::read(test_fmu_binary()).unwrap())
        .unwrap();
    zip.finish().unwrap();
}

const SSD_HEAD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="test"
  xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues""#;

/// A system directory: `SystemStructure.ssd` (the root element's attributes after the
/// standard namespaces, then `body`) beside `resources/test.fmu`.
struct System {
    dir: tempfile::TempDir,
    ssd: PathBuf,
}

fn system_with(root_attrs: &str, body: &str, d: &Declared) -> System {
    let dir = tempfile::tempdir().unwrap();
    let res = dir.path().join("resources");
    std::fs::create_dir(&res).unwrap();
    write_fmu(&res.join("test.fmu"), d);
    let ssd = dir.path().join("SystemStructure.ssd");
    std::fs::write(
        &ssd,
        format!("{SSD_HEAD}{root_attrs}>\n{body}\n</ssd:SystemStructureDescription>\n"),
    )
    .unwrap();
    System { dir, ssd }
}

fn system(body: &str) -> System {
    system_with("", body, &Declared::default())
}

/// A component of the test FMU with Real parameter values.
fn component(name: &str, params: &[(&str, &str)]) -> String {
    let params: String = params
        .iter()
        .map(|(n, v)| {
            format!("<ssv:Parameter name=\"{n}\"><ssv:Real value=\"{v}\"/></ssv:Parameter>")
        })
        .collect();
    format!(
        r#"<ssd:Component name="{name}" source="resources/test.fmu">
  <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
    <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>{params}
      <ssv:Parameter name="k"><ssv:Integer value="0"/></ssv:Parameter>
      <ssv:Parameter name="b"><ssv:Boolean value="false"/></ssv:Parameter>
      <ssv:Parameter name="s"><ssv:String value=""/></ssv:Parameter>
    </ssv:Parameters></ssv:ParameterSet>
  </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
</ssd:Component>"#
    )
}

fn in_system(elements: &str, connections: &str, experiment: &str) -> String {
    format!(
        "<ssd:System name=\"s\"><ssd:Elements>\n{elements}\n</ssd:Elements>\n<ssd:Connections>{connections}</ssd:Connections></ssd:System>\n{experiment}"
    )
}

fn run(sys: &System, options: Options) -> diffdrive::output::Recording {
    let mut sim = Simulation::load(&sys.ssd, options).unwrap_or_else(|e| panic!("{e:#}"));
    sim.run_in_memory().unwrap_or_else(|e| panic!("{e:#}"))
}

fn last(rec: &diffdrive::output::Recording, column: &str) -> f64 {
    *rec.column(column)
        .unwrap_or_else(|| panic!("no column {column} in {:?}", rec.header))
        .last()
        .unwrap()
}

fn diffdrive(args: &[&str], tmp: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_diffdrive"))
        .args(args)
        .env("TMPDIR", tmp)
        .output()
        .unwrap()
}

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn an_fmu_that_allocates_through_the_callbacks_runs() {
    // The FMU refuses to instantiate without allocateMemory/freeMemory and checks that the
    // memory it gets is zeroed (calloc's contract).
    let sys = system(&in_system(
        &component("a", &[("u", "2"), ("gain", "3")]),
        "",
        r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
    ));
    let rec = run(
        &sys,
        Options {
            step: Some(0.1),
            ..Options::default()
        },
    );
    assert_eq!(rec.rows.len(), 11);
    assert!((last(&rec, "a.x") - 2.0).abs() < 1e-12);
    assert_eq!(last(&rec, "a.y"), 6.0);
    assert!((last(&rec, "a.t") - 1.0).abs() < 1e-12);
}

#[test]
fn temporary_directories_are_removed_on_success_and_on_errors() {
    let good = system(&in_system(
        &component("a", &[("u", "2")]),
        "",
        r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
    ));
    let bad = system(&in_system(
        &component("a", &[("no_such_parameter", "2")]),
        "",
        r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
    ));
    for (sys, ok) in [(&good, true), (&bad, false)] {
        let tmp = tempfile::tempdir().unwrap();
        let out = sys.dir.path().join("out.csv");
        let result = diffdrive(
            &["simulate", s(&sys.ssd), "--step", "0.1", "-o", s(&out)],
            tmp.path(),
        );
        assert_eq!(
            result.status.success(),
            ok,
            "{}",
            String::from_utf8_lossy(&result.stderr)
        );
        let left: Vec<_> = std::fs::read_dir(tmp.path()).unwrap().collect();
        assert!(left.is_empty(), "left behind: {left:?}");
    }
}

/// Two components: `a` (u = 2, gain = 3, so a.y = 6) and `b` (u = 1).
fn two_components(connections: &str, annotations: &str) -> String {
    format!(
        "<ssd:System name=\"s\"><ssd:Elements>\n{}\n{}\n</ssd:Elements>\n<ssd:Connections>{connections}</ssd:Connections>{annotations}</ssd:System>\n<ssd:DefaultExperiment startTime=\"0\" stopTime=\"1\"/>",
        component("a", &[("u", "2"), ("gain", "3")]),
        component("b", &[("u", "1")]),
    )
}

const EX_NS: &str = r#"
  xmlns:ex="http://example.com/vendor"
  xmlns:oms="https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
  xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations""#;

fn step(h: f64) -> Options {
    Options {
        step: Some(h),
        ..Options::default()
    }
}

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

mod common;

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
fn the_stop_time_is_met_exactly() {
    let body = |stop: &str| {
        in_system(
            &component("a", &[("u", "2")]),
            "",
            &format!(r#"<ssd:DefaultExperiment startTime="0" stopTime="{stop}"/>"#),
        )
    };
    // Off the grid, with an FMU that needs a fixed step: refused, with the grid's stops.
    let sys = system(&body("1.05"));
    let e = format!("{:#}", Simulation::load(&sys.ssd, step(0.1)).err().unwrap());
    for needle in [
        "stop time 1.05 s",
        "--step 0.1",
        "component(s) a",
        "canHandleVariableCommunicationStepSize",
        "1 s or 1.1 s",
    ] {
        assert!(e.contains(needle), "'{needle}' in: {e}");
    }
    // With FMUs that can take a shorter step: the last step is 0.05 s.
    let variable = Declared {
        can_handle_variable_step: true,
        ..Declared::default()
    };
    let sys = system_with("", &body("1.05"), &variable);
    let rec = run(&sys, step(0.1));
    assert_eq!(rec.rows.len(), 12);
    let times = rec.column("time").unwrap();
    assert_eq!(times[10], 1.0);
    assert_eq!(times[11], 1.05);
    assert!((last(&rec, "a.t") - 1.05).abs() < 1e-12);
    assert!((last(&rec, "a.x") - 2.1).abs() < 1e-12);
    // On the grid: unchanged.
    let rec = run(&system(&body("1")), step(0.1));
    assert_eq!(rec.rows.len(), 11);
}

#[test]
fn unconnected_inputs_keep_their_start_values_unless_strict() {
    // b.u is neither connected nor bound: it keeps its start value 1.
    let body = in_system(
        &format!(
            "{}\n{}",
            component("a", &[("u", "2")]),
            component("b", &[]).replace(
                "<ssv:Parameter name=\"k\"><ssv:Integer value=\"0\"/></ssv:Parameter>",
                ""
            )
        ),
        "",
        r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
    );
    let sys = system(&body);
    let mut sim = Simulation::load(&sys.ssd, step(0.1)).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(sim.unconnected(), vec!["b.u", "b.k"]);
    let rec = sim.run_in_memory().unwrap();
    assert!((last(&rec, "b.x") - 1.0).abs() < 1e-12);
    let tmp = tempfile::tempdir().unwrap();
    let out = sys.dir.path().join("out.csv");
    let args = ["simulate", s(&sys.ssd), "--step", "0.1", "-o", s(&out)];
    let ok = diffdrive(&args, tmp.path());
    let stderr = String::from_utf8_lossy(&ok.stderr);
    assert!(ok.status.success(), "{stderr}");
    assert!(
        stderr.contains("note: unconnected input(s) keep their start values: b.u, b.k"),
        "{stderr}"
    );
    let strict = diffdrive(&[&args[..], &["--strict"]].concat(), tmp.path());
    let stderr = String::from_utf8_lossy(&strict.stderr);
    assert_eq!(strict.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("unconnected input(s) b.u, b.k (--strict)"),
        "{stderr}"
    );
}

#[test]
fn an_fmu_that_asks_to_end_the_run_ends_it_cleanly() {
    let body = |status: i32| {
        let a = component("a", &[("u", "2"), ("stop_at", "0.5")]).replace(
            "<ssv:Parameter name=\"k\">",
            &format!("<ssv:Parameter name=\"stop_status\"><ssv:Integer value=\"{status}\"/></ssv:Parameter><ssv:Parameter name=\"k\">"),
        );
        in_system(
            &format!("{a}\n{}", component("b", &[("u", "1")])),
            "",
            r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
        )
    };
    for (status, name) in [(2, "Discard"), (3, "Error")] {
        let sys = system(&body(status));
        let mut sim = Simulation::load(&sys.ssd, step(0.1)).unwrap_or_else(|e| panic!("{e:#}"));
        let rec = sim.run_in_memory().unwrap_or_else(|e| panic!("{e:#}"));
        let stopped = sim.stopped.clone().expect("a stopped the run");
        assert_eq!((stopped.component.as_str(), stopped.time), ("a", 0.5));
        assert_eq!(format!("{:?}", stopped.status), name);
        assert_eq!(rec.rows.len(), 6, "t = 0 .. 0.5");
        assert_eq!(last(&rec, "time"), 0.5);
        assert!((last(&rec, "a.x") - 1.0).abs() < 1e-12);
        // The command writes what was recorded, says who stopped it and when, and succeeds.
        let tmp = tempfile::tempdir().unwrap();
        let out = sys.dir.path().join("out.csv");
        let result = diffdrive(
            &["simulate", s(&sys.ssd), "--step", "0.1", "-o", s(&out)],
            tmp.path(),
        );
        let stderr = String::from_utf8_lossy(&result.stderr);
        assert!(result.status.success(), "{stderr}");
        assert!(
            stderr.contains(&format!(
                "note: component 'a' asked to end the simulation in its step from t = 0.5 s (fmi2{name}, fmi2Terminated): the model ends at t = 0.5 s; the run ends at t = 0.5 s"
            )),
            "{stderr}"
        );
        let csv = std::fs::read_to_string(&out).unwrap();
        assert_eq!(csv.lines().count(), 7, "{csv}");
        assert!(csv.lines().last().unwrap().starts_with("0.5,"), "{csv}");
    }
}

/// a.y (= 6) -> b.u through `connection_inner` (children of the Connection), with units
/// on the two connectors and `units` as the system's ssd:Units.
fn converted(
    from_unit: &str,
    to_unit: &str,
    connection_inner: &str,
    units: &str,
) -> Result<f64, String> {
    let connector = |name: &str, kind: &str, unit: &str| {
        format!(
            "<ssd:Connectors><ssd:Connector name=\"{name}\" kind=\"{kind}\"><ssc:Real unit=\"{unit}\"/></ssd:Connector></ssd:Connectors>"
        )
    };
    let a = component("a", &[("u", "2"), ("gain", "3")]).replace(
        "<ssd:ParameterBindings>",
        &format!(
            "{}<ssd:ParameterBindings>",
            connector("y", "output", from_unit)
        ),
    );
    let b = component("b", &[]).replace(
        "<ssd:ParameterBindings>",
        &format!(
            "{}<ssd:ParameterBindings>",
            connector("u", "input", to_unit)
        ),
    );
    let body = format!(
        "<ssd:System name=\"s\"><ssd:Elements>\n{a}\n{b}\n</ssd:Elements>\n<ssd:Connections><ssd:Connection startElement=\"a\" startConnector=\"y\" endElement=\"b\" endConnector=\"u\">{connection_inner}</ssd:Connection></ssd:Connections></ssd:System>\n<ssd:Units>{units}</ssd:Units>\n<ssd:DefaultExperiment startTime=\"0\" stopTime=\"1\"/>"
    );
    let sys = system(&body);
    let mut sim = Simulation::load(&sys.ssd, step(0.1)).map_err(|e| format!("{e:#}"))?;
    let rec = sim.run_in_memory().map_err(|e| format!("{e:#}"))?;
    Ok(last(&rec, "b.x"))
}

#[test]
fn connections_convert_units_and_apply_linear_transformations() {
    let units = r#"<ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>
        <ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>
        <ssc:Unit name="s"><ssc:BaseUnit s="1"/></ssc:Unit>
        <ssc:Unit name="K"><ssc:BaseUnit K="1"/></ssc:Unit>
        <ssc:Unit name="degC"><ssc:BaseUnit K="1" offset="273.15"/></ssc:Unit>"#;
    let close = |x: f64, y: f64| (x - y).abs() < 1e-9 * y.abs().max(1.0);
    // b.x integrates b.u over 1 s, so it is b.u.
    assert!(close(converted("m", "m", "", units).unwrap(), 6.0));
    assert!(close(converted("m", "mm", "", units).unwrap(), 6000.0));
    assert!(close(converted("mm", "m", "", units).unwrap(), 0.006));
    assert!(close(converted("degC", "K", "", units).unwrap(), 279.15));
    // The transformation is the conversion: factor * start + offset.
    let linear = r#"<ssc:LinearTransformation factor="2" offset="1"/>"#;
    assert!(close(converted("m", "m", linear, units).unwrap(), 13.0));
    assert!(close(converted("m", "mm", linear, units).unwrap(), 13.0));
    let e = converted("m", "s", "", units).unwrap_err();
    assert!(
        e.contains("the units 'm' and 's' are incompatible")
            && e.contains("'a.y' [m] -> 'b.u' [s]"),
        "{e}"
    );
    let e = converted("m", "ft", "", units).unwrap_err();
    assert!(
        e.contains("unit 'ft' is not defined in the system's ssd:Units"),
        "{e}"
    );
    let e = converted("m", "m", r#"<ssc:BooleanMappingTransformation/>"#, units).unwrap_err();
    assert!(
        e.contains("ssc:BooleanMappingTransformation on a connection of Real variables"),
        "{e}"
    );
}

#[test]
fn integer_and_boolean_values_cross_connections_and_are_recorded() {
    // a.n (Integer, = a.k + steps) -> b.k; a.nb (Boolean, = !a.b) -> b.b. b.n = b.k + steps.
    let body = two_components(
        r#"<ssd:Connection startElement="a" startConnector="n" endElement="b" endConnector="k"/>
           <ssd:Connection startElement="a" startConnector="nb" endElement="b" endConnector="b"/>"#,
        "",
    )
    .replacen(
        "<ssv:Integer value=\"0\"/>",
        "<ssv:Integer value=\"5\"/>",
        1,
    );
    let sys = system(&body);
    let options = Options {
        step: Some(0.1),
        record: Some(
            ["a.n", "b.k", "b.n", "a.nb", "b.b", "b.nb", "a.y"]
                .map(String::from)
                .to_vec(),
        ),
        ..Options::default()
    };
    let mut sim = Simulation::load(&sys.ssd, options).unwrap_or_else(|e| panic!("{e:#}"));
    let rec = sim.run_in_memory().unwrap_or_else(|e| panic!("{e:#}"));
    // At t = 1: a took 10 steps, so a.n = 15 = b.k, and b.n = 15 + 10.
    assert_eq!(last(&rec, "a.n"), 15.0);
    assert_eq!(last(&rec, "b.k"), 15.0);
    assert_eq!(last(&rec, "b.n"), 25.0);
    // a.b = false, so a.nb = true = b.b, and b.nb = false.
    assert_eq!(
        (last(&rec, "a.nb"), last(&rec, "b.b"), last(&rec, "b.nb")),
        (1.0, 1.0, 0.0)
    );
    assert_eq!(rec.column("b.k").unwrap()[0], 5.0, "without delay at t = 0");
    // By default every output is recorded; Strings as text columns of their own.
    let sim = Simulation::load(&sys.ssd, step(0.1)).unwrap();
    assert!(sim.record_names().contains(&"a.n".to_string()));
    assert!(sim.record_names().contains(&"a.nb".to_string()));
    assert!(!sim.record_names().contains(&"a.s_out".to_string()));
    assert_eq!(sim.text_names(), vec!["a.s_out", "b.s_out"]);
    // Types must agree; Strings are refused with the reason.
    let mixed = two_components(
        r#"<ssd:Connection startElement="a" startConnector="n" endElement="b" endConnector="u"/>"#,
        "",
    );
    let e = format!(
        "{:#}",
        Simulation::load(&system(&mixed).ssd, step(0.1))
            .err()
            .unwrap()
    );
    assert!(e.contains("'a.n' is an Integer but 'b.u' is a Real"), "{e}");
}

/// Rows of numbers and, beside each, its recorded Strings.
#[derive(Default)]
struct TextSink {
    rows: Vec<Vec<f64>>,
    texts: Vec<Vec<String>>,
}

impl diffdrive::output::RowSink for TextSink {
    fn row(&mut self, row: &[f64]) -> anyhow::Result<()> {
        self.rows.push(row.to_vec());
        Ok(())
    }
    fn text_row(&mut self, texts: &[String]) -> anyhow::Result<()> {
        self.texts.push(texts.to_vec());
        Ok(())
    }
}

#[test]
fn strings_cross_connections_and_are_recorded_as_quoted_text() {
    // a.s_out (= a.s, bound to a text with a quote, a comma and a line break) -> b.s.
    let text = "say \"hi\", then\nbye";
    let body = two_components(
        r#"<ssd:Connection startElement="a" startConnector="s_out" endElement="b" endConnector="s"/>"#,
        "",
    )
    .replacen(
        "<ssv:String value=\"\"/>",
        "<ssv:String value=\"say &quot;hi&quot;, then&#10;bye\"/>",
        1,
    );
    let sys = system(&body);
    let options = Options {
        step: Some(0.1),
        record: Some(
            ["b.s", "a.y", "b.s_out", "b.string_sets"]
                .map(String::from)
                .to_vec(),
        ),
        ..Options::default()
    };
    let mut sim = Simulation::load(&sys.ssd, options).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(sim.header(), vec!["time", "a.y", "b.string_sets"]);
    assert_eq!(sim.text_names(), vec!["b.s", "b.s_out"]);
    let mut sink = TextSink::default();
    sim.run(&mut sink).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(sink.rows.len(), 11);
    assert_eq!(sink.texts.len(), 11);
    for t in &sink.texts {
        assert_eq!(t, &vec![text.to_string(), text.to_string()]);
    }
    // The binding's Set, then the connection's once: an unchanged String is not sent again.
    assert_eq!(sink.rows.last().unwrap()[2], 2.0);
    // The in-memory recording keeps the numbers.
    let rec = sim.run_in_memory().unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(rec.header, vec!["time", "a.y", "b.string_sets"]);

    // simulate writes every output, the Strings last and quoted as RFC 4180 asks.
    let tmp = tempfile::tempdir().unwrap();
    let out = sys.dir.path().join("out.csv");
    let result = diffdrive(
        &["simulate", s(&sys.ssd), "--step", "0.5", "-o", s(&out)],
        tmp.path(),
    );
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let csv = std::fs::read_to_string(&out).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(header.ends_with(",a.s_out,b.s_out"), "{header}");
    let quoted = "\"say \"\"hi\"\", then\nbye\"";
    assert_eq!(
        csv.matches(&format!(",{quoted},{quoted}\n")).count(),
        3,
        "{csv}"
    );

    // A String loop (s_out = s both ways) broken by --loops delay: each connection takes
    // the text of the evaluation before (Initialization Mode's first), so "x" and "" trade
    // places at every point.
    let body = two_components(
        r#"<ssd:Connection startElement="a" startConnector="s_out" endElement="b" endConnector="s"/>
           <ssd:Connection startElement="b" startConnector="s_out" endElement="a" endConnector="s"/>"#,
        "",
    )
    .replacen("<ssv:String value=\"\"/>", "<ssv:String value=\"x\"/>", 1);
    let sys = system(&body);
    let options = Options {
        step: Some(0.1),
        delay_loops: true,
        record: Some(["a.s", "b.s"].map(String::from).to_vec()),
        ..Options::default()
    };
    let mut sim = Simulation::load(&sys.ssd, options).unwrap_or_else(|e| panic!("{e:#}"));
    let mut sink = TextSink::default();
    sim.run(&mut sink).unwrap_or_else(|e| panic!("{e:#}"));
    for (k, t) in sink.texts.iter().enumerate() {
        let (a, b) = if k % 2 == 0 { ("x", "") } else { ("", "x") };
        assert_eq!(t, &vec![a.to_string(), b.to_string()], "point {k}");
    }
}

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
fn algebraic_loops_are_refused_naming_their_variables_or_delayed_on_request() {
    // a.y = 3 a.u -> b.u, b.y = b.u -> a.u: a loop without delay; c.u <- a.y hangs off it.
    let elements = format!(
        "{}\n{}\n{}",
        component("a", &[("gain", "0.5")]),
        component("b", &[]),
        component("c", &[]),
    );
    let body = in_system(
        &elements,
        r#"<ssd:Connection startElement="a" startConnector="y" endElement="b" endConnector="u"/>
           <ssd:Connection startElement="b" startConnector="y" endElement="a" endConnector="u"/>
           <ssd:Connection startElement="a" startConnector="y" endElement="c" endConnector="u"/>"#,
        r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
    );
    let sys = system(&body);
    let e = format!("{:#}", Simulation::load(&sys.ssd, step(0.1)).err().unwrap());
    assert!(e.contains("algebraic loop"), "{e}");
    for on in ["a.y", "a.u", "b.y", "b.u", "--loops delay"] {
        assert!(e.contains(on), "{on}: {e}");
    }
    assert!(!e.contains("c.u"), "c.u is not on the loop: {e}");
    let options = Options {
        step: Some(0.1),
        delay_loops: true,
        record: Some(
            ["a.u", "a.y", "b.u", "b.y", "c.u"]
                .map(String::from)
                .to_vec(),
        ),
        ..Options::default()
    };
    let mut sim = Simulation::load(&sys.ssd, options).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(sim.delayed(), vec!["a.y", "b.y"]);
    let rec = sim.run_in_memory().unwrap_or_else(|e| panic!("{e:#}"));
    let col = |n: &str| rec.column(n).unwrap();
    let (au, ay, bu, by, cu) = (col("a.u"), col("a.y"), col("b.u"), col("b.y"), col("c.u"));
    for k in 1..rec.rows.len() {
        assert_eq!(
            bu[k],
            ay[k - 1],
            "b.u at point {k} is a.y of the point before"
        );
        assert_eq!(
            au[k],
            by[k - 1],
            "a.u at point {k} is b.y of the point before"
        );
        assert_eq!(cu[k], ay[k], "c.u is not on the loop: no delay");
        assert_eq!(ay[k], 0.5 * au[k]);
    }
    // The first point starts from the initial outputs (u = 1: a.y = 0.5, b.y = 1).
    assert_eq!((au[0], bu[0]), (0.5, 0.5));
    let tmp = tempfile::tempdir().unwrap();
    let out = sys.dir.path().join("out.csv");
    let args = [
        "simulate",
        s(&sys.ssd),
        "--step",
        "0.1",
        "--loops",
        "delay",
        "-o",
        s(&out),
    ];
    let result = diffdrive(&args, tmp.path());
    let stderr = String::from_utf8_lossy(&result.stderr);
    assert!(result.status.success(), "{stderr}");
    assert!(
        stderr.contains("note: --loops delay: the connections from a.y, b.y take"),
        "{stderr}"
    );
}

/// a.y = 0.5 a.u + 1 -> b.u, b.y = b.u -> a.u (with `a_gain` for 0.5): a loop without
/// delay whose fixed point is a.u = a.y = b.u = b.y = 2.
fn loop_system(a_gain: &str, can_get_and_set_state: bool) -> System {
    let elements = format!(
        "{}\n{}",
        component("a", &[("gain", a_gain), ("offset", "1")]),
        component("b", &[]),
    );
    let body = in_system(
        &elements,
        r#"<ssd:Connection startElement="a" startConnector="y" endElement="b" endConnector="u"/>
           <ssd:Connection startElement="b" startConnector="y" endElement="a" endConnector="u"/>"#,
        r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
    );
    let declared = Declared {
        can_get_and_set_state,
        ..Declared::default()
    };
    system_with("", &body, &declared)
}

#[test]
fn iterated_loops_reach_the_fixed_point_that_delayed_ones_lag_behind() {
    let sys = loop_system("0.5", true);
    let record = Some(
        ["a.u", "a.y", "b.u", "b.y", "a.restores"]
            .map(String::from)
            .to_vec(),
    );
    let iterate = Options {
        step: Some(0.1),
        iterate_loops: Some(Iterate::default()),
        record: record.clone(),
        ..Options::default()
    };
    let mut sim = Simulation::load(&sys.ssd, iterate).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(sim.iterated(), vec!["a.y", "b.y"]);
    assert!(sim.delayed().is_empty());
    let rec = sim.run_in_memory().unwrap_or_else(|e| panic!("{e:#}"));
    for name in ["a.u", "a.y", "b.u", "b.y"] {
        for (k, v) in rec.column(name).unwrap().iter().enumerate() {
            assert!((v - 2.0).abs() < 1e-9, "{name} at point {k} is {v}, not 2");
        }
    }
    // Passes after the first restored the saved state.
    assert!(last(&rec, "a.restores") > 0.0);

    // --loops delay: each connection takes the value of the point before, so the loop
    // lags behind the fixed point and only approaches it.
    let delay = Options {
        step: Some(0.1),
        delay_loops: true,
        record,
        ..Options::default()
    };
    let rec = run(&sys, delay);
    let (au, ay, by) = (
        rec.column("a.u").unwrap(),
        rec.column("a.y").unwrap(),
        rec.column("b.y").unwrap(),
    );
    for k in 1..rec.rows.len() {
        assert_eq!(
            au[k],
            by[k - 1],
            "a.u at point {k} is b.y of the point before"
        );
        assert_eq!(ay[k], 0.5 * au[k] + 1.0);
    }
    assert!(
        (au[1] - 2.0).abs() > 0.1,
        "lagged: a.u = {} at t = 0.1",
        au[1]
    );

    // The same through the command line.
    let tmp = tempfile::tempdir().unwrap();
    let out = sys.dir.path().join("out.csv");
    let args = [
        "simulate",
        s(&sys.ssd),
        "--step",
        "0.1",
        "--loops",
        "iterate",
        "-o",
        s(&out),
    ];
    let result = diffdrive(&args, tmp.path());
    assert!(
        result.status.success(),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
    let csv = std::fs::read_to_string(&out).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = header.iter().position(|h| *h == "b.y").unwrap();
    for line in csv.lines().skip(1) {
        let v: f64 = line.split(',').nth(col).unwrap().parse().unwrap();
        assert!((v - 2.0).abs() < 1e-9, "{line}");
    }
}

#[test]
fn iterated_loops_that_diverge_or_cannot_save_state_are_refused() {
    // a.u = 2 a.u + 1: the fixed point -1 repels the iteration.
    let sys = loop_system("2", true);
    let options = Options {
        step: Some(0.1),
        iterate_loops: Some(Iterate {
            tolerance: 1e-10,
            max_iterations: 20,
        }),
        ..Options::default()
    };
    let mut sim = Simulation::load(&sys.ssd, options).unwrap_or_else(|e| panic!("{e:#}"));
    let e = format!("{:#}", sim.run_in_memory().err().unwrap());
    for part in [
        "did not converge at t = 0 s in 20 iterations",
        "a.y, b.y",
        "the last change was",
    ] {
        assert!(e.contains(part), "{part}: {e}");
    }
    // Without canGetAndSetFMUstate the iteration is refused, naming the component.
    let sys = loop_system("0.5", false);
    let options = Options {
        step: Some(0.1),
        iterate_loops: Some(Iterate::default()),
        ..Options::default()
    };
    let e = format!("{:#}", Simulation::load(&sys.ssd, options).err().unwrap());
    assert!(
        e.contains("component 'a'")
            && e.contains("canGetAndSetFMUstate")
            && e.contains("--loops delay"),
        "{e}"
    );
    // --loops delay still runs it.
    let options = Options {
        step: Some(0.1),
        delay_loops: true,
        ..Options::default()
    };
    run(&sys, options);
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

#[test]
fn enumerations_bind_by_item_name_and_cross_connections() {
    let with_enums = Declared {
        enumerations: true,
        ..Declared::default()
    };
    // a.mode = "high" (7), so a.mode_out = 7 + steps; it feeds b.mode (an Enumeration too).
    let a = component("a", &[]).replace(
        "<ssv:Parameter name=\"k\"><ssv:Integer value=\"0\"/></ssv:Parameter>",
        "<ssv:Parameter name=\"mode\"><ssv:Enumeration value=\"high\"/></ssv:Parameter>",
    );
    let b = component("b", &[]).replace(
        "<ssv:Parameter name=\"k\"><ssv:Integer value=\"0\"/></ssv:Parameter>",
        "",
    );
    let body = in_system(
        &format!("{a}\n{b}"),
        r#"<ssd:Connection startElement="a" startConnector="mode_out" endElement="b" endConnector="mode"/>"#,
        r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
    );
    let sys = system_with("", &body, &with_enums);
    let rec = run(&sys, step(0.1));
    assert_eq!(rec.column("a.mode_out").unwrap()[0], 7.0);
    assert_eq!(last(&rec, "a.mode_out"), 17.0);
    assert_eq!(
        last(&rec, "b.mode_out"),
        27.0,
        "b.mode = a.mode_out = 17, plus 10 steps"
    );
    // An item the type does not have, and an Enumeration joined to an Integer.
    let bad = system_with(
        "",
        &body.replace("value=\"high\"", "value=\"max\""),
        &with_enums,
    );
    let e = format!("{:#}", Simulation::load(&bad.ssd, step(0.1)).err().unwrap());
    assert!(
        e.contains("parameter 'a.mode': 'max' is no item of its Enumeration type Mode"),
        "{e}"
    );
    let mixed = system_with(
        "",
        &body.replace("endConnector=\"mode\"", "endConnector=\"k\""),
        &with_enums,
    );
    let e = format!(
        "{:#}",
        Simulation::load(&mixed.ssd, step(0.1)).err().unwrap()
    );
    assert!(
        e.contains("'a.mode_out' is an Enumeration but 'b.k' is an Integer"),
        "{e}"
    );
}

#[test]
fn mapping_transformations_map_integer_boolean_and_enumeration_values() {
    let with_enums = Declared {
        enumerations: true,
        ..Declared::default()
    };
    let a = component("a", &[]).replace(
        "<ssv:Parameter name=\"k\"><ssv:Integer value=\"0\"/></ssv:Parameter>",
        "<ssv:Parameter name=\"mode\"><ssv:Enumeration value=\"high\"/></ssv:Parameter>",
    );
    let strip = |c: String| {
        c.replace(
            "<ssv:Parameter name=\"k\"><ssv:Integer value=\"0\"/></ssv:Parameter>",
            "",
        )
        .replace(
            "<ssv:Parameter name=\"b\"><ssv:Boolean value=\"false\"/></ssv:Parameter>",
            "",
        )
    };
    let (b, c) = (strip(component("b", &[])), strip(component("c", &[])));
    let body = in_system(
        &format!("{a}\n{b}\n{c}"),
        r#"<ssd:Connection startElement="a" startConnector="n" endElement="b" endConnector="k">
             <ssc:IntegerMappingTransformation><ssc:MapEntry source="7" target="100"/></ssc:IntegerMappingTransformation></ssd:Connection>
           <ssd:Connection startElement="a" startConnector="nb" endElement="b" endConnector="b">
             <ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/></ssc:BooleanMappingTransformation></ssd:Connection>
           <ssd:Connection startElement="a" startConnector="mode_out" endElement="c" endConnector="mode">
             <ssc:EnumerationMappingTransformation><ssc:MapEntry source="high" target="low"/></ssc:EnumerationMappingTransformation></ssd:Connection>"#,
        r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
    );
    let sys = system_with("", &body, &with_enums);
    let options = Options {
        step: Some(0.1),
        record: Some(
            ["a.n", "b.k", "a.nb", "b.b", "c.mode"]
                .map(String::from)
                .to_vec(),
        ),
        ..Options::default()
    };
    let mut sim = Simulation::load(&sys.ssd, options).unwrap_or_else(|e| panic!("{e:#}"));
    let rec = sim.run_in_memory().unwrap_or_else(|e| panic!("{e:#}"));
    let col = |n: &str| rec.column(n).unwrap();
    // a.n = 7 at t = 0 is mapped to 100; 8, 9, ... pass unchanged.
    assert_eq!((col("a.n")[0], col("b.k")[0]), (7.0, 100.0));
    assert_eq!((col("a.n")[1], col("b.k")[1]), (8.0, 8.0));
    // a.nb = true is mapped to false.
    assert_eq!((col("a.nb")[0], col("b.b")[0]), (1.0, 0.0));
    // a.mode_out = high (7) is mapped to low (1).
    assert_eq!(col("c.mode")[0], 1.0);
    // A mapping of the wrong kind, and an entry that is no item.
    let wrong = body.replacen(
        "IntegerMappingTransformation",
        "BooleanMappingTransformation",
        2,
    );
    let e = format!(
        "{:#}",
        Simulation::load(&system_with("", &wrong, &with_enums).ssd, step(0.1))
            .err()
            .unwrap()
    );
    assert!(
        e.contains("ssc:BooleanMappingTransformation on a connection of Integer variables"),
        "{e}"
    );
    let no_item = body.replace("target=\"low\"", "target=\"medium\"");
    let e = format!(
        "{:#}",
        Simulation::load(&system_with("", &no_item, &with_enums).ssd, step(0.1))
            .err()
            .unwrap()
    );
    assert!(
        e.contains("map entry value 'medium' is not an item of the type of 'c.mode'"),
        "{e}"
    );
}
