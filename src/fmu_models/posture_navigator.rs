//! `PostureNavigator.fmu`: the posture navigation controller, eqs. (6) and (25)-(35), with
//! the errata of `docs/paper-notes.md`, sampled at Ts.

use serde::{Deserialize, Serialize};

use crate::fmi2::model::{
    DefaultExperiment, Log, Model, ModelInfo, Start, Variability::*, Variable,
};
use crate::models::navigator::{NavOutputs, NavigatorParams, Posture, check_gains, navigate};
use crate::models::sampling::{Advance, SampleHold};

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct PostureNavigator {
    pub params: NavigatorParams,
    pub ts: f64,
    pub robot: Posture,
    pub reference: Posture,
    pub out: NavOutputs,
    /// Its sample grid, clock and held outputs.
    pub hold: SampleHold<NavOutputs>,
}

/// Value references, named: the one place their numbers are written. Inputs 1..6, outputs
/// 10..16, parameters 100...
mod vr {
    pub const X: u32 = 1;
    pub const Y: u32 = 2;
    pub const PHI: u32 = 3;
    pub const X_REF: u32 = 4;
    pub const Y_REF: u32 = 5;
    pub const PHI_REF: u32 = 6;
    pub const V_REF: u32 = 10;
    pub const OMEGA_REF: u32 = 11;
    pub const OMEGA_RREF: u32 = 12;
    pub const OMEGA_LREF: u32 = 13;
    pub const RHO: u32 = 14;
    pub const ALPHA: u32 = 15;
    pub const BETA: u32 = 16;
    pub const K_RHO: u32 = 100;
    pub const K_ALPHA: u32 = 101;
    pub const K_BETA: u32 = 102;
    pub const V_MAX: u32 = 103;
    pub const OMEGA_MAX: u32 = 104;
    pub const TS: u32 = 105;
    pub const R: u32 = 106;
    pub const B: u32 = 107;
    pub const NAV_OFFSET: u32 = 108;
    pub const RHO_GOAL: u32 = 109;
}

/// Every output follows every input at a sample instant.
const INPUTS: &[u32] = &[vr::X, vr::Y, vr::PHI, vr::X_REF, vr::Y_REF, vr::PHI_REF];
/// The first outputs: the control law's parameters (not Ts, which only places the samples).
const OUTPUT_DEPS: &[u32] = &[
    vr::K_RHO,
    vr::K_ALPHA,
    vr::K_BETA,
    vr::V_MAX,
    vr::OMEGA_MAX,
    vr::R,
    vr::B,
    vr::NAV_OFFSET,
    vr::RHO_GOAL,
];

/// The reference result's experiment: the robot's posture moves towards a fixed goal
/// posture, slower than the navigator asks, so every output stays away from its limits
/// part of the time.
pub const EXPERIMENT: super::Experiment = super::Experiment {
    stop_time: 9.0,
    times: &[0.0, 5.0, 9.0],
    inputs: &[
        ("x", &[0.0, 0.4, 0.8]),
        ("y", &[0.0, 0.1, 0.3]),
        ("phi", &[0.0, 0.4, 0.2]),
        ("x_ref", &[1.0, 1.0, 1.0]),
        ("y_ref", &[0.5, 0.5, 0.5]),
        ("phi_ref", &[0.0, 0.0, 0.0]),
    ],
    about: "<p>Inputs: the robot's posture, given as signals (not a plant's, so the \
        navigator is tested alone): <code>x</code> from 0 to 0.8 m, <code>y</code> from 0 \
        to 0.3 m, the heading <code>phi</code> from 0 to 0.4 rad at 5 s and back to \
        0.2 rad at 9 s; the reference posture is fixed at <code>x_ref</code> = 1 m, \
        <code>y_ref</code> = 0.5 m, <code>phi_ref</code> = 0.</p>\
        <p>What to expect: the distance <code>rho</code> shrinks from 1.12 m to about \
        0.37 m, the heading error <code>alpha</code> and the final-heading error \
        <code>beta</code> follow the geometry; <code>v_ref</code> = k_rho rho is held at \
        v_max = 1 m/s while rho is large (to about 7.5 s) and falls with it, \
        <code>omega_ref</code> turns the robot towards the goal and reaches omega_max = \
        3 rad/s near the end, and the wheel references <code>omega_Rref</code>, \
        <code>omega_Lref</code> are their combination (6). Every output is held between \
        the samples every Ts.</p>",
};

