//! A live instance of either interface and the typed calls both share (FMI 2.0.4 section
//! 2.1): each passes Rust slices and values to one C function of the FMU and turns its
//! status into a `Result`, with the messages the FMU logged for an error. The calls of one
//! interface only are in `slave` (co-simulation) and `exchange` (model exchange), on types
//! that dereference to this one.

use std::ffi::{CStr, CString};
use std::sync::Arc;

use super::Interface;
use super::api::Api;
use super::exchange::MeInstance;
use super::logger::{LogBuffer, LogMessage};
use super::slave::Slave;
use crate::fmi2::types::*;

/// Why a call failed: the function, its status and what the FMU logged during it.
#[derive(Clone, Debug)]
pub struct CallError {
    pub function: &'static str,
    pub status: Status,
    pub messages: Vec<String>,
}

impl std::fmt::Display for CallError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{} returned {:?}", self.function, self.status)?;
        if !self.messages.is_empty() {
            write!(f, ": {}", self.messages.join("; "))?;
        }
        Ok(())
    }
}

impl std::error::Error for CallError {}

/// A live instance, of the interface it was instantiated for; freed on drop.
pub struct Instance {
    pub(super) api: Arc<Api>,
    /// Live from fmi2Instantiate until Drop frees it.
    pub(super) component: fmi2Component,
    /// The logger's environment: it must outlive the component.
    pub(super) log: Box<LogBuffer>,
    /// The callbacks the component was instantiated with: they must outlive it too.
    pub(super) _functions: Box<fmi2CallbackFunctions>,
    /// The interface it was instantiated for, and with model exchange the numbers of
    /// continuous states and event indicators the description declares (else 0).
    pub(super) interface: Interface,
    pub(super) nx: usize,
    pub(super) ni: usize,
}

// SAFETY: an instance is used by one thread at a time (it is not Sync), which is what the
// FMI standard permits; the FMUs keep no thread-bound state.
unsafe impl Send for Instance {}

/// An FMU state handed out by the FMU; free it with `Instance::free_state`. It may only be
/// given back to the instance that made it (checked: a state of another FMU would be read
/// as this FMU's).
#[derive(Debug)]
pub struct FmuState {
    state: fmi2FMUstate,
    owner: fmi2Component,
}

// SAFETY: a state is only ever handed to its own instance (`owner`), so it goes with that
// instance, which moves between threads on the same terms (above): the FMU never touches it
// except in calls on that instance, one at a time.
unsafe impl Send for FmuState {}

impl Instance {
    /// The interface it was instantiated for.
    pub fn interface(&self) -> Interface {
        self.interface
    }

    /// Its co-simulation calls, where it is a co-simulation instance.
    pub fn as_slave(&mut self) -> Option<&mut Slave> {
        (self.interface == Interface::CoSimulation).then(|| {
            let this: *mut Instance = self;
            // SAFETY: Slave is repr(transparent) over Instance, so the pointer is a valid
            // &mut Slave of the same lifetime; the interface checked above is the one a
            // Slave is made for.
            unsafe { &mut *(this as *mut Slave) }
        })
    }

    /// Its model-exchange calls, where it is a model-exchange instance.
    pub fn as_exchange(&mut self) -> Option<&mut MeInstance> {
        (self.interface == Interface::ModelExchange).then(|| {
            let this: *mut Instance = self;
            // SAFETY: MeInstance is repr(transparent) over Instance, so the pointer is a
            // valid &mut MeInstance of the same lifetime; the interface checked above is
            // the one an MeInstance is made for.
            unsafe { &mut *(this as *mut MeInstance) }
        })
    }

    /// The raw component and functions, for tests of the C boundary itself.
    pub fn raw(&self) -> (&Api, fmi2Component) {
        (&self.api, self.component)
    }

    /// The raw state of `state`, after checking that this instance made it.
    fn own(&self, state: &FmuState) -> fmi2FMUstate {
        assert_eq!(
            state.owner, self.component,
            "an FmuState goes back to the instance that made it"
        );
        state.state
    }

    fn wrap(&self, state: fmi2FMUstate) -> FmuState {
        FmuState {
            state,
            owner: self.component,
        }
    }

