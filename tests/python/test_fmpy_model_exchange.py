"""Model exchange (FMI 2.0 ME, the same .fmu as co-simulation) in importers the project
did not write:

- FMPy 0.3.32's simulate_fmu(fmi_type='ModelExchange') of every FMU, with CVode and with
  Euler, against the same FMU in co-simulation and, where one is at hand, the plain model;
- the closed PI and neural loops of systems/ built from ME FMUs only and integrated by
  SciPy (me_loop_scipy.py), against the project's CS master on the packaged .ssp.

Two facts of FMPy 0.3.32 shape the comparisons:
- its ME Euler takes one step per output interval (step_size is only checked to divide
  it), so the Euler step is set through output_interval;
- its CS run records a row after fmi2DoStep and before the next inputs are set, so at a
  sampled FMU's sample instant the CS row shows the sample of the previous inputs (not yet
  committed); the held values between instants are what both interfaces must agree on.
"""

import functools
import math
import time

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException

import diffdrive
from conftest import TARGET_DIR, fmu_file, restore_fmpy_default_logger
from me_loop_scipy import SYSTEMS, System, run_system

RTOL_CVODE = 1e-8  # FMPy's relative_tolerance for CVode
CHECK_CVODE = 1e-5  # ME CVode against CS, relative to the signal's largest magnitude
TIMINGS = {}
# What the tests below check, as docs/compatibility.md lists it.
ME_CHECK = "`simulate_fmu` in model exchange (CVode, Euler) equals co-simulation; events located"
LOOP_CHECK = "`FMU2Model` under SciPy's Radau: the loop's path equals the master's to 1e-6 m"


@pytest.fixture(scope="module", autouse=True)
def print_timings():
    """The wall times of the runs, for the report (pytest -s)."""
    yield
    print("\nwall times [s]:", {k: round(v, 2) for k, v in TIMINGS.items()})


def start_values(fmu):
    md = read_model_description(str(fmu))
    return {v.name: float(v.start) for v in md.modelVariables
            if v.type in ("Real", "Integer") and v.start is not None}


def run(fmu, stop, fmi_type, **kwargs):
    started = time.perf_counter()
    r = simulate_fmu(str(fmu), fmi_type=fmi_type, stop_time=stop, **kwargs)
    key = f"{fmu.stem} {fmi_type} {kwargs.get('solver', '')} {kwargs.get('output_interval', '')}"
    TIMINGS[key] = time.perf_counter() - started
    return r


def cvode(fmu, stop, interval, **kwargs):
    return run(fmu, stop, "ModelExchange", solver="CVode", relative_tolerance=RTOL_CVODE,
               output_interval=interval, **kwargs)


def euler(fmu, stop, h, **kwargs):
    # FMPy's Euler steps once per output interval.
    return run(fmu, stop, "ModelExchange", solver="Euler", step_size=h, output_interval=h, **kwargs)


def steps(stop, **signals):
    """Piecewise-constant inputs, each given as [(t0, value), (t1, value), ...], as FMPy's
    input array: a repeated time is a discontinuity (an input event in ME)."""
    times = sorted({t for sig in signals.values() for t, _ in sig} | {stop})

    def value(sig, t, after):
        v = sig[0][1]
        for t_k, v_k in sig:
            if t_k < t or (after and t_k == t):
                v = v_k
        return v

    rows = []
    for t in times:
        rows.append((t, *[value(s, t, False) for s in signals.values()]))
        if t > 0.0 and t != stop:
            rows.append((t, *[value(s, t, True) for s in signals.values()]))
    return np.array(rows, dtype=[("time", float)] + [(n, float) for n in signals])


def input_events(signal):
    t = signal["time"]
    return set(t[1:][np.diff(t) == 0.0])


def event_times(r):
    """The times FMPy recorded more than once: its events."""
    t = r["time"]
    return sorted(set(t[1:][np.diff(t) == 0.0]))


def after_events(r):
    """One row per time, the last (the values once the event is over)."""
    t = r["time"]
    keep = np.append(t[1:] != t[:-1], True)
    return r[keep]


def on_grid(r, times):
    """The rows of r (after its events) at the given times, which it must hold."""
    a = after_events(r)
    idx = np.searchsorted(a["time"], times)
    assert np.allclose(a["time"][idx], times, rtol=0, atol=1e-12)
    return a[idx]


def relative_error(me, cs, names):
    return {n: float(np.max(np.abs(me[n] - cs[n])) / np.max(np.abs(cs[n]))) for n in names}


