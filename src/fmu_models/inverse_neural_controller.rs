//! `InverseNeuralController.fmu`: the direct-inverse neural wheel-speed controller of
//! Section 3.2, eq. (23), sampled at dt_INN = 5 ms like the PI at its 2 ms.
//!
//! The trained weights ship in the FMU's resources (`resources/weights.json`) and are read
//! when the FMU is instantiated, so a missing or bad file fails fmi2Instantiate with the
//! reason. The String parameter `weights_file` names a user's own file instead (one per
//! wheel, for uneven loads); it is read when leaving Initialization Mode.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::fmi2::model::{
    DefaultExperiment, InstantiateContext, Log, Model, ModelInfo, Start, Variability::*, Variable,
};
use crate::models::inverse_model::{InverseController, Mlp, Workspace};
use crate::models::sampling::{Advance, SampleHold};
use crate::models::weights::WeightsFile;

/// The shipped weights, inside the resource directory.
pub const SHIPPED_WEIGHTS: &str = "weights.json";

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct InverseNeuralController {
    pub omega_ref: f64,
    pub omega: f64,
    pub u: f64,
    pub ts: f64,
    pub u_min: f64,
    pub u_max: f64,
    pub weights_file: String,
    /// The network in use: the shipped one, or `weights_file`'s from initialization on.
    pub net: Mlp,
    /// The sample period the network in use was trained at.
    pub net_dt: f64,
    /// What the network in use is, for the log.
    pub net_origin: String,
    pub controller: InverseController,
    /// Its sample grid, clock and held output u.
    pub hold: SampleHold<f64>,
    #[serde(skip)]
    ws: Workspace,
}

/// Value references, named: the one place their numbers are written. Inputs 1.., the
/// output 10, parameters 100...
mod vr {
    pub const OMEGA_REF: u32 = 1;
    pub const OMEGA: u32 = 2;
    pub const U: u32 = 10;
    pub const TS: u32 = 100;
    pub const WEIGHTS_FILE: u32 = 101;
    pub const U_MIN: u32 = 102;
    pub const U_MAX: u32 = 103;
}

/// The reference result's experiment, the wheel controllers' own.
pub const EXPERIMENT: super::Experiment = super::wheel_controller_experiment(concat!(
    wheel_controller_inputs_about!(),
    "<p>What to expect: the command <code>u</code>, held between the samples every \
        Ts, is the trained network's voltage that would take the wheel from \
        <code>omega</code> to <code>omega_ref</code> in one sample: large (saturated at \
        U_max = 4 V) while the measured speed lags, and near the steady voltage of \
        40 rad/s, about 2 V, once it has caught up.</p>"
));

