//! The repository's own maps stay true: the layers of `src/`, ARCHITECTURE.md's layout,
//! and every file of `tests/` built as a test target or a module of one.
//!
//! One test binary for several files (each a module, as it was its own crate): a release
//! test binary costs seconds to build and link, so the files share one. Cargo.toml lists
//! the targets (`autotests = false`); `tests/test_targets.rs` checks that none is left out.

// Each file keeps its own `mod common;` (and `#[path]` helpers), as a crate of its own
// would: the shared helpers are compiled once per file that uses them.
#![allow(clippy::duplicate_mod)]

#[path = "architecture_map.rs"]
mod architecture_map;
#[path = "layers.rs"]
mod layers;
#[path = "test_targets.rs"]
mod test_targets;
