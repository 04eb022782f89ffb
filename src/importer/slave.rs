//! A co-simulation instance (a slave, in FMI 2.0's words): the shared calls of
//! [`Instance`] and the ones co-simulation adds, DoStep and the status queries.

use std::ops::{Deref, DerefMut};

use super::api::CoSimulationApi;
use super::instance::{CallError, Instance};
use crate::fmi2::types::*;

/// A live co-simulation instance; freed on drop (by its [`Instance`]). Transparent, so
/// [`Instance::as_slave`] can view a co-simulation `Instance` as one.
#[repr(transparent)]
pub struct Slave(pub(super) Instance);

impl From<Slave> for Instance {
    fn from(s: Slave) -> Instance {
        s.0
    }
}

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
    #[inline(always)]
    fn api(&self) -> &CoSimulationApi {
        let table = self.0.api.cosimulation.as_ref();
        // SAFETY: a Slave is made only for an instance of a binary with the co-simulation
        // table (`Fmu::instantiate` checks it, `Instance::as_slave` checks the interface
        // the instance was made for); unchecked because DoStep is on every point's path.
        unsafe { table.unwrap_unchecked() }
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
