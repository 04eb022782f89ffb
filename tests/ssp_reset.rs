//! One loaded system run many times: `Simulation::reset` returns every component to its
//! loaded state (the run after a reset equals a fresh load's, to the bit), and a setting
//! is checked against the FMUs' descriptions before any FMU is called.

mod common;

use diffdrive::master::{Options, Simulation};
use diffdrive::output::Recording;
use diffdrive::ssp::ParamValue;

fn options() -> Options {
    Options {
        stop_time: Some(2.0),
        step: Some(1e-3),
        record: Some(vec!["robot.x".into(), "robot.y".into(), "robot.i_R".into()]),
        ..Options::default()
    }
}

fn same(a: &Recording, b: &Recording) -> bool {
    a.rows.len() == b.rows.len()
        && a.rows
            .iter()
            .zip(&b.rows)
            .all(|(r, s)| r.iter().zip(s).all(|(x, y)| x.to_bits() == y.to_bits()))
}

#[test]
fn a_reset_run_equals_a_fresh_load_and_settings_take_effect() {
    let ssp = common::ssp_file("uneven_pi");
    let mut sim = Simulation::load(&ssp, options()).unwrap();
    let first = sim.run_in_memory().unwrap();
    sim.reset(&[]).unwrap();
    let again = sim.run_in_memory().unwrap();
    assert!(
        same(&first, &again),
        "a run after reset differs from the first"
    );

    let heavy = sim.setting("robot.M", ParamValue::Real(0.8)).unwrap();
    let load = sim.setting("robot.tau_zR", ParamValue::Integer(0)).unwrap();
    assert_eq!(
        load.value,
        ParamValue::Real(0.0),
        "an Integer is taken for a Real"
    );
    sim.reset(&[heavy.clone(), load.clone()]).unwrap();
    let changed = sim.run_in_memory().unwrap();
    assert!(!same(&first, &changed), "the settings changed nothing");

    // The same values bound in a freshly loaded system's FMUs give the same run.
    let mut fresh = Simulation::load(&ssp, options()).unwrap();
    fresh.reset(&[heavy, load]).unwrap();
    assert!(same(&changed, &fresh.run_in_memory().unwrap()));

    // A reset drops the previous run's settings: the system file's bindings again.
    sim.reset(&[]).unwrap();
    assert!(same(&first, &sim.run_in_memory().unwrap()));
}

#[test]
fn every_shipped_system_runs_the_same_after_a_reset() {
    for name in [
        "pi_loop",
        "neural_loop",
        "uneven_pi",
        "uneven_neural_shared",
    ] {
        let options = Options {
            stop_time: Some(1.0),
            step: Some(1e-3),
            ..Options::default()
        };
        let mut sim = Simulation::load(&common::ssp_file(name), options).unwrap();
        let first = sim.run_in_memory().unwrap();
        // A run with other values in between must leave nothing behind.
        let x0 = sim.setting("robot.x0", ParamValue::Real(0.2)).unwrap();
        sim.reset(&[x0]).unwrap();
        let moved = sim.run_in_memory().unwrap();
        assert!(!same(&first, &moved), "{name}: x0 changed nothing");
        sim.reset(&[]).unwrap();
        assert!(
            same(&first, &sim.run_in_memory().unwrap()),
            "{name}: reset run differs"
        );
    }
}

#[test]
fn bad_settings_are_refused_by_name_before_any_call() {
    let sim = Simulation::load(&common::ssp_file("pi_loop"), options()).unwrap();
    let err = |name: &str, v: ParamValue| format!("{:#}", sim.setting(name, v).unwrap_err());
    let cases = [
        (
            "robut.M",
            ParamValue::Real(1.0),
            "'robut.M': no component of that name",
        ),
        (
            "robot.mass",
            ParamValue::Real(1.0),
            "component 'robot' has no variable 'mass'",
        ),
        ("robot.x", ParamValue::Real(1.0), "'robot.x' is an output"),
        ("robot.u_R", ParamValue::Real(1.0), "driven by a connection"),
        (
            "robot.M",
            ParamValue::Boolean(true),
            "is a Real, but the binding gives a Boolean",
        ),
        (
            "robot.M",
            ParamValue::Real(-1.0),
            "outside its declared range",
        ),
        (
            "reference.shape",
            ParamValue::Real(1.5),
            "is an Integer, but the binding gives a Real 1.5",
        ),
    ];
    for (name, value, want) in cases {
        let e = err(name, value);
        assert!(e.contains(want), "{name}: {e}");
    }
}
