"""Physics of the packaged FMUs as FMPy (0.3.32) simulates them in co-simulation, plus a
hand-driven FMU2Slave session and the `fmpy simulate` command line at extreme steps."""

import csv
import math
import shutil
import subprocess

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Slave

from conftest import value_references, venv_tool

# Default drive parameters (the FMUs' start values) and the figures they give, eq. (36).
N = 80.0 / 12.0
K_TAU = 6.8105e-3
R_A = 1.9083
B_E = 4.0447e-5
R = 0.025
B = 0.035
GAIN = 21.23  # steady-state wheel speed per volt, rad/s/V
T2 = 0.1394  # slow (mechanical) time constant, s
I_MAX = 1.0
H = 1e-3

# What the tests below check, as docs/compatibility.md lists it.
WHEEL_CHECK = "`simulate_fmu`: the motor gain, time constant and current limit of the model"
ROBOT_CHECK = "`simulate_fmu`: straight line, left turn, current limit and brake torque"
CLI_CHECK = "`fmpy simulate` at output intervals of 0.1 ms and 0.1 s"


def sim(fmu, stop_time, **kwargs):
    kwargs.setdefault("output_interval", H)
    return simulate_fmu(
        str(fmu),
        fmi_type="CoSimulation",
        stop_time=stop_time,
        **kwargs,
    )


def constant_input(stop_time, **signals):
    """A structured array holding each signal constant over [0, stop_time]."""
    dtype = [("time", np.float64)] + [(name, np.float64) for name in signals]
    rows = [(0.0, *signals.values()), (stop_time, *signals.values())]
    return np.array(rows, dtype=dtype)


def crossing_time(t, y, level):
    """First time y reaches level, linearly interpolated between samples."""
    k = int(np.argmax(y >= level))
    assert y[k] >= level, "level never reached"
    assert k > 0
    return t[k - 1] + (level - y[k - 1]) * (t[k] - t[k - 1]) / (y[k] - y[k - 1])


# ---------------------------------------------------------------------------- WheelDrive


@pytest.fixture(scope="module")
def wheel_1v(wheel_fmu):
    return sim(wheel_fmu, 2.0, input=constant_input(2.0, u=1.0))


def test_wheel_steady_state_speed(wheel_1v, compat):
    t, omega = wheel_1v["time"], wheel_1v["omega"]
    assert np.all(np.isfinite(omega))
    assert t[-1] == pytest.approx(2.0)
    after = t >= 1.5  # more than 10 time constants
    assert np.all(np.abs(omega[after] - GAIN) <= 0.005 * GAIN), omega[after][[0, -1]]
    assert np.max(omega) <= GAIN * 1.005, "overshoot: the response is overdamped"
    compat.record("FMPy", "co-simulation", WHEEL_CHECK, "WheelDrive")


def test_wheel_steady_state_current(wheel_1v, compat):
    omega, i = wheel_1v["omega"][-1], wheel_1v["i"][-1]
    expected = B_E * omega / (N * K_TAU)  # friction torque carried by the motor
    assert expected == pytest.approx(0.01891, rel=0.01)
    assert i == pytest.approx(expected, rel=0.01)
    compat.record("FMPy", "co-simulation", WHEEL_CHECK, "WheelDrive")


def test_wheel_time_constant(wheel_1v, compat):
    t, omega = wheel_1v["time"], wheel_1v["omega"]
    final = omega[-1]
    t63 = crossing_time(t, omega, (1.0 - math.exp(-1.0)) * final)
    assert t63 == pytest.approx(T2, rel=0.03)
    compat.record("FMPy", "co-simulation", WHEEL_CHECK, "WheelDrive")


def test_wheel_start_values_same_as_input(wheel_fmu, wheel_1v, compat):
    """u set as a start value instead of an input signal gives the same trajectory."""
    res = sim(wheel_fmu, 2.0, start_values={"u": 1.0})
    assert np.allclose(res["omega"], wheel_1v["omega"], rtol=1e-9, atol=1e-9)
    compat.record("FMPy", "co-simulation", WHEEL_CHECK, "WheelDrive")


def test_wheel_applied_voltage_and_current_limit(wheel_fmu, compat):
    res = sim(wheel_fmu, 1.0, start_values={"u": 4.0})
    t, i, ua = res["time"], res["i"], res["u_applied"]
    after = t >= 1e-3
    assert np.max(np.abs(i[after])) <= I_MAX + 1e-3
    assert np.max(i[after][:20]) >= 0.99 * I_MAX, "the current limit is not reached"
    assert ua[1] < 4.0 - 0.5, "the limit does not reduce the applied voltage at first"
    assert ua[-1] == pytest.approx(4.0), "the limit is released at speed"
    compat.record("FMPy", "co-simulation", WHEEL_CHECK, "WheelDrive")


