#!/usr/bin/env bash
# Runs the FMU Compliance Checker (modelica-tools/FMUComplianceChecker, built from source
# with FMI Library) on every packaged FMU (target/fmu/*.fmu), in co-simulation and in model
# exchange, and fails when the checker or the FMU reports an error or a warning.
#
#   bash scripts/fmucheck.sh PATH_TO_fmuCheck VERSION
#
# VERSION is what docs/compatibility.md shows (the checker built from a Git checkout calls
# itself "Test"), e.g. "2.0.4 (FMI Library 2.0.3)". Co-simulation steps at each FMU's
# DefaultExperiment step, which divides the controllers' sample times; model exchange takes
# the checker's explicit Euler at 10 us, below twice the plants' electrical time constant
# (23 us). On success the runs become the checker's records in
# tests/compatibility/outside.json (scripts/compatibility.py outside).
set -euo pipefail

if [ "$#" -ne 2 ]; then
    echo "usage: $0 PATH_TO_fmuCheck VERSION" >&2
    exit 2
fi
CHECK="$(command -v "$1" || true)"
if [ -z "$CHECK" ] || ! [ -x "$CHECK" ]; then
    echo "$1: not an executable" >&2
    exit 2
fi
VERSION="$2"
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
case "$TARGET" in /*) ;; *) TARGET="$ROOT/$TARGET" ;; esac

shopt -s nullglob
fmus=("$TARGET"/fmu/*.fmu)
if [ "${#fmus[@]}" -eq 0 ]; then
    echo "no FMUs in $TARGET/fmu: run 'cargo run --release -- package' first" >&2
    exit 1
fi
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT

status=0
records="$WORK/records.json"
echo "[" >"$records"
first=1
for fmu in "${fmus[@]}"; do
    name="$(basename "$fmu" .fmu)"
    step="$(python3 -c 'import sys, zipfile, re; x = zipfile.ZipFile(sys.argv[1]).read("modelDescription.xml").decode(); print(re.search(r"<DefaultExperiment[^>]*stepSize=\"([^\"]+)\"", x).group(1))' "$fmu")"
    for kind in cs me; do
        h="$step"
        [ "$kind" = me ] && h=1e-5
        log="$WORK/$name.$kind.log"
        if ! "$CHECK" -k "$kind" -s 1 -h "$h" -l 3 -o "$WORK/$name.$kind.csv" "$fmu" >"$log" 2>&1; then
            echo "$name ($kind): fmuCheck failed:" >&2
            tail -n 20 "$log" >&2
            status=1
            continue
        fi
        # The summary: "N warning(s) and error(s)" from the FMU, then the checker's own.
        reported="$(grep -A1 '^FMU reported:' "$log" | tail -n 1 | awk '{print $1}')"
        warnings="$(awk '/^Checker reported:/ {f=1} f && /Warning\(s\)/ {print $1; exit}' "$log")"
        errors="$(awk '/^Checker reported:/ {f=1} f && /Error\(s\)/ {print $1; exit}' "$log")"
        printf '%-26s %s: FMU %s, checker %s warnings %s errors\n' "$name" "$kind" \
            "${reported:-?}" "${warnings:-?}" "${errors:-?}"
        if [ "${reported:-1}" != 0 ] || [ "${warnings:-1}" != 0 ] || [ "${errors:-1}" != 0 ]; then
            grep -iE 'warning|error' "$log" | head -n 10 >&2
            status=1
            continue
        fi
        interface="co-simulation"
        [ "$kind" = me ] && interface="model exchange"
        [ "$first" = 1 ] || echo "," >>"$records"
        first=0
        printf '{"importer": "FMU Compliance Checker", "version": "%s", "interface": "%s", "platform": "linux64", "check": "fmuCheck -k %s over 1 s: no warning or error from the checker or the FMU", "subject": "%s", "test": "scripts/fmucheck.sh", "date": "%s"}\n' \
            "$VERSION" "$interface" "$kind" "$name" "$(date -u +%Y-%m-%d)" >>"$records"
    done
done
echo "]" >>"$records"
if [ "$status" -eq 0 ]; then
    python3 "$ROOT/scripts/compatibility.py" outside "FMU Compliance Checker" "$records"
fi
exit "$status"
