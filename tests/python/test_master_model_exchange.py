"""The master's model exchange (`diffdrive simulate` integrating ME components) from
outside the Rust tests:

1. Each C model-exchange test FMU (tests/c/me_models.c, model exchange only) as the one
   component of a system, against FMPy's ME simulation of the same FMU (CVode).
2. The faulty FMU's three faults stop the master, non-zero, naming component and time.
3. The shipped ME loops (pi_loop_me, pi_loop_all_me, neural_loop_me) against the CS loops.
4. `diffdrive sweep` over pi_loop_me against the same sweep over pi_loop.
5. The Python package running an ME system, against the CLI.

The archives: `cargo test --release` writes $CARGO_TARGET_DIR/c_me_fmus/ (see
test_c_me_fmus.py), `diffdrive package` the systems; a missing file is a failure.

The bounds are the figures measured on this machine times a margin (about 5 to 10); each
test states both.
"""

import csv
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from fmpy import simulate_fmu

import diffdrive
from conftest import TARGET_DIR

CLI = TARGET_DIR / "release" / "diffdrive"
SSP_DIR = TARGET_DIR / "ssp"
ME_DIR = TARGET_DIR / "c_me_fmus"
POSE = ("robot.x", "robot.y", "robot.phi")


def need(path: Path, how: str) -> Path:
    if not path.is_file():
        pytest.fail(f"{path} is missing: {how}", pytrace=False)
    return path


def me_fmu(name: str) -> Path:
    return need(ME_DIR / f"{name}.fmu", "run `cargo test --release --test c_me_fmus` first")


def ssp(name: str) -> Path:
    return need(SSP_DIR / f"{name}.ssp", "run `cargo run --release -- package` first")


# A bare system name in a sweep is <name>.ssp in DIFFDRIVE_SSP_DIR (importing diffdrive
# sets it to the package's copy): the systems these tests check.
CLI_ENV = {**os.environ, "DIFFDRIVE_SSP_DIR": str(SSP_DIR)}


def run_cli(*args, timeout=60) -> subprocess.CompletedProcess:
    need(CLI, "run `cargo build --release` first")
    return subprocess.run([str(CLI), *map(str, args)], capture_output=True, text=True,
                          timeout=timeout, env=CLI_ENV)


def read_csv(path: Path) -> dict:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    data = np.array([[float(v) for v in r] for r in rows[1:]], dtype=np.float64)
    return {name: data[:, i] for i, name in enumerate(rows[0])}


def one_component_system(tmp_path: Path, model: str, parameters=None) -> Path:
    """A system of one component `m` whose source is the C ME FMU `model`, with
    `parameters` bound (int: ssv:Integer, float: ssv:Real); no implementation attribute:
    an FMU without co-simulation runs through model exchange."""
    root = tmp_path / model
    (root / "resources").mkdir(parents=True)
    shutil.copy(me_fmu(model), root / "resources" / f"{model}.fmu")
    bindings = ""
    if parameters:
        values = "".join(
            f'<ssv:Parameter name="{k}"><ssv:{"Integer" if isinstance(v, int) else "Real"} '
            f'value="{v!r}"/></ssv:Parameter>'
            for k, v in parameters.items()
        )
        bindings = (
            "<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>"
            f'<ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>{values}'
            "</ssv:Parameters></ssv:ParameterSet>"
            "</ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>"
        )
    ssd = root / "SystemStructure.ssd"
    ssd.write_text(f"""<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="{model}"
  xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="s"><ssd:Elements>
    <ssd:Component name="m" source="resources/{model}.fmu">{bindings}</ssd:Component>
  </ssd:Elements></ssd:System>
</ssd:SystemStructureDescription>
""")
    return ssd


