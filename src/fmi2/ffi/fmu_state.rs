//! The shims of fmi2GetFMUstate and its relatives. A saved state is a boxed
//! [`SavedState`] behind the `fmi2FMUstate` pointer, tagged while it is live.

use super::super::instance::{Core, GET_STATE, SavedState, saved_state_tag};
use super::super::model::Model;
use super::super::types::*;
use super::ptr::{self, Unusable};
use super::{Component, guard, try_component};

/// Stores `core` in the importer's state handle: into the state it already points to
/// (`existing`), or into a new one.
fn store<M: Model>(slot: &mut fmi2FMUstate, existing: Option<&mut SavedState<M>>, core: Core<M>) {
    match existing {
        Some(existing) => existing.core = core,
        None => {
            *slot = Box::into_raw(Box::new(SavedState {
                tag: saved_state_tag::<M>(),
                core,
            })) as fmi2FMUstate
        }
    }
}

/// The state handle of fmi2GetFMUstate/fmi2DeSerializeFMUstate and the state it already
/// points to (None when `*state` is NULL).
///
/// # Safety
/// `state` is NULL or writable, and `*state` NULL or a live state of this FMU.
unsafe fn state_slot<'a, M: Model>(
    state: *mut fmi2FMUstate,
) -> Result<(&'a mut fmi2FMUstate, Option<&'a mut SavedState<M>>), Unusable> {
    // SAFETY: NULL or writable, by the contract.
    let slot = unsafe { ptr::try_mut(state) }?;
    // SAFETY: NULL or a live state of this FMU, by the contract.
    let existing = unsafe { ptr::saved_state::<M>(*slot) };
    Ok((slot, existing))
}

/// fmi2OK with `*state` set (a state it already pointed to is reused); fmi2Error in a
/// state where it is not allowed (Error) or for a NULL `state`.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; `state` is NULL or writable, and `*state`
/// NULL or a live state of this FMU.
pub unsafe fn get_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    const F: &str = "fmi2GetFMUstate";
    let component = try_component!(M, c);
    // SAFETY: the contract of this function.
    let slot = unsafe { state_slot::<M>(state) };
    guard(component, |comp| {
        if let Err(s) = comp.instance.allowed(F, GET_STATE) {
            return s;
        }
        match slot {
            Ok((slot, existing)) => {
                store(slot, existing, comp.instance.save_state());
                Status::Ok
            }
            Err(bad) => comp.instance.error(&bad.message(F, "FMUstate", None)),
        }
    })
}

/// fmi2OK with the instance back at the saved state; fmi2Error for a NULL or freed state.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; `state` is NULL or a live state of it.
pub unsafe fn set_fmu_state<M: Model>(c: fmi2Component, state: fmi2FMUstate) -> fmi2Status {
    let component = try_component!(M, c);
    // SAFETY: NULL or a live state of this FMU, by the contract.
    let saved = unsafe { ptr::saved_state::<M>(state) };
    guard(component, |comp| match saved {
        Some(saved) => comp.instance.restore_state(&saved.core),
        None => comp
            .instance
            .error("fmi2SetFMUstate: the FMUstate is NULL or not a live state of this FMU"),
    })
}

/// fmi2OK with `*state` freed and set to NULL; fmi2OK for a NULL `state` or `*state`;
/// fmi2Error for a state that is not live.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; `state` is NULL or writable, and `*state`
/// NULL or a live state of this FMU, not used again once freed.
pub unsafe fn free_fmu_state<M: Model>(c: fmi2Component, state: *mut fmi2FMUstate) -> fmi2Status {
    let component = try_component!(M, c);
    // SAFETY: NULL or writable, by the contract.
    let slot = unsafe { ptr::try_mut(state) }.ok().filter(|s| !s.is_null());
    // SAFETY: `*slot` is a live state of this FMU, which the importer frees only here.
    let taken = slot.map(|s| (unsafe { ptr::take_saved_state::<M>(*s) }, s));
    guard(component, |comp| match taken {
        None => Status::Ok,
        Some((Some(mut saved), slot)) => {
            saved.tag = 0;
            drop(saved);
            *slot = std::ptr::null_mut();
            Status::Ok
        }
        Some((None, _)) => comp
            .instance
            .error("fmi2FreeFMUstate: the FMUstate is not a live state of this FMU"),
    })
}

