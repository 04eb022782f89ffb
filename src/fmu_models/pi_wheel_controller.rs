//! `PiWheelController.fmu`: the discrete PI wheel-speed controller, eqs. (18), (21)-(22),
//! with its gains designed inside the FMU from the drive parameters (Table 2).

use serde::{Deserialize, Serialize};

use crate::fmi2::model::{
    DefaultExperiment, Log, Model, ModelInfo, Start, Variability::*, Variable,
};
use crate::models::drive::{DriveParams, TransferFunction, wheel_transfer_function};
use crate::models::pi::{
    DiscreteGains, Discretization, PiController, PiGains, discretize, pole_placement,
};
use crate::models::sampling::{Advance, SampleHold};

/// The parameters a user sets.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PiParams {
    pub ts: f64,
    pub use_pole_placement: bool,
    pub r0_user: f64,
    pub r_1_user: f64,
    pub pole_re: f64,
    pub pole_im: f64,
    pub discretization: i32,
    pub drive: DriveParams,
    pub j_e: f64,
}

/// What the FMU derives from them, shown as calculated parameters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PiDerived {
    /// Eq. (20) of the drive with J_e.
    pub z: f64,
    pub t1: f64,
    pub t2: f64,
    /// Gains in use, eq. (21).
    pub r0: f64,
    pub r_1: f64,
    /// Their discretization, eq. (22).
    pub q0: f64,
    pub q1: f64,
}

impl PiDerived {
    fn new(tf: &TransferFunction, gains: &PiGains, q: &DiscreteGains) -> Self {
        PiDerived {
            z: tf.z,
            t1: tf.t1,
            t2: tf.t2,
            r0: gains.r0,
            r_1: gains.r_1,
            q0: q.q0,
            q1: q.q1,
        }
    }

    fn q(&self) -> DiscreteGains {
        DiscreteGains {
            q0: self.q0,
            q1: self.q1,
        }
    }
}

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct PiWheelController {
    pub params: PiParams,
    pub omega_ref: f64,
    pub omega: f64,
    pub u: f64,
    pub derived: PiDerived,
    /// The difference equation with its memory u(k-1), e(k-1).
    pub pi: PiController,
    /// Its sample grid, clock and held output u.
    pub hold: SampleHold<f64>,
    /// Whether `derived` belongs to the current parameters: the design runs again after a
    /// parameter changes, not on every Get (false after a state is read back, so the design
    /// is redone then).
    #[serde(skip)]
    design_current: bool,
}

/// Value references, named: the one place their numbers are written. Inputs 1.., the
/// output 10, parameters 100.., the drive's 120.., calculated parameters 150...
mod vr {
    use crate::fmu_models::DriveRefs;

    pub const OMEGA_REF: u32 = 1;
    pub const OMEGA: u32 = 2;
    pub const U: u32 = 10;
    pub const TS: u32 = 100;
    pub const USE_POLE_PLACEMENT: u32 = 101;
    pub const R0_USER: u32 = 102;
    pub const R_1_USER: u32 = 103;
    pub const POLE_RE: u32 = 104;
    pub const POLE_IM: u32 = 105;
    pub const DISCRETIZATION: u32 = 106;
    pub const J_E: u32 = 107;
    pub const R0: u32 = 150;
    pub const R_1: u32 = 151;
    pub const Q0: u32 = 152;
    pub const Q1: u32 = 153;
    pub const Z: u32 = 154;
    pub const T1: u32 = 155;
    pub const T2: u32 = 156;
    pub const DRIVE: DriveRefs = DriveRefs::from(120);
}

use crate::fmu_models::join;
use vr::DRIVE;

