#!/bin/bash
# What a sweep unpacks and what its threads cost: the peak size of its TMPDIR, its wall
# time and its peak memory for a sweep of the uneven PI loop (1 s at 1 ms) over RUNS
# masses (default 16) on each of THREADS (default "2 8"; e.g. "2 1000000" asks for far
# more threads than cores). The system is unpacked once per process and its workers share
# it; at most one thread per core and per run is started. Not a test; a second binary
# (DIFFDRIVE_BASELINE=path/to/diffdrive) is measured beside the current one, alternating,
# on the same archives.
#
#     cargo run --release -- package
#     bash benches/sweep_unpacking.sh
#     RUNS=200 THREADS="2 1000000" bash benches/sweep_unpacking.sh
set -euo pipefail
root="$(cd "$(dirname "$0")/.." && pwd)"
target="${CARGO_TARGET_DIR:-$root/target}"
binary="$target/release/diffdrive"
runs="${RUNS:-16}"
[ -f "$target/ssp/uneven_pi.ssp" ] || { echo "run cargo run --release -- package first" >&2; exit 1; }
[ -x /usr/bin/time ] || { echo "needs /usr/bin/time (GNU time) for the peak memory" >&2; exit 1; }
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
cat >"$work/spec.toml" <<SPEC
system = "uneven_pi"
stop = 1.0
step = 0.001
metrics = ["final_position_error", "energy"]
[[parameters]]
name = "robot.M"
grid = { from = 0.3, to = 1.0, count = $runs }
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
    TMPDIR="$tmp" DIFFDRIVE_SSP_DIR="$target/ssp" /usr/bin/time -f '%M' -o "$work/rss" \
        "$1" sweep "$work/spec.toml" --threads "$3" -o "$work/out_$2.csv" >/dev/null 2>&1
    t1=$(date +%s.%N)
    rm -f "$flag"; wait
    printf '%-9s %s runs, threads=%s: %.3f s, peak TMPDIR %s kB, max RSS %s kB\n' "$2" "$runs" \
        "$3" "$(echo "$t1 - $t0" | bc)" "$(cat "$work/peak")" "$(tail -1 "$work/rss")"
}
for threads in ${THREADS:-2 8}; do
    for _ in 1 2 3; do
        [ -n "${DIFFDRIVE_BASELINE:-}" ] && measure "$DIFFDRIVE_BASELINE" baseline "$threads"
        measure "$binary" current "$threads"
    done
done
if [ -n "${DIFFDRIVE_BASELINE:-}" ] && ! cmp -s "$work/out_baseline.csv" "$work/out_current.csv"; then
    echo "the two binaries' tables differ" >&2
    exit 1
fi
