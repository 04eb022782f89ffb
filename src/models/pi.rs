//! The PI wheel-speed controller of eqs. (21)-(22) and its pole-placement design.
//!
//! The design places the closed-loop poles of the PI with the first-order approximation
//! `Z / (T2 s + 1)` of the wheel (eq. 20 without the electrical time constant T1, which
//! is 6000 times smaller). The discrete controller is the velocity form (22), whose
//! memory is the previous output: storing the *saturated* output there is the anti-windup.

use serde::{Deserialize, Serialize};

use crate::models::drive::TransferFunction;

/// Gains of the continuous PI (21): `u = r0 e + r_-1 integral(e)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct PiGains {
    /// Proportional gain r0 \[V s/rad\].
    pub r0: f64,
    /// Integral gain r_-1 \[V/rad\].
    pub r_1: f64,
}

/// PI gains that place the closed-loop poles at `pole_re +- j pole_im`.
///
/// With `G(s) = Z / (T2 s + 1)` and `C(s) = r0 + r_-1 / s` the closed-loop characteristic
/// polynomial is `T2 s^2 + (1 + Z r0) s + Z r_-1`; matching it to
/// `T2 (s - p1)(s - p2) = T2 (s^2 - 2 Re(p) s + |p|^2)` gives
/// `r0 = (-2 Re(p) T2 - 1) / Z` and `r_-1 = |p|^2 T2 / Z`.
///
/// At Table 2's poles `-15 +- 15j` and the plant (36) this is `r0 = (30 T2 - 1) / Z =
/// 0.1499` and `r_-1 = 450 T2 / Z = 2.955` (published: 2.9529, 0.07 % away). The published
/// `r0 = 0.1598` does not follow from this design, nor from the second-order plant with
/// its third pole left free (0.14985); 0.1498/0.1499 does, so the published value is
/// almost certainly a one-digit typo for 0.1498. A non-finite or non-positive `Z` or `T2` gives
/// non-finite gains, which the FMU refuses.
pub fn pole_placement(tf: &TransferFunction, pole_re: f64, pole_im: f64) -> PiGains {
    let modulus_sq = pole_re * pole_re + pole_im * pole_im;
    PiGains {
        r0: (-2.0 * pole_re * tf.t2 - 1.0) / tf.z,
        r_1: modulus_sq * tf.t2 / tf.z,
    }
}

/// How the integral of (21) becomes the difference equation (22).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Discretization {
    /// Backward rectangle: `q0 = r0 + r_-1 dt`, `q1 = -r0` (the paper's form).
    #[default]
    BackwardRectangle,
    /// Tustin (trapezoid): `q0 = r0 + r_-1 dt / 2`, `q1 = -r0 + r_-1 dt / 2`.
    Tustin,
}

impl Discretization {
    /// The FMU's Integer parameter: 1 = backward rectangle, 2 = Tustin.
    pub fn from_code(code: i32) -> Option<Self> {
        match code {
            1 => Some(Discretization::BackwardRectangle),
            2 => Some(Discretization::Tustin),
            _ => None,
        }
    }
}

/// Gains of the discrete PI (22): `u(k) = u(k-1) + q0 e(k) + q1 e(k-1)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct DiscreteGains {
    pub q0: f64,
    pub q1: f64,
}

/// The discrete gains of `gains` at sample period `dt`.
pub fn discretize(gains: &PiGains, dt: f64, method: Discretization) -> DiscreteGains {
    match method {
        Discretization::BackwardRectangle => DiscreteGains {
            q0: gains.r0 + gains.r_1 * dt,
            q1: -gains.r0,
        },
        Discretization::Tustin => DiscreteGains {
            q0: gains.r0 + 0.5 * gains.r_1 * dt,
            q1: -gains.r0 + 0.5 * gains.r_1 * dt,
        },
    }
}

/// The discrete PI (22) with output limits; its memory is `u(k-1)` (saturated) and `e(k-1)`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PiController {
    pub gains: DiscreteGains,
    /// Output limits \[V\] (Table 3: 0 and 4 V).
    pub u_min: f64,
    pub u_max: f64,
    u_prev: f64,
    e_prev: f64,
}

impl PiController {
    /// A controller at rest: `u(-1) = e(-1) = 0`.
    pub fn new(gains: DiscreteGains, u_min: f64, u_max: f64) -> Self {
        PiController {
            gains,
            u_min,
            u_max,
            u_prev: 0.0,
            e_prev: 0.0,
        }
    }