/// What the first-order approximation (20) of the wheel is computed from.
const DESIGN_DEPS: &[u32] = &[
    vr::J_E,
    DRIVE.n,
    DRIVE.k_tau,
    DRIVE.r_a,
    DRIVE.l_a,
    DRIVE.b_e,
];
/// The gains in use: the design, or the user's values.
const GAIN_DEPS: &[u32] = &join::<11>(&[
    &[
        vr::USE_POLE_PLACEMENT,
        vr::R0_USER,
        vr::R_1_USER,
        vr::POLE_RE,
        vr::POLE_IM,
    ],
    DESIGN_DEPS,
]);
/// Their discretization at Ts.
const Q_DEPS: &[u32] = &join::<13>(&[&[vr::TS, vr::DISCRETIZATION], GAIN_DEPS]);
/// The first output: the discrete gains and the saturation.
const U_DEPS: &[u32] = &join::<15>(&[Q_DEPS, &[DRIVE.u_min, DRIVE.u_max]]);

/// The reference result's experiment, the wheel controllers' own.
pub const EXPERIMENT: super::Experiment = super::wheel_controller_experiment(concat!(
    wheel_controller_inputs_about!(),
    "<p>What to expect: the command <code>u</code>, held between the samples every \
        Ts, rises with the error to U_max = 4 V within 0.2 s and stays at or just below \
        it: the integral part, wound up while the measured speed lags, holds it \
        there.</p>"
));

const DOCUMENTATION: &str = r#"
<h2>Model</h2>
<p>e(k) = omega_ref(k) - omega(k) (18) and u(k) = u(k-1) + q0 e(k) + q1 e(k-1) (22),
saturated to [U_min, U_max]. The saturated output is what u(k-1) stores: that is the
anti-windup.</p>
<h2>Design</h2>
<p>When use_pole_placement is true the gains of the continuous PI (21) are placed on the
first-order approximation Z/(T2 s + 1) of the wheel, eq. (20), computed from the drive
parameters and J_e by eq. (19): T2 s<sup>2</sup> + (1 + Z r0) s + Z r_-1 =
T2 (s - p1)(s - p2), p = pole_re +- j pole_im, so r0 = (-2 pole_re T2 - 1)/Z and
r_-1 = (pole_re<sup>2</sup> + pole_im<sup>2</sup>) T2/Z. The calculated parameters r0,
r_1, q0, q1, Z, T1, T2 show the values in use. At the defaults r_-1 = 2.955 (Table 2:
2.9529) and r0 = 0.1499; Table 2's r0 = 0.1598 does not follow from the design and is
almost certainly a typo for 0.1498. Set use_pole_placement to false to use r0_user and
r_1_user instead.</p>
<p>Discretization 1 (default) is the backward rectangle, q0 = r0 + r_-1 Ts, q1 = -r0;
2 is Tustin, q0 = r0 + r_-1 Ts/2, q1 = -r0 + r_-1 Ts/2.</p>
<p>The poles -15 +- 15j have zeta = 0.707, but the PI's zero at -r_-1/r0 = -19.7 raises
the step overshoot of the loop from the 4.3 % of the poles alone to about 12 %.</p>
<h2>Sampling</h2>
<p>The controller samples at t = start + k Ts and holds u in between. At a sample instant
u follows the current inputs at once (a Get after a Set sees them: direct feedthrough);
its memory is committed when fmi2DoStep leaves the instant. With a communication step
that divides Ts the FMU is the sampled-data loop exactly. Otherwise it samples at the
first communication point at or after each sample instant and logs a warning once
(category logStatusWarning).</p>
<p>Each step finds its sample instant in constant time. The grid must be resolved in
double precision: times where the spacing of doubles exceeds Ts/65536 (|t| &gt;= 2^28 s,
about 8.5 years, for Ts = 2 ms) are refused with fmi2Error naming t and Ts, a start time
there when Initialization Mode is left, a step ending there in fmi2DoStep.</p>
"#;

impl super::HasDrive for PiWheelController {
    fn drive(&mut self) -> &mut DriveParams {
        &mut self.params.drive
    }
}

