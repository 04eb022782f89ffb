"""The packaged FMUs in the Open Simulation Platform's libcosim (libcosimpy 0.0.6), a
second independent co-simulation master. Times are integer nanoseconds."""

import math

import pytest
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimManipulator import CosimManipulator
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy.CosimSlave import CosimLocalSlave

from conftest import value_references

NS = 1_000_000_000
STEP_NS = 1_000_000  # 1 ms
GAIN = 21.23  # rad/s per V
T2 = 0.1394  # s


class Run:
    """One execution holding one FMU, with a last-value observer and an override
    manipulator."""

    def __init__(self, fmu, name):
        self.vr = value_references(fmu)
        self.execution = CosimExecution.from_step_size(step_size=STEP_NS)
        # keep the slave object alive as long as the execution
        self.slave = CosimLocalSlave(fmu_path=str(fmu), instance_name=name)
        self.index = self.execution.add_local_slave(local_slave=self.slave)
        assert self.index >= 0, f"libcosim could not load {fmu}"
        self.observer = CosimObserver.create_last_value()
        assert self.execution.add_observer(observer=self.observer)
        self.manipulator = CosimManipulator.create_override()
        assert self.execution.add_manipulator(manipulator=self.manipulator)

    def initial(self, **values):
        for name, value in values.items():
            assert self.execution.real_initial_value(self.index, self.vr[name], value), name

    def override(self, **values):
        names = list(values)
        assert self.manipulator.slave_real_values(
            self.index, [self.vr[n] for n in names], [values[n] for n in names]
        )

    def until(self, seconds):
        assert self.execution.simulate_until(target_time=round(seconds * NS)), "simulate_until failed"
        status = self.execution.status()
        assert status.current_time == round(seconds * NS)
        assert status.error_code == 0, status

    def steps(self, n):
        assert self.execution.step(step_count=n), "step failed"

    def get(self, *names):
        values = self.observer.last_real_values(self.index, [self.vr[n] for n in names])
        return values[0] if len(names) == 1 else values


# What the tests below check, as docs/compatibility.md lists it.
CHECKS = "variables listed; steady state, time constant, input changed, straight line, turn"


def test_variables_seen_by_libcosim(wheel_fmu, robot_fmu, compat):
    for fmu, expected in ((wheel_fmu, {"u", "omega", "i", "u_applied", "I_max"}),
                          (robot_fmu, {"u_R", "u_L", "x", "y", "phi", "i_R", "tau_zR"})):
        run = Run(fmu, fmu.stem.lower())
        names = {v.name.decode() for v in run.execution.slave_variables(run.index)}
        assert expected <= names, expected - names
        assert len(names) == len(run.vr)
    compat.record("libcosim", "co-simulation", CHECKS, [wheel_fmu, robot_fmu])


def test_wheel_steady_state(wheel_fmu, compat):
    run = Run(wheel_fmu, "wheel")
    run.initial(u=1.0)
    # sample the start of the transient step by step
    t, omega = [0.0], [0.0]  # from rest
    for k in range(1, 301):
        run.steps(1)
        t.append(k * 1e-3)
        omega.append(run.get("omega"))
    run.until(2.0)
    final = run.get("omega")
    assert final == pytest.approx(GAIN, rel=0.005)
    # time to 63.2 % of the final speed is the slow time constant
    level = (1.0 - math.exp(-1.0)) * final
    k = next(k for k, w in enumerate(omega) if w >= level)
    t63 = t[k - 1] + (level - omega[k - 1]) * (t[k] - t[k - 1]) / (omega[k] - omega[k - 1])
    assert t63 == pytest.approx(T2, rel=0.03)
    assert all(b >= a for a, b in zip(omega, omega[1:])), "the speed rises monotonically"
    compat.record("libcosim", "co-simulation", CHECKS, wheel_fmu)


def test_wheel_input_changed_during_run(wheel_fmu, compat):
    run = Run(wheel_fmu, "wheel")
    run.initial(u=1.0)
    run.until(2.0)
    assert run.get("omega") == pytest.approx(GAIN, rel=0.005)
    run.override(u=2.0)
    run.until(4.0)
    omega, u_applied = run.get("omega", "u_applied")
    assert omega == pytest.approx(2.0 * GAIN, rel=0.005)
    assert u_applied == pytest.approx(2.0)
    compat.record("libcosim", "co-simulation", CHECKS, wheel_fmu)


def test_robot_straight_line(robot_fmu, compat):
    run = Run(robot_fmu, "robot")
    run.initial(u_R=2.0, u_L=2.0)
    xs = []
    for _ in range(20):
        run.steps(100)  # 0.1 s
        x, y, phi, v = run.get("x", "y", "phi", "v")
        assert abs(y) < 1e-9 and abs(phi) < 1e-9
        xs.append(x)
    assert all(b > a for a, b in zip(xs, xs[1:])), "x increases"
    assert xs[0] > 0.0
    # 2 s at up to 1.06 m/s after a ~0.14 s start
    assert v == pytest.approx(0.025 * 2.0 * GAIN, rel=0.01)
    assert 1.7 < xs[-1] < 2.0 * 0.025 * 2.0 * GAIN
    compat.record("libcosim", "co-simulation", CHECKS, robot_fmu)


def test_robot_turns_left(robot_fmu, compat):
    run = Run(robot_fmu, "robot")
    run.initial(u_R=3.0, u_L=1.5)
    run.until(1.0)
    phi, omega, wr, wl = run.get("phi", "omega", "omega_R", "omega_L")
    assert phi > 0.0 and omega > 0.0 and wr > wl
    compat.record("libcosim", "co-simulation", CHECKS, robot_fmu)
