//! `LineReference.fmu`: the reference posture of the experiment (Section 5), a point moving
//! along a line (or a circle) for a while and then standing still.

use serde::{Deserialize, Serialize};

use crate::fmi2::model::{
    DefaultExperiment, EventUpdate, Log, Model, ModelInfo, Start, StepError, Variability::*,
    Variable,
};
use crate::models::navigator::Posture;
use crate::models::reference::{ReferenceParams, Shape};

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct LineReference {
    pub shape: i32,
    pub x_start: f64,
    pub y_start: f64,
    pub heading: f64,
    pub speed: f64,
    pub duration: f64,
    pub radius: f64,
    pub angular_speed: f64,
    pub out: Posture,
    pub x_centre: f64,
    pub y_centre: f64,
    /// Time since the start of the experiment (0 until initialization is left).
    pub elapsed: f64,
    /// The start time, from leaving Initialization Mode on.
    pub start: Option<f64>,
}

/// Value references, named: the one place their numbers are written. Outputs 10..,
/// parameters 100.., calculated parameters 150...
mod vr {
    pub const X_REF: u32 = 10;
    pub const Y_REF: u32 = 11;
    pub const PHI_REF: u32 = 12;
    pub const SHAPE: u32 = 100;
    pub const X_START: u32 = 101;
    pub const Y_START: u32 = 102;
    pub const HEADING: u32 = 103;
    pub const SPEED: u32 = 104;
    pub const DURATION: u32 = 105;
    pub const RADIUS: u32 = 106;
    pub const ANGULAR_SPEED: u32 = 107;
    pub const X_CENTRE: u32 = 150;
    pub const Y_CENTRE: u32 = 151;
}

/// The circle's centre, from the start posture and the circle's shape.
const CENTRE_DEPS: &[u32] = &[
    vr::X_START,
    vr::Y_START,
    vr::HEADING,
    vr::RADIUS,
    vr::ANGULAR_SPEED,
];

/// The reference result's experiment: no inputs; 9 s of the default experiment's 10 (at
/// most 1000 rows).
pub const EXPERIMENT: super::Experiment = super::Experiment {
    stop_time: 9.0,
    times: &[],
    inputs: &[],
    about: "<p>No inputs: the generator runs on its own, from its parameters' start \
        values.</p>\
        <p>What to expect: the line of Section 5: <code>x_ref</code> and \
        <code>y_ref</code> grow linearly from the origin at 0.5 m/s along pi/4 for 3 s, \
        to (1.0607, 1.0607) m, and then hold; <code>phi_ref</code> is pi/4 throughout.</p>",
};

const DOCUMENTATION: &str = r#"
<h2>Model</h2>
<p>The reference posture [x_ref y_ref phi_ref] of the experiment: from (x_start, y_start)
with heading <i>heading</i>, it moves for <i>duration</i> seconds after the start time
and then stands still, keeping its heading. shape = 1 (default) is the line of Section 5:
0.5 m/s at pi/4 from the origin for 3 s, i.e. 1.5 m to (1.0607, 1.0607). shape = 2 is a
circle through the start point, tangent to the heading, of the given radius, turning at
angular_speed (positive: to the left); its centre is reported as x_centre, y_centre and
its heading phi_ref is not wrapped.</p>
<p>The outputs are functions of time, not sampled: any communication step gives the
exact values at the communication points.</p>
"#;

impl LineReference {
    fn params(&self) -> ReferenceParams {
        ReferenceParams {
            shape: Shape::from_code(self.shape).unwrap_or(Shape::Line),
            x_start: self.x_start,
            y_start: self.y_start,
            heading: self.heading,
            speed: self.speed,
            duration: self.duration,
            radius: self.radius,
            angular_speed: self.angular_speed,
        }
    }
}

impl Model for LineReference {
    fn info() -> ModelInfo {
        ModelInfo::of_project(
            "LineReference",
            "Reference posture moving along a line (or a circle) and then \
                          stopping, Section 5",
            DefaultExperiment::from_zero(10.0, 0.01),
            DOCUMENTATION,
        )
    }

