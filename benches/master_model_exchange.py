"""The master's model exchange against its co-simulation, and against OMSimulator's
strongly coupled systems: what integrating the plant costs, and how close it comes to the
co-simulation loop. Not a test.

    cargo run --release -- package
    cargo test --release --test c_me_fmus     # the C VanDerPol FMU (target/c_me_fmus/)
    python3 benches/master_model_exchange.py [--runs 5] [--omsimulator PATH] [--parts ...]

Every run is a `diffdrive simulate` process (target/release/diffdrive, or
$CARGO_TARGET_DIR's) recording robot.x, robot.y and robot.phi at every communication
point (1 ms); the runs go round robin, --runs rounds, so that the cases of one run of the
script share the machine's state and compare as ratios. Parts (--parts, comma-separated):

- loops: the PI loop as co-simulation (pi_loop.ssp), with the plant in model exchange
  (pi_loop_me.ssp: the robot under the master's BDF, the controllers, the navigator and
  the reference co-simulation FMUs) at the default rtol and at 1e-8, with every component
  in model exchange (pi_loop_all_me.ssp); the neural loop as co-simulation and with the
  plant in model exchange (neural_loop(_me).ssp).
- fixed: the PI loop with the plant in model exchange under fixed-step RK4 at several
  steps (--rk4-steps), beside the BDF: accuracy against cost.
- jacobian: the BDF's Jacobian action from the FMU's directional derivatives against
  forward differences of the right-hand side, on the same FMU, its description once as
  packaged (providesDirectionalDerivative="true") and once rewritten to "false": the PI
  loop with the plant in model exchange, and the C test FMU VanDerPol (tests/c/me_models.c,
  mu = 1000, stiff; 3300 s, two relaxation periods, at a 0.5 s communication step).
- oms: the same PI loop in OMSimulator (--omsimulator, else $OMSIMULATOR, else
  OMSimulator on PATH; skipped with a note when there is none): as co-simulation (a weakly
  coupled system of the five FMUs, its fixed 1 ms step), with the plant in model
  exchange (the robot in a strongly coupled subsystem under OMSimulator's CVODE, rtol as
  ours, its largest step the 1 ms communication step, and once 0.1 ms, inside the weakly
  coupled system of the others), and with every component in model exchange (one strongly
  coupled system, as scripts/omsimulator.sh runs it). Each from a Lua script written from
  the system's SSD (components, connections, inline parameters), recording the same three
  variables. OMSimulator asks CVODE for each communication point without a stop time, so
  CVODE's last step there may reach past it on the held input and the next interval goes
  on from that step: the 0.1 ms row shows the error shrinking with the largest step.

The figures:

- run: the time of the run per simulated second, median of the rounds: the master's own
  figure (the `in ... s` of its summary: initialisation, the loop and the CSV, without
  unpacking and loading); OMSimulator's, the CPU time of oms_initialize and oms_simulate
  (os.clock in the Lua script; one thread, its --numProcs default). x CS: that over the
  co-simulation run of the same loop in the same tool.
- process: the wall time of the whole process per simulated second (unpacking, loading
  and instantiating included), median of the rounds.
- steps, rej, rhs, jac, jv, events: from the master's `note: model exchange:` line, per
  simulated second: solver steps, rejected steps, right-hand sides (fmi2GetDerivatives
  rounds, difference quotients included), Jacobians (the linear solver's setups),
  Jacobian-vector products, and time/state/step events. OMSimulator's CVODE: NumSteps,
  NumErrTestFails, NumRhsEvals and NumLinSolvSetups of its `Final Statistics`, which
  CVodeReInit zeroes at every event: the counts after the last event only, marked `>=`.
- max |dx| |dy| |dphi|: the largest difference of robot.x [m], robot.y [m], robot.phi
  [rad] from the co-simulation loop's recording (the master's, 1 ms) over the 10,001
  communication points (OMSimulator's result file has 12 significant digits).

Under each part: the master's `--show-order` line of each model-exchange system (the
solver, its tolerances and the Jacobian's source).
"""

