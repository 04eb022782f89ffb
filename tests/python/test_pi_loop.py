"""The paper's PI loop (Fig. 3; systems/pi_loop/SystemStructure.ssd, packaged as
target/ssp/pi_loop.ssp) in three importers, against the project's Rust master.

- FMPy's FMU2Slave wired by hand (pi_loop_fmpy.py) on the master's schedule:
  the same numbers, to 1e-9.
- libcosim's SSP loader: a Jacobi scheme, so every connection adds one step of delay;
  close to the master, not equal.
- FMPy's SSP runner: Jacobi too, and it ignores the parameter bindings (the robot
  starts at its start values), so only the end state is comparable.

The robot starts at [0.5 0 pi]; the reference moves from the origin along pi/4 at
0.5 m/s for 3 s and stops at 1.5 m, where the robot's axle midpoint should end.
"""

import csv
import math
import re
import shutil
import subprocess
import zipfile

import numpy as np
import pytest
from libcosimpy.CosimEnums import CosimVariableType
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver

from conftest import MODEL_NAMES, TARGET_DIR, fmu_file
from pi_loop_fmpy import RECORD, axle_midpoint, run_pi_loop

STOP = 10.0
STEP = 1e-3
N = round(STOP / STEP)
GOAL = (1.5 * math.cos(math.pi / 4), 1.5 * math.sin(math.pi / 4), math.pi / 4)
D = 0.005  # Table 1: P is d ahead of the axle midpoint


def goal_error(x, y, phi):
    """Distance of the axle midpoint from the final reference point, and heading error."""
    xm, ym = axle_midpoint(x, y, phi, D)
    return math.hypot(xm - GOAL[0], ym - GOAL[1]), abs(phi - GOAL[2])


@pytest.fixture(scope="session")
def ssp_file():
    for name in MODEL_NAMES:
        fmu_file(name)  # fails clearly when the FMUs are missing
    path = TARGET_DIR / "ssp" / "pi_loop.ssp"
    if not path.is_file():
        pytest.fail(f"{path} is missing: run `cargo run --release -- package` first", pytrace=False)
    return path


@pytest.fixture(scope="session")
def master(ssp_file, tmp_path_factory):
    """The Rust master's run of the SSP, recording RECORD: {column: array}."""
    binary = TARGET_DIR / "release" / "diffdrive"
    if not binary.is_file():
        pytest.fail(f"{binary} is missing: run `cargo run --release -- package` first", pytrace=False)
    out = tmp_path_factory.mktemp("master") / "pi_loop.csv"
    done = subprocess.run(
        [str(binary), "simulate", str(ssp_file), "--record", ",".join(RECORD), "-o", str(out)],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, f"diffdrive simulate failed:\n{done.stdout}\n{done.stderr}"
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], np.array([[float(v) for v in r] for r in rows[1:]])
    assert header == ["time", *RECORD]
    return {name: data[:, i] for i, name in enumerate(header)}


@pytest.fixture(scope="session")
def fmpy_loop():
    return run_pi_loop(fmu_file("DiffDriveRobot").parent, STOP, STEP, RECORD)


def test_fmpy_loop_reaches_the_final_posture(fmpy_loop):
    first, last = fmpy_loop[0], fmpy_loop[-1]
    # the SSD's bindings are applied: the robot starts at [0.5 0 pi]
    assert (first["robot.x"], first["robot.y"], first["robot.phi"]) == (0.5, 0.0, math.pi)
    assert len(fmpy_loop) == N + 1 and last["time"] == pytest.approx(STOP, abs=1e-12)
    assert last["navigator.rho"] < 1e-3
    assert abs(last["navigator.alpha"]) < 1e-3 and abs(last["navigator.beta"]) < 1e-3
    distance, heading = goal_error(last["robot.x"], last["robot.y"], last["robot.phi"])
    assert distance < 1e-3 and heading < 1e-3, (distance, heading)


def test_fmpy_loop_equals_the_master(fmpy_loop, master, compat):
    """The same Gauss-Seidel schedule from Python gives the master's numbers."""
    assert len(master["time"]) == len(fmpy_loop) == N + 1
    worst = {}
    for name in ("time", *RECORD):
        worst[name] = float(np.max(np.abs(master[name] - fmpy_loop[name])))
    print("max |master - FMPy loop|:", worst)
    assert max(worst.values()) <= 1e-9, worst
    compat.record("FMPy", "co-simulation",
                  "the PI loop wired from `FMU2Slave`s equals the master to 1e-9", "pi_loop.ssp")


