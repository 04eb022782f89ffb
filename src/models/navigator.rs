//! The posture navigation controller of eqs. (25)-(35), with the errata of the paper
//! notes: `alpha` from a two-argument arctangent (the printed `+ pi` with a one-argument
//! arctangent drives the robot away once `x_ref > x`), both angles wrapped to (-pi, pi],
//! and a navigated point that can sit off the robot's reference point P.
//!
//! Why the navigated point: (30) is the kinematics of the axle midpoint. P (the centre of
//! gravity) is `d` ahead of it and moves sideways at `d omega`, which adds about
//! `(d / rho) omega` to the error dynamics; close to the goal `alpha` and `beta` then
//! chatter at +-pi. Steering the axle midpoint, `nav_offset = -d`, converges cleanly.
//!
//! Why a goal disc: the polar law is singular at `rho = 0`, where the bearing of the goal,
//! and with it `alpha`, is the direction of whatever is left of the error. Driven on, the
//! robot passes the goal (the PI loop at 11.6 s, 3e-10 m away), `alpha` flips to +-pi,
//! `omega_ref` saturates, and with `U_min = 0 V` the wheels cannot reverse: the robot
//! circles the goal for good. Below `rho_goal` the navigator stops translating and turns
//! to `phi_ref` ([`navigate`]).

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

/// A planar posture \[m, m, rad\].
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Posture {
    pub x: f64,
    pub y: f64,
    pub phi: f64,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NavigatorParams {
    /// Gains of (31)-(32) \[1/s\]; (35) requires `k_rho > 0`, `k_beta < 0`, `k_alpha > k_rho`.
    pub k_rho: f64,
    pub k_alpha: f64,
    pub k_beta: f64,
    /// Limits of the reference velocities (Table 3) \[m/s, rad/s\].
    pub v_max: f64,
    pub omega_max: f64,
    /// Wheel radius and half axle of (6) \[m\].
    pub r: f64,
    pub b: f64,
    /// Offset of the navigated point ahead of P along the heading \[m\]; `-d` is the axle
    /// midpoint.
    pub nav_offset: f64,
    /// Radius of the goal disc \[m\]: closer than this the navigator stops translating and
    /// turns to the reference heading (0: the polar law everywhere, the paper's letter).
    pub rho_goal: f64,
}

impl Default for NavigatorParams {
    /// The paper's gains (37), the limits of Table 3, Table 1's geometry, and the axle
    /// midpoint as the navigated point.
    fn default() -> Self {
        NavigatorParams {
            k_rho: 2.0,
            k_alpha: 5.0,
            k_beta: -1.0,
            v_max: 1.0,
            omega_max: 3.0,
            r: 0.025,
            b: 0.035,
            nav_offset: -0.005,
            rho_goal: RHO_GOAL,
        }
    }
}

/// The default goal disc, 1e-7 m. The PI loop follows the polar law cleanly down to about
/// this distance (it is there at 10.1 s; below, at a few 1e-8 m, alpha and beta begin to
/// wander, and at 3e-10 m the robot passes the goal), and it is below the 1.3e-7 m the PI
/// loop reaches in the experiment's 10 s, so the experiment does not change.
pub const RHO_GOAL: f64 = 1e-7;

/// What the navigator outputs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NavOutputs {
    /// Limited reference velocities (31)-(32) \[m/s, rad/s\].
    pub v_ref: f64,
    pub omega_ref: f64,
    /// Wheel references by (6) \[rad/s\].
    pub omega_r_ref: f64,
    pub omega_l_ref: f64,
    /// Polar errors (27)-(29) of the navigated point \[m, rad, rad\].
    pub rho: f64,
    pub alpha: f64,
    pub beta: f64,
}

impl NavOutputs {
    /// Whether every output is a finite number.
    pub fn is_finite(&self) -> bool {
        [
            self.v_ref,
            self.omega_ref,
            self.omega_r_ref,
            self.omega_l_ref,
            self.rho,
            self.alpha,
            self.beta,
        ]
        .iter()
        .all(|v| v.is_finite())
    }
}

/// `a` wrapped into (-pi, pi].
pub fn wrap_angle(a: f64) -> f64 {
    let r = a.rem_euclid(2.0 * PI);
    if r > PI { r - 2.0 * PI } else { r }
}