import argparse
import csv
import io
import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO_ROOT / "target"))
TARGET = TARGET if TARGET.is_absolute() else REPO_ROOT / TARGET
BINARY = TARGET / "release" / "diffdrive"
SSP_DIR = TARGET / "ssp"
C_ME_FMUS = TARGET / "c_me_fmus"
RECORD = ("robot.x", "robot.y", "robot.phi")
NS = {"ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
      "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
      "oms": "https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd"}
NOTE = re.compile(
    r"model exchange: (\d+) solver steps \((\d+) rejected\), (\d+) right-hand sides, (\d+) "
    r"Jacobians \((\d+) Jacobian-vector products\), (\d+) time, (\d+) state and (\d+) step events")
STATS = ("steps", "rejected", "rhs", "jacobians", "jv", "time_events", "state_events",
         "step_events")
SUMMARY = re.compile(r": ([0-9.e+-]+) s at h = [0-9.e+-]+ s in ([0-9.e+-]+) s")


class Case:
    """One configuration, run once per round."""

    def __init__(self, label, command, stop, reference=None, baseline=None, columns=RECORD,
                 tool="master", cwd=None):
        self.label, self.command, self.stop = label, command, stop
        self.reference = reference  # the co-simulation Case the recording is compared with
        self.baseline = baseline  # the Case of the "x CS" ratio (default: reference)
        self.columns = columns  # the recorded names of x, y, phi
        self.tool, self.cwd = tool, cwd
        self.runs, self.procs = [], []
        self.stats = None
        self.error = None
        self.csv = None


def run_case(case, work):
    """One run of `case`: its timings appended, its statistics and recording kept."""
    if case.tool == "oms":
        out = case.cwd / "oms.csv"  # where the Lua script has OMSimulator write
    else:
        out = work / f"{re.sub(r'[^A-Za-z0-9]+', '_', case.label)}.csv"
    command = [str(a).replace("{out}", str(out)) for a in case.command]
    started = time.perf_counter()
    p = subprocess.run(command, capture_output=True, text=True, cwd=case.cwd or work)
    wall = time.perf_counter() - started
    text = p.stdout + p.stderr
    if case.tool == "master":
        if p.returncode != 0:
            case.error = next((ln for ln in p.stderr.splitlines() if ln.startswith("error")),
                              p.stderr.strip()[-300:])
            return
        m = SUMMARY.search(p.stdout)
        run = float(m.group(2))
        n = NOTE.search(p.stderr)
        case.stats = dict(zip(STATS, map(int, n.groups()))) if n else None
    else:
        m = re.search(r"oms run: ([0-9.e+-]+) s", text)
        if p.returncode != 0 or m is None or re.search(r"^error:", text, re.M):
            case.error = "OMSimulator failed: " + " | ".join(
                ln.strip() for ln in text.splitlines() if "error" in ln.lower())[:300]
            return
        run = float(m.group(1))
        f = re.search(r"NumSteps = (\d+) NumRhsEvals\s*= (\d+) NumLinSolvSetups = (\d+)\s+"
                      r"NumNonlinSolvIters = (\d+) NumNonlinSolvConvFails = (\d+) "
                      r"NumErrTestFails = (\d+)", text)
        case.stats = None if f is None else {
            "steps": int(f.group(1)), "rhs": int(f.group(2)), "jacobians": int(f.group(3)),
            "rejected": int(f.group(6)), "partial": True}
    case.runs.append(run)
    case.procs.append(wall)
    if case.csv is None:
        case.csv = read_csv(out, case.columns)
    out.unlink(missing_ok=True)


def read_csv(path, columns):
    """{time rounded to 1 us: (x, y, phi)}, the last row of a time winning (OMSimulator
    writes an event's left and right limits)."""
    with open(path, newline="") as f:
        rows = csv.reader(f)
        header = [h.strip().strip('"') for h in next(rows)]
        idx = [header.index(c) for c in columns]
        return {round(float(r[0]), 6): tuple(float(r[i]) for i in idx) for r in rows if r}


def differences(run, reference):
    """The largest |difference| of x, y and phi at the common times, and their count."""
    common = [t for t in reference if t in run]
    worst = [max(abs(run[t][k] - reference[t][k]) for t in common) for k in range(3)]
    return worst, len(common)


