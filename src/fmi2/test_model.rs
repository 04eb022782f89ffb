//! A small model for the export layer's own tests of model exchange: `x' = -a x + u`,
//! one state with its derivative row, an event indicator `x - level`, a time event at
//! every whole second, and the same table with model exchange switched off (`ME =
//! false`), whose description must be the co-simulation one alone.

use serde::{Deserialize, Serialize};

use super::model::{
    DefaultExperiment, EventUpdate, Log, Model, ModelInfo, Start, StepError, Variability, Variable,
};

#[derive(Clone, Debug, Default, Serialize, Deserialize)]
pub struct Decay<const ME: bool> {
    pub u: f64,
    pub y: f64,
    pub x: f64,
    pub der_x: f64,
    pub a: f64,
    pub level: f64,
    /// Events counted by the discrete update, to see that it ran.
    pub events: i32,
    /// Calls of `continuous_states_changed`, to see that the layer makes them.
    pub states_changed: u32,
}

pub mod vr {
    pub const U: u32 = 1;
    pub const Y: u32 = 10;
    pub const EVENTS: u32 = 11;
    pub const X: u32 = 20;
    pub const DER_X: u32 = 21;
    pub const A: u32 = 100;
    pub const LEVEL: u32 = 101;
}

impl<const ME: bool> Model for Decay<ME> {
    fn info() -> ModelInfo {
        ModelInfo::of_project(
            "Decay",
            "x' = -a x + u",
            DefaultExperiment::from_zero(1.0, 0.01),
            "",
        )
    }

    fn variables() -> Vec<Variable<Self>> {
        vec![
            Variable::real("u", vr::U, |m: &mut Self| &mut m.u).input(Start::Real(0.0)),
            Variable::real("y", vr::Y, |m: &mut Self| &mut m.y)
                .output()
                .initial_deps(&[vr::X]),
            Variable::integer("events", vr::EVENTS, |m: &mut Self| &mut m.events).output(),
            Variable::real("x", vr::X, |m: &mut Self| &mut m.x)
                .exact_start(Start::Real(1.0))
                .nominal(2.0),
            Variable::real("der(x)", vr::DER_X, |m: &mut Self| &mut m.der_x)
                .derivative_of(vr::X, &[vr::X, vr::U])
                .initial_deps(&[vr::A]),
            Variable::real("a", vr::A, |m: &mut Self| &mut m.a)
                .parameter(Variability::Fixed, Start::Real(2.0))
                .min(0.0),
            Variable::real("level", vr::LEVEL, |m: &mut Self| &mut m.level)
                .parameter(Variability::Tunable, Start::Real(0.5)),
        ]
    }

    fn calculate(&mut self) {
        self.y = self.x;
        self.der_x = -self.a * self.x + self.u;
    }

    fn do_step(&mut self, _t: f64, h: f64, _log: &mut dyn Log) -> Result<(), StepError> {
        self.calculate();
        self.x += h * self.der_x;
        Ok(())
    }

    fn supports_model_exchange() -> bool {
        ME
    }

    fn event_indicator_names() -> &'static [&'static str] {
        &["x - level"]
    }

    fn continuous_states_changed(&mut self) {
        self.states_changed += 1;
    }

    fn event_indicators(&mut self, z: &mut [f64]) {
        z[0] = self.x - self.level;
    }

    fn update_discrete_states(
        &mut self,
        t: f64,
        _log: &mut dyn Log,
    ) -> Result<EventUpdate, String> {
        self.events += 1;
        Ok(EventUpdate {
            next_event_time: Some(t.floor() + 1.0),
            ..EventUpdate::default()
        })
    }
}
