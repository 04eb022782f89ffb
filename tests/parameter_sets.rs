//! The shipped systems' parameter sets (systems/parameters/*.ssv, each archive's
//! resources/parameters/): every system binds them by `source=` with no inline value for
//! their names, they hold the FMUs' own start values, a swapped set changes the run, and a
//! sweep or a simulation takes an .ssv as its base set over the system's bindings, refusing
//! a bad one by file, line and value before anything is written.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use diffdrive::master::{Options, Simulation};
use diffdrive::ssp::{System, read_parameter_file};
use diffdrive::sweep::{Spec, Study, run_local};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const SHIPPED: [&str; 7] = [
    "pi_loop",
    "neural_loop",
    "uneven_pi",
    "uneven_neural_shared",
    "pi_loop_me",
    "neural_loop_me",
    "pi_loop_all_me",
];

/// The sets each FMU's components bind, in order after the system's own inline values.
fn sets_of(source: &str) -> &'static [&'static str] {
    match source {
        "resources/DiffDriveRobot.fmu" => &["robot", "drive"],
        "resources/PiWheelController.fmu" => &["pi", "drive"],
        "resources/PostureNavigator.fmu" => &["navigator"],
        _ => &[],
    }
}

fn set_file(name: &str) -> PathBuf {
    Path::new(ROOT).join(format!("systems/parameters/{name}.ssv"))
}

fn names_in(set: &str) -> Vec<String> {
    read_parameter_file(&set_file(set))
        .unwrap()
        .into_iter()
        .map(|p| p.name)
        .collect()
}

#[test]
fn every_shipped_system_binds_the_shared_sets_by_source_and_no_inline_value_for_them() {
    for name in SHIPPED {
        let ssd =
            std::fs::read_to_string(format!("{ROOT}/systems/{name}/SystemStructure.ssd")).unwrap();
        for (n, chunk) in ssd.split("<ssd:Component ").skip(1).enumerate() {
            let chunk = &chunk[..chunk.find("</ssd:Component>").unwrap()];
            let source = chunk.split("source=\"").nth(1).unwrap();
            let source = &source[..source.find('"').unwrap()];
            let bound: Vec<&str> = chunk
                .split("<ssd:ParameterBinding source=\"resources/parameters/")
                .skip(1)
                .map(|s| &s[..s.find(".ssv\"").unwrap()])
                .collect();
            assert_eq!(bound, sets_of(source), "{name}: component {n} ({source})");
            for set in bound {
                for p in names_in(set) {
                    assert!(
                        !chunk.contains(&format!("<ssv:Parameter name=\"{p}\">")),
                        "{name}: {p} of {set}.ssv is also bound inline"
                    );
                }
            }
            // libcosim applies a component's first binding only: the scenario's inline
            // values (the robot's start posture) come first.
            if let (Some(inline), Some(file)) = (
                chunk.find("<ssd:ParameterValues>"),
                chunk.find("<ssd:ParameterBinding source="),
            ) {
                assert!(inline < file, "{name}: {source}: the inline set first");
            }
        }
        // The archive carries the shared files byte for byte.
        let mut zip =
            zip::ZipArchive::new(std::fs::File::open(common::ssp_file(name)).unwrap()).unwrap();
        for set in ["robot", "drive", "navigator"] {
            let mut entry = zip
                .by_name(&format!("resources/parameters/{set}.ssv"))
                .unwrap_or_else(|e| panic!("{name}.ssp: {set}.ssv: {e}"));
            let mut bytes = Vec::new();
            std::io::Read::read_to_end(&mut entry, &mut bytes).unwrap();
            assert_eq!(
                bytes,
                std::fs::read(set_file(set)).unwrap(),
                "{name}: {set}"
            );
        }
    }
}

/// A value as the FMU's description writes its start value.
fn as_start(v: &diffdrive::ssp::system::Value) -> String {
    use diffdrive::ssp::system::Value;
    match v {
        Value::Real(x) => x.to_string(),
        Value::Integer(i) => i.to_string(),
        Value::Boolean(b) => b.to_string(),
        Value::String(s) => s.clone(),
    }
}