def describe(ssp, args, stop=0.001):
    """The master's --show-order line about the model-exchange group."""
    p = subprocess.run([str(BINARY), "simulate", str(ssp), "--show-order", "--stop", str(stop),
                        "-o", os.devnull, *args], capture_output=True, text=True)
    return next((ln for ln in p.stdout.splitlines() if ln.startswith("model exchange:")),
                (p.stdout + p.stderr).strip()[-200:])


def master(ssp, *args, record=RECORD):
    return [str(BINARY), "simulate", str(ssp), "--record", ",".join(record), "-o", "{out}",
            *args]


# --- systems rewritten -----------------------------------------------------------------

def without_directional_derivatives(fmu_bytes):
    """The FMU with its ModelExchange element's providesDirectionalDerivative "false"."""
    src = zipfile.ZipFile(io.BytesIO(fmu_bytes))
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as z:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == "modelDescription.xml":
                text, n = re.subn(r'(<ModelExchange\b[^>]*providesDirectionalDerivative=")true"',
                                  r'\1false"', data.decode())
                if n != 1:
                    sys.exit("the FMU's ModelExchange element declares no directional derivatives")
                data = text.encode()
            z.writestr(info, data)
    return out.getvalue()


def ssp_without_directional(ssp, component_source, dest):
    """A copy of the .ssp whose FMU `component_source` declares no directional derivatives."""
    with zipfile.ZipFile(ssp) as src, zipfile.ZipFile(dest, "w", zipfile.ZIP_DEFLATED) as z:
        for info in src.infolist():
            data = src.read(info)
            if info.filename == component_source:
                data = without_directional_derivatives(data)
            z.writestr(info, data)
    return dest


def van_der_pol_system(fmu_bytes, dest):
    """A system directory of the one VanDerPol component in model exchange."""
    dest.mkdir(parents=True)
    (dest / "resources").mkdir()
    (dest / "resources" / "VanDerPol.fmu").write_bytes(fmu_bytes)
    (dest / "SystemStructure.ssd").write_text("""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="vdp"
    xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
    xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon">
  <ssd:System name="vdp">
    <ssd:Elements>
      <ssd:Component name="unit" source="resources/VanDerPol.fmu" implementation="ModelExchange">
        <ssd:Connectors><ssd:Connector name="x0" kind="output"><ssc:Real/></ssd:Connector></ssd:Connectors>
      </ssd:Component>
    </ssd:Elements>
  </ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="3300"/>
</ssd:SystemStructureDescription>
""")
    return dest / "SystemStructure.ssd"


def van_der_pol_period(recording):
    """The period of x0 between its last two down-crossings of 0 (linear interpolation)."""
    times = sorted(recording)
    x = [recording[t][0] for t in times]
    cross = [t0 + (t1 - t0) * a / (a - b)
             for t0, t1, a, b in zip(times, times[1:], x, x[1:]) if a > 0.0 >= b]
    return cross[-1] - cross[-2] if len(cross) > 1 else math.nan


# --- OMSimulator -----------------------------------------------------------------------