def master(tmp_path: Path, model: str, *args, parameters=None) -> tuple:
    """The master's run of the one-component system: (columns, stderr)."""
    ssd = one_component_system(tmp_path, model, parameters)
    out = ssd.parent / "out.csv"
    done = run_cli("simulate", ssd, "--show-order", *args, "-o", out)
    assert done.returncode == 0, done.stderr
    # The FMU has model exchange only: the master integrates it.
    assert "m: ModelExchange" in done.stdout, done.stdout
    return read_csv(out), done.stderr


def exchange_note(stderr: str) -> dict:
    """The figures of the note "model exchange: N solver steps (...), M right-hand sides,
    ..., a time, b state and c step events"."""
    m = re.search(r"model exchange: (\d+) solver steps \((\d+) rejected\), (\d+) right-hand "
                  r"sides, .*, (\d+) time, (\d+) state and (\d+) step events", stderr)
    assert m, stderr
    keys = ("steps", "rejected", "rhs", "time_events", "state_events", "step_events")
    return dict(zip(keys, map(int, m.groups())))


def fmpy_me(model: str, **kw) -> dict:
    r = simulate_fmu(str(me_fmu(model)), fmi_type="ModelExchange", solver="CVode", **kw)
    return {name: np.asarray(r[name], dtype=np.float64) for name in r.dtype.names}


def at_grid(result: dict, interval: float) -> dict:
    """FMPy's rows at the output grid: it records an event's instant twice (before and
    after) and events between the grid points too; the last row at each grid time."""
    t = result["time"]
    k = np.round(t / interval)
    on = np.nonzero(np.abs(t - k * interval) <= 1e-9 * np.maximum(1.0, np.abs(t)))[0]
    last = on[np.append(k[on][1:] != k[on][:-1], True)]
    return {name: v[last] for name, v in result.items()}


# ---------------------------------------------------------------------------------------
# 1. The C ME FMUs against FMPy


def bouncing_ball_closed_form(t):
    """h(t) of the ball (g 9.81, e 0.7, h0 1, v_min 0.1) and its impact times."""
    g, e, h0, v_min = 9.81, 0.7, 1.0, 0.1
    t1 = np.sqrt(2 * h0 / g)
    h = np.where(t < t1, h0 - 0.5 * g * t**2, 0.0)
    impacts, v, start = [t1], g * t1 * e, t1
    while v >= v_min:
        flight = 2 * v / g
        inside = (t >= start) & (t < start + flight)
        s = t[inside] - start
        h[inside] = v * s - 0.5 * g * s**2
        start += flight
        impacts.append(start)
        v *= e
    return h, np.array(impacts)


def test_bouncing_ball_equals_fmpy_at_the_communication_points(tmp_path):
    ours, stderr = master(tmp_path, "BouncingBall", "--step", 0.01, "--stop", 3)
    # Both at the FMU's DefaultExperiment tolerance, 1e-6 (the master's default for it).
    theirs = at_grid(fmpy_me("BouncingBall", relative_tolerance=1e-6, output_interval=0.01,
                             stop_time=3.0, output=["h", "bounces"]), 0.01)
    assert np.allclose(ours["time"], theirs["time"], rtol=0, atol=1e-12)
    assert len(ours["time"]) == 301
    closed, impacts = bouncing_ball_closed_form(ours["time"])
    # Measured: master - FMPy 1.1e-5 m; master - closed form 5.2e-7 m; FMPy - closed form
    # 1.2e-5 m (CVode's error grows with each located impact).
    assert np.max(np.abs(ours["m.h"] - theirs["h"])) < 1e-4
    assert np.max(np.abs(ours["m.h"] - closed)) < 1e-5
    assert np.max(np.abs(theirs["h"] - closed)) < 1e-4
    # The bounce counter at every point: the impact nearest a grid point is 0.73 ms from
    # it, the impact times' errors at most 0.11 ms (FMPy's, test_c_me_fmus.py).
    assert np.array_equal(ours["m.bounces"], theirs["bounces"])
    assert ours["m.bounces"][-1] == len(impacts) == 11
    steps = np.nonzero(np.diff(ours["m.bounces"]))[0]
    # Each impact is counted in the interval that holds it.
    assert np.all((ours["time"][steps] < impacts) & (impacts <= ours["time"][steps + 1]))
    note = exchange_note(stderr)
    assert note["state_events"] >= 11 and note["time_events"] == note["step_events"] == 0, note


