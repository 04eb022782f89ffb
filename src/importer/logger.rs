//! The logger this importer gives every instance: messages are collected per instance,
//! and a Rust function with the logger's five fixed parameters stands in for the C-variadic
//! type the standard declares.

use std::ffi::CStr;
use std::sync::Mutex;

use crate::fmi2::types::*;

/// One message an FMU logged.
#[derive(Clone, Debug, PartialEq)]
pub struct LogMessage {
    pub instance: String,
    pub status: fmi2Status,
    pub category: String,
    pub message: String,
}

pub(super) type LogBuffer = Mutex<Vec<LogMessage>>;

/// The logger this importer gives FMUs. It takes the format string as the message: the
/// FMUs of this project pass complete messages with `%` doubled, and a foreign FMU's
/// arguments are not forwarded (undoing the doubling is the only formatting done).
///
/// # Safety
/// `env` is NULL or the `LogBuffer` the importer registered with the instance, alive for
/// the call; the three strings are NULL or NUL-terminated.
unsafe extern "C" fn collect_log(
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
    unsafe extern "C" fn(fmi2ComponentEnvironment, fmi2String, fmi2Status, fmi2String, fmi2String);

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

pub(super) fn logger() -> fmi2CallbackLogger {
    as_variadic_logger(collect_log)
}
