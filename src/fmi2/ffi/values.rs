//! The shims of fmi2Get* and fmi2Set*. Each converts the value-reference array and the
//! value array at its top; a NULL array with `n > 0` is an fmi2Error naming the function
//! and the array (the value references are checked first).

use super::super::instance::Value;
use super::super::model::{Access, Model, VarType};
use super::super::types::*;
use super::ptr::{self, BadArray};
use super::{Component, c_string, guard, try_component};

/// The fmi2Error of an unusable array, logged behind the panic boundary.
#[cold]
fn refuse<M: Model>(
    component: &mut Component<M>,
    function: &'static str,
    n: usize,
    (what, bad): BadArray,
) -> fmi2Status {
    guard(component, |comp| {
        comp.instance.error(&bad.message(function, what, Some(n)))
    })
}

/// The arrays of a Get or Set from [`ptr::arrays`]/[`ptr::arrays_mut`], or an early
/// return of the fmi2Error that names the first unusable one.
macro_rules! try_arrays {
    ($component:expr, $function:expr, $n:expr, $arrays:expr) => {
        match $arrays {
            Ok(arrays) => arrays,
            Err(bad) => return refuse($component, $function, $n, bad),
        }
    };
}

/// fmi2GetReal, through the instance's packed Real table.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; `vr` is NULL or holds `n` value
/// references, `value` is NULL or holds `n` writable Reals, and the two do not overlap.
pub unsafe fn get_reals<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Real,
) -> fmi2Status {
    const F: &str = "fmi2GetReal";
    let component = try_component!(M, c);
    // SAFETY: NULL or n elements each, distinct arrays, by the contract.
    let (vrs, out) = try_arrays!(component, F, n, unsafe { ptr::arrays_mut(vr, value, n) });
    guard(component, |comp| comp.instance.get_real(vrs, out))
}

/// fmi2SetReal, through the instance's packed Real table.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; `vr` and `value` are NULL or hold `n`
/// elements.
pub unsafe fn set_reals<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Real,
) -> fmi2Status {
    const F: &str = "fmi2SetReal";
    let component = try_component!(M, c);
    // SAFETY: NULL or n elements each, by the contract.
    let (vrs, values) = try_arrays!(component, F, n, unsafe { ptr::arrays(vr, value, n) });
    guard(component, |comp| {
        comp.instance.trace(|| format!("{F}(nvr = {n})"));
        comp.instance.set_real(vrs, values)
    })
}

/// Shared safe body of fmi2SetInteger/Boolean: `convert` turns each C value into a `Value`.
#[inline]
fn set_values<M: Model, T: Copy>(
    component: &mut Component<M>,
    function: &'static str,
    (vrs, raw): (&[u32], &[T]),
    convert: fn(T) -> Value<'static>,
) -> fmi2Status {
    guard(component, |comp| {
        comp.instance
            .trace(|| format!("{function}(nvr = {})", vrs.len()));
        comp.instance.set(function, vrs, |k| convert(raw[k]))
    })
}

/// fmi2SetInteger.
///
/// # Safety
/// As for [`set_reals`].
pub unsafe fn set_integers<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Integer,
) -> fmi2Status {
    const F: &str = "fmi2SetInteger";
    let component = try_component!(M, c);
    // SAFETY: NULL or n elements each, by the contract.
    let arrays = try_arrays!(component, F, n, unsafe { ptr::arrays(vr, value, n) });
    set_values(component, F, arrays, Value::Integer)
}

/// fmi2SetBoolean: any non-zero value is true.
///
/// # Safety
/// As for [`set_reals`].
pub unsafe fn set_booleans<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2Boolean,
) -> fmi2Status {
    const F: &str = "fmi2SetBoolean";
    let component = try_component!(M, c);
    // SAFETY: NULL or n elements each, by the contract.
    let arrays = try_arrays!(component, F, n, unsafe { ptr::arrays(vr, value, n) });
    set_values(component, F, arrays, |v| Value::Boolean(v != 0))
}