def down_crossings(t, x0):
    i = np.nonzero((x0[:-1] > 0) & (x0[1:] <= 0))[0]
    return t[i] + (t[i + 1] - t[i]) * x0[i] / (x0[i] - x0[i + 1])


def test_van_der_pol_at_mu_1000_crosses_down_when_fmpy_does(tmp_path):
    # The relaxation jumps take milliseconds: a crossing time read between two points
    # is off by up to their distance, so the grid is 0.05 s and the crossing times (not
    # the values at the jumps) are compared. At rtol 1e-6 the two importers' crossings
    # are 0.12 to 0.27 s (FMPy) and 0.07 to 0.12 s (master) from Radau's at 1e-10
    # (807.0847 s, 2421.4859 s); at 1e-7 both are within 0.03 s of them.
    interval, stop, rtol = 0.05, 2500.0, 1e-7
    ours, stderr = master(tmp_path, "VanDerPol", "--step", interval, "--stop", stop,
                          "--rtol", rtol)
    theirs = fmpy_me("VanDerPol", relative_tolerance=rtol, output_interval=interval,
                     stop_time=stop, output=["x0"])
    a = down_crossings(ours["time"], ours["m.x0"])
    b = down_crossings(theirs["time"], theirs["x0"])
    assert len(a) == len(b) == 2, (a, b)
    # Measured: 2e-4 s and 4.8e-3 s apart; the bound is one grid interval.
    assert np.max(np.abs(a - b)) < interval, (a, b)
    # The relaxation period (3 - 2 ln 2) mu + 3 a mu^(-1/3), a = 2.338: 1614.4 s
    # (Radau: 1614.20 s).
    assert np.diff(a)[0] == pytest.approx(np.diff(b)[0], abs=interval)
    assert np.diff(a)[0] == pytest.approx(1614.4, rel=1e-3)
    # A stiff solver's cost: measured 84,000 steps, at least one per communication
    # interval; an explicit method, stable only below ~1e-3 s here, would need millions
    # of right-hand sides.
    note = exchange_note(stderr)
    assert stop / interval <= note["steps"] < 4e5, note
    assert note["rhs"] < 1e6, note


def test_stair_counts_at_the_integers_as_fmpy_does(tmp_path):
    ours, stderr = master(tmp_path, "Stair", "--step", 0.25, "--stop", 5.5)
    theirs = at_grid(fmpy_me("Stair", output_interval=0.25, stop_time=5.5,
                             output=["counter", "level"]), 0.25)
    assert np.array_equal(ours["time"], theirs["time"])
    assert np.array_equal(ours["m.counter"], theirs["counter"])
    assert np.array_equal(ours["m.level"], ours["m.counter"])
    steps = np.nonzero(np.diff(ours["m.counter"]))[0]
    assert list(ours["time"][steps + 1]) == [1.0, 2.0, 3.0, 4.0, 5.0]
    assert list(ours["m.counter"][steps + 1]) == [1, 2, 3, 4, 5]
    # The counter is the whole seconds passed at every point (the event at t = k is
    # handled before the row at k is recorded).
    assert np.array_equal(ours["m.counter"], np.floor(ours["time"]))
    note = exchange_note(stderr)
    assert note["time_events"] == 5 and note["state_events"] == 0, note