/// The error of the navigated point `(x_nav, y_nav)` with heading `phi` against the
/// reference posture: (x error, y error, distance, heading error wrapped to (-pi, pi]).
pub fn posture_error(
    (x_nav, y_nav, phi): (f64, f64, f64),
    (x_ref, y_ref, phi_ref): (f64, f64, f64),
) -> (f64, f64, f64, f64) {
    let (ex, ey) = (x_nav - x_ref, y_nav - y_ref);
    (ex, ey, ex.hypot(ey), wrap_angle(phi - phi_ref))
}

/// Refuses gains that violate the local-stability conditions (35), naming each violated
/// condition with the values.
pub fn check_gains(k_rho: f64, k_alpha: f64, k_beta: f64) -> Result<(), String> {
    // Named flags rather than negated comparisons; NaN fails every condition.
    let rho_ok = k_rho > 0.0;
    let beta_ok = k_beta < 0.0;
    let alpha_ok = k_alpha - k_rho > 0.0;
    let mut violated = Vec::new();
    if !rho_ok {
        violated.push(format!("k_rho > 0 (k_rho = {k_rho})"));
    }
    if !beta_ok {
        violated.push(format!("k_beta < 0 (k_beta = {k_beta})"));
    }
    if !alpha_ok {
        violated.push(format!(
            "k_alpha - k_rho > 0 (k_alpha = {k_alpha}, k_rho = {k_rho})"
        ));
    }
    if violated.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "the navigation gains violate the stability conditions (35): {} is required",
            violated.join(", ")
        ))
    }
}

/// The navigated point `(x + a cos phi, y + a sin phi)`, `a = nav_offset`.
pub fn navigated_point(robot: &Posture, nav_offset: f64) -> (f64, f64) {
    let (sin, cos) = libm::sincos(robot.phi);
    (robot.x + nav_offset * cos, robot.y + nav_offset * sin)
}

/// Polar errors (27)-(29) of the point `(x, y)` with heading `phi`, corrected:
/// `alpha = wrap(atan2(y_ref - y, x_ref - x) - phi)`, `beta = wrap(phi_ref - phi - alpha)`.
pub fn polar_errors(x: f64, y: f64, phi: f64, reference: &Posture) -> (f64, f64, f64) {
    let (dx, dy) = (reference.x - x, reference.y - y);
    let rho = libm::hypot(dx, dy);
    let alpha = wrap_angle(libm::atan2(dy, dx) - phi);
    let beta = wrap_angle(reference.phi - phi - alpha);
    (rho, alpha, beta)
}

