//! A small FMI 2.0 co-simulation importer: unpack a .fmu, load its binary with libloading,
//! and call it through a typed API. All import-side unsafe code lives in this module.

pub mod description;

use std::ffi::{CStr, CString, c_char, c_void};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use libloading::Library;

pub use self::description::ModelDescription;
use crate::fmi2::types::*;

/// The exported functions of one FMU binary, resolved once.
#[allow(non_snake_case)]
pub struct Api {
    pub fmi2GetTypesPlatform: unsafe extern "C" fn() -> *const c_char,
    pub fmi2GetVersion: unsafe extern "C" fn() -> *const c_char,
    pub fmi2SetDebugLogging:
        unsafe extern "C" fn(fmi2Component, fmi2Boolean, usize, *const fmi2String) -> fmi2Status,
    pub fmi2Instantiate: unsafe extern "C" fn(
        fmi2String,
        fmi2Type,
        fmi2String,
        fmi2String,
        *const fmi2CallbackFunctions,
        fmi2Boolean,
        fmi2Boolean,
    ) -> fmi2Component,
    pub fmi2FreeInstance: unsafe extern "C" fn(fmi2Component),
    pub fmi2SetupExperiment: unsafe extern "C" fn(
        fmi2Component,
        fmi2Boolean,
        fmi2Real,
        fmi2Real,
        fmi2Boolean,
        fmi2Real,
    ) -> fmi2Status,
    pub fmi2EnterInitializationMode: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    pub fmi2ExitInitializationMode: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    pub fmi2Terminate: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    pub fmi2Reset: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    pub fmi2GetReal: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut fmi2Real,
    ) -> fmi2Status,
    pub fmi2GetInteger: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut fmi2Integer,
    ) -> fmi2Status,
    pub fmi2GetBoolean: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut fmi2Boolean,
    ) -> fmi2Status,
    pub fmi2GetString: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *mut fmi2String,
    ) -> fmi2Status,
    pub fmi2SetReal: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2Real,
    ) -> fmi2Status,
    pub fmi2SetInteger: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2Integer,
    ) -> fmi2Status,
    pub fmi2SetBoolean: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2Boolean,
    ) -> fmi2Status,
    pub fmi2SetString: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2String,
    ) -> fmi2Status,
    pub fmi2GetFMUstate: unsafe extern "C" fn(fmi2Component, *mut fmi2FMUstate) -> fmi2Status,
    pub fmi2SetFMUstate: unsafe extern "C" fn(fmi2Component, fmi2FMUstate) -> fmi2Status,
    pub fmi2FreeFMUstate: unsafe extern "C" fn(fmi2Component, *mut fmi2FMUstate) -> fmi2Status,
    pub fmi2SerializedFMUstateSize:
        unsafe extern "C" fn(fmi2Component, fmi2FMUstate, *mut usize) -> fmi2Status,
    pub fmi2SerializeFMUstate:
        unsafe extern "C" fn(fmi2Component, fmi2FMUstate, *mut fmi2Byte, usize) -> fmi2Status,
    pub fmi2DeSerializeFMUstate: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2Byte,
        usize,
        *mut fmi2FMUstate,
    ) -> fmi2Status,
    pub fmi2GetDirectionalDerivative: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2ValueReference,
        usize,
        *const fmi2Real,
        *mut fmi2Real,
    ) -> fmi2Status,
    pub fmi2SetRealInputDerivatives: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2Integer,
        *const fmi2Real,
    ) -> fmi2Status,
    pub fmi2GetRealOutputDerivatives: unsafe extern "C" fn(
        fmi2Component,
        *const fmi2ValueReference,
        usize,
        *const fmi2Integer,
        *mut fmi2Real,
    ) -> fmi2Status,
    pub fmi2DoStep:
        unsafe extern "C" fn(fmi2Component, fmi2Real, fmi2Real, fmi2Boolean) -> fmi2Status,
    pub fmi2CancelStep: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    pub fmi2GetStatus:
        unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2Status) -> fmi2Status,
    pub fmi2GetRealStatus:
        unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2Real) -> fmi2Status,
    pub fmi2GetIntegerStatus:
        unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2Integer) -> fmi2Status,
    pub fmi2GetBooleanStatus:
        unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2Boolean) -> fmi2Status,
    pub fmi2GetStringStatus:
        unsafe extern "C" fn(fmi2Component, fmi2StatusKind, *mut fmi2String) -> fmi2Status,
    /// Keeps the binary loaded while any function pointer above may be called.
    _library: Library,
}

