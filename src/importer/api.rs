//! The C API table of one FMU binary: the functions both interfaces share, the
//! co-simulation ones and the model-exchange ones for each interface the description
//! declares with this binary's modelIdentifier, resolved once with libloading.

use std::ffi::c_char;
use std::path::Path;

use libloading::Library;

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
    /// Shared by both interfaces; required with `<ModelExchange>` only, so a
    /// co-simulation FMU that leaves it out still loads (None then).
    pub fmi2GetDirectionalDerivative: Option<DirectionalDerivative>,
    /// The co-simulation functions: `Some` where the binary is the one of the
    /// description's `<CoSimulation>` (and then every one is required).
    pub cosimulation: Option<CoSimulationApi>,
    /// The model-exchange functions: `Some` exactly when the description declares
    /// `<ModelExchange>` (and then every one is required).
    pub exchange: Option<ExchangeApi>,
    /// Keeps the binary loaded while any function pointer above may be called.
    _library: Library,
}

pub type DirectionalDerivative = unsafe extern "C" fn(
    fmi2Component,
    *const fmi2ValueReference,
    usize,
    *const fmi2ValueReference,
    usize,
    *const fmi2Real,
    *mut fmi2Real,
) -> fmi2Status;

/// The functions only co-simulation has (FMI 2.0.4 section 4.2).
#[allow(non_snake_case)]
pub struct CoSimulationApi {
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
}

/// The functions only model exchange has (FMI 2.0.4 section 3.2.1).
#[allow(non_snake_case)]
pub struct ExchangeApi {
    pub fmi2EnterEventMode: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    pub fmi2NewDiscreteStates:
        unsafe extern "C" fn(fmi2Component, *mut fmi2EventInfo) -> fmi2Status,
    pub fmi2EnterContinuousTimeMode: unsafe extern "C" fn(fmi2Component) -> fmi2Status,
    pub fmi2CompletedIntegratorStep: unsafe extern "C" fn(
        fmi2Component,
        fmi2Boolean,
        *mut fmi2Boolean,
        *mut fmi2Boolean,
    ) -> fmi2Status,
    pub fmi2SetTime: unsafe extern "C" fn(fmi2Component, fmi2Real) -> fmi2Status,
    pub fmi2SetContinuousStates:
        unsafe extern "C" fn(fmi2Component, *const fmi2Real, usize) -> fmi2Status,
    pub fmi2GetDerivatives: unsafe extern "C" fn(fmi2Component, *mut fmi2Real, usize) -> fmi2Status,
    pub fmi2GetEventIndicators:
        unsafe extern "C" fn(fmi2Component, *mut fmi2Real, usize) -> fmi2Status,
    pub fmi2GetContinuousStates:
        unsafe extern "C" fn(fmi2Component, *mut fmi2Real, usize) -> fmi2Status,
    pub fmi2GetNominalsOfContinuousStates:
        unsafe extern "C" fn(fmi2Component, *mut fmi2Real, usize) -> fmi2Status,
    /// Required here, unlike in [`Api`]: model exchange's Jacobian.
    pub fmi2GetDirectionalDerivative: DirectionalDerivative,
}

/// One exported function as a pointer of the field's type, or an error naming it.
macro_rules! symbol {
    ($lib:expr, $path:expr, $name:ident) => {{
        // SAFETY: the symbol is declared by the FMI 2.0 standard with exactly this
        // signature; the Library is stored beside the pointer and outlives it.
        let found = unsafe { $lib.get(concat!(stringify!($name), "\0").as_bytes()) };
        let symbol = found.map_err(|e| {
            format!(
                "{}: missing export {}: {e}",
                $path.display(),
                stringify!($name)
            )
        })?;
        *symbol
    }};
}

/// A table of required functions, each resolved by its field's name.
macro_rules! resolve {
    ($lib:expr, $path:expr, $table:ident { $($name:ident),* $(,)? } $(, $field:ident: $value:expr)* $(,)?) => {
        $table {
            $($name: symbol!($lib, $path, $name),)*
            $($field: $value,)*
        }
    };
}

impl Api {
    /// Loads a shared library and resolves the functions both interfaces share, with
    /// `co_simulation` every co-simulation one and with `model_exchange` every
    /// model-exchange one (the interfaces the description declares for this binary).
    pub fn load(path: &Path, co_simulation: bool, model_exchange: bool) -> Result<Api, String> {
        // SAFETY: loading runs the library's initialisers; an FMU binary is trusted code
        // the user chose to run.
        let library = unsafe { Library::new(path) }
            .map_err(|e| format!("cannot load {}: {e}", path.display()))?;
        let exchange_api = if model_exchange {
            Some(resolve!(
                library,
                path,
                ExchangeApi {
                    fmi2EnterEventMode,
                    fmi2NewDiscreteStates,
                    fmi2EnterContinuousTimeMode,
                    fmi2CompletedIntegratorStep,
                    fmi2SetTime,
                    fmi2SetContinuousStates,
                    fmi2GetDerivatives,
                    fmi2GetEventIndicators,
                    fmi2GetContinuousStates,
                    fmi2GetNominalsOfContinuousStates,
                    fmi2GetDirectionalDerivative,
                }
            ))
        } else {
            None
        };
        let cosimulation = if co_simulation {
            Some(resolve!(
                library,
                path,
                CoSimulationApi {
                    fmi2SetRealInputDerivatives,
                    fmi2GetRealOutputDerivatives,
                    fmi2DoStep,
                    fmi2CancelStep,
                    fmi2GetStatus,
                    fmi2GetRealStatus,
                    fmi2GetIntegerStatus,
                    fmi2GetBooleanStatus,
                    fmi2GetStringStatus,
                }
            ))
        } else {
            None
        };
        // SAFETY: as in `symbol!`; optional in co-simulation, so a missing export is None.
        let directional =
            unsafe { library.get::<DirectionalDerivative>(b"fmi2GetDirectionalDerivative\0") }
                .ok()
                .map(|symbol| *symbol);
        Ok(resolve!(
            library,
            path,
            Api {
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
            },
            cosimulation: cosimulation,
            fmi2GetDirectionalDerivative: directional,
            exchange: exchange_api,
            _library: library,
        ))
    }
}
