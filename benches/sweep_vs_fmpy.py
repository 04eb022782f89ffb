"""A parameter sweep of the PI loop (10 s at 1 ms, the robot's mass M over a grid) on one
Dask LocalCluster of two worker processes: `diffdrive.sweep(spec, client)` against the
same kind of grid run as FMPy FMU2Slave loops submitted with `client.map` (the pattern of
FMPy's parameter-variation example; the loop is tests/python/pi_loop_fmpy.py's, which
wires the same FMUs by hand). Then the sweep engine on one worker against two. Not a test.

    cargo run --release -- package && .venv/bin/pip install ./python
    .venv/bin/python benches/sweep_vs_fmpy.py [--runs 400] [--fmpy-runs 8] [--rounds 3]

Each side is warmed up first (workers started, modules imported, the system loaded);
the figure is runs per second of wall time of the whole call, gathering included. Both
sides return the same figures per run, the final posture (the sweep's metrics
final:robot.x, final:robot.y, final:robot.phi); the sweep with its ten loop metrics
(which record 20 signals) is printed too.
"""

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
TESTS = REPO_ROOT / "tests" / "python"
TARGET_RATIO = 50.0


def fmpy_run(mass, stop, step):
    """One FMPy run of the PI loop with the robot's mass `mass`; the final posture."""
    from pi_loop_fmpy import PARAMETERS, run_pi_loop

    parameters = {"robot": {**PARAMETERS["robot"], "M": float(mass)}}
    r = run_pi_loop(stop_time=stop, step=step, record=("robot.x", "robot.y", "robot.phi"),
                    parameters=parameters)
    last = r[-1]
    return float(last["robot.x"]), float(last["robot.y"]), float(last["robot.phi"])


def grid(count):
    return [0.3 + (1.0 - 0.3) * i / (count - 1) for i in range(count)]


FINAL_POSTURE = ["final:robot.x", "final:robot.y", "final:robot.phi"]


def spec(count, stop, step, metrics):
    s = {
        "system": "pi_loop",
        "stop": stop,
        "step": step,
        "parameters": [{"name": "robot.M", "grid": {"from": 0.3, "to": 1.0, "count": count}}],
    }
    if metrics is not None:
        s["metrics"] = metrics
    return s


def rate_sweep(diffdrive, client, count, stop, step, metrics=FINAL_POSTURE, workers=None):
    """Runs per second of one sweep; the workers have the system loaded already (a warm-up
    with other chunks, so that no result of it is reused)."""
    s = spec(count, stop, step, metrics)
    diffdrive.sweep(s, client=client, chunk_size=count // 2 + 1, workers=workers)
    started = time.perf_counter()
    df = diffdrive.sweep(s, client=client, workers=workers)
    wall = time.perf_counter() - started
    assert len(df) == count and df["error"].isna().all()
    return count / wall


def rate_fmpy(client, count, stop, step):
    client.gather(client.map(fmpy_run, grid(2), [stop] * 2, [step] * 2, pure=False))
    started = time.perf_counter()
    futures = client.map(fmpy_run, grid(count), [stop] * count, [step] * count, pure=False)
    results = client.gather(futures)
    wall = time.perf_counter() - started
    assert len(results) == count
    return count / wall


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=400, help="runs of the diffdrive sweep")
    parser.add_argument("--fmpy-runs", type=int, default=8, help="runs of the FMPy grid")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--stop", type=float, default=10.0)
    parser.add_argument("--step", type=float, default=1e-3)
    args = parser.parse_args()

    # The workers import pi_loop_fmpy from tests/python (spawned processes inherit this).
    os.environ["PYTHONPATH"] = os.pathsep.join(
        [str(TESTS), *filter(None, [os.environ.get("PYTHONPATH")])]
    )
    sys.path.insert(0, str(TESTS))
    import diffdrive
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                      dashboard_address=None) as cluster, Client(cluster) as client:
        one = sorted(client.nthreads())[:1]
        print(f"PI loop, {args.stop:g} s at h = {args.step:g} s, robot.M over a grid; "
              f"LocalCluster of 2 worker processes x 1 thread; {os.cpu_count()} cores; "
              f"{args.runs} sweep runs and {args.fmpy_runs} FMPy runs per round, "
              f"{args.rounds} rounds (the sides alternate; medians)")
        rows = []
        for r in range(args.rounds):
            row = {
                "sweep2": rate_sweep(diffdrive, client, args.runs, args.stop, args.step),
                "fmpy2": rate_fmpy(client, args.fmpy_runs, args.stop, args.step),
                "sweep1": rate_sweep(diffdrive, client, args.runs, args.stop, args.step,
                                     workers=one),
                "loop2": rate_sweep(diffdrive, client, args.runs, args.stop, args.step, None),
            }
            rows.append(row)
            print(f"round {r + 1}: " + ", ".join(f"{k} {v:.1f} runs/s" for k, v in row.items()))
        med = {k: statistics.median(row[k] for row in rows) for k in rows[0]}
        ratio = statistics.median(row["sweep2"] / row["fmpy2"] for row in rows)
        scaling = statistics.median(row["sweep2"] / row["sweep1"] for row in rows)
        print(f"diffdrive.sweep, 2 workers: {med['sweep2']:.1f} runs/s")
        print(f"FMPy FMU2Slave loops via client.map, 2 workers: {med['fmpy2']:.2f} runs/s")
        verdict = "met" if ratio >= TARGET_RATIO else "NOT met"
        print(f"ratio diffdrive.sweep / FMPy: {ratio:.0f}x (target >= {TARGET_RATIO:.0f}x: "
              f"{verdict})")
        print(f"diffdrive.sweep with the ten loop metrics, 2 workers: {med['loop2']:.1f} runs/s "
              f"({med['loop2'] / med['fmpy2']:.0f}x FMPy)")
        print(f"diffdrive.sweep, 1 worker: {med['sweep1']:.1f} runs/s; "
              f"2 workers / 1 worker: {scaling:.2f}x")


if __name__ == "__main__":
    main()
