//! `WheelDrive.fmu`: one wheel with its motor and driver, eqs. (14)-(15), the subsystem
//! the PI design and the neural training use.

use serde::{Deserialize, Serialize};

use super::PlantSlot;
use crate::fmi2::model::{
    DefaultExperiment, Jacobian, Log, Model, ModelInfo, Start, StepError, Variability::*, Variable,
};
use crate::models::drive::DriveParams;
use crate::models::wheel::{
    self, WheelInputs, WheelParams, WheelPlant, WheelState, rate, switching_functions,
};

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
    /// The state derivatives of model exchange, computed with the outputs; not saved in
    /// an FMU state, as `calculate` gives them again.
    #[serde(skip)]
    pub der: WheelState,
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
    /// The state derivatives (model exchange), locals.
    pub const DER_OMEGA: u32 = 30;
    pub const DER_I: u32 = 31;
    pub const J_E: u32 = 100;
    pub const ROTOR_INERTIA: u32 = 101;
    pub const OMEGA0: u32 = 110;
    pub const DRIVE: DriveRefs = DriveRefs::from(120);
    const D: DriveRefs = DRIVE;
    /// Every exact parameter a derivative's initial value is computed from.
    pub const PARAMETERS: [u32; 12] = crate::fmu_models::join(&[
        &[OMEGA0, J_E, ROTOR_INERTIA],
        &[
            D.n, D.k_tau, D.r_a, D.l_a, D.b_e, D.j_r, D.u_min, D.u_max, D.i_max,
        ],
    ]);
}

