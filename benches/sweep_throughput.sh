#!/usr/bin/env bash
# Runs per second of the sweep engine on one and on two threads, against one
# `diffdrive simulate` process per run (what a shell loop over parameter values costs),
# all on the same 10 s uneven PI loop at 1 ms, measured in one go so the ratios compare.
#   bash benches/sweep_throughput.sh [RUNS]
set -euo pipefail
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$ROOT"
RUNS="${1:-40}"
cargo build --release --quiet
BIN=target/release/diffdrive
[ -f target/ssp/uneven_pi.ssp ] || "$BIN" package >/dev/null
TMP="$(mktemp -d)"
trap 'rm -rf "$TMP"' EXIT
cat >"$TMP/spec.toml" <<SPEC
system = "$ROOT/target/ssp/uneven_pi.ssp"
stop = 10.0
step = 0.001
[[parameters]]
name = "robot.M"
grid = { from = 0.3, to = 0.7, count = $RUNS }
SPEC
now() { date +%s.%N; }
rate() { python3 -c "print(f'{$1 / ($3 - $2):.1f}')"; }
t0=$(now); "$BIN" sweep "$TMP/spec.toml" --threads 1 -o "$TMP/one.csv" >/dev/null; t1=$(now)
"$BIN" sweep "$TMP/spec.toml" --threads 2 -o "$TMP/two.csv" >/dev/null; t2=$(now)
N=$((RUNS / 4 > 0 ? RUNS / 4 : 1))
for i in $(seq 1 "$N"); do
    "$BIN" simulate target/ssp/uneven_pi.ssp --stop 10 --step 0.001 \
        --record robot.x,robot.y -o "$TMP/p.csv" >/dev/null
done
t3=$(now)
cmp -s "$TMP/one.csv" "$TMP/two.csv" || { echo "one and two threads differ" >&2; exit 1; }
one=$(rate "$RUNS" "$t0" "$t1"); two=$(rate "$RUNS" "$t1" "$t2"); proc=$(rate "$N" "$t2" "$t3")
echo "sweep engine, 1 thread:        $one runs/s ($RUNS runs, load included)"
echo "sweep engine, 2 threads:       $two runs/s (the same table, byte for byte)"
echo "one simulate process per run:  $proc runs/s ($N runs)"
python3 -c "print(f'2 threads / 1 thread: {$two / $one:.2f} x; 1 thread / one process per run: {$one / $proc:.2f} x')"