def margin_crossings(cs, signal, parameters, wheels, exclude):
    """Where the current limiter engages or releases in a CS run: the zeros of its margins
    u_c - e_b -+ R_a I_max (u_c the clamped command, e_b = N K_tau omega), linearly
    interpolated between rows; brackets holding an input event are left out (the margin
    jumps there). `wheels` maps the command's name to the speed's."""
    p = parameters
    k, margin = p["N"] * p["K_tau"], p["R_a"] * p["I_max"]
    t = cs["time"]
    found = []
    for u_name, omega_name in wheels.items():
        u = np.clip(np.interp(t, signal["time"], signal[u_name]), p["U_min"], p["U_max"])
        for side in (+1.0, -1.0):
            z = u - k * cs[omega_name] - side * margin
            for i in np.where(np.sign(z[1:]) != np.sign(z[:-1]))[0]:
                if any(t[i] <= e <= t[i + 1] for e in exclude):
                    continue
                found.append((t[i] - z[i] * (t[i + 1] - t[i]) / (z[i + 1] - z[i]), t[i], t[i + 1]))
    return sorted(found)


def limiter_leaves(cs, signal, parameters, wheels):
    """The CS rows between which u_applied goes from limited (not the clamped command) to
    unlimited or back."""
    t, brackets = cs["time"], []
    for u_name, applied in wheels.items():
        u = np.interp(t, signal["time"], signal[u_name])
        u = np.clip(u, parameters["U_min"], parameters["U_max"])
        limited = np.abs(cs[applied] - u) > 1e-9
        for i in np.where(limited[1:] != limited[:-1])[0]:
            brackets.append((t[i], t[i + 1]))
    return brackets


# ---------------------------------------------------------------------------- WheelDrive

# 3 V from rest (the current limit engages at once and releases on the way up), 6 V
# (clamped to U_max = 4 V; the limit engages again), 0 V (the low limit brakes, then
# releases).
WHEEL_STOP = 0.3
WHEEL_INPUT = steps(WHEEL_STOP, u=[(0.0, 3.0), (0.1, 6.0), (0.2, 0.0)], tau_z=[(0.0, 0.0)])
WHEEL_STATES = ("omega", "i")


@pytest.fixture(scope="module")
def wheel(wheel_fmu):
    runs = {
        "cs": run(wheel_fmu, WHEEL_STOP, "CoSimulation", input=WHEEL_INPUT, output_interval=1e-4),
        "cvode": cvode(wheel_fmu, WHEEL_STOP, 1e-4, input=WHEEL_INPUT),
    }
    for h in (1e-5, 2e-5):
        runs[h] = euler(wheel_fmu, WHEEL_STOP, h, input=WHEEL_INPUT)
    runs["parameters"] = start_values(wheel_fmu)
    return runs


def test_wheel_run_visits_every_mode_of_the_driver(wheel, compat):
    """The steps drive the ME run through the clamp and both sides of the current limit."""
    me, p = after_events(wheel["cvode"]), wheel["parameters"]
    u = np.interp(me["time"], WHEEL_INPUT["time"], WHEEL_INPUT["u"])
    u_c = np.clip(u, p["U_min"], p["U_max"])
    limited_high = me["u_applied"] < u_c - 1e-9
    limited_low = me["u_applied"] > u_c + 1e-9
    assert limited_high.any() and limited_low.any() and (~limited_high & ~limited_low).any()
    clamped = (me["time"] > 0.1) & (me["time"] < 0.2) & ~limited_high
    assert clamped.any() and np.all(me["u_applied"][clamped] == p["U_max"])
    assert np.max(np.abs(me["i"])) <= p["I_max"] * (1 + 1e-6)
    compat.record("FMPy", "model exchange", ME_CHECK, "WheelDrive")


def test_wheel_cvode_equals_co_simulation(wheel, compat):
    cs = wheel["cs"]
    me = on_grid(wheel["cvode"], cs["time"])
    err = relative_error(me, cs, WHEEL_STATES)
    print(f"WheelDrive ME CVode (rtol {RTOL_CVODE:g}) vs CS, relative:", err)
    assert max(err.values()) <= CHECK_CVODE, err
    compat.record("FMPy", "model exchange", ME_CHECK, "WheelDrive")


def test_wheel_euler_first_order(wheel, compat):
    """Explicit Euler at steps below the electrical mode's stability limit 2 T1: the
    speed's error against CS is first order in the step (halves with it) and small. The
    current's largest error is in its 23 us transients, where h/T1 = 0.4 .. 0.9 is not yet
    the asymptotic range: it only shrinks."""
    p, cs = wheel["parameters"], wheel["cs"]
    t1 = p["L_a"] / p["R_a"]  # the electrical time constant, 2.3e-5 s
    errors = {}
    for h in (1e-5, 2e-5):
        assert h < 2 * t1
        errors[h] = relative_error(on_grid(wheel[h], cs["time"]), cs, WHEEL_STATES)
    print("WheelDrive ME Euler vs CS, relative:", errors)
    assert errors[1e-5]["omega"] < 1e-4 and errors[1e-5]["i"] < 0.05, errors
    assert 1.6 < errors[2e-5]["omega"] / errors[1e-5]["omega"] < 2.4, errors
    assert errors[2e-5]["i"] > errors[1e-5]["i"], errors
    compat.record("FMPy", "model exchange", ME_CHECK, "WheelDrive")