def oms_lua(ssp, work, me, rtol, stop, max_step=None):
    """A Lua script running the system of `ssp` (unpacked into `work`) in OMSimulator: the
    components named in `me` in a strongly coupled system under CVODE (the whole root when
    that is every component), the others in the weakly coupled root; CVODE's largest step
    `max_step` (default: the communication step); robot.x, y, phi to work/oms.csv; the CPU
    time of initialize + simulate printed."""
    with zipfile.ZipFile(ssp) as z:
        z.extractall(work)
        root = ET.fromstring(z.read("SystemStructure.ssd"))
    system = root.find("ssd:System", NS)
    comps = system.find("ssd:Elements", NS).findall("ssd:Component", NS)
    names = [c.get("name") for c in comps]
    master_step = system.find(".//oms:FixedStepMaster", NS)
    step = float(master_step.get("stepSize")) if master_step is not None else 1e-3
    all_me = set(names) <= set(me)
    (work / "tmp").mkdir(exist_ok=True)
    lines = [f'oms_setTempDirectory("{work}/tmp")', 'oms_newModel("m")',
             f'oms_addSystem("m.root", {"oms_system_sc" if all_me else "oms_system_wc"})']
    if me and not all_me:
        lines.append('oms_addSystem("m.root.sc", oms_system_sc)')

    def where(name):
        return f"m.root.sc.{name}" if name in me and not all_me else f"m.root.{name}"

    for c in comps:
        lines.append(f'oms_addSubModel("{where(c.get("name"))}", "{work}/{c.get("source")}")')
        for p in c.iter("{%s}Parameter" % NS["ssv"]):
            for kind, call in (("Real", "oms_setReal"), ("Integer", "oms_setInteger"),
                               ("Boolean", "oms_setBoolean")):
                v = p.find(f"ssv:{kind}", NS)
                if v is not None:
                    value = v.get("value")
                    if kind == "Boolean":
                        value = "true" if value in ("true", "1") else "false"
                    lines.append(f'{call}("{where(c.get("name"))}.{p.get("name")}", {value})')
    made = set()

    def connector(comp, var, causality):
        """The strongly coupled subsystem's connector for comp.var, made once."""
        name = f"m.root.sc.{comp}_{var}"
        if name not in made:
            made.add(name)
            lines.append(f'oms_addConnector("{name}", oms_causality_{causality}, '
                         f'oms_signal_type_real)')
            inner = f"m.root.sc.{comp}.{var}"
            pair = (name, inner) if causality == "input" else (inner, name)
            lines.append('oms_addConnection("%s", "%s")' % pair)
        return name

    for c in system.find("ssd:Connections", NS).findall("ssd:Connection", NS):
        a, av = c.get("startElement"), c.get("startConnector")
        b, bv = c.get("endElement"), c.get("endConnector")
        if all_me or (a in me) == (b in me):
            start, end = f"{where(a)}.{av}", f"{where(b)}.{bv}"
        elif a in me:
            start, end = connector(a, av, "output"), f"m.root.{b}.{bv}"
        else:
            start, end = f"m.root.{a}.{av}", connector(b, bv, "input")
        lines.append(f'oms_addConnection("{start}", "{end}")')
    sc = "m.root" if all_me else "m.root.sc"
    if not all_me:
        lines.append(f'oms_setFixedStepSize("m.root", {step!r})')
    if me:
        lines += [f'oms_setSolver("{sc}", oms_solver_sc_cvode)',
                  f'oms_setTolerance("{sc}", {rtol!r})',
                  f'oms_setVariableStepSize("{sc}", 1e-6, 1e-12, {max_step or step!r})']
    robot = where("robot")
    lines += [f'oms_setResultFile("m", "{work}/oms.csv")',
              'oms_removeSignalsFromResults("m", ".*")',
              f'oms_addSignalsToResults("m", "^{robot.replace(".", "[.]")}[.](x|y|phi)$")',
              f'oms_setStopTime("m", {stop!r})',
              'oms_instantiate("m")',
              'local started = os.clock()',
              'oms_initialize("m")',
              'oms_simulate("m")',
              'print(string.format("oms run: %.6f s", os.clock() - started))',
              'oms_terminate("m")',
              'oms_delete("m")']
    return "\n".join(lines) + "\n", tuple(f"{robot}.{v}" for v in ("x", "y", "phi"))


def find_omsimulator(given):
    for candidate in (given, os.environ.get("OMSIMULATOR"), shutil.which("OMSimulator")):
        if candidate and Path(candidate).is_file() and os.access(candidate, os.X_OK):
            return candidate
    return None


# --- printing --------------------------------------------------------------------------

HEAD = (f"  {'':46} {'run':>9} {'x CS':>6} {'process':>9} {'steps':>8} {'rej':>6} {'rhs':>8} "
        f"{'jac':>7} {'jv':>7} {'events t/s/st':>14}")


def counts(c, per):
    """The solver's counters of `c` divided by `per`, as columns."""
    s = c.stats
    if s is None or (s.get("partial") and s["steps"] == 0):
        return f"{'':8} {'':6} {'':8} {'':7} {'':7} {'':14}"
    ge = ">=" if s.get("partial") else ""

    def col(key, width, digits):
        return f"{ge + format(s[key] / per, f'.{digits}f'):>{width}}" if key in s else " " * width

    digits = 0 if per == 1 else 1
    events = (f"{s['time_events'] / per:.0f}/{s['state_events'] / per:.{digits}f}/"
              f"{s['step_events'] / per:.0f}" if "time_events" in s else "")
    return (f"{col('steps', 8, 0)} {col('rejected', 6, digits)} {col('rhs', 8, 0)} "
            f"{col('jacobians', 7, 0)} {col('jv', 7, 0)} {events:>14}")


