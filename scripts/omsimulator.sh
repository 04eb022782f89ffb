#!/usr/bin/env bash
# Runs every shipped system (target/ssp/*.ssp) through OpenModelica's OMSimulator and
# through the project's master, and prints the robot's final position from both and the
# difference; then the PI and neural loops with every FMU in model exchange, as OMSimulator
# strongly coupled systems (its CVODE), against the master at the sample instants.
#
#   bash scripts/omsimulator.sh PATH_TO_OMSimulator
#
# The systems must be packaged (cargo run --release -- package); the master is
# target/release/diffdrive, built when missing. OMSimulator reads the step from the
# system's org.openmodelica annotation (oms:FixedStepMaster, 1 ms) and is given the stop
# time of its DefaultExperiment; the master takes the same 1 ms step here. Exit status 1 when
# OMSimulator fails on a system or a position differs by more than $TOLERANCE (default
# 1e-6 m). When every system passes, the runs become OMSimulator's records in
# tests/compatibility/outside.json (scripts/compatibility.py outside), which
# docs/compatibility.md shows.
set -euo pipefail

if [ "$#" -ne 1 ]; then
    echo "usage: $0 PATH_TO_OMSimulator" >&2
    exit 2
fi
OMS="$(command -v "$1" || true)"
if [ -z "$OMS" ] || ! [ -x "$OMS" ]; then
    echo "$1: not an executable" >&2
    exit 2
fi
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"
case "$TARGET" in /*) ;; *) TARGET="$ROOT/$TARGET" ;; esac
TOLERANCE="${TOLERANCE:-1e-6}"

shopt -s nullglob
systems=("$TARGET"/ssp/*.ssp)
if [ "${#systems[@]}" -eq 0 ]; then
    echo "no systems in $TARGET/ssp: run 'cargo run --release -- package' first" >&2
    exit 1
fi
MASTER="$TARGET/release/diffdrive"
if ! [ -x "$MASTER" ]; then
    (cd "$ROOT" && cargo build --release --bin diffdrive)
fi

WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
"$OMS" --version 2>/dev/null | head -n 1 || true

status=0
cs_ok=()
me_ok=()
printf '%-22s %-10s %22s %22s %12s\n' system tool x y "|dpos| [m]"
for ssp in "${systems[@]}"; do
    name="$(basename "$ssp" .ssp)"
    dir="$WORK/$name"
    mkdir -p "$dir"
    "$MASTER" simulate "$ssp" --step 0.001 --record robot.x,robot.y -o "$dir/master.csv" \
        2>"$dir/master.log"
    # The stop time of the system's DefaultExperiment, which OMSimulator's command line
    # does not take from the file (it stops at 1 s without --stopTime).
    stop="$(python3 -c 'import sys, zipfile; sys.stdout.write(zipfile.ZipFile(sys.argv[1]).read("SystemStructure.ssd").decode())' "$ssp" |
        sed -n 's/.*<ssd:DefaultExperiment[^>]*stopTime="\([^"]*\)".*/\1/p' | head -n 1)"
    # OMSimulator writes its result where it runs; --resultFile names it.
    if ! (cd "$dir" && "$OMS" --resultFile=oms.csv --stopTime="${stop:-10}" "$ssp" \
        >"$dir/oms.log" 2>&1); then
        echo "$name: OMSimulator failed:" >&2
        tail -n 20 "$dir/oms.log" >&2
        status=1
        continue
    fi
    if ! python3 - "$name" "$dir/master.csv" "$dir/oms.csv" "$TOLERANCE" <<'EOF'; then
import csv
import math
import sys

name, master, oms, tol = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])


def final(path, suffixes):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header = [h.strip().strip('"') for h in rows[0]]
    last = rows[-1]
    out = []
    for s in suffixes:
        cols = [i for i, h in enumerate(header) if h == s or h.endswith("." + s)]
        if not cols:
            sys.exit(f"{name}: {path} has no column {s} (columns: {', '.join(header[:8])} ...)")
        out.append(float(last[cols[0]]))
    return out, float(last[0])


(mx, my), mt = final(master, ["robot.x", "robot.y"])
(ox, oy), ot = final(oms, ["robot.x", "robot.y"])
d = math.hypot(mx - ox, my - oy)
print(f"{name:<22} {'master':<10} {mx:22.15f} {my:22.15f}")
print(f"{'':<22} {'OMSimulator':<10} {ox:22.15f} {oy:22.15f} {d:12.3e}   (t = {mt:g} s / {ot:g} s)")
if abs(mt - ot) > 1e-9 or not d <= tol:
    sys.exit(f"{name}: OMSimulator and the master differ by {d:.3e} m")
EOF
        status=1
    else
        cs_ok+=("$name")
    fi
done

