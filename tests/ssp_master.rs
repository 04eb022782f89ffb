//! The co-simulation master: evaluation order from feedthrough, algebraic loops, and a
//! clear error (with file and line) for each kind of bad system file.

mod common;

use std::path::PathBuf;

use diffdrive::master::{Options, Simulation, common_step};

/// A system directory: `SystemStructure.ssd` beside `resources/` with the packaged FMUs.
fn system(ssd_body: &str) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let res = dir.path().join("resources");
    std::fs::create_dir(&res).unwrap();
    for name in ["DiffDriveRobot", "WheelDrive"] {
        std::fs::copy(common::fmu_file(name), res.join(format!("{name}.fmu"))).unwrap();
    }
    let ssd = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="test"
  xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
{ssd_body}
  <ssd:DefaultExperiment startTime="0" stopTime="0.5"/>
</ssd:SystemStructureDescription>
"#
    );
    let path = dir.path().join("SystemStructure.ssd");
    std::fs::write(&path, ssd).unwrap();
    (dir, path)
}

const ROBOT: &str = r#"<ssd:Component name="robot" source="resources/DiffDriveRobot.fmu">
  <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
    <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
      <ssv:Parameter name="u_L"><ssv:Real value="2.0"/></ssv:Parameter>
      <ssv:Parameter name="tau_zR"><ssv:Real value="0"/></ssv:Parameter>
      <ssv:Parameter name="tau_zL"><ssv:Real value="0"/></ssv:Parameter>
    </ssv:Parameters></ssv:ParameterSet>
  </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
</ssd:Component>"#;

const WHEEL: &str = r#"<ssd:Component name="wheel" source="resources/WheelDrive.fmu">
  <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
    <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
      <ssv:Parameter name="tau_z"><ssv:Real value="0"/></ssv:Parameter>
    </ssv:Parameters></ssv:ParameterSet>
  </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
</ssd:Component>"#;

fn body(connections: &str) -> String {
    format!(
        "  <ssd:System name=\"s\">\n<ssd:Elements>\n{ROBOT}\n{WHEEL}\n</ssd:Elements>\n<ssd:Connections>\n{connections}\n</ssd:Connections>\n  </ssd:System>"
    )
}

