//! The test FMU of the `ssp_*` tests: tests/c/test_fmu.c, built by the test with the system
//! C compiler and packaged with a modelDescription.xml of the test's own, for the parts of
//! the standard the project's own FMUs do not exercise (memory callbacks, FMUs that ask to
//! stop, non-Real connections, ...); and system directories of its components. Included
//! with `#[path]` by the tests that use it, each of which uses a part.
#![allow(dead_code)]

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use diffdrive::master::{Options, Simulation};

/// tests/c/test_fmu.c compiled once per test process.
pub fn test_fmu_binary() -> &'static Path {
    static BINARY: OnceLock<PathBuf> = OnceLock::new();
    BINARY.get_or_init(|| {
        let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("test_fmu");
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
pub struct Declared {
    /// DefaultExperiment stepSize.
    pub step_size: Option<f64>,
    pub can_handle_variable_step: bool,
    /// Also `mode` and `mode_out`, Enumerations of type Mode, aliases of `k` and `n`.
    pub enumerations: bool,
    /// canGetAndSetFMUstate.
    pub can_get_and_set_state: bool,
}

pub fn model_description(d: &Declared) -> String {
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
    // w, the last variable: its index follows the Enumerations when they are declared.
    let w_index = if d.enumerations { 22 } else { 20 };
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
    <ScalarVariable name="p_setup" valueReference="16" causality="parameter" variability="fixed" description="set back to its start value by fmi2SetupExperiment"><Real start="0"/></ScalarVariable>
    <ScalarVariable name="w" valueReference="17" causality="output" variability="continuous" description="x + u"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="1"/>
      <Unknown index="3" dependencies=""/>
      <Unknown index="7" dependencies="6"/>
      <Unknown index="9" dependencies="8"/>
      <Unknown index="11" dependencies="10"/>
      <Unknown index="12" dependencies=""/>
{enum_outputs}      <Unknown index="{w_index}" dependencies="1"/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"#,
        var = d.can_handle_variable_step,
        state = d.can_get_and_set_state
    )
}

/// Writes the test FMU as `path` (a .fmu archive).
pub fn write_fmu(path: &Path, d: &Declared) {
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

pub const SSD_HEAD: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="test"
  xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues""#;

/// A system directory: `SystemStructure.ssd` (the root element's attributes after the
/// standard namespaces, then `body`) beside `resources/test.fmu`.
pub struct System {
    pub dir: tempfile::TempDir,
    pub ssd: PathBuf,
}

pub fn system_with(root_attrs: &str, body: &str, d: &Declared) -> System {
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

pub fn system(body: &str) -> System {
    system_with("", body, &Declared::default())
}

/// A component of the test FMU with Real parameter values.
pub fn component(name: &str, params: &[(&str, &str)]) -> String {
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

pub fn in_system(elements: &str, connections: &str, experiment: &str) -> String {
    format!(
        "<ssd:System name=\"s\"><ssd:Elements>\n{elements}\n</ssd:Elements>\n<ssd:Connections>{connections}</ssd:Connections></ssd:System>\n{experiment}"
    )
}

pub fn run(sys: &System, options: Options) -> diffdrive::output::Recording {
    let mut sim = Simulation::load(&sys.ssd, options).unwrap_or_else(|e| panic!("{e:#}"));
    sim.run_in_memory().unwrap_or_else(|e| panic!("{e:#}"))
}

pub fn last(rec: &diffdrive::output::Recording, column: &str) -> f64 {
    *rec.column(column)
        .unwrap_or_else(|| panic!("no column {column} in {:?}", rec.header))
        .last()
        .unwrap()
}

pub fn diffdrive(args: &[&str], tmp: &Path) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_diffdrive"))
        .args(args)
        .env("TMPDIR", tmp)
        .output()
        .unwrap()
}

pub fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Two components: `a` (u = 2, gain = 3, so a.y = 6) and `b` (u = 1).
pub fn two_components(connections: &str, annotations: &str) -> String {
    format!(
        "<ssd:System name=\"s\"><ssd:Elements>\n{}\n{}\n</ssd:Elements>\n<ssd:Connections>{connections}</ssd:Connections>{annotations}</ssd:System>\n<ssd:DefaultExperiment startTime=\"0\" stopTime=\"1\"/>",
        component("a", &[("u", "2"), ("gain", "3")]),
        component("b", &[("u", "1")]),
    )
}

pub const EX_NS: &str = r#"
  xmlns:ex="http://example.com/vendor"
  xmlns:oms="https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"
  xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations""#;

pub fn step(h: f64) -> Options {
    Options {
        step: Some(h),
        ..Options::default()
    }
}
