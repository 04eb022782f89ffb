//! The master's model exchange: SSP `implementation`, FMUs with model exchange only, the
//! integrators and the events, on the C test FMUs (tests/c/me_models.c) against closed
//! forms, and the shipped loops with the plant in model exchange against the
//! co-simulation loops. (FMPy's ME simulations of the same FMUs are compared in
//! tests/python/test_master_model_exchange.py.)

mod common;
#[path = "common/me_fmu.rs"]
mod me_fmu;

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::time::Duration;

use diffdrive::importer::Interface;
use diffdrive::master::{Method, Options, Simulation, SolverOptions};
use diffdrive::output::Recording;
use me_fmu::{BOUNCING_BALL, FAULTY, Model, STAIR, TERMINATOR, VAN_DER_POL};

/// A one-component system of `model` (packaged for model exchange only) in `dir`, with
/// the outputs `outputs` declared and `params` bound; `implementation` as written.
fn system_of(
    dir: &Path,
    model: &Model,
    implementation: Option<&str>,
    outputs: &[(&str, &str)],
    params: &[(&str, &str, &str)],
    stop: f64,
) -> PathBuf {
    let fmu = me_fmu::package(model, dir, false);
    let connectors: String = outputs
        .iter()
        .map(|(n, t)| {
            format!("<ssd:Connector name=\"{n}\" kind=\"output\"><ssc:{t}/></ssd:Connector>")
        })
        .collect();
    let parameters: String = params
        .iter()
        .map(|(n, t, v)| {
            format!("<ssv:Parameter name=\"{n}\"><ssv:{t} value=\"{v}\"/></ssv:Parameter>")
        })
        .collect();
    let implementation = implementation
        .map(|i| format!(" implementation=\"{i}\""))
        .unwrap_or_default();
    let ssd = format!(
        r#"<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="me"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="me">
    <ssd:Elements>
      <ssd:Component name="unit" source="{source}"{implementation}>
        <ssd:Connectors>{connectors}</ssd:Connectors>
        <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
          <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>{parameters}</ssv:Parameters></ssv:ParameterSet>
        </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="{stop}"/>
</ssd:SystemStructureDescription>
"#,
        source = fmu.file_name().unwrap().to_string_lossy(),
    );
    let path = dir.join("SystemStructure.ssd");
    std::fs::write(&path, ssd).unwrap();
    path
}

fn options(step: f64, solver: SolverOptions) -> Options {
    Options {
        step: Some(step),
        solver,
        ..Options::default()
    }
}

fn column(rec: &Recording, name: &str) -> Vec<f64> {
    let k = rec
        .header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name} in {:?}", rec.header));
    rec.rows.iter().map(|r| r[k]).collect()
}

/// Runs on a thread of its own, so a hang fails the test instead of stalling the suite.
fn within<T: Send + 'static>(seconds: u64, f: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(Duration::from_secs(seconds))
        .expect("the run neither ended nor failed in time: a hang")
}

#[test]
fn a_bouncing_ball_bounces_where_its_closed_form_says() {
    let dir = tempfile::tempdir().unwrap();
    let ssd = system_of(
        dir.path(),
        &BOUNCING_BALL,
        None,
        &[("h", "Real"), ("bounces", "Integer")],
        &[],
        3.0,
    );
    let mut sim = Simulation::load(&ssd, options(1e-3, SolverOptions::default())).unwrap();
    assert!(
        sim.interfaces_text()[0].starts_with("unit: ModelExchange"),
        "{:?}",
        sim.interfaces_text()
    );
    let rec = sim.run_in_memory().unwrap();
    let (t, h, n) = (
        column(&rec, "time"),
        column(&rec, "unit.h"),
        column(&rec, "unit.bounces"),
    );
    // Free fall from h0 = 1 m, rebounds at e = 0.7 until the speed is under 0.1 m/s.
    let (g, e, v_min) = (9.81f64, 0.7f64, 0.1);
    let mut v = (2.0 * g).sqrt();
    let mut at = (2.0 / g).sqrt();
    let mut bounces = Vec::new();
    loop {
        bounces.push(at);
        v *= e;
        if v < v_min {
            break;
        }
        at += 2.0 * v / g;
    }
    assert_eq!(bounces.len(), 11);
    assert_eq!(*n.last().unwrap(), 11.0, "bounces counted");
    for (k, &tb) in bounces.iter().enumerate() {
        // The counter at the points a millisecond either side of the bounce.
        let before = t.iter().rposition(|&ti| ti < tb - 1e-3).unwrap();
        let after = t.iter().position(|&ti| ti > tb + 1e-3).unwrap();
        assert_eq!(n[before], k as f64, "before bounce {k} at {tb}");
        assert_eq!(n[after], k as f64 + 1.0, "after bounce {k} at {tb}");
    }
    let lowest = h.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(lowest > -1e-6, "the ball went {lowest} m through the floor");
    let stats = sim.exchange_stats().unwrap();
    assert_eq!(stats.state_events, 11, "{stats:?}");
}

