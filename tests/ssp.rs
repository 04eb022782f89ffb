//! The master's SSP features: structure, parameters, connections, algebraic loops,
//! hostile input, reset and runs.
//!
//! One test binary for several files (each a module, as it was its own crate): a release
//! test binary costs seconds to build and link, so the files share one. Cargo.toml lists
//! the targets (`autotests = false`); `tests/test_targets.rs` checks that none is left out.

// Each file keeps its own `mod common;` (and `#[path]` helpers), as a crate of its own
// would: the shared helpers are compiled once per file that uses them.
#![allow(clippy::duplicate_mod)]

#[path = "ssp_algebraic_loops.rs"]
mod ssp_algebraic_loops;
#[path = "ssp_connections.rs"]
mod ssp_connections;
#[path = "ssp_hostile_input.rs"]
mod ssp_hostile_input;
#[path = "ssp_master.rs"]
mod ssp_master;
#[path = "ssp_parameters.rs"]
mod ssp_parameters;
#[path = "ssp_reset.rs"]
mod ssp_reset;
#[path = "ssp_runs.rs"]
mod ssp_runs;
#[path = "ssp_structure.rs"]
mod ssp_structure;
