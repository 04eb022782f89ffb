//! The shims of an instance's life: instantiation with the importer's logger, freeing,
//! logging control, the state-machine calls, stepping, the status queries and the
//! optional functions this FMU does not provide.

use std::ffi::CString;
use std::panic::{AssertUnwindSafe, catch_unwind};

use super::super::instance::{INPUT_DERIVATIVES, Instance, LogSink, STATUS};
use super::super::model::Model;
use super::super::types::*;
use super::ptr::{self, Unusable};
use super::{Component, c_string, guard, resource_path, try_component};

type LoggerFn = unsafe extern "C" fn(
    fmi2ComponentEnvironment,
    fmi2String,
    fmi2Status,
    fmi2String,
    fmi2String,
    ...
);

/// The importer's logger, with the environment pointer it must be given back.
struct CLogger {
    logger: LoggerFn,
    env: fmi2ComponentEnvironment,
    name: CString,
}

impl LogSink for CLogger {
    fn log(&self, status: Status, category: &str, message: &str) {
        // The message is passed as the format, so a literal '%' must be doubled.
        let message = c_string(&message.replace('%', "%%"));
        let category = c_string(category);
        // SAFETY: the logger and env come from the importer's fmi2CallbackFunctions, which
        // FMI 2.0 requires to stay valid for the instance's lifetime; the three strings are
        // NUL-terminated and live across the call; '%' is escaped, so the logger reads no
        // variadic argument.
        unsafe {
            (self.logger)(
                self.env,
                self.name.as_ptr(),
                status.to_c(),
                category.as_ptr(),
                message.as_ptr(),
            )
        }
    }
}

/// A new component, or NULL after logging why when an argument is unusable (NULL when
/// `functions` or its logger is NULL, as there is nothing to log through).
///
/// # Safety
/// `functions` is NULL or points to an fmi2CallbackFunctions whose logger and
/// componentEnvironment stay valid until fmi2FreeInstance; the three strings are NULL or
/// NUL-terminated (FMI 2.0 section 2.1.5).
#[allow(clippy::too_many_arguments)]
pub unsafe fn instantiate<M: Model>(
    instance_name: fmi2String,
    fmu_type: fmi2Type,
    guid: fmi2String,
    resource_location: fmi2String,
    functions: *const fmi2CallbackFunctions,
    _visible: fmi2Boolean,
    logging_on: fmi2Boolean,
) -> fmi2Component {
    // SAFETY: NULL or the importer's struct, by the contract; copied, so later changes to
    // it do not matter.
    let Ok(&functions) = (unsafe { ptr::try_ref(functions) }) else {
        return std::ptr::null_mut();
    };
    // SAFETY: each is NULL or a NUL-terminated string, by the contract.
    let (name, guid, resource_uri) = unsafe {
        (
            ptr::c_str(instance_name),
            ptr::c_str(guid),
            ptr::c_str(resource_location),
        )
    };
    #[cfg(feature = "fmu-binary")]
    super::quiet_panics();
    let result = catch_unwind(AssertUnwindSafe(|| {
        let Some(logger) = functions.logger else {
            return std::ptr::null_mut();
        };
        let name = name.unwrap_or_default();
        let sink = CLogger {
            logger,
            env: functions.componentEnvironment,
            name: c_string(&name),
        };
        let refuse = |why: String| {
            sink.log(
                Status::Error,
                "logStatusError",
                &format!("fmi2Instantiate: {why}"),
            );
            std::ptr::null_mut()
        };
        if name.is_empty() {
            return refuse("instanceName is NULL or empty".into());
        }
        let model_exchange = fmu_type == fmi2ModelExchange && M::supports_model_exchange();
        if fmu_type != fmi2CoSimulation && !model_exchange {
            return refuse(format!(
                "fmuType {fmu_type} requested, but {} supports only {}",
                M::info().model_identifier,
                if M::supports_model_exchange() {
                    "fmi2ModelExchange and fmi2CoSimulation"
                } else {
                    "fmi2CoSimulation"
                }
            ));
        }
        let Some(guid) = guid else {
            return refuse("fmuGUID is NULL".into());
        };
        let resource_dir = match resource_uri {
            None => None,
            Some(uri) => match resource_path(&uri) {
                Ok(path) if path.is_dir() => Some(path),
                Ok(path) if M::info().needs_resources => {
                    return refuse(format!(
                        "the resource directory {} does not exist",
                        path.display()
                    ));
                }
                Ok(_) => None,
                Err(e) if M::info().needs_resources => return refuse(e),
                Err(_) => None,
            },
        };
        let new = if model_exchange {
            Instance::<M>::new_model_exchange
        } else {
            Instance::<M>::new
        };
        match new(&name, &guid, resource_dir, logging_on != 0, Box::new(sink)) {
            Ok(instance) => {
                instance.trace(|| format!("fmi2Instantiate('{name}')"));
                Box::into_raw(Box::new(Component {
                    instance,
                    strings: Vec::new(),
                })) as fmi2Component
            }
            Err(e) => {
                let sink = CLogger {
                    logger,
                    env: functions.componentEnvironment,
                    name: c_string(&name),
                };
                sink.log(
                    Status::Error,
                    "logStatusError",
                    &format!("fmi2Instantiate: {e}"),
                );
                std::ptr::null_mut()
            }
        }
    }));
    result.unwrap_or(std::ptr::null_mut())
}

