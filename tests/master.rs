//! Runs of the shipped systems and studies: the closed loops, the goal held, the
//! neural controller, model exchange in the master, sweeps.
//!
//! One test binary for several files (each a module, as it was its own crate): a release
//! test binary costs seconds to build and link, so the files share one. Cargo.toml lists
//! the targets (`autotests = false`); `tests/test_targets.rs` checks that none is left out.

// Each file keeps its own `mod common;` (and `#[path]` helpers), as a crate of its own
// would: the shared helpers are compiled once per file that uses them.
#![allow(clippy::duplicate_mod)]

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
