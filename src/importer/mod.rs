//! A small FMI 2.0 importer: unpack a .fmu, load its binary with libloading, and call it
//! through a typed API, for co-simulation and, where the FMU declares it, for model
//! exchange. All import-side unsafe code lives in this module: `api` (the C function
//! table), `logger` (the callback the FMUs log through), `instance` (the typed calls both
//! interfaces share), `slave` (co-simulation's) and `exchange` (model exchange's).
#![allow(unsafe_code)]

mod api;
pub mod description;
mod exchange;
mod instance;
mod logger;
mod slave;

use std::ffi::{CString, c_void};
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use self::api::{Api, CoSimulationApi, ExchangeApi};
pub use self::description::ModelDescription;
pub use self::exchange::{EventInfo, MeInstance, StepEnd};
pub use self::instance::{CallError, FmuState, Instance};
pub use self::logger::{FixedLogger, LogMessage, as_variadic_logger};
use self::logger::{LogBuffer, logger};
pub use self::slave::Slave;
use crate::archive::Archive;
use crate::fmi2::types::*;
use crate::scratch::ScratchDir;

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
    /// The archive file it came from; `None` for a directory given as it is or an FMU
    /// read from memory.
    pub archive: Option<PathBuf>,
    /// What messages call it: the archive, `system.ssp/resources/x.fmu`, or the directory.
    pub shown: PathBuf,
    /// The packed FMU, kept when it must be unpacked again per instance.
    packed: Option<Arc<Vec<u8>>>,
    _temp: Option<ScratchDir>,
}

impl Unpacked {
    /// Unpacks a .fmu into a temporary directory (removed on drop) and reads its description.
    pub fn open(path: &Path) -> Result<Unpacked, String> {
        let mut unpacked = Unpacked::unpack(Archive::open(path)?)?;
        unpacked.archive = Some(path.to_path_buf());
        Ok(unpacked)
    }

    /// Unpacks a .fmu held in memory (an FMU inside an SSP archive); `name` is what errors
    /// call it. The bytes are kept when the binary must be unpacked again for each
    /// instance ([`Unpacked::again`]).
    pub fn from_bytes(bytes: Arc<Vec<u8>>, name: &Path) -> Result<Unpacked, String> {
        let reader = std::io::Cursor::new(ArcBytes(Arc::clone(&bytes)));
        let archive = Archive::new(reader, name, crate::archive::Limits::from_env()?)?;
        let mut unpacked = Unpacked::unpack(archive)?;
        if unpacked
            .description
            .can_be_instantiated_only_once_per_process
        {
            unpacked.packed = Some(bytes);
        }
        unpacked.shown = name.to_path_buf();
        Ok(unpacked)
    }

    /// A second unpacking of the same FMU, into a directory of its own: for an FMU that can
    /// be instantiated only once per process (the dynamic loader shares a library loaded
    /// twice from one path). `None` for a directory given as it is.
    pub fn again(&self) -> Option<Result<Unpacked, String>> {
        match (&self.packed, &self.archive) {
            (Some(bytes), _) => Some(Unpacked::from_bytes(Arc::clone(bytes), &self.shown)),
            (None, Some(path)) => Some(Unpacked::open(path)),
            (None, None) => None,
        }
    }

    /// Only what a run needs: the description, the resources and this platform's
    /// binaries (not the other platforms', the sources or the documentation).
    fn unpack<R: std::io::Read + std::io::Seek>(
        mut archive: Archive<R>,
    ) -> Result<Unpacked, String> {
        let shown = archive.name().to_path_buf();
        let md_name = shown.join("modelDescription.xml");
        let xml = archive.read("modelDescription.xml")?;
        let xml =
            String::from_utf8(xml).map_err(|_| format!("{}: not UTF-8", md_name.display()))?;
        let description = Unpacked::description(&xml, &md_name)?;
        let dir = ScratchDir::new("diffdrive-fmu-").map_err(|e| {
            format!(
                "cannot create a directory to unpack {}: {e}",
                shown.display()
            )
        })?;
        std::fs::write(dir.path().join("modelDescription.xml"), &xml)
            .map_err(|e| format!("{}: cannot unpack: {e}", shown.display()))?;
        let binaries = format!("binaries/{}/", PLATFORM.0);
        archive.extract_where(dir.path(), |name| {
            name.starts_with("resources/") || name.starts_with(&binaries)
        })?;
        Ok(Unpacked {
            description,
            dir: dir.path().to_path_buf(),
            archive: None,
            shown,
            packed: None,
            _temp: Some(dir),
        })
    }

    /// An already unpacked FMU.
    pub fn from_dir(dir: &Path) -> Result<Unpacked, String> {
        let md_path = dir.join("modelDescription.xml");
        let xml =
            std::fs::read_to_string(&md_path).map_err(|e| format!("{}: {e}", md_path.display()))?;
        Ok(Unpacked {
            description: Unpacked::description(&xml, &md_path)?,
            dir: dir.to_path_buf(),
            archive: None,
            shown: dir.to_path_buf(),
            packed: None,
            _temp: None,
        })
    }

    /// The description of an FMU with co-simulation, model exchange or both; errors name
    /// `md_path`.
    fn description(xml: &str, md_path: &Path) -> Result<ModelDescription, String> {
        let description =
            ModelDescription::parse(xml).map_err(|e| format!("{}: {e}", md_path.display()))?;
        if description.model_identifier.is_none() && description.model_exchange.is_none() {
            return Err(format!(
                "{}: the FMU declares neither <CoSimulation> nor <ModelExchange>",
                md_path.display()
            ));
        }
        Ok(description)
    }
}

/// Shared bytes as a `Cursor`'s buffer.
struct ArcBytes(Arc<Vec<u8>>);