def test_wheel_euler_step_too_long_fails_with_the_fmus_message(wheel_fmu):
    """A step beyond the stability limit lets the current grow without bound: the FMU
    refuses the overflow with fmi2Error and says why; FMPy raises (no crash)."""
    p = start_values(wheel_fmu)
    h = 1e-4
    assert h > 2 * p["L_a"] / p["R_a"]
    messages = []

    def logger(env, instance, status, category, message):
        messages.append((status, message.decode()))

    try:
        with pytest.raises(FMICallException) as failure:
            euler(wheel_fmu, WHEEL_STOP, h, input=WHEEL_INPUT, logger=logger)
    finally:
        restore_fmpy_default_logger()
    assert failure.value.function == "fmi2GetDerivatives" and failure.value.status == 3
    errors = [m for status, m in messages if status == 3]
    assert errors, messages
    assert "is not a finite number" in errors[-1] and "step too long" in errors[-1], errors


def test_wheel_limiter_events_located(wheel, compat):
    """CVode locates the current limiter's switches through the event indicators: FMPy's
    ME result has an event at each zero of the CS trajectory's limiter margin, inside the
    CS rows where u_applied leaves (or enters) the limiter."""
    p = wheel["parameters"]
    inputs = input_events(WHEEL_INPUT)
    # FMPy's CVode may add an event a few ulp after an input event (the indicators jump
    # with the input); both are left out
    me_events = [t for t in event_times(wheel["cvode"]) if min(abs(t - e) for e in inputs) > 1e-9]
    crossings = margin_crossings(wheel["cs"], WHEEL_INPUT, p, {"u": "omega"}, inputs)
    brackets = limiter_leaves(wheel["cs"], WHEEL_INPUT, p, {"u": "u_applied"})
    print("WheelDrive: ME state events", me_events, "CS margin zeros", [c[0] for c in crossings])
    assert len(me_events) == len(crossings) >= 3, (me_events, crossings)
    for t_me, (t_cs, lo, hi) in zip(me_events, crossings):
        assert abs(t_me - t_cs) < 1e-7, (t_me, t_cs)
        assert any(a <= t_me <= b for a, b in brackets), (t_me, brackets)
    compat.record("FMPy", "model exchange", ME_CHECK, "WheelDrive")


def test_wheel_steady_state_in_model_exchange(wheel_fmu, compat):
    """1 V stays inside the driver's limits, so the wheel is the linear system of eq. (19):
    ME follows its closed-form step response and settles at Z = 21.23 rad/s per V (36)."""
    p = start_values(wheel_fmu)
    assert 1.0 < p["R_a"] * p["I_max"], "the current limit stays off"
    r = after_events(cvode(wheel_fmu, 2.0, 1e-3, start_values={"u": 1.0}))
    k = p["N"] * p["K_tau"]
    constant = p["B_e"] * p["R_a"] + k * k
    total = (p["J_e"] * p["R_a"] + p["B_e"] * p["L_a"]) / constant  # T1 + T2
    product = p["J_e"] * p["L_a"] / constant  # T1 T2
    t2 = 0.5 * (total + math.sqrt(total * total - 4 * product))
    t1, z = product / t2, k / constant
    t = r["time"]
    closed_form = z * (t2 * -np.expm1(-t / t2) - t1 * -np.expm1(-t / t1)) / (t2 - t1)
    assert np.max(np.abs(r["omega"] - closed_form)) <= 1e-6 * z
    assert r["omega"][-1] == pytest.approx(21.23, rel=5e-4)
    assert z == pytest.approx(21.23, rel=5e-4)
    compat.record("FMPy", "model exchange", ME_CHECK, "WheelDrive")


# ------------------------------------------------------------------------ DiffDriveRobot

# Different steps per wheel: the right from rest at 3 V (limited, released) and then to
# 0 V (the low limit, released); the left at 1.5 V, then 5 V (clamped, limited, released).
ROBOT_STOP = 0.25
ROBOT_INPUT = steps(ROBOT_STOP, u_R=[(0.0, 3.0), (0.2, 0.0)], u_L=[(0.0, 1.5), (0.05, 5.0)],
                    tau_zR=[(0.0, 0.0)], tau_zL=[(0.0, 0.0)])
ROBOT_STATES = ("x", "y", "phi", "v", "omega", "i_R", "i_L")
ROBOT_OUTPUTS = ROBOT_STATES + ("omega_R", "omega_L", "u_R_applied", "u_L_applied")


@pytest.fixture(scope="module")
def robot(robot_fmu):
    kw = dict(input=ROBOT_INPUT, output=ROBOT_OUTPUTS)
    return {
        "cs": run(robot_fmu, ROBOT_STOP, "CoSimulation", output_interval=1e-4, **kw),
        "cvode": cvode(robot_fmu, ROBOT_STOP, 1e-4, **kw),
        "euler": euler(robot_fmu, ROBOT_STOP, 1e-5, **kw),
        "parameters": start_values(robot_fmu),
    }