# ------------------------------------------------------------------------ DiffDriveRobot


def test_robot_straight_line(robot_fmu, compat):
    res = sim(robot_fmu, 3.0, start_values={"u_R": 2.0, "u_L": 2.0, "phi0": 0.0})
    t, x, y, phi = res["time"], res["x"], res["y"], res["phi"]
    assert np.all(np.isfinite(x))
    assert np.max(np.abs(y)) < 1e-9
    assert np.max(np.abs(phi)) < 1e-9
    assert np.max(np.abs(res["omega"])) < 1e-9
    assert np.all(np.diff(x) >= 0.0) and x[-1] > x[1] > 0.0
    assert np.allclose(res["omega_R"], res["omega_L"], rtol=0, atol=1e-9)
    # steady state: the wheels turn at 21.23 rad/s/V, v = r omega_wheel
    assert res["omega_R"][-1] == pytest.approx(2.0 * GAIN, rel=0.005)
    assert res["v"][-1] == pytest.approx(R * 2.0 * GAIN, rel=0.005)
    # the distance is the integral of the speed
    assert x[-1] == pytest.approx(np.trapezoid(res["v"], t), rel=1e-3)
    compat.record("FMPy", "co-simulation", ROBOT_CHECK, "DiffDriveRobot")


def test_robot_turns_left(robot_fmu, compat):
    res = sim(robot_fmu, 2.0, input=constant_input(2.0, u_R=3.0, u_L=1.5))
    phi, omega = res["phi"], res["omega"]
    assert np.all(np.diff(phi) >= 0.0) and phi[-1] > 0.5
    assert omega[-1] > 0.0
    half_turn = (res["time"] > 0.0) & (phi < math.pi)
    assert np.all(res["y"][half_turn] > 0.0), "turning left from phi = 0 moves towards +y"
    # eq. (6): omega = r (omega_R - omega_L) / (2 b), v = r (omega_R + omega_L) / 2
    wr, wl = res["omega_R"][-1], res["omega_L"][-1]
    assert omega[-1] == pytest.approx(R * (wr - wl) / (2 * B), rel=1e-6)
    assert res["v"][-1] == pytest.approx(R * (wr + wl) / 2, rel=1e-6)
    assert wr > wl > 0.0
    compat.record("FMPy", "co-simulation", ROBOT_CHECK, "DiffDriveRobot")


def test_robot_current_limit_held_and_active(robot_fmu, compat):
    res = sim(robot_fmu, 1.0, start_values={"u_R": 4.0, "u_L": 4.0})
    t = res["time"]
    after = t >= 1e-3
    for side in ("i_R", "i_L"):
        i = res[side]
        assert np.max(np.abs(i[after])) <= I_MAX + 1e-3, side
        assert np.max(i[t <= 0.05]) >= 0.99 * I_MAX, f"{side}: the limit is never active"
    assert res["u_R_applied"][1] < 4.0 - 0.5
    # without the limit the initial current would be u / R_a = 2.1 A
    assert 4.0 / R_A > 2.0
    compat.record("FMPy", "co-simulation", ROBOT_CHECK, "DiffDriveRobot")


def test_robot_lower_current_limit(robot_fmu, compat):
    res = sim(robot_fmu, 1.0, start_values={"u_R": 4.0, "u_L": 4.0, "I_max": 0.5})
    t, i = res["time"], res["i_R"]
    after = t >= 1e-3
    assert np.max(np.abs(i[after])) <= 0.5 + 1e-3
    assert np.max(i[t <= 0.05]) >= 0.99 * 0.5
    # a lower limit means a slower start
    ref = sim(robot_fmu, 1.0, start_values={"u_R": 4.0, "u_L": 4.0})
    assert res["v"][100] < ref["v"][100] * 0.9
    compat.record("FMPy", "co-simulation", ROBOT_CHECK, "DiffDriveRobot")


def test_robot_brake_torque(robot_fmu, compat):
    base = {"u_R": 2.0, "u_L": 2.0}
    free = sim(robot_fmu, 2.0, start_values=base)
    braked = sim(robot_fmu, 2.0, start_values={**base, "tau_zR": 0.01})
    assert braked["omega_R"][-1] < free["omega_R"][-1] - 1.0
    assert braked["omega_R"][-1] < braked["omega_L"][-1]
    assert braked["omega"][-1] < 0.0, "braking the right wheel turns the robot right"
    assert braked["phi"][-1] < 0.0
    compat.record("FMPy", "co-simulation", ROBOT_CHECK, "DiffDriveRobot")