impl PiWheelController {
    /// The design from the current parameters.
    fn design(&self) -> PiDerived {
        let p = &self.params;
        let tf = wheel_transfer_function(&p.drive, p.j_e);
        let gains = if p.use_pole_placement {
            pole_placement(&tf, p.pole_re, p.pole_im)
        } else {
            PiGains {
                r0: p.r0_user,
                r_1: p.r_1_user,
            }
        };
        let method = Discretization::from_code(p.discretization).unwrap_or_default();
        PiDerived::new(&tf, &gains, &discretize(&gains, p.ts, method))
    }

    /// The controller with the gains in use and the current (tunable) limits.
    fn refresh_design(&mut self) {
        if !self.design_current {
            self.derived = self.design();
            self.design_current = true;
        }
    }
}

/// The difference equation with its memory `pi` and the current gains and limits (after
/// `refresh_design`). A function of the fields, so that the sample-and-hold can call it
/// while it is borrowed.
fn controller(pi: &PiController, derived: &PiDerived, params: &PiParams) -> PiController {
    let mut pi = *pi;
    pi.gains = derived.q();
    pi.u_min = params.drive.u_min;
    pi.u_max = params.drive.u_max;
    pi
}

impl Model for PiWheelController {
    fn info() -> ModelInfo {
        ModelInfo::of_project(
            "PiWheelController",
            "Discrete PI wheel-speed controller with pole-placement design and \
                          anti-windup, eqs. (21)-(22)",
            DefaultExperiment::from_zero(1.0, 0.002),
            DOCUMENTATION,
        )
    }