def timing(c, per):
    return statistics.median(c.runs) / per, statistics.median(c.procs) / per


def ratio(c):
    base = c.baseline or c.reference
    if base is None or base is c or not base.runs:
        return f"{'1.0' if base is c else '':>6}"
    return f"{statistics.median(c.runs) / statistics.median(base.runs):6.1f}"


def print_table(title, cases, notes=()):
    """Per simulated second, with the accuracy against each case's reference."""
    print(f"\n{title}")
    if cases:
        print(HEAD + f" {'max |dx|':>9} {'max |dy|':>9} {'max |dphi|':>10}")
    for c in cases:
        if c.error:
            print(f"  {c.label:46} failed: {c.error[:160]}")
            continue
        run, proc = timing(c, c.stop)
        if c.reference is not None and c.reference is not c and c.reference.csv is not None:
            (dx, dy, dphi), n = differences(c.csv, c.reference.csv)
            acc = f"{dx:9.1e} {dy:9.1e} {dphi:10.1e}"
            if n != len(c.reference.csv):
                acc += f" ({n} points)"
        else:
            acc = f"{'-':>9} {'-':>9} {'-':>10}"
        print(f"  {c.label:46} {run * 1e3:7.2f}ms {ratio(c)} {proc * 1e3:7.2f}ms "
              f"{counts(c, c.stop)} {acc}")
    for n in notes:
        print(f"  {n}")


def print_totals(cases):
    """Whole runs (the VanDerPol runs), with the period of x0."""
    print(f"  {'totals of the run:':46} {'run':>9} {'':>6} {'process':>9} {'steps':>8} "
          f"{'rej':>6} {'rhs':>8} {'jac':>7} {'jv':>7} {'':14} period of x0")
    for c in cases:
        if c.error:
            print(f"  {c.label:46} failed: {c.error[:160]}")
            continue
        run, proc = timing(c, 1.0)
        print(f"  {c.label:46} {run * 1e3:7.2f}ms {ratio(c)} {proc * 1e3:7.2f}ms "
              f"{counts(c, 1)} {van_der_pol_period(c.csv):.3f} s")