#[test]
fn the_shared_sets_hold_the_fmus_start_values_so_the_shipped_runs_are_unchanged() {
    let system = System::open(&common::ssp_file("pi_loop")).unwrap();
    let mut checked = 0;
    for (u, c) in system.components.iter().enumerate() {
        let md = system.description(u);
        for b in &c.bindings {
            let var = &md.variables[b.variable];
            if ["x0", "y0", "phi0", "tau_zR", "tau_zL"].contains(&var.name.as_str()) {
                continue; // the scenario's own values
            }
            let start: f64 = var.start.as_deref().map_or(f64::NAN, |s| match s {
                "true" => 1.0,
                "false" => 0.0,
                s => s.parse().unwrap(),
            });
            let value: f64 = match as_start(&b.value).as_str() {
                "true" => 1.0,
                "false" => 0.0,
                s => s.parse().unwrap(),
            };
            assert_eq!(
                value.to_bits(),
                start.to_bits(),
                "{}.{}: {value} against the start value {start}",
                c.name,
                var.name
            );
            checked += 1;
        }
    }
    let robot = names_in("robot").len() + names_in("drive").len();
    let pi = names_in("pi").len() + names_in("drive").len();
    assert_eq!(checked, robot + 2 * pi + names_in("navigator").len());
}

/// The packaged system `name` unpacked into a folder.
fn unpacked(name: &str) -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap();
    let mut zip =
        zip::ZipArchive::new(std::fs::File::open(common::ssp_file(name)).unwrap()).unwrap();
    zip.extract(dir.path()).unwrap();
    dir
}

fn replace_in(file: &Path, from: &str, to: &str) {
    let text = std::fs::read_to_string(file).unwrap();
    assert_eq!(text.matches(from).count(), 1, "{}: {from}", file.display());
    std::fs::write(file, text.replace(from, to)).unwrap();
}

fn final_values(ssd: &Path, record: &[&str]) -> BTreeMap<String, Vec<f64>> {
    let options = Options {
        stop_time: Some(3.0),
        record: Some(record.iter().map(|s| s.to_string()).collect()),
        ..Options::default()
    };
    let rec = Simulation::load(ssd, options)
        .unwrap()
        .run_in_memory()
        .unwrap();
    rec.header
        .iter()
        .map(|h| (h.clone(), rec.column(h).unwrap()))
        .collect()
}

#[test]
fn a_swapped_set_changes_the_run_and_its_value_reaches_the_fmus() {
    let record = ["robot.x", "robot.y", "robot.M", "pi_R.U_max", "robot.U_max"];
    let shipped = unpacked("pi_loop");
    let before = final_values(&shipped.path().join("SystemStructure.ssd"), &record);
    assert_eq!(before["robot.M"][0], 0.5);
    let heavy = unpacked("pi_loop");
    let params = heavy.path().join("resources/parameters");
    replace_in(
        &params.join("robot.ssv"),
        r#""M"><ssv:Real value="0.5"/>"#,
        r#""M"><ssv:Real value="2"/>"#,
    );
    replace_in(
        &params.join("drive.ssv"),
        r#""U_max"><ssv:Real value="4"/>"#,
        r#""U_max"><ssv:Real value="6"/>"#,
    );
    let after = final_values(&heavy.path().join("SystemStructure.ssd"), &record);
    assert_eq!(after["robot.M"][0], 2.0, "the robot read the new mass");
    // One drive file feeds the plant and both controllers.
    assert_eq!(after["robot.U_max"][0], 6.0);
    assert_eq!(after["pi_R.U_max"][0], 6.0);
    let moved = |r: &BTreeMap<String, Vec<f64>>| (r["robot.x"][300], r["robot.y"][300]);
    assert_ne!(
        moved(&before),
        moved(&after),
        "a heavier robot moves otherwise"
    );
}

fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

fn ssv(params: &str) -> String {
    format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet version="1.0" name="base"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssv:Parameters>
{params}
  </ssv:Parameters>
</ssv:ParameterSet>
"#
    )
}

fn sweep_figures(dir: &Path, body: &str) -> Vec<f64> {
    let text = format!(
        "system = '{}'\nstop = 3.0\nmetrics = ['final:robot.x', 'final:robot.M', 'final:pi_L.U_max']\n{body}",
        common::ssp_file("pi_loop").display()
    );
    let mut spec = Spec::parse(&text, false).unwrap();
    spec.dir = dir.to_path_buf();
    let study = Study::new(spec).unwrap_or_else(|e| panic!("{e:#}"));
    let table = run_local(&study, &study.all_runs(), 1, false, false).unwrap();
    assert!(table.rows[0].error.is_none(), "{:?}", table.rows[0].error);
    let n = study.metrics.names.len();
    table.rows[0].values[table.rows[0].values.len() - n..].to_vec()
}

