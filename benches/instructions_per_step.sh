#!/bin/bash
# Instructions the master executes per communication point of the PI loop, counted by
# valgrind's callgrind inside `Simulation::run` only (start-up and CSV writing excluded).
# Unlike a timing it does not depend on the machine's load, so it compares builds exactly.
# Not a test.
#
#     cargo run --release -- package
#     bash benches/instructions_per_step.sh        # needs valgrind
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
target="${CARGO_TARGET_DIR:-$root/target}"
binary="$target/release/diffdrive"
ssp="$target/ssp/pi_loop.ssp"
record=robot.x,robot.y,robot.phi,navigator.rho,navigator.alpha,navigator.beta,pi_R.u,pi_L.u
command -v valgrind >/dev/null || { echo "valgrind is not installed" >&2; exit 1; }
for f in "$binary" "$ssp"; do
    [ -f "$f" ] || { echo "$f is missing: run cargo run --release -- package" >&2; exit 1; }
done
out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
# The difference of a 2 s and a 4 s run is 2000 communication points of the same loop.
# Two spellings of the one method: the run in master/run.rs, and in master/mod.rs (builds
# before the master took its layers), so older builds compare too.
count() {
    valgrind --tool=callgrind "--toggle-collect=*master::Simulation::run" \
        "--toggle-collect=*master::run::<impl diffdrive::master::Simulation>::run" \
        --callgrind-out-file="$out/cg.$1" "$binary" simulate "$ssp" --stop "$1" \
        --record "$record" -o /dev/null 2>&1 | awk '/Collected/ {print $4}'
}
short="$(count 2)"
long="$(count 4)"
echo "PI loop at h = 1 ms, recording 8 variables: $(( (long - short) / 2000 )) instructions per communication point"
