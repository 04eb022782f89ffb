#!/usr/bin/env bash
# Longer campaigns of the two fuzzers than the test command runs: the FMI call-sequence
# fuzzer (200 sequences per FMU there, half co-simulation, half model exchange; every FMU
# of the project, one child process per sequence, the counts of sequences, calls, crashes,
# hangs and answers that break the FMI 2.0 state tables printed at the end, per FMU and
# interface), then the system-archive fuzzer (120 mutated systems there, each run by
# `diffdrive simulate`). Not part of the test command.
#
#     bash scripts/fuzz.sh [SEQUENCES_PER_FMU [FIRST_SEED [SYSTEMS]]]   # 5000, 1, 3000
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
export BINDGEN_EXTRA_CLANG_ARGS="${BINDGEN_EXTRA_CLANG_ARGS:--I$(gcc -print-file-name=include)}"
FUZZ_SEQUENCES="${1:-5000}" FUZZ_SEED="${2:-1}" cargo test --release \
    --test fmi_contract_fuzz_co_simulation --test fmi_contract_fuzz_model_exchange
FUZZ_SYSTEMS="${3:-3000}" FUZZ_SEED="${2:-1}" cargo test --release --test ssp_fuzz -- --nocapture