    /// Every message logged so far, and clears them.
    pub fn take_messages(&self) -> Vec<LogMessage> {
        self.log.take()
    }

    /// The `Result` of a raw call made through [`Instance::raw`] (its status and the
    /// messages logged during it), for tests that pass what the typed calls cannot: NULL
    /// arrays, counts that do not match them.
    pub fn checked(&self, function: &'static str, status: fmi2Status) -> Result<Status, CallError> {
        self.check(function, status)
    }

    #[inline]
    pub(super) fn check(
        &self,
        function: &'static str,
        status: fmi2Status,
    ) -> Result<Status, CallError> {
        let result = if status == fmi2OK {
            Ok(Status::Ok)
        } else {
            self.failed(function, status)
        };
        self.log.end_call();
        result
    }

    #[cold]
    fn failed(&self, function: &'static str, status: fmi2Status) -> Result<Status, CallError> {
        let status = Status::from_c(status).unwrap_or(Status::Fatal);
        if status <= Status::Warning {
            return Ok(status);
        }
        let messages = self.log.of_this_call();
        Err(CallError {
            function,
            status,
            messages,
        })
    }

    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<Status, CallError> {
        // SAFETY: `self.component` is live (freed only in Drop).
        let s = unsafe {
            (self.api.fmi2SetupExperiment)(
                self.component,
                fmi2False,
                0.0,
                start,
                stop.is_some() as fmi2Boolean,
                stop.unwrap_or(0.0),
            )
        };
        self.check("fmi2SetupExperiment", s)
    }

    pub fn enter_initialization_mode(&mut self) -> Result<Status, CallError> {
        // SAFETY: `self.component` is live (freed only in Drop).
        let s = unsafe { (self.api.fmi2EnterInitializationMode)(self.component) };
        self.check("fmi2EnterInitializationMode", s)
    }

    pub fn exit_initialization_mode(&mut self) -> Result<Status, CallError> {
        // SAFETY: `self.component` is live (freed only in Drop).
        let s = unsafe { (self.api.fmi2ExitInitializationMode)(self.component) };
        self.check("fmi2ExitInitializationMode", s)
    }

    /// Setup, Enter and Exit Initialization Mode in one.
    pub fn initialize(&mut self, start: f64, stop: Option<f64>) -> Result<Status, CallError> {
        self.setup_experiment(start, stop)?;
        self.enter_initialization_mode()?;
        self.exit_initialization_mode()
    }

    pub fn terminate(&mut self) -> Result<Status, CallError> {
        // SAFETY: `self.component` is live (freed only in Drop).
        let s = unsafe { (self.api.fmi2Terminate)(self.component) };
        self.check("fmi2Terminate", s)
    }

    pub fn reset(&mut self) -> Result<Status, CallError> {
        // SAFETY: `self.component` is live (freed only in Drop).
        let s = unsafe { (self.api.fmi2Reset)(self.component) };
        self.check("fmi2Reset", s)
    }