def test_robot_cvode_equals_co_simulation(robot, compat):
    cs = robot["cs"]
    err = relative_error(on_grid(robot["cvode"], cs["time"]), cs, ROBOT_STATES)
    print(f"DiffDriveRobot ME CVode (rtol {RTOL_CVODE:g}) vs CS, relative:", err)
    assert max(err.values()) <= CHECK_CVODE, err
    # the run turns the robot: both coordinates and the heading move
    assert min(np.ptp(cs[n]) for n in ("x", "y", "phi")) > 1e-3
    compat.record("FMPy", "model exchange", ME_CHECK, "DiffDriveRobot")


def test_robot_euler_within_its_first_order_error(robot, compat):
    cs = robot["cs"]
    euler_err = relative_error(on_grid(robot["euler"], cs["time"]), cs, ROBOT_STATES)
    cvode_err = relative_error(on_grid(robot["cvode"], cs["time"]), cs, ROBOT_STATES)
    print("DiffDriveRobot ME Euler (h = 1e-5 s) vs CS, relative:", euler_err)
    # the path to 1e-3 of its extent; the currents' 23 us transients worst (h/T1 = 0.4)
    for name in ("x", "y", "phi", "v", "omega"):
        assert euler_err[name] < 1e-3, euler_err
        assert euler_err[name] > 10 * cvode_err[name], "Euler's error, not the reference's"
    assert max(euler_err["i_R"], euler_err["i_L"]) < 0.1
    compat.record("FMPy", "model exchange", ME_CHECK, "DiffDriveRobot")


def test_robot_limiter_events_located(robot, compat):
    p = robot["parameters"]
    inputs = input_events(ROBOT_INPUT)
    me_events = [t for t in event_times(robot["cvode"]) if min(abs(t - e) for e in inputs) > 1e-9]
    speeds = {"u_R": "omega_R", "u_L": "omega_L"}
    crossings = margin_crossings(robot["cs"], ROBOT_INPUT, p, speeds, inputs)
    applied = {"u_R": "u_R_applied", "u_L": "u_L_applied"}
    brackets = limiter_leaves(robot["cs"], ROBOT_INPUT, p, applied)
    print("DiffDriveRobot: ME state events", me_events,
          "CS margin zeros", [c[0] for c in crossings])
    assert len(me_events) == len(crossings) >= 3, (me_events, crossings)
    for t_me, (t_cs, lo, hi) in zip(me_events, crossings):
        assert abs(t_me - t_cs) < 1e-7, (t_me, t_cs)
        assert any(a <= t_me <= b for a, b in brackets), (t_me, brackets)
    compat.record("FMPy", "model exchange", ME_CHECK, "DiffDriveRobot")


# ------------------------------------------------------------------- sampled controllers

def signal(stop, pieces, jump_at):
    """Inputs that are linear pieces, each signal given as its values at 0 and `stop`,
    plus a jump of the first one at `jump_at` (off the sample grid)."""
    names = list(pieces)
    t = np.array([0.0, jump_at, jump_at, stop])
    rows = []
    for k, tk in enumerate(t):
        row = [tk]
        for j, n in enumerate(names):
            a, b, jump = pieces[n]
            row.append(a + (b - a) * tk / stop + (jump if j == 0 and k >= 2 else 0.0))
        rows.append(tuple(row))
    return np.array(rows, dtype=[("time", float)] + [(n, float) for n in names])


# model -> its inputs (value at 0, value at the end, jump of the first at 7.55 Ts), the
# outputs to check
SAMPLED = {
    "PiWheelController": ({"omega_ref": (20.0, 20.0, -8.0), "omega": (0.0, 30.0, 0.0)}, ("u",)),
    # the next speed asked a little ahead of the measured one, as in a loop (further
    # ahead the inverse model asks for more than the driver's 4 V)
    "InverseNeuralController": (
        {"omega_ref": (20.2, 25.2, 0.3), "omega": (20.0, 25.0, 0.0)}, ("u",)),
    # the robot near the reference, so that no output sits at its limit
    "PostureNavigator": ({
        "x": (0.5, 0.45, 0.02), "y": (0.0, 0.05, 0.0), "phi": (0.5, 0.9, 0.0),
        "x_ref": (0.6, 0.7, 0.0), "y_ref": (0.1, 0.2, 0.0),
        "phi_ref": (math.pi / 4, math.pi / 4, 0.0),
    }, ("v_ref", "omega_ref", "omega_Rref", "omega_Lref", "rho", "alpha", "beta")),
}
SAMPLES = 25


