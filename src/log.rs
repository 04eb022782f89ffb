//! What a model reports while it computes, by kind, with no notion of who listens: the FMI
//! layer turns events and warnings into its log categories, a test collects them.

/// Messages a model logs during a call.
pub trait Log {
    fn event(&mut self, message: &str);
    fn warning(&mut self, message: &str);
}