@pytest.mark.parametrize("x_stop", [1.5, 1.37])
def test_terminator_ends_the_run_where_fmpy_ends(tmp_path, x_stop):
    ours, stderr = master(tmp_path, "Terminator", "--step", 0.1, "--stop", 3,
                          parameters={"x_stop": x_stop})
    m = re.search(r"component 'm' asked to end the simulation at t = (\S+) s "
                  r"\(terminateSimulation\)", stderr)
    assert m, stderr
    end = float(m.group(1))
    theirs = fmpy_me("Terminator", relative_tolerance=1e-6, output_interval=0.1,
                     stop_time=3.0, start_values={"x_stop": x_stop}, output=["x"])
    # Measured: the master's end 1.5e-14 s after x_stop, FMPy's at x_stop.
    assert abs(end - theirs["time"][-1]) < 1e-9
    assert abs(end - x_stop) < 1e-9
    # The rows up to the end, equal to FMPy's at the grid times; none after it.
    assert ours["time"][-1] <= end and end - ours["time"][-1] < 0.1 + 1e-9
    grid = at_grid(theirs, 0.1)
    n = len(ours["time"])
    assert np.allclose(ours["time"], grid["time"][:n], rtol=0, atol=1e-12)
    assert np.allclose(ours["m.x"], grid["x"][:n], rtol=0, atol=1e-9)


# ---------------------------------------------------------------------------------------
# 2. Faults: stopped with a message, never a hang


@pytest.mark.parametrize("solver", ["bdf", "rk4"])
@pytest.mark.parametrize("fault, says", [
    (1, r"component 'm' at t = 0\.5 s: event indicator 0 is NaN"),
    (2, r"component 'm' at t = 0\.5 s: fmi2GetDerivatives returned Error: fmi2GetDerivatives: "
        r"the derivatives cannot be evaluated at t = 0\.5 \(fault = 2\)"),
    (3, r"the event iteration at t = 0\.5 s did not settle in 100 rounds of "
        r"fmi2NewDiscreteStates: component 'm' still asks for another round "
        r"\(newDiscreteStatesNeeded\); the FMU chatters"),
])
def test_a_faulty_fmu_stops_the_run_naming_component_and_time(tmp_path, fault, says, solver):
    ssd = one_component_system(tmp_path, "Faulty", {"fault": fault})
    out = ssd.parent / "out.csv"
    done = run_cli("simulate", ssd, "--step", 0.1, "--stop", 1, "--solver", solver,
                   "-o", out, timeout=30)
    assert done.returncode == 1, done.stderr
    assert re.search(says, done.stderr), done.stderr
    # The output is written only by a run that completes.
    assert not out.exists()


def test_the_faulty_fmu_without_a_fault_runs_and_the_event_limit_is_the_option(tmp_path):
    ours, _ = master(tmp_path, "Faulty", "--step", 0.1, "--stop", 1)
    assert ours["time"][-1] == 1.0 and ours["m.x"][-1] == pytest.approx(1.0, abs=1e-9)
    ssd = one_component_system(tmp_path / "3", "Faulty", {"fault": 3})
    done = run_cli("simulate", ssd, "--step", 0.1, "--stop", 1, "--event-iterations", 7,
                   "-o", ssd.parent / "out.csv", timeout=30)
    assert done.returncode == 1
    assert "did not settle in 7 rounds" in done.stderr and "'m'" in done.stderr, done.stderr


# ---------------------------------------------------------------------------------------
# 3. The shipped ME loops against the CS loops

# (ME system, its CS system, what runs through model exchange)
LOOPS = {
    "pi_loop_me": ("pi_loop", {"robot"}),
    "pi_loop_all_me": ("pi_loop", {"robot", "reference", "navigator", "pi_R", "pi_L"}),
    "neural_loop_me": ("neural_loop", {"robot"}),
}
RTOLS = (None, 1e-8)  # the default (the robot's DefaultExperiment tolerance, 1e-6), tight