@functools.lru_cache(maxsize=None)
def sampled_runs(model):
    fmu = fmu_file(model)
    ts = start_values(fmu)["Ts"]
    pieces, outputs = SAMPLED[model]
    stop = SAMPLES * ts
    sig = signal(stop, pieces, 7.55 * ts)
    extra = ("q0", "q1", "U_min", "U_max") if model == "PiWheelController" else ()
    out = list(outputs) + list(extra)
    return {
        "model": model, "ts": ts, "stop": stop, "input": sig, "outputs": outputs,
        "cs": run(fmu, stop, "CoSimulation", input=sig, output=out, output_interval=ts / 4),
        # an output interval that does not divide Ts: the instants must come from the
        # FMU's time events
        "me": cvode(fmu, stop, 0.15 * ts, input=sig, output=out),
        "euler": euler(fmu, stop, 0.15 * ts, input=sig, output=out),
    }


@pytest.fixture(scope="module", params=list(SAMPLED))
def sampled(request):
    return sampled_runs(request.param)


def instant_index(t, ts):
    """k where t = k Ts (to 1e-9 Ts), else -1."""
    k = np.round(t / ts)
    return np.where(np.abs(t - k * ts) <= 1e-9 * ts, k, -1).astype(int)


def test_sampled_time_events_at_the_sample_instants(sampled, compat):
    ts = sampled["ts"]
    inputs = input_events(sampled["input"])
    for solver in ("me", "euler"):
        events = [t for t in event_times(sampled[solver]) if t not in inputs]
        k = instant_index(np.array(events), ts)
        assert list(k) == list(range(1, SAMPLES + 1)), (solver, events)
        # the instants themselves, as k Ts, not an accumulated sum
        assert np.max(np.abs(np.array(events) - k * ts)) <= 1e-15 * SAMPLES
    compat.record("FMPy", "model exchange", ME_CHECK, sampled["model"])


def test_sampled_outputs_held_between_instants(sampled, compat):
    """In ME the outputs change only at k Ts (FMPy's first row at an instant already
    shows the new sample: at the instant the output follows its inputs), and they do
    change at most instants."""
    ts = sampled["ts"]
    for solver in ("me", "euler"):
        r = sampled[solver]
        for name in sampled["outputs"]:
            changed = np.where(r[name][1:] != r[name][:-1])[0] + 1
            k = instant_index(r["time"][changed], ts)
            assert np.all(k >= 1), (solver, name, r["time"][changed][k < 1])
            assert len(set(k)) >= SAMPLES // 2, (solver, name, len(set(k)))
    compat.record("FMPy", "model exchange", ME_CHECK, sampled["model"])


def held_values(r, ts, name):
    """{k: the value on the open interval (k Ts, (k+1) Ts)}, checked constant there."""
    k = np.floor(r["time"] / ts + 1e-9).astype(int)
    inside = instant_index(r["time"], ts) < 0
    held = {}
    for kk, v in zip(k[inside], r[name][inside]):
        assert held.setdefault(kk, v) == v, (name, kk)
    return held


def test_sampled_model_exchange_equals_co_simulation(sampled, compat):
    """The value held after each sample instant, and the ME row at the instant after its
    event, equal co-simulation's to 1e-12."""
    ts, worst = sampled["ts"], 0.0
    for name in sampled["outputs"]:
        cs = held_values(sampled["cs"], ts, name)
        assert len(cs) == SAMPLES
        for solver in ("me", "euler"):
            r = sampled[solver]
            me = held_values(r, ts, name)
            assert set(me) == set(cs)
            for k in cs:
                worst = max(worst, abs(me[k] - cs[k]))
                assert me[k] == pytest.approx(cs[k], rel=1e-12, abs=1e-12), (solver, name, k)
            a = after_events(r)
            k_at = instant_index(a["time"], ts)
            at = (k_at >= 0) & (k_at < SAMPLES)
            for k, v in zip(k_at[at], a[name][at]):
                assert v == pytest.approx(cs[k], rel=1e-12, abs=1e-12), (solver, name, k)
    print(f"{sampled['model']}: max |ME - CS| of the held outputs {worst:.1e}")
    compat.record("FMPy", "model exchange", ME_CHECK, sampled["model"])


def test_pi_model_exchange_equals_the_difference_equation():
    """The plain PI of eq. (22) with its anti-windup, from the FMU's own gains q0, q1 and
    the inputs at k Ts."""
    sampled = sampled_runs("PiWheelController")
    r, ts, sig = sampled["me"], sampled["ts"], sampled["input"]
    q0, q1, lo, hi = (r[n][0] for n in ("q0", "q1", "U_min", "U_max"))
    me = held_values(r, ts, "u")
    u_prev = e_prev = 0.0
    saturated = 0
    for k in range(SAMPLES):
        t = k * ts
        e = np.interp(t, sig["time"], sig["omega_ref"]) - np.interp(t, sig["time"], sig["omega"])
        u = min(max(u_prev + q0 * e + q1 * e_prev, lo), hi)
        saturated += u in (lo, hi)
        assert me[k] == pytest.approx(u, rel=1e-12, abs=1e-12), k
        u_prev, e_prev = u, e
    assert saturated < SAMPLES, "the PI was saturated throughout"