macro_rules! resolve {
    ($lib:expr, $path:expr, $($name:ident),* $(,)?) => {
        Api {
            $($name: {
                // SAFETY: the symbol is declared by the FMI 2.0 standard with exactly this
                // signature; the Library is stored beside the pointer and outlives it.
                let symbol = unsafe { $lib.get(concat!(stringify!($name), "\0").as_bytes()) }
                    .map_err(|e| format!("{}: missing export {}: {e}", $path.display(), stringify!($name)))?;
                *symbol
            },)*
            _library: $lib,
        }
    };
}

impl Api {
    /// Loads a shared library and resolves every FMI 2.0 co-simulation function.
    pub fn load(path: &Path) -> Result<Api, String> {
        // SAFETY: loading runs the library's initialisers; an FMU binary is trusted code
        // the user chose to run.
        let library = unsafe { Library::new(path) }
            .map_err(|e| format!("cannot load {}: {e}", path.display()))?;
        Ok(resolve!(
            library,
            path,
            fmi2GetTypesPlatform,
            fmi2GetVersion,
            fmi2SetDebugLogging,
            fmi2Instantiate,
            fmi2FreeInstance,
            fmi2SetupExperiment,
            fmi2EnterInitializationMode,
            fmi2ExitInitializationMode,
            fmi2Terminate,
            fmi2Reset,
            fmi2GetReal,
            fmi2GetInteger,
            fmi2GetBoolean,
            fmi2GetString,
            fmi2SetReal,
            fmi2SetInteger,
            fmi2SetBoolean,
            fmi2SetString,
            fmi2GetFMUstate,
            fmi2SetFMUstate,
            fmi2FreeFMUstate,
            fmi2SerializedFMUstateSize,
            fmi2SerializeFMUstate,
            fmi2DeSerializeFMUstate,
            fmi2GetDirectionalDerivative,
            fmi2SetRealInputDerivatives,
            fmi2GetRealOutputDerivatives,
            fmi2DoStep,
            fmi2CancelStep,
            fmi2GetStatus,
            fmi2GetRealStatus,
            fmi2GetIntegerStatus,
            fmi2GetBooleanStatus,
            fmi2GetStringStatus,
        ))
    }
}

/// One message an FMU logged.
#[derive(Clone, Debug, PartialEq)]
pub struct LogMessage {
    pub instance: String,
    pub status: fmi2Status,
    pub category: String,
    pub message: String,
}

type LogBuffer = Mutex<Vec<LogMessage>>;

/// The logger this importer gives FMUs. It takes the format string as the message: the
/// FMUs of this project pass complete messages with `%` doubled, and a foreign FMU's
/// arguments are not forwarded (undoing the doubling is the only formatting done).
extern "C" fn collect_log(
    env: fmi2ComponentEnvironment,
    instance: fmi2String,
    status: fmi2Status,
    category: fmi2String,
    message: fmi2String,
) {
    let text = |p: fmi2String| {
        if p.is_null() {
            String::new()
        } else {
            // SAFETY: the FMU passes NUL-terminated strings valid during the call.
            unsafe { CStr::from_ptr(p) }.to_string_lossy().into_owned()
        }
    };
    if env.is_null() {
        return;
    }
    // SAFETY: env is the LogBuffer this importer registered; it outlives the instance.
    let buffer = unsafe { &*(env as *const LogBuffer) };
    let record = LogMessage {
        instance: text(instance),
        status,
        category: text(category),
        message: text(message).replace("%%", "%"),
    };
    if std::env::var_os("DIFFDRIVE_ECHO_FMU_LOG").is_some() {
        eprintln!(
            "[{}] {}: {}",
            record.category, record.instance, record.message
        );
    }
    buffer
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push(record);
}

/// A logger written in Rust with the five fixed parameters (Rust cannot define C-variadic
/// functions on stable).
pub type FixedLogger =
    extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String);

/// Passes a fixed-parameter logger where the standard's variadic logger type is wanted.
pub fn as_variadic_logger(fixed: FixedLogger) -> fmi2CallbackLogger {
    type Variadic = unsafe extern "C" fn(
        fmi2ComponentEnvironment,
        fmi2String,
        fmi2Status,
        fmi2String,
        fmi2String,
        ...
    );
    // SAFETY: on the supported C ABIs (x86-64 System V, AArch64) a variadic call with the
    // five fixed arguments reaches a non-variadic function with those parameters intact.
    Some(unsafe { std::mem::transmute::<FixedLogger, Variadic>(fixed) })
}

