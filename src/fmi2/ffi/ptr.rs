//! The pointer conversions at the top of every shim. Each raw pointer an importer passes
//! is checked once and becomes a reference, a slice or an owned value; the body after the
//! conversions is safe Rust. What is checked is what FMI 2.0 lets an importer get wrong
//! without breaking the contract outright: NULL (legal for an empty array, an error
//! otherwise), the length (`n == 0` makes an empty slice whatever the pointer) and, for
//! arrays and out-parameters, the alignment of the element type. The component handle is
//! this FMU's own box, so only NULL is checked for it (the hot path pays for nothing
//! else); a state handle is checked for alignment and its live tag too. These functions
//! are `unsafe` because no check can see the rest of the promise, that a non-NULL pointer
//! points to live memory of the declared type and length; every caller states in its own
//! `// SAFETY:` comment where that comes from.
//!
//! A check that fails is an [`Unusable`] value, which the shim reports through the
//! instance's logger in the order it always has (early, with `try_arrays!`, for the
//! arrays of a Get or Set; in its body for the others).

use std::ffi::CStr;

use super::super::instance::{SavedState, saved_state_tag};
use super::super::model::Model;
use super::super::types::{fmi2Component, fmi2FMUstate, fmi2String};
use super::Component;

/// Why a pointer argument cannot be used.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Unusable {
    Null,
    /// Not aligned for its element type: no valid pointer of that C type looks so.
    Misaligned,
}

impl Unusable {
    /// The message of an fmi2Error for argument `what` of `function`; `n` is the number of
    /// elements the call declared, for arrays.
    #[cold]
    pub fn message(self, function: &str, what: &str, n: Option<usize>) -> String {
        match (self, n) {
            (Unusable::Null, Some(n)) => format!("{function}: {what} is NULL but nvr = {n}"),
            (Unusable::Null, None) => format!("{function}: {what} is NULL"),
            (Unusable::Misaligned, _) => {
                format!("{function}: {what} is not aligned for its element type")
            }
        }
    }
}

/// The checks a pointer must pass before it may become a reference or a slice.
#[inline]
fn check<T>(ptr: *const T) -> Result<(), Unusable> {
    if ptr.is_null() {
        Err(Unusable::Null)
    } else if !ptr.is_aligned() {
        Err(Unusable::Misaligned)
    } else {
        Ok(())
    }
}

/// A C array of `n` elements as a slice; an empty slice for `n == 0` whatever the pointer
/// (FMI 2.0 lets an importer pass NULL for an empty array).
///
/// # Safety
/// `ptr` is NULL or points to `n` initialised elements that nothing writes to while the
/// slice lives.
#[inline]
pub unsafe fn slice<'a, T>(ptr: *const T, n: usize) -> Result<&'a [T], Unusable> {
    if n == 0 {
        return Ok(&[]);
    }
    check(ptr)?;
    // SAFETY: non-NULL and aligned (checked above); n initialised elements of one
    // allocation (so at most isize::MAX bytes), not written to meanwhile, by the caller's
    // contract.
    Ok(unsafe { std::slice::from_raw_parts(ptr, n) })
}

/// [`slice`] for an array the shim writes to.
///
/// # Safety
/// `ptr` is NULL or points to `n` writable elements that nothing else reads or writes
/// while the slice lives.
#[inline]
pub unsafe fn slice_mut<'a, T>(ptr: *mut T, n: usize) -> Result<&'a mut [T], Unusable> {
    if n == 0 {
        return Ok(&mut []);
    }
    check(ptr)?;
    // SAFETY: non-NULL and aligned (checked above); n writable elements of one allocation
    // (so at most isize::MAX bytes), accessed only through this slice meanwhile, by the
    // caller's contract.
    Ok(unsafe { std::slice::from_raw_parts_mut(ptr, n) })
}

/// The first unusable array of a Get or Set ("vr" or "value") and why.
pub type BadArray = (&'static str, Unusable);

/// The value-reference and value arrays of a Get or Set, each of `n` elements; both
/// empty for `n == 0` whatever the pointers. The value references are checked first.
/// One combined test on the hot path; the cold [`classify`] says what is wrong.
///
/// # Safety
/// `vr` and `value` are each NULL or point to `n` initialised elements that nothing writes
/// to while the slices live.
#[inline]
pub unsafe fn arrays<'a, T>(
    vr: *const u32,
    value: *const T,
    n: usize,
) -> Result<(&'a [u32], &'a [T]), BadArray> {
    if n == 0 {
        return Ok((&[], &[]));
    }
    if !usable(vr, value) {
        return Err(classify(vr, value));
    }
    // SAFETY: both non-NULL and aligned (checked above); n initialised elements each, in
    // one allocation each (so at most isize::MAX bytes), not written to meanwhile, by the
    // caller's contract.
    Ok(unsafe {
        (
            std::slice::from_raw_parts(vr, n),
            std::slice::from_raw_parts(value, n),
        )
    })
}

/// [`arrays`] for a Get, whose values are written.
///
/// # Safety
/// `vr` is NULL or points to `n` initialised value references; `value` is NULL or points
/// to `n` writable elements; nothing else accesses either (nor do they overlap) while the
/// slices live.
#[inline]
pub unsafe fn arrays_mut<'a, T>(
    vr: *const u32,
    value: *mut T,
    n: usize,
) -> Result<(&'a [u32], &'a mut [T]), BadArray> {
    if n == 0 {
        return Ok((&[], &mut []));
    }
    if !usable(vr, value) {
        return Err(classify(vr, value));
    }
    // SAFETY: both non-NULL and aligned (checked above); `vr` holds n initialised
    // elements and `value` n writable ones, each array one allocation (so at most
    // isize::MAX bytes), distinct and not accessed otherwise meanwhile, by the caller's
    // contract.
    Ok(unsafe {
        (
            std::slice::from_raw_parts(vr, n),
            std::slice::from_raw_parts_mut(value, n),
        )
    })
}

