//! Runs of the shipped systems and studies: the closed loops, the goal held, the
//! neural controller, model exchange in the master, sweeps.
//!
//! One test binary for several files (each a module, as it was its own crate): a release
//! test binary costs seconds to build and link, so the files share one. Cargo.toml lists
//! the targets (`autotests = false`); `tests/test_targets.rs` checks that none is left out.

#[path = "closed_loops.rs"]
mod closed_loops;
#[path = "goal_hold.rs"]
mod goal_hold;
#[path = "master_model_exchange.rs"]
mod master_model_exchange;
#[path = "neural.rs"]
mod neural;
#[path = "parameter_sets.rs"]
mod parameter_sets;
#[path = "sweep.rs"]
mod sweep;
