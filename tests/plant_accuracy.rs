//! Accuracy of the plants against a tight-tolerance reference.
//!
//! The reference integrates `derivatives` (the right-hand side written directly from the
//! equations, clamps included) with Dop853 at rtol = atol = 1e-13, one communication
//! interval at a time with the same piecewise-constant inputs the plant gets. Run with
//! `cargo test --release --test plant_accuracy -- --nocapture` to see the figures.

use diffdrive::integrator::DEFAULT_MAX_SUBSTEP;
use diffdrive::models::drive::DriveParams;
use diffdrive::models::robot::{RobotInputs, RobotParams, RobotPlant, RobotState, derivatives};
use diffdrive::models::wheel::{self, WheelInputs, WheelParams, WheelPlant, WheelState};
use ode_solvers::dop853::Dop853;
use ode_solvers::{OutputType, SVector, System};

/// Reference tolerance (relative and absolute).
const REFERENCE_TOLERANCE: f64 = 1e-13;
const RUN_TIME: f64 = 2.0;
/// Tolerances met when every call is a single step (no internal substeps).
const UNSPLIT_TOLERANCE_10MS: f64 = 1e-4;
const UNSPLIT_TOLERANCE_100MS: f64 = 1e-2;
const STATE_NAMES: [&str; 7] = ["x", "y", "phi", "v", "omega", "i_r", "i_l"];

/// (start time, u_r, u_l, tau_zr, tau_zl): changes every 0.14-0.27 s. Full voltage from
/// rest (both currents limited at +I_max), left and right turns, zero commands at speed
/// (limited at -I_max while braking), a command below u_min, and disturbance torques.
const SCHEDULE: [(f64, f64, f64, f64, f64); 10] = [
    (0.00, 4.0, 4.0, 0.0, 0.0),
    (0.20, 4.0, 2.0, 0.0, 0.0),
    (0.43, 1.0, 3.5, 0.0, 0.0),
    (0.60, 0.0, 0.0, 0.0, 0.0),
    (0.77, 3.0, 3.0, 2e-3, 0.0),
    (0.91, -1.0, 4.0, 0.0, 0.0),
    (1.18, 2.5, 2.5, 0.0, 1e-3),
    (1.35, 4.0, 0.5, 0.0, 0.0),
    (1.62, 0.0, 0.0, 0.0, 0.0),
    (1.80, 2.0, 4.0, 0.0, 0.0),
];

/// Inputs held over the communication interval starting at `t`.
fn robot_inputs(t: f64) -> RobotInputs {
    let row = SCHEDULE
        .iter()
        .rev()
        .find(|row| row.0 <= t + 1e-9)
        .unwrap_or(&SCHEDULE[0]);
    RobotInputs {
        u_r: row.1,
        u_l: row.2,
        tau_zr: row.3,
        tau_zl: row.4,
    }
}

fn wheel_inputs(t: f64) -> WheelInputs {
    let inp = robot_inputs(t);
    WheelInputs {
        u: inp.u_r,
        tau_z: inp.tau_zr,
    }
}

struct RobotRhs {
    params: RobotParams,
    inputs: RobotInputs,
}

impl System<f64, SVector<f64, 7>> for RobotRhs {
    fn system(&self, _t: f64, y: &SVector<f64, 7>, dy: &mut SVector<f64, 7>) {
        let s = RobotState::from_array((*y).into());
        *dy = SVector::from(derivatives(&self.params, &s, &self.inputs).to_array());
    }
}

struct WheelRhs {
    params: WheelParams,
    inputs: WheelInputs,
}

impl System<f64, SVector<f64, 2>> for WheelRhs {
    fn system(&self, _t: f64, y: &SVector<f64, 2>, dy: &mut SVector<f64, 2>) {
        let s = WheelState {
            omega: y[0],
            i: y[1],
        };
        let d = wheel::derivatives(&self.params, &s, &self.inputs);
        *dy = SVector::<f64, 2>::new(d.omega, d.i);
    }
}