/// Whether both arrays pass [`check`], in one test.
#[inline]
fn usable<T>(vr: *const u32, value: *const T) -> bool {
    !vr.is_null() && vr.is_aligned() && !value.is_null() && value.is_aligned()
}

#[cold]
#[inline(never)]
fn classify<T>(vr: *const u32, value: *const T) -> BadArray {
    match check(vr) {
        Err(bad) => ("vr", bad),
        // `usable` refused, so `value` fails a check (outside the panic boundary: no panic).
        Ok(()) => ("value", check(value).err().unwrap_or(Unusable::Null)),
    }
}

/// One value the shim reads.
///
/// # Safety
/// `ptr` is NULL or points to an initialised `T` that nothing writes to while the
/// reference lives.
#[inline]
pub unsafe fn try_ref<'a, T>(ptr: *const T) -> Result<&'a T, Unusable> {
    check(ptr)?;
    // SAFETY: non-NULL and aligned (checked above); an initialised T, not written to
    // meanwhile, by the caller's contract.
    Ok(unsafe { &*ptr })
}

/// One value the shim writes (an out-parameter) or updates.
///
/// # Safety
/// `ptr` is NULL or points to a writable, initialised `T` that nothing else accesses
/// while the reference lives.
#[inline]
pub unsafe fn try_mut<'a, T>(ptr: *mut T) -> Result<&'a mut T, Unusable> {
    check(ptr)?;
    // SAFETY: non-NULL and aligned (checked above); writable, initialised and not aliased
    // meanwhile, by the caller's contract.
    Ok(unsafe { &mut *ptr })
}

/// The component behind an `fmi2Component`; None for NULL.
///
/// # Safety
/// `c` is NULL or a pointer returned by this FMU's fmi2Instantiate and not yet freed,
/// used by one thread at a time (FMI 2.0 section 2.1.5).
#[inline]
pub unsafe fn component<'a, M: Model>(c: fmi2Component) -> Option<&'a mut Component<M>> {
    let c = c.cast::<Component<M>>();
    // SAFETY: NULL (refused by as_mut) or made by Box::into_raw of a Component<M> in
    // fmi2Instantiate, so aligned, and live and used by no other thread meanwhile, by the
    // caller's contract.
    unsafe { c.as_mut() }
}

/// Takes back the component fmi2Instantiate handed out, to drop it; None for NULL.
///
/// # Safety
/// As for [`component`], and `c` is not used again afterwards.
pub unsafe fn take_component<M: Model>(c: fmi2Component) -> Option<Box<Component<M>>> {
    if c.is_null() {
        return None;
    }
    // SAFETY: non-NULL (checked above); made by Box::into_raw of a Component<M> in
    // fmi2Instantiate and freed only here, once, by the caller's contract.
    Some(unsafe { Box::from_raw(c.cast::<Component<M>>()) })
}

/// Reads a C string; None for NULL. Invalid UTF-8 is replaced, not refused.
///
/// # Safety
/// `ptr` is NULL or a NUL-terminated string that stays unchanged during the call.
pub unsafe fn c_str(ptr: fmi2String) -> Option<String> {
    if ptr.is_null() {
        return None;
    }
    // SAFETY: non-NULL (checked above) and NUL-terminated, by the caller's contract.
    let text = unsafe { CStr::from_ptr(ptr) };
    Some(text.to_string_lossy().into_owned())
}

/// Reads an array of C strings; None when any of them is NULL.
///
/// # Safety
/// Every element of `ptrs` is as [`c_str`] requires.
pub unsafe fn c_strs(ptrs: &[fmi2String]) -> Option<Vec<String>> {
    ptrs.iter()
        // SAFETY: each element is NULL or NUL-terminated, by the caller's contract.
        .map(|&p| unsafe { c_str(p) })
        .collect()
}

/// The saved state behind an `fmi2FMUstate`; None for NULL, a misaligned pointer or a
/// state without the live tag (a freed or foreign one, as far as that can be told).
///
/// # Safety
/// `state` is NULL or a pointer from this FMU's fmi2GetFMUstate or fmi2DeSerializeFMUstate
/// that has not been freed, used by one thread at a time.
#[inline]
pub unsafe fn saved_state<'a, M: Model>(state: fmi2FMUstate) -> Option<&'a mut SavedState<M>> {
    let tag = state.cast::<u64>();
    if tag.is_null() || !tag.is_aligned() {
        return None;
    }
    // SAFETY: every state of the project's FMUs starts with its 8-byte tag (`repr(C)`), so
    // this read stays inside the state whichever FMU made it, by the caller's contract.
    if unsafe { tag.read() } != saved_state_tag::<M>() {
        return None;
    }
    // SAFETY: the tag says it was made by Box::into_raw of a SavedState<M> and is live.
    unsafe { try_mut(state.cast::<SavedState<M>>()) }.ok()
}

/// Takes back a saved state, to free it; None as for [`saved_state`].
///
/// # Safety
/// As for [`saved_state`], and `state` is not used again when Some is returned.
pub unsafe fn take_saved_state<M: Model>(state: fmi2FMUstate) -> Option<Box<SavedState<M>>> {
    // SAFETY: NULL or a live state of this FMU, by the caller's contract.
    let saved: *mut SavedState<M> = unsafe { saved_state::<M>(state) }?;
    // SAFETY: the pointer was made by Box::into_raw of a SavedState<M> (fmi2GetFMUstate or
    // fmi2DeSerializeFMUstate) and the importer frees it once, by the caller's contract.
    Some(unsafe { Box::from_raw(saved) })
}
