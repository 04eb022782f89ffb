"""The Python package `diffdrive` (python/, installed into .venv by scripts/test.sh):
`Simulation` against `diffdrive simulate`, `sweep` against `diffdrive sweep`, locally and
on a Dask cluster, one of whose workers dies mid-sweep.

Every comparison is to the bit: the CSVs hold the shortest exact form of each number,
which `float` reads back exactly.
"""

import csv
import json
import os
import re
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import diffdrive
from conftest import FMU_DIR, TARGET_DIR

CLI = TARGET_DIR / "release" / "diffdrive"
SSP_DIR = TARGET_DIR / "ssp"
STOP = 2.0


def cli(*args) -> str:
    if not CLI.is_file():
        pytest.fail(f"{CLI} is missing: run `cargo build --release` first", pytrace=False)
    done = subprocess.run([str(CLI), *map(str, args)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return done.stdout


def read_csv(path: Path) -> dict:
    """Column name -> values: float64 arrays, the `error` column as str or None."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header, body = rows[0], rows[1:]
    out = {}
    for i, name in enumerate(header):
        cells = [r[i] for r in body]
        if name == "error":
            out[name] = [c or None for c in cells]
        else:
            out[name] = np.array([float(c) for c in cells], dtype=np.float64)
    return out


def assert_bits_equal(a, b, what=""):
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    assert a.shape == b.shape, what
    nan = np.isnan(a)
    # A CSV keeps no NaN payload or sign: NaN matches NaN, every other value its bits.
    assert np.array_equal(nan, np.isnan(b)), what
    assert np.array_equal(a[~nan].view(np.uint64), b[~nan].view(np.uint64)), what


def assert_frames_equal(df: pd.DataFrame, expected: pd.DataFrame):
    assert list(df.columns) == list(expected.columns)
    assert df["run"].dtype == np.int64
    assert list(df["run"]) == list(expected["run"])
    for c in df.columns:
        if c in ("run", "error"):
            continue
        assert df[c].dtype == np.float64, c
        assert_bits_equal(df[c].to_numpy(), expected[c].to_numpy(), c)
    assert list(df["error"]) == list(expected["error"])


def assert_frame_is_csv(df: pd.DataFrame, table: dict):
    assert list(df.columns) == list(table)
    assert list(df["run"]) == [int(r) for r in table["run"]]
    for c in df.columns:
        if c in ("run", "error"):
            continue
        assert_bits_equal(df[c].to_numpy(), table[c], c)
    assert list(df["error"]) == table["error"]


# ---------------------------------------------------------------------------------------
# The package's data


def test_the_package_ships_the_packaged_fmus_and_systems():
    for name in ("pi_loop", "neural_loop", "uneven_pi", "uneven_neural_shared"):
        shipped = diffdrive.ssp_path(name)
        assert shipped.read_bytes() == (SSP_DIR / f"{name}.ssp").read_bytes(), (
            f"{shipped} is not the packaged {name}: reinstall the package (pip install ./python)"
        )
    for model in ("DiffDriveRobot", "PiWheelController", "InverseNeuralController"):
        assert diffdrive.fmu_path(model).read_bytes() == (FMU_DIR / f"{model}.fmu").read_bytes()
    assert diffdrive.fmu_path("WheelDrive.fmu") == diffdrive.fmu_path("WheelDrive")
    with pytest.raises(FileNotFoundError, match="NoSuchModel"):
        diffdrive.fmu_path("NoSuchModel")


# ---------------------------------------------------------------------------------------
# Simulation


@pytest.fixture(scope="module")
def pi_loop() -> diffdrive.Simulation:
    return diffdrive.Simulation(str(diffdrive.ssp_path("pi_loop")), stop=STOP)


@pytest.fixture(scope="module")
def pi_loop_csv(tmp_path_factory) -> dict:
    out = tmp_path_factory.mktemp("simulate") / "pi_loop.csv"
    cli("simulate", SSP_DIR / "pi_loop.ssp", "--stop", STOP, "-o", out)
    return read_csv(out)


def test_simulation_run_is_the_cli_run_to_the_bit(pi_loop, pi_loop_csv):
    assert pi_loop.stop_time == STOP
    assert pi_loop.step == 0.001
    result = pi_loop.run()
    assert list(result) == pi_loop.header == list(pi_loop_csv)
    assert pi_loop.header[0] == "time"
    for name, values in result.items():
        assert isinstance(values, np.ndarray) and values.dtype == np.float64
        assert_bits_equal(values, pi_loop_csv[name], name)
    # Each run starts from fmi2Reset: a second run is the first.
    again = pi_loop.run()
    for name in result:
        assert_bits_equal(again[name], result[name], name)


def ssd_with_mass(tmp_path: Path, mass: float) -> Path:
    """systems/pi_loop beside its FMUs, the robot's M in its robot.ssv set to `mass`."""
    repo = Path(__file__).resolve().parents[2]
    ssd = (repo / "systems" / "pi_loop" / "SystemStructure.ssd").read_text()
    (tmp_path / "resources").mkdir()
    for source in set(re.findall(r'source="resources/([^"/]+\.fmu)"', ssd)):
        shutil.copy(FMU_DIR / source, tmp_path / "resources" / source)
    shutil.copytree(repo / "systems" / "parameters", tmp_path / "resources" / "parameters")
    robot = tmp_path / "resources" / "parameters" / "robot.ssv"
    shipped = '<ssv:Parameter name="M"><ssv:Real value="0.5"/>'
    assert robot.read_text().count(shipped) == 1
    robot.write_text(robot.read_text().replace(
        shipped, f'<ssv:Parameter name="M"><ssv:Real value="{mass!r}"/>'))
    path = tmp_path / "SystemStructure.ssd"
    path.write_text(ssd)
    return path


def test_simulation_parameters_are_an_ssd_binding(pi_loop, pi_loop_csv, tmp_path):
    heavier = pi_loop.run({"robot.M": 0.8})
    assert not np.array_equal(heavier["robot.x"], pi_loop_csv["robot.x"])
    out = tmp_path / "heavier.csv"
    cli("simulate", ssd_with_mass(tmp_path, 0.8), "--stop", STOP, "-o", out)
    bound = read_csv(out)
    for name in heavier:
        assert_bits_equal(heavier[name], bound[name], name)
    # A second Simulation with the same value runs the same, and the setting lasts one run.
    other = diffdrive.Simulation(str(diffdrive.ssp_path("pi_loop")), stop=STOP).run(
        {"robot.M": 0.8}
    )
    for name in heavier:
        assert_bits_equal(other[name], heavier[name], name)
    default = pi_loop.run()
    assert_bits_equal(default["robot.x"], pi_loop_csv["robot.x"])


def test_simulation_refuses_bad_names_types_and_values(pi_loop):
    with pytest.raises(ValueError, match=r"'robot\.nope': component 'robot' has no variable"):
        pi_loop.run({"robot.nope": 1.0})
    with pytest.raises(ValueError, match=r"'nobody\.M': no component of that name"):
        pi_loop.run({"nobody.M": 1.0})
    with pytest.raises(ValueError, match=r"robot\.x"):
        pi_loop.run({"robot.x": 1.0})  # an output
    with pytest.raises(ValueError, match=r"robot\.M"):
        pi_loop.run({"robot.M": -1.0})  # below its declared minimum
    with pytest.raises(ValueError, match=r"robot\.M"):
        pi_loop.run({"robot.M": [1.0]})
    with pytest.raises(ValueError, match="nope.ssp"):
        diffdrive.Simulation("nope.ssp")
    # Nothing of a refused call stays: the next run is the default one.
    assert pi_loop.run()["robot.x"][-1] == pi_loop.run()["robot.x"][-1]


def progress_of_a_python_thread_during(call):
    """(what `call` returns, iterations of a Python loop in another thread while it ran,
    the loop's iterations per second alone, the call's wall time)."""
    count = 0
    stop = threading.Event()

    def spin():
        nonlocal count
        while not stop.is_set():
            count += 1

    spinner = threading.Thread(target=spin)
    spinner.start()
    try:
        time.sleep(0.2)
        c0, t0 = count, time.perf_counter()
        time.sleep(0.3)
        rate = (count - c0) / (time.perf_counter() - t0)
        c0, t0 = count, time.perf_counter()
        result = call()
        during, wall = count - c0, time.perf_counter() - t0
    finally:
        stop.set()
        spinner.join()
    assert wall > 0.2, f"the call took only {wall:.3f} s: too short to tell"
    return result, during, rate, wall


def test_simulation_run_releases_the_gil():
    # A million communication points, one recorded variable: about half a second.
    sim = diffdrive.Simulation(
        str(diffdrive.ssp_path("pi_loop")), stop=100.0, step=1e-4, record=["robot.x"]
    )
    result, during, rate, wall = progress_of_a_python_thread_during(sim.run)
    assert result["robot.x"].shape == (1_000_001,)
    # Holding the GIL, the run would leave the loop a few switch intervals at most.
    assert during > 0.2 * rate * wall, (during, rate, wall)


def test_a_local_sweep_releases_the_gil():
    spec = {
        "system": "pi_loop",
        "stop": 10.0,
        "metrics": ["final_position_error"],
        "parameters": [{"name": "robot.M", "grid": {"from": 0.3, "to": 1.0, "count": 100}}],
    }
    p = diffdrive.Study(json.dumps(spec), os.getcwd())
    df, during, rate, wall = progress_of_a_python_thread_during(
        lambda: diffdrive.sweep(p, threads=1)
    )
    assert len(df) == 100
    assert during > 0.2 * rate * wall, (during, rate, wall)


# ---------------------------------------------------------------------------------------
# Sweeps

SPEC = {
    "system": "pi_loop",
    "stop": STOP,
    "seed": 7,
    "samples": 2,
    "metrics": ["final_position_error", "settling_time", "peak_current", "energy", "max:robot.i_R"],
    "parameters": [
        {"name": "robot.M", "grid": {"from": 0.3, "to": 1.0, "count": 3}},
        {"name": "robot.tau_zR", "uniform": {"low": 0.0, "high": 4e-3}},
    ],
}


def interrupted_after(delay: float, call):
    """Calls `call` with a SIGINT arriving (as Ctrl-C would) after `delay` seconds;
    returns how long the call took to raise KeyboardInterrupt."""
    import _thread

    # Python's own SIGINT handler for the call: started with SIGINT ignored (`nohup`, a
    # background job of a script), Python keeps SIG_IGN and `interrupt_main` does nothing.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(delay, _thread.interrupt_main)
    start = time.perf_counter()
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            call()
    finally:
        timer.cancel()
        # None: a handler not set from Python, which signal.signal cannot put back.
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    return time.perf_counter() - start


def test_ctrl_c_stops_a_run_and_the_simulation_runs_again():
    # Seconds of computing uninterrupted: 20000 simulated seconds at 1 ms (rows are
    # kept only up to the interrupt).
    sim = diffdrive.Simulation(
        str(diffdrive.ssp_path("pi_loop")), stop=20_000.0, record=["robot.x"]
    )
    tenth = diffdrive.Simulation(
        str(diffdrive.ssp_path("pi_loop")), stop=2000.0, record=["robot.x"]
    )
    start = time.perf_counter()
    tenth.run()
    whole = 10 * (time.perf_counter() - start)
    took = interrupted_after(0.5, sim.run)
    # Stopped soon after the signal, not when the run would have ended.
    assert took < min(0.5 + 1.0, 0.5 * whole), (took, whole)
    # The interrupt ended that call only: the same object starts and is stopped again,
    # and other simulations run whole.
    assert interrupted_after(0.3, sim.run) < 5.0
    short = diffdrive.Simulation(str(diffdrive.ssp_path("pi_loop")), stop=1.0, record=["robot.x"])
    first = short.run()["robot.x"]
    assert first.shape == (1001,)
    assert_bits_equal(short.run()["robot.x"], first)


def test_ctrl_c_stops_a_local_sweep_on_every_thread():
    spec = {
        "system": "pi_loop",
        "stop": 10.0,
        "metrics": ["final:robot.x"],
        "parameters": [{"name": "robot.M", "grid": {"from": 0.3, "to": 0.7, "count": 20000}}],
    }
    # 20000 runs of about 10 ms each: minutes, uninterrupted.
    took = interrupted_after(0.5, lambda: diffdrive.sweep(spec, threads=2))
    assert took < 2.5, took
    # Nothing is left set: the next sweep runs whole.
    small = dict(spec, parameters=[{"name": "robot.M", "values": [0.5]}])
    df = diffdrive.sweep(small)
    assert len(df) == 1 and df["error"].isna().all()


def write_toml(path: Path, spec: dict) -> Path:
    lines = [
        f'system = "{spec["system"]}"',
        f"stop = {spec['stop']!r}",
        f"seed = {spec['seed']}",
        f"samples = {spec['samples']}",
        "metrics = [" + ", ".join(f'"{m}"' for m in spec["metrics"]) + "]",
    ]
    for p in spec["parameters"]:
        ((kind, args),) = [(k, v) for k, v in p.items() if k != "name"]
        body = ", ".join(f"{k} = {v!r}" for k, v in args.items())
        lines += ["", "[[parameters]]", f'name = "{p["name"]}"', f"{kind} = {{ {body} }}"]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def spec_file(tmp_path_factory) -> Path:
    return write_toml(tmp_path_factory.mktemp("spec") / "spec.toml", SPEC)


@pytest.fixture(scope="module")
def serial_csv(spec_file) -> dict:
    """The Rust engine's table on one thread."""
    out = spec_file.parent / "serial.csv"
    cli("sweep", spec_file, "--threads", 1, "-o", out)
    return read_csv(out)


def test_sweep_locally_is_the_cli_table(spec_file, serial_csv):
    df = diffdrive.sweep(SPEC)
    assert len(df) == 6
    assert list(df.columns) == ["run", "robot.M", "robot.tau_zR", *SPEC["metrics"], "error"]
    assert df["error"].isna().all()
    assert_frame_is_csv(df, serial_csv)
    assert_frame_is_csv(diffdrive.sweep(spec_file, threads=1), serial_csv)
    assert_frame_is_csv(diffdrive.sweep(str(spec_file), threads=2), serial_csv)


def test_a_failed_run_is_a_row_with_its_error(tmp_path):
    # Some draws of M are negative: those runs fail and say why; the others go on.
    spec = {
        **SPEC,
        "seed": 3,
        "samples": 6,
        "parameters": [{"name": "robot.M", "normal": {"mean": 0.3, "sd": 0.4}}],
    }
    df = diffdrive.sweep(spec)
    failed = df[df["error"].notna()]
    assert 0 < len(failed) < len(df)
    assert (failed["robot.M"] < 0).all()
    assert failed["error"].str.contains("'robot.M'.*outside its declared range").all()
    assert failed["final_position_error"].isna().all()
    assert df.loc[df["error"].isna(), "final_position_error"].notna().all()
    out = tmp_path / "failing.csv"
    cli("sweep", write_toml(tmp_path / "failing.toml", spec), "-o", out)
    assert_frame_is_csv(df, read_csv(out))


def test_sweep_finds_relative_systems_from_the_spec_file(tmp_path, serial_csv):
    (tmp_path / "systems").mkdir()
    shutil.copy(SSP_DIR / "pi_loop.ssp", tmp_path / "systems" / "loop.ssp")
    spec_file = write_toml(tmp_path / "spec.toml", {**SPEC, "system": "systems/loop.ssp"})
    assert_frame_is_csv(diffdrive.sweep(spec_file), serial_csv)


class NoClient:
    """A Dask client stand-in that fails the test on any use."""

    def __getattr__(self, name):
        raise AssertionError(f"client.{name} used for a refused specification")


BAD_SPECS = [
    ({"metrics": ["no_such_metric"]}, "unknown metric 'no_such_metric'"),
    (
        {"parameters": [{"name": "robot.nope", "values": [1.0]}]},
        "parameter 'robot.nope'.*no variable 'nope'",
    ),
    (
        {"parameters": [{"name": "robot.M", "grid": {"from": 0.3, "to": 1.0, "count": 0}}]},
        "parameter 'robot.M': grid.count = 0",
    ),
    ({"stopp": 1.0}, "unknown field `stopp`"),
    ({"system": "no_such_system"}, "system 'no_such_system'"),
]


@pytest.mark.parametrize("change,message", BAD_SPECS)
def test_a_bad_spec_is_refused_before_any_task(change, message):
    with pytest.raises(ValueError, match=message):
        diffdrive.sweep({**SPEC, **change}, client=NoClient())


# ---------------------------------------------------------------------------------------
# On a Dask cluster


@pytest.fixture(scope="module")
def client():
    distributed = pytest.importorskip("distributed")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
    )
    c = distributed.Client(cluster)
    try:
        yield c
    finally:
        c.close()
        cluster.close()


def scheduled_tasks(client) -> int:
    return client.run_on_scheduler(lambda dask_scheduler: len(dask_scheduler.tasks))


def no_tasks_left(client):
    """Waits until the tasks of earlier sweeps are released."""
    deadline = time.monotonic() + 10
    while scheduled_tasks(client) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert scheduled_tasks(client) == 0


def test_sweep_on_a_cluster_is_the_serial_table(client, serial_csv):
    for chunk_size in (None, 1, 4):
        df = diffdrive.sweep(SPEC, client=client, chunk_size=chunk_size)
        assert_frame_is_csv(df, serial_csv)
        assert_frames_equal(df, diffdrive.sweep(SPEC, threads=1))


@pytest.mark.parametrize("change,message", BAD_SPECS[:3])
def test_a_bad_spec_submits_nothing_to_the_cluster(client, change, message):
    no_tasks_left(client)
    with pytest.raises(ValueError, match=message):
        diffdrive.sweep({**SPEC, **change}, client=client)
    assert scheduled_tasks(client) == 0


def test_a_worker_killed_mid_sweep_loses_no_row(client):
    # 24 chunks of 50 runs, about 0.1 s each: the kill lands while most are to come.
    spec = {
        **SPEC,
        "samples": 1,
        "parameters": [
            {"name": "robot.M", "grid": {"from": 0.3, "to": 1.0, "count": 40}},
            {"name": "robot.tau_zR", "grid": {"from": 0.0, "to": 4e-3, "count": 30}},
        ],
    }
    expected = diffdrive.sweep(spec, threads=1)
    pids = client.run(os.getpid)
    result, failure = {}, []

    def run():
        try:
            result["df"] = diffdrive.sweep(spec, client=client, chunk_size=50)
        except BaseException as e:  # reported below
            failure.append(e)

    sweeping = threading.Thread(target=run)
    sweeping.start()
    # Kill a worker that is running a task once some other task's rows have arrived.
    victim, deadline = None, time.monotonic() + 60
    while victim is None and time.monotonic() < deadline and sweeping.is_alive():
        done = client.run_on_scheduler(
            lambda dask_scheduler: sum(
                ts.state == "memory" and ts.prefix.name == "run_chunk"
                for ts in dask_scheduler.tasks.values()
            )
        )
        busy = [w for w, keys in client.processing().items() if keys and w in pids]
        if done >= 1 and busy:
            victim = busy[0]
            os.kill(pids[victim], signal.SIGKILL)
        else:
            time.sleep(0.01)
    assert victim is not None, "no worker was seen running a task after the first rows"
    still_running = sweeping.is_alive()
    sweeping.join(120)
    assert not failure, failure
    assert still_running, "the sweep ended before the kill"
    df = result["df"]
    assert len(df) == 1200
    assert_frames_equal(df, expected)
    # The nanny started a new process in the killed one's place.
    client.wait_for_workers(2, timeout=30)
    assert pids[victim] not in client.run(os.getpid).values()


SSV = """<?xml version="1.0" encoding="UTF-8"?>
<ssv:ParameterSet version="1.0" name="base"
    xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssv:Parameters>
    <ssv:Parameter name="{name}"><ssv:Real value="{value}"/></ssv:Parameter>
  </ssv:Parameters>
</ssv:ParameterSet>
"""


def test_simulation_takes_a_base_parameter_set(tmp_path):
    """`Simulation(parameters=...)`: an .ssv over the system's bindings (component.variable
    names, or a component's own with a prefix), before the values given to `run`."""
    heavy = tmp_path / "heavy.ssv"
    heavy.write_text(SSV.format(name="robot.M", value=0.8))
    robot = tmp_path / "robot_heavy.ssv"
    robot.write_text(SSV.format(name="M", value=0.8))
    path, record = str(diffdrive.ssp_path("pi_loop")), ["robot.x", "robot.M"]
    plain = diffdrive.Simulation(path, stop=STOP, record=record).run()
    given = diffdrive.Simulation(path, stop=STOP, record=record).run({"robot.M": 0.8})
    based_sim = diffdrive.Simulation(path, stop=STOP, record=record, parameters=str(heavy))
    based = based_sim.run()
    prefixed = diffdrive.Simulation(path, stop=STOP, record=record, parameters=[(robot, "robot.")]).run()
    assert plain["robot.M"][0] == 0.5 and based["robot.M"][0] == 0.8
    assert not np.array_equal(plain["robot.x"], based["robot.x"])
    assert_bits_equal(based["robot.x"], given["robot.x"], "robot.x")
    assert_bits_equal(prefixed["robot.x"], given["robot.x"], "robot.x")
    # A run's own values come last; the base set holds for every run.
    assert_bits_equal(based_sim.run({"robot.M": 0.5})["robot.x"], plain["robot.x"], "robot.x")
    assert_bits_equal(based_sim.run()["robot.x"], based["robot.x"], "robot.x")
    bad = tmp_path / "bad.ssv"
    bad.write_text(SSV.format(name="robot.M", value=-1))
    with pytest.raises(ValueError, match=r"bad.ssv:5: parameter 'robot.M' = -1"):
        diffdrive.Simulation(path, stop=STOP, parameters=bad)
    bad.write_text(SSV.format(name="robot.Mass", value=1))
    with pytest.raises(ValueError, match=r"bad.ssv:5: parameter 'robot.Mass' = 1.*no variable 'Mass'"):
        diffdrive.Simulation(path, stop=STOP, parameters=[bad])
    with pytest.raises(ValueError, match="a .ssv path, or a list"):
        diffdrive.Simulation(path, stop=STOP, parameters=[(bad, 3)])
