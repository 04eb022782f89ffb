//! A co-simulation instance (a slave, in FMI 2.0's words): the shared calls of
//! [`Instance`] and the ones co-simulation adds, DoStep and the status queries.

use std::ops::{Deref, DerefMut};

use super::api::CoSimulationApi;
use super::instance::{CallError, Instance};
use crate::fmi2::types::*;

/// A live co-simulation instance; freed on drop (by its [`Instance`]).
pub struct Slave(pub(super) Instance);

impl Deref for Slave {
    type Target = Instance;
    fn deref(&self) -> &Instance {
        &self.0
    }
}

impl DerefMut for Slave {
    fn deref_mut(&mut self) -> &mut Instance {
        &mut self.0
    }
}

impl Slave {
    fn api(&self) -> &CoSimulationApi {
        self.0
            .api
            .cosimulation
            .as_ref()
            .expect("a Slave is made only from a binary with the co-simulation table")
    }

    pub fn do_step(&mut self, t: f64, h: f64) -> Result<Status, CallError> {
        // SAFETY: `self.0.component` is live (freed only in Drop).
        let s = unsafe { (self.api().fmi2DoStep)(self.0.component, t, h, fmi2True) };
        self.0.check("fmi2DoStep", s)
    }

    pub fn last_successful_time(&mut self) -> Result<f64, CallError> {
        let mut t = 0.0;
        // SAFETY: `self.0.component` is live (freed only in Drop); t is writable.
        let s = unsafe {
            (self.api().fmi2GetRealStatus)(self.0.component, fmi2LastSuccessfulTime, &mut t)
        };
        self.0.check("fmi2GetRealStatus", s).map(|_| t)
    }

    pub fn terminated(&mut self) -> Result<bool, CallError> {
        let mut b = 0;
        // SAFETY: `self.0.component` is live (freed only in Drop); b is writable.
        let s =
            unsafe { (self.api().fmi2GetBooleanStatus)(self.0.component, fmi2Terminated, &mut b) };
        self.0.check("fmi2GetBooleanStatus", s).map(|_| b != 0)
    }
}