# ------------------------------------------------------------------ FMU2Slave by hand


def test_fmu2slave_by_hand(robot_fmu, tmp_path, compat):
    md = read_model_description(str(robot_fmu))
    vr = value_references(robot_fmu)
    unzipdir = extract(str(robot_fmu), unzipdir=str(tmp_path / "robot"))
    fmu = FMU2Slave(
        guid=md.guid,
        unzipDirectory=unzipdir,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName="robot1",
    )
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        # Lazy feedthrough: a Get right after a Set sees the new input, also here.
        fmu.setReal([vr["u_R"]], [1.5])
        assert fmu.getReal([vr["u_R_applied"]]) == [pytest.approx(1.5)]
        # At rest the current limit clamps the applied voltage to R_a I_max.
        fmu.setReal([vr["u_R"]], [3.0])
        assert fmu.getReal([vr["u_R_applied"]]) == [pytest.approx(R_A * I_MAX)]
        fmu.setReal([vr["u_L"]], [-1.0])  # below U_min = 0
        assert fmu.getReal([vr["u_L_applied"]]) == [pytest.approx(0.0)]
        fmu.setReal([vr["u_R"], vr["u_L"]], [2.0, 2.0])
        fmu.exitInitializationMode()

        t = 0.0
        outs = [vr[n] for n in ("x", "y", "phi", "v", "omega_R", "i_R")]
        xs = []
        for k in range(50):
            fmu.doStep(currentCommunicationPoint=t, communicationStepSize=H)
            t = (k + 1) * H
            x, y, phi, v, omega_r, i_r = fmu.getReal(outs)
            xs.append(x)
            assert all(math.isfinite(q) for q in (x, y, phi, v, omega_r, i_r))
            assert abs(y) < 1e-12 and abs(phi) < 1e-12
            assert abs(i_r) <= I_MAX + 1e-3
        assert xs[-1] > xs[0] > 0.0
        assert v == pytest.approx(R * omega_r, rel=1e-9)
        # a changed input shows in the feedthrough output before the next step
        fmu.setReal([vr["u_R"]], [0.0])
        (ua,) = fmu.getReal([vr["u_R_applied"]])
        assert ua == pytest.approx(0.0)
        fmu.terminate()
    finally:
        fmu.freeInstance()
    shutil.rmtree(unzipdir, ignore_errors=True)
    compat.record("FMPy", "co-simulation",
                  "`FMU2Slave` by hand: feedthrough during initialization, 50 steps",
                  "DiffDriveRobot")


# -------------------------------------------------------- fmpy simulate (command line)


def fmpy_simulate(fmu, tmp_path, interval, stop, start_values):
    out = tmp_path / f"{fmu.stem}_{interval:g}.csv"
    args = [venv_tool("fmpy"), "simulate", str(fmu), "--interface-type", "CoSimulation"]
    args += ["--output-interval", repr(interval), "--stop-time", repr(stop)]
    args += ["--output-file", str(out), "--start-values"]
    for name, value in start_values.items():
        args += [name, repr(value)]
    proc = subprocess.run(args, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    header = [h.strip('"') for h in rows[0]]
    data = np.array([[float(v) for v in row] for row in rows[1:]])
    return {name: data[:, k] for k, name in enumerate(header)}


@pytest.mark.parametrize("interval", [1e-4, 0.1])
def test_cli_wheel_step_sizes(wheel_fmu, tmp_path, interval, compat):
    res = fmpy_simulate(wheel_fmu, tmp_path, interval, 2.0, {"u": 1.0})
    assert np.all(np.isfinite(np.column_stack(list(res.values()))))
    assert len(res["time"]) == round(2.0 / interval) + 1
    assert res["omega"][-1] == pytest.approx(GAIN, rel=0.005)
    compat.record("FMPy", "co-simulation", CLI_CHECK, "WheelDrive")


@pytest.mark.parametrize("interval", [1e-4, 0.1])
def test_cli_robot_step_sizes(robot_fmu, tmp_path, interval, compat):
    res = fmpy_simulate(robot_fmu, tmp_path, interval, 1.0, {"u_R": 3.0, "u_L": 1.5})
    assert np.all(np.isfinite(np.column_stack(list(res.values()))))
    # the same end point as the 1 ms reference: constant inputs, so the step size must
    # not matter beyond the integrator's error
    ref = sim(robot_fmu, 1.0, start_values={"u_R": 3.0, "u_L": 1.5})
    for name in ("x", "y", "phi", "omega_R", "omega_L"):
        assert res[name][-1] == pytest.approx(ref[name][-1], rel=1e-3, abs=1e-6), name
    compat.record("FMPy", "co-simulation", CLI_CHECK, "DiffDriveRobot")