fn logger() -> fmi2CallbackLogger {
    as_variadic_logger(collect_log)
}

/// A loaded FMU: its unpacked files, its description and its binary.
pub struct Fmu {
    pub description: ModelDescription,
    pub dir: PathBuf,
    pub api: Arc<Api>,
    _unpacked: Option<tempfile::TempDir>,
}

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

/// The binary of this platform in an unpacked FMU: `binaries/linux64/<id>.so` on Linux,
/// `binaries/win64/<id>.dll` on Windows, `binaries/darwin64/<id>.dylib` on macOS.
fn binary_path(dir: &Path, id: &str) -> std::path::PathBuf {
    let (platform, ext) = if cfg!(windows) {
        ("win64", "dll")
    } else if cfg!(target_os = "macos") {
        ("darwin64", "dylib")
    } else {
        ("linux64", "so")
    };
    dir.join("binaries")
        .join(platform)
        .join(format!("{id}.{ext}"))
}

impl Fmu {
    /// Unpacks a .fmu into a temporary directory (removed on drop) and loads it.
    pub fn open(path: &Path) -> Result<Fmu, String> {
        let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut archive = zip::ZipArchive::new(file)
            .map_err(|e| format!("{}: not a ZIP archive: {e}", path.display()))?;
        let dir = tempfile::Builder::new()
            .prefix("diffdrive-fmu-")
            .tempdir()
            .map_err(|e| {
                format!(
                    "cannot create a directory to unpack {}: {e}",
                    path.display()
                )
            })?;
        archive
            .extract(dir.path())
            .map_err(|e| format!("{}: cannot unpack: {e}", path.display()))?;
        let mut fmu = Fmu::from_dir(dir.path())?;
        fmu._unpacked = Some(dir);
        Ok(fmu)
    }

    /// Loads an already unpacked FMU.
    pub fn from_dir(dir: &Path) -> Result<Fmu, String> {
        let md_path = dir.join("modelDescription.xml");
        let xml =
            std::fs::read_to_string(&md_path).map_err(|e| format!("{}: {e}", md_path.display()))?;
        let description =
            ModelDescription::parse(&xml).map_err(|e| format!("{}: {e}", md_path.display()))?;
        let id = description.model_identifier.clone().ok_or_else(|| {
            format!(
                "{}: the FMU does not support co-simulation",
                md_path.display()
            )
        })?;
        let api = Api::load(&binary_path(dir, &id))?;
        Ok(Fmu {
            description,
            dir: dir.to_path_buf(),
            api: Arc::new(api),
            _unpacked: None,
        })
    }

    pub fn resource_uri(&self) -> String {
        let path = self.dir.join("resources");
        let mut uri = String::from("file://");
        for b in path.to_string_lossy().bytes() {
            match b {
                b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'/' | b'-' | b'_' | b'.' | b'~' => {
                    uri.push(b as char)
                }
                _ => uri.push_str(&format!("%{b:02X}")),
            }
        }
        uri
    }

    /// The value reference of a variable, by name.
    pub fn vr(&self, name: &str) -> Result<u32, String> {
        self.description
            .variable(name)
            .map(|v| v.value_reference)
            .ok_or_else(|| format!("{} has no variable '{name}'", self.description.model_name))
    }

    pub fn instantiate(&self, name: &str, logging_on: bool) -> Result<Slave, String> {
        let log: Box<LogBuffer> = Box::new(Mutex::new(Vec::new()));
        let functions = Box::new(fmi2CallbackFunctions {
            logger: logger(),
            allocateMemory: None,
            freeMemory: None,
            stepFinished: None,
            componentEnvironment: &*log as *const LogBuffer as *mut c_void,
        });
        let c_name = CString::new(name).map_err(|_| "instance name contains NUL".to_string())?;
        let guid = CString::new(self.description.guid.clone()).map_err(|_| "GUID contains NUL")?;
        let resources = CString::new(self.resource_uri()).map_err(|_| "path contains NUL")?;
        // SAFETY: every pointer is valid for the call; functions and log live in the
        // returned Slave, so they outlive the component.
        let component = unsafe {
            (self.api.fmi2Instantiate)(
                c_name.as_ptr(),
                fmi2CoSimulation,
                guid.as_ptr(),
                resources.as_ptr(),
                &*functions,
                fmi2False,
                logging_on as fmi2Boolean,
            )
        };
        if component.is_null() {
            let messages: Vec<String> = log
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .iter()
                .map(|m| m.message.clone())
                .collect();
            return Err(format!(
                "fmi2Instantiate of {} returned NULL: {}",
                self.description.model_name,
                messages.join("; ")
            ));
        }
        Ok(Slave {
            api: Arc::clone(&self.api),
            component,
            log,
            _functions: functions,
        })
    }
}