/// Dop853 over [0, h], stiffness detection off (the electrical pole makes the problem
/// mildly stiff; at this tolerance accuracy, not stability, sets the step).
fn dop853<const N: usize, F: System<f64, SVector<f64, N>>>(
    rhs: F,
    y0: SVector<f64, N>,
    h: f64,
    tolerance: f64,
) -> SVector<f64, N> {
    let mut solver = Dop853::from_param(
        rhs,
        0.0,
        h,
        h,
        y0,
        tolerance,
        tolerance,
        0.9,
        0.0,
        0.333,
        6.0,
        h,
        0.0,
        u32::MAX,
        u32::MAX,
        OutputType::Sparse,
    );
    solver.integrate().expect("reference integration failed");
    *solver.y_out().last().expect("reference produced no output")
}

/// Reference states at t = h, 2h, ... RUN_TIME.
fn robot_reference(params: &RobotParams, h: f64, tolerance: f64) -> Vec<RobotState> {
    let steps = (RUN_TIME / h).round() as usize;
    let mut y = SVector::<f64, 7>::zeros();
    (0..steps)
        .map(|k| {
            let rhs = RobotRhs {
                params: *params,
                inputs: robot_inputs(k as f64 * h),
            };
            y = dop853(rhs, y, h, tolerance);
            RobotState::from_array(y.into())
        })
        .collect()
}

fn robot_run(params: &RobotParams, h: f64) -> (Vec<RobotState>, RobotPlant) {
    robot_run_with(params, h, DEFAULT_MAX_SUBSTEP)
}

fn robot_run_with(params: &RobotParams, h: f64, max_substep: f64) -> (Vec<RobotState>, RobotPlant) {
    let steps = (RUN_TIME / h).round() as usize;
    let mut plant = RobotPlant::new(*params, RobotState::default());
    plant.set_max_substep(max_substep);
    let states = (0..steps)
        .map(|k| {
            plant.step(&robot_inputs(k as f64 * h), h).unwrap();
            plant.state
        })
        .collect();
    (states, plant)
}

/// Largest absolute error of each state over all communication points.
fn robot_errors(run: &[RobotState], reference: &[RobotState]) -> [f64; 7] {
    let mut worst = [0.0f64; 7];
    for (a, b) in run.iter().zip(reference) {
        for (w, (x, y)) in worst.iter_mut().zip(a.to_array().iter().zip(b.to_array())) {
            *w = w.max((x - y).abs());
        }
    }
    worst
}

fn max_of(errors: &[f64]) -> f64 {
    errors.iter().copied().fold(0.0, f64::max)
}

fn report(label: &str, errors: &[f64; 7]) {
    let per_state: Vec<String> = STATE_NAMES
        .iter()
        .zip(errors)
        .map(|(n, e)| format!("{n} {e:.1e}"))
        .collect();
    eprintln!(
        "{label}: max abs error {:.2e} ({})",
        max_of(errors),
        per_state.join(", ")
    );
}

fn check_robot(params: &RobotParams, h: f64, tolerance: f64, label: &str) -> Vec<RobotState> {
    let reference = robot_reference(params, h, REFERENCE_TOLERANCE);
    let (run, plant) = robot_run(params, h);
    let errors = robot_errors(&run, &reference);
    report(&format!("{label} h = {h:e}"), &errors);
    eprintln!("  integrator: {:?}", plant.integrator_stats());
    assert!(
        max_of(&errors) <= tolerance,
        "{label} h = {h}: max abs error {:e} > {tolerance:e}",
        max_of(&errors)
    );
    run
}

#[test]
fn reference_is_converged() {
    // The reference must be far better than the 1e-6 it judges.
    let params = RobotParams::default();
    let tight = robot_reference(&params, 1e-2, REFERENCE_TOLERANCE);
    let loose = robot_reference(&params, 1e-2, 1e-11);
    let errors = robot_errors(&loose, &tight);
    report("reference 1e-11 vs 1e-13", &errors);
    assert!(max_of(&errors) < 1e-8);
}

#[test]
fn robot_fine_steps_within_1e_6() {
    let params = RobotParams::default();
    for h in [1e-4, 1e-3] {
        check_robot(&params, h, 1e-6, "robot");
    }
}

