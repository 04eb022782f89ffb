//! The logger this importer gives every instance: messages are collected per instance,
//! and a Rust function with the logger's five fixed parameters stands in for the C-variadic
//! type the standard declares.

use std::collections::VecDeque;
use std::ffi::CStr;
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::fmi2::types::*;

/// One message an FMU logged.
#[derive(Clone, Debug, PartialEq)]
pub struct LogMessage {
    pub instance: String,
    pub status: fmi2Status,
    pub category: String,
    pub message: String,
}

/// The most messages an instance's log holds (the oldest go first): an FMU logging at
/// every step must not fill the memory between two drains.
const MAX_MESSAGES: usize = 1000;
/// The longest message kept, in bytes.
const MAX_MESSAGE_BYTES: usize = 4096;

/// An instance's log: its messages, each with the number of the call that logged it, so
/// an error carries the messages of the failing call and not older ones.
#[derive(Default)]
pub(super) struct LogBuffer {
    messages: Mutex<VecDeque<(u64, LogMessage)>>,
    /// The calls completed so far: a message logged now belongs to call `call`.
    call: AtomicU64,
    dropped: AtomicU64,
}

impl LogBuffer {
    /// Called after each call of the FMU returned: later messages belong to the next.
    #[inline]
    pub(super) fn end_call(&self) {
        self.call.fetch_add(1, Ordering::Relaxed);
    }

    /// The last three messages of the call that just returned (before
    /// [`Self::end_call`]), in the order logged.
    pub(super) fn of_this_call(&self) -> Vec<String> {
        let call = self.call.load(Ordering::Relaxed);
        let messages = self.lock();
        let mut last: Vec<String> = messages
            .iter()
            .rev()
            .take_while(|(c, _)| *c == call)
            .take(3)
            .map(|(_, m)| m.message.clone())
            .collect();
        last.reverse();
        last
    }

    /// Every message kept, and clears them; a note first when some were dropped.
    pub(super) fn take(&self) -> Vec<LogMessage> {
        let mut taken: Vec<LogMessage> = self.lock().drain(..).map(|(_, m)| m).collect();
        let dropped = self.dropped.swap(0, Ordering::Relaxed);
        if dropped > 0
            && let Some(first) = taken.first()
        {
            let note = LogMessage {
                message: format!("({dropped} earlier messages were dropped)"),
                ..first.clone()
            };
            taken.insert(0, note);
        }
        taken
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, VecDeque<(u64, LogMessage)>> {
        self.messages.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn push(&self, message: LogMessage) {
        let mut messages = self.lock();
        if messages.len() >= MAX_MESSAGES {
            messages.pop_front();
            self.dropped.fetch_add(1, Ordering::Relaxed);
        }
        messages.push_back((self.call.load(Ordering::Relaxed), message));
    }
}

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
        message: crate::quote::clip_bytes(&text(message).replace("%%", "%"), MAX_MESSAGE_BYTES),
    };
    if std::env::var_os("DIFFDRIVE_ECHO_FMU_LOG").is_some() {
        eprintln!(
            "[{}] {}: {}",
            record.category, record.instance, record.message
        );
    }
    buffer.push(record);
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
