"""The PI loop's 10 s experiment at 1 ms: the Rust master against the same loop driven
from Python through FMPy's FMU2Slave (tests/python/pi_loop_fmpy.py). Not a test.

    cargo run --release -- package          # the FMUs, the SSP and target/release/diffdrive
    .venv/bin/python benches/master_vs_fmpy.py [--rounds 5] [--master-runs 3]

The master cannot run in-process from Python, so it is timed as a CLI process
(`diffdrive simulate target/ssp/pi_loop.ssp --record ... -o /dev/null`), which includes
unpacking the SSP and loading five FMUs; the CLI also prints the time of the simulation
itself, which is reported as "simulation only". Both sides record the same eight variables
at every communication point. The two sides run in alternation, and each round yields a
ratio of the simulation times, so that a change of machine load between the sides does
not skew the result; the verdict is on the median ratio.
"""

import argparse
import os
import re
import statistics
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


def time_master_once():
    """CLI wall time, simulate-only time and the simulated span of one master run."""
    started = time.perf_counter()
    done = subprocess.run(
        [str(BINARY), "simulate", str(SSP), "--record", ",".join(RECORD), "-o", os.devnull],
        capture_output=True, text=True,
    )
    cli = time.perf_counter() - started
    if done.returncode != 0:
        sys.exit(f"diffdrive simulate failed:\n{done.stdout}{done.stderr}")
    m = LINE.search(done.stdout)
    if not m:
        sys.exit(f"cannot read the timing line of diffdrive simulate:\n{done.stdout}")
    return cli, float(m["wall"]), float(m["sim"])


def time_fmpy_once(stop):
    """Total time (extract, load, instantiate, run, free) and loop-only time of one run."""
    timings = {}
    started = time.perf_counter()
    run_pi_loop(FMU_DIR, stop, 1e-3, RECORD, timings=timings)
    return time.perf_counter() - started, timings["loop"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=5,
                        help="rounds; each runs the master and FMPy back to back")
    parser.add_argument("--master-runs", type=int, default=5,
                        help="master runs per round (the best counts)")
    args = parser.parse_args()
    for path in (BINARY, SSP):
        if not path.is_file():
            sys.exit(f"{path} is missing: run `cargo run --release -- package` first")

    # Interleaved, so that both sides see the same machine load; each round gives a ratio.
    master, fmpy, ratios = [], [], []
    simulated = None
    for _ in range(args.rounds):
        runs = [time_master_once() for _ in range(args.master_runs)]
        simulated = runs[0][2]
        cli, sim = min(r[0] for r in runs), min(r[1] for r in runs)
        total, loop = time_fmpy_once(simulated)
        master.append((cli, sim))
        fmpy.append((total, loop))
        ratios.append(loop / sim)
    steps = round(simulated / 1e-3)
    cli, sim = min(m[0] for m in master), min(m[1] for m in master)
    fmpy_total, fmpy_loop = min(f[0] for f in fmpy), min(f[1] for f in fmpy)
    print(f"PI loop, {simulated:g} s at h = 1 ms ({steps} communication points), "
          f"recording {len(RECORD)} variables; {args.rounds} interleaved rounds "
          f"(master: best of {args.master_runs} per round), best times shown")
    print(f"{'':30} {'whole run':>10} {'simulation':>11} {'per step':>9} {'x real time':>12}")
    print(f"{'Rust master (CLI process)':30} {cli:9.3f}s {sim:10.3f}s {sim / steps * 1e6:7.2f}us "
          f"{simulated / sim:12.0f}")
    print(f"{'FMPy FMU2Slave loop':30} {fmpy_total:9.3f}s {fmpy_loop:10.3f}s "
          f"{fmpy_loop / steps * 1e6:7.2f}us {simulated / fmpy_loop:12.1f}")
    median = statistics.median(ratios)
    print(f"master faster by (simulation only), per round: "
          f"{', '.join(f'{r:.1f}' for r in ratios)}; median {median:.1f} x, lowest {min(ratios):.1f} x")
    print(f"whole runs (CLI process incl. unpacking the SSP and loading the FMUs, against FMPy "
          f"incl. extracting and loading): {fmpy_total / cli:.1f} x")
    verdict = "met" if median >= TARGET_RATIO else "NOT met"
    print(f"target: at least {TARGET_RATIO:g} x faster (median ratio, simulation only): {verdict}; "
          f"the master runs at {simulated / sim:.0f} x real time")


if __name__ == "__main__":
    main()