def time_series(observer, slave, vr, n):
    """Steps 0..n of a variable. libcosimpy 0.0.6 trims a sample array by counting its
    zero step numbers, which drops one real sample whenever step 0 is asked for, so step 0
    is read in a call of its own that asks for two."""
    _, steps0, values0 = observer.time_series_real_samples(slave, vr, from_step=0, sample_count=2)
    times, steps, values = observer.time_series_real_samples(slave, vr, from_step=1, sample_count=n)
    assert list(steps0) == [0] and list(steps) == list(range(1, n + 1))
    assert times[-1] == round(n * STEP * 1e9)
    return np.array(values0 + values)


def test_libcosim_runs_the_ssp(ssp_file, master, tmp_path, compat):
    """libcosim loads the SSD as it is (its connections, the parameter bindings, the OSP
    step annotation) and converges to the same posture. Its fixed-step algorithm is
    Jacobi: it steps every FMU, then transfers the outputs, so each connection delays by
    one 1 ms step (the feedthrough chain robot -> navigator -> PI -> robot by three) and
    the trajectory departs from the master's, a little."""
    log_output_level(CosimLogLevel.WARNING)
    unpacked = tmp_path / "pi_loop"
    with zipfile.ZipFile(ssp_file) as zf:
        zf.extractall(unpacked)
    execution = CosimExecution.from_ssp_file(str(unpacked))
    assert execution.num_slaves() == 5
    index = {name: execution.slave_index_from_instance_name(name) for name in
             ("robot", "reference", "navigator", "pi_R", "pi_L")}
    assert None not in index.values(), index
    names = {name: {v.name.decode(): v.reference for v in execution.slave_variables(i)}
             for name, i in index.items()}
    observer = CosimObserver.create_time_series(buffer_size=N + 10)
    assert execution.add_observer(observer=observer)
    wanted = [full.split(".", 1) for full in RECORD]
    for c, v in wanted:
        assert observer.start_time_series(index[c], names[c][v], CosimVariableType.REAL)
    assert execution.simulate_until(target_time=round(STOP * 1e9)), "simulate_until failed"
    status = execution.status()
    assert status.current_time == round(STOP * 1e9) and status.error_code == 0, status
    run = {f"{c}.{v}": time_series(observer, index[c], names[c][v], N) for c, v in wanted}

    # the bindings are applied: the robot starts at [0.5 0 pi]
    assert (run["robot.x"][0], run["robot.y"][0], run["robot.phi"][0]) == (0.5, 0.0, math.pi)
    # it reaches the final posture, within what the delays allow
    assert run["navigator.rho"][-1] < 1e-2
    assert abs(run["navigator.alpha"][-1]) < 1e-2 and abs(run["navigator.beta"][-1]) < 1e-2
    distance, heading = goal_error(run["robot.x"][-1], run["robot.y"][-1], run["robot.phi"][-1])
    assert distance < 1e-2 and heading < 1e-2, (distance, heading)
    # close to the master's trajectory but not equal to it
    deviation = np.hypot(run["robot.x"] - master["robot.x"], run["robot.y"] - master["robot.y"])
    k = int(np.argmax(deviation))
    print(f"libcosim: max position deviation from the master {deviation[k]:.3e} m at "
          f"t = {k * STEP:.3f} s; final rho {run['navigator.rho'][-1]:.3e} m")
    assert 1e-9 < deviation[k] < 0.03
    compat.record("libcosim", "SSP",
                  "`from_ssp_file`: bindings applied, reaches the goal; Jacobi, within 0.03 m "
                  "of the master", ssp_file)