def test_a_sampled_output_changes_only_at_its_event(tmp_path):
    """A solver whose step ends on a sample instant reaches it in Continuous-Time Mode:
    the discrete output is still the held sample there, whatever the inputs; the
    instant's fmi2EnterEventMode shows the new sample, and the event's end holds it."""
    from fmpy import extract
    from fmpy.fmi2 import FMU2Model

    path = fmu_file("PiWheelController")
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Model(guid=md.guid, unzipDirectory=extract(path, str(tmp_path)),
                    modelIdentifier=md.modelExchange.modelIdentifier, instanceName="pi")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setReal([vr["omega_ref"], vr["omega"]], [10.0, 0.0])
    fmu.exitInitializationMode()
    while fmu.newDiscreteStates()[0]:
        pass
    fmu.enterContinuousTimeMode()
    held = fmu.getReal([vr["u"]])[0]
    ts = fmu.getReal([vr["Ts"]])[0]
    for t, omega in [(0.5 * ts, 2.0), (ts, 3.0)]:
        fmu.setTime(t)
        fmu.setReal([vr["omega"]], [omega])
        assert fmu.getReal([vr["u"]])[0] == held, f"t = {t}: held until the event"
    fmu.enterEventMode()
    new = fmu.getReal([vr["u"]])[0]
    assert new != held, "the instant's event shows the sample of the current inputs"
    while fmu.newDiscreteStates()[0]:
        pass
    fmu.enterContinuousTimeMode()
    fmu.setReal([vr["omega"]], [9.0])
    assert fmu.getReal([vr["u"]])[0] == new, "taken at the event's end, held after it"
    fmu.terminate()
    fmu.freeInstance()


# ------------------------------------------------------------------------- LineReference


@pytest.mark.parametrize("solver", ["CVode", "Euler"])
def test_line_reference_model_exchange(solver, compat):
    """The reference's outputs are functions of time: ME equals CS and the closed-form
    line, and its time event falls where it stops, off the output grid."""
    fmu = fmu_file("LineReference")
    p = start_values(fmu)
    assert p["shape"] == 1.0
    stop, interval = p["duration"] + 1.0, 0.07
    assert not math.isclose(p["duration"] / interval, round(p["duration"] / interval))
    me = run(fmu, stop, "ModelExchange", solver=solver, step_size=interval,
             output_interval=interval)
    cs = run(fmu, stop, "CoSimulation", output_interval=interval)
    assert event_times(me) == [pytest.approx(p["duration"], abs=1e-12)]
    a = after_events(me)
    for name in ("x_ref", "y_ref", "phi_ref"):
        assert np.allclose(on_grid(me, cs["time"])[name], cs[name], rtol=1e-12, atol=1e-12), name
    s = p["speed"] * np.minimum(a["time"], p["duration"])
    assert np.allclose(a["x_ref"], p["x_start"] + s * math.cos(p["heading"]), rtol=0, atol=1e-12)
    assert np.allclose(a["y_ref"], p["y_start"] + s * math.sin(p["heading"]), rtol=0, atol=1e-12)
    assert np.all(a["phi_ref"] == p["heading"])
    stopped = a["time"] >= p["duration"]
    assert np.ptp(a["x_ref"][stopped]) == 0.0 and np.ptp(a["y_ref"][stopped]) == 0.0
    assert np.all(np.diff(a["x_ref"][~stopped]) > 0.0), "it moves until it stops"
    compat.record("FMPy", "model exchange", ME_CHECK, "LineReference")


# ---------------------------------------------------------------- closed loops, SciPy ME


def test_robot_jacobian_is_the_derivatives_slope(robot_fmu, tmp_path, compat):
    """The Jacobian the loops hand to Radau, from fmi2GetDirectionalDerivative, equals
    central differences of fmi2GetDerivatives on either side of the current limit."""
    from fmpy import extract
    from me_loop_scipy import Unit

    md = read_model_description(str(robot_fmu))
    unit = Unit("robot", extract(str(robot_fmu), unzipdir=str(tmp_path / "robot")), md)
    fmu = unit.fmu
    fmu.instantiate()
    try:
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        fmu.newDiscreteStates()
        fmu.enterContinuousTimeMode()
        p = start_values(robot_fmu)
        k, margin = p["N"] * p["K_tau"], p["R_a"] * p["I_max"]
        modes = set()
        # x, y, phi, v, omega, i_R, i_L; the wheel speeds are (v +- b omega) / r
        for u, v, omega, i in ((4.0, 0.0, 0.0, 0.5), (2.0, 0.5, 0.3, 0.2), (0.0, 1.8, 0.0, -0.5)):
            fmu.setReal([unit.vr["u_R"], unit.vr["u_L"]], [u, u])
            y = np.array([0.1, -0.2, 0.7, v, omega, i, i])
            wheel = (v + p["b"] * omega) / p["r"]
            mode = np.sign(np.clip(u, p["U_min"], p["U_max"]) - k * wheel - margin) + np.sign(
                np.clip(u, p["U_min"], p["U_max"]) - k * wheel + margin)
            jac = unit.jacobian_at(0.0, y)
            fd = np.empty_like(jac)
            for c in range(len(y)):
                step = 1e-6 * max(1.0, abs(y[c]))
                e = np.zeros(len(y))
                e[c] = step
                ahead, behind = unit.derivatives_at(0.0, y + e), unit.derivatives_at(0.0, y - e)
                fd[:, c] = (ahead - behind) / (2 * step)
            scale = np.maximum(np.abs(jac), 1.0)
            assert np.max(np.abs(jac - fd) / scale) < 1e-6, (u, mode, jac - fd)
            modes.add(mode)
            limited = mode != 0
            # in the limit the current no longer sees the back-EMF: d(der i)/d(v) is 0
            assert (jac[5, 3] == 0.0) == limited, (u, mode, jac[5])
        assert modes == {2.0, 0.0, -2.0}, "limited high, free, limited low"
        fmu.terminate()
    finally:
        fmu.freeInstance()
    compat.record("FMPy", "model exchange", ME_CHECK, "DiffDriveRobot")