@pytest.fixture(scope="module")
def loop_runs(tmp_path_factory):
    """Every loop run once, two at a time: {(system, rtol): (columns, stdout)}."""
    need(CLI, "run `cargo build --release` first")
    out = tmp_path_factory.mktemp("loops")
    jobs = [(cs, None) for cs in ("pi_loop", "neural_loop")]
    jobs += [(me, rtol) for me in LOOPS for rtol in RTOLS]
    results, running = {}, []

    def finish(job, proc, path):
        stdout, stderr = proc.communicate(timeout=120)
        assert proc.returncode == 0, f"{job}: {stderr}"
        results[job] = (read_csv(path), stdout)

    for job in jobs:
        system, rtol = job
        path = out / f"{system}_{rtol}.csv"
        args = [str(CLI), "simulate", str(ssp(system)), "--record", ",".join(POSE),
                "--show-order", "-o", str(path)]
        if rtol is not None:
            args += ["--rtol", str(rtol)]
        running.append((job, subprocess.Popen(args, stdout=subprocess.PIPE,
                                              stderr=subprocess.PIPE, text=True), path))
        if len(running) == 2:
            finish(*running.pop(0))
    while running:
        finish(*running.pop(0))
    return results


def pose_error(a: dict, b: dict) -> np.ndarray:
    """The largest |difference| of x, y [m] and phi [rad] over the run."""
    assert np.array_equal(a["time"], b["time"])
    return np.array([np.max(np.abs(a[v] - b[v])) for v in POSE])


@pytest.mark.parametrize("system", list(LOOPS))
def test_an_me_loop_equals_its_cs_loop_within_the_tolerance(loop_runs, system):
    cs, on_me = LOOPS[system]
    reference, cs_out = loop_runs[(cs, None)]
    assert "ModelExchange" not in cs_out
    _, out = loop_runs[(system, None)]
    interfaces = dict(re.findall(r"^(\w+): (ModelExchange|CoSimulation)", out, re.M))
    assert {c for c, i in interfaces.items() if i == "ModelExchange"} == on_me, out
    default = pose_error(loop_runs[(system, None)][0], reference)
    tight = pose_error(loop_runs[(system, 1e-8)][0], reference)
    # Measured, x, y, phi at the default 1e-6: pi_loop_me 8.2e-6, 3.8e-6, 3.0e-5;
    # pi_loop_all_me 1.5e-5, 9.0e-6, 4.0e-5; neural_loop_me 6.9e-7, 4.3e-7, 2.2e-6.
    # At 1e-8: 6.1e-7, 3.0e-7, 9.5e-7; 7.1e-7, 3.7e-7, 1.1e-6; 1.4e-8, 1.4e-8, 1.8e-8.
    assert np.all(default < [1e-4, 1e-4, 4e-4]), default
    assert np.all(tight < [5e-6, 5e-6, 1e-5]), tight
    # The error falls with the tolerance: measured 13 to 50 times smaller at 1e-8.
    assert np.all(tight < default / 4), (tight, default)


# ---------------------------------------------------------------------------------------
# 4. Sweeps

SWEEP_METRICS = ["final_position_error", "final_heading_error", "settling_time",
                 "rms_v_error", "rms_omega_error", "peak_current", "rms_current", "energy",
                 "time_at_voltage_bounds"]
MASSES = [0.5, 0.8, 1.1]


def sweep_spec(system: str, rtol=None) -> dict:
    spec = {"system": system, "stop": 10.0, "metrics": SWEEP_METRICS,
            "parameters": [{"name": "robot.M", "values": MASSES}]}
    if rtol is not None:
        spec["rtol"] = rtol
    return spec


def write_toml(path: Path, spec: dict) -> Path:
    lines = [f'system = "{spec["system"]}"', f"stop = {spec['stop']!r}",
             "metrics = [" + ", ".join(f'"{m}"' for m in spec["metrics"]) + "]"]
    if "rtol" in spec:
        lines.append(f"rtol = {spec['rtol']!r}")
    lines += ["", "[[parameters]]", 'name = "robot.M"', f"values = {MASSES!r}"]
    path.write_text("\n".join(lines) + "\n")
    return path