const DOCUMENTATION: &str = r#"
<h2>Model</h2>
<p>u(k) = f<sup>-1</sup>(w(k+1), omega(k), omega(k-1), omega(k-2), u(k-1)), eq. (23): a
multi-layer perceptron (by default 5-8-1, tanh hidden layer, linear output) trained as the
inverse of the wheel, with the measured omega(k+1) in training replaced by the reference
w(k+1) = omega_ref(k). The output is saturated to [U_min, U_max]; the saturated value is
what u(k-1) stores. The memory omega(k-1), omega(k-2), u(k-1) starts at rest (zero).</p>
<h2>Weights</h2>
<p>The network is read from <code>resources/weights.json</code> when the FMU is
instantiated: a versioned JSON file with the layer sizes, the weights, the input and output
scaling and the training metadata, written by <code>diffdrive train</code> (training data
by random voltage steps on WheelDrive, Fig. 5; Levenberg-Marquardt on criterion (24) with
training, validation and test blocks, Fig. 6). A missing or malformed file makes
fmi2Instantiate fail with the reason in the log. Set <code>weights_file</code> to the path
(or a file: URI) of another weights file, e.g. one trained for each wheel from a log of the
real robot; it is read when leaving Initialization Mode, and a bad file makes that call
fail with the reason. Empty means the shipped weights. Until then (in Initialization
Mode) u is computed with the shipped weights.</p>
<p>Ts must equal the sample period the network was trained at (the file's dt).</p>
<h2>Sampling</h2>
<p>The controller samples at t = start + k Ts and holds u in between. At a sample instant
u follows the current inputs at once (a Get after a Set sees them: direct feedthrough);
its memory is committed when fmi2DoStep leaves the instant. With a communication step that
divides Ts the FMU is the sampled-data loop exactly; otherwise it samples at the first
communication point at or after each sample instant and logs a warning once.</p>
<p>Each step finds its sample instant in constant time. The grid must be resolved in
double precision: times where the spacing of doubles exceeds Ts/65536 (|t| &gt;= 2^29 s,
about 17 years, for Ts = 5 ms) are refused with fmi2Error naming t and Ts, a start time
there when Initialization Mode is left, a step ending there in fmi2DoStep.</p>
"#;

/// The path a `weights_file` value names: a plain path or a file: URI.
fn weights_path(value: &str) -> Result<PathBuf, String> {
    if value.starts_with("file:") {
        crate::fmi2::ffi::resource_path(value)
    } else {
        Ok(PathBuf::from(value))
    }
}

impl InverseNeuralController {
    fn use_weights(&mut self, path: &Path) -> Result<(), String> {
        let (file, net) = WeightsFile::load(path)?;
        let trained = file
            .training_info()
            .map(|t| format!(", test MSE {:.3e} V^2", t.mse.test))
            .unwrap_or_default();
        self.net_origin = format!(
            "{} ({:?} network, dt = {} s{trained})",
            path.display(),
            file.sizes,
            file.dt
        );
        self.net = net;
        self.net_dt = file.dt;
        Ok(())
    }
}

impl Model for InverseNeuralController {
    fn info() -> ModelInfo {
        let mut info = ModelInfo::of_project(
            "InverseNeuralController",
            "Direct-inverse neural wheel-speed controller, eq. (23), with trained weights \
             in its resources",
            DefaultExperiment::from_zero(1.0, 0.005),
            DOCUMENTATION,
        );
        info.needs_resources = true;
        info
    }

    fn variables() -> Vec<Variable<Self>> {
        type M = InverseNeuralController;
        vec![
            Variable::real("omega_ref", vr::OMEGA_REF, |m: &mut M| &mut m.omega_ref)
                .input(Start::Real(0.0))
                .unit("rad/s")
                .display_unit("rpm")
                .describe("Reference wheel angular velocity: w(k+1) of eq. (23)"),
            Variable::real("omega", vr::OMEGA, |m: &mut M| &mut m.omega)
                .input(Start::Real(0.0))
                .unit("rad/s")
                .display_unit("rpm")
                .describe("Measured wheel angular velocity: omega(k) of eq. (23)"),
            Variable::real("u", vr::U, |m: &mut M| &mut m.u)
                .output()
                .variability(Discrete)
                .unit("V")
                .feedthrough(&[vr::OMEGA_REF, vr::OMEGA])
                .initial_deps(&[vr::U_MIN, vr::U_MAX])
                .describe("Motor voltage command u(k), eq. (23), saturated; held between samples"),
            Variable::real("Ts", vr::TS, |m: &mut M| &mut m.ts)
                .parameter(Fixed, Start::Real(0.005))
                .unit("s")
                .display_unit("ms")
                .min(1e-9)
                .describe("Sample period dt_INN (Section 5); must equal the weights' dt"),
            Variable::string("weights_file", vr::WEIGHTS_FILE, |m: &mut M| {
                &mut m.weights_file
            })
            .parameter(Fixed, Start::String(""))
            .describe(
                "Path or file: URI of a weights file to use instead of the shipped \
                     resources/weights.json (empty: the shipped one)",
            ),
            Variable::real("U_min", vr::U_MIN, |m: &mut M| &mut m.u_min)
                .parameter(Tunable, Start::Real(0.0))
                .unit("V")
                .describe("Lower limit of the output u (Table 3)"),
            Variable::real("U_max", vr::U_MAX, |m: &mut M| &mut m.u_max)
                .parameter(Tunable, Start::Real(4.0))
                .unit("V")
                .describe("Upper limit of the output u (Table 3)"),
        ]
    }

    fn instantiate(&mut self, ctx: &InstantiateContext) -> Result<(), String> {
        let dir = ctx
            .resource_dir
            .ok_or("no resource directory, so no weights: the FMU ships resources/weights.json")?;
        self.use_weights(&dir.join(SHIPPED_WEIGHTS))
    }

    /// The held output and the sample grid, and the network as a weights file would be
    /// checked (sizes, scaling, finite numbers, dt).
    fn check_state(&self) -> Result<(), String> {
        self.hold.check_with(|u: &f64| u.is_finite())?;
        WeightsFile::from_mlp(&self.net, self.net_dt, serde_json::Value::Null)
            .to_mlp()
            .map(|_| ())
            .map_err(|e| format!("the network in the state: {e}"))
    }

    fn check_parameters(&self) -> Result<(), String> {
        if self.u_min >= self.u_max {
            return Err(format!(
                "U_min = {} V must be below U_max = {} V",
                self.u_min, self.u_max
            ));
        }
        if !(self.ts.is_finite() && self.ts > 0.0) {
            return Err(format!("Ts = {} s must be positive", self.ts));
        }
        Ok(())
    }

    fn exit_initialization(&mut self, start: f64, log: &mut dyn Log) -> Result<(), String> {
        if !self.weights_file.is_empty() {
            let path = weights_path(&self.weights_file)
                .map_err(|e| format!("weights_file '{}': {e}", self.weights_file))?;
            self.use_weights(&path)?;
        }
        if (self.ts - self.net_dt).abs() > 1e-9 * self.net_dt {
            return Err(format!(
                "Ts = {} s, but the network {} was trained at dt = {} s",
                self.ts, self.net_origin, self.net_dt
            ));
        }
        self.hold.start(self.ts, start)?;
        self.controller = InverseController::default();
        log.event(&format!("weights: {}", self.net_origin));
        Ok(())
    }

    fn calculate(&mut self) {
        self.u = self.hold.output(|| {
            self.controller.output(
                &self.net,
                &mut self.ws,
                self.omega_ref,
                self.omega,
                self.u_min,
                self.u_max,
            )
        });
    }

    super::sampled_time!();
}

impl InverseNeuralController {
    /// Time moves on in either interface; leaving a sample instant commits the sample.
    fn advance(&mut self, by: Advance, log: &mut dyn Log) -> Result<(), String> {
        self.hold.advance(by, log, || {
            self.controller.update(
                &self.net,
                &mut self.ws,
                self.omega_ref,
                self.omega,
                self.u_min,
                self.u_max,
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmu_models::testing::InProcess;

    /// With the shipped weights, u is eq. (23) of that network at every 5 ms sample and
    /// held between.
    #[test]
    fn is_the_shipped_network_at_its_samples_and_holds_between() {
        let mut fmu =
            InProcess::<InverseNeuralController>::initialized("inverse_neural_controller", &[]);
        let shipped = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("fmu/inverse_neural_controller/resources")
            .join(SHIPPED_WEIGHTS);
        let (_, net) = WeightsFile::load(&shipped).unwrap();
        let mut reference = InverseController::default();
        let mut ws = Workspace::default();
        let mut held = f64::NAN;
        for k in 0..30 {
            let t = k as f64 * 1e-3;
            let omega = 40.0 * (1.0 - (-t / 0.14).exp());
            fmu.set(&[("omega_ref", 60.0), ("omega", omega)]);
            let u = fmu.get("u");
            if k % 5 == 0 {
                assert_eq!(u, reference.output(&net, &mut ws, 60.0, omega, 0.0, 4.0));
                held = reference.update(&net, &mut ws, 60.0, omega, 0.0, 4.0);
            }
            assert_eq!(u, held, "k = {k}");
            fmu.step(t, 1e-3);
        }
        assert!(fmu.messages().iter().any(|m| m.contains("weights: ")));
    }

    /// A state read back from bytes whose network no weights file could describe is
    /// refused (Model::check_state), not run.
    #[test]
    fn a_deserialized_state_with_a_broken_network_is_refused() {
        let mut fmu =
            InProcess::<InverseNeuralController>::initialized("inverse_neural_controller", &[]);
        let good = fmu.inst.save_state();
        let bytes = fmu.inst.serialize_state(&good).unwrap();
        assert!(fmu.inst.deserialize_state(&bytes).is_ok());
        let mut broken = good.clone();
        broken.model.net_dt = -1.0;
        let bytes = fmu.inst.serialize_state(&broken).unwrap();
        assert!(fmu.inst.deserialize_state(&bytes).is_err());
        assert!(
            fmu.messages()
                .iter()
                .any(|m| m.contains("the network in the state")),
            "{:?}",
            fmu.messages()
        );
    }
}