    fn variables() -> Vec<Variable<Self>> {
        type M = LineReference;
        vec![
            Variable::real("x_ref", vr::X_REF, |m: &mut M| &mut m.out.x)
                .output()
                .unit("m")
                .initial_deps(&[vr::X_START])
                .describe("Reference position x, eq. (27)"),
            Variable::real("y_ref", vr::Y_REF, |m: &mut M| &mut m.out.y)
                .output()
                .unit("m")
                .initial_deps(&[vr::Y_START])
                .describe("Reference position y, eq. (27)"),
            Variable::real("phi_ref", vr::PHI_REF, |m: &mut M| &mut m.out.phi)
                .output()
                .unit("rad")
                .display_unit("deg")
                .initial_deps(&[vr::HEADING])
                .describe("Reference heading, eq. (29)"),
            Variable::integer("shape", vr::SHAPE, |m: &mut M| &mut m.shape)
                .parameter(Fixed, Start::Integer(1))
                .min(1.0)
                .max(2.0)
                .describe("1: line (Section 5), 2: circle"),
            Variable::real("x_start", vr::X_START, |m: &mut M| &mut m.x_start)
                .parameter(Fixed, Start::Real(0.0))
                .unit("m")
                .describe("Start point x (Section 5: 0)"),
            Variable::real("y_start", vr::Y_START, |m: &mut M| &mut m.y_start)
                .parameter(Fixed, Start::Real(0.0))
                .unit("m")
                .describe("Start point y (Section 5: 0)"),
            Variable::real("heading", vr::HEADING, |m: &mut M| &mut m.heading)
                .parameter(Fixed, Start::Real(std::f64::consts::FRAC_PI_4))
                .unit("rad")
                .display_unit("deg")
                .describe("Heading at the start, kept on the line (Section 5: pi/4)"),
            Variable::real("speed", vr::SPEED, |m: &mut M| &mut m.speed)
                .parameter(Fixed, Start::Real(0.5))
                .unit("m/s")
                .describe("Speed along the line (Section 5: 0.5 m/s)"),
            Variable::real("duration", vr::DURATION, |m: &mut M| &mut m.duration)
                .parameter(Fixed, Start::Real(3.0))
                .unit("s")
                .min(0.0)
                .describe("Time it moves before it stops (Section 5: 3 s)"),
            Variable::real("radius", vr::RADIUS, |m: &mut M| &mut m.radius)
                .parameter(Fixed, Start::Real(0.5))
                .unit("m")
                .min(0.0)
                .describe("Circle radius (shape 2)"),
            Variable::real("angular_speed", vr::ANGULAR_SPEED, |m: &mut M| {
                &mut m.angular_speed
            })
            .parameter(Fixed, Start::Real(1.0))
            .unit("rad/s")
            .display_unit("deg/s")
            .describe("Turn rate on the circle, positive to the left (shape 2)"),
            Variable::real("x_centre", vr::X_CENTRE, |m: &mut M| &mut m.x_centre)
                .calculated_parameter(Fixed)
                .unit("m")
                .initial_deps(CENTRE_DEPS)
                .describe("Circle centre x (shape 2)"),
            Variable::real("y_centre", vr::Y_CENTRE, |m: &mut M| &mut m.y_centre)
                .calculated_parameter(Fixed)
                .unit("m")
                .initial_deps(CENTRE_DEPS)
                .describe("Circle centre y (shape 2)"),
        ]
    }

    fn check_parameters(&self) -> Result<(), String> {
        if Shape::from_code(self.shape).is_none() {
            return Err(format!(
                "shape = {} must be 1 (line) or 2 (circle)",
                self.shape
            ));
        }
        Ok(())
    }

    fn exit_initialization(&mut self, start: f64, _log: &mut dyn Log) -> Result<(), String> {
        self.start = Some(start);
        self.elapsed = 0.0;
        Ok(())
    }

    fn calculate(&mut self) {
        let p = self.params();
        (self.x_centre, self.y_centre) = p.circle_centre();
        self.out = p.posture_at(self.elapsed);
    }

    fn do_step(&mut self, t: f64, h: f64, _log: &mut dyn Log) -> Result<(), StepError> {
        let start = self
            .start
            .ok_or_else(|| StepError::Error("the reference is not initialized".into()))?;
        self.elapsed = t + h - start;
        Ok(())
    }