/// A live instance; freed on drop.
pub struct Slave {
    api: Arc<Api>,
    component: fmi2Component,
    log: Box<LogBuffer>,
    _functions: Box<fmi2CallbackFunctions>,
}

// SAFETY: an instance is used by one thread at a time (it is not Sync), which is what the
// FMI standard permits; the FMUs keep no thread-bound state.
unsafe impl Send for Slave {}

/// An FMU state handed out by the FMU; free it with `Slave::free_state`.
#[derive(Debug)]
pub struct FmuState(fmi2FMUstate);

impl Slave {
    /// The raw component and functions, for tests of the C boundary itself.
    pub fn raw(&self) -> (&Api, fmi2Component) {
        (&self.api, self.component)
    }

    /// Every message logged so far, and clears them.
    pub fn take_messages(&self) -> Vec<LogMessage> {
        std::mem::take(&mut *self.log.lock().unwrap_or_else(|e| e.into_inner()))
    }

    #[inline]
    fn check(&self, function: &'static str, status: fmi2Status) -> Result<Status, CallError> {
        if status == fmi2OK {
            return Ok(Status::Ok);
        }
        self.failed(function, status)
    }

    #[cold]
    fn failed(&self, function: &'static str, status: fmi2Status) -> Result<Status, CallError> {
        let status = Status::from_c(status).unwrap_or(Status::Fatal);
        if status <= Status::Warning {
            return Ok(status);
        }
        let messages = self
            .log
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter()
            .rev()
            .take(3)
            .map(|m| m.message.clone())
            .collect();
        Err(CallError {
            function,
            status,
            messages,
        })
    }

    pub fn setup_experiment(&mut self, start: f64, stop: Option<f64>) -> Result<Status, CallError> {
        // SAFETY: a live component.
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
        // SAFETY: a live component.
        let s = unsafe { (self.api.fmi2EnterInitializationMode)(self.component) };
        self.check("fmi2EnterInitializationMode", s)
    }

    pub fn exit_initialization_mode(&mut self) -> Result<Status, CallError> {
        // SAFETY: a live component.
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
        // SAFETY: a live component.
        let s = unsafe { (self.api.fmi2Terminate)(self.component) };
        self.check("fmi2Terminate", s)
    }

    pub fn reset(&mut self) -> Result<Status, CallError> {
        // SAFETY: a live component.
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
        // SAFETY: a live component; the array holds ptrs.len() strings.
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
        // SAFETY: a live component; both arrays hold vrs.len() elements.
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
        // SAFETY: a live component; both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2GetReal)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.check("fmi2GetReal", s)
    }