#[test]
fn a_sweeps_base_set_replaces_the_systems_values_and_the_swept_ones_come_last() {
    let dir = tempfile::tempdir().unwrap();
    write(
        dir.path(),
        "heavy.ssv",
        &ssv(r#"    <ssv:Parameter name="robot.M"><ssv:Real value="2"/></ssv:Parameter>"#),
    );
    write(
        dir.path(),
        "robot_heavy.ssv",
        &ssv(r#"    <ssv:Parameter name="M"><ssv:Real value="2"/></ssv:Parameter>"#),
    );
    write(
        dir.path(),
        "drive.ssv",
        &ssv(r#"    <ssv:Parameter name="U_max"><ssv:Real value="5"/></ssv:Parameter>"#),
    );
    let plain = sweep_figures(dir.path(), "");
    let swept = sweep_figures(
        dir.path(),
        "[[parameters]]\nname = 'robot.M'\nvalues = [2.0]\n",
    );
    let based = sweep_figures(dir.path(), "[[parameter_sets]]\nsource = 'heavy.ssv'\n");
    let prefixed = sweep_figures(
        dir.path(),
        "[[parameter_sets]]\nsource = 'robot_heavy.ssv'\nprefix = 'robot.'\n",
    );
    assert_eq!(plain[1], 0.5);
    assert_eq!(based[1], 2.0);
    assert_ne!(plain[0], based[0]);
    // The base set gives what the same value swept gives.
    assert_eq!(based[0].to_bits(), swept[0].to_bits());
    assert_eq!(prefixed[0].to_bits(), swept[0].to_bits());
    // The swept value wins over the base set's.
    let over = sweep_figures(
        dir.path(),
        "[[parameter_sets]]\nsource = 'heavy.ssv'\n[[parameters]]\nname = 'robot.M'\nvalues = [0.5]\n",
    );
    assert_eq!(over[0].to_bits(), plain[0].to_bits());
    // One set for several components, once per prefix.
    let drive = sweep_figures(
        dir.path(),
        "[[parameter_sets]]\nsource = 'drive.ssv'\nprefix = ['robot.', 'pi_R.', 'pi_L.']\n",
    );
    assert_eq!(drive[2], 5.0);
}

#[test]
fn a_bad_base_set_is_refused_by_file_line_and_value_and_nothing_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let spec = write(
        dir.path(),
        "spec.toml",
        &format!(
            "system = '{}'\nstop = 0.1\nmetrics = ['final:robot.x']\n[[parameter_sets]]\nsource = 'base.ssv'\n",
            common::ssp_file("pi_loop").display()
        ),
    );
    let out = dir.path().join("out.csv");
    let sweep = || {
        Command::new(env!("CARGO_BIN_EXE_diffdrive"))
            .arg("sweep")
            .arg(&spec)
            .arg("-o")
            .arg(&out)
            .output()
            .unwrap()
    };
    let refused = |params: &str, needles: &[&str]| {
        write(dir.path(), "base.ssv", &ssv(params));
        let done = sweep();
        let err = String::from_utf8_lossy(&done.stderr);
        assert_eq!(done.status.code(), Some(1), "{params}: {err}");
        for needle in needles {
            assert!(err.contains(needle), "{needle}: {err}");
        }
        assert!(!out.exists(), "{params}: a partial table");
    };
    refused(
        r#"    <ssv:Parameter name="robot.Mass"><ssv:Real value="2"/></ssv:Parameter>"#,
        &[
            "base.ssv:5: parameter 'robot.Mass' = 2",
            "has no variable 'Mass'",
        ],
    );
    refused(
        r#"    <ssv:Parameter name="robot.M"><ssv:Real value="-1"/></ssv:Parameter>"#,
        &[
            "base.ssv:5: parameter 'robot.M' = -1",
            "outside its declared range",
        ],
    );
    refused(
        r#"    <ssv:Parameter name="robot.M"><ssv:Boolean value="true"/></ssv:Parameter>"#,
        &["base.ssv:5: parameter 'robot.M' = true", "Real"],
    );
    refused(
        r#"    <ssv:Parameter name="robot.M"><ssv:Real value="heavy"/></ssv:Parameter>"#,
        &["base.ssv:5: parameter 'robot.M': 'heavy' is not a valid Real"],
    );
    refused(
        r#"    <ssv:Parameter name="robot.M"><ssv:Real value="2"/>"#,
        &["base.ssv:"],
    );
    refused(
        r#"    <ssv:Parameter name="robot.M"><ssv:Real value="2" unit="g"/></ssv:Parameter>"#,
        &["base.ssv:5: parameter 'robot.M' = 2", "unit=\"g\""],
    );
    refused(
        "    <ssv:Parameter name=\"robot.M\"><ssv:Real value=\"2\"/></ssv:Parameter>\n    <ssv:Parameter name=\"robot.M\"><ssv:Real value=\"3\"/></ssv:Parameter>",
        &["base.ssv:6: parameter 'robot.M' is given a second time (first at line 5)"],
    );
    std::fs::remove_file(dir.path().join("base.ssv")).unwrap();
    let done = sweep();
    let err = String::from_utf8_lossy(&done.stderr);
    assert!(err.contains("base.ssv"), "{err}");
    assert!(!out.exists());
}