/// Van der Pol with mu = 1000: the down-crossings of x0 through 0 and the run's cost.
fn van_der_pol(directional: bool) -> (Vec<f64>, diffdrive::master::ExchangeStats, String) {
    let model = Model {
        directional_derivatives: directional,
        ..VAN_DER_POL
    };
    let dir = tempfile::tempdir().unwrap();
    let ssd = system_of(dir.path(), &model, None, &[("x0", "Real")], &[], 3300.0);
    let mut sim = Simulation::load(&ssd, options(0.5, SolverOptions::default())).unwrap();
    let described = sim.interfaces_text().join("\n");
    let rec = sim.run_in_memory().unwrap();
    let (t, x) = (column(&rec, "time"), column(&rec, "unit.x0"));
    let crossings = (1..t.len())
        .filter(|&k| x[k - 1] > 0.0 && x[k] <= 0.0)
        .map(|k| t[k - 1] + (t[k] - t[k - 1]) * x[k - 1] / (x[k - 1] - x[k]))
        .collect();
    (crossings, sim.exchange_stats().unwrap(), described)
}

#[test]
fn a_stiff_van_der_pol_runs_on_its_directional_derivatives_or_on_differences() {
    let (exact, exact_stats, exact_text) = van_der_pol(true);
    let (diff, diff_stats, diff_text) = van_der_pol(false);
    assert!(
        exact_text.contains("Jacobian by directional derivatives"),
        "{exact_text}"
    );
    assert!(diff_text.contains("Jacobian by differences"), "{diff_text}");
    assert_eq!(exact.len(), 2, "{exact:?}");
    assert_eq!(diff.len(), exact.len());
    // The relaxation period: (3 - 2 ln 2) mu plus 7.01 mu^(-1/3) (Dorodnitsyn).
    let period = (3.0 - 2.0 * 2f64.ln()) * 1000.0 + 7.014 * 1000f64.powf(-1.0 / 3.0);
    let measured = exact[1] - exact[0];
    assert!(
        (measured - period).abs() < 1e-3 * period,
        "period {measured} s, expected {period} s"
    );
    for (a, b) in exact.iter().zip(&diff) {
        assert!((a - b).abs() < 1e-3, "crossings {exact:?} and {diff:?}");
    }
    // A stiff system with 2 states: the implicit solver takes thousands of steps, not the
    // millions an explicit one needs; the differences cost right-hand sides instead of
    // directional derivatives.
    assert!(exact_stats.solver.steps < 50_000, "{exact_stats:?}");
    assert!(
        diff_stats.rhs_calls > exact_stats.rhs_calls,
        "{diff_stats:?} against {exact_stats:?}"
    );
}

#[test]
fn a_stair_steps_at_its_time_events() {
    let dir = tempfile::tempdir().unwrap();
    let ssd = system_of(
        dir.path(),
        &STAIR,
        None,
        &[("counter", "Integer")],
        &[],
        5.5,
    );
    for method in [Method::Bdf, Method::Rk4] {
        let solver = SolverOptions {
            method,
            ..SolverOptions::default()
        };
        let mut sim = Simulation::load(&ssd, options(0.1, solver)).unwrap();
        let rec = sim.run_in_memory().unwrap();
        let (t, n) = (column(&rec, "time"), column(&rec, "unit.counter"));
        for (ti, ni) in t.iter().zip(&n) {
            assert_eq!(*ni, (ti + 1e-9).floor(), "{method:?} at t = {ti}");
        }
        assert_eq!(sim.exchange_stats().unwrap().time_events, 5);
    }
}