/// Frees the component; does nothing for NULL.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; it is invalid afterwards.
pub unsafe fn free_instance<M: Model>(c: fmi2Component) {
    // SAFETY: NULL or a live component, freed once here, by the contract.
    let Some(component) = (unsafe { ptr::take_component::<M>(c) }) else {
        return;
    };
    let _ = catch_unwind(AssertUnwindSafe(move || drop(component)));
}

/// fmi2OK; fmi2Error for an unknown category or NULL names with `n > 0`.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; `categories` is NULL or holds `n`
/// pointers, each NULL or a NUL-terminated string.
pub unsafe fn set_debug_logging<M: Model>(
    c: fmi2Component,
    on: fmi2Boolean,
    n: usize,
    categories: *const fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2SetDebugLogging";
    let component = try_component!(M, c);
    // SAFETY: NULL or n string pointers, by the contract.
    let ptrs = unsafe { ptr::slice(categories, n) };
    // SAFETY: each of them NULL or NUL-terminated, by the contract.
    let names = ptrs.map(|ptrs| unsafe { ptr::c_strs(ptrs) });
    guard(component, |comp| match names {
        Ok(Some(names)) => {
            let refs: Vec<&str> = names.iter().map(String::as_str).collect();
            comp.instance.set_debug_logging(on != 0, &refs)
        }
        Ok(None) => comp
            .instance
            .error(&format!("{F}: a category name is NULL")),
        Err(Unusable::Null) => comp
            .instance
            .error(&format!("{F}: categories is NULL but nCategories > 0")),
        Err(bad) => comp.instance.error(&bad.message(F, "categories", Some(n))),
    })
}

/// # Safety
/// `c` is NULL or a live component of this FMU.
pub unsafe fn setup_experiment<M: Model>(
    c: fmi2Component,
    tolerance_defined: fmi2Boolean,
    tolerance: f64,
    start: f64,
    stop_defined: fmi2Boolean,
    stop: f64,
) -> fmi2Status {
    let component = try_component!(M, c);
    guard(component, |comp| {
        comp.instance.setup_experiment(
            (tolerance_defined != 0).then_some(tolerance),
            start,
            (stop_defined != 0).then_some(stop),
        )
    })
}

/// A call with no argument but the component: `f` on the instance.
///
/// # Safety
/// `c` is NULL or a live component of this FMU.
pub unsafe fn simple<M: Model>(c: fmi2Component, f: fn(&mut Instance<M>) -> Status) -> fmi2Status {
    let component = try_component!(M, c);
    guard(component, |comp| f(&mut comp.instance))
}

/// # Safety
/// `c` is NULL or a live component of this FMU.
pub unsafe fn do_step<M: Model>(c: fmi2Component, tc: f64, h: f64) -> fmi2Status {
    let component = try_component!(M, c);
    guard(component, |comp| comp.instance.do_step(tc, h))
}

