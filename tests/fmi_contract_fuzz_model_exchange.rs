//! The FMI 2.0 call-sequence fuzzer in model exchange (FMI 2.0.4 section 3.2.3): every FMU
//! of `fmu_models::ALL` instantiated with `fmi2ModelExchange`, driven through
//! Instantiated, Initialization Mode, Event Mode, Continuous-Time Mode and Terminated by
//! seeded random calls (the state vector, event indicators and nominals with arrays of
//! the declared length, one off or NULL; NaN and far-off states; `fmi2SetTime` backwards
//! and past events; the event iteration; directional derivatives; FMU states across modes
//! and into a co-simulation instance). The campaign must reach Event Mode and
//! Continuous-Time Mode. The generator, the oracle and the campaign are shared with
//! `fmi_contract_fuzz_co_simulation.rs` (tests/common/fuzz/).
//!
//! `cargo test --release --test fmi_contract_fuzz_model_exchange` runs, on every FMU, the
//! odd seeds among the `FUZZ_SEQUENCES` seeds (200 by default: 100 sequences of 60 calls)
//! from seed `FUZZ_SEED` (1); `scripts/fuzz.sh` runs a longer campaign.

mod common;
#[path = "common/fuzz/mod.rs"]
mod fuzz;

fn main() {
    fuzz::campaign(fuzz::Interface::Me, "fmi_contract_fuzz_model_exchange");
}
