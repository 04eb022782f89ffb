//! The FMUs of this project: each a `Model` (its variable table and its step) wrapping a
//! plain model from `crate::models`. `ALL` lists them for the packager and the tests.

/// The time of a sampled FMU in either interface, inside its `impl Model`: a CS step, an
/// ME time, the end of an event iteration (which commits the sample of a time event) all
/// go through the model's own `advance(Advance, log)`, and the next time event is its
/// `hold`'s next sample instant.
macro_rules! sampled_time {
    () => {
        fn do_step(
            &mut self,
            t: f64,
            h: f64,
            log: &mut dyn crate::fmi2::model::Log,
        ) -> Result<(), crate::fmi2::model::StepError> {
            self.advance(crate::models::sampling::Advance::Step { t, h }, log)
                .map_err(crate::fmi2::model::StepError::Error)
        }

        fn set_time(
            &mut self,
            t: f64,
            log: &mut dyn crate::fmi2::model::Log,
        ) -> Result<(), String> {
            self.advance(crate::models::sampling::Advance::To(t), log)
        }

        /// At a sample instant the output shows the sample from the event's start on.
        fn enter_event_mode(
            &mut self,
            _t: f64,
            log: &mut dyn crate::fmi2::model::Log,
        ) -> Result<(), String> {
            self.advance(crate::models::sampling::Advance::EventBegins, log)
        }

        /// The sample of a time event is taken when its event iteration ends.
        fn enter_continuous_time_mode(
            &mut self,
            _t: f64,
            log: &mut dyn crate::fmi2::model::Log,
        ) -> Result<(), String> {
            self.advance(crate::models::sampling::Advance::EndOfEvent, log)
        }

        /// The time event of the next sample instant.
        fn update_discrete_states(
            &mut self,
            _t: f64,
            _log: &mut dyn crate::fmi2::model::Log,
        ) -> Result<crate::fmi2::model::EventUpdate, String> {
            Ok(crate::fmi2::model::EventUpdate {
                next_event_time: self.hold.next_instant(),
                ..Default::default()
            })
        }
    };
}
use sampled_time;

/// The inputs of the reference experiment both wheel controllers (the PI and the inverse
/// neural controller) take, described for their documentation/fmi-ls-ref.html (defined
/// before the modules that use it: a macro is in scope after its definition).
macro_rules! wheel_controller_inputs_about {
    () => {
        "<p>Inputs: the reference <code>omega_ref</code> ramps from 0 to 15 rad/s in 0.1 s \
         and on to 40 rad/s at 0.3 s, then holds; the measured speed <code>omega</code> \
         (not a plant's: a given signal, so the controller is tested alone) stays 0 for \
         0.1 s, reaches 20 rad/s at 0.3 s, 38 rad/s at 0.6 s and the reference at 1 s.</p>"
    };
}

/// The wheel controllers' reference experiment: the reference ramps to 40 rad/s in 0.3 s;
/// the measured speed follows it late and settles on it. `about` is the controller's page
/// (`wheel_controller_inputs_about!()` and what to expect of it).
const fn wheel_controller_experiment(about: &'static str) -> Experiment {
    Experiment {
        stop_time: 1.0,
        times: &[0.0, 0.1, 0.3, 0.6, 1.0],
        inputs: &[
            ("omega_ref", &[0.0, 15.0, 40.0, 40.0, 40.0]),
            ("omega", &[0.0, 0.0, 20.0, 38.0, 40.0]),
        ],
        about,
    }
}

pub mod diffdrive_robot;
pub mod inverse_neural_controller;
pub mod line_reference;
pub mod pi_wheel_controller;
pub mod posture_navigator;
pub mod wheel_drive;

#[cfg(test)]
mod testing;

use crate::fmi2::description;
use crate::fmi2::model::{Model, ModelInfo, Start, Variability::*, Variable};
use serde::{Deserialize, Serialize};

use crate::fmi2::model::StepError;
use crate::models::drive::DriveParams;
use crate::models::plant::Plant;

/// What the packager and the tests need to know of an FMU without its type.
pub struct FmuEntry {
    /// The cdylib crate under `fmu/` that exports it (and this module's file name).
    pub crate_name: &'static str,
    /// The model type's path, as `fmu/<crate_name>/src/lib.rs` hands it to `export_fmu!`.
    pub type_name: fn() -> &'static str,
    pub info: fn() -> ModelInfo,
    pub model_description: fn() -> String,
    pub documentation: fn() -> String,
    pub problems: fn() -> Vec<String>,
    pub guid: fn() -> String,
    /// The experiment of the reference result the packager records and ships in the FMU.
    pub experiment: &'static Experiment,
}

