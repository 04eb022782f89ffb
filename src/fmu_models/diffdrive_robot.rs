//! `DiffDriveRobot.fmu`: the robot plant of eqs. (2), (6), (10)-(12), (15)-(16).

use serde::{Deserialize, Serialize};

use super::PlantSlot;
use crate::fmi2::model::{
    DefaultExperiment, Log, Model, ModelInfo, Start, StepError, Variability::*, Variable,
};
use crate::models::robot::{RobotInputs, RobotParams, RobotPlant, RobotState};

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
}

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
                .initial_deps(&[vr::PHI0])
                .describe("Heading (not wrapped)"),
            Variable::real("v", vr::V, |m: &mut M| &mut m.out.v)
                .output()
                .unit("m/s")
                .describe("Linear velocity"),
            Variable::real("omega", vr::OMEGA, |m: &mut M| &mut m.out.omega)
                .output()
                .unit("rad/s")
                .describe("Angular velocity"),
            Variable::real("omega_R", vr::OMEGA_R, |m: &mut M| &mut m.out.omega_r)
                .output()
                .unit("rad/s")
                .describe("Right wheel angular velocity, eq. (6)"),
            Variable::real("omega_L", vr::OMEGA_L, |m: &mut M| &mut m.out.omega_l)
                .output()
                .unit("rad/s")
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
            Variable::real("r", vr::R, |m: &mut M| &mut m.params.r)
                .parameter(Fixed, Start::Real(0.025))
                .unit("m")
                .min(1e-6)
                .describe("Wheel radius (Table 1)"),
            Variable::real("b", vr::B, |m: &mut M| &mut m.params.b)
                .parameter(Fixed, Start::Real(0.035))
                .unit("m")
                .min(1e-6)
                .describe("Half the distance between the wheels (Table 1)"),
            Variable::real("d", vr::D, |m: &mut M| &mut m.params.d)
                .parameter(Fixed, Start::Real(0.005))
                .unit("m")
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
    }

    fn do_step(&mut self, _t: f64, h: f64, _log: &mut dyn Log) -> Result<(), StepError> {
        self.plant.step(self.params, &self.inputs, h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmu_models::testing::InProcess;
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
}