/// Shared safe body of the fmi2Get*Status functions: `answer` gives the value of a kind,
/// or None for a kind this FMU does not provide (fmi2Discard, logged).
#[inline]
fn get_status<M: Model, T>(
    component: &mut Component<M>,
    function: &'static str,
    kind: fmi2StatusKind,
    value: Result<&mut T, Unusable>,
    answer: fn(&Instance<M>, fmi2StatusKind) -> Option<T>,
) -> fmi2Status {
    guard(component, |comp| {
        if let Err(s) = comp.instance.allowed(function, STATUS) {
            return s;
        }
        let value = match value {
            Ok(value) => value,
            Err(bad) => return comp.instance.error(&bad.message(function, "value", None)),
        };
        match answer(&comp.instance, kind) {
            Some(v) => {
                *value = v;
                Status::Ok
            }
            None => comp
                .instance
                .status_unavailable(function, &format!("fmi2StatusKind {kind}")),
        }
    })
}

fn no_status<M: Model, T>(_: &Instance<M>, _: fmi2StatusKind) -> Option<T> {
    None
}

/// fmi2GetStatus: no kind applies (steps are synchronous), so fmi2Discard, or fmi2Error
/// before the first step or for a NULL value.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; `value` is NULL or writable.
pub unsafe fn status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Status,
) -> fmi2Status {
    let component = try_component!(M, c);
    // SAFETY: NULL or writable, by the contract.
    let value = unsafe { ptr::try_mut(value) };
    get_status(component, "fmi2GetStatus", kind, value, no_status)
}

/// fmi2GetRealStatus: fmi2OK for fmi2LastSuccessfulTime; fmi2Discard for other kinds.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; `value` is NULL or writable.
pub unsafe fn real_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Real,
) -> fmi2Status {
    let component = try_component!(M, c);
    // SAFETY: NULL or writable, by the contract.
    let value = unsafe { ptr::try_mut(value) };
    let answer = |inst: &Instance<M>, kind| {
        (kind == fmi2LastSuccessfulTime).then(|| inst.last_successful_time())
    };
    get_status(component, "fmi2GetRealStatus", kind, value, answer)
}

/// fmi2GetIntegerStatus: no kind applies, fmi2Discard.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; `value` is NULL or writable.
pub unsafe fn integer_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Integer,
) -> fmi2Status {
    let component = try_component!(M, c);
    // SAFETY: NULL or writable, by the contract.
    let value = unsafe { ptr::try_mut(value) };
    get_status(component, "fmi2GetIntegerStatus", kind, value, no_status)
}

/// fmi2GetBooleanStatus: fmi2OK for fmi2Terminated; fmi2Discard for other kinds.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; `value` is NULL or writable.
pub unsafe fn boolean_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    let component = try_component!(M, c);
    // SAFETY: NULL or writable, by the contract.
    let value = unsafe { ptr::try_mut(value) };
    let answer = |inst: &Instance<M>, kind| {
        (kind == fmi2Terminated).then_some(inst.core.terminated as fmi2Boolean)
    };
    get_status(component, "fmi2GetBooleanStatus", kind, value, answer)
}

/// fmi2GetStringStatus: no kind applies (steps are synchronous), fmi2Discard.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; `value` is NULL or writable.
pub unsafe fn string_status<M: Model>(
    c: fmi2Component,
    kind: fmi2StatusKind,
    value: *mut fmi2String,
) -> fmi2Status {
    let component = try_component!(M, c);
    // SAFETY: NULL or writable, by the contract.
    let value = unsafe { ptr::try_mut(value) };
    get_status(component, "fmi2GetStringStatus", kind, value, no_status)
}

/// An optional function this FMU does not provide: logged, fmi2Error.
///
/// # Safety
/// `c` is NULL or a live component of this FMU.
pub unsafe fn unsupported<M: Model>(c: fmi2Component, function: &'static str) -> fmi2Status {
    let component = try_component!(M, c);
    guard(component, |comp| comp.instance.unsupported(function))
}

/// fmi2SetRealInputDerivatives is legal in fewer states than it is unsupported in; the
/// state check comes first so the error names the right cause.
///
/// # Safety
/// `c` is NULL or a live component of this FMU.
pub unsafe fn unsupported_input_derivatives<M: Model>(c: fmi2Component) -> fmi2Status {
    const F: &str = "fmi2SetRealInputDerivatives";
    let component = try_component!(M, c);
    guard(component, |comp| {
        match comp.instance.allowed(F, INPUT_DERIVATIVES) {
            Ok(()) => comp.instance.unsupported(F),
            Err(s) => s,
        }
    })
}