@pytest.fixture(scope="module")
def sweeps(tmp_path_factory) -> dict:
    """The CLI's tables of the same sweep over pi_loop, and over pi_loop_me at the default
    tolerance and at 1e-8: {(system, rtol): (columns, spec file)}."""
    d = tmp_path_factory.mktemp("sweeps")
    tables = {}
    for system, rtol in (("pi_loop", None), ("pi_loop_me", None), ("pi_loop_me", 1e-8)):
        ssp(system)
        spec = write_toml(d / f"{system}_{rtol}.toml", sweep_spec(system, rtol))
        out = d / f"{system}_{rtol}.csv"
        done = run_cli("sweep", spec, "--threads", 1, "-o", out)
        assert done.returncode == 0, done.stderr
        with open(out, newline="") as f:
            rows = list(csv.DictReader(f))
        assert [r["error"] for r in rows] == [""] * len(MASSES), rows
        tables[(system, rtol)] = (
            {c: np.array([float(r[c]) for r in rows]) for c in rows[0] if c != "error"}, spec)
    return tables


# Per metric: (relative, absolute) bound on |ME - CS|; measured over the three masses,
# the largest difference at rtol 1e-8 and (in brackets) at the default 1e-6:
SWEEP_BOUNDS = {
    # 8.7e-10 m (2.3e-10 m) on values of 0.9e-7 to 1.4e-7 m: the end is at rest
    "final_position_error": (0, 1e-8),
    "final_heading_error": (0, 5e-7),      # 6.0e-8 rad (8.6e-8 rad)
    "settling_time": (0, 1.1e-2),          # 0 (0); the navigator samples rho every 10 ms
    "rms_v_error": (1e-5, 0),              # relative 1.6e-8 (1.4e-6)
    "rms_omega_error": (3e-5, 0),          # 7.2e-8 (3.8e-6)
    "peak_current": (1e-6, 0),             # 1.3e-11 (1.1e-12): the current limit I_max
    "rms_current": (3e-5, 0),              # 5.6e-8 (2.8e-6)
    "energy": (1e-4, 0),                   # 5.0e-7 (1.2e-5)
    "time_at_voltage_bounds": (0, 5e-3),   # 0 (0); the rows are 1 ms apart
}


@pytest.mark.parametrize("rtol", [None, 1e-8])
def test_a_sweep_of_the_me_loop_equals_the_sweep_of_the_cs_loop(sweeps, rtol):
    cs, _ = sweeps[("pi_loop", None)]
    me, _ = sweeps[("pi_loop_me", rtol)]
    assert list(me) == list(cs) == ["run", "robot.M", *SWEEP_METRICS]
    assert list(me["run"]) == [0, 1, 2] and list(me["robot.M"]) == MASSES
    for metric, (rel, abs_) in SWEEP_BOUNDS.items():
        assert np.allclose(me[metric], cs[metric], rtol=rel, atol=abs_), (
            metric, me[metric] - cs[metric])
    # The metrics measure the runs: the mass changes them.
    assert len(set(me["energy"])) == 3


def test_the_sweep_tolerance_reaches_the_solver(sweeps):
    cs, _ = sweeps[("pi_loop", None)]
    default, _ = sweeps[("pi_loop_me", None)]
    tight, _ = sweeps[("pi_loop_me", 1e-8)]
    # Measured, |ME - CS| at the default over that at 1e-8: energy 24, rms_current 66,
    # rms_omega_error 41.
    for metric in ("energy", "rms_current", "rms_omega_error"):
        far = np.max(np.abs(default[metric] - cs[metric]))
        near = np.max(np.abs(tight[metric] - cs[metric]))
        assert near < far / 3, (metric, near, far)


def test_a_bad_solver_setting_in_a_sweep_is_refused_by_name(tmp_path):
    spec = write_toml(tmp_path / "bad.toml", sweep_spec("pi_loop_me", -1e-6))
    done = run_cli("sweep", spec, "-o", tmp_path / "out.csv")
    assert done.returncode == 1
    assert "rtol = -0.000001 must be a positive number" in done.stderr, done.stderr


