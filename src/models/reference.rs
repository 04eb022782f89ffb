//! The reference posture of the experiment (Section 5): a point that moves from
//! `(x_start, y_start)` along a line (or a circle) for `duration` seconds and then stops,
//! keeping its heading. It is a function of time, not a sampled signal.

use serde::{Deserialize, Serialize};

use crate::models::navigator::Posture;

/// The Integer parameter `shape`: 1 = line, 2 = circle.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum Shape {
    Line,
    Circle,
}

impl Shape {
    pub fn from_code(code: i32) -> Option<Self> {
        match code {
            1 => Some(Shape::Line),
            2 => Some(Shape::Circle),
            _ => None,
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReferenceParams {
    pub shape: Shape,
    /// Start point \[m\] and initial heading \[rad\].
    pub x_start: f64,
    pub y_start: f64,
    pub heading: f64,
    /// Speed along the line \[m/s\].
    pub speed: f64,
    /// Time the point moves; afterwards it stands still \[s\].
    pub duration: f64,
    /// Circle radius \[m\].
    pub radius: f64,
    /// Turn rate on the circle \[rad/s\]; positive turns left (counter-clockwise).
    pub angular_speed: f64,
}

impl Default for ReferenceParams {
    /// The experiment: from the origin at pi/4, 0.5 m/s for 3 s (1.5 m); a circle of
    /// 0.5 m at 1 rad/s when `shape` is 2.
    fn default() -> Self {
        ReferenceParams {
            shape: Shape::Line,
            x_start: 0.0,
            y_start: 0.0,
            heading: std::f64::consts::FRAC_PI_4,
            speed: 0.5,
            duration: 3.0,
            radius: 0.5,
            angular_speed: 1.0,
        }
    }
}

impl ReferenceParams {
    /// Centre of the circle: the start point lies on it with `heading` as the tangent, so
    /// the centre is `radius` to the left of the start (to the right when turning right).
    pub fn circle_centre(&self) -> (f64, f64) {
        let side = if self.angular_speed < 0.0 { -1.0 } else { 1.0 };
        let (sin, cos) = libm::sincos(self.heading);
        (
            self.x_start - side * self.radius * sin,
            self.y_start + side * self.radius * cos,
        )
    }

    /// The reference posture `elapsed` seconds after the start. The heading of the circle
    /// is not wrapped, so it is continuous (the navigator wraps its errors).
    pub fn posture_at(&self, elapsed: f64) -> Posture {
        let tau = elapsed.clamp(0.0, self.duration.max(0.0));
        match self.shape {
            Shape::Line => {
                let (sin, cos) = libm::sincos(self.heading);
                Posture {
                    x: self.x_start + self.speed * tau * cos,
                    y: self.y_start + self.speed * tau * sin,
                    phi: self.heading,
                }
            }
            Shape::Circle => {
                let side = if self.angular_speed < 0.0 { -1.0 } else { 1.0 };
                let theta = self.heading + self.angular_speed * tau;
                let (xc, yc) = self.circle_centre();
                Posture {
                    x: xc + side * self.radius * libm::sin(theta),
                    y: yc - side * self.radius * libm::cos(theta),
                    phi: theta,
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::models::navigator::wrap_angle;
    use std::f64::consts::{FRAC_PI_2, FRAC_PI_4};

    #[test]
    fn line_of_the_experiment() {
        let p = ReferenceParams::default();
        let at = |t| p.posture_at(t);
        assert_eq!(at(0.0), Posture::default().with_phi(FRAC_PI_4));
        let q = at(1.0);
        assert!((q.x - 0.353_553_390_6).abs() < 1e-9 && (q.y - q.x).abs() < 1e-15);
        // 1.5 m after 3 s, then it stays with its heading.
        let end = at(3.0);
        assert!((end.x.hypot(end.y) - 1.5).abs() < 1e-12);
        assert!((end.x - 1.0607).abs() < 1e-4);
        assert_eq!(at(3.5), end);
        assert_eq!(at(100.0), end);
        assert_eq!(at(100.0).phi, FRAC_PI_4);
    }

    #[test]
    fn circle_starts_tangent_and_stops() {
        for w in [1.0, -2.0] {
            let p = ReferenceParams {
                shape: Shape::Circle,
                heading: 0.3,
                x_start: 1.0,
                y_start: -1.0,
                radius: 0.4,
                angular_speed: w,
                duration: 1.0,
                ..ReferenceParams::default()
            };
            let start = p.posture_at(0.0);
            assert!((start.x - 1.0).abs() < 1e-15 && (start.y + 1.0).abs() < 1e-15);
            let (xc, yc) = p.circle_centre();
            // On the circle, moving along the heading at radius |w|.
            for t in [0.0, 0.3, 0.7, 1.0] {
                let q = p.posture_at(t);
                assert!(((q.x - xc).hypot(q.y - yc) - 0.4).abs() < 1e-12);
                let dt = 1e-7;
                let q2 = p.posture_at(t + dt).with_phi(0.0);
                let (vx, vy) = ((q2.x - q.x) / dt, (q2.y - q.y) / dt);
                if t < 1.0 {
                    assert!((vx.hypot(vy) - 0.4 * w.abs()).abs() < 1e-5);
                    assert!(wrap_angle(vy.atan2(vx) - q.phi).abs() < 1e-5);
                }
            }
            assert_eq!(p.posture_at(5.0), p.posture_at(1.0));
        }
        // A quarter turn left from heading 0 at the origin ends at (r, r) heading pi/2.
        let p = ReferenceParams {
            shape: Shape::Circle,
            heading: 0.0,
            radius: 1.0,
            angular_speed: FRAC_PI_2,
            duration: 1.0,
            ..ReferenceParams::default()
        };
        let q = p.posture_at(2.0);
        assert!((q.x - 1.0).abs() < 1e-15 && (q.y - 1.0).abs() < 1e-15);
        assert_eq!(q.phi, FRAC_PI_2);
    }

    impl Posture {
        fn with_phi(self, phi: f64) -> Posture {
            Posture { phi, ..self }
        }
    }
}