fn load_err(ssd_body: &str) -> String {
    let (_dir, path) = system(ssd_body);
    match Simulation::load(&path, Options::default()) {
        Ok(_) => panic!("the system should have been refused"),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn common_step_divides_every_period() {
    assert_eq!(common_step(&[2e-3, 5e-3, 1e-2]), Some(1e-3));
    assert_eq!(common_step(&[1e-3, 2e-3, 2e-3, 1e-2]), Some(1e-3));
    assert_eq!(common_step(&[4e-3, 6e-3]), Some(2e-3));
    assert_eq!(common_step(&[f64::NAN]), None);
}

#[test]
fn feedthrough_orders_the_evaluation_without_delay() {
    // robot.omega_R (a state, no feedthrough) -> wheel.u; wheel.u_applied (feedthrough from
    // u) -> robot.u_R: the wheel must be evaluated between the robot's outputs and inputs.
    let (_dir, path) = system(&body(
        r#"<ssd:Connection startElement="wheel" startConnector="u_applied" endElement="robot" endConnector="u_R"/>
           <ssd:Connection startElement="robot" startConnector="omega_R" endElement="wheel" endConnector="u"/>"#,
    ));
    let options = Options {
        step: Some(1e-3),
        record: Some(vec![
            "robot.u_R".into(),
            "wheel.u_applied".into(),
            "wheel.u".into(),
            "robot.omega_R".into(),
        ]),
        ..Options::default()
    };
    let mut sim = Simulation::load(&path, options).unwrap();
    assert_eq!(
        sim.plan_text(),
        vec![
            "get robot[omega_R]",
            "set wheel[u]",
            // The recorded wheel.u rides on the wheel's Get after its Set; robot.u_R has no
            // robot Get after its Set, so it is read on its own before each row.
            "get wheel[u_applied, u]",
            "set robot[u_R]"
        ]
    );
    let rec = sim.run_in_memory().unwrap();
    assert_eq!(rec.rows.len(), 501);
    let (u_r, applied) = (
        rec.column("robot.u_R").unwrap(),
        rec.column("wheel.u_applied").unwrap(),
    );
    let (u, omega_r) = (
        rec.column("wheel.u").unwrap(),
        rec.column("robot.omega_R").unwrap(),
    );
    assert_eq!(u_r, applied, "robot.u_R at t is wheel.u_applied at t");
    assert_eq!(u, omega_r, "wheel.u at t is robot.omega_R at t");
    assert!(omega_r.iter().any(|w| *w > 1.0), "the loop does something");
}

#[test]
fn an_algebraic_loop_is_reported() {
    let e = load_err(&body(
        r#"<ssd:Connection startElement="robot" startConnector="u_R_applied" endElement="wheel" endConnector="u"/>
           <ssd:Connection startElement="wheel" startConnector="u_applied" endElement="robot" endConnector="u_R"/>"#,
    ));
    assert!(e.contains("algebraic loop"), "{e}");
    assert!(
        e.contains("robot.u_R_applied") && e.contains("wheel.u_applied"),
        "{e}"
    );
}

#[test]
fn bad_system_files_get_clear_errors() {
    let ok_wheel = r#"<ssd:Connection startElement="robot" startConnector="omega_R" endElement="wheel" endConnector="u"/>"#;
    let ok_robot = r#"<ssd:Connection startElement="wheel" startConnector="u_applied" endElement="robot" endConnector="u_R"/>"#;
    let cases = [
        (
            body(&format!("{ok_robot}\n<ssd:Connection startElement=\"ghost\" startConnector=\"x\" endElement=\"wheel\" endConnector=\"u\"/>")),
            "unknown component 'ghost'",
        ),
        (
            body(&format!("{ok_robot}\n<ssd:Connection startElement=\"robot\" startConnector=\"nope\" endElement=\"wheel\" endConnector=\"u\"/>")),
            "component 'robot' has no connector 'nope'",
        ),
        (
            body(&format!("{ok_robot}\n<ssd:Connection startElement=\"robot\" startConnector=\"x\" endElement=\"wheel\" endConnector=\"omega\"/>")),
            "a connection must end at an input, but 'wheel.omega' is an output",
        ),
        (
            body(&format!("{ok_robot}\n<ssd:Connection startElement=\"wheel\" startConnector=\"u\" endElement=\"robot\" endConnector=\"u_L\"/>{ok_wheel}")),
            "a connection must start at an output, but 'wheel.u' is an input",
        ),
        (
            body(&format!("{ok_robot}{ok_wheel}")).replace("resources/WheelDrive.fmu", "resources/Missing.fmu"),
            "FMU 'resources/Missing.fmu' not found",
        ),
        (
            body(&format!("{ok_robot}{ok_wheel}")).replace("name=\"tau_z\"", "name=\"tau_zz\""),
            "component 'wheel' has no parameter 'tau_zz'",
        ),
        (
            body(&format!("{ok_robot}{ok_wheel}")).replace("<ssd:Elements>", "<ssd:Elements><broken"),
            "not well-formed XML",
        ),
        (
            body(&format!("{ok_robot}{ok_wheel}")).replace(
                "<ssd:Component name=\"wheel\" source=\"resources/WheelDrive.fmu\">",
                "<ssd:Component name=\"wheel\" source=\"resources/WheelDrive.fmu\"><ssd:Connectors><ssd:Connector name=\"u\" kind=\"input\"><ssc:Integer/></ssd:Connector></ssd:Connectors>",
            ),
            "connector 'wheel.u' is declared Integer but the FMU's variable is Real",
        ),
    ];
    for (ssd, needle) in cases {
        let e = load_err(&ssd);
        assert!(e.contains(needle), "expected '{needle}' in: {e}");
        assert!(
            e.contains("SystemStructure.ssd"),
            "the error names the file: {e}"
        );
    }
    let ghost = body(&format!(
        "{ok_robot}\n<ssd:Connection startElement=\"ghost\" startConnector=\"x\" endElement=\"wheel\" endConnector=\"u\"/>"
    ));
    let (_dir, path) = system(&ghost);
    let text = std::fs::read_to_string(&path).unwrap();
    let expected = text.lines().position(|l| l.contains("\"ghost\"")).unwrap() + 1;
    let e = format!(
        "{:#}",
        Simulation::load(&path, Options::default()).err().unwrap()
    );
    assert!(
        e.contains(&format!("SystemStructure.ssd:{expected}:")),
        "the error names line {expected}: {e}"
    );
}

#[test]
fn bad_times_and_cut_files_are_refused_with_file_and_line() {
    let ok = body(
        r#"<ssd:Connection startElement="robot" startConnector="omega_R" endElement="wheel" endConnector="u"/>
           <ssd:Connection startElement="wheel" startConnector="u_applied" endElement="robot" endConnector="u_R"/>"#,
    );
    let (_dir, path) = system(&ok);
    let text = std::fs::read_to_string(&path).unwrap();
    let experiment = text
        .lines()
        .position(|l| l.contains("DefaultExperiment"))
        .unwrap()
        + 1;
    let refused = |text: &str| {
        std::fs::write(&path, text).unwrap();
        let options = Options {
            step: Some(1e-3),
            ..Options::default()
        };
        match Simulation::load(&path, options) {
            Ok(_) => panic!("accepted:\n{text}"),
            Err(e) => format!("{e:#}"),
        }
    };
    let at = format!("SystemStructure.ssd:{experiment}: ");
    for (from, to, needle) in [
        (
            "stopTime=\"0.5\"",
            "stopTime=\"NaN\"",
            "stopTime=\"NaN\" must be a finite",
        ),
        (
            "stopTime=\"0.5\"",
            "stopTime=\"INF\"",
            "stopTime=\"INF\" must be a finite",
        ),
        (
            "stopTime=\"0.5\"",
            "stopTime=\"-1\"",
            "stopTime=\"-1\" must be a finite",
        ),
        (
            "startTime=\"0\"",
            "startTime=\"-2\"",
            "startTime=\"-2\" must be a finite",
        ),
        (
            "startTime=\"0\"",
            "startTime=\"0.5\"",
            "stopTime 0.5 is not after startTime 0.5",
        ),
        ("stopTime=\"0.5\"", "stopTime=\"1e9\"", "stopTime 1e9"),
    ] {
        let e = refused(&text.replace(from, to));
        if to.contains("1e9") {
            assert!(
                e.contains("--step 0.001 over 1e9 s is 1e12 communication points"),
                "{e}"
            );
            continue;
        }
        assert!(e.contains(&at) && e.contains(needle), "{to}: {e}");
    }
    // Cut short anywhere after the root element opens: refused, with the open element.
    let root = text
        .lines()
        .position(|l| l.contains("<ssd:SystemStructureDescription"))
        .unwrap()
        + 1;
    let end = text.rfind("</ssd:SystemStructureDescription>").unwrap();
    for cut in [end, end - 40, text.len() / 2] {
        let e = refused(&text[..cut]);
        assert!(e.contains("SystemStructure.ssd:"), "{e}");
        assert!(
            e.contains("truncated") || e.contains("not well-formed"),
            "cut at {cut}: {e}"
        );
    }
    let e = refused(&text[..end]);
    assert!(
        e.contains(&format!(
            "the file ends inside <ssd:SystemStructureDescription> (opened at line {root})"
        )),
        "{e}"
    );
    let e = refused("");
    assert!(
        e.contains("no <ssd:SystemStructureDescription> element"),
        "{e}"
    );
    // The whole file still loads and runs the requested number of points.
    std::fs::write(&path, &text).unwrap();
    let mut sim = Simulation::load(
        &path,
        Options {
            step: Some(1e-3),
            ..Options::default()
        },
    )
    .unwrap();
    assert_eq!(sim.steps(), 500);
    assert_eq!(sim.run_in_memory().unwrap().rows.len(), 501);
}

fn pi_loop() -> PathBuf {
    common::ssp_file("pi_loop")
}

#[test]
fn multi_rate_controllers_sample_on_their_own_grids() {
    let options = Options {
        stop_time: Some(1.0),
        record: Some(vec![
            "pi_R.u".into(),
            "navigator.omega_Rref".into(),
            "robot.omega_R".into(),
        ]),
        ..Options::default()
    };
    let mut sim = Simulation::load(&pi_loop(), options).unwrap();
    assert_eq!(sim.step(), 1e-3, "the gcd of 1, 2 and 10 ms");
    let rec = sim.run_in_memory().unwrap();
    let (u, nav, omega) = (
        rec.column("pi_R.u").unwrap(),
        rec.column("navigator.omega_Rref").unwrap(),
        rec.column("robot.omega_R").unwrap(),
    );
    let mut u_changes = 0;
    for k in 1..u.len() {
        if k % 2 == 1 {
            assert_eq!(
                u[k],
                u[k - 1],
                "PI (Ts = 2 ms) holds its output at t = {} ms",
                k
            );
        } else if u[k] != u[k - 1] {
            u_changes += 1;
        }
        if k % 10 != 0 {
            assert_eq!(
                nav[k],
                nav[k - 1],
                "navigator (Ts = 10 ms) holds at t = {} ms",
                k
            );
        }
        assert_ne!(
            omega[k],
            omega[k - 1],
            "the plant moves at every step (t = {k} ms)"
        );
    }
    assert!(
        u_changes > 400,
        "the PI output changes at its samples: {u_changes}"
    );
}

#[test]
fn the_pi_loop_reaches_the_final_posture() {
    let options = Options {
        record: Some(vec![
            "navigator.rho".into(),
            "navigator.alpha".into(),
            "navigator.beta".into(),
            "robot.i_R".into(),
        ]),
        ..Options::default()
    };
    let mut sim = Simulation::load(&pi_loop(), options).unwrap();
    let rec = sim.run_in_memory().unwrap();
    let last = rec.rows.last().unwrap();
    assert!((last[0] - 10.0).abs() < 1e-12);
    assert!(last[1] < 1e-4, "rho at 10 s: {}", last[1]);
    assert!(
        last[2].abs() < 1e-3 && last[3].abs() < 1e-3,
        "alpha, beta at 10 s: {last:?}"
    );
    let peak = rec
        .column("robot.i_R")
        .unwrap()
        .iter()
        .fold(0.0f64, |m, i| m.max(i.abs()));
    assert!(
        peak <= 1.0 + 1e-6,
        "the current limit holds in the loop: {peak}"
    );
}

/// Two wheels from one source, driven at 1 V and 2 V, recording their speeds.
fn two_wheels(source: &str) -> String {
    let wheel = |name: &str, u: f64| {
        format!(
            r#"<ssd:Component name="{name}" source="resources/{source}">
  <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
    <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
      <ssv:Parameter name="u"><ssv:Real value="{u}"/></ssv:Parameter>
      <ssv:Parameter name="tau_z"><ssv:Real value="0"/></ssv:Parameter>
    </ssv:Parameters></ssv:ParameterSet>
  </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
</ssd:Component>"#
        )
    };
    format!(
        "  <ssd:System name=\"s\">\n<ssd:Elements>\n{}\n{}\n</ssd:Elements>\n  </ssd:System>",
        wheel("a", 1.0),
        wheel("b", 2.0)
    )
}

fn run_two_wheels(dir: &std::path::Path, path: &std::path::Path) -> (usize, f64, f64) {
    assert!(dir.is_dir());
    let options = Options {
        step: Some(1e-3),
        record: Some(vec!["a.omega".into(), "b.omega".into()]),
        ..Options::default()
    };
    let mut sim = Simulation::load(path, options).unwrap();
    let rec = sim.run_in_memory().unwrap();
    let last = rec.rows.last().unwrap().clone();
    (sim.loaded_fmus(), last[1], last[2])
}

#[test]
fn components_of_one_source_share_its_binary_unless_it_forbids() {
    let (dir, path) = system(&two_wheels("WheelDrive.fmu"));
    let (loaded, a, b) = run_two_wheels(dir.path(), &path);
    assert_eq!(
        loaded, 1,
        "one unpacked, loaded WheelDrive for both components"
    );
    assert!(
        a > 1.0 && (b / a - 2.0).abs() < 1e-3,
        "independent instances: {a}, {b}"
    );

    // The same FMU declaring canBeInstantiatedOnlyOncePerProcess gets a copy per component.
    let once = dir.path().join("resources/WheelDriveOnce.fmu");
    let mut archive =
        zip::ZipArchive::new(std::fs::File::open(common::fmu_file("WheelDrive")).unwrap()).unwrap();
    let mut out = zip::ZipWriter::new(std::fs::File::create(&once).unwrap());
    for i in 0..archive.len() {
        let mut entry = archive.by_index(i).unwrap();
        let name = entry.name().to_string();
        let mut bytes = Vec::new();
        std::io::Read::read_to_end(&mut entry, &mut bytes).unwrap();
        if name == "modelDescription.xml" {
            let xml = String::from_utf8(bytes).unwrap().replace(
                r#"canBeInstantiatedOnlyOncePerProcess="false""#,
                r#"canBeInstantiatedOnlyOncePerProcess="true""#,
            );
            bytes = xml.into_bytes();
        }
        out.start_file(name, zip::write::SimpleFileOptions::default())
            .unwrap();
        std::io::Write::write_all(&mut out, &bytes).unwrap();
    }
    out.finish().unwrap();
    std::fs::write(
        &path,
        std::fs::read_to_string(&path)
            .unwrap()
            .replace("WheelDrive.fmu", "WheelDriveOnce.fmu"),
    )
    .unwrap();
    let (loaded, a_once, b_once) = run_two_wheels(dir.path(), &path);
    assert_eq!(loaded, 2, "one binary per component");
    assert_eq!((a_once, b_once), (a, b));
}