    pub fn set_debug_logging(
        &mut self,
        on: bool,
        categories: &[&str],
    ) -> Result<Status, CallError> {
        let owned: Vec<CString> = categories
            .iter()
            .map(|c| CString::new(*c).unwrap_or_default())
            .collect();
        let ptrs: Vec<fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: `self.component` is live (freed only in Drop); the array holds ptrs.len() strings.
        let s = unsafe {
            (self.api.fmi2SetDebugLogging)(
                self.component,
                on as fmi2Boolean,
                ptrs.len(),
                ptrs.as_ptr(),
            )
        };
        self.check("fmi2SetDebugLogging", s)
    }

    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Result<Status, CallError> {
        assert_eq!(vrs.len(), values.len(), "one value per value reference");
        // SAFETY: `self.component` is live (freed only in Drop); both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2SetReal)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr())
        };
        self.check("fmi2SetReal", s)
    }

    pub fn get_real(&mut self, vrs: &[u32]) -> Result<Vec<f64>, CallError> {
        let mut out = vec![0.0; vrs.len()];
        self.get_real_into(vrs, &mut out).map(|_| out)
    }

    /// fmi2GetReal into a caller's buffer, for loops that must not allocate.
    pub fn get_real_into(&mut self, vrs: &[u32], out: &mut [f64]) -> Result<Status, CallError> {
        assert_eq!(vrs.len(), out.len(), "one value per value reference");
        // SAFETY: `self.component` is live (freed only in Drop); both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2GetReal)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.check("fmi2GetReal", s)
    }

    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<Status, CallError> {
        assert_eq!(vrs.len(), values.len(), "one value per value reference");
        // SAFETY: `self.component` is live (freed only in Drop); both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2SetInteger)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr())
        };
        self.check("fmi2SetInteger", s)
    }

    pub fn get_integer(&mut self, vrs: &[u32]) -> Result<Vec<i32>, CallError> {
        let mut out = vec![0; vrs.len()];
        // SAFETY: `self.component` is live (freed only in Drop); both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2GetInteger)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.check("fmi2GetInteger", s).map(|_| out)
    }

    /// fmi2GetInteger into a caller's buffer, for loops that must not allocate.
    pub fn get_integer_into(&mut self, vrs: &[u32], out: &mut [i32]) -> Result<Status, CallError> {
        assert_eq!(vrs.len(), out.len(), "one value per value reference");
        // SAFETY: `self.component` is live (freed only in Drop); both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2GetInteger)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.check("fmi2GetInteger", s)
    }

    /// fmi2GetBoolean into a caller's buffer of C booleans (0 false, else true).
    pub fn get_boolean_into(
        &mut self,
        vrs: &[u32],
        out: &mut [fmi2Boolean],
    ) -> Result<Status, CallError> {
        assert_eq!(vrs.len(), out.len(), "one value per value reference");
        // SAFETY: `self.component` is live (freed only in Drop); both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2GetBoolean)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.check("fmi2GetBoolean", s)
    }

    /// fmi2SetBoolean from C booleans (0 false, else true), without allocating.
    pub fn set_boolean_raw(
        &mut self,
        vrs: &[u32],
        values: &[fmi2Boolean],
    ) -> Result<Status, CallError> {
        assert_eq!(vrs.len(), values.len(), "one value per value reference");
        // SAFETY: `self.component` is live (freed only in Drop); both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2SetBoolean)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr())
        };
        self.check("fmi2SetBoolean", s)
    }

    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<Status, CallError> {
        assert_eq!(vrs.len(), values.len(), "one value per value reference");
        let raw: Vec<fmi2Boolean> = values.iter().map(|&b| b as fmi2Boolean).collect();
        // SAFETY: `self.component` is live (freed only in Drop); both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2SetBoolean)(self.component, vrs.as_ptr(), vrs.len(), raw.as_ptr())
        };
        self.check("fmi2SetBoolean", s)
    }

    pub fn get_boolean(&mut self, vrs: &[u32]) -> Result<Vec<bool>, CallError> {
        let mut out = vec![0; vrs.len()];
        // SAFETY: `self.component` is live (freed only in Drop); both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2GetBoolean)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.check("fmi2GetBoolean", s)
            .map(|_| out.iter().map(|&b| b != 0).collect())
    }

    pub fn set_string(&mut self, vrs: &[u32], values: &[&str]) -> Result<Status, CallError> {
        assert_eq!(vrs.len(), values.len(), "one value per value reference");
        let owned: Vec<CString> = values
            .iter()
            .map(|v| CString::new(*v).unwrap_or_default())
            .collect();
        let ptrs: Vec<fmi2String> = owned.iter().map(|c| c.as_ptr()).collect();
        // SAFETY: `self.component` is live (freed only in Drop); both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2SetString)(self.component, vrs.as_ptr(), vrs.len(), ptrs.as_ptr())
        };
        self.check("fmi2SetString", s)
    }

    pub fn get_string(&mut self, vrs: &[u32]) -> Result<Vec<String>, CallError> {
        let mut out: Vec<fmi2String> = vec![std::ptr::null(); vrs.len()];
        // SAFETY: `self.component` is live (freed only in Drop); both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2GetString)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.check("fmi2GetString", s)?;
        Ok(out
            .iter()
            .map(|&p| {
                if p.is_null() {
                    String::new()
                } else {
                    // SAFETY: valid until the next fmi2GetString; copied at once.
                    unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
                }
            })
            .collect())
    }

    pub fn get_state(&mut self, reuse: Option<FmuState>) -> Result<FmuState, CallError> {
        let mut state = reuse.map_or(std::ptr::null_mut(), |s| self.own(&s));
        // SAFETY: `self.component` is live (freed only in Drop); `state` is writable and
        // NULL or a live state this component made (checked by `own`).
        let s = unsafe { (self.api.fmi2GetFMUstate)(self.component, &mut state) };
        self.check("fmi2GetFMUstate", s).map(|_| self.wrap(state))
    }

    pub fn set_state(&mut self, state: &FmuState) -> Result<Status, CallError> {
        let state = self.own(state);
        // SAFETY: `self.component` is live; `state` is a live state it made (checked by
        // `own`; FmuState is freed only by value, in free_state).
        let s = unsafe { (self.api.fmi2SetFMUstate)(self.component, state) };
        self.check("fmi2SetFMUstate", s)
    }

    pub fn free_state(&mut self, state: FmuState) -> Result<Status, CallError> {
        let mut raw = self.own(&state);
        // SAFETY: `self.component` is live; `raw` is a live state it made (checked by
        // `own`), freed once: `state` is consumed.
        let s = unsafe { (self.api.fmi2FreeFMUstate)(self.component, &mut raw) };
        self.check("fmi2FreeFMUstate", s)
    }

    pub fn serialize_state(&mut self, state: &FmuState) -> Result<Vec<u8>, CallError> {
        let state = self.own(state);
        let mut size = 0usize;
        // SAFETY: `self.component` is live; `state` is a live state it made (checked by
        // `own`); `size` is writable.
        let s = unsafe { (self.api.fmi2SerializedFMUstateSize)(self.component, state, &mut size) };
        self.check("fmi2SerializedFMUstateSize", s)?;
        let mut bytes = vec![0u8; size];
        // SAFETY: as above, and the buffer holds `size` writable bytes.
        let s = unsafe {
            (self.api.fmi2SerializeFMUstate)(
                self.component,
                state,
                bytes.as_mut_ptr() as *mut fmi2Byte,
                size,
            )
        };
        self.check("fmi2SerializeFMUstate", s).map(|_| bytes)
    }

    /// fmi2GetDirectionalDerivative: `out = J seed`, J the partial derivatives of the
    /// `unknowns` by the `knowns` (value references) at the current point.
    pub fn get_directional_derivative(
        &mut self,
        unknowns: &[u32],
        knowns: &[u32],
        seed: &[f64],
        out: &mut [f64],
    ) -> Result<Status, CallError> {
        const F: &str = "fmi2GetDirectionalDerivative";
        assert_eq!(knowns.len(), seed.len(), "one seed value per known");
        assert_eq!(unknowns.len(), out.len(), "one result per unknown");
        let Some(function) = self.api.fmi2GetDirectionalDerivative else {
            return Err(CallError {
                function: F,
                status: Status::Error,
                messages: vec!["the FMU does not export fmi2GetDirectionalDerivative".into()],
            });
        };
        // SAFETY: `self.component` is live (freed only in Drop); each array holds as many
        // elements as the count passed with it (checked above).
        let s = unsafe {
            function(
                self.component,
                unknowns.as_ptr(),
                unknowns.len(),
                knowns.as_ptr(),
                knowns.len(),
                seed.as_ptr(),
                out.as_mut_ptr(),
            )
        };
        self.check(F, s)
    }

    pub fn deserialize_state(&mut self, bytes: &[u8]) -> Result<FmuState, CallError> {
        let mut state: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: `self.component` is live; the buffer holds bytes.len() bytes; `state` is
        // writable and NULL (a new state is wanted).
        let s = unsafe {
            (self.api.fmi2DeSerializeFMUstate)(
                self.component,
                bytes.as_ptr() as *const fmi2Byte,
                bytes.len(),
                &mut state,
            )
        };
        self.check("fmi2DeSerializeFMUstate", s)
            .map(|_| self.wrap(state))
    }
}

impl Drop for Instance {
    fn drop(&mut self) {
        // SAFETY: `self.component` is live and freed exactly once, here; the callbacks and
        // the log buffer it uses are dropped only after this call.
        unsafe { (self.api.fmi2FreeInstance)(self.component) }
    }
}