#[test]
fn a_model_exchange_fmu_that_asks_to_end_ends_the_run_there() {
    let dir = tempfile::tempdir().unwrap();
    let ssd = system_of(dir.path(), &TERMINATOR, None, &[("x", "Real")], &[], 3.0);
    let mut sim = Simulation::load(&ssd, options(0.25, SolverOptions::default())).unwrap();
    let rec = sim.run_in_memory().unwrap();
    let stopped = sim.stopped.clone().expect("the FMU asked to end the run");
    assert_eq!(stopped.interface, Interface::ModelExchange);
    assert_eq!(stopped.component, "unit");
    assert!((stopped.time - 1.5).abs() < 1e-9, "{stopped:?}");
    let text = stopped.to_string();
    assert!(text.contains("terminateSimulation"), "{text}");
    let last = *column(&rec, "time").last().unwrap();
    assert!((1.25..=1.5).contains(&last), "last row at {last}");
}

#[test]
fn faulty_fmus_are_stopped_with_a_message_naming_the_component_and_the_time() {
    let cases = [
        ("1", "event indicator 0 is NaN"),
        ("2", "the derivatives cannot be evaluated"),
        ("3", "did not settle in 100 rounds"),
    ];
    for (fault, expected) in cases {
        let dir = tempfile::tempdir().unwrap();
        let ssd = system_of(
            dir.path(),
            &FAULTY,
            None,
            &[("x", "Real")],
            &[("fault", "Integer", fault)],
            2.0,
        );
        let message = within(60, move || {
            let mut sim = Simulation::load(&ssd, options(0.1, SolverOptions::default()))?;
            sim.run_in_memory().map(|_| ())
        })
        .expect_err("a fault must end the run with an error");
        let message = format!("{message:#}");
        assert!(
            message.contains("component 'unit'") && message.contains("t = 0.5 s"),
            "fault {fault}: {message}"
        );
        assert!(message.contains(expected), "fault {fault}: {message}");
        drop(dir);
    }
}

#[test]
fn implementation_is_honoured_and_a_wrong_one_refused_by_name() {
    let dir = tempfile::tempdir().unwrap();
    for (implementation, expected) in [
        (
            "CoSimulation",
            "implementation=\"CoSimulation\", but its FMU Stair declares no <CoSimulation>",
        ),
        (
            "Scheduled",
            "implementation=\"Scheduled\" is not one of any",
        ),
    ] {
        let ssd = system_of(dir.path(), &STAIR, Some(implementation), &[], &[], 1.0);
        let e = Simulation::load(&ssd, Options::default()).err().unwrap();
        let e = format!("{e:#}");
        assert!(
            e.contains(expected) && e.contains("component 'unit'"),
            "{e}"
        );
        assert!(
            e.contains("SystemStructure.ssd:"),
            "names the file and line: {e}"
        );
    }
    // An FMU with both: `any` (here: no attribute) picks co-simulation and says so.
    let sim = Simulation::load(&common::ssp_file("pi_loop"), Options::default()).unwrap();
    let text = sim.interfaces_text();
    assert!(
        text.iter()
            .any(|l| l.starts_with("robot: CoSimulation (implementation=\"any\"")),
        "{text:?}"
    );
    assert!(sim.exchange_stats().is_none());
    let sim = Simulation::load(&common::ssp_file("pi_loop_me"), Options::default()).unwrap();
    let text = sim.interfaces_text();
    assert!(
        text.contains(&"robot: ModelExchange".to_string()),
        "{text:?}"
    );
    assert!(
        text.contains(
            &"pi_R: CoSimulation (implementation=\"any\": the FMU has both, co-simulation chosen)"
                .to_string()
        ),
        "{text:?}"
    );
    assert!(
        text.last()
            .unwrap()
            .contains("Jacobian by directional derivatives"),
        "{text:?}"
    );
}

fn run_shipped(name: &str, solver: SolverOptions) -> Recording {
    let mut sim = Simulation::load(
        &common::ssp_file(name),
        Options {
            stop_time: Some(4.0),
            solver,
            ..Options::default()
        },
    )
    .unwrap();
    sim.run_in_memory().unwrap()
}

/// The largest difference of the robot's posture between two runs of one grid.
fn posture_gap(a: &Recording, b: &Recording) -> f64 {
    assert_eq!(a.rows.len(), b.rows.len());
    ["robot.x", "robot.y", "robot.phi"]
        .iter()
        .flat_map(|n| {
            column(a, n)
                .into_iter()
                .zip(column(b, n))
                .map(|(p, q)| (p - q).abs())
        })
        .fold(0.0, f64::max)
}

