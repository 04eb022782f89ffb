//! `DiffDriveRobot.fmu`: the robot plant of eqs. (2), (6), (10)-(12), (15)-(16).

use serde::{Deserialize, Serialize};

use super::PlantSlot;
use crate::fmi2::model::{
    DefaultExperiment, Jacobian, Log, Model, ModelInfo, Start, StepError, Variability::*, Variable,
};
use crate::models::robot::{
    self, RobotInputs, RobotParams, RobotPlant, RobotState, rate, switching_functions,
};

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct RobotOutputs {
    pub x: f64,
    pub y: f64,
    pub phi: f64,
    pub v: f64,
    pub omega: f64,
    pub omega_r: f64,
    pub omega_l: f64,
    pub i_r: f64,
    pub i_l: f64,
    pub u_r_applied: f64,
    pub u_l_applied: f64,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct DiffDriveRobot {
    pub params: RobotParams,
    pub x0: f64,
    pub y0: f64,
    pub phi0: f64,
    pub inputs: RobotInputs,
    pub out: RobotOutputs,
    /// The state derivatives of model exchange, computed with the outputs; not saved in
    /// an FMU state, as `calculate` gives them again.
    #[serde(skip)]
    pub der: RobotState,
    /// Present from leaving Initialization Mode on.
    pub plant: PlantSlot<RobotPlant>,
}

impl DiffDriveRobot {
    fn initial_state(&self) -> RobotState {
        RobotState {
            x: self.x0,
            y: self.y0,
            phi: self.phi0,
            ..RobotState::default()
        }
    }
}

/// Value references, named: the one place their numbers are written. Inputs 1.., outputs
/// 10.., robot parameters 100.., the drive's 120.., the initial posture 140...
mod vr {
    use crate::fmu_models::DriveRefs;

    pub const U_R: u32 = 1;
    pub const U_L: u32 = 2;
    pub const TAU_ZR: u32 = 3;
    pub const TAU_ZL: u32 = 4;
    pub const X: u32 = 10;
    pub const Y: u32 = 11;
    pub const PHI: u32 = 12;
    pub const V: u32 = 13;
    pub const OMEGA: u32 = 14;
    pub const OMEGA_R: u32 = 15;
    pub const OMEGA_L: u32 = 16;
    pub const I_R: u32 = 17;
    pub const I_L: u32 = 18;
    pub const U_R_APPLIED: u32 = 19;
    pub const U_L_APPLIED: u32 = 20;
    /// The state derivatives (model exchange), locals.
    pub const DER_X: u32 = 30;
    pub const DER_Y: u32 = 31;
    pub const DER_PHI: u32 = 32;
    pub const DER_V: u32 = 33;
    pub const DER_OMEGA: u32 = 34;
    pub const DER_I_R: u32 = 35;
    pub const DER_I_L: u32 = 36;
    pub const R: u32 = 100;
    pub const B: u32 = 101;
    pub const D: u32 = 102;
    pub const M: u32 = 103;
    pub const I_C: u32 = 104;
    pub const ROTOR_INERTIA: u32 = 105;
    pub const X0: u32 = 140;
    pub const Y0: u32 = 141;
    pub const PHI0: u32 = 142;
    pub const DRIVE: DriveRefs = DriveRefs::from(120);
    const DR: DriveRefs = DRIVE;
    /// Every exact parameter a derivative's initial value is computed from.
    pub const PARAMETERS: [u32; 18] = crate::fmu_models::join(&[
        &[R, B, D, M, I_C, ROTOR_INERTIA, X0, Y0, PHI0],
        &[
            DR.n, DR.k_tau, DR.r_a, DR.l_a, DR.b_e, DR.j_r, DR.u_min, DR.u_max, DR.i_max,
        ],
    ]);
    /// The states, their derivatives and the inputs in the order of
    /// `RobotState::to_array` and of the robot's Jacobian.
    pub const STATES: [u32; 7] = [X, Y, PHI, V, OMEGA, I_R, I_L];
    pub const DERIVATIVES: [u32; 7] = [DER_X, DER_Y, DER_PHI, DER_V, DER_OMEGA, DER_I_R, DER_I_L];
    pub const INPUTS: [u32; 4] = [U_R, U_L, TAU_ZR, TAU_ZL];
    /// What each derivative depends on: eq. (2) for the posture, (10)-(11) with the
    /// torques (12) for the velocities, (15)-(16) for the currents.
    pub const POSTURE_RATE: &[u32] = &[PHI, V, OMEGA];
    pub const ACCELERATION: &[u32] = &[V, OMEGA, I_R, I_L, TAU_ZR, TAU_ZL];
    pub const RIGHT_CURRENT_RATE: &[u32] = &[V, OMEGA, I_R, U_R];
    pub const LEFT_CURRENT_RATE: &[u32] = &[V, OMEGA, I_L, U_L];
}

/// The reference result's experiment: both motors' voltages ramp up in 0.2 s, the right
/// to 3 V and the left to 2 V, so the robot drives off on a left-hand curve; from 0.6 s a
/// braking torque on the left wheel grows to 0.01 N.m and tightens the curve.
pub const EXPERIMENT: super::Experiment = super::Experiment {
    stop_time: 0.9,
    times: &[0.0, 0.2, 0.6, 0.9],
    inputs: &[
        ("u_R", &[0.0, 3.0, 3.0, 3.0]),
        ("u_L", &[0.0, 2.0, 2.0, 2.0]),
        ("tau_zR", &[0.0, 0.0, 0.0, 0.0]),
        ("tau_zL", &[0.0, 0.0, 0.0, 0.01]),
    ],
    about: "<p>Inputs: the right motor's voltage <code>u_R</code> ramps from 0 to 3 V and \
        the left's <code>u_L</code> from 0 to 2 V in the first 0.2 s, then both hold; the \
        disturbance torque on the left wheel <code>tau_zL</code> ramps from 0 at 0.6 s to \
        0.01 N.m at 0.9 s (it brakes), the right one <code>tau_zR</code> stays 0.</p>\
        <p>What to expect: the currents <code>i_R</code>, <code>i_L</code> peak near \
        0.85 A and 0.57 A at the end of the ramps (below the 1 A limit, so \
        <code>u_R_applied</code>, <code>u_L_applied</code> equal the commands) and fall as \
        the back EMF catches up; <code>omega_R</code> settles near 59 rad/s above \
        <code>omega_L</code> near 45 rad/s, so <code>omega</code> is about 4.5 rad/s and \
        the heading <code>phi</code> grows to about 3.5 rad: the robot drives a tight \
        left-hand circle from the origin at about 1.3 m/s, tightened from 0.6 s on as the \
        left wheel is braked.</p>",
};

const DOCUMENTATION: &str = r#"
<h2>Model</h2>
<p>Posture q = [x y phi] of the reference point P (the centre of gravity, d ahead of the
axle midpoint), velocities v = [v omega] and armature currents i = [i_R i_L]: seven states.
Kinematics (2), wheel speeds (6), dynamics (10)-(11) with viscous friction, motor torques
(12) and the electrical equations (15)-(16).</p>
<h2>Departures from the paper's letter</h2>
<ul>
<li>Eq. (17) prints L_a where L_a<sup>-1</sup> is meant: di/dt = (u - R_a i - N K_tau D v)/L_a.</li>
<li>A positive disturbance torque tau_z brakes its wheel, as in (10) and (14); (9) has the sign wrong.</li>
<li>The driver is a current-limiting driver: the commanded voltage is clamped to
[U_min, U_max] and then to [e_b - R_a I_max, e_b + R_a I_max], e_b = N K_tau omega_wheel.
The outputs u_R_applied and u_L_applied give the voltage it applies.</li>
<li>Drive parameters are not in the paper; they are fitted so that eq. (19) reproduces
eq. (36) (see docs/paper-notes.md in the source of this FMU). Rotor inertia is off by default, as in (10)-(11).</li>
</ul>
<h2>Integration</h2>
<p>Inside fmi2DoStep the linear electro-mechanical part is integrated exactly by matrix
exponentials and the small nonlinear terms by a fourth-order exponential Runge-Kutta
method; current-limit switches inside a step are located. Any communication step from
1e-5 s to 0.1 s is accurate and stable.</p>
"#;

impl super::HasDrive for DiffDriveRobot {
    fn drive(&mut self) -> &mut crate::models::drive::DriveParams {
        &mut self.params.drive
    }
}

impl Model for DiffDriveRobot {
    fn info() -> ModelInfo {
        ModelInfo::of_project(
            "DiffDriveRobot",
            "Two-wheel differential-drive robot with DC motors, gearboxes and \
                          current-limiting drivers",
            DefaultExperiment::from_zero(10.0, 1e-3),
            DOCUMENTATION,
        )
    }

    fn variables() -> Vec<Variable<Self>> {
        type M = DiffDriveRobot;
        let mut v = vec![
            Variable::real("u_R", vr::U_R, |m: &mut M| &mut m.inputs.u_r)
                .input(Start::Real(0.0))
                .unit("V")
                .describe("Commanded voltage of the right motor"),
            Variable::real("u_L", vr::U_L, |m: &mut M| &mut m.inputs.u_l)
                .input(Start::Real(0.0))
                .unit("V")
                .describe("Commanded voltage of the left motor"),
            Variable::real("tau_zR", vr::TAU_ZR, |m: &mut M| &mut m.inputs.tau_zr)
                .input(Start::Real(0.0))
                .unit("N.m")
                .describe("Disturbance torque on the right wheel (positive brakes)"),
            Variable::real("tau_zL", vr::TAU_ZL, |m: &mut M| &mut m.inputs.tau_zl)
                .input(Start::Real(0.0))
                .unit("N.m")
                .describe("Disturbance torque on the left wheel (positive brakes)"),
            Variable::real("x", vr::X, |m: &mut M| &mut m.out.x)
                .output()
                .unit("m")
                .initial_deps(&[vr::X0])
                .describe("Position x of the reference point P"),
            Variable::real("y", vr::Y, |m: &mut M| &mut m.out.y)
                .output()
                .unit("m")
                .initial_deps(&[vr::Y0])
                .describe("Position y of the reference point P"),
            Variable::real("phi", vr::PHI, |m: &mut M| &mut m.out.phi)
                .output()
                .unit("rad")
                .display_unit("deg")
                .initial_deps(&[vr::PHI0])
                .describe("Heading (not wrapped)"),
            Variable::real("v", vr::V, |m: &mut M| &mut m.out.v)
                .output()
                .unit("m/s")
                .describe("Linear velocity"),
            Variable::real("omega", vr::OMEGA, |m: &mut M| &mut m.out.omega)
                .output()
                .unit("rad/s")
                .display_unit("deg/s")
                .describe("Angular velocity"),
            Variable::real("omega_R", vr::OMEGA_R, |m: &mut M| &mut m.out.omega_r)
                .output()
                .unit("rad/s")
                .display_unit("rpm")
                .describe("Right wheel angular velocity, eq. (6)"),
            Variable::real("omega_L", vr::OMEGA_L, |m: &mut M| &mut m.out.omega_l)
                .output()
                .unit("rad/s")
                .display_unit("rpm")
                .describe("Left wheel angular velocity, eq. (6)"),
            Variable::real("i_R", vr::I_R, |m: &mut M| &mut m.out.i_r)
                .output()
                .unit("A")
                .describe("Right armature current"),
            Variable::real("i_L", vr::I_L, |m: &mut M| &mut m.out.i_l)
                .output()
                .unit("A")
                .describe("Left armature current"),
            Variable::real("u_R_applied", vr::U_R_APPLIED, |m: &mut M| {
                &mut m.out.u_r_applied
            })
            .output()
            .unit("V")
            .feedthrough(&[vr::U_R])
            .describe("Voltage the right driver applies after its voltage and current limits"),
            Variable::real("u_L_applied", vr::U_L_APPLIED, |m: &mut M| {
                &mut m.out.u_l_applied
            })
            .output()
            .unit("V")
            .feedthrough(&[vr::U_L])
            .describe("Voltage the left driver applies after its voltage and current limits"),
            Variable::real("der(x)", vr::DER_X, |m: &mut M| &mut m.der.x)
                .derivative_of(vr::X, vr::POSTURE_RATE)
                .initial_deps(&vr::PARAMETERS)
                .unit("m/s")
                .describe("Rate of x, eq. (2)"),
            Variable::real("der(y)", vr::DER_Y, |m: &mut M| &mut m.der.y)
                .derivative_of(vr::Y, vr::POSTURE_RATE)
                .initial_deps(&vr::PARAMETERS)
                .unit("m/s")
                .describe("Rate of y, eq. (2)"),
            Variable::real("der(phi)", vr::DER_PHI, |m: &mut M| &mut m.der.phi)
                .derivative_of(vr::PHI, &[vr::OMEGA])
                .initial_deps(&vr::PARAMETERS)
                .unit("rad/s")
                .display_unit("deg/s")
                .describe("Rate of the heading, omega"),
            Variable::real("der(v)", vr::DER_V, |m: &mut M| &mut m.der.v)
                .derivative_of(vr::V, vr::ACCELERATION)
                .initial_deps(&vr::PARAMETERS)
                .unit("m/s2")
                .describe("Forward acceleration, eq. (10)"),
            Variable::real("der(omega)", vr::DER_OMEGA, |m: &mut M| &mut m.der.omega)
                .derivative_of(vr::OMEGA, vr::ACCELERATION)
                .initial_deps(&vr::PARAMETERS)
                .unit("rad/s2")
                .display_unit("deg/s2")
                .describe("Angular acceleration, eq. (11)"),
            Variable::real("der(i_R)", vr::DER_I_R, |m: &mut M| &mut m.der.i_r)
                .derivative_of(vr::I_R, vr::RIGHT_CURRENT_RATE)
                .initial_deps(&vr::PARAMETERS)
                .unit("A/s")
                .describe("Rate of the right current, eq. (15) with the driver's limits"),
            Variable::real("der(i_L)", vr::DER_I_L, |m: &mut M| &mut m.der.i_l)
                .derivative_of(vr::I_L, vr::LEFT_CURRENT_RATE)
                .initial_deps(&vr::PARAMETERS)
                .unit("A/s")
                .describe("Rate of the left current, eq. (16) with the driver's limits"),
            Variable::real("r", vr::R, |m: &mut M| &mut m.params.r)
                .parameter(Fixed, Start::Real(0.025))
                .unit("m")
                .display_unit("mm")
                .min(1e-6)
                .describe("Wheel radius (Table 1)"),
            Variable::real("b", vr::B, |m: &mut M| &mut m.params.b)
                .parameter(Fixed, Start::Real(0.035))
                .unit("m")
                .display_unit("mm")
                .min(1e-6)
                .describe("Half the distance between the wheels (Table 1)"),
            Variable::real("d", vr::D, |m: &mut M| &mut m.params.d)
                .parameter(Fixed, Start::Real(0.005))
                .unit("m")
                .display_unit("mm")
                .describe("Offset of the centre of gravity ahead of the axle midpoint (Table 1)"),
            Variable::real("M", vr::M, |m: &mut M| &mut m.params.m)
                .parameter(Fixed, Start::Real(0.5))
                .unit("kg")
                .min(1e-9)
                .describe("Robot mass including wheels and motors (Table 1)"),
            Variable::real("I_c", vr::I_C, |m: &mut M| &mut m.params.i_c)
                .parameter(Fixed, Start::Real(0.0005))
                .unit("kg.m2")
                .min(1e-12)
                .describe("Moment of inertia about the centre of gravity (Table 1)"),
            Variable::boolean("rotor_inertia", vr::ROTOR_INERTIA, |m: &mut M| {
                &mut m.params.rotor_inertia
            })
            .parameter(Fixed, Start::Boolean(false))
            .describe("Add the reflected rotor inertia N^2 J_r to each wheel (off in the paper)"),
            Variable::real("x0", vr::X0, |m: &mut M| &mut m.x0)
                .parameter(Fixed, Start::Real(0.0))
                .unit("m")
                .describe("Initial x"),
            Variable::real("y0", vr::Y0, |m: &mut M| &mut m.y0)
                .parameter(Fixed, Start::Real(0.0))
                .unit("m")
                .describe("Initial y"),
            Variable::real("phi0", vr::PHI0, |m: &mut M| &mut m.phi0)
                .parameter(Fixed, Start::Real(0.0))
                .unit("rad")
                .display_unit("deg")
                .describe("Initial heading"),
        ];
        v.extend(super::drive_parameters::<M>(vr::DRIVE));
        v
    }

    fn check_parameters(&self) -> Result<(), String> {
        super::check_drive(&self.params.drive)
    }

    fn exit_initialization(&mut self, _start: f64, log: &mut dyn Log) -> Result<(), String> {
        self.plant.start(self.params, self.initial_state());
        log.event(&format!(
            "robot at x = {}, y = {}, phi = {}, at rest",
            self.x0, self.y0, self.phi0
        ));
        Ok(())
    }

    fn calculate(&mut self) {
        let state = self.plant.state_or(|| self.initial_state());
        let (omega_r, omega_l) = state.wheel_speeds(&self.params);
        let drive = &self.params.drive;
        self.out = RobotOutputs {
            x: state.x,
            y: state.y,
            phi: state.phi,
            v: state.v,
            omega: state.omega,
            omega_r,
            omega_l,
            i_r: state.i_r,
            i_l: state.i_l,
            u_r_applied: drive.applied_voltage(self.inputs.u_r, omega_r),
            u_l_applied: drive.applied_voltage(self.inputs.u_l, omega_l),
        };
        self.der = rate(&self.params, &state, &self.inputs);
    }

    fn do_step(&mut self, _t: f64, h: f64, _log: &mut dyn Log) -> Result<(), StepError> {
        self.plant.step(self.params, &self.inputs, h)
    }

    fn event_indicator_names() -> &'static [&'static str] {
        &robot::SWITCHES
    }

    /// fmi2SetContinuousStates wrote the posture, velocity and current outputs: the plant
    /// takes them.
    fn continuous_states_changed(&mut self) {
        let o = self.out;
        self.plant.set_state(RobotState {
            x: o.x,
            y: o.y,
            phi: o.phi,
            v: o.v,
            omega: o.omega,
            i_r: o.i_r,
            i_l: o.i_l,
        });
    }

    fn event_indicators(&mut self, z: &mut [f64]) {
        let state = self.plant.state_or(|| self.initial_state());
        z.copy_from_slice(&switching_functions(&self.params, &state, &self.inputs));
    }

    fn provides_directional_derivative() -> bool {
        true
    }

    fn partial_derivatives(&mut self, jac: &mut Jacobian) {
        let state = self.plant.state_or(|| self.initial_state());
        let (by_state, by_input) = robot::jacobian(&self.params, &state, &self.inputs);
        for (r, &row) in vr::DERIVATIVES.iter().enumerate() {
            for (c, &known) in vr::STATES.iter().enumerate() {
                jac.set(row, known, by_state[(r, c)]);
            }
            for (c, &known) in vr::INPUTS.iter().enumerate() {
                jac.set(row, known, by_input[(r, c)]);
            }
        }
        // The outputs: the states themselves, the wheel speeds (6) and the voltages the
        // driver applies at them.
        for state in vr::STATES {
            jac.set(state, state, 1.0);
        }
        let (p, drive) = (&self.params, &self.params.drive);
        let (omega_r, omega_l) = state.wheel_speeds(p);
        for (speed, omega_wheel, side, command, u, applied) in [
            (
                vr::OMEGA_R,
                omega_r,
                1.0,
                vr::U_R,
                self.inputs.u_r,
                vr::U_R_APPLIED,
            ),
            (
                vr::OMEGA_L,
                omega_l,
                -1.0,
                vr::U_L,
                self.inputs.u_l,
                vr::U_L_APPLIED,
            ),
        ] {
            let (by_command, by_speed) = drive.applied_voltage_slopes(u, omega_wheel);
            for (known, slope) in [(vr::V, 1.0 / p.r), (vr::OMEGA, side * p.b / p.r)] {
                jac.set(speed, known, slope);
                jac.set(applied, known, by_speed * slope);
            }
            jac.set(applied, command, by_command);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmu_models::testing::InProcess;
    use crate::fmu_models::testing::states_and_derivatives;
    use crate::models::plant::Plant;

    type Fmu = InProcess<DiffDriveRobot>;

    /// The table's start values are the model's defaults, the initial posture shows in
    /// Initialization Mode, and each step is the plant's step, to the bit.
    #[test]
    fn steps_as_the_plant_from_the_initial_posture() {
        let start = [("x0", 0.5), ("y0", 0.0), ("phi0", std::f64::consts::PI)];
        let mut fmu = Fmu::initializing("diffdrive_robot", &start);
        assert_eq!(
            [fmu.get("x"), fmu.get("y"), fmu.get("phi")],
            [0.5, 0.0, std::f64::consts::PI]
        );
        assert_eq!(
            fmu.inst.exit_initialization_mode(),
            crate::fmi2::types::Status::Ok
        );
        let params = RobotParams::default();
        let mut plant = RobotPlant::new(
            params,
            RobotState {
                x: 0.5,
                y: 0.0,
                phi: std::f64::consts::PI,
                ..RobotState::default()
            },
        );
        for k in 0..300 {
            let t = k as f64 * 1e-3;
            let inputs = RobotInputs {
                u_r: 4.0,
                u_l: if t < 0.15 { 4.0 } else { 1.0 },
                tau_zr: 0.0,
                tau_zl: 1e-3,
            };
            fmu.set(&[
                ("u_R", inputs.u_r),
                ("u_L", inputs.u_l),
                ("tau_zR", inputs.tau_zr),
                ("tau_zL", inputs.tau_zl),
            ]);
            let (omega_r, _) = plant.state().wheel_speeds(&params);
            assert_eq!(
                fmu.get("u_R_applied"),
                params.drive.applied_voltage(inputs.u_r, omega_r)
            );
            fmu.step(t, 1e-3);
            plant.step(&inputs, 1e-3).unwrap();
            let s = plant.state();
            let got = ["x", "y", "phi", "v", "omega", "i_R", "i_L"].map(|n| fmu.get(n));
            assert_eq!(
                got,
                [s.x, s.y, s.phi, s.v, s.omega, s.i_r, s.i_l],
                "k = {k}"
            );
        }
        // The driver limited the start to I_max.
        assert!(fmu.get("i_R") <= 1.0 + 1e-9);
    }

    /// The derivatives are the slope of the co-simulation trajectory: a step of 1 ns
    /// moves each of the seven states by its derivative times the step, with either
    /// wheel limited or free.
    #[test]
    fn derivatives_are_the_slope_of_the_co_simulation_step() {
        for (u_r, u_l) in [(4.0, 1.0), (2.5, 3.0), (0.0, 4.0)] {
            let mut fmu = Fmu::initialized("diffdrive_robot", &[("phi0", 0.4)]);
            fmu.set(&[("u_R", 4.0), ("u_L", 3.0)]);
            let mut t = 0.0;
            for _ in 0..100 {
                fmu.step(t, 1e-3);
                t += 1e-3;
            }
            fmu.set(&[("u_R", u_r), ("u_L", u_l), ("tau_zL", 1e-3)]);
            for _ in 0..3 {
                fmu.step(t, 1e-5);
                t += 1e-5;
            }
            let (x0, dx) = states_and_derivatives(&mut fmu.inst.core.model, 7);
            let h = 1e-9;
            fmu.step(t, h);
            let (x1, _) = states_and_derivatives(&mut fmu.inst.core.model, 7);
            for k in 0..7 {
                let slope = (x1[k] - x0[k]) / h;
                assert!(
                    (slope - dx[k]).abs() <= 1e-3 * dx[k].abs() + 1e-3,
                    "u = ({u_r}, {u_l}): state {k}: slope {slope} vs derivative {}",
                    dx[k]
                );
            }
            assert!(dx.iter().any(|d| d.abs() > 10.0), "the state moves: {dx:?}");
        }
    }

    /// Along a run each wheel's event indicators have the sign of their side of the
    /// switch, read off the voltage its driver applies, and both current limits' margins
    /// change sign where the limiters engage and release.
    #[test]
    fn event_indicators_change_sign_where_the_drivers_switch() {
        assert_eq!(DiffDriveRobot::event_indicator_names().len(), 8);
        let mut fmu = Fmu::initialized("diffdrive_robot", &[]);
        let drive = crate::models::drive::DriveParams::default();
        let mut z = [0.0; 8];
        let (mut t, mut signs) = (0.0, Vec::new());
        for k in 0..600 {
            // Limited high from rest, released, limited low when the command drops,
            // released, high again above U_max, then a command below U_min.
            let (u_r, u_l) = match k {
                0..300 => (4.0, 3.0),
                300..450 => (0.0, 0.5),
                450..520 => (7.0, 7.0),
                _ => (-2.0, -2.0),
            };
            fmu.set(&[("u_R", u_r), ("u_L", u_l)]);
            let applied = [fmu.get("u_R_applied"), fmu.get("u_L_applied")];
            fmu.inst.core.model.event_indicators(&mut z);
            for (w, u) in [u_r, u_l].into_iter().enumerate() {
                let (u_c, z) = (drive.clamp_command(u), &z[4 * w..4 * w + 4]);
                assert_eq!(z[0] < 0.0, u < drive.u_min, "k = {k}, wheel {w}");
                assert_eq!(z[1] < 0.0, u > drive.u_max, "k = {k}, wheel {w}");
                assert_eq!(z[2] > 0.0, applied[w] < u_c, "k = {k}, wheel {w}: {z:?}");
                assert_eq!(z[3] < 0.0, applied[w] > u_c, "k = {k}, wheel {w}: {z:?}");
            }
            signs.push([z[2] > 0.0, z[3] < 0.0, z[6] > 0.0, z[7] < 0.0]);
            fmu.step(t, 1e-3);
            t += 1e-3;
        }
        for j in 0..4 {
            let changes = signs.windows(2).filter(|w| w[0][j] != w[1][j]).count();
            assert!(
                changes >= 2,
                "margin {j} engages and releases: {changes} changes"
            );
        }
    }

    /// The model-exchange description the table gives: the derivative rows with their
    /// dependencies, the eight switches, the exact Jacobian declared.
    #[test]
    fn the_table_gives_the_model_exchange_description() {
        use crate::fmi2::description;
        let xml = description::model_description::<DiffDriveRobot>();
        // Indices: u_R 1, u_L 2, tau_zR 3, tau_zL 4, x 5, y 6, phi 7, v 8, omega 9,
        // omega_R 10, omega_L 11, i_R 12, i_L 13, u_R_applied 14, u_L_applied 15,
        // der(x) 16 .. der(i_L) 22.
        for expected in [
            r#"numberOfEventIndicators="8""#,
            r#"providesDirectionalDerivative="true""#,
            r#"<Real unit="m/s" derivative="5"/>"#,
            r#"<Real unit="A/s" derivative="13"/>"#,
            r#"<Unknown index="16" dependencies="7 8 9" "#,
            r#"<Unknown index="18" dependencies="9" "#,
            r#"<Unknown index="19" dependencies="3 4 8 9 12 13" "#,
            r#"<Unknown index="21" dependencies="1 8 9 12" "#,
            r#"<Unknown index="22" dependencies="2 8 9 13" "#,
        ] {
            assert!(xml.contains(expected), "missing {expected}");
        }
        assert!(description::problems::<DiffDriveRobot>().is_empty());
    }

    /// fmi2GetDirectionalDerivative is the Jacobian of the derivatives and outputs:
    /// equal to central differences with each wheel free, limited high or low, and its
    /// command clamped.
    #[test]
    fn the_directional_derivatives_are_the_jacobian_in_every_mode() {
        use crate::models::drive::LimiterMode::{self, *};
        let p = RobotParams::default();
        type Case = ([f64; 7], [f64; 4], [LimiterMode; 2]);
        let cases: [Case; 4] = [
            (
                [0.3, -0.2, 0.7, 0.5, 1.2, 0.3, 0.2],
                [2.0, 1.5, 1e-3, 0.0],
                [Normal; 2],
            ),
            (
                [0.0, 0.1, 2.5, 0.0, 0.0, 0.1, 0.4],
                [3.5, 5.0, 0.0, 2e-3],
                [High; 2],
            ),
            (
                [-1.0, 2.0, -0.4, 1.9, 0.5, -0.3, -0.6],
                [0.5, -1.0, 0.0, 0.0],
                [Low; 2],
            ),
            (
                [0.5, 0.5, 4.0, 1.0, -3.0, 0.6, 0.1],
                [4.5, 1.5, -1e-3, 1e-3],
                [High, Normal],
            ),
        ];
        for (x, [u_r, u_l, tau_zr, tau_zl], modes) in cases {
            let (omega_r, omega_l) = RobotState::from_array(x).wheel_speeds(&p);
            assert_eq!(
                [
                    p.drive.limiter_mode(u_r, omega_r),
                    p.drive.limiter_mode(u_l, omega_l)
                ],
                modes,
                "{x:?}"
            );
            let mut fmu = Fmu::continuous_time("diffdrive_robot", &[]);
            fmu.set(&[
                ("u_R", u_r),
                ("u_L", u_l),
                ("tau_zR", tau_zr),
                ("tau_zL", tau_zl),
            ]);
            assert_eq!(
                fmu.inst.set_continuous_states(&x),
                crate::fmi2::types::Status::Ok
            );
            let worst = fmu.check_jacobian(1e-7, 1e-6);
            assert!(worst < 1e-6, "{worst}");
        }
    }

    /// A state set from outside (model exchange's solver) becomes the plant's, each
    /// variable to its own state: the states read back and the derivatives follow it.
    #[test]
    fn states_set_from_outside_go_to_the_plant() {
        let mut fmu = Fmu::initialized("diffdrive_robot", &[]);
        fmu.set(&[("u_R", 2.0), ("u_L", 1.0)]);
        let model = &mut fmu.inst.core.model;
        let set = RobotState {
            x: 0.1,
            y: 0.2,
            phi: 0.3,
            v: 0.4,
            omega: 0.5,
            i_r: 0.6,
            i_l: 0.7,
        };
        let o = &mut model.out;
        (o.x, o.y, o.phi, o.v, o.omega, o.i_r, o.i_l) =
            (set.x, set.y, set.phi, set.v, set.omega, set.i_r, set.i_l);
        model.continuous_states_changed();
        let (x, dx) = states_and_derivatives(model, 7);
        assert_eq!(x, set.to_array());
        assert_eq!(dx, rate(&model.params, &set, &model.inputs).to_array());
    }
}