# Model exchange: the PI and neural loops rebuilt as OMSimulator strongly coupled systems
# (every FMU in model exchange, the robot under OMSimulator's CVODE at rtol 1e-8, the
# controllers' time events), from each system's own components, connections and inline
# parameters, against the master at the 2 ms sample instants.
TOLERANCE_ME="${TOLERANCE_ME:-1e-5}"
echo
echo "model exchange (OMSimulator strongly coupled system, CVODE rtol 1e-8) against the master:"
for name in pi_loop neural_loop; do
    ssp="$TARGET/ssp/$name.ssp"
    dir="$WORK/me_$name"
    mkdir -p "$dir/tmp"
    "$MASTER" simulate "$ssp" --step 0.001 --record robot.x,robot.y -o "$dir/master.csv" \
        2>"$dir/master.log"
    python3 - "$ssp" "$dir" >"$dir/loop.lua" <<'EOF'
import sys
import xml.etree.ElementTree as ET
import zipfile

ssp, work = sys.argv[1], sys.argv[2]
ns = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues"}
with zipfile.ZipFile(ssp) as z:
    z.extractall(work)
    system = ET.fromstring(z.read("SystemStructure.ssd")).find("ssd:System", ns)
print('oms_setTempDirectory("%s/tmp")' % work)
print('oms_newModel("m")')
print('oms_addSystem("m.root", oms_system_sc)')
for c in system.find("ssd:Elements", ns).findall("ssd:Component", ns):
    name = c.get("name")
    print('oms_addSubModel("m.root.%s", "%s/%s")' % (name, work, c.get("source")))
    for p in c.iter("{%s}Parameter" % ns["ssv"]):
        real = p.find("ssv:Real", ns)
        if real is not None:
            print('oms_setReal("m.root.%s.%s", %s)' % (name, p.get("name"), real.get("value")))
for c in system.find("ssd:Connections", ns).findall("ssd:Connection", ns):
    print('oms_addConnection("m.root.%s.%s", "m.root.%s.%s")'
          % (c.get("startElement"), c.get("startConnector"), c.get("endElement"), c.get("endConnector")))
print('oms_setSolver("m.root", oms_solver_sc_cvode)')
print('oms_setTolerance("m.root", 1e-8)')
print('oms_setVariableStepSize("m.root", 1e-6, 1e-12, 1e-3)')
print('oms_setResultFile("m", "%s/oms.csv")' % work)
print('oms_setStopTime("m", 10.0)')
for call in ("instantiate", "initialize", "simulate", "terminate", "delete"):
    print('oms_%s("m")' % call)
EOF
    if ! (cd "$dir" && "$OMS" loop.lua >"$dir/oms.log" 2>&1) || grep -q "^error:" "$dir/oms.log"; then
        echo "$name: OMSimulator failed in model exchange:" >&2
        tail -n 20 "$dir/oms.log" >&2
        status=1
        continue
    fi
    if ! python3 - "$name" "$dir/master.csv" "$dir/oms.csv" "$TOLERANCE_ME" <<'EOF'; then
import csv
import sys

name, master, oms, tol = sys.argv[1], sys.argv[2], sys.argv[3], float(sys.argv[4])


def path(file, x, y):
    with open(file, newline="") as f:
        rows = list(csv.reader(f))
    header = [h.strip() for h in rows[0]]
    ix, iy = header.index(x), header.index(y)
    # At an event time the last row is the one after the event.
    return {round(float(r[0]), 6): (float(r[ix]), float(r[iy])) for r in rows[1:]}


cs = path(master, "robot.x", "robot.y")
me = path(oms, "m.root.robot.x", "m.root.robot.y")
instants = [t for t in (round(k * 0.002, 6) for k in range(5001)) if t in cs and t in me]
worst, at = max((max(abs(me[t][0] - cs[t][0]), abs(me[t][1] - cs[t][1])), t) for t in instants)
end = max(abs(a - b) for a, b in zip(me[10.0], cs[10.0]))
print(f"{name:<22} {len(instants)} instants: largest |dpos| {worst:.2e} m (t = {at:g} s), "
      f"at 10 s {end:.2e} m")
if len(instants) < 5000 or not worst <= tol:
    sys.exit(f"{name}: OMSimulator's model exchange and the master differ by {worst:.3e} m")
EOF
        status=1
    else
        me_ok+=("$name")
    fi
done
if [ "$status" -eq 0 ]; then
    version="$("$OMS" --version 2>/dev/null | head -n 1 | sed -n 's/^OMSimulator v\([^ ]*\)-linux.*/\1/p')"
    python3 - "${version:-unknown}" "$TOLERANCE" "$TOLERANCE_ME" "${cs_ok[*]}" "${me_ok[*]}" \
        >"$WORK/records.json" <<'EOF'
import datetime
import json
import sys

version, tol, tol_me, cs, me = sys.argv[1:6]
date = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d")
common = dict(importer="OMSimulator", version=version, platform="linux64",
              test="scripts/omsimulator.sh", date=date)
records = [dict(common, interface="SSP", subject=f"{n}.ssp",
                check=f"the .ssp as it is, 1 ms: final position equals the master's within {tol} m")
           for n in cs.split()]
records += [dict(common, interface="model exchange", subject=f"{n}.ssp",
                 check="rebuilt as a strongly coupled system (CVODE, rtol 1e-8): the path equals "
                       f"the master's within {tol_me} m at the sample instants")
            for n in me.split()]
json.dump(records, sys.stdout)
EOF
    python3 "$ROOT/scripts/compatibility.py" outside OMSimulator "$WORK/records.json"
fi
exit "$status"