    pub fn set_integer(&mut self, vrs: &[u32], values: &[i32]) -> Result<Status, CallError> {
        assert_eq!(vrs.len(), values.len(), "one value per value reference");
        // SAFETY: a live component; both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2SetInteger)(self.component, vrs.as_ptr(), vrs.len(), values.as_ptr())
        };
        self.check("fmi2SetInteger", s)
    }

    pub fn get_integer(&mut self, vrs: &[u32]) -> Result<Vec<i32>, CallError> {
        let mut out = vec![0; vrs.len()];
        // SAFETY: a live component; both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2GetInteger)(self.component, vrs.as_ptr(), vrs.len(), out.as_mut_ptr())
        };
        self.check("fmi2GetInteger", s).map(|_| out)
    }

    pub fn set_boolean(&mut self, vrs: &[u32], values: &[bool]) -> Result<Status, CallError> {
        assert_eq!(vrs.len(), values.len(), "one value per value reference");
        let raw: Vec<fmi2Boolean> = values.iter().map(|&b| b as fmi2Boolean).collect();
        // SAFETY: a live component; both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2SetBoolean)(self.component, vrs.as_ptr(), vrs.len(), raw.as_ptr())
        };
        self.check("fmi2SetBoolean", s)
    }

    pub fn get_boolean(&mut self, vrs: &[u32]) -> Result<Vec<bool>, CallError> {
        let mut out = vec![0; vrs.len()];
        // SAFETY: a live component; both arrays hold vrs.len() elements.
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
        // SAFETY: a live component; both arrays hold vrs.len() elements.
        let s = unsafe {
            (self.api.fmi2SetString)(self.component, vrs.as_ptr(), vrs.len(), ptrs.as_ptr())
        };
        self.check("fmi2SetString", s)
    }

    pub fn get_string(&mut self, vrs: &[u32]) -> Result<Vec<String>, CallError> {
        let mut out: Vec<fmi2String> = vec![std::ptr::null(); vrs.len()];
        // SAFETY: a live component; both arrays hold vrs.len() elements.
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

    pub fn do_step(&mut self, t: f64, h: f64) -> Result<Status, CallError> {
        // SAFETY: a live component.
        let s = unsafe { (self.api.fmi2DoStep)(self.component, t, h, fmi2True) };
        self.check("fmi2DoStep", s)
    }

    pub fn last_successful_time(&mut self) -> Result<f64, CallError> {
        let mut t = 0.0;
        // SAFETY: a live component; t is writable.
        let s =
            unsafe { (self.api.fmi2GetRealStatus)(self.component, fmi2LastSuccessfulTime, &mut t) };
        self.check("fmi2GetRealStatus", s).map(|_| t)
    }

    pub fn terminated(&mut self) -> Result<bool, CallError> {
        let mut b = 0;
        // SAFETY: a live component; b is writable.
        let s = unsafe { (self.api.fmi2GetBooleanStatus)(self.component, fmi2Terminated, &mut b) };
        self.check("fmi2GetBooleanStatus", s).map(|_| b != 0)
    }

    pub fn get_state(&mut self, reuse: Option<FmuState>) -> Result<FmuState, CallError> {
        let mut state = reuse.map_or(std::ptr::null_mut(), |s| s.0);
        // SAFETY: a live component; state is NULL or a state of this FMU.
        let s = unsafe { (self.api.fmi2GetFMUstate)(self.component, &mut state) };
        self.check("fmi2GetFMUstate", s).map(|_| FmuState(state))
    }

    pub fn set_state(&mut self, state: &FmuState) -> Result<Status, CallError> {
        // SAFETY: a live component and a state it handed out.
        let s = unsafe { (self.api.fmi2SetFMUstate)(self.component, state.0) };
        self.check("fmi2SetFMUstate", s)
    }

    pub fn free_state(&mut self, state: FmuState) -> Result<Status, CallError> {
        let mut raw = state.0;
        // SAFETY: a live component and a state it handed out, freed once.
        let s = unsafe { (self.api.fmi2FreeFMUstate)(self.component, &mut raw) };
        self.check("fmi2FreeFMUstate", s)
    }

    pub fn serialize_state(&mut self, state: &FmuState) -> Result<Vec<u8>, CallError> {
        let mut size = 0usize;
        // SAFETY: a live component and a state it handed out.
        let s =
            unsafe { (self.api.fmi2SerializedFMUstateSize)(self.component, state.0, &mut size) };
        self.check("fmi2SerializedFMUstateSize", s)?;
        let mut bytes = vec![0u8; size];
        // SAFETY: the buffer holds size bytes.
        let s = unsafe {
            (self.api.fmi2SerializeFMUstate)(
                self.component,
                state.0,
                bytes.as_mut_ptr() as *mut fmi2Byte,
                size,
            )
        };
        self.check("fmi2SerializeFMUstate", s).map(|_| bytes)
    }

    pub fn deserialize_state(&mut self, bytes: &[u8]) -> Result<FmuState, CallError> {
        let mut state: fmi2FMUstate = std::ptr::null_mut();
        // SAFETY: the buffer holds bytes.len() bytes; state is writable.
        let s = unsafe {
            (self.api.fmi2DeSerializeFMUstate)(
                self.component,
                bytes.as_ptr() as *const fmi2Byte,
                bytes.len(),
                &mut state,
            )
        };
        self.check("fmi2DeSerializeFMUstate", s)
            .map(|_| FmuState(state))
    }
}

impl Drop for Slave {
    fn drop(&mut self) {
        // SAFETY: the component is live and freed exactly once, here.
        unsafe { (self.api.fmi2FreeInstance)(self.component) }
    }
}