def print_instructions(cases, work):
    """Instructions inside Simulation::run (valgrind's callgrind), independent of the
    machine's load: the co-simulation loop, and each Jacobian source."""
    print("\nInstructions inside Simulation::run (callgrind), the Jacobian's two sources")
    if shutil.which("valgrind") is None:
        print("  valgrind is not installed: left out")
        return
    first = {}
    for c in cases:
        command = [a.replace("{out}", os.devnull) for a in c.command]
        p = subprocess.run(["valgrind", "--tool=callgrind",
                            "--toggle-collect=*master::run::<impl diffdrive::master::Simulation>::run",
                            f"--callgrind-out-file={work / 'callgrind.out'}", *command],
                           capture_output=True, text=True)
        m = re.search(r"Collected : (\d+)", p.stderr)
        if p.returncode != 0 or m is None:
            print(f"  {c.label:46} failed: {p.stderr.strip()[-160:]}")
            continue
        n = int(m.group(1))
        base = first.setdefault(c.label.split(",")[0], n)
        cs = first.get(cases[0].label.split(",")[0]) if c.label.startswith("PI:") else None
        print(f"  {c.label:46} {n / 1e6:10.1f} M, {n / c.stop / 1e6:9.2f} M per simulated "
              f"second, {n / base:5.3f} x the first of its system"
              + (f", {n / cs:5.1f} x CS" if cs else ""))


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=5, help="rounds (the median counts)")
    parser.add_argument("--parts", default="loops,fixed,jacobian,oms",
                        help="comma-separated: loops, fixed, jacobian, oms, instructions (not "
                             "by default: minutes under valgrind)")
    parser.add_argument("--rk4-steps", default="1e-4,5e-5,2.5e-5,1e-5",
                        help="the fixed steps of the RK4 runs [s], comma-separated")
    parser.add_argument("--omsimulator", help="the OMSimulator executable")
    args = parser.parse_args()
    parts = set(args.parts.split(","))
    known = {"loops", "fixed", "jacobian", "oms", "instructions"}
    if parts - known:
        sys.exit(f"unknown parts: {', '.join(sorted(parts - known))}")
    ssp = {n: SSP_DIR / f"{n}.ssp" for n in
           ("pi_loop", "pi_loop_me", "pi_loop_all_me", "neural_loop", "neural_loop_me")}
    for f in [BINARY, *ssp.values()]:
        if not f.is_file():
            sys.exit(f"{f} is missing: run `cargo run --release -- package` first")
    started = time.perf_counter()
    work = Path(tempfile.mkdtemp(prefix="master_me_"))
    stop = 10.0
    try:
        # (title, cases per simulated second, notes, cases as totals)
        tables = []
        cs = Case("PI: CS (h = 1 ms)", master(ssp["pi_loop"]), stop)
        cs.reference = cs
        me = Case("PI: plant ME, bdf, default rtol", master(ssp["pi_loop_me"]), stop,
                  reference=cs)
        me8 = Case("PI: plant ME, bdf, rtol 1e-8", master(ssp["pi_loop_me"], "--rtol", "1e-8"),
                   stop, reference=cs)
        all_me = Case("PI: all ME, bdf, default rtol", master(ssp["pi_loop_all_me"]), stop,
                      reference=cs)
        if "loops" in parts:
            ncs = Case("neural: CS (h = 1 ms)", master(ssp["neural_loop"]), stop)
            ncs.reference = ncs
            nme = Case("neural: plant ME, bdf, default rtol", master(ssp["neural_loop_me"]),
                       stop, reference=ncs)
            tables.append(("The PI loop and the neural loop, 10 s, in the master",
                           [cs, me, me8, all_me, ncs, nme],
                           [describe(ssp["pi_loop_me"], []),
                            describe(ssp["pi_loop_me"], ["--rtol", "1e-8"]),
                            describe(ssp["pi_loop_all_me"], []),
                            describe(ssp["neural_loop_me"], [])], []))
        if "fixed" in parts:
            steps = args.rk4_steps.split(",")
            fixed = [Case(f"PI: plant ME, rk4, step {float(h):g} s",
                          master(ssp["pi_loop_me"], "--solver", "rk4", "--solver-step", h),
                          stop, reference=cs, baseline=cs) for h in steps]
            tables.append(("The PI loop with the plant in ME: the BDF against fixed-step RK4",
                           [cs, me, me8] + fixed,
                           [describe(ssp["pi_loop_me"], ["--solver", "rk4", "--solver-step",
                                                         steps[0]])], []))
        jacobian_cases = []
        if "jacobian" in parts or "instructions" in parts:
            with zipfile.ZipFile(ssp["pi_loop_me"]) as z:
                source = next(c.get("source") for c in
                              ET.fromstring(z.read("SystemStructure.ssd"))
                              .iter("{%s}Component" % NS["ssd"]) if c.get("name") == "robot")
            no_dd = ssp_without_directional(ssp["pi_loop_me"], source, work / "pi_loop_me_dq.ssp")
            dq = Case("PI: plant ME, bdf, Jacobian by differences", master(no_dd), stop,
                      reference=cs, baseline=me)
            notes = [describe(ssp["pi_loop_me"], []), describe(no_dd, []),
                     "x CS of the differences row: over the directional derivatives' run"]
            totals = []
            vdp_fmu = C_ME_FMUS / "VanDerPol.fmu"
            if vdp_fmu.is_file():
                data = vdp_fmu.read_bytes()
                for label, fmu in (("directional derivatives", data),
                                   ("differences", without_directional_derivatives(data))):
                    ssd = van_der_pol_system(fmu, work / f"vdp_{label.split()[0]}")
                    totals.append(Case(f"VanDerPol mu = 1000, {label}",
                                       master(ssd, "--step", "0.5", record=("unit.x0",)),
                                       3300.0, columns=("unit.x0",) * 3))
                    notes.append(describe(ssd, ["--step", "0.5"], stop=0.5))
                totals[1].baseline = totals[0]
                notes.append("VanDerPol: 3300 s at a 0.5 s communication step; x CS of its "
                             "differences row: over its directional derivatives' run")
            else:
                notes.append(f"{vdp_fmu} is missing (cargo test --release --test c_me_fmus "
                             "writes it): VanDerPol left out")
            jacobian_cases = [me, dq] + totals
            if "jacobian" in parts:
                tables.append(("The Jacobian: the FMU's directional derivatives against "
                               "forward differences of the right-hand side", [me, dq], notes,
                               totals))
        if "oms" in parts:
            oms = find_omsimulator(args.omsimulator)
            if oms is None:
                tables.append(("OMSimulator: not found (--omsimulator, $OMSIMULATOR or "
                               "OMSimulator on PATH); its part is skipped", [], [], []))
            else:
                version = subprocess.run([oms, "--version"], capture_output=True, text=True)
                m = re.search(r"rtol ([0-9.e+-]+)", describe(ssp["pi_loop_me"], []))
                rtol = float(m.group(1)) if m else 1e-6
                tol = f"{rtol:g}".replace("e-0", "e-")
                everyone = ("robot", "reference", "navigator", "pi_R", "pi_L")
                runs = []
                for label, members, r, h in (
                        ("OMS: CS (wc, h = 1 ms)", (), rtol, None),
                        (f"OMS: plant ME, cvode, rtol {tol}", ("robot",), rtol, None),
                        ("OMS: plant ME, cvode, rtol 1e-8", ("robot",), 1e-8, None),
                        (f"OMS: plant ME, cvode, rtol {tol}, hmax 0.1 ms", ("robot",), rtol,
                         1e-4),
                        (f"OMS: all ME, cvode, rtol {tol}", everyone, rtol, None)):
                    d = work / f"oms_{len(runs)}"
                    d.mkdir()
                    lua, columns = oms_lua(ssp["pi_loop"], d, members, r, stop, h)
                    (d / "loop.lua").write_text(lua)
                    runs.append(Case(label, [oms, str(d / "loop.lua")], stop, reference=cs,
                                     baseline=runs[0] if runs else None, columns=columns,
                                     tool="oms", cwd=d))
                runs[0].baseline = runs[0]
                first = (version.stdout.strip().splitlines() or ["OMSimulator"])[0]
                tables.append((f"The same PI loop in OMSimulator ({first}), beside the master",
                               [cs, me, me8, all_me] + runs, [
                                   "OMS: OMSimulator; its x CS: over its own CS run; its accuracy "
                                   "against the master's CS loop; its CVODE counters after "
                                   "the last event only (>=: CVodeReInit zeroes them), its "
                                   "Jacobians CVODE's difference quotients (NumLinSolvSetups)",
                                   "OMS plant ME: the robot in a strongly coupled "
                                   "subsystem (CVODE, largest step hmax, default the 1 ms "
                                   "communication step) of the weakly coupled root of the four "
                                   "CS FMUs; all ME: one strongly coupled root"],
                               []))

        cases = []
        for _, rows, _, totals in tables:
            cases += [c for c in rows + totals if c not in cases]
        for _ in range(args.runs):
            for c in cases:
                if c.error is None:
                    run_case(c, work)
        print(f"Model exchange in the master ({BINARY}) against co-simulation: median of "
              f"{args.runs} rounds, the cases round robin; per simulated second")
        for title, rows, notes, totals in tables:
            print_table(title, rows, notes if not totals else ())
            if totals:
                print_totals(totals)
                for n in notes:
                    print(f"  {n}")
        if "instructions" in parts:
            print_instructions([cs] + jacobian_cases, work)
        print("\nrun: the tool's own time of the run (the master: initialisation, loop and CSV; "
              "OMSimulator: the CPU time of initialize + simulate); process: the whole command's "
              "wall time; x CS: run over the CS run of the same loop and tool; steps to events: "
              "per simulated second; max |d..|: against the master's CS loop at the 10,001 "
              "communication points")
    finally:
        shutil.rmtree(work, ignore_errors=True)
    print(f"bench wall time {time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    main()
