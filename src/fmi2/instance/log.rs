//! Logging: the categories every FMU declares, the sink behind the C boundary, the filter
//! of `fmi2SetDebugLogging` and the log a model writes to while it steps.

use super::super::model::Log;
use super::super::types::Status;

/// The log categories every FMU of this project declares, in description order.
pub const LOG_CATEGORIES: &[(&str, &str)] = &[
    (
        "logEvents",
        "Events: initialization, parameter changes, sampling notes",
    ),
    (
        "logStatusWarning",
        "Messages of calls that return fmi2Warning",
    ),
    (
        "logStatusDiscard",
        "Messages of calls that return fmi2Discard (always logged)",
    ),
    (
        "logStatusError",
        "Messages of calls that return fmi2Error (always logged)",
    ),
    (
        "logStatusFatal",
        "Messages of calls that return fmi2Fatal (always logged)",
    ),
    ("logFmiCalls", "Every call into the FMU with its arguments"),
    ("logAll", "All of the above"),
];
pub(super) const EVENTS: usize = 0;
pub(super) const WARNING: usize = 1;
pub(super) const DISCARD: usize = 2;
pub(super) const ERROR: usize = 3;
pub(super) const CALLS: usize = 5;
const ALL: usize = 6;

/// Where an instance's messages go (the importer's logger, behind the C boundary).
pub trait LogSink {
    fn log(&self, status: Status, category: &str, message: &str);
}

/// Which messages pass to the sink: errors and discards always, the rest only when
/// debug logging is on for their category.
#[derive(Clone, Copy, Debug)]
pub(super) struct LogFilter {
    pub(super) logging_on: bool,
    pub(super) enabled: [bool; LOG_CATEGORIES.len()],
}

impl LogFilter {
    pub(super) fn new(logging_on: bool) -> Self {
        LogFilter {
            logging_on,
            enabled: [logging_on; LOG_CATEGORIES.len()],
        }
    }
    pub(super) fn passes(&self, status: Status, category: usize) -> bool {
        status >= Status::Discard
            || (self.logging_on && (self.enabled[category] || self.enabled[ALL]))
    }
}

pub(super) struct ModelLog<'a> {
    pub(super) sink: &'a dyn LogSink,
    pub(super) filter: LogFilter,
}

impl Log for ModelLog<'_> {
    fn event(&mut self, message: &str) {
        if self.filter.passes(Status::Ok, EVENTS) {
            self.sink.log(Status::Ok, LOG_CATEGORIES[EVENTS].0, message);
        }
    }
    fn warning(&mut self, message: &str) {
        if self.filter.passes(Status::Warning, WARNING) {
            self.sink
                .log(Status::Warning, LOG_CATEGORIES[WARNING].0, message);
        }
    }
}