/// The experiment of an FMU's reference result (FMI-LS-REF, the FMI cross-check's
/// `_in.csv`, `_ref.csv`, `_ref.opt`): from the DefaultExperiment's start at its step to
/// `stop_time`, the inputs continuous and piecewise linear between `times`. Linear
/// between distinct breakpoints, an input is the same function to an importer that
/// interpolates its `_in.csv` linearly, sets it at communication points (co-simulation)
/// or at any time (model exchange).
#[derive(Debug)]
pub struct Experiment {
    /// At most 999 steps of the DefaultExperiment's step: at most 1000 rows (the FMI
    /// cross-check warns of larger result files).
    pub stop_time: f64,
    /// The breakpoints, increasing, from the start time to `stop_time`; empty for an FMU
    /// without inputs.
    pub times: &'static [f64],
    /// Each input by name with its value at every breakpoint.
    pub inputs: &'static [(&'static str, &'static [f64])],
    /// What the inputs are and what the outputs should show (an HTML fragment for the
    /// FMU's documentation/fmi-ls-ref.html).
    pub about: &'static str,
}

impl Experiment {
    /// Input `i` at time `t`: linear between the breakpoints, the end values held
    /// outside them.
    pub fn input_at(&self, i: usize, t: f64) -> f64 {
        interpolate(self.times, self.inputs[i].1, t)
    }
}

/// The piecewise-linear function through (`times`, `values`) at `t`, the end values held
/// outside; at a breakpoint exactly its value. The one formula of the packager's run and
/// of the tests that run the `_in.csv` again.
pub fn interpolate(times: &[f64], values: &[f64], t: f64) -> f64 {
    let n = times.len().min(values.len());
    if n == 0 {
        return 0.0;
    }
    if t <= times[0] {
        return values[0];
    }
    if t >= times[n - 1] {
        return values[n - 1];
    }
    // The segment [times[k], times[k + 1]) holding t.
    let k = times[..n].partition_point(|&x| x <= t) - 1;
    if t == times[k] {
        return values[k];
    }
    let s = (t - times[k]) / (times[k + 1] - times[k]);
    values[k] + (values[k + 1] - values[k]) * s
}

const fn entry<M: Model>(crate_name: &'static str, experiment: &'static Experiment) -> FmuEntry {
    FmuEntry {
        experiment,
        crate_name,
        type_name: std::any::type_name::<M>,
        info: M::info,
        model_description: description::model_description::<M>,
        documentation: description::documentation_html::<M>,
        problems: description::problems::<M>,
        guid: description::guid::<M>,
    }
}

pub const ALL: &[FmuEntry] = &[
    entry::<diffdrive_robot::DiffDriveRobot>("diffdrive_robot", &diffdrive_robot::EXPERIMENT),
    entry::<wheel_drive::WheelDrive>("wheel_drive", &wheel_drive::EXPERIMENT),
    entry::<pi_wheel_controller::PiWheelController>(
        "pi_wheel_controller",
        &pi_wheel_controller::EXPERIMENT,
    ),
    entry::<posture_navigator::PostureNavigator>(
        "posture_navigator",
        &posture_navigator::EXPERIMENT,
    ),
    entry::<line_reference::LineReference>("line_reference", &line_reference::EXPERIMENT),
    entry::<inverse_neural_controller::InverseNeuralController>(
        "inverse_neural_controller",
        &inverse_neural_controller::EXPERIMENT,
    ),
];

/// A model with a drive, so that the drive's rows of the variable table are written once.
pub trait HasDrive {
    fn drive(&mut self) -> &mut DriveParams;
}

/// The value references of the drive-parameter rows, named.
#[derive(Clone, Copy, Debug)]
pub struct DriveRefs {
    pub n: u32,
    pub k_tau: u32,
    pub r_a: u32,
    pub l_a: u32,
    pub b_e: u32,
    pub j_r: u32,
    pub u_min: u32,
    pub u_max: u32,
    pub i_max: u32,
}

impl DriveRefs {
    /// Nine consecutive references from `base` on.
    pub const fn from(base: u32) -> Self {
        DriveRefs {
            n: base,
            k_tau: base + 1,
            r_a: base + 2,
            l_a: base + 3,
            b_e: base + 4,
            j_r: base + 5,
            u_min: base + 6,
            u_max: base + 7,
            i_max: base + 8,
        }
    }
}

/// A dependency list joined from named parts at compile time (`N` is the total length).
pub const fn join<const N: usize>(parts: &[&[u32]]) -> [u32; N] {
    let mut out = [0; N];
    let (mut at, mut p) = (0, 0);
    while p < parts.len() {
        let mut i = 0;
        while i < parts[p].len() {
            out[at] = parts[p][i];
            at += 1;
            i += 1;
        }
        p += 1;
    }
    assert!(at == N, "join: N is not the total length of the parts");
    out
}