# ---------------------------------------------------------------------------------------
# 5. The Python package


def package_ssp(name: str) -> Path:
    shipped = diffdrive.ssp_path(name)
    assert shipped.read_bytes() == ssp(name).read_bytes(), (
        f"{shipped} is not the packaged {name}: reinstall the package (pip install ./python)")
    return shipped


@pytest.mark.parametrize("rtol", [None, 1e-8])
def test_the_package_runs_an_me_system_as_the_cli_does(tmp_path, rtol):
    kw = {} if rtol is None else {"rtol": rtol}
    sim = diffdrive.Simulation(str(package_ssp("pi_loop_me")), stop=2.0, record=list(POSE),
                               **kw)
    first = sim.run()
    again = sim.run()  # from fmi2Reset: the model-exchange part starts over too
    out = tmp_path / "cli.csv"
    args = ["simulate", ssp("pi_loop_me"), "--stop", 2, "--record", ",".join(POSE), "-o", out]
    done = run_cli(*args, *(["--rtol", rtol] if rtol else []))
    assert done.returncode == 0, done.stderr
    cli = read_csv(out)
    assert sim.header == list(cli) == ["time", *POSE]
    for name in cli:
        # The CSV holds the shortest exact form of each number: equal to the bit.
        assert np.array_equal(first[name], cli[name]), name
        assert np.array_equal(again[name], cli[name]), name


def test_the_package_solver_settings_change_the_run_and_are_checked():
    path = str(package_ssp("pi_loop_me"))
    settings = ({"rtol": 1e-6}, {"rtol": 1e-9}, {"solver": "rk4", "solver_step": 5e-5})
    cs = diffdrive.Simulation(str(package_ssp("pi_loop")), stop=1.0, record=["robot.x"]).run()
    err = []
    for kw in settings:
        run = diffdrive.Simulation(path, stop=1.0, record=["robot.x"], **kw).run()
        err.append(np.max(np.abs(run["robot.x"] - cs["robot.x"])))
    # Measured, |x - x of the CS loop| over 1 s: 6.2e-6 m at rtol 1e-6, 8.2e-9 m at 1e-9;
    # RK4 at 50 us 7.0e-9 m.
    assert err[1] < err[0] / 10 and err[0] < 1e-4, err
    assert 0 < err[2] < 1e-7, err
    # The robot is stiff: RK4 at the default step (the communication step, 1 ms) is
    # unstable (so is it at 100 us, and Euler at 50 us), and the run stops naming the
    # component rather than recording what overflowed.
    with pytest.raises(diffdrive.SimulationError,
                       match=r"component 'robot' at t = .* is not a finite number"):
        diffdrive.Simulation(path, stop=1.0, solver="rk4").run()
    for kw, says in [({"rtol": -1.0}, "rtol = -1 must be a positive number"),
                     ({"atol": float("nan")}, "atol = NaN must be a positive number"),
                     ({"solver_step": 0.0}, "solver_step = 0 must be a positive number"),
                     ({"event_iterations": 0}, "event_iterations = 0 must be at least 1"),
                     ({"solver": "cvode"}, "unknown solver 'cvode': one of bdf, euler, rk4")]:
        with pytest.raises(ValueError, match=re.escape(says)):
            diffdrive.Simulation(path, stop=1.0, **kw)


def test_the_package_sweeps_an_me_system_as_the_cli_does(sweeps):
    package_ssp("pi_loop_me")  # the bare name is the package's system
    for rtol in (None, 1e-8):
        table, spec_file = sweeps[("pi_loop_me", rtol)]
        df = diffdrive.sweep(str(spec_file), threads=1)
        assert df["error"].isna().all()
        for c in table:
            assert np.array_equal(df[c].to_numpy(dtype=np.float64), table[c]), (rtol, c)
