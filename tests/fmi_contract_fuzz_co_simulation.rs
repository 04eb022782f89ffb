//! The FMI 2.0 call-sequence fuzzer in co-simulation (FMI 2.0.4 section 4.2.4): every FMU
//! of `fmu_models::ALL` instantiated with `fmi2CoSimulation`, driven through
//! Instantiated, Initialization Mode, stepComplete, stepFailed and Terminated by seeded
//! random calls (`fmi2DoStep`, values set and read, FMU states, resets, logging), with
//! the calls of model exchange among them, each of which must be refused. The campaign
//! must reach stepComplete. The generator, the oracle and the campaign are shared with
//! `fmi_contract_fuzz_model_exchange.rs` (tests/common/fuzz/).
//!
//! `cargo test --release --test fmi_contract_fuzz_co_simulation` runs, on every FMU, the
//! even seeds among the `FUZZ_SEQUENCES` seeds (200 by default: 100 sequences of 60 calls)
//! from seed `FUZZ_SEED` (1); `scripts/fuzz.sh` runs a longer campaign.

mod common;
#[path = "common/fuzz/mod.rs"]
mod fuzz;

fn main() {
    fuzz::campaign(fuzz::Interface::Cs, "fmi_contract_fuzz_co_simulation");
}
