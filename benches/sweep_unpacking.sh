#!/bin/bash
# What a sweep unpacks: the peak size of its TMPDIR and the wall time of a 16-run sweep of
# the uneven PI loop (1 s at 1 ms) on 2 and 8 threads. The system is checked and unpacked
# once and its workers share it, so the peak should not grow with the threads. Not a test;
# a second binary (DIFFDRIVE_BASELINE=path/to/diffdrive) is measured beside the current one,
# alternating, on the same archives.
#
#     cargo run --release -- package
#     bash benches/sweep_unpacking.sh
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
target="${CARGO_TARGET_DIR:-$root/target}"
binary="$target/release/diffdrive"
[ -f "$target/ssp/uneven_pi.ssp" ] || { echo "run cargo run --release -- package first" >&2; exit 1; }
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cat >"$work/spec.toml" <<SPEC
system = "uneven_pi"
stop = 1.0
step = 0.001
metrics = ["final_position_error", "energy"]
[[parameters]]
name = "robot.M"
grid = { from = 0.3, to = 1.0, count = 16 }
SPEC
measure() { # binary label threads
    local tmp="$work/tmp_$2" flag="$work/running"
    mkdir -p "$tmp" && touch "$flag" && echo 0 >"$work/peak"
    (peak=0; while [ -e "$flag" ]; do
        s=$(du -sk "$tmp" 2>/dev/null | cut -f1)
        if [ "${s:-0}" -gt "$peak" ]; then peak=$s; echo "$peak" >"$work/peak"; fi
        sleep 0.005
    done) &
    sleep 0.05
    local t0 t1
    t0=$(date +%s.%N)
    TMPDIR="$tmp" DIFFDRIVE_SSP_DIR="$target/ssp" "$1" sweep "$work/spec.toml" --threads "$3" \
        -o "$work/out_$2.csv" >/dev/null 2>&1
    t1=$(date +%s.%N)
    rm -f "$flag"; wait
    printf '%-9s threads=%s: %.3f s, peak TMPDIR %s kB\n' "$2" "$3" "$(echo "$t1 - $t0" | bc)" "$(cat "$work/peak")"
}
for threads in 2 8; do
    for _ in 1 2 3; do
        [ -n "${DIFFDRIVE_BASELINE:-}" ] && measure "$DIFFDRIVE_BASELINE" baseline "$threads"
        measure "$binary" current "$threads"
    done
done