    fn variables() -> Vec<Variable<Self>> {
        type M = PiWheelController;
        let mut v = vec![
            Variable::real("omega_ref", vr::OMEGA_REF, |m: &mut M| &mut m.omega_ref)
                .input(Start::Real(0.0))
                .unit("rad/s")
                .display_unit("rpm")
                .describe("Reference wheel angular velocity, eq. (18)"),
            Variable::real("omega", vr::OMEGA, |m: &mut M| &mut m.omega)
                .input(Start::Real(0.0))
                .unit("rad/s")
                .display_unit("rpm")
                .describe("Measured wheel angular velocity, eq. (18)"),
            Variable::real("u", vr::U, |m: &mut M| &mut m.u)
                .output()
                .variability(Discrete)
                .unit("V")
                .feedthrough(&[vr::OMEGA_REF, vr::OMEGA])
                .initial_deps(U_DEPS)
                .describe("Motor voltage command, eq. (22), saturated; held between samples"),
            Variable::real("Ts", vr::TS, |m: &mut M| &mut m.params.ts)
                .parameter(Fixed, Start::Real(0.002))
                .unit("s")
                .display_unit("ms")
                .min(1e-9)
                .describe("Sample period dt_PI (Table 2)"),
            Variable::boolean("use_pole_placement", vr::USE_POLE_PLACEMENT, |m: &mut M| {
                &mut m.params.use_pole_placement
            })
            .parameter(Fixed, Start::Boolean(true))
            .describe("Design r0, r_-1 from the poles (Table 2); false: use r0_user, r_1_user"),
            Variable::real("r0_user", vr::R0_USER, |m: &mut M| &mut m.params.r0_user)
                .parameter(Fixed, Start::Real(0.1499))
                .unit("V.s/rad")
                .describe("Proportional gain r0 of (21) when use_pole_placement is false"),
            Variable::real("r_1_user", vr::R_1_USER, |m: &mut M| &mut m.params.r_1_user)
                .parameter(Fixed, Start::Real(2.9529))
                .unit("V/rad")
                .describe("Integral gain r_-1 of (21) when use_pole_placement is false"),
            Variable::real("pole_re", vr::POLE_RE, |m: &mut M| &mut m.params.pole_re)
                .parameter(Fixed, Start::Real(-15.0))
                .unit("1/s")
                .describe("Real part of the closed-loop poles p1, p2 (Table 2); negative"),
            Variable::real("pole_im", vr::POLE_IM, |m: &mut M| &mut m.params.pole_im)
                .parameter(Fixed, Start::Real(15.0))
                .unit("1/s")
                .describe("Imaginary part of the closed-loop poles p1, p2 (Table 2)"),
            Variable::integer("discretization", vr::DISCRETIZATION, |m: &mut M| {
                &mut m.params.discretization
            })
            .parameter(Fixed, Start::Integer(1))
            .min(1.0)
            .max(2.0)
            .describe("Discretization of (21) into (22): 1 backward rectangle, 2 Tustin"),
            Variable::real("J_e", vr::J_E, |m: &mut M| &mut m.params.j_e)
                .parameter(Fixed, Start::Real(1.5625e-4))
                .unit("kg.m2")
                .min(1e-12)
                .describe("Equivalent load inertia at the wheel, (M/2) r^2, for eq. (19)"),
            Variable::real("r0", vr::R0, |m: &mut M| &mut m.derived.r0)
                .calculated_parameter(Fixed)
                .unit("V.s/rad")
                .initial_deps(GAIN_DEPS)
                .describe("Proportional gain r0 in use, eq. (21) (Table 2: 0.1598, a typo)"),
            Variable::real("r_1", vr::R_1, |m: &mut M| &mut m.derived.r_1)
                .calculated_parameter(Fixed)
                .unit("V/rad")
                .initial_deps(GAIN_DEPS)
                .describe("Integral gain r_-1 in use, eq. (21) (Table 2: 2.9529)"),
            Variable::real("q0", vr::Q0, |m: &mut M| &mut m.derived.q0)
                .calculated_parameter(Fixed)
                .unit("V.s/rad")
                .initial_deps(Q_DEPS)
                .describe("Discrete gain q0 of eq. (22)"),
            Variable::real("q1", vr::Q1, |m: &mut M| &mut m.derived.q1)
                .calculated_parameter(Fixed)
                .unit("V.s/rad")
                .initial_deps(Q_DEPS)
                .describe("Discrete gain q1 of eq. (22)"),
            Variable::real("Z", vr::Z, |m: &mut M| &mut m.derived.z)
                .calculated_parameter(Fixed)
                .unit("rad/(s.V)")
                .initial_deps(DESIGN_DEPS)
                .describe("Gain Z of the wheel, eqs. (19)-(20) (eq. 36: 21.23)"),
            Variable::real("T1", vr::T1, |m: &mut M| &mut m.derived.t1)
                .calculated_parameter(Fixed)
                .unit("s")
                .display_unit("ms")
                .initial_deps(DESIGN_DEPS)
                .describe("Electrical time constant T1, eqs. (19)-(20) (eq. 36: 2.3216e-5)"),
            Variable::real("T2", vr::T2, |m: &mut M| &mut m.derived.t2)
                .calculated_parameter(Fixed)
                .unit("s")
                .display_unit("ms")
                .initial_deps(DESIGN_DEPS)
                .describe("Mechanical time constant T2, eqs. (19)-(20) (eq. 36: 0.1394)"),
        ];
        v.extend(super::drive_parameters::<M>(DRIVE));
        for var in &mut v {
            match var.name {
                "U_min" => var.description = "Lower limit of the output u (Table 3)",
                "U_max" => var.description = "Upper limit of the output u (Table 3)",
                "J_r" | "I_max" => var.description = "Not used by the controller",
                _ => {}
            }
        }
        v
    }

    fn check_state(&self) -> Result<(), String> {
        self.hold.check_with(|u: &f64| u.is_finite())
    }

