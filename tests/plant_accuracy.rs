//! Accuracy of the plants against a tight-tolerance reference.
//!
//! The reference integrates `derivatives` (the right-hand side written directly from the
//! equations, clamps included) with Dop853 at rtol = atol = 1e-13, one communication
//! interval at a time with the same piecewise-constant inputs the plant gets. Run with
//! `cargo test --release --test plant_accuracy -- --nocapture` to see the figures.

use diffdrive::integrator::DEFAULT_MAX_SUBSTEP;
use diffdrive::models::drive::DriveParams;
use diffdrive::models::robot::{RobotInputs, RobotParams, RobotPlant, RobotState};
use diffdrive::models::wheel::{self, WheelInputs, WheelParams, WheelPlant, WheelState};
use ode_solvers::{SVector, System};

#[path = "common/scenario.rs"]
mod scenario;
use scenario::{RUN_TIME, RobotRhs, dop853, robot_inputs, robot_reference};

/// Reference tolerance (relative and absolute).
const REFERENCE_TOLERANCE: f64 = 1e-13;
/// Tolerances met when every call is a single step (no internal substeps).
const UNSPLIT_TOLERANCE_10MS: f64 = 1e-5;
const UNSPLIT_TOLERANCE_100MS: f64 = 1e-2;
const STATE_NAMES: [&str; 7] = ["x", "y", "phi", "v", "omega", "i_r", "i_l"];

fn wheel_inputs(t: f64) -> WheelInputs {
    let inp = robot_inputs(t);
    WheelInputs {
        u: inp.u_r,
        tau_z: inp.tau_zr,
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

/// Integrate a plant and the reference over a schedule of (duration, inputs) from `start`;
/// the largest absolute error over all states at all communication points.
fn schedule_error(start: RobotState, schedule: &[(f64, RobotInputs)], h: f64) -> f64 {
    let params = RobotParams::default();
    let mut plant = RobotPlant::new(params, start);
    let mut y = SVector::<f64, 7>::from(start.to_array());
    let mut worst: f64 = 0.0;
    for &(duration, inputs) in schedule {
        for _ in 0..(duration / h).round() as usize {
            y = dop853(RobotRhs { params, inputs }, y, h, REFERENCE_TOLERANCE);
            plant.step(&inputs, h).unwrap();
            for (a, b) in plant.state.to_array().iter().zip(y.iter()) {
                worst = worst.max((a - b).abs());
            }
        }
    }
    worst
}

#[test]
fn start_on_the_limiter_threshold_does_not_chatter() {
    // Right wheel exactly on the High threshold (u - e_b = R_a I_max, i = I_max) and still
    // accelerating, left wheel exactly on the Low threshold.
    let params = RobotParams::default();
    let d = params.drive;
    let u = 3.0;
    let omega_r = (u - d.r_a * d.i_max) / d.motor_constant();
    let omega_l = (0.0 + d.r_a * d.i_max) / d.motor_constant();
    let start = RobotState {
        v: 0.5 * params.r * (omega_r + omega_l),
        omega: 0.5 * params.r / params.b * (omega_r - omega_l),
        i_r: d.i_max,
        i_l: -d.i_max,
        ..RobotState::default()
    };
    let inputs = RobotInputs {
        u_r: u,
        u_l: 0.0,
        ..RobotInputs::default()
    };
    let error = schedule_error(start, &[(0.2, inputs)], 1e-3);
    eprintln!("start on the threshold: max abs error {error:.2e}");
    assert!(error < 1e-6);
    let mut plant = RobotPlant::new(params, start);
    for _ in 0..200 {
        plant.step(&inputs, 1e-3).unwrap();
    }
    assert!(
        plant.integrator_stats().switches_located <= 4,
        "{:?}",
        plant.integrator_stats()
    );
}

mod random_scenarios {
    use super::*;
    use proptest::prelude::*;

    fn inputs() -> impl Strategy<Value = (f64, RobotInputs)> {
        (
            0.1..0.3f64,
            -0.5..4.5f64,
            -0.5..4.5f64,
            -3e-3..3e-3f64,
            -3e-3..3e-3f64,
        )
            .prop_map(|(duration, u_r, u_l, tau_zr, tau_zl)| {
                // Whole milliseconds, so that every step size below divides the duration.
                let duration = (duration * 1e3).round() / 1e3;
                (
                    duration,
                    RobotInputs {
                        u_r,
                        u_l,
                        tau_zr,
                        tau_zl,
                    },
                )
            })
    }

    fn start() -> impl Strategy<Value = RobotState> {
        (
            -3.2..3.2f64,
            -1.0..2.0f64,
            -10.0..10.0f64,
            -1.0..1.0f64,
            -1.0..1.0f64,
        )
            .prop_map(|(phi, v, omega, i_r, i_l)| RobotState {
                phi,
                v,
                omega,
                i_r,
                i_l,
                ..RobotState::default()
            })
    }

    proptest! {
        #![proptest_config(ProptestConfig {
            cases: 12,
            failure_persistence: None,
            ..ProptestConfig::default()
        })]

        /// Random commands (beyond both voltage bounds), disturbances and starting states,
        /// at the fine communication steps: within 1e-6 of the reference.
        #[test]
        fn random_schedules_within_1e_6(
            start in start(),
            schedule in proptest::collection::vec(inputs(), 3..6),
            h in prop::sample::select(vec![1e-4, 1e-3]),
        ) {
            let error = schedule_error(start, &schedule, h);
            prop_assert!(error <= 1e-6, "max abs error {error:e}");
        }
    }
}
