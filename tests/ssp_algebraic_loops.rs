//! Algebraic loops between C test FMUs (tests/common/test_fmu.rs): refused naming their
//! variables, delayed on request (`--loops delay`), or iterated to their fixed point
//! (`--loops iterate`) when the FMUs can save and restore their state.

#[path = "common/test_fmu.rs"]
mod test_fmu;

use diffdrive::master::{Iterate, Options, Simulation};
use test_fmu::{
    Declared, System, component, diffdrive, in_system, last, run, s, step, system, system_with,
};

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
    assert_eq!((au[0], bu[0]), (1.0, 0.5));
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

/// `--loops delay` hands a delayed input its output as the step to the point left it, read
/// before any Set of the point (libcosim's Jacobi exchange): for w = x + u, the x of this
/// point with the u of the point before, not the whole output of the point before. And a
/// binding outlives an FMU that sets its parameters back in fmi2SetupExperiment (20-sim's
/// FMUs do), as it does in FMPy and libcosim.
#[test]
fn a_delayed_input_takes_its_output_after_the_step_and_bindings_outlive_setup() {
    // a.w = a.x + a.u -> b.u, b.w = b.x + b.u -> a.u: a loop through state and feedthrough.
    let elements = format!(
        "{}\n{}",
        component("a", &[("u", "2"), ("p_setup", "5")]),
        component("b", &[("u", "1")]),
    );
    let body = in_system(
        &elements,
        r#"<ssd:Connection startElement="a" startConnector="w" endElement="b" endConnector="u"/>
           <ssd:Connection startElement="b" startConnector="w" endElement="a" endConnector="u"/>"#,
        r#"<ssd:DefaultExperiment startTime="0" stopTime="1"/>"#,
    );
    let sys = system(&body);
    let options = Options {
        step: Some(0.1),
        delay_loops: true,
        record: Some(
            ["a.u", "a.x", "b.u", "b.x", "a.p_setup"]
                .map(String::from)
                .to_vec(),
        ),
        ..Options::default()
    };
    let mut sim = Simulation::load(&sys.ssd, options).unwrap_or_else(|e| panic!("{e:#}"));
    assert_eq!(sim.delayed(), vec!["a.w", "b.w"]);
    let rec = sim.run_in_memory().unwrap_or_else(|e| panic!("{e:#}"));
    let col = |n: &str| rec.column(n).unwrap();
    let (au, ax, bu, bx) = (col("a.u"), col("a.x"), col("b.u"), col("b.x"));
    assert_eq!(rec.rows.len(), 11);
    // The first point: the outputs in Initialization Mode, with the bound inputs (x = 0).
    assert_eq!((au[0], bu[0]), (1.0, 2.0));
    for k in 1..rec.rows.len() {
        assert_eq!(bu[k], ax[k] + au[k - 1], "b.u at point {k}");
        assert_eq!(au[k], bx[k] + bu[k - 1], "a.u at point {k}");
        // A whole step staler, the output of the point before, would differ by u h.
        assert_ne!(bu[k], ax[k - 1] + au[k - 1], "b.u at point {k}");
    }
    assert!(
        col("a.p_setup").iter().all(|&p| p == 5.0),
        "the binding was lost in fmi2SetupExperiment: {:?}",
        col("a.p_setup")
    );
}