/// The drive-parameter rows shared by the robot's, the wheel's and the PI's tables.
pub fn drive_parameters<M: HasDrive>(r: DriveRefs) -> Vec<Variable<M>> {
    vec![
        Variable::real("N", r.n, |m: &mut M| &mut m.drive().n)
            .parameter(Fixed, Start::Real(80.0 / 12.0))
            .min(1e-9)
            .describe("Gearbox ratio 1:N (80/12)"),
        Variable::real("K_tau", r.k_tau, |m: &mut M| &mut m.drive().k_tau)
            .parameter(Fixed, Start::Real(6.8105e-3))
            .unit("N.m/A")
            .min(1e-12)
            .describe("Motor torque constant; also the back-EMF constant in V.s/rad"),
        Variable::real("R_a", r.r_a, |m: &mut M| &mut m.drive().r_a)
            .parameter(Fixed, Start::Real(1.9083))
            .unit("Ohm")
            .min(1e-9)
            .describe("Armature (terminal) resistance"),
        Variable::real("L_a", r.l_a, |m: &mut M| &mut m.drive().l_a)
            .parameter(Fixed, Start::Real(44.17e-6))
            .unit("H")
            .min(1e-12)
            .describe("Armature inductance"),
        Variable::real("B_e", r.b_e, |m: &mut M| &mut m.drive().b_e)
            .parameter(Fixed, Start::Real(4.0447e-5))
            .unit("N.m.s/rad")
            .min(0.0)
            .describe("Equivalent viscous friction at the wheel axle"),
        Variable::real("J_r", r.j_r, |m: &mut M| &mut m.drive().j_r)
            .parameter(Fixed, Start::Real(2.7e-7))
            .unit("kg.m2")
            .min(0.0)
            .describe(
                "Rotor inertia; N^2 J_r is added at the wheel only when rotor_inertia is true",
            ),
        Variable::real("U_min", r.u_min, |m: &mut M| &mut m.drive().u_min)
            .parameter(Tunable, Start::Real(0.0))
            .unit("V")
            .describe("Lower bound of the driver's output voltage (Table 3)"),
        Variable::real("U_max", r.u_max, |m: &mut M| &mut m.drive().u_max)
            .parameter(Tunable, Start::Real(4.0))
            .unit("V")
            .describe("Upper bound of the driver's output voltage (Table 3)"),
        Variable::real("I_max", r.i_max, |m: &mut M| &mut m.drive().i_max)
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

/// The plant inside a plant FMU: absent until Initialization Mode is left, when it starts at
/// the initial state the parameters give; until then the outputs show that initial state.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct PlantSlot<P>(Option<P>);

impl<P> Default for PlantSlot<P> {
    fn default() -> Self {
        PlantSlot(None)
    }
}

impl<P: Plant> PlantSlot<P> {
    pub fn start(&mut self, params: P::Params, initial: P::State) {
        self.0 = Some(P::new(params, initial));
    }

    /// The plant's state, or `initial()` before the plant started.
    pub fn state_or(&self, initial: impl FnOnce() -> P::State) -> P::State {
        self.0.as_ref().map_or_else(initial, P::state)
    }

    /// Model exchange: the solver's state replaces the plant's (once it started).
    pub fn set_state(&mut self, state: P::State) {
        if let Some(plant) = self.0.as_mut() {
            plant.set_state(state);
        }
    }

    /// One step with the parameters as they are now (tunable ones may have changed); a
    /// numerical failure is a discard, the state kept.
    pub fn step(&mut self, params: P::Params, inputs: &P::Inputs, h: f64) -> Result<(), StepError> {
        let plant = self
            .0
            .as_mut()
            .ok_or_else(|| StepError::Error("the plant is not initialized".into()))?;
        plant.set_params(params);
        plant
            .step(inputs, h)
            .map_err(|e| StepError::Discard(e.to_string()))
    }
}

#[cfg(test)]
mod experiment_tests {
    use super::*;

    #[test]
    fn interpolation_is_linear_between_breakpoints_and_exact_on_them() {
        let (t, v) = ([0.0, 0.2, 1.0], [0.0, 3.0, 1.0]);
        assert_eq!(interpolate(&t, &v, -1.0), 0.0);
        assert_eq!(interpolate(&t, &v, 0.2), 3.0);
        assert_eq!(interpolate(&t, &v, 0.1), 1.5);
        assert_eq!(interpolate(&t, &v, 0.6), 2.0);
        assert_eq!(interpolate(&t, &v, 1.0), 1.0);
        assert_eq!(interpolate(&t, &v, 7.0), 1.0);
        assert_eq!(interpolate(&[], &[], 1.0), 0.0);
    }
}