impl AsRef<[u8]> for ArcBytes {
    fn as_ref(&self) -> &[u8] {
        &self.0
    }
}

/// The two interfaces of an FMI 2.0 FMU.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Interface {
    CoSimulation,
    ModelExchange,
}

impl Interface {
    /// As FMI and SSP spell it.
    pub fn name(self) -> &'static str {
        match self {
            Interface::CoSimulation => "CoSimulation",
            Interface::ModelExchange => "ModelExchange",
        }
    }

    /// The modelIdentifier (the binary's name) the description gives this interface;
    /// None when it does not declare the interface.
    pub fn model_identifier(self, md: &ModelDescription) -> Option<&str> {
        match self {
            Interface::CoSimulation => md.model_identifier.as_deref(),
            Interface::ModelExchange => md
                .model_exchange
                .as_ref()
                .map(|me| me.model_identifier.as_str()),
        }
    }
}

/// A loaded FMU: its unpacked files, its description and its binary.
pub struct Fmu {
    pub description: ModelDescription,
    pub dir: PathBuf,
    pub api: Arc<Api>,
    _unpacked: Arc<Unpacked>,
}

/// The binaries folder of this platform and the extension of its libraries.
const PLATFORM: (&str, &str) = if cfg!(windows) {
    ("win64", "dll")
} else if cfg!(target_os = "macos") {
    ("darwin64", "dylib")
} else {
    ("linux64", "so")
};

/// The binary of this platform in an unpacked FMU: `binaries/linux64/<id>.so` on Linux,
/// `binaries/win64/<id>.dll` on Windows, `binaries/darwin64/<id>.dylib` on macOS.
fn binary_path(dir: &Path, id: &str) -> std::path::PathBuf {
    dir.join("binaries")
        .join(PLATFORM.0)
        .join(format!("{id}.{}", PLATFORM.1))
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

    /// Loads the binary of this platform from an unpacked FMU: the co-simulation one,
    /// or the model-exchange one of an FMU without co-simulation.
    pub fn load(unpacked: Arc<Unpacked>) -> Result<Fmu, String> {
        let interface = if unpacked.description.model_identifier.is_some() {
            Interface::CoSimulation
        } else {
            Interface::ModelExchange
        };
        Fmu::load_for(unpacked, interface)
    }

    /// Loads the binary of `interface` from an unpacked FMU. The other interface's
    /// functions are looked for too where the description gives both one binary.
    pub fn load_for(unpacked: Arc<Unpacked>, interface: Interface) -> Result<Fmu, String> {
        let md = &unpacked.description;
        let Some(id) = interface.model_identifier(md) else {
            return Err(format!(
                "{} declares no <{}>",
                md.model_name,
                interface.name()
            ));
        };
        let has = |i: Interface| i.model_identifier(md) == Some(id);
        let api = Api::load(
            &binary_path(&unpacked.dir, id),
            has(Interface::CoSimulation),
            has(Interface::ModelExchange),
        )?;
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

    /// A co-simulation instance; an error when the loaded binary is not the one of the
    /// description's `<CoSimulation>`.
    pub fn instantiate(&self, name: &str, logging_on: bool) -> Result<Slave, String> {
        let md = &self.description;
        if self.api.cosimulation.is_none() {
            return Err(match &md.model_identifier {
                None => format!(
                    "{} declares no <CoSimulation>: it can be run for model exchange only",
                    md.model_name
                ),
                Some(id) => format!(
                    "{}: the binary loaded is the ModelExchange one; the CoSimulation \
                     modelIdentifier is '{id}'",
                    md.model_name
                ),
            });
        }
        self.instantiate_as(name, fmi2CoSimulation, logging_on)
            .map(Slave)
    }

    /// A model-exchange instance; an error when the description declares no
    /// `<ModelExchange>`, or one whose binary is not the co-simulation one.
    pub fn instantiate_model_exchange(
        &self,
        name: &str,
        logging_on: bool,
    ) -> Result<MeInstance, String> {
        let md = &self.description;
        let Some(me) = &md.model_exchange else {
            return Err(format!(
                "{} declares no <ModelExchange>: it cannot be instantiated for model exchange",
                md.model_name
            ));
        };
        if self.api.exchange.is_none() {
            return Err(format!(
                "{}: the binary loaded is the CoSimulation one ('{}'); load the FMU for \
                 model exchange (its modelIdentifier is '{}')",
                md.model_name,
                md.model_identifier.as_deref().unwrap_or_default(),
                me.model_identifier,
            ));
        }
        let mut instance = self.instantiate_as(name, fmi2ModelExchange, logging_on)?;
        instance.interface = Interface::ModelExchange;
        instance.nx = md.continuous_states.len();
        instance.ni = md.number_of_event_indicators;
        Ok(MeInstance { instance })
    }

    fn instantiate_as(
        &self,
        name: &str,
        kind: fmi2Type,
        logging_on: bool,
    ) -> Result<Instance, String> {
        let log: Box<LogBuffer> = Box::default();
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
        // returned Instance, so they outlive the component.
        let component = unsafe {
            (self.api.fmi2Instantiate)(
                c_name.as_ptr(),
                kind,
                guid.as_ptr(),
                resources.as_ptr(),
                &*functions,
                fmi2False,
                logging_on as fmi2Boolean,
            )
        };
        if component.is_null() {
            let messages = log.of_this_call();
            return Err(format!(
                "fmi2Instantiate of {} returned NULL: {}",
                self.description.model_name,
                messages.join("; ")
            ));
        }
        Ok(Instance {
            api: Arc::clone(&self.api),
            component,
            log,
            _functions: functions,
            interface: Interface::CoSimulation,
            nx: 0,
            ni: 0,
        })
    }
}