LOOPS = {"pi_loop": ("pi_R", "pi_L"), "neural_loop": ("nn_R", "nn_L")}
LOOP_STOP = 10.0
PATH_EQUAL = 1e-6  # m, at the controllers' sample instants
GOAL_ERROR = 1e-3  # m, as tests/closed_loops.rs and test_pi_loop.py ask of these loops


def loop_record(name):
    a, b = LOOPS[name]
    return ["robot.x", "robot.y", "robot.phi", "navigator.rho", f"{a}.u", f"{b}.u"]


def master_run(name, step=None, stop=LOOP_STOP, parameters=None):
    ssp = TARGET_DIR / "ssp" / f"{name}.ssp"
    if not ssp.is_file():
        pytest.fail(f"{ssp} is missing: run `cargo run --release -- package` first", pytrace=False)
    sim = diffdrive.Simulation(str(ssp), stop=stop, step=step, record=loop_record(name))
    return sim.run(parameters or {})


@pytest.fixture(scope="module", params=list(LOOPS))
def closed_loop(request):
    name = request.param
    timings = {}
    me = run_system(name, LOOP_STOP, record=loop_record(name), timings=timings)
    TIMINGS[f"{name} ME SciPy"] = timings["seconds"]
    print(f"{name} ME SciPy:", timings)
    return {"name": name, "me": me, "cs": master_run(name), "timings": timings}


def controller_model(name):
    """The FMU of the loop's wheel controllers, as its SSD says."""
    return System(SYSTEMS / name / "SystemStructure.ssd").components[LOOPS[name][0]]


def ts_of(model):
    return start_values(fmu_file(model))["Ts"]


def at_instants(me, cs, ts):
    """ME rows at the time events that are multiples of ts, and the master's rows there."""
    h = cs["time"][1] - cs["time"][0]
    sel = (me["event"] == 1) & (instant_index(me["time"], ts) >= 0)
    k = np.round(me["time"][sel] / h).astype(int)
    assert np.allclose(cs["time"][k], me["time"][sel], rtol=0, atol=1e-9)
    return sel, k


def path_deviation(me, cs, sel, k):
    return np.hypot(me["robot.x"][sel] - cs["robot.x"][k], me["robot.y"][sel] - cs["robot.y"][k])


def test_me_loop_has_every_sample_instant(closed_loop):
    me = closed_loop["me"]
    controller = controller_model(closed_loop["name"])
    for model in (controller, "PostureNavigator"):
        ts = ts_of(model)
        k = instant_index(me["time"][me["event"] == 1], ts)
        assert set(range(1, round(LOOP_STOP / ts) + 1)) <= set(k), model


def test_me_loop_path_equals_the_cs_master(closed_loop, compat):
    """The same sampled-data loop: the robot's path at the wheel controllers' sample
    instants equals the master's to 1e-6 m."""
    me, cs = closed_loop["me"], closed_loop["cs"]
    controller = controller_model(closed_loop["name"])
    sel, k = at_instants(me, cs, ts_of(controller))
    assert sel.sum() == round(LOOP_STOP / ts_of(controller))
    d = path_deviation(me, cs, sel, k)
    worst = int(np.argmax(d))
    print(f"{closed_loop['name']}: max |ME - CS master| of (x, y) {d[worst]:.2e} m at "
          f"t = {me['time'][sel][worst]:.3f} s")
    assert d[worst] <= PATH_EQUAL
    # the controllers' outputs after each sample, to the same loop
    du = {c: float(np.max(np.abs(me[f"{c}.u"][sel] - cs[f"{c}.u"][k])))
          for c in LOOPS[closed_loop["name"]]}
    print(f"{closed_loop['name']}: max |ME - CS master| of the motor voltages {du} V")
    assert max(du.values()) <= 1e-4, du
    compat.record("FMPy", "model exchange", LOOP_CHECK, closed_loop["name"] + ".ssp")