#[test]
fn robot_coarse_steps_stay_close() {
    // Calls longer than the integrator's 5 ms maximum substep are split, so coarse
    // communication steps keep the fine-step accuracy; only the inputs are coarser.
    let params = RobotParams::default();
    for h in [1e-2, 0.1] {
        let run = check_robot(&params, h, 1e-6, "robot");
        let bound = params.drive.i_max + 1e-6;
        assert!(
            run.iter()
                .all(|s| s.i_r.abs() <= bound && s.i_l.abs() <= bound)
        );
    }
}

#[test]
fn robot_with_rotor_inertia_within_1e_6() {
    let params = RobotParams {
        rotor_inertia: true,
        ..RobotParams::default()
    };
    check_robot(&params, 1e-3, 1e-6, "robot, rotor inertia on,");
}

#[test]
fn robot_single_step_per_call_is_stable_and_close() {
    // Without splitting every call is one ETDRK4 step (plus switch location): what the
    // method itself achieves at coarse steps.
    let params = RobotParams::default();
    for (h, tolerance) in [
        (1e-2, UNSPLIT_TOLERANCE_10MS),
        (0.1, UNSPLIT_TOLERANCE_100MS),
    ] {
        let reference = robot_reference(&params, h, REFERENCE_TOLERANCE);
        let (run, plant) = robot_run_with(&params, h, f64::INFINITY);
        let errors = robot_errors(&run, &reference);
        report(&format!("robot unsplit h = {h:e}"), &errors);
        eprintln!("  integrator: {:?}", plant.integrator_stats());
        assert!(max_of(&errors) <= tolerance, "h = {h}: {errors:?}");
        let bound = params.drive.i_max + 1e-6;
        assert!(
            run.iter()
                .all(|s| s.i_r.abs() <= bound && s.i_l.abs() <= bound)
        );
    }
}

#[test]
fn wheel_matches_reference_at_all_steps() {
    let params = WheelParams::default();
    for (h, tolerance) in [(1e-4, 1e-6), (1e-3, 1e-6), (1e-2, 1e-6), (0.1, 1e-6)] {
        let steps = (RUN_TIME / h).round() as usize;
        let mut plant = WheelPlant::new(params, WheelState::default());
        let mut y = SVector::<f64, 2>::zeros();
        let mut worst = [0.0f64; 2];
        let mut peak_current: f64 = 0.0;
        for k in 0..steps {
            let inputs = wheel_inputs(k as f64 * h);
            y = dop853(WheelRhs { params, inputs }, y, h, REFERENCE_TOLERANCE);
            plant.step(&inputs, h).unwrap();
            worst[0] = worst[0].max((plant.state.omega - y[0]).abs());
            worst[1] = worst[1].max((plant.state.i - y[1]).abs());
            peak_current = peak_current.max(plant.state.i.abs());
        }
        eprintln!(
            "wheel h = {h:e}: max abs error omega {:.1e}, i {:.1e}; {:?}",
            worst[0],
            worst[1],
            plant.integrator_stats()
        );
        assert!(worst[0].max(worst[1]) <= tolerance, "h = {h}: {worst:?}");
        assert!(peak_current <= params.drive.i_max + 1e-6);
        assert!(
            peak_current > params.drive.i_max - 1e-3,
            "limit never reached"
        );
    }
}

#[test]
fn equal_voltages_drive_straight() {
    let mut plant = RobotPlant::new(RobotParams::default(), RobotState::default());
    let inputs = RobotInputs {
        u_r: 3.0,
        u_l: 3.0,
        ..RobotInputs::default()
    };
    for h in [1e-4, 1e-3, 1e-2, 0.1f64] {
        for _ in 0..(0.5 / h).round() as usize {
            plant.step(&inputs, h).unwrap();
            assert!(plant.state.y.abs() <= 1e-12, "y = {}", plant.state.y);
            assert!(plant.state.phi.abs() <= 1e-12, "phi = {}", plant.state.phi);
        }
    }
    assert!(
        plant.state.x > 1.0,
        "it must have moved: x = {}",
        plant.state.x
    );
}