    fn check_parameters(&self) -> Result<(), String> {
        super::check_drive(&self.params.drive)?;
        let p = &self.params;
        if !(p.ts.is_finite() && p.ts > 0.0) {
            return Err(format!("Ts = {} s must be positive", p.ts));
        }
        if Discretization::from_code(p.discretization).is_none() {
            return Err(format!(
                "discretization = {} must be 1 (backward rectangle) or 2 (Tustin)",
                p.discretization
            ));
        }
        let d = self.design();
        if p.use_pole_placement {
            let stable = p.pole_re < 0.0;
            if !stable {
                return Err(format!(
                    "pole_re = {} must be negative: the closed loop would be unstable",
                    p.pole_re
                ));
            }
            if !(d.z > 0.0 && d.t2 > 0.0 && d.t2.is_finite()) {
                return Err(format!(
                    "the drive parameters give no real first-order approximation \
                     (Z = {}, T2 = {}); set use_pole_placement = false and r0_user, r_1_user",
                    d.z, d.t2
                ));
            }
        }
        if !(d.q0.is_finite() && d.q1.is_finite()) {
            return Err(format!(
                "the gains are not finite (r0 = {}, r_-1 = {})",
                d.r0, d.r_1
            ));
        }
        Ok(())
    }

    fn exit_initialization(&mut self, start: f64, log: &mut dyn Log) -> Result<(), String> {
        self.hold.start(self.params.ts, start)?;
        let d = self.design();
        let drive = &self.params.drive;
        self.pi = PiController::new(d.q(), drive.u_min, drive.u_max);
        log.event(&format!(
            "PI gains r0 = {:.5} V.s/rad, r_-1 = {:.5} V/rad ({}; Table 2: 0.1598 (a typo for \
             0.1498), 2.9529); q0 = {:.6}, q1 = {:.6} at Ts = {} s",
            d.r0,
            d.r_1,
            if self.params.use_pole_placement {
                "pole placement"
            } else {
                "user values"
            },
            d.q0,
            d.q1,
            self.params.ts
        ));
        Ok(())
    }

    fn parameters_changed(&mut self) {
        self.design_current = false;
    }

    fn calculate(&mut self) {
        self.refresh_design();
        let e = self.omega_ref - self.omega;
        self.u = self
            .hold
            .output(|| controller(&self.pi, &self.derived, &self.params).output(e));
    }

    super::sampled_time!();
}

