//! The robot scenario that `tests/plant_accuracy.rs` judges the plant on and
//! `benches/plant_step.rs` times it on, with its Dop853 reference (included by both with
//! `#[path]`, so the two cannot drift apart).
#![allow(dead_code)]

use diffdrive::models::robot::{RobotInputs, RobotParams, RobotState, derivatives};
use ode_solvers::dop853::Dop853;
use ode_solvers::{OutputType, SVector, System};

/// Length of the scenario [s].
pub const RUN_TIME: f64 = 2.0;

/// (start time, u_r, u_l, tau_zr, tau_zl): changes every 0.14-0.27 s. Full voltage from
/// rest (both currents limited at +I_max), left and right turns, zero commands at speed
/// (limited at -I_max while braking), a command below u_min, and disturbance torques.
pub const SCHEDULE: [(f64, f64, f64, f64, f64); 10] = [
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
pub fn robot_inputs(t: f64) -> RobotInputs {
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

/// `derivatives` as the right-hand side Dop853 integrates.
pub struct RobotRhs {
    pub params: RobotParams,
    pub inputs: RobotInputs,
}

impl System<f64, SVector<f64, 7>> for RobotRhs {
    fn system(&self, _t: f64, y: &SVector<f64, 7>, dy: &mut SVector<f64, 7>) {
        let s = RobotState::from_array((*y).into());
        *dy = SVector::from(derivatives(&self.params, &s, &self.inputs).to_array());
    }
}

/// Dop853 over [0, h], stiffness detection off (the electrical pole makes the problem
/// mildly stiff; at this tolerance accuracy, not stability, sets the step).
pub fn dop853<const N: usize, F: System<f64, SVector<f64, N>>>(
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

/// Reference states at t = h, 2h, ... RUN_TIME, from rest at the origin.
pub fn robot_reference(params: &RobotParams, h: f64, tolerance: f64) -> Vec<RobotState> {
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
