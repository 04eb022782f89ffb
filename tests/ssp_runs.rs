//! A run of a system of C test FMUs (tests/common/test_fmu.rs) from start to end: memory
//! through the importer's callbacks, temporary directories removed, the stop time met
//! exactly, unconnected inputs at their start values (or refused with `--strict`), and an
//! FMU that asks to end the run.

#[path = "common/test_fmu.rs"]
mod test_fmu;

use diffdrive::master::{Options, Simulation};
use test_fmu::{
    Declared, component, diffdrive, in_system, last, run, s, step, system, system_with,
};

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
