"""The inverse neural velocity loop (systems/neural_loop/SystemStructure.ssd, packaged as
target/ssp/neural_loop.ssp) wired by hand with FMPy's FMU2Slave, against the project's
Rust master on the same Gauss-Seidel schedule (1 ms communication step).

`run_neural_loop` is the PI loop of pi_loop_fmpy.py with the controllers `nn_R`, `nn_L`
(InverseNeuralController, shipped weights) in place of `pi_R`, `pi_L`; the evaluation
order is the same: reference, robot -> navigator and the controllers' `omega`; navigator
-> the controllers' `omega_ref`; the controllers' `u` -> robot.
"""

import csv
import math
import subprocess

import numpy as np
import pytest

from conftest import TARGET_DIR, fmu_file
from pi_loop_fmpy import PARAMETERS, axle_midpoint, run_loop

STOP = 10.0
STEP = 1e-3
N = round(STOP / STEP)
GOAL = (1.5 * math.cos(math.pi / 4), 1.5 * math.sin(math.pi / 4), math.pi / 4)
RECORD = (
    "robot.x", "robot.y", "robot.phi", "robot.i_R", "robot.i_L",
    "navigator.rho", "navigator.alpha", "navigator.beta",
    "nn_R.u", "nn_L.u",
)


def run_neural_loop(stop_time=STOP, step=STEP, record=RECORD, parameters=PARAMETERS):
    """Rows (time, *record) at every communication point, read after the evaluation at t."""
    for model in ("DiffDriveRobot", "LineReference", "PostureNavigator", "InverseNeuralController"):
        fmu_file(model)  # a missing FMU fails with the packaging hint
    return run_loop(controller="InverseNeuralController", controllers=("nn_R", "nn_L"),
                    stop_time=stop_time, step=step, record=record, parameters=parameters)


@pytest.fixture(scope="session")
def fmpy_neural():
    return run_neural_loop()


@pytest.fixture(scope="session")
def master_neural(tmp_path_factory):
    ssp = TARGET_DIR / "ssp" / "neural_loop.ssp"
    binary = TARGET_DIR / "release" / "diffdrive"
    for path in (ssp, binary):
        if not path.is_file():
            pytest.fail(f"{path} is missing: run `cargo run --release -- package` first", pytrace=False)
    out = tmp_path_factory.mktemp("master") / "neural_loop.csv"
    done = subprocess.run(
        [str(binary), "simulate", str(ssp), "--step", str(STEP), "--record", ",".join(RECORD),
         "-o", str(out)],
        capture_output=True, text=True, timeout=300,
    )
    assert done.returncode == 0, f"diffdrive simulate failed:\n{done.stdout}\n{done.stderr}"
    with open(out, newline="") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], np.array([[float(v) for v in r] for r in rows[1:]])
    assert header == ["time", *RECORD]
    return {name: data[:, i] for i, name in enumerate(header)}


def test_fmpy_neural_loop_converges(fmpy_neural):
    first, last = fmpy_neural[0], fmpy_neural[-1]
    assert (first["robot.x"], first["robot.y"], first["robot.phi"]) == (0.5, 0.0, math.pi)
    assert len(fmpy_neural) == N + 1 and last["time"] == pytest.approx(STOP, abs=1e-12)
    assert last["navigator.rho"] < 1e-3
    xm, ym = axle_midpoint(last["robot.x"], last["robot.y"], last["robot.phi"])
    assert math.hypot(xm - GOAL[0], ym - GOAL[1]) < 1e-3
    assert abs(last["robot.phi"] - GOAL[2]) < 1e-2
    # the controllers did drive the motors, within the driver's current limit (1 A)
    for wheel in ("robot.i_R", "robot.i_L"):
        peak = float(np.max(np.abs(fmpy_neural[wheel])))
        assert 0.1 < peak <= 1.0 + 1e-6, (wheel, peak)


def test_fmpy_neural_loop_equals_the_master(fmpy_neural, master_neural, compat):
    assert len(master_neural["time"]) == len(fmpy_neural) == N + 1
    worst = {name: float(np.max(np.abs(master_neural[name] - fmpy_neural[name])))
             for name in ("time", *RECORD)}
    print("max |master - FMPy neural loop|:", worst)
    assert max(worst.values()) <= 1e-9, worst
    compat.record("FMPy", "co-simulation",
                  "the neural loop wired from `FMU2Slave`s equals the master to 1e-9",
                  "neural_loop.ssp")