#[test]
fn more_voltage_on_the_right_turns_left() {
    let mut plant = RobotPlant::new(RobotParams::default(), RobotState::default());
    let inputs = RobotInputs {
        u_r: 3.0,
        u_l: 1.0,
        ..RobotInputs::default()
    };
    let mut previous_phi = 0.0;
    for _ in 0..1000 {
        plant.step(&inputs, 1e-3).unwrap();
        assert!(plant.state.phi > previous_phi, "phi must increase");
        previous_phi = plant.state.phi;
    }
    assert!(plant.state.omega > 0.5);
    assert!(plant.state.y > 0.0, "turning left from phi = 0 goes to +y");
    // Mirror image: more on the left turns right by the same amount.
    let mut mirrored = RobotPlant::new(RobotParams::default(), RobotState::default());
    let swapped = RobotInputs {
        u_r: 1.0,
        u_l: 3.0,
        ..RobotInputs::default()
    };
    for _ in 0..1000 {
        mirrored.step(&swapped, 1e-3).unwrap();
    }
    assert!((mirrored.state.phi + plant.state.phi).abs() < 1e-12);
    assert!((mirrored.state.y + plant.state.y).abs() < 1e-12);
}

#[test]
fn current_stays_within_the_limit() {
    // Dense check at 10 us steps through starts, reversals of the command and braking.
    let params = RobotParams::default();
    let h = 1e-5;
    let mut plant = RobotPlant::new(params, RobotState::default());
    let mut peak: f64 = 0.0;
    let mut peak_negative: f64 = 0.0;
    for k in 0..(RUN_TIME / h).round() as usize {
        plant.step(&robot_inputs(k as f64 * h), h).unwrap();
        let s = plant.state;
        peak = peak.max(s.i_r).max(s.i_l);
        peak_negative = peak_negative.min(s.i_r).min(s.i_l);
    }
    eprintln!(
        "current range [{peak_negative:.9}, {peak:.9}] A; {:?}",
        plant.integrator_stats()
    );
    assert!(peak <= params.drive.i_max + 1e-6);
    assert!(peak_negative >= -params.drive.i_max - 1e-6);
    // The run must really have exercised both sides of the limiter.
    assert!(peak > params.drive.i_max - 1e-6);
    assert!(peak_negative < -params.drive.i_max + 1e-6);
}

#[test]
fn limiter_switches_are_located_inside_steps() {
    let (_, plant) = robot_run(&RobotParams::default(), 1e-3);
    let stats = plant.integrator_stats();
    assert!(stats.switches_located >= 4, "{stats:?}");
    // Fixed step: coefficients are built for a handful of modes plus the switch segments,
    // not per step.
    assert!(
        stats.coefficient_builds < 20 + 4 * stats.switches_located,
        "{stats:?}"
    );
}

#[test]
fn drive_defaults_are_the_paper_notes_values() {
    let d = DriveParams::default();
    assert_eq!(d.n, 80.0 / 12.0);
    assert_eq!((d.u_min, d.u_max, d.i_max), (0.0, 4.0, 1.0));
}

#[test]
fn zz_probe() {
    for (label, d) in [("d=0", 0.0), ("d=0.005", 0.005)] {
        let params = RobotParams {
            d,
            ..RobotParams::default()
        };
        for h in [1e-4, 1e-3, 1e-2] {
            let reference = robot_reference(&params, h, REFERENCE_TOLERANCE);
            let (run, _) = robot_run(&params, h);
            report(
                &format!("probe {label} h={h}"),
                &robot_errors(&run, &reference),
            );
            if h == 1e-3 {
                for (k, (a, b)) in run.iter().zip(&reference).enumerate() {
                    if k % 50 == 0 {
                        eprintln!(
                            "t={:.3} omega err {:.2e} omega {:.3} v {:.3} i {:.3} {:.3}",
                            (k + 1) as f64 * h,
                            a.omega - b.omega,
                            b.omega,
                            b.v,
                            b.i_r,
                            b.i_l
                        );
                    }
                }
            }
        }
    }
}