impl PiWheelController {
    /// Time moves on in either interface; leaving a sample instant commits the sample.
    fn advance(&mut self, by: Advance, log: &mut dyn Log) -> Result<(), String> {
        self.refresh_design();
        let e = self.omega_ref - self.omega;
        let (pi, derived, params) = (&mut self.pi, &self.derived, &self.params);
        self.hold.advance(by, log, || {
            *pi = controller(pi, derived, params);
            pi.update(e)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmu_models::testing::InProcess;

    type Fmu = InProcess<PiWheelController>;

    /// At h = 1 ms the 2 ms controller follows its inputs at even points (a second Set at
    /// the same instant is seen, and commits nothing), holds u at odd ones, and is the
    /// difference equation (22) with the gains it reports.
    #[test]
    fn samples_on_its_grid_and_is_the_difference_equation() {
        let mut fmu = Fmu::initialized("pi_wheel_controller", &[]);
        let gains = DiscreteGains {
            q0: fmu.get("q0"),
            q1: fmu.get("q1"),
        };
        let mut reference = PiController::new(gains, 0.0, 4.0);
        let mut held = f64::NAN;
        for k in 0..40 {
            let t = k as f64 * 1e-3;
            let omega = 3.0 * (0.3 * k as f64).sin() + 10.0 * (1.0 - (-t / 0.02).exp());
            // A first guess at this instant, then the real measurement.
            fmu.set(&[("omega_ref", 12.0), ("omega", omega + 1.0)]);
            let guess = fmu.get("u");
            fmu.set(&[("omega", omega)]);
            let u = fmu.get("u");
            if k % 2 == 0 {
                assert_eq!(guess, reference.output(12.0 - omega - 1.0), "k = {k}");
                assert_eq!(u, reference.output(12.0 - omega), "k = {k}");
                held = reference.update(12.0 - omega);
                assert_eq!(u, held);
            } else {
                assert_eq!(u, held, "held between samples, k = {k}");
                assert_eq!(guess, held);
            }
            fmu.step(t, 1e-3);
        }
        assert!(
            fmu.messages().iter().all(|m| !m.contains("Warning")),
            "{:?}",
            fmu.messages()
        );
    }

    #[test]
    fn designs_its_gains_from_the_drive_and_reports_them() {
        let mut fmu = Fmu::initializing("pi_wheel_controller", &[]);
        let tf = wheel_transfer_function(&DriveParams::default(), 1.5625e-4);
        let gains = pole_placement(&tf, -15.0, 15.0);
        assert_eq!(fmu.get("r0"), gains.r0);
        assert_eq!(fmu.get("r_1"), gains.r_1);
        assert_eq!(fmu.get("Z"), tf.z);
        let q = discretize(&gains, 0.002, Discretization::default());
        assert_eq!((fmu.get("q0"), fmu.get("q1")), (q.q0, q.q1));
        // The user's gains replace the design when pole placement is off.
        fmu.set(&[("r0_user", 0.2), ("r_1_user", 3.0)]);
        fmu.set_boolean("use_pole_placement", false);
        assert_eq!((fmu.get("r0"), fmu.get("r_1")), (0.2, 3.0));
    }

    /// Model exchange's way through time gives the co-simulation outputs: at each time
    /// event (every Ts) the output follows the inputs, the sample is taken when the event
    /// ends (inputs set afterwards are not its), u is held between, also where the solver
    /// reaches the next instant before its event, and the next time event is the next
    /// sample instant, also with the solver's rejected steps going back between instants.
    #[test]
    fn model_exchange_time_events_give_the_co_simulation_outputs() {
        struct Quiet;
        impl Log for Quiet {
            fn event(&mut self, _: &str) {}
            fn warning(&mut self, m: &str) {
                panic!("warning: {m}")
            }
        }
        let mut cs = Fmu::initialized("pi_wheel_controller", &[]);
        let mut me = Fmu::initialized("pi_wheel_controller", &[]);
        let omega = |k: usize| 5.0 + (k as f64 * 0.7).sin();
        let ts = 2e-3;
        let update = |fmu: &mut Fmu| {
            let m = &mut fmu.inst.core.model;
            m.update_discrete_states(0.0, &mut Quiet)
                .unwrap()
                .next_event_time
        };
        assert_eq!(update(&mut me), Some(ts), "the first event after the start");
        for k in 0..20 {
            let t = k as f64 * 1e-3;
            let inputs = [("omega_ref", 10.0), ("omega", omega(k))];
            if k % 2 == 0 && k > 0 {
                let m = &mut me.inst.core.model;
                m.enter_event_mode(t, &mut Quiet).unwrap();
            }
            cs.set(&inputs);
            me.set(&inputs);
            assert_eq!(me.get("u"), cs.get("u"), "t = {t}");
            if k % 2 == 0 {
                let next = update(&mut me).unwrap();
                assert!(
                    (next - (t + ts)).abs() < 1e-12,
                    "next event {next} at t = {t}"
                );
                let m = &mut me.inst.core.model;
                m.enter_continuous_time_mode(t, &mut Quiet).unwrap();
                // Inputs set after the event are not the sample's.
                me.set(&[("omega", 999.0)]);
            }
            cs.step(t, 1e-3);
            // The solver: a step to 0.8 ms rejected, back to 0.5 ms, then on to 1 ms.
            for to in [t + 0.8e-3, t + 0.5e-3, t + 1e-3] {
                me.inst.core.model.set_time(to, &mut Quiet).unwrap();
            }
            me.inst.core.outputs_stale = true;
            if k % 2 == 1 {
                // At the next instant, before its event: still the held sample.
                assert_eq!(
                    me.get("u"),
                    me.inst.core.model.hold.held(),
                    "at t = {t} + 1 ms"
                );
                assert_ne!(me.get("u"), cs.get("u"), "CS shows the new sample there");
            } else {
                assert_eq!(me.get("u"), cs.get("u"), "after t = {t}");
            }
        }
        assert!(cs.get("u") > 0.0, "the controller drives");
    }
}