#[test]
fn the_loops_with_the_plant_in_model_exchange_equal_the_co_simulation_loops() {
    let tight = SolverOptions {
        rtol: Some(1e-8),
        ..SolverOptions::default()
    };
    for (cs, me) in [
        ("pi_loop", "pi_loop_me"),
        ("pi_loop", "pi_loop_all_me"),
        ("neural_loop", "neural_loop_me"),
    ] {
        let reference = run_shipped(cs, SolverOptions::default());
        let loose = posture_gap(&reference, &run_shipped(me, SolverOptions::default()));
        let close = posture_gap(&reference, &run_shipped(me, tight));
        assert!(close < 5e-6, "{me} at rtol 1e-8: {close}");
        assert!(loose < 1e-4, "{me} at the default rtol: {loose}");
        assert!(
            close < loose,
            "{me}: {close} at 1e-8 against {loose} at 1e-6"
        );
    }
    let record = common::compat::Record {
        importer: "diffdrive simulate (this project's master)",
        version: env!("CARGO_PKG_VERSION"),
        interface: "model exchange",
        platform: "linux64",
        check: "its BDF: equals the co-simulation loop within 5e-6 m at rtol 1e-8",
        test: file!(),
    };
    common::compat::record(
        &record,
        ["pi_loop_me.ssp", "pi_loop_all_me.ssp", "neural_loop_me.ssp"],
    );
}

#[test]
fn fixed_step_runs_repeat_to_the_bit_and_a_reset_run_equals_the_first() {
    let rk4 = SolverOptions {
        method: Method::Rk4,
        fixed_step: Some(1e-5),
        ..SolverOptions::default()
    };
    let first = run_shipped("pi_loop_me", rk4);
    let second = run_shipped("pi_loop_me", rk4);
    assert_eq!(first.rows, second.rows);
    let reference = run_shipped("pi_loop", SolverOptions::default());
    assert!(posture_gap(&reference, &first) < 1e-6);
    // A sweep's runs: the same simulation reset and run again.
    let mut sim = Simulation::load(
        &common::ssp_file("pi_loop_me"),
        Options {
            stop_time: Some(1.0),
            ..Options::default()
        },
    )
    .unwrap();
    let a = sim.run_in_memory().unwrap();
    let stats = sim.exchange_stats().unwrap();
    sim.reset(&[]).unwrap();
    let b = sim.run_in_memory().unwrap();
    assert_eq!(a.rows, b.rows);
    assert_eq!(sim.exchange_stats().unwrap(), stats);
}

#[test]
fn the_tolerance_comes_from_the_command_line_the_system_file_or_the_fmus() {
    let dir = tempfile::tempdir().unwrap();
    let ssd = system_of(dir.path(), &BOUNCING_BALL, None, &[("h", "Real")], &[], 1.0);
    let describe = |options: Options| {
        let sim = Simulation::load(&ssd, options).unwrap();
        sim.interfaces_text().last().unwrap().clone()
    };
    // The FMU's DefaultExperiment says 1e-6.
    assert!(describe(Options::default()).contains("bdf, rtol 1e-6,"));
    let text = std::fs::read_to_string(&ssd).unwrap().replace(
        "</ssd:System>",
        r#"<ssd:Annotations><ssc:Annotation type="org.openmodelica"><oms:Annotations xmlns:oms="https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"><oms:SimulationInformation><oms:VariableStepSolver description="cvode" relativeTolerance="1e-9" minimumStepSize="1e-12" maximumStepSize="0.001" initialStepSize="1e-6"/></oms:SimulationInformation></oms:Annotations></ssc:Annotation></ssd:Annotations></ssd:System>"#,
    );
    std::fs::write(&ssd, text).unwrap();
    assert!(describe(Options::default()).contains("bdf, rtol 1e-9,"));
    let cli = Options {
        solver: SolverOptions {
            rtol: Some(1e-4),
            atol: Some(1e-7),
            ..SolverOptions::default()
        },
        ..Options::default()
    };
    let text = describe(cli);
    assert!(text.contains("bdf, rtol 0.0001, atol 1e-7"), "{text}");
}
