//! `WheelDrive.fmu`: one wheel with its motor and driver, eqs. (14)-(15), the subsystem
//! the PI design and the neural training use.

use serde::{Deserialize, Serialize};

use super::PlantSlot;
use crate::fmi2::model::{
    DefaultExperiment, Log, Model, ModelInfo, Start, StepError, Variability::*, Variable,
};
use crate::models::drive::DriveParams;
use crate::models::wheel::{WheelInputs, WheelParams, WheelPlant, WheelState};

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct WheelOutputs {
    pub omega: f64,
    pub i: f64,
    pub u_applied: f64,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct WheelDrive {
    pub params: WheelParams,
    pub omega0: f64,
    pub inputs: WheelInputs,
    pub out: WheelOutputs,
    pub plant: PlantSlot<WheelPlant>,
}

/// Value references, named: the one place their numbers are written. Inputs 1.., outputs
/// 10.., parameters 100.., the drive's 120...
mod vr {
    use crate::fmu_models::DriveRefs;

    pub const U: u32 = 1;
    pub const TAU_Z: u32 = 2;
    pub const OMEGA: u32 = 10;
    pub const I: u32 = 11;
    pub const U_APPLIED: u32 = 12;
    pub const J_E: u32 = 100;
    pub const ROTOR_INERTIA: u32 = 101;
    pub const OMEGA0: u32 = 110;
    pub const DRIVE: DriveRefs = DriveRefs::from(120);
}

const DOCUMENTATION: &str = r#"
<h2>Model</h2>
<p>J_e domega/dt + B_e omega = N K_tau i - tau_z (14) and
L_a di/dt + R_a i + N K_tau omega = u (15), with the driver's voltage clamp [U_min, U_max]
and current limit I_max (the applied voltage is clamped to e_b +- R_a I_max,
e_b = N K_tau omega). Without the limits its response is the transfer function (19); at the
default parameters Z = 21.23 (rad/s)/V, T1 = 2.32e-5 s, T2 = 0.1394 s, eq. (36).</p>
<p>J_e defaults to (M/2) r<sup>2</sup> = 1.5625e-4 kg.m2: half the robot's mass at the
wheel radius, the value that reproduces (36). A positive tau_z brakes the wheel.</p>
"#;

impl super::HasDrive for WheelDrive {
    fn drive(&mut self) -> &mut DriveParams {
        &mut self.params.drive
    }
}

impl WheelDrive {
    /// At rest current, at the initial speed.
    fn initial_state(&self) -> WheelState {
        WheelState {
            omega: self.omega0,
            i: 0.0,
        }
    }
}

impl Model for WheelDrive {
    fn info() -> ModelInfo {
        ModelInfo::of_project(
            "WheelDrive",
            "One wheel of the robot: DC motor, gearbox, equivalent load and \
                          current-limiting driver",
            DefaultExperiment::from_zero(1.0, 1e-3),
            DOCUMENTATION,
        )
    }

    fn variables() -> Vec<Variable<Self>> {
        type M = WheelDrive;
        let mut v = vec![
            Variable::real("u", vr::U, |m: &mut M| &mut m.inputs.u)
                .input(Start::Real(0.0))
                .unit("V")
                .describe("Commanded motor voltage"),
            Variable::real("tau_z", vr::TAU_Z, |m: &mut M| &mut m.inputs.tau_z)
                .input(Start::Real(0.0))
                .unit("N.m")
                .describe("Disturbance torque on the wheel (positive brakes)"),
            Variable::real("omega", vr::OMEGA, |m: &mut M| &mut m.out.omega)
                .output()
                .unit("rad/s")
                .initial_deps(&[vr::OMEGA0])
                .describe("Wheel angular velocity"),
            Variable::real("i", vr::I, |m: &mut M| &mut m.out.i)
                .output()
                .unit("A")
                .describe("Armature current"),
            Variable::real("u_applied", vr::U_APPLIED, |m: &mut M| &mut m.out.u_applied)
                .output()
                .unit("V")
                .feedthrough(&[vr::U])
                .describe("Voltage the driver applies after its voltage and current limits"),
            Variable::real("J_e", vr::J_E, |m: &mut M| &mut m.params.j_e)
                .parameter(Fixed, Start::Real(1.5625e-4))
                .unit("kg.m2")
                .min(1e-12)
                .describe("Equivalent load inertia at the wheel axle, (M/2) r^2"),
            Variable::boolean("rotor_inertia", vr::ROTOR_INERTIA, |m: &mut M| {
                &mut m.params.rotor_inertia
            })
            .parameter(Fixed, Start::Boolean(false))
            .describe("Add the reflected rotor inertia N^2 J_r to J_e, eq. (13)"),
            Variable::real("omega0", vr::OMEGA0, |m: &mut M| &mut m.omega0)
                .parameter(Fixed, Start::Real(0.0))
                .unit("rad/s")
                .describe("Initial wheel angular velocity (the current starts at 0)"),
        ];
        v.extend(super::drive_parameters::<M>(vr::DRIVE));
        v
    }

    fn check_parameters(&self) -> Result<(), String> {
        super::check_drive(&self.params.drive)
    }

    fn exit_initialization(&mut self, _start: f64, _log: &mut dyn Log) -> Result<(), String> {
        self.plant.start(self.params, self.initial_state());
        Ok(())
    }

    fn calculate(&mut self) {
        let state = self.plant.state_or(|| self.initial_state());
        self.out = WheelOutputs {
            omega: state.omega,
            i: state.i,
            u_applied: self
                .params
                .drive
                .applied_voltage(self.inputs.u, state.omega),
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

    /// Each step is the plant's step, to the bit, from the table's defaults.
    #[test]
    fn steps_as_the_plant() {
        let mut fmu = InProcess::<WheelDrive>::initialized("wheel_drive", &[("omega0", 5.0)]);
        let mut plant = WheelPlant::new(WheelParams::default(), WheelState { omega: 5.0, i: 0.0 });
        for k in 0..200 {
            let t = k as f64 * 2e-3;
            let inputs = WheelInputs {
                u: if k < 100 { 2.0 } else { 0.5 },
                tau_z: 2e-3,
            };
            fmu.set(&[("u", inputs.u), ("tau_z", inputs.tau_z)]);
            assert_eq!(fmu.get("u_applied"), plant.applied_voltage(&inputs));
            fmu.step(t, 2e-3);
            plant.step(&inputs, 2e-3).unwrap();
            let s = plant.state();
            assert_eq!([fmu.get("omega"), fmu.get("i")], [s.omega, s.i], "k = {k}");
        }
    }
}
