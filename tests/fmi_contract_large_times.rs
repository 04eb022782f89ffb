//! The sampled controllers at large times, through the C ABI of the packaged FMUs: every
//! call answers in bounded time, with a clear status where the sample grid of Ts cannot
//! be resolved in double precision, and samples on its grid where it can.
//!
//! Each case runs on its own thread under a watchdog: a hang fails the test instead of
//! blocking it (the stuck thread ends with the test process).

mod common;

use std::sync::mpsc;
use std::time::{Duration, Instant};

use diffdrive::fmi2::types::Status;
use diffdrive::importer::{CallError, Fmu, Slave};

/// The sampled controllers and their default Ts.
const CONTROLLERS: [(&str, f64); 3] = [
    ("PiWheelController", 0.002),
    ("PostureNavigator", 0.01),
    ("InverseNeuralController", 0.005),
];

/// Far more than any of these calls needs (microseconds), far less than the old counting
/// sampler took for one step at t = 1e16 s (seconds) or for the step after a step to
/// 1e20 s (forever).
const WATCHDOG: Duration = Duration::from_secs(3);

/// Runs `case` on a thread and returns its result, or fails when it does not finish in time.
fn within_watchdog<T: Send + 'static>(what: &str, case: impl FnOnce() -> T + Send + 'static) -> T {
    let (tx, rx) = mpsc::channel();
    let started = Instant::now();
    std::thread::spawn(move || {
        let _ = tx.send(case());
    });
    match rx.recv_timeout(WATCHDOG) {
        Ok(v) => v,
        Err(mpsc::RecvTimeoutError::Timeout) => panic!(
            "{what}: no answer after {:?}: the FMU hangs",
            started.elapsed()
        ),
        Err(mpsc::RecvTimeoutError::Disconnected) => panic!("{what}: the case panicked"),
    }
}

fn status(r: &Result<Status, CallError>) -> Status {
    match r {
        Ok(s) => *s,
        Err(e) => e.status,
    }
}

fn messages(r: &Result<Status, CallError>) -> String {
    match r {
        Ok(_) => String::new(),
        Err(e) => e.messages.join(" | "),
    }
}

fn instance(fmu: &Fmu, name: &str) -> Slave {
    fmu.instantiate(name, false)
        .unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn a_start_time_beyond_the_resolvable_grid_is_refused_at_once() {
    for (name, ts) in CONTROLLERS {
        let path = common::fmu_file(name);
        let (exit, step) = within_watchdog(name, move || {
            let fmu = Fmu::open(&path).unwrap();
            let mut inst = instance(&fmu, "c");
            inst.setup_experiment(1e16, None).unwrap();
            inst.enter_initialization_mode().unwrap();
            let exit = inst.exit_initialization_mode();
            let step = inst.do_step(1e16, ts);
            let step2 = inst.do_step(1e16 + ts, ts);
            assert_ne!(status(&step2), Status::Ok, "{name}");
            (
                (status(&exit), messages(&exit)),
                (status(&step), messages(&step)),
            )
        });
        assert_eq!(exit.0, Status::Error, "{name}: {}", exit.1);
        assert!(
            exit.1.contains("1e16") && exit.1.contains(&format!("Ts = {ts} s")),
            "{name}: the refusal names the start time and Ts: {}",
            exit.1
        );
        assert_eq!(step.0, Status::Error, "{name}: {}", step.1);
    }
}

#[test]
fn a_step_to_1e20_is_refused_and_the_next_call_answers() {
    for (name, ts) in CONTROLLERS {
        let path = common::fmu_file(name);
        let (first, second) = within_watchdog(name, move || {
            let fmu = Fmu::open(&path).unwrap();
            let mut inst = instance(&fmu, "c");
            inst.initialize(0.0, None).unwrap();
            let first = inst.do_step(0.0, 1e20);
            let second = inst.do_step(1e20, ts);
            (
                (status(&first), messages(&first)),
                (status(&second), messages(&second)),
            )
        });
        assert_eq!(first.0, Status::Error, "{name}: {}", first.1);
        assert!(
            first.1.contains("1e20") && first.1.contains(&format!("Ts = {ts} s")),
            "{name}: the refusal names the time and Ts: {}",
            first.1
        );
        assert_ne!(second.0, Status::Ok, "{name}: {}", second.1);
    }
}

/// At t = 1e8 s (three years; ulp(t) = 1.5e-8 s) the grid of 2 ms is still resolved: the
/// PI samples at every second point of h = 1 ms and holds in between, as at t = 0.
#[test]
fn the_pi_samples_on_its_grid_at_1e8_seconds() {
    let per_start = |t0: f64| {
        let path = common::fmu_file("PiWheelController");
        within_watchdog("PiWheelController", move || {
            let fmu = Fmu::open(&path).unwrap();
            let mut inst = instance(&fmu, "pi");
            inst.initialize(t0, None).unwrap();
            let vrs = [fmu.vr("omega_ref").unwrap(), fmu.vr("omega").unwrap()];
            inst.set_real(&vrs, &[10.0, 0.0]).unwrap();
            let u = fmu.vr("u").unwrap();
            (0..40)
                .map(|k| {
                    let t = t0 + k as f64 * 1e-3;
                    let out = inst.get_real(&[u]).unwrap()[0];
                    inst.do_step(t, 1e-3).unwrap();
                    out
                })
                .collect::<Vec<f64>>()
        })
    };
    let at_zero = per_start(0.0);
    let late = per_start(1e8);
    // The integrator winds up by r_-1 Ts e every sample: a new value at every even point.
    for k in 1..at_zero.len() {
        assert_eq!(
            at_zero[k] != at_zero[k - 1],
            k % 2 == 0,
            "t = 0: point {k}: {at_zero:?}"
        );
    }
    assert_eq!(late, at_zero, "the PI at 1e8 s is the PI at 0 s");
}

/// Beyond the limit in a run that started in range: the step that would leave the
/// resolvable range is refused, naming t and Ts; every call before it samples normally.
#[test]
fn the_step_that_leaves_the_resolvable_range_is_refused() {
    let path = common::fmu_file("PiWheelController");
    let (ok, refused) = within_watchdog("PiWheelController", move || {
        let fmu = Fmu::open(&path).unwrap();
        let mut inst = instance(&fmu, "pi");
        inst.initialize(0.0, None).unwrap();
        let ok = status(&inst.do_step(0.0, 1e8));
        let r = inst.do_step(1e8, 1e12);
        (ok, (status(&r), messages(&r)))
    });
    assert_eq!(ok, Status::Ok);
    assert_eq!(refused.0, Status::Error, "{}", refused.1);
    assert!(
        refused.1.contains("Ts = 0.002 s"),
        "the refusal names Ts: {}",
        refused.1
    );
}
