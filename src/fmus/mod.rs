//! The FMUs of this project: each a `Model` (its variable table and its step) wrapping a
//! plain model from `crate::models`. `ALL` lists them for the packager and the tests.

pub mod diffdrive_robot;
pub mod inverse_neural_controller;
pub mod line_reference;
pub mod pi_wheel_controller;
pub mod posture_navigator;
pub mod wheel_drive;

use crate::fmi2::description;
use crate::fmi2::model::{Model, ModelInfo, Start, Variability::*, Variable};
use crate::models::drive::DriveParams;

/// What the packager and the tests need to know of an FMU without its type.
pub struct FmuEntry {
    /// The cdylib crate under `fmu/` that exports it.
    pub crate_name: &'static str,
    pub info: fn() -> ModelInfo,
    pub model_description: fn() -> String,
    pub documentation: fn() -> String,
    pub problems: fn() -> Vec<String>,
    pub guid: fn() -> String,
}

const fn entry<M: Model>(crate_name: &'static str) -> FmuEntry {
    FmuEntry {
        crate_name,
        info: M::info,
        model_description: description::model_description::<M>,
        documentation: description::documentation_html::<M>,
        problems: description::problems::<M>,
        guid: description::guid::<M>,
    }
}

pub const ALL: &[FmuEntry] = &[
    entry::<diffdrive_robot::DiffDriveRobot>("diffdrive_robot"),
    entry::<wheel_drive::WheelDrive>("wheel_drive"),
    entry::<pi_wheel_controller::PiWheelController>("pi_wheel_controller"),
    entry::<posture_navigator::PostureNavigator>("posture_navigator"),
    entry::<line_reference::LineReference>("line_reference"),
    entry::<inverse_neural_controller::InverseNeuralController>("inverse_neural_controller"),
];

/// A model with a drive, so that the drive's rows of the variable table are written once.
pub trait HasDrive {
    fn drive(&mut self) -> &mut DriveParams;
}

/// The drive-parameter rows shared by the robot's, the wheel's and the PI's tables, with
/// value references from `base` on.
pub fn drive_parameters<M: HasDrive>(base: u32) -> Vec<Variable<M>> {
    vec![
        Variable::real("N", base, |m: &mut M| &mut m.drive().n)
            .parameter(Fixed, Start::Real(80.0 / 12.0))
            .min(1e-9)
            .describe("Gearbox ratio 1:N (80/12)"),
        Variable::real("K_tau", base + 1, |m: &mut M| &mut m.drive().k_tau)
            .parameter(Fixed, Start::Real(6.8105e-3))
            .unit("N.m/A")
            .min(1e-12)
            .describe("Motor torque constant; also the back-EMF constant in V.s/rad"),
        Variable::real("R_a", base + 2, |m: &mut M| &mut m.drive().r_a)
            .parameter(Fixed, Start::Real(1.9083))
            .unit("Ohm")
            .min(1e-9)
            .describe("Armature (terminal) resistance"),
        Variable::real("L_a", base + 3, |m: &mut M| &mut m.drive().l_a)
            .parameter(Fixed, Start::Real(44.17e-6))
            .unit("H")
            .min(1e-12)
            .describe("Armature inductance"),
        Variable::real("B_e", base + 4, |m: &mut M| &mut m.drive().b_e)
            .parameter(Fixed, Start::Real(4.0447e-5))
            .unit("N.m.s/rad")
            .min(0.0)
            .describe("Equivalent viscous friction at the wheel axle"),
        Variable::real("J_r", base + 5, |m: &mut M| &mut m.drive().j_r)
            .parameter(Fixed, Start::Real(2.7e-7))
            .unit("kg.m2")
            .min(0.0)
            .describe(
                "Rotor inertia; N^2 J_r is added at the wheel only when rotor_inertia is true",
            ),
        Variable::real("U_min", base + 6, |m: &mut M| &mut m.drive().u_min)
            .parameter(Tunable, Start::Real(0.0))
            .unit("V")
            .describe("Lower bound of the driver's output voltage (Table 3)"),
        Variable::real("U_max", base + 7, |m: &mut M| &mut m.drive().u_max)
            .parameter(Tunable, Start::Real(4.0))
            .unit("V")
            .describe("Upper bound of the driver's output voltage (Table 3)"),
        Variable::real("I_max", base + 8, |m: &mut M| &mut m.drive().i_max)
            .parameter(Tunable, Start::Real(1.0))
            .unit("A")
            .min(1e-9)
            .describe("Current limit: the driver clamps the voltage to e_b +- R_a I_max"),
    ]
}

/// Relations between the drive parameters that min/max cannot state.
pub fn check_drive(d: &DriveParams) -> Result<(), String> {
    if d.u_min >= d.u_max {
        return Err(format!(
            "U_min = {} V must be below U_max = {} V",
            d.u_min, d.u_max
        ));
    }
    Ok(())
}
