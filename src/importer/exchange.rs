//! A model-exchange instance: the shared calls of [`Instance`] and the ones model exchange
//! adds (FMI 2.0.4 section 3.2.1): the modes, time, the state vector, derivatives, event
//! indicators and nominals. The arrays go to the FMU with their own lengths, so a wrong
//! length is the FMU's to refuse; `nx` and `ni` say what the description declares.

use std::ops::{Deref, DerefMut};

use super::api::ExchangeApi;
use super::instance::{CallError, Instance};
use crate::fmi2::types::*;

/// What fmi2NewDiscreteStates answers.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EventInfo {
    /// Another event iteration is needed before Continuous-Time Mode.
    pub new_discrete_states_needed: bool,
    pub terminate_simulation: bool,
    pub nominals_changed: bool,
    pub values_changed: bool,
    /// The time of the next time event, if the FMU has one.
    pub next_event_time: Option<f64>,
}

impl EventInfo {
    fn from_c(info: &fmi2EventInfo) -> Self {
        EventInfo {
            new_discrete_states_needed: info.newDiscreteStatesNeeded != 0,
            terminate_simulation: info.terminateSimulation != 0,
            nominals_changed: info.nominalsOfContinuousStatesChanged != 0,
            values_changed: info.valuesOfContinuousStatesChanged != 0,
            next_event_time: (info.nextEventTimeDefined != 0).then_some(info.nextEventTime),
        }
    }
}

/// What fmi2CompletedIntegratorStep answers.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct StepEnd {
    pub enter_event_mode: bool,
    pub terminate_simulation: bool,
}

/// A live model-exchange instance; freed on drop (by its [`Instance`]), which holds the
/// numbers of continuous states and event indicators the description declares.
/// Transparent, so [`Instance::as_exchange`] can view a model-exchange `Instance` as one.
#[repr(transparent)]
pub struct MeInstance {
    pub(super) instance: Instance,
}

impl From<MeInstance> for Instance {
    fn from(m: MeInstance) -> Instance {
        m.instance
    }
}

impl Deref for MeInstance {
    type Target = Instance;
    fn deref(&self) -> &Instance {
        &self.instance
    }
}

impl DerefMut for MeInstance {
    fn deref_mut(&mut self) -> &mut Instance {
        &mut self.instance
    }
}

/// One call of a model-exchange function on the live component, its status checked.
macro_rules! me_call {
    ($self:ident, $name:ident ( $($arg:expr),* )) => {{
        let function = $self.api().$name;
        // SAFETY: the component is live (freed only when the Instance drops); the caller
        // of the macro passes arrays holding as many elements as the counts beside them.
        let s = unsafe { function($self.instance.component $(, $arg)*) };
        $self.instance.check(stringify!($name), s)
    }};
}

impl MeInstance {
    /// The number of continuous states the description declares.
    pub fn nx(&self) -> usize {
        self.instance.nx
    }

    /// The number of event indicators the description declares.
    pub fn ni(&self) -> usize {
        self.instance.ni
    }

    fn api(&self) -> &ExchangeApi {
        self.instance
            .api
            .exchange
            .as_ref()
            .expect("an MeInstance is made only from a binary with the model-exchange table")
    }

    pub fn enter_event_mode(&mut self) -> Result<Status, CallError> {
        me_call!(self, fmi2EnterEventMode())
    }

    pub fn new_discrete_states(&mut self) -> Result<EventInfo, CallError> {
        let mut info = fmi2EventInfo::default();
        let info_ptr: *mut fmi2EventInfo = &mut info;
        me_call!(self, fmi2NewDiscreteStates(info_ptr))?;
        Ok(EventInfo::from_c(&info))
    }

    /// fmi2NewDiscreteStates until no further iteration is needed (at most `limit`
    /// calls): the event iteration of an importer. The last answer, whose
    /// `next_event_time` holds.
    pub fn settle_discrete_states(&mut self, limit: usize) -> Result<EventInfo, CallError> {
        let mut info = self.new_discrete_states()?;
        for _ in 1..limit {
            if !info.new_discrete_states_needed || info.terminate_simulation {
                return Ok(info);
            }
            info = self.new_discrete_states()?;
        }
        if info.new_discrete_states_needed && !info.terminate_simulation {
            return Err(CallError {
                function: "fmi2NewDiscreteStates",
                status: Status::Error,
                messages: vec![format!(
                    "the event iteration did not settle in {limit} calls"
                )],
            });
        }
        Ok(info)
    }

    pub fn enter_continuous_time_mode(&mut self) -> Result<Status, CallError> {
        me_call!(self, fmi2EnterContinuousTimeMode())
    }

    /// `no_set_fmu_state_prior`: no fmi2SetFMUstate will go back before this step.
    pub fn completed_integrator_step(
        &mut self,
        no_set_fmu_state_prior: bool,
    ) -> Result<StepEnd, CallError> {
        let (mut enter, mut terminate): (fmi2Boolean, fmi2Boolean) = (0, 0);
        let (enter_ptr, terminate_ptr): (*mut fmi2Boolean, *mut fmi2Boolean) =
            (&mut enter, &mut terminate);
        me_call!(
            self,
            fmi2CompletedIntegratorStep(
                no_set_fmu_state_prior as fmi2Boolean,
                enter_ptr,
                terminate_ptr
            )
        )?;
        Ok(StepEnd {
            enter_event_mode: enter != 0,
            terminate_simulation: terminate != 0,
        })
    }

    pub fn set_time(&mut self, t: f64) -> Result<Status, CallError> {
        me_call!(self, fmi2SetTime(t))
    }

    pub fn set_continuous_states(&mut self, x: &[f64]) -> Result<Status, CallError> {
        me_call!(self, fmi2SetContinuousStates(x.as_ptr(), x.len()))
    }

    pub fn get_continuous_states(&mut self, x: &mut [f64]) -> Result<Status, CallError> {
        me_call!(self, fmi2GetContinuousStates(x.as_mut_ptr(), x.len()))
    }

    pub fn get_derivatives(&mut self, dx: &mut [f64]) -> Result<Status, CallError> {
        me_call!(self, fmi2GetDerivatives(dx.as_mut_ptr(), dx.len()))
    }

    pub fn get_event_indicators(&mut self, z: &mut [f64]) -> Result<Status, CallError> {
        me_call!(self, fmi2GetEventIndicators(z.as_mut_ptr(), z.len()))
    }

    pub fn get_nominals(&mut self, nominals: &mut [f64]) -> Result<Status, CallError> {
        me_call!(
            self,
            fmi2GetNominalsOfContinuousStates(nominals.as_mut_ptr(), nominals.len())
        )
    }

    /// The state vector, `nx` long.
    pub fn continuous_states(&mut self) -> Result<Vec<f64>, CallError> {
        let mut x = vec![0.0; self.instance.nx];
        self.get_continuous_states(&mut x).map(|_| x)
    }

    /// The derivatives, `nx` long.
    pub fn derivatives(&mut self) -> Result<Vec<f64>, CallError> {
        let mut dx = vec![0.0; self.instance.nx];
        self.get_derivatives(&mut dx).map(|_| dx)
    }

    /// The event indicators, `ni` long.
    pub fn event_indicators(&mut self) -> Result<Vec<f64>, CallError> {
        let mut z = vec![0.0; self.instance.ni];
        self.get_event_indicators(&mut z).map(|_| z)
    }
}