/// The reference result's experiment: the voltage ramps from 0.5 V to 3 V in 0.2 s and
/// holds (from 0.5 V: FMPy's CVode, at its default 500 steps per output interval, stops
/// in the first millisecond of a ramp from 0 V); from
/// 0.5 s a braking torque ramps to 0.01 N.m at 0.8 s and holds.
pub const EXPERIMENT: super::Experiment = super::Experiment {
    stop_time: 0.9,
    times: &[0.0, 0.2, 0.5, 0.8, 0.9],
    inputs: &[
        ("u", &[0.5, 3.0, 3.0, 3.0, 3.0]),
        ("tau_z", &[0.0, 0.0, 0.0, 0.01, 0.01]),
    ],
    about: "<p>Inputs: the commanded voltage <code>u</code> ramps from 0.5 V to 3 V in the \
        first 0.2 s and holds; the disturbance torque <code>tau_z</code> is 0 until 0.5 s \
        and ramps to 0.01 N.m (braking) at 0.8 s, then holds.</p>\
        <p>What to expect: the current <code>i</code> peaks near 0.86 A at the end of \
        the ramp (below the driver's 1 A limit, so <code>u_applied</code> equals \
        <code>u</code>) and falls as the back EMF catches up; the speed \
        <code>omega</code> rises with the time constant T2 = 0.14 s to about 61 rad/s \
        and, once braked, settles lower, near 56 rad/s, the current higher.</p>",
};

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
                .display_unit("rpm")
                .initial_deps(&[vr::OMEGA0])
                .nominal(50.0)
                .describe("Wheel angular velocity"),
            Variable::real("i", vr::I, |m: &mut M| &mut m.out.i)
                .output()
                .unit("A")
                .nominal(1.0)
                .describe("Armature current"),
            Variable::real("u_applied", vr::U_APPLIED, |m: &mut M| &mut m.out.u_applied)
                .output()
                .unit("V")
                .feedthrough(&[vr::U])
                .describe("Voltage the driver applies after its voltage and current limits"),
            Variable::real("der(omega)", vr::DER_OMEGA, |m: &mut M| &mut m.der.omega)
                .derivative_of(vr::OMEGA, &[vr::OMEGA, vr::I, vr::TAU_Z])
                .initial_deps(&vr::PARAMETERS)
                .unit("rad/s2")
                .describe("Wheel angular acceleration, eq. (14)"),
            Variable::real("der(i)", vr::DER_I, |m: &mut M| &mut m.der.i)
                .derivative_of(vr::I, &[vr::OMEGA, vr::I, vr::U])
                .initial_deps(&vr::PARAMETERS)
                .unit("A/s")
                .describe("Rate of the armature current, eq. (15) with the driver's limits"),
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
                .display_unit("rpm")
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
        self.der = rate(&self.params, &state, &self.inputs);
    }

    fn do_step(&mut self, _t: f64, h: f64, _log: &mut dyn Log) -> Result<(), StepError> {
        self.plant.step(self.params, &self.inputs, h)
    }

    fn event_indicator_names() -> &'static [&'static str] {
        &wheel::SWITCHES
    }

    /// fmi2SetContinuousStates wrote the outputs `omega` and `i`: the plant takes them.
    fn continuous_states_changed(&mut self) {
        self.plant.set_state(WheelState {
            omega: self.out.omega,
            i: self.out.i,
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
        let (by_state, by_input) = wheel::jacobian(&self.params, &state, &self.inputs);
        let (rows, states, inputs) = (
            [vr::DER_OMEGA, vr::DER_I],
            [vr::OMEGA, vr::I],
            [vr::U, vr::TAU_Z],
        );
        for (r, &row) in rows.iter().enumerate() {
            for c in 0..2 {
                jac.set(row, states[c], by_state[(r, c)]);
                jac.set(row, inputs[c], by_input[(r, c)]);
            }
        }
        // The outputs: the states themselves, and the driver's applied voltage.
        jac.set(vr::OMEGA, vr::OMEGA, 1.0);
        jac.set(vr::I, vr::I, 1.0);
        let (by_command, by_speed) = self
            .params
            .drive
            .applied_voltage_slopes(self.inputs.u, state.omega);
        jac.set(vr::U_APPLIED, vr::U, by_command);
        jac.set(vr::U_APPLIED, vr::OMEGA, by_speed);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmu_models::testing::InProcess;
    use crate::fmu_models::testing::states_and_derivatives;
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

    /// The derivatives are the slope of the co-simulation trajectory: a step of 1 ns from
    /// the same state moves each state by its derivative times the step (to the curvature
    /// of the 23 us electrical mode), in every mode of the limiter and the clamp.
    #[test]
    fn derivatives_are_the_slope_of_the_co_simulation_step() {
        for (omega0, u, tau_z) in [
            (0.0, 4.0, 0.0),    // current limit high
            (30.0, 3.0, 2e-3),  // free
            (80.0, 0.0, 0.0),   // current limit low
            (84.0, 6.0, -1e-3), // command clamped to U_max
        ] {
            let mut fmu =
                InProcess::<WheelDrive>::initialized("wheel_drive", &[("omega0", omega0)]);
            fmu.set(&[("u", u), ("tau_z", tau_z)]);
            let mut t = 0.0;
            // About one electrical time constant in: the current still moving.
            for _ in 0..3 {
                fmu.step(t, 1e-5);
                t += 1e-5;
            }
            let (x0, dx) = states_and_derivatives(&mut fmu.inst.core.model, 2);
            let h = 1e-9;
            fmu.step(t, h);
            let (x1, _) = states_and_derivatives(&mut fmu.inst.core.model, 2);
            for k in 0..2 {
                let slope = (x1[k] - x0[k]) / h;
                assert!(
                    (slope - dx[k]).abs() <= 1e-3 * dx[k].abs() + 1e-3,
                    "omega0 = {omega0}, u = {u}: state {k}: slope {slope} vs derivative {}",
                    dx[k]
                );
            }
            assert!(dx.iter().any(|d| d.abs() > 10.0), "the state moves: {dx:?}");
        }
    }

    /// Along a co-simulation run each event indicator has the sign of its side of the
    /// switch, read off the voltage the driver applies, and the current limit's margins
    /// change sign where the limiter engages or releases.
    #[test]
    fn event_indicators_change_sign_where_the_driver_switches() {
        assert_eq!(WheelDrive::event_indicator_names().len(), 4);
        let mut fmu = InProcess::<WheelDrive>::initialized("wheel_drive", &[]);
        let drive = DriveParams::default();
        let mut z = [0.0; 4];
        let (mut t, mut signs) = (0.0, Vec::new());
        for k in 0..600 {
            // Full voltage from rest (limited high, then released), then none (limited
            // low, then released), then a command above U_max and one below U_min.
            let u = match k {
                0..300 => 4.0,
                300..500 => 0.0,
                500..550 => 7.0,
                _ => -3.0,
            };
            fmu.set(&[("u", u)]);
            let applied = fmu.get("u_applied");
            fmu.inst.core.model.event_indicators(&mut z);
            let u_c = drive.clamp_command(u);
            assert_eq!(z[0] < 0.0, u < drive.u_min, "k = {k}");
            assert_eq!(z[1] < 0.0, u > drive.u_max, "k = {k}");
            assert_eq!(
                z[2] > 0.0,
                applied < u_c,
                "k = {k}: z = {z:?}, applied {applied}"
            );
            assert_eq!(
                z[3] < 0.0,
                applied > u_c,
                "k = {k}: z = {z:?}, applied {applied}"
            );
            signs.push((z[2] > 0.0, z[3] < 0.0));
            fmu.step(t, 1e-3);
            t += 1e-3;
        }
        let changes = |pick: fn(&(bool, bool)) -> bool| {
            signs
                .windows(2)
                .filter(|w| pick(&w[0]) != pick(&w[1]))
                .count()
        };
        assert!(changes(|s| s.0) >= 2, "the high limit engages and releases");
        assert!(changes(|s| s.1) >= 2, "the low limit engages and releases");
    }

    /// A state set from outside (model exchange's solver) becomes the plant's: the
    /// outputs and the derivatives follow it.
    #[test]
    fn states_set_from_outside_go_to_the_plant() {
        let mut fmu = InProcess::<WheelDrive>::initialized("wheel_drive", &[]);
        fmu.set(&[("u", 2.0)]);
        let model = &mut fmu.inst.core.model;
        (model.out.omega, model.out.i) = (10.0, 0.5);
        model.continuous_states_changed();
        let (x, dx) = states_and_derivatives(model, 2);
        assert_eq!(x, [10.0, 0.5]);
        let expected = rate(
            &model.params,
            &WheelState {
                omega: 10.0,
                i: 0.5,
            },
            &model.inputs,
        );
        assert_eq!(dx, [expected.omega, expected.i]);
        fmu.inst.core.outputs_stale = true;
        assert_eq!(fmu.get("omega"), 10.0);
    }

    /// fmi2GetDirectionalDerivative is the Jacobian of the derivatives and outputs: equal
    /// to central differences in each limiter mode and on both sides of the clamp.
    #[test]
    fn the_directional_derivatives_are_the_jacobian_in_every_mode() {
        use crate::models::drive::LimiterMode::*;
        let drive = DriveParams::default();
        for (omega, i, u, tau_z, mode, clamped) in [
            (30.0, 0.2, 2.0, 2e-3, Normal, false),
            (0.0, 0.5, 3.0, 0.0, High, false),
            (80.0, -0.5, 0.5, 0.0, Low, false),
            (84.0, 0.3, 6.0, -1e-3, Normal, true),
            (10.0, 0.0, -2.0, 0.0, Normal, true),
        ] {
            assert_eq!(drive.limiter_mode(u, omega), mode, "omega {omega}, u {u}");
            assert_eq!(drive.clamp_slope(u) == 0.0, clamped);
            let mut fmu = InProcess::<WheelDrive>::continuous_time("wheel_drive", &[]);
            fmu.set(&[("u", u), ("tau_z", tau_z)]);
            assert_eq!(
                fmu.inst.set_continuous_states(&[omega, i]),
                crate::fmi2::types::Status::Ok
            );
            let worst = fmu.check_jacobian(1e-7, 1e-6);
            assert!(worst < 1e-6, "{worst}");
        }
    }

    /// The model-exchange description the table gives: the two derivative rows of omega
    /// and i with the dependencies of eqs. (14)-(15), the nominal of omega, the four
    /// switches as event indicators, the exact Jacobian declared.
    #[test]
    fn the_table_gives_the_model_exchange_description() {
        use crate::fmi2::description;
        let xml = description::model_description::<WheelDrive>();
        // Indices: u 1, tau_z 2, omega 3, i 4, u_applied 5, der(omega) 6, der(i) 7.
        for expected in [
            r#"numberOfEventIndicators="4""#,
            r#"<ModelExchange modelIdentifier="WheelDrive""#,
            r#"providesDirectionalDerivative="true""#,
            r#"<Real unit="rad/s" displayUnit="rpm" nominal="50"/>"#,
            r#"<Real unit="rad/s2" derivative="3"/>"#,
            r#"<Real unit="A/s" derivative="4"/>"#,
            r#"<Unknown index="6" dependencies="2 3 4" "#,
            r#"<Unknown index="7" dependencies="1 3 4" "#,
            r#"<Unknown index="5" dependencies="1 3 4" "#,
        ] {
            assert!(xml.contains(expected), "missing {expected}");
        }
        assert!(description::problems::<WheelDrive>().is_empty());
    }
}
