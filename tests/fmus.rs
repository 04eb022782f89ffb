//! The FMUs through their C ABI and in importers: the FMI 2.0 contract of each
//! interface, the `fmi` crate's and the project's importers, the descriptions, the FMU
//! crates and their licenses.
//!
//! One test binary for several files (each a module, as it was its own crate): a release
//! test binary costs seconds to build and link, so the files share one. Cargo.toml lists
//! the targets (`autotests = false`); `tests/test_targets.rs` checks that none is left out.

// Each file keeps its own `mod common;` (and `#[path]` helpers), as a crate of its own
// would: the shared helpers are compiled once per file that uses them.
#![allow(clippy::duplicate_mod)]

#[path = "fmi_contract_calls.rs"]
mod fmi_contract_calls;
#[path = "fmi_contract_controllers.rs"]
mod fmi_contract_controllers;
#[path = "fmi_contract_feedthrough.rs"]
mod fmi_contract_feedthrough;
#[path = "fmi_contract_large_times.rs"]
mod fmi_contract_large_times;
#[path = "fmi_contract_valgrind.rs"]
mod fmi_contract_valgrind;
#[path = "fmu_crates.rs"]
mod fmu_crates;
#[path = "fmu_licenses.rs"]
mod fmu_licenses;
#[path = "fmu_reference_results.rs"]
mod fmu_reference_results;
#[path = "import_fmi_crate.rs"]
mod import_fmi_crate;
#[path = "importer_model_exchange.rs"]
mod importer_model_exchange;
#[path = "model_descriptions.rs"]
mod model_descriptions;