const DOCUMENTATION: &str = r#"
<h2>Model</h2>
<p>Polar errors of the navigated point (x_n, y_n) = (x + a cos phi, y + a sin phi),
a = nav_offset, to the reference posture: rho (27), alpha (28), beta (29). The control law
is v_ref = k_rho rho (31) and omega_ref = k_alpha alpha + k_beta beta (32), limited to
|v_ref| &lt;= v_max and |omega_ref| &lt;= omega_max (Table 3), and the wheel references
are omega_R = (v_ref + b omega_ref)/r, omega_L = (v_ref - b omega_ref)/r (6). Gains that
violate (35), k_rho &gt; 0, k_beta &lt; 0, k_alpha - k_rho &gt; 0, are refused when
initialization is left.</p>
<p>At the goal, rho &lt; rho_goal (default 1e-7 m), the navigator stops translating and
turns to the reference heading: v_ref = 0, alpha = phi_ref - phi wrapped to (-pi, pi],
beta = 0, and omega_ref = k_alpha alpha, limited to omega_max as outside (32 with the
bearing of the goal replaced by phi_ref; k_alpha is the law's own gain on the heading at a
fixed goal).</p>
<h2>Departures from the paper's letter</h2>
<ul>
<li>Eq. (28) is implemented as alpha = atan2(y_ref - y_n, x_ref - x_n) - phi, wrapped to
(-pi, pi]; the printed one-argument arctangent with + pi drives the robot away once
x_ref &gt; x. beta = phi_ref - phi - alpha is wrapped the same way.</li>
<li>The navigated point defaults to the axle midpoint (nav_offset = -d = -0.005 m), not to
P (the centre of gravity the robot FMU reports): (30) is the kinematics of the axle
midpoint, and steering P makes alpha and beta chatter at +-pi near the goal. Set
nav_offset = 0 to steer P as the paper's letter says.</li>
<li>The goal disc rho &lt; rho_goal. The polar law is singular at rho = 0: there alpha is
the bearing of whatever error is left, and driven on, the robot passes its goal, alpha
flips to +-pi and omega_ref saturates; with U_min = 0 V the wheels cannot reverse, and the
robot circles the goal (3.9 cm away, for good, in the PI loop after 11.6 s). The default
1e-7 m is where the PI loop stops following the law cleanly and below the 1.3e-7 m it
reaches in the 10 s of the paper's experiment, which therefore does not change. The rule
keeps no memory: after v_ref = 0 a PI wheel coasts about T2 v = 0.28 rho_goal further
towards the goal, so the robot stays inside. rho_goal = 0 is the paper's law
everywhere.</li>
</ul>
<h2>Sampling</h2>
<p>The navigator samples at t = start + k Ts and holds its outputs in between. At a sample
instant the outputs follow the current inputs at once (direct feedthrough). With a
communication step that divides Ts the FMU is the sampled-data controller exactly;
otherwise it samples at the first communication point at or after each sample instant
and logs a warning once (category logStatusWarning).</p>
<p>Each step finds its sample instant in constant time. The grid must be resolved in
double precision: times where the spacing of doubles exceeds Ts/65536 (|t| &gt;= 2^30 s,
about 34 years, for Ts = 10 ms) are refused with fmi2Error naming t and Ts, a start time
there when Initialization Mode is left, a step ending there in fmi2DoStep.</p>
"#;

impl PostureNavigator {
    fn evaluate(&self) -> NavOutputs {
        navigate(&self.params, &self.robot, &self.reference)
    }
}

impl Model for PostureNavigator {
    fn info() -> ModelInfo {
        ModelInfo::of_project(
            "PostureNavigator",
            "Posture navigation controller of a differential-drive robot, \
                          eqs. (25)-(35), with wheel references by eq. (6)",
            DefaultExperiment::from_zero(10.0, 0.01),
            DOCUMENTATION,
        )
    }