def test_fmpy_ssp_runner(ssp_file, compat):
    """FMPy's `simulate_ssp` on the same file, as far as its limits allow.

    How it differs from the master, and why:
    - it ignores the SSD's parameter bindings, so the robot starts at its start values
      [0 0 0] rather than [0.5 0 pi] (tau_zR/tau_zL are not connectors and keep their
      start value 0, which is what the bindings say anyway);
    - every connector starts at 0, and it is Jacobi: each FMU gets its inputs from the
      values the others had before the step, steps, and only then are outputs passed on,
      so every connection delays by one step: the PI answers the navigator one step
      late and the robot first moves two steps in;
    - each row is labelled with the step's start time but holds the values after it,
      and it accumulates time by repeated addition.
    The robot still gets to the goal, which is all that can be compared.
    """
    from fmpy.ssp.simulation import simulate_ssp

    r = simulate_ssp(str(ssp_file), stop_time=STOP, step_size=STEP)
    assert N <= len(r) <= N + 1
    # bindings ignored: the robot starts at the origin, heading 0 (the master: 0.5, 0, pi)
    assert (r["robot.x"][0], r["robot.y"][0], r["robot.phi"][0]) == (0.0, 0.0, 0.0)
    # one step of delay per connection: in the first step the PI still sees
    # omega_ref = 0 while the navigator already asks for more, and the robot moves only
    # in the third step (the master's robot moves in the first, at u = 4 V)
    assert r["navigator.omega_Rref"][0] > 0.0 and r["pi_R.u"][0] == 0.0 < r["pi_R.u"][1]
    assert r["robot.x"][1] == 0.0 < r["robot.x"][2], "u reaches the robot two steps in"
    # it still approaches the goal and ends at it
    xm, ym = axle_midpoint(r["robot.x"], r["robot.y"], r["robot.phi"], D)
    distance = np.hypot(xm - GOAL[0], ym - GOAL[1])
    assert distance[len(r) // 2] < distance[0] and distance[-1] < 1e-3, distance[[0, -1]]
    assert abs(r["robot.phi"][-1] - GOAL[2]) < 1e-2
    print(f"FMPy simulate_ssp: end (x, y, phi) = ({r['robot.x'][-1]:.6f}, {r['robot.y'][-1]:.6f}, "
          f"{r['robot.phi'][-1]:.6f}); axle midpoint {distance[-1]:.2e} m from the goal")
    compat.record("FMPy", "SSP", "`simulate_ssp`: reaches the goal", ssp_file,
                  result="passes; ignores the parameter bindings (Jacobi)")


def libcosim_final(directory, stop=3.0):
    """libcosim's run of an unpacked system: (robot.x, robot.y, navigator.rho) at `stop`,
    and the values its instances hold of the parameters the sets bind."""
    execution = CosimExecution.from_ssp_file(str(directory))
    index = {name: execution.slave_index_from_instance_name(name)
             for name in ("robot", "navigator", "pi_R")}
    names = {name: {v.name.decode(): v.reference for v in execution.slave_variables(i)}
             for name, i in index.items()}
    observer = CosimObserver.create_last_value()
    assert execution.add_observer(observer=observer)
    assert execution.simulate_until(target_time=round(stop * 1e9)), "simulate_until failed"
    get = lambda c, *v: observer.last_real_values(index[c], [names[c][n] for n in v])  # noqa: E731
    return {"robot": get("robot", "x", "y", "x0", "M"), "navigator": get("navigator", "rho", "k_rho"),
            "pi_R": get("pi_R", "pole_re")}


def test_libcosim_applies_the_parameter_files_it_reads(ssp_file, tmp_path, compat):
    """The shipped sets (resources/parameters/*.ssv) through libcosim: with them its run is
    the run of the system without them (the sets hold the FMUs' start values), and a
    changed navigator.ssv or pi.ssv changes it. libcosim applies only a component's first
    ParameterBinding, so the robot gets its inline start posture (its first), robot.ssv
    and drive.ssv (second and third) stay at the start values: a changed robot.ssv does not
    reach it (docs/master.md, the shipped parameter sets)."""
    log_output_level(CosimLogLevel.ERROR)

    def unpacked(name, edit=None):
        d = tmp_path / name
        with zipfile.ZipFile(ssp_file) as zf:
            zf.extractall(d)
        if edit:
            edit(d)
        return d

    def replace(path, old, new):
        text = path.read_text()
        assert text.count(old) == 1, (path, old)
        path.write_text(text.replace(old, new))

    def without_files(d):
        """The system as it was bound before the sets: inline values only."""
        ssd = d / "SystemStructure.ssd"
        text = re.sub(r'\s*<ssd:ParameterBinding source="[^"]+"/>', "", ssd.read_text())
        text = re.sub(r"\s*<ssd:ParameterBindings>\s*</ssd:ParameterBindings>", "", text)
        ssd.write_text(text)
        shutil.rmtree(d / "resources" / "parameters")

    shipped = libcosim_final(unpacked("shipped"))
    inline = libcosim_final(unpacked("inline", without_files))
    assert shipped == inline, (shipped, inline)
    assert shipped["robot"][2] == 0.5, "the robot's inline start posture applied"
    gains = libcosim_final(unpacked("gains", lambda d: replace(
        d / "resources" / "parameters" / "navigator.ssv",
        '"k_rho"><ssv:Real value="2"/>', '"k_rho"><ssv:Real value="1"/>')))
    assert gains["navigator"][1] == 1.0 and shipped["navigator"][1] == 2.0
    assert gains["robot"][:2] != shipped["robot"][:2], "a slower approach"
    poles = libcosim_final(unpacked("poles", lambda d: replace(
        d / "resources" / "parameters" / "pi.ssv",
        '"pole_re"><ssv:Real value="-15"/>', '"pole_re"><ssv:Real value="-8"/>')))
    assert poles["pi_R"][0] == -8.0 and poles["robot"][:2] != shipped["robot"][:2]
    heavy = libcosim_final(unpacked("heavy", lambda d: replace(
        d / "resources" / "parameters" / "robot.ssv",
        '"M"><ssv:Real value="0.5"/>', '"M"><ssv:Real value="2"/>')))
    assert heavy == shipped, "libcosim applies the robot's first binding only"
    compat.record("libcosim", "SSP", "the shipped .ssv parameter sets applied", ssp_file,
                  result="passes; applies only each component's first ParameterBinding")
