//! A small FMI 2.0 co-simulation importer: unpack a .fmu, load its binary with libloading,
//! and call it through a typed API. All import-side unsafe code lives in this module:
//! `api` (the C function table), `logger` (the callback the FMUs log through) and `slave`
//! (the typed calls on a live instance).
#![allow(unsafe_code)]

mod api;
pub mod description;
mod logger;
mod slave;

use std::ffi::{CString, c_void};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

pub use self::api::Api;
pub use self::description::ModelDescription;
pub use self::logger::{FixedLogger, LogMessage, as_variadic_logger};
use self::logger::{LogBuffer, logger};
pub use self::slave::{CallError, FmuState, Slave};
use crate::fmi2::types::*;

unsafe extern "C" {
    fn calloc(nobj: usize, size: usize) -> *mut c_void;
    fn free(ptr: *mut c_void);
}

/// The FMI memory callback `allocateMemory`: C's `calloc` (zeroed memory; NULL when out of
/// memory).
///
/// # Safety
/// Any arguments are valid; the FMU frees the memory with [`free_memory`].
unsafe extern "C" fn allocate_memory(nobj: usize, size: usize) -> *mut c_void {
    // SAFETY: calloc accepts any arguments and checks nobj * size for overflow.
    unsafe { calloc(nobj, size) }
}

/// The FMI memory callback `freeMemory`: C's `free` (NULL is ignored).
///
/// # Safety
/// `obj` is NULL or was returned by [`allocate_memory`] and not freed since.
unsafe extern "C" fn free_memory(obj: *mut c_void) {
    // SAFETY: the caller passes NULL or memory from allocate_memory (calloc).
    unsafe { free(obj) }
}

/// An FMU unpacked and its description read, its binary not loaded: what a system's
/// structure needs to check its connectors and bindings. Shared by every [`Fmu`] loaded
/// from it, so the files outlive each of them.
pub struct Unpacked {
    pub description: ModelDescription,
    pub dir: PathBuf,
    /// The archive it came from; `None` for a directory given as it is.
    pub archive: Option<PathBuf>,
    _temp: Option<crate::scratch::ScratchDir>,
}

impl Unpacked {
    /// Unpacks a .fmu into a temporary directory (removed on drop) and reads its description.
    pub fn open(path: &Path) -> Result<Unpacked, String> {
        let file = std::fs::File::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut archive = zip::ZipArchive::new(file)
            .map_err(|e| format!("{}: not a ZIP archive: {e}", path.display()))?;
        let dir = crate::scratch::ScratchDir::new("diffdrive-fmu-").map_err(|e| {
            format!(
                "cannot create a directory to unpack {}: {e}",
                path.display()
            )
        })?;
        archive
            .extract(dir.path())
            .map_err(|e| format!("{}: cannot unpack: {e}", path.display()))?;
        let mut unpacked = Unpacked::from_dir(dir.path())?;
        unpacked.archive = Some(path.to_path_buf());
        unpacked._temp = Some(dir);
        Ok(unpacked)
    }

    /// An already unpacked FMU.
    pub fn from_dir(dir: &Path) -> Result<Unpacked, String> {
        let md_path = dir.join("modelDescription.xml");
        let xml =
            std::fs::read_to_string(&md_path).map_err(|e| format!("{}: {e}", md_path.display()))?;
        let description =
            ModelDescription::parse(&xml).map_err(|e| format!("{}: {e}", md_path.display()))?;
        if description.model_identifier.is_none() {
            return Err(format!(
                "{}: the FMU does not support co-simulation",
                md_path.display()
            ));
        }
        Ok(Unpacked {
            description,
            dir: dir.to_path_buf(),
            archive: None,
            _temp: None,
        })
    }
}

/// A loaded FMU: its unpacked files, its description and its binary.
pub struct Fmu {
    pub description: ModelDescription,
    pub dir: PathBuf,
    pub api: Arc<Api>,
    _unpacked: Arc<Unpacked>,
}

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
        Fmu::load(Arc::new(Unpacked::open(path)?))
    }

    /// Loads an already unpacked FMU.
    pub fn from_dir(dir: &Path) -> Result<Fmu, String> {
        Fmu::load(Arc::new(Unpacked::from_dir(dir)?))
    }

    /// Loads the binary of this platform from an unpacked FMU.
    pub fn load(unpacked: Arc<Unpacked>) -> Result<Fmu, String> {
        let md = &unpacked.description;
        // Unpacked::from_dir refuses a description without co-simulation.
        let id = md.model_identifier.as_deref().unwrap_or_default();
        let api = Api::load(&binary_path(&unpacked.dir, id))?;
        Ok(Fmu {
            description: md.clone(),
            dir: unpacked.dir.clone(),
            api: Arc::new(api),
            _unpacked: unpacked,
        })
    }

    pub fn resource_uri(&self) -> String {
        let path = self.dir.join("resources");
        let mut text = path.to_string_lossy().into_owned();
        if cfg!(windows) {
            // C:\dir\resources is file:///C:/dir/resources.
            text = format!("/{}", text.replace('\\', "/"));
        }
        let mut uri = String::from("file://");
        for b in text.bytes() {
            match b {
                b'A'..=b'Z'
                | b'a'..=b'z'
                | b'0'..=b'9'
                | b'/'
                | b'-'
                | b'_'
                | b'.'
                | b'~'
                | b':' => uri.push(b as char),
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
            allocateMemory: Some(allocate_memory),
            freeMemory: Some(free_memory),
            // DoStep is always called synchronously (the FMU returns when the step is done):
            // the standard lets stepFinished be NULL then.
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
