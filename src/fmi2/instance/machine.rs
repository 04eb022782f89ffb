//! The FMI 2.0 state machines as data: the states of co-simulation and of model exchange
//! in one enum, the set of states in which each call is legal, and the communication
//! clock. An instance runs one interface, chosen at fmi2Instantiate, and only ever
//! enters the states of that interface (and those both share), so one mask per call
//! serves both tables: a CS-only state in a mask is never reached by an ME instance.

use serde::{Deserialize, Serialize};

/// The states of the FMI 2.0 co-simulation state machine (spec section 4.2.4) and of the
/// model-exchange one (section 3.2.3). New states go last: a saved state stores its
/// variant's index.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum State {
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
    EventMode,
    ContinuousTimeMode,
    Fatal,
}

/// The interface an instance was instantiated for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interface {
    CoSimulation,
    ModelExchange,
}

impl State {
    const fn bit(self) -> u16 {
        1 << self as u16
    }

    /// Whether an instance of `interface` can be in this state (a restored FMU state of
    /// the other interface cannot).
    pub fn belongs_to(self, interface: Interface) -> bool {
        match self {
            StepComplete | StepFailed => interface == Interface::CoSimulation,
            EventMode | ContinuousTimeMode => interface == Interface::ModelExchange,
            _ => true,
        }
    }

    /// Where a non-finite value read from the model is an error: past initialization
    /// (before it, the parameters may still be inconsistent; leaving it checks them) and
    /// short of Error and Fatal, where values are for inspection only.
    pub fn checks_finite_values(self) -> bool {
        matches!(
            self,
            StepComplete | StepFailed | Terminated | EventMode | ContinuousTimeMode
        )
    }

    /// Past initialization and not terminated: fixed parameters are frozen, and a
    /// tunable change is checked against the others and rolled back when inconsistent.
    pub fn is_running(self) -> bool {
        matches!(self, StepComplete | EventMode | ContinuousTimeMode)
    }
}

/// A set of states in which a call is legal.
#[derive(Clone, Copy)]
pub struct Mask(u16);

impl Mask {
    const fn of(states: &[State]) -> Mask {
        let mut bits = 0;
        let mut i = 0;
        while i < states.len() {
            bits |= states[i].bit();
            i += 1;
        }
        Mask(bits)
    }
    pub fn contains(self, state: State) -> bool {
        self.0 & state.bit() != 0
    }
}

use State::*;
/// Every state but Fatal, after which only fmi2FreeInstance is legal.
pub const ANY: Mask = Mask::of(&[
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
    EventMode,
    ContinuousTimeMode,
]);
pub const SETUP: Mask = Mask::of(&[Instantiated]);
pub const EXIT_INIT: Mask = Mask::of(&[InitializationMode]);
pub const TERMINATE: Mask = Mask::of(&[StepComplete, StepFailed, EventMode, ContinuousTimeMode]);
pub const SET: Mask = Mask::of(&[
    Instantiated,
    InitializationMode,
    StepComplete,
    EventMode,
    ContinuousTimeMode,
]);
pub const GET: Mask = Mask::of(&[
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
    EventMode,
    ContinuousTimeMode,
]);
/// fmi2GetFMUstate: every state short of Error, Instantiated included (the FMI 2.0
/// state tables of both interfaces).
pub const GET_STATE: Mask = Mask::of(&[
    Instantiated,
    InitializationMode,
    StepComplete,
    StepFailed,
    Terminated,
    EventMode,
    ContinuousTimeMode,
]);
pub const DO_STEP: Mask = Mask::of(&[StepComplete]);
pub const STATUS: Mask = Mask::of(&[StepComplete, StepFailed, Terminated]);
pub const INPUT_DERIVATIVES: Mask = Mask::of(&[Instantiated, InitializationMode, StepComplete]);

// The model-exchange calls (FMI 2.0.4 section 3.2.3).
pub const ENTER_EVENT_MODE: Mask = Mask::of(&[EventMode, ContinuousTimeMode]);
pub const EVENT_MODE: Mask = Mask::of(&[EventMode]);
pub const CONTINUOUS_TIME: Mask = Mask::of(&[ContinuousTimeMode]);
pub const SET_TIME: Mask = Mask::of(&[EventMode, ContinuousTimeMode]);
/// fmi2GetContinuousStates and fmi2GetEventIndicators; fmi2GetDerivatives too, which
/// importers call in Initialization Mode for the initial derivatives.
pub const GET_CONTINUOUS: Mask = Mask::of(&[
    InitializationMode,
    EventMode,
    ContinuousTimeMode,
    Terminated,
    Error,
]);
pub const GET_NOMINALS: Mask = Mask::of(&[
    Instantiated,
    EventMode,
    ContinuousTimeMode,
    Terminated,
    Error,
]);

/// Communication time as `anchor + n h` while the step size stays the same, so that a
/// long run at a fixed step does not accumulate rounding.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Clock {
    anchor: f64,
    step: f64,
    n: u64,
    pub time: f64,
}

impl Clock {
    pub(super) fn at(time: f64) -> Self {
        Clock {
            anchor: time,
            step: 0.0,
            n: 0,
            time,
        }
    }
    /// A clock read back from bytes: finite, a non-negative step, and its time where its
    /// anchor and step count put it.
    pub(super) fn check(&self) -> Result<(), String> {
        let finite = self.anchor.is_finite() && self.step.is_finite() && self.time.is_finite();
        let on_grid = self.n == 0 && self.time == self.anchor
            || (self.anchor + self.n as f64 * self.step - self.time).abs() <= self.tolerance();
        if !finite || self.step < 0.0 || !on_grid {
            return Err(format!(
                "the clock (anchor {}, step {} s, {} steps, time {}) is not consistent",
                self.anchor, self.step, self.n, self.time
            ));
        }
        Ok(())
    }

    pub(super) fn tolerance(&self) -> f64 {
        1e-9 * self.time.abs().max(1.0)
    }
    pub(super) fn matches(&self, t: f64) -> bool {
        (t - self.time).abs() <= self.tolerance()
    }
    pub(super) fn next(&self, h: f64) -> Clock {
        if h.to_bits() == self.step.to_bits() {
            let n = self.n + 1;
            Clock {
                n,
                time: self.anchor + n as f64 * h,
                ..*self
            }
        } else {
            Clock {
                anchor: self.time,
                step: h,
                n: 1,
                time: self.time + h,
            }
        }
    }
}