/// One evaluation of the navigator: errors, the control law (31)-(32) with its limits,
/// and the wheel references (6).
///
/// Inside the goal disc, `rho < rho_goal`, where the bearing of the goal is undefined, the
/// reference heading takes its place: `alpha = wrap(phi_ref - phi)` and `beta = 0`, so
/// (32) becomes `omega_ref = k_alpha wrap(phi_ref - phi)` (the law's own gain on the
/// heading at a fixed goal, `d omega_ref / d phi = -k_alpha`), limited as outside, and
/// `v_ref = 0`. No memory is needed: the disc is left only by the reference moving away or
/// by the robot being pushed out; after `v_ref = 0` a PI wheel coasts (at `U_min = 0 V` it
/// cannot brake harder than its back-EMF) about `T2 v = T2 k_rho rho_goal = 0.28 rho_goal`
/// on towards the goal, and turning about a stopped wheel moves the midpoint by `b` times
/// the heading error, a few 1e-9 m in the experiment.
pub fn navigate(p: &NavigatorParams, robot: &Posture, reference: &Posture) -> NavOutputs {
    let (x, y) = navigated_point(robot, p.nav_offset);
    let (rho, mut alpha, mut beta) = polar_errors(x, y, robot.phi, reference);
    // max/min rather than clamp: clamp panics on a negative limit.
    let limit = |value: f64, bound: f64| value.max(-bound).min(bound);
    let v_ref = if rho < p.rho_goal {
        alpha = wrap_angle(reference.phi - robot.phi);
        beta = 0.0;
        0.0
    } else {
        limit(p.k_rho * rho, p.v_max)
    };
    let omega_ref = limit(p.k_alpha * alpha + p.k_beta * beta, p.omega_max);
    NavOutputs {
        v_ref,
        omega_ref,
        omega_r_ref: (v_ref + p.b * omega_ref) / p.r,
        omega_l_ref: (v_ref - p.b * omega_ref) / p.r,
        rho,
        alpha,
        beta,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn posture_error_wraps_the_heading() {
        let (ex, ey, d, eph) = posture_error(
            (1.0, 2.0, std::f64::consts::PI - 0.1),
            (1.3, 1.6, -std::f64::consts::PI + 0.1),
        );
        assert!((ex + 0.3).abs() < 1e-12 && (ey - 0.4).abs() < 1e-12);
        assert!((d - 0.5).abs() < 1e-12);
        assert!((eph + 0.2).abs() < 1e-12, "{eph}");
    }
    use std::f64::consts::FRAC_PI_4;

    #[test]
    fn wrapping_is_into_minus_pi_pi() {
        assert_eq!(wrap_angle(PI), PI);
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(0.0), 0.0);
        assert!((wrap_angle(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_angle(-0.5 * PI - 4.0 * PI) + 0.5 * PI).abs() < 1e-12);
        assert!((wrap_angle(1.5 * PI) + 0.5 * PI).abs() < 1e-15);
        for k in -50..50 {
            let w = wrap_angle(0.1 * k as f64);
            assert!(w > -PI && w <= PI);
            assert!(((0.1 * k as f64 - w) / (2.0 * PI)).fract().abs() < 1e-9);
        }
    }

    #[test]
    fn alpha_points_at_the_goal_from_any_side() {
        // The printed (28) with a one-argument arctangent and + pi gets this wrong.
        let goal = Posture {
            x: 1.0,
            y: 0.0,
            phi: 0.0,
        };
        let (rho, alpha, beta) = polar_errors(0.0, 0.0, 0.0, &goal);
        assert_eq!((rho, alpha, beta), (1.0, 0.0, 0.0));
        let (_, alpha, beta) = polar_errors(2.0, 0.0, 0.0, &goal);
        assert_eq!((alpha, beta), (PI, PI));
        let (_, alpha, _) = polar_errors(1.0, -1.0, 0.0, &goal);
        assert!((alpha - 0.5 * PI).abs() < 1e-15);
    }

    #[test]
    fn references_are_limited_and_turned_into_wheel_speeds() {
        let p = NavigatorParams::default();
        let robot = Posture::default();
        // Far ahead: v saturates at 1 m/s, no turning.
        let far = Posture {
            x: 5.0,
            y: 0.0,
            phi: 0.0,
        };
        let out = navigate(&p, &robot, &far);
        assert_eq!((out.v_ref, out.omega_ref), (1.0, 0.0));
        assert_eq!(out.omega_r_ref, 1.0 / 0.025);
        // Behind and to the left: omega saturates at +3 rad/s.
        let behind = Posture {
            x: -1.0,
            y: 0.1,
            phi: 0.0,
        };
        let out = navigate(&p, &robot, &behind);
        assert!(p.k_alpha * out.alpha + p.k_beta * out.beta > 3.0);
        assert_eq!(out.omega_ref, 3.0);
        assert!((out.omega_r_ref - (out.v_ref + 0.035 * 3.0) / 0.025).abs() < 1e-12);
        assert!((out.omega_l_ref - (out.v_ref - 0.035 * 3.0) / 0.025).abs() < 1e-12);
        // (4)-(5) invert (6).
        let v = 0.025 / 2.0 * (out.omega_r_ref + out.omega_l_ref);
        let w = 0.025 / (2.0 * 0.035) * (out.omega_r_ref - out.omega_l_ref);
        assert!((v - out.v_ref).abs() < 1e-12 && (w - 3.0).abs() < 1e-12);
        // Unsaturated, small errors: exactly (31)-(32).
        let near = Posture {
            x: 0.1,
            y: 0.01,
            phi: 0.05,
        };
        let p0 = NavigatorParams {
            nav_offset: 0.0,
            ..p
        };
        let out = navigate(&p0, &robot, &near);
        assert!((out.v_ref - 2.0 * out.rho).abs() < 1e-15);
        assert!((out.omega_ref - (5.0 * out.alpha - out.beta)).abs() < 1e-15);
    }

    #[test]
    fn navigated_point_is_offset_along_the_heading() {
        let robot = Posture {
            x: 1.0,
            y: 2.0,
            phi: 0.5 * PI,
        };
        let (x, y) = navigated_point(&robot, -0.005);
        assert!((x - 1.0).abs() < 1e-15 && (y - 1.995).abs() < 1e-15);
    }

    #[test]
    fn gains_violating_35_are_refused() {
        assert!(check_gains(2.0, 5.0, -1.0).is_ok());
        let e = check_gains(2.0, 5.0, 1.0).unwrap_err();
        assert!(e.contains("(35)") && e.contains("k_beta < 0") && e.contains("k_beta = 1"));
        assert!(!e.contains("k_rho > 0"));
        let e = check_gains(0.0, 5.0, -1.0).unwrap_err();
        assert!(e.contains("k_rho > 0 (k_rho = 0)"), "{e}");
        let e = check_gains(2.0, 2.0, -1.0).unwrap_err();
        assert!(
            e.contains("k_alpha - k_rho > 0 (k_alpha = 2, k_rho = 2)"),
            "{e}"
        );
        let e = check_gains(-1.0, -2.0, 0.5).unwrap_err();
        assert_eq!(
            e.matches(" > 0").count() + e.matches(" < 0").count(),
            3,
            "{e}"
        );
        assert!(check_gains(f64::NAN, 5.0, -1.0).is_err());
    }

    /// The navigator at `ts` on the exact unicycle kinematics of the axle midpoint (zero-
    /// order hold, arcs), fed with P = midpoint + d ahead as the robot FMU reports it.
    /// Returns (time, outputs) at each sample.
    fn kinematic_loop(nav_offset: f64, seconds: f64) -> Vec<(f64, NavOutputs)> {
        let d = 0.005;
        let ts = 0.01;
        let p = NavigatorParams {
            nav_offset,
            ..NavigatorParams::default()
        };
        let goal = Posture {
            x: 1.0607,
            y: 1.0607,
            phi: FRAC_PI_4,
        };
        // The experiment's start [0.5 0 pi] for the axle midpoint.
        let (mut xm, mut ym, mut phi) = (0.5, 0.0, PI);
        let mut trace = Vec::new();
        for k in 0..(seconds / ts).round() as usize {
            let robot = Posture {
                x: xm + d * phi.cos(),
                y: ym + d * phi.sin(),
                phi,
            };
            let out = navigate(&p, &robot, &goal);
            trace.push((k as f64 * ts, out));
            // Chord of the arc: length v ts sinc(omega ts / 2) at phi + omega ts / 2.
            let half = 0.5 * out.omega_ref * ts;
            let sinc = if half.abs() < 1e-8 {
                1.0
            } else {
                half.sin() / half
            };
            let chord = out.v_ref * ts * sinc;
            xm += chord * (phi + half).cos();
            ym += chord * (phi + half).sin();
            phi += out.omega_ref * ts;
        }
        trace
    }

    fn sign_flips(trace: &[(f64, NavOutputs)], from: f64) -> usize {
        let alphas: Vec<f64> = trace
            .iter()
            .filter(|(t, _)| *t >= from)
            .map(|(_, o)| o.alpha)
            .collect();
        alphas.windows(2).filter(|w| w[0] * w[1] < 0.0).count()
    }

    #[test]
    fn kinematic_closed_loop_converges_without_chatter() {
        let trace = kinematic_loop(-0.005, 10.0);
        let last = trace.last().unwrap().1;
        assert!(last.rho < 1e-3, "rho = {}", last.rho);
        assert!(
            last.alpha.abs() < 1e-2 && last.beta.abs() < 1e-2,
            "{last:?}"
        );
        assert_eq!(sign_flips(&trace, 7.0), 0, "alpha chatters");
        // The robot turned around: it started facing away (|alpha| > pi/2).
        assert!(trace[0].1.alpha.abs() > 0.5 * PI);
        assert!(
            trace
                .iter()
                .all(|(_, o)| o.v_ref <= 1.0 && o.omega_ref.abs() <= 3.0)
        );
    }

    #[test]
    fn at_the_goal_it_stops_and_turns_to_the_reference_heading() {
        let p = NavigatorParams::default();
        let goal = Posture {
            x: 1.0,
            y: 2.0,
            phi: FRAC_PI_4,
        };
        // The axle midpoint on the goal, or 1e-12 m off it in any direction, heading off by
        // 1e-3 rad: alpha is the heading error, not the bearing of the rounding (+-pi).
        for k in 0..16 {
            let a = k as f64 * PI / 8.0;
            for off in [0.0, 1e-12, 0.9e-7] {
                let phi = FRAC_PI_4 - 1e-3;
                let robot = Posture {
                    x: 1.0 + off * a.cos() + 0.005 * phi.cos(),
                    y: 2.0 + off * a.sin() + 0.005 * phi.sin(),
                    phi,
                };
                let out = navigate(&p, &robot, &goal);
                assert!(out.rho < p.rho_goal, "{out:?}");
                assert_eq!((out.v_ref, out.beta), (0.0, 0.0));
                assert!((out.alpha - 1e-3).abs() < 1e-12, "{out:?}");
                assert!((out.omega_ref - 5e-3).abs() < 1e-11, "{out:?}");
                assert!((out.omega_r_ref + out.omega_l_ref).abs() < 1e-15);
            }
        }
        // Limited like (32), and the wrap keeps alpha in (-pi, pi] at any winding of phi.
        let robot = Posture {
            x: 1.0 + 0.005 * (-1.0_f64).cos(),
            y: 2.0 + 0.005 * (-1.0_f64).sin(),
            phi: -1.0 - 40.0 * PI,
        };
        let out = navigate(&p, &robot, &goal);
        assert!((out.alpha - (FRAC_PI_4 + 1.0)).abs() < 1e-12, "{out:?}");
        assert_eq!(out.omega_ref, 3.0);
        // Outside the disc the polar law as before; rho_goal = 0 is the law everywhere.
        let robot = Posture {
            x: 1.0 - 2e-7 + 0.005 * FRAC_PI_4.cos(),
            y: 2.0 + 0.005 * FRAC_PI_4.sin(),
            phi: FRAC_PI_4,
        };
        let out = navigate(&p, &robot, &goal);
        assert!(out.rho > p.rho_goal && out.v_ref > 0.0, "{out:?}");
        // The paper's law on the goal: alpha = atan2(0, 0) - phi, and (32) turns the robot
        // away from phi_ref.
        let paper = NavigatorParams {
            rho_goal: 0.0,
            nav_offset: 0.0,
            ..p
        };
        let on_goal = Posture {
            x: 1.0,
            y: 2.0,
            phi: 0.0,
        };
        let out = navigate(&paper, &on_goal, &goal);
        assert_eq!((out.rho, out.alpha, out.beta), (0.0, 0.0, FRAC_PI_4));
        assert_eq!(out.omega_ref, -FRAC_PI_4);
    }

    /// The kinematic loop of the test above, on past the point where the PI loop passed
    /// its goal: it stays in the disc with the heading settled.
    #[test]
    fn the_kinematic_loop_stays_on_its_goal() {
        let trace = kinematic_loop(-0.005, 60.0);
        let p = NavigatorParams::default();
        let settled: Vec<_> = trace.iter().filter(|(t, _)| *t >= 20.0).collect();
        assert!(
            settled
                .iter()
                .all(|(_, o)| o.rho < p.rho_goal && o.v_ref == 0.0)
        );
        let last = trace.last().unwrap().1;
        assert!(last.alpha.abs() < 1e-12 && last.beta == 0.0, "{last:?}");
    }

    #[test]
    fn steering_the_centre_of_gravity_chatters() {
        // Why nav_offset defaults to -d: with P itself, (30) does not hold near the goal.
        // (It chatters at 1e-5 m, far outside the goal disc.)
        let trace = kinematic_loop(0.0, 10.0);
        assert!(sign_flips(&trace, 7.0) > 10);
    }
}
