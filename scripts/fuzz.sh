#!/usr/bin/env bash
# A longer campaign of the FMI call-sequence fuzzer than the test command runs (200
# sequences per FMU there): every FMU of the project, one child process per sequence,
# the counts of sequences, calls, crashes, hangs and answers that break the FMI 2.0
# state table printed at the end. Not part of the test command.
#
#     bash scripts/fuzz.sh [SEQUENCES_PER_FMU [FIRST_SEED]]     # default 5000, seed 1
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")/.."
export BINDGEN_EXTRA_CLANG_ARGS="${BINDGEN_EXTRA_CLANG_ARGS:--I$(gcc -print-file-name=include)}"
FUZZ_SEQUENCES="${1:-5000}" FUZZ_SEED="${2:-1}" cargo test --release --test fmi_contract_fuzz