/// fmi2SetString: the strings are copied before any is checked.
///
/// # Safety
/// As for [`set_reals`], and each of the `n` strings is NULL or NUL-terminated.
pub unsafe fn set_strings<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *const fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2SetString";
    let component = try_component!(M, c);
    // SAFETY: NULL or n elements each, by the contract.
    let (vrs, raw) = try_arrays!(component, F, n, unsafe { ptr::arrays(vr, value, n) });
    // SAFETY: each string NULL or NUL-terminated, by the contract.
    let strings = unsafe { ptr::c_strs(raw) };
    guard(component, |comp| match strings {
        Some(owned) => comp.instance.set(F, vrs, |k| Value::String(&owned[k])),
        None => comp.instance.error(&format!("{F}: a string value is NULL")),
    })
}

/// Shared safe body of fmi2GetInteger/Boolean: `read` takes one value out of the model.
#[inline]
fn get_values<M: Model, T: Copy + Default>(
    component: &mut Component<M>,
    function: &'static str,
    ty: VarType,
    (vrs, out): (&[u32], &mut [T]),
    read: fn(Access<M>, &mut M) -> T,
) -> fmi2Status {
    guard(component, |comp| {
        comp.instance
            .get(function, ty, vrs, |k, a, m| out[k] = read(a, m))
    })
}

/// fmi2GetInteger.
///
/// # Safety
/// As for [`get_reals`].
pub unsafe fn get_integers<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Integer,
) -> fmi2Status {
    const F: &str = "fmi2GetInteger";
    let component = try_component!(M, c);
    // SAFETY: NULL or n elements each, distinct arrays, by the contract.
    let arrays = try_arrays!(component, F, n, unsafe { ptr::arrays_mut(vr, value, n) });
    let read = |a: Access<M>, m: &mut M| match a {
        Access::Integer(f) => *f(m),
        _ => unreachable!("type checked by Instance::get"),
    };
    get_values(component, F, VarType::Integer, arrays, read)
}

/// fmi2GetBoolean: true as fmi2True (1).
///
/// # Safety
/// As for [`get_reals`].
pub unsafe fn get_booleans<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2Boolean,
) -> fmi2Status {
    const F: &str = "fmi2GetBoolean";
    let component = try_component!(M, c);
    // SAFETY: NULL or n elements each, distinct arrays, by the contract.
    let arrays = try_arrays!(component, F, n, unsafe { ptr::arrays_mut(vr, value, n) });
    let read = |a: Access<M>, m: &mut M| match a {
        Access::Boolean(f) => *f(m) as fmi2Boolean,
        _ => unreachable!("type checked by Instance::get"),
    };
    get_values(component, F, VarType::Boolean, arrays, read)
}

/// fmi2GetString: the strings stay valid until the next fmi2GetString on this instance.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; `vr` is NULL or holds `n` value
/// references, `value` is NULL or holds `n` writable string pointers, and the two do not
/// overlap.
pub unsafe fn get_strings<M: Model>(
    c: fmi2Component,
    vr: *const fmi2ValueReference,
    n: usize,
    value: *mut fmi2String,
) -> fmi2Status {
    const F: &str = "fmi2GetString";
    let component = try_component!(M, c);
    // SAFETY: NULL or n elements each, distinct arrays, by the contract.
    let (vrs, out) = try_arrays!(component, F, n, unsafe { ptr::arrays_mut(vr, value, n) });
    guard(component, |comp| {
        let Component { instance, strings } = comp;
        strings.clear();
        let read = |_, a: Access<M>, m: &mut M| match a {
            Access::String(f) => strings.push(c_string(f(m))),
            _ => unreachable!("type checked by Instance::get"),
        };
        let status = instance.get(F, VarType::String, vrs, read);
        for (o, s) in out.iter_mut().zip(strings.iter()) {
            *o = s.as_ptr();
        }
        status
    })
}