    /// `u(k)` for the error `e(k)`, saturated, without changing the memory: what the
    /// controller would output if it sampled now.
    pub fn output(&self, e: f64) -> f64 {
        let u = self.u_prev + self.gains.q0 * e + self.gains.q1 * self.e_prev;
        // max/min rather than clamp: clamp panics on inverted bounds.
        u.max(self.u_min).min(self.u_max)
    }

    /// Takes the sample: computes `u(k)` and commits it (saturated) and `e(k)` as the
    /// memory of the next sample.
    pub fn update(&mut self, e: f64) -> f64 {
        let u = self.output(e);
        self.u_prev = u;
        self.e_prev = e;
        u
    }

    /// `(u(k-1), e(k-1))`.
    pub fn memory(&self) -> (f64, f64) {
        (self.u_prev, self.e_prev)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::drive::{DriveParams, wheel_transfer_function};
    use crate::models::wheel::{WheelInputs, WheelParams, WheelPlant, WheelState};

    const DT: f64 = 0.002;

    fn design() -> (TransferFunction, PiGains) {
        let p = WheelParams::default();
        let tf = wheel_transfer_function(&p.drive, p.j_e);
        (tf, pole_placement(&tf, -15.0, 15.0))
    }

    #[test]
    fn gains_match_table_2() {
        let (_, g) = design();
        let rel = (g.r_1 - 2.9529) / 2.9529;
        assert!(
            rel.abs() < 1e-3,
            "r_-1 = {} is {:.3} % off",
            g.r_1,
            100.0 * rel
        );
        // 0.1499 from the design; the published 0.1598 is a typo for 0.1498.
        assert!((g.r0 - 0.1499).abs() < 1e-4, "r0 = {}", g.r0);
        assert!((g.r0 - 0.1598).abs() > 0.009);
        // The published plant (36) gives the same to four digits.
        let published = TransferFunction {
            z: 21.23,
            t1: 2.3216e-5,
            t2: 0.1394,
        };
        let g36 = pole_placement(&published, -15.0, 15.0);
        assert!((g36.r0 - 0.14988).abs() < 1e-5 && (g36.r_1 - 2.95478).abs() < 1e-5);
    }

    #[test]
    fn design_places_the_poles_of_the_first_order_loop() {
        let tf = wheel_transfer_function(&DriveParams::default(), 1e-4);
        for (re, im) in [(-15.0, 15.0), (-40.0, 5.0), (-8.0, 0.0)] {
            let g = pole_placement(&tf, re, im);
            // T2 p^2 + (1 + Z r0) p + Z r_-1 at p = re + j im, in complex arithmetic.
            let (p2_re, p2_im) = (re * re - im * im, 2.0 * re * im);
            let a1 = 1.0 + tf.z * g.r0;
            let value_re = tf.t2 * p2_re + a1 * re + tf.z * g.r_1;
            let value_im = tf.t2 * p2_im + a1 * im;
            let scale = tf.t2 * (re * re + im * im);
            assert!(value_re.abs() < 1e-12 * scale && value_im.abs() < 1e-12 * scale);
        }
    }

    #[test]
    fn discretizations() {
        let g = PiGains { r0: 0.15, r_1: 3.0 };
        let b = discretize(&g, DT, Discretization::BackwardRectangle);
        assert_eq!((b.q0, b.q1), (0.15 + 3.0 * DT, -0.15));
        let t = discretize(&g, DT, Discretization::Tustin);
        assert_eq!((t.q0, t.q1), (0.15 + 1.5 * DT, -0.15 + 1.5 * DT));
        // Both integrate a constant error at r_-1 per second after the first sample.
        assert!((b.q0 + b.q1 - 3.0 * DT).abs() < 1e-15);
        assert!((t.q0 + t.q1 - 3.0 * DT).abs() < 1e-15);
        assert_eq!(
            Discretization::from_code(1),
            Some(Discretization::default())
        );
        assert_eq!(Discretization::from_code(2), Some(Discretization::Tustin));
        assert_eq!(Discretization::from_code(3), None);
    }

    /// Peak of the continuous design's step response: poles `-s +- j s` (zeta = 0.707)
    /// and the PI's zero, `y = 1 - e^{-s t} (cos s t + (s - b1)/s sin s t)`,
    /// `b1 = Z r0 / T2`. The zero at `-r_-1/r0 = -19.7` raises the overshoot from the
    /// 4.3 % of the poles alone to about 12 %.
    fn continuous_peak(tf: &TransferFunction, g: &PiGains, s: f64) -> f64 {
        let b1 = tf.z * g.r0 / tf.t2;
        (1..20_000)
            .map(|n| {
                let t = n as f64 * 1e-5;
                let (sin, cos) = (s * t).sin_cos();
                1.0 - (-s * t).exp() * (cos + (s - b1) / s * sin)
            })
            .fold(f64::MIN, f64::max)
    }

    /// Discrete PI with the full wheel plant (both time constants, driver limits), held
    /// over each period; returns the wheel speeds after each period and the outputs.
    fn closed_loop(
        q: DiscreteGains,
        u_max: f64,
        reference: impl Fn(f64) -> f64,
        periods: usize,
        anti_windup: bool,
    ) -> (Vec<f64>, Vec<f64>) {
        let mut pi = PiController::new(q, 0.0, u_max);
        let mut plant = WheelPlant::new(WheelParams::default(), WheelState::default());
        let (mut omegas, mut us) = (Vec::new(), Vec::new());
        let mut windup_integral = 0.0;
        for k in 0..periods {
            let e = reference(k as f64 * DT) - plant.state.omega;
            let u = if anti_windup {
                pi.update(e)
            } else {
                // The same law remembering the unsaturated output: the integral winds up.
                let (_, e_prev) = pi.memory();
                windup_integral += q.q0 * e + q.q1 * e_prev;
                pi.e_prev = e;
                windup_integral.max(0.0).min(u_max)
            };
            plant.step(&WheelInputs { u, tau_z: 0.0 }, DT).unwrap();
            omegas.push(plant.state.omega);
            us.push(u);
        }
        (omegas, us)
    }

    #[test]
    fn step_overshoot_matches_the_design_and_no_steady_state_error() {
        let (tf, g) = design();
        let predicted = continuous_peak(&tf, &g, 15.0) - 1.0;
        assert!((0.11..0.13).contains(&predicted), "{predicted}");
        // 5 rad/s keeps the loop linear: below 0.4 A and far from the 4 V limit.
        let w = 5.0;
        for method in [Discretization::BackwardRectangle, Discretization::Tustin] {
            let (omegas, us) = closed_loop(discretize(&g, DT, method), 4.0, |_| w, 1500, true);
            let overshoot = omegas.iter().copied().fold(f64::MIN, f64::max) / w - 1.0;
            assert!(
                (overshoot - predicted).abs() < 0.02,
                "{method:?}: overshoot {overshoot:.4}, continuous design {predicted:.4}"
            );
            let last = *omegas.last().unwrap();
            assert!((last - w).abs() < 1e-6 * w, "steady state {last}");
            assert!(us.iter().all(|u| (0.0..4.0).contains(u)));
        }
    }

    #[test]
    fn anti_windup_keeps_limits_and_recovers() {
        let (_, g) = design();
        let q = discretize(&g, DT, Discretization::BackwardRectangle);
        // 120 rad/s needs 5.7 V: saturated for 1 s, then 40 rad/s.
        let reference = |t: f64| if t < 1.0 { 120.0 } else { 40.0 };
        let periods = 1500;
        let settle = |omegas: &[f64]| {
            // Last time after the change at which omega is outside 40 +- 2 %.
            (500..periods)
                .rev()
                .find(|&k| (omegas[k] - 40.0).abs() > 0.8)
                .map_or(0.0, |k| (k + 1) as f64 * DT - 1.0)
        };
        let (omegas, us) = closed_loop(q, 4.0, reference, periods, true);
        assert!(us.iter().all(|u| (0.0..=4.0).contains(u)));
        assert!(us[..500].iter().filter(|&&u| u == 4.0).count() > 400);
        let undershoot = omegas[500..].iter().copied().fold(f64::MAX, f64::min);
        // Coasting down at 0 V, it dips below 40 by about as much as a step overshoots.
        assert!(undershoot > 36.0, "undershoot to {undershoot}");
        let with = settle(&omegas);
        // Without anti-windup the wound-up integral holds 4 V long after the change.
        let (omegas_windup, _) = closed_loop(q, 4.0, reference, periods, false);
        let without = settle(&omegas_windup);
        assert!(with < 0.4, "settles {with} s after the change");
        assert!(
            without > 3.0 * with,
            "{without} s without anti-windup, {with} s with"
        );
    }
}