    fn variables() -> Vec<Variable<Self>> {
        type M = PostureNavigator;
        let output = |name, vr, field: fn(&mut M) -> &mut f64, unit, description| {
            Variable::real(name, vr, field)
                .output()
                .variability(Discrete)
                .unit(unit)
                .feedthrough(INPUTS)
                .initial_deps(OUTPUT_DEPS)
                .describe(description)
        };
        let gain = |name, vr, field: fn(&mut M) -> &mut f64, start, description| {
            Variable::real(name, vr, field)
                .parameter(Fixed, Start::Real(start))
                .unit("1/s")
                .describe(description)
        };
        vec![
            Variable::real("x", vr::X, |m: &mut M| &mut m.robot.x)
                .input(Start::Real(0.0))
                .unit("m")
                .describe("Robot position x of its reference point P, eq. (1)"),
            Variable::real("y", vr::Y, |m: &mut M| &mut m.robot.y)
                .input(Start::Real(0.0))
                .unit("m")
                .describe("Robot position y of its reference point P, eq. (1)"),
            Variable::real("phi", vr::PHI, |m: &mut M| &mut m.robot.phi)
                .input(Start::Real(0.0))
                .unit("rad")
                .display_unit("deg")
                .describe("Robot heading, eq. (1) (need not be wrapped)"),
            Variable::real("x_ref", vr::X_REF, |m: &mut M| &mut m.reference.x)
                .input(Start::Real(0.0))
                .unit("m")
                .describe("Reference position x, eq. (27)"),
            Variable::real("y_ref", vr::Y_REF, |m: &mut M| &mut m.reference.y)
                .input(Start::Real(0.0))
                .unit("m")
                .describe("Reference position y, eq. (27)"),
            Variable::real("phi_ref", vr::PHI_REF, |m: &mut M| &mut m.reference.phi)
                .input(Start::Real(0.0))
                .unit("rad")
                .display_unit("deg")
                .describe("Reference heading, eq. (29)"),
            output(
                "v_ref",
                vr::V_REF,
                |m: &mut M| &mut m.out.v_ref,
                "m/s",
                "Reference linear velocity k_rho rho, eq. (31), limited to v_max",
            ),
            output(
                "omega_ref",
                vr::OMEGA_REF,
                |m: &mut M| &mut m.out.omega_ref,
                "rad/s",
                "Reference angular velocity, eq. (32), limited to omega_max",
            )
            .display_unit("deg/s"),
            output(
                "omega_Rref",
                vr::OMEGA_RREF,
                |m: &mut M| &mut m.out.omega_r_ref,
                "rad/s",
                "Right wheel reference (v_ref + b omega_ref)/r, eq. (6)",
            )
            .display_unit("rpm"),
            output(
                "omega_Lref",
                vr::OMEGA_LREF,
                |m: &mut M| &mut m.out.omega_l_ref,
                "rad/s",
                "Left wheel reference (v_ref - b omega_ref)/r, eq. (6)",
            )
            .display_unit("rpm"),
            output(
                "rho",
                vr::RHO,
                |m: &mut M| &mut m.out.rho,
                "m",
                "Distance of the navigated point to the reference, eq. (27)",
            )
            .display_unit("mm"),
            output(
                "alpha",
                vr::ALPHA,
                |m: &mut M| &mut m.out.alpha,
                "rad",
                "Heading error, eq. (28) with atan2, in (-pi, pi]",
            )
            .display_unit("deg"),
            output(
                "beta",
                vr::BETA,
                |m: &mut M| &mut m.out.beta,
                "rad",
                "Final-heading error, eq. (29), in (-pi, pi]",
            )
            .display_unit("deg"),
            gain(
                "k_rho",
                vr::K_RHO,
                |m: &mut M| &mut m.params.k_rho,
                2.0,
                "Gain of rho in (31), eq. (37); (35): k_rho > 0",
            ),
            gain(
                "k_alpha",
                vr::K_ALPHA,
                |m: &mut M| &mut m.params.k_alpha,
                5.0,
                "Gain of alpha in (32), eq. (37); (35): k_alpha > k_rho",
            ),
            gain(
                "k_beta",
                vr::K_BETA,
                |m: &mut M| &mut m.params.k_beta,
                -1.0,
                "Gain of beta in (32), eq. (37); (35): k_beta < 0",
            ),
            Variable::real("v_max", vr::V_MAX, |m: &mut M| &mut m.params.v_max)
                .parameter(Fixed, Start::Real(1.0))
                .unit("m/s")
                .min(0.0)
                .describe("Limit of |v_ref| (Table 3)"),
            Variable::real("omega_max", vr::OMEGA_MAX, |m: &mut M| {
                &mut m.params.omega_max
            })
            .parameter(Fixed, Start::Real(3.0))
            .unit("rad/s")
            .display_unit("deg/s")
            .min(0.0)
            .describe("Limit of |omega_ref| (Table 3)"),
            Variable::real("Ts", vr::TS, |m: &mut M| &mut m.ts)
                .parameter(Fixed, Start::Real(0.01))
                .unit("s")
                .display_unit("ms")
                .min(1e-9)
                .describe("Sample period dt_nav (Section 5)"),
            Variable::real("r", vr::R, |m: &mut M| &mut m.params.r)
                .parameter(Fixed, Start::Real(0.025))
                .unit("m")
                .display_unit("mm")
                .min(1e-6)
                .describe("Wheel radius for eq. (6) (Table 1)"),
            Variable::real("b", vr::B, |m: &mut M| &mut m.params.b)
                .parameter(Fixed, Start::Real(0.035))
                .unit("m")
                .display_unit("mm")
                .min(1e-6)
                .describe("Half the distance between the wheels for eq. (6) (Table 1)"),
            Variable::real("nav_offset", vr::NAV_OFFSET, |m: &mut M| {
                &mut m.params.nav_offset
            })
            .parameter(Fixed, Start::Real(-0.005))
            .unit("m")
            .display_unit("mm")
            .describe(
                "Navigated point ahead of P along the heading; -d: the axle midpoint, \
                     where (30) holds",
            ),
            Variable::real("rho_goal", vr::RHO_GOAL, |m: &mut M| &mut m.params.rho_goal)
                .parameter(Fixed, Start::Real(crate::models::navigator::RHO_GOAL))
                .unit("m")
                .display_unit("mm")
                .min(0.0)
                .describe(
                    "Goal disc: for rho < rho_goal, v_ref = 0 and omega_ref = k_alpha \
                     wrap(phi_ref - phi) (the law (25)-(35) is singular at rho = 0); 0: the \
                     paper's law everywhere",
                ),
        ]
    }