    /// Model exchange: the outputs are functions of the time set.
    fn set_time(&mut self, t: f64, _log: &mut dyn Log) -> Result<(), String> {
        let start = self.start.ok_or("the reference is not initialized")?;
        self.elapsed = t - start;
        Ok(())
    }

    /// The time event where the reference stops (its velocity jumps to zero).
    fn update_discrete_states(
        &mut self,
        t: f64,
        _log: &mut dyn Log,
    ) -> Result<EventUpdate, String> {
        let stop = self.start.map(|start| start + self.duration);
        Ok(EventUpdate {
            next_event_time: stop.filter(|&stop| stop > t + 1e-9 * t.abs().max(1.0)),
            ..EventUpdate::default()
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fmu_models::testing::InProcess;

    /// The line of the experiment: 0.5 m/s at pi/4 from the origin for 3 s, then still.
    #[test]
    fn follows_the_line_then_stands_still() {
        let mut fmu = InProcess::<LineReference>::initialized("line_reference", &[]);
        let p = ReferenceParams::default();
        let h = 0.01;
        // The reference's time is the end of the last step, t + h.
        let mut elapsed = 0.0;
        for k in 0..400 {
            let t = k as f64 * h;
            let expected = p.posture_at(elapsed);
            assert_eq!(
                [fmu.get("x_ref"), fmu.get("y_ref"), fmu.get("phi_ref")],
                [expected.x, expected.y, expected.phi],
                "k = {k}"
            );
            fmu.step(t, h);
            elapsed = t + h;
        }
        let end = 1.5 * std::f64::consts::FRAC_1_SQRT_2;
        assert!((fmu.get("x_ref") - end).abs() < 1e-12);
        assert!((fmu.get("y_ref") - end).abs() < 1e-12);
    }

    /// A speed of 1e308 overflows the position after a second: the output is an error the
    /// FMU reports, not a value of inf.
    #[test]
    fn an_overflowing_output_is_an_error_not_inf() {
        use crate::fmi2::types::Status;
        let mut fmu =
            InProcess::<LineReference>::initialized("line_reference", &[("speed", 1e308)]);
        fmu.step(0.0, 5.0);
        let mut out = [0.0];
        let status = fmu
            .inst
            .get_real(&[InProcess::<LineReference>::vr("x_ref")], &mut out);
        assert_eq!(status, Status::Error);
        let messages = fmu.messages().join("\n");
        assert!(
            messages.contains("x_ref = inf is not a finite number"),
            "{messages}"
        );
        // The instance is in the Error state: a further step is refused, nothing crashes.
        assert_eq!(fmu.inst.do_step(5.0, 1.0), Status::Error);
    }

    /// Model exchange's time gives the co-simulation outputs at the same times, with one
    /// time event where the reference stops and none after.
    #[test]
    fn model_exchange_time_gives_the_co_simulation_outputs() {
        struct Quiet;
        impl Log for Quiet {
            fn event(&mut self, _: &str) {}
            fn warning(&mut self, m: &str) {
                panic!("warning: {m}")
            }
        }
        let mut cs = InProcess::<LineReference>::initialized("line_reference", &[]);
        let mut me = InProcess::<LineReference>::initialized("line_reference", &[]);
        let names = ["x_ref", "y_ref", "phi_ref"];
        let mut events = Vec::new();
        for k in 0..400 {
            let t = k as f64 * 0.01;
            let next = me
                .inst
                .core
                .model
                .update_discrete_states(t, &mut Quiet)
                .unwrap();
            events.push(next.next_event_time);
            cs.step(t, 0.01);
            me.inst.core.model.set_time(t + 0.01, &mut Quiet).unwrap();
            me.inst.core.outputs_stale = true;
            for n in names {
                assert_eq!(me.get(n), cs.get(n), "{n} at t = {}", t + 0.01);
            }
        }
        assert_eq!(events[0], Some(3.0));
        assert_eq!(events[299], Some(3.0));
        assert_eq!(events[300], None, "at the stop itself no event is left");
        assert!(cs.get("x_ref") > 1.0, "the reference moved");
    }
}
