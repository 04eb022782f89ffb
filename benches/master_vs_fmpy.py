"""The PI loop's 10 s experiment at 1 ms: the Rust master against the same loop driven
from Python through FMPy's FMU2Slave (tests/python/pi_loop_fmpy.py). Not a test.

    cargo run --release -- package          # the FMUs, the SSP and target/release/diffdrive
    .venv/bin/python benches/master_vs_fmpy.py [--runs 10] [--fmpy-runs 3]

The master cannot run in-process from Python, so it is timed as a CLI process
(`diffdrive simulate target/ssp/pi_loop.ssp --record ... -o /dev/null`), which includes
unpacking the SSP and loading five FMUs; the CLI also prints the time of the simulation
itself, which is reported as "simulate only". Both sides record the same eight variables
at every communication point. Best of N runs on each side.
"""

import argparse
import os
import re
import subprocess
import sys
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT / "tests" / "python"))
from pi_loop_fmpy import FMU_DIR, RECORD, run_pi_loop  # noqa: E402

TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO_ROOT / "target"))
TARGET = TARGET if TARGET.is_absolute() else REPO_ROOT / TARGET
BINARY = TARGET / "release" / "diffdrive"
SSP = TARGET / "ssp" / "pi_loop.ssp"
TARGET_RATIO = 50.0
# "...: 10 s at h = 0.001 s in 0.079 s (127 x real time); wrote ..."
LINE = re.compile(r": (?P<sim>[0-9.e+-]+) s at h = [0-9.e+-]+ s in (?P<wall>[0-9.e+-]+) s "
                  r"\((?P<rt>[0-9.e+-]+) x real time\)")


def time_master(runs):
    """Best CLI wall time, best simulate-only time and the simulated span."""
    cli, sim, simulated = [], [], None
    for _ in range(runs):
        started = time.perf_counter()
        done = subprocess.run(
            [str(BINARY), "simulate", str(SSP), "--record", ",".join(RECORD), "-o", os.devnull],
            capture_output=True, text=True,
        )
        cli.append(time.perf_counter() - started)
        if done.returncode != 0:
            sys.exit(f"diffdrive simulate failed:\n{done.stdout}{done.stderr}")
        m = LINE.search(done.stdout)
        if not m:
            sys.exit(f"cannot read the timing line of diffdrive simulate:\n{done.stdout}")
        sim.append(float(m["wall"]))
        simulated = float(m["sim"])
    return min(cli), min(sim), simulated


def time_fmpy(runs, stop):
    """Best total time (extract, load, instantiate, run, free) and best loop-only time."""
    total, loop = [], []
    for _ in range(runs):
        timings = {}
        started = time.perf_counter()
        run_pi_loop(FMU_DIR, stop, 1e-3, RECORD, timings=timings)
        total.append(time.perf_counter() - started)
        loop.append(timings["loop"])
    return min(total), min(loop)


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=10, help="master runs (best of)")
    parser.add_argument("--fmpy-runs", type=int, default=3, help="FMPy runs (best of)")
    args = parser.parse_args()
    for path in (BINARY, SSP):
        if not path.is_file():
            sys.exit(f"{path} is missing: run `cargo run --release -- package` first")

    cli, sim, simulated = time_master(args.runs)
    fmpy_total, fmpy_loop = time_fmpy(args.fmpy_runs, simulated)
    steps = round(simulated / 1e-3)
    print(f"PI loop, {simulated:g} s at h = 1 ms ({steps} communication points), "
          f"recording {len(RECORD)} variables; best of {args.runs} (master) / {args.fmpy_runs} (FMPy)")
    print(f"{'':30} {'whole run':>10} {'simulation':>11} {'per step':>9} {'x real time':>12}")
    print(f"{'Rust master (CLI process)':30} {cli:9.3f}s {sim:10.3f}s {sim / steps * 1e6:7.2f}us "
          f"{simulated / sim:12.0f}")
    print(f"{'FMPy FMU2Slave loop':30} {fmpy_total:9.3f}s {fmpy_loop:10.3f}s "
          f"{fmpy_loop / steps * 1e6:7.2f}us {simulated / fmpy_loop:12.1f}")
    whole, only = fmpy_total / cli, fmpy_loop / sim
    print(f"master faster by: {whole:.1f} x (whole runs: CLI process incl. unpacking and loading "
          f"vs FMPy incl. extracting and loading), {only:.1f} x (simulation only)")
    verdict = "met" if only >= TARGET_RATIO else "NOT met"
    print(f"target: at least {TARGET_RATIO:g} x faster (simulation only): {verdict}; "
          f"the master runs at {simulated / sim:.0f} x real time")


if __name__ == "__main__":
    main()