def test_me_loop_difference_is_the_masters_step(closed_loop):
    """What is left of the difference is the error of the master's 1 ms plant steps: the
    ME path is closer to the master's at a ten times shorter step than the master's two
    runs are to each other."""
    name, me, cs = closed_loop["name"], closed_loop["me"], closed_loop["cs"]
    fine = master_run(name, step=1e-4)
    controller = controller_model(name)
    sel, k = at_instants(me, cs, ts_of(controller))
    to_coarse = path_deviation(me, cs, sel, k).max()
    to_fine = path_deviation(me, fine, sel, 10 * k).max()
    masters = np.hypot(cs["robot.x"] - fine["robot.x"][::10],
                       cs["robot.y"] - fine["robot.y"][::10]).max()
    print(f"{name}: |ME - master 1 ms| {to_coarse:.2e} m, |ME - master 0.1 ms| {to_fine:.2e} m, "
          f"|master 1 ms - master 0.1 ms| {masters:.2e} m")
    assert to_fine < masters / 10


def test_me_loop_reaches_the_goal(closed_loop):
    me = closed_loop["me"]
    ref, robot = start_values(fmu_file("LineReference")), start_values(fmu_file("DiffDriveRobot"))
    run_length = ref["speed"] * ref["duration"]
    goal = (ref["x_start"] + run_length * math.cos(ref["heading"]),
            ref["y_start"] + run_length * math.sin(ref["heading"]))
    x, y, phi = me["robot.x"][-1], me["robot.y"][-1], me["robot.phi"][-1]
    assert me["time"][-1] == pytest.approx(LOOP_STOP, abs=1e-12)
    # the axle midpoint, d behind the point P the robot reports
    xm, ym = x - robot["d"] * math.cos(phi), y - robot["d"] * math.sin(phi)
    distance = math.hypot(xm - goal[0], ym - goal[1])
    print(f"{closed_loop['name']} ME: final position error {distance:.2e} m")
    assert distance < GOAL_ERROR
    assert abs(phi - ref["heading"]) < 1e-2
    assert me["navigator.rho"][-1] < GOAL_ERROR
    # it started at the SSD's bound posture, far from the goal
    bound = System(SYSTEMS / closed_loop["name"] / "SystemStructure.ssd").parameters["robot"]
    start = (me["robot.x"][0], me["robot.y"][0], me["robot.phi"][0])
    assert start == (bound["x0"], bound["y0"], bound["phi0"])
    assert math.hypot(start[0] - goal[0], start[1] - goal[1]) > 0.5


def test_me_loop_state_events_of_the_current_limit():
    """The shipped loops switch the current limit only at sample instants (where the
    commanded voltages jump), so no state event arises there. With I_max = 0.8 A both
    wheels leave the limit between two samples: SciPy's event location finds them inside
    the master's 0.1 ms rows where u_applied leaves the limiter, and the paths still agree."""
    stop, overrides = 0.3, {"robot.I_max": 0.8}
    voltages = ("u_R", "u_L", "u_R_applied", "u_L_applied")
    record = loop_record("pi_loop") + [f"robot.{v}" for v in voltages]
    timings = {}
    me = run_system("pi_loop", stop, record=record, timings=timings,
                    parameters={"robot": {"I_max": 0.8}})
    TIMINGS["pi_loop I_max 0.8 ME SciPy"] = timings["seconds"]
    ssp = TARGET_DIR / "ssp" / "pi_loop.ssp"
    fine = diffdrive.Simulation(str(ssp), stop=stop, step=1e-4, record=record).run(overrides)
    cs = master_run("pi_loop", stop=stop, parameters=overrides)
    state_events = me["time"][me["event"] == 2]
    print("pi_loop, I_max = 0.8 A: ME state events at", state_events, timings)
    assert len(state_events) >= 2
    assert np.all(instant_index(state_events, ts_of("PiWheelController")) < 0), "between samples"
    brackets, p = [], start_values(fmu_file("DiffDriveRobot"))
    for w in ("R", "L"):
        u = np.clip(fine[f"robot.u_{w}"], p["U_min"], p["U_max"])
        limited = np.abs(fine[f"robot.u_{w}_applied"] - u) > 1e-9
        i = np.where(limited[1:] != limited[:-1])[0]
        brackets += [(fine["time"][j], fine["time"][j + 1]) for j in i]
    for t in state_events:
        assert any(a < t <= b for a, b in brackets), (t, brackets)
    sel, k = at_instants(me, cs, ts_of("PiWheelController"))
    d = path_deviation(me, cs, sel, k).max()
    print(f"pi_loop, I_max = 0.8 A: max |ME - CS master| of (x, y) {d:.2e} m")
    assert d <= PATH_EQUAL
