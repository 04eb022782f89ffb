"""The Python package `diffdrive` under threads, forks, Ctrl-C and careless values: an object
is freed and its unpacked files removed on whichever thread drops it, a forked child leaves
its parent's files alone and removes its own, an interrupt ends only the call it was aimed
at, and a value that cannot be set raises ValueError naming the parameter and the value.
"""

import _thread
import concurrent.futures
import gc
import json
import math
import multiprocessing
import os
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

import diffdrive
from diffdrive import _sweep

PI_LOOP = str(diffdrive.ssp_path("pi_loop"))


def unpacked(tmp: Path) -> set:
    """The names of the package's temporary directories in `tmp`."""
    return {p.name for p in tmp.iterdir() if p.name.startswith("diffdrive-")}


@pytest.fixture
def private_tmp(tmp_path, monkeypatch) -> Path:
    """A TMPDIR of the test's own: where the archives of the objects it makes unpack."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setenv("TMPDIR", str(tmp))
    return tmp


def assert_bits_equal(a, b):
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape
    assert np.array_equal(a.view(np.uint64), b.view(np.uint64))


SMALL_SPEC = {
    "system": "pi_loop",
    "stop": 0.5,
    "metrics": ["final:robot.x"],
    "parameters": [{"name": "robot.M", "values": [0.4, 0.6, 0.8]}],
}


# ---------------------------------------------------------------------------------------
# Forks


def test_a_forked_child_leaves_its_parents_files_and_removes_its_own(private_tmp):
    holder = [diffdrive.Simulation(PI_LOOP, stop=0.5, record=["robot.x"])]
    before = holder[0].run({"robot.M": 0.7})["robot.x"]
    # The chunk runner of a Dask worker, with its per-process and per-thread caches filled.
    spec_json = json.dumps(SMALL_SPEC)
    chunk = _sweep.run_chunk(spec_json, os.getcwd(), [0, 1, 2])
    parents = unpacked(private_tmp)
    assert parents

    def child():
        # Drops its copies of the parent's objects, then unpacks and runs its own.
        holder.clear()
        gc.collect()
        again = _sweep.run_chunk(spec_json, os.getcwd(), [0, 1, 2])
        if not all(np.array_equal(a, b) for a, b in zip(again[:2], chunk[:2])):
            raise SystemExit(3)
        if not unpacked(private_tmp) - parents:
            raise SystemExit(4)  # the child's own system was not unpacked anew

    process = multiprocessing.get_context("fork").Process(target=child)
    process.start()
    process.join(60)
    assert process.exitcode == 0
    # The parent's files are all there and its objects run as before.
    assert unpacked(private_tmp) == parents
    assert_bits_equal(holder[0].run({"robot.M": 0.7})["robot.x"], before)
    again = _sweep.run_chunk(spec_json, os.getcwd(), [2, 1])
    assert list(again[0]) == [2, 1]
    assert_bits_equal(again[1], chunk[1][[2, 1]])


def test_a_child_of_os_fork_that_drops_a_simulation_leaves_the_parent_running(private_tmp):
    holder = [diffdrive.Simulation(PI_LOOP, stop=0.5, record=["robot.x"])]
    before = holder[0].run()["robot.x"]
    parents = unpacked(private_tmp)
    pid = os.fork()
    if pid == 0:
        try:
            holder.clear()
            gc.collect()
        finally:
            os._exit(0)
    _, status = os.waitpid(pid, 0)
    assert os.waitstatus_to_exitcode(status) == 0
    assert unpacked(private_tmp) == parents
    assert_bits_equal(holder[0].run()["robot.x"], before)


# ---------------------------------------------------------------------------------------
# Threads


def test_a_simulation_made_on_a_worker_thread_runs_and_is_freed_on_the_main_one(private_tmp):
    reference = diffdrive.Simulation(PI_LOOP, stop=0.5, record=["robot.x"]).run()["robot.x"]
    gc.collect()
    assert not unpacked(private_tmp)
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        sim = pool.submit(diffdrive.Simulation, PI_LOOP, stop=0.5, record=["robot.x"]).result()
    assert unpacked(private_tmp)
    assert_bits_equal(sim.run()["robot.x"], reference)
    del sim
    gc.collect()
    assert not unpacked(private_tmp)


def test_a_simulation_whose_last_reference_goes_on_a_worker_thread_is_freed(private_tmp):
    sim = diffdrive.Simulation(PI_LOOP, stop=0.5, record=["robot.x"])
    reference = sim.run()["robot.x"]
    holder = [sim]
    del sim
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        # Used there, then dropped there: the worker holds the last reference.
        assert_bits_equal(pool.submit(lambda: holder[0].run()["robot.x"]).result(), reference)
        pool.submit(holder.clear).result()
    gc.collect()
    assert not unpacked(private_tmp)


def test_a_sweep_worker_and_a_study_cross_threads(private_tmp):
    study = diffdrive.Study(json.dumps(SMALL_SPEC), os.getcwd())
    expected = study.run_local(None, 1)
    with concurrent.futures.ThreadPoolExecutor(1) as pool:
        worker = pool.submit(diffdrive.SweepWorker, study).result()
        on_main = worker.run([0, 1, 2])
        there = pool.submit(study.run_local, None, 1).result()
    for got in (on_main, there):
        assert list(got[0]) == [0, 1, 2]
        assert_bits_equal(got[1], expected[1])
    del worker, study
    gc.collect()
    assert not unpacked(private_tmp)


def test_two_threads_calling_one_simulation_at_once_get_a_clear_error():
    sim = diffdrive.Simulation(PI_LOOP, stop=3000.0, record=["robot.x"])
    started = threading.Event()
    result = {}

    def long_run():
        started.set()
        result["x"] = sim.run()["robot.x"]

    runner = threading.Thread(target=long_run)
    runner.start()
    started.wait()
    time.sleep(0.3)
    try:
        with pytest.raises(RuntimeError, match="busy with a call on another thread") as refused:
            sim.run()
        assert isinstance(refused.value, Exception)
        # The getters answer while it runs.
        assert sim.stop_time == 3000.0 and sim.header == ["time", "robot.x"]
    finally:
        runner.join()
    assert result["x"].shape == (3_000_001,)
    # Free again: the next call runs.
    assert sim.stopped is None


# ---------------------------------------------------------------------------------------
# Ctrl-C aimed at one call


def long_simulation():
    sim = diffdrive.Simulation(PI_LOOP, stop=20_000.0, record=["robot.x"])
    return sim.run


def long_sweep():
    spec = {
        "system": "pi_loop",
        "stop": 10.0,
        "metrics": ["final:robot.x"],
        "parameters": [{"name": "robot.M", "grid": {"from": 0.3, "to": 0.7, "count": 20000}}],
    }
    return lambda: diffdrive.sweep(spec, threads=2)


OTHER_SPEC = {
    "system": "pi_loop",
    "stop": 10.0,
    "metrics": ["final:robot.x"],
    "parameters": [{"name": "robot.M", "grid": {"from": 0.3, "to": 0.7, "count": 150}}],
}


def other_simulation():
    sim = diffdrive.Simulation(PI_LOOP, stop=1500.0, record=["robot.x"])
    return lambda: sim.run()["robot.x"]


def other_sweep():
    study = diffdrive.Study(json.dumps(OTHER_SPEC), os.getcwd())
    return lambda: study.run_local(None, 1)[1]


@pytest.mark.parametrize(
    "interrupted,other",
    [(long_simulation, other_sweep), (long_sweep, other_simulation)],
    ids=["simulation-interrupted-sweep-goes-on", "sweep-interrupted-simulation-goes-on"],
)
def test_ctrl_c_ends_the_main_threads_call_and_not_another_threads(interrupted, other):
    call, other_call = interrupted(), other()
    start = time.perf_counter()
    expected = other_call()
    alone = time.perf_counter() - start
    assert alone > 0.5, f"the other call took only {alone:.3f} s: too short to overlap"

    out, when = {}, {}

    def run_other():
        try:
            out["value"] = other_call()
        except BaseException as e:  # reported below
            out["error"] = e
        when["done"] = time.perf_counter()

    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    other_thread = threading.Thread(target=run_other)
    timer = threading.Timer(0.3, _thread.interrupt_main)
    try:
        other_thread.start()
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            call()
        interrupted_at = time.perf_counter()
    finally:
        timer.cancel()
        other_thread.join()
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    assert "error" not in out, out.get("error")
    assert when["done"] > interrupted_at, "the other call ended before the interrupt"
    assert_bits_equal(out["value"], expected)


# ---------------------------------------------------------------------------------------
# Values that cannot be set


@pytest.mark.parametrize(
    "value,shown",
    [
        (math.nan, "NaN"),
        (math.inf, "inf"),
        (-math.inf, "-inf"),
        (np.float64("nan"), "NaN"),
        (np.float32("inf"), "inf"),
        (None, "None"),
        ([0.5], r"\[0\.5\]"),
        (1j, "1j"),
        (10**400, "1000"),
        ("heavy", "heavy"),
        (True, "true"),
    ],
    ids=["nan", "inf", "-inf", "np-nan", "np-inf", "None", "list", "complex", "huge-int", "str",
         "bool"],
)
def test_a_value_that_cannot_be_set_is_a_value_error_naming_it(value, shown):
    sim = diffdrive.Simulation(PI_LOOP, stop=0.1)
    with pytest.raises(ValueError, match=rf"robot\.M.*{shown}") as refused:
        sim.run({"robot.M": value})
    assert not isinstance(refused.value, diffdrive.SimulationError)
    with pytest.raises(ValueError, match=rf"robot\.x0.*{shown}"):
        sim.run({"robot.x0": value})
    # Nothing of it stays.
    assert sim.run()["time"].shape == (101,)