    fn check_state(&self) -> Result<(), String> {
        self.hold.check_with(NavOutputs::is_finite)
    }

    fn check_parameters(&self) -> Result<(), String> {
        check_gains(self.params.k_rho, self.params.k_alpha, self.params.k_beta)?;
        if !(self.ts.is_finite() && self.ts > 0.0) {
            return Err(format!("Ts = {} s must be positive", self.ts));
        }
        Ok(())
    }

    fn exit_initialization(&mut self, start: f64, log: &mut dyn Log) -> Result<(), String> {
        self.hold.start(self.ts, start)?;
        log.event(&format!(
            "navigating the point {} m ahead of P at Ts = {} s, goal disc rho_goal = {} m",
            self.params.nav_offset, self.ts, self.params.rho_goal
        ));
        Ok(())
    }

    fn calculate(&mut self) {
        self.out = self.hold.output(|| self.evaluate());
    }

    super::sampled_time!();
}

impl PostureNavigator {
    /// Time moves on in either interface; leaving a sample instant commits the sample.
    fn advance(&mut self, by: Advance, log: &mut dyn Log) -> Result<(), String> {
        self.hold.advance(by, log, || {
            navigate(&self.params, &self.robot, &self.reference)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmu_models::testing::InProcess;

    type Fmu = InProcess<PostureNavigator>;

    const OUTPUTS: [&str; 7] = [
        "v_ref",
        "omega_ref",
        "omega_Rref",
        "omega_Lref",
        "rho",
        "alpha",
        "beta",
    ];

    fn as_array(o: &NavOutputs) -> [f64; 7] {
        [
            o.v_ref,
            o.omega_ref,
            o.omega_r_ref,
            o.omega_l_ref,
            o.rho,
            o.alpha,
            o.beta,
        ]
    }

    #[test]
    fn the_table_starts_at_the_models_defaults() {
        let mut fmu = Fmu::initializing("posture_navigator", &[]);
        let p = NavigatorParams::default();
        let table = [
            "k_rho",
            "k_alpha",
            "k_beta",
            "v_max",
            "omega_max",
            "r",
            "b",
            "nav_offset",
            "rho_goal",
        ]
        .map(|n| fmu.get(n));
        assert_eq!(
            table,
            [
                p.k_rho,
                p.k_alpha,
                p.k_beta,
                p.v_max,
                p.omega_max,
                p.r,
                p.b,
                p.nav_offset,
                p.rho_goal
            ]
        );
        assert_eq!(fmu.get("Ts"), 0.01);
    }

    /// At h = 1 ms the 10 ms navigator is the control law at every tenth point and holds
    /// its outputs in between.
    #[test]
    fn is_the_control_law_at_its_samples_and_holds_between() {
        let mut fmu = Fmu::initialized("posture_navigator", &[]);
        let params = NavigatorParams::default();
        let mut held = [f64::NAN; 7];
        for k in 0..35 {
            let t = k as f64 * 1e-3;
            let robot = Posture {
                x: 0.5 - 0.3 * t,
                y: 0.1 * t,
                phi: std::f64::consts::PI - t,
            };
            let reference = Posture {
                x: 0.35 * t,
                y: 0.35 * t,
                phi: std::f64::consts::FRAC_PI_4,
            };
            fmu.set(&[
                ("x", robot.x),
                ("y", robot.y),
                ("phi", robot.phi),
                ("x_ref", reference.x),
                ("y_ref", reference.y),
                ("phi_ref", reference.phi),
            ]);
            let out = OUTPUTS.map(|n| fmu.get(n));
            if k % 10 == 0 {
                held = as_array(&navigate(&params, &robot, &reference));
            }
            assert_eq!(out, held, "k = {k}");
            fmu.step(t, 1e-3);
        }
    }
}