/// The bytes of a saved state, or the fmi2Error of a missing one.
fn serialized<M: Model>(
    comp: &mut Component<M>,
    saved: Option<&SavedState<M>>,
    f: &str,
) -> Result<Vec<u8>, Status> {
    let Some(saved) = saved else {
        return Err(comp.instance.error(&format!(
            "{f}: the FMUstate is NULL or not a live state of this FMU"
        )));
    };
    comp.instance
        .serialize_state(&saved.core)
        .map_err(|e| comp.instance.error(&format!("{f}: {e}")))
}

/// fmi2OK with `*size` set; fmi2Error for a NULL `size` or a state that is not live.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; `state` is NULL or a live state of it;
/// `size` is NULL or writable.
pub unsafe fn serialized_size<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    size: *mut usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializedFMUstateSize";
    let component = try_component!(M, c);
    // SAFETY: NULL or a live state of this FMU, by the contract.
    let saved = unsafe { ptr::saved_state::<M>(state) };
    // SAFETY: NULL or writable, by the contract.
    let size = unsafe { ptr::try_mut(size) };
    guard(component, |comp| {
        let size = match size {
            Ok(size) => size,
            Err(bad) => return comp.instance.error(&bad.message(F, "size", None)),
        };
        match serialized(comp, saved.as_deref(), F) {
            Ok(bytes) => {
                *size = bytes.len();
                Status::Ok
            }
            Err(s) => s,
        }
    })
}

/// fmi2OK with the state's bytes written; fmi2Error when `size` is not the size
/// fmi2SerializedFMUstateSize gave, for NULL bytes or a state that is not live.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; `state` is NULL or a live state of it;
/// `bytes` is NULL or holds `size` writable bytes.
pub unsafe fn serialize_state<M: Model>(
    c: fmi2Component,
    state: fmi2FMUstate,
    bytes: *mut fmi2Byte,
    size: usize,
) -> fmi2Status {
    const F: &str = "fmi2SerializeFMUstate";
    let component = try_component!(M, c);
    // SAFETY: NULL or a live state of this FMU, by the contract.
    let saved = unsafe { ptr::saved_state::<M>(state) };
    // SAFETY: NULL or `size` writable bytes, by the contract.
    let out = unsafe { ptr::slice_mut(bytes.cast::<u8>(), size) };
    guard(component, |comp| {
        let data = match serialized(comp, saved.as_deref(), F) {
            Ok(d) => d,
            Err(s) => return s,
        };
        if data.len() != size {
            return comp.instance.error(&format!(
                "{F}: size {size} differs from fmi2SerializedFMUstateSize's {}",
                data.len()
            ));
        }
        match out {
            Ok(out) => {
                out.copy_from_slice(&data);
                Status::Ok
            }
            Err(bad) => comp
                .instance
                .error(&bad.message(F, "serializedState", None)),
        }
    })
}

/// fmi2OK with `*state` set to the decoded state (a state it already pointed to is
/// reused); fmi2Error for bytes of another FMU, another format version, corrupt ones, or
/// NULL pointers.
///
/// # Safety
/// `c` is NULL or a live component of this FMU; `bytes` is NULL or holds `size` bytes;
/// `state` is NULL or writable, and `*state` NULL or a live state of this FMU.
pub unsafe fn deserialize_state<M: Model>(
    c: fmi2Component,
    bytes: *const fmi2Byte,
    size: usize,
    state: *mut fmi2FMUstate,
) -> fmi2Status {
    const F: &str = "fmi2DeSerializeFMUstate";
    let component = try_component!(M, c);
    // SAFETY: the contract of this function.
    let slot = unsafe { state_slot::<M>(state) };
    // SAFETY: NULL or `size` bytes, by the contract.
    let data = unsafe { ptr::slice(bytes.cast::<u8>(), size) };
    guard(component, |comp| {
        let (slot, existing) = match slot {
            Ok(slot) => slot,
            Err(bad) => return comp.instance.error(&bad.message(F, "FMUstate", None)),
        };
        let data = match data {
            Ok(data) => data,
            Err(bad) => {
                return comp
                    .instance
                    .error(&bad.message(F, "serializedState", None));
            }
        };
        match comp.instance.deserialize_state(data) {
            Ok(core) => {
                store(slot, existing, core);
                Status::Ok
            }
            Err(s) => s,
        }
    })
}
