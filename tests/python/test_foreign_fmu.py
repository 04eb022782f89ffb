"""The Rust master runs FMUs it did not make: a gain block exported by PythonFMU (a
third-party exporter) wired to this project's WheelDrive.

PythonFMU computes its output inside doStep and declares no dependencies (so, by the
standard, its output may depend on every input): the master must order it after the wheel
and still run it. Its output at t_k is the gain times its input at t_(k-1).
"""

import csv
import os
import site
import subprocess
import sysconfig
import shutil
import textwrap

import pytest

from conftest import REPO_ROOT, TARGET_DIR, fmu_file, venv_tool

GAIN_SOURCE = '''
from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class Gain(Fmi2Slave):
    """y = k * u, computed in do_step."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 2.0
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("k", causality=Fmi2Causality.parameter, variability="tunable"))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        self.y = self.k * self.u
        return True
'''

SSD = textwrap.dedent('''\
    <?xml version="1.0" encoding="UTF-8"?>
    <ssd:SystemStructureDescription version="1.0" name="foreign"
        xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
        xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon"
        xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
      <ssd:System name="foreign">
        <ssd:Elements>
          <ssd:Component name="gain" source="resources/Gain.fmu">
            <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
                <ssv:Parameter name="k"><ssv:Real value="3"/></ssv:Parameter>
              </ssv:Parameters></ssv:ParameterSet>
            </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
          </ssd:Component>
          <ssd:Component name="wheel" source="resources/WheelDrive.fmu">
            <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
              <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
                <ssv:Parameter name="u"><ssv:Real value="1.5"/></ssv:Parameter>
                <ssv:Parameter name="tau_z"><ssv:Real value="0"/></ssv:Parameter>
              </ssv:Parameters></ssv:ParameterSet>
            </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
          </ssd:Component>
        </ssd:Elements>
        <ssd:Connections>
          <ssd:Connection startElement="wheel" startConnector="omega" endElement="gain" endConnector="u"/>
        </ssd:Connections>
      </ssd:System>
      <ssd:DefaultExperiment startTime="0" stopTime="0.5"/>
    </ssd:SystemStructureDescription>
    ''')


def test_master_runs_a_pythonfmu_gain(tmp_path):
    diffdrive = TARGET_DIR / "release" / "diffdrive"
    if not diffdrive.is_file():
        pytest.fail(f"{diffdrive} is missing: run `cargo run --release -- package` first", pytrace=False)
    (tmp_path / "Gain.py").write_text(GAIN_SOURCE)
    subprocess.run([venv_tool("pythonfmu"), "build", "-f", "Gain.py"], cwd=tmp_path, check=True,
                   capture_output=True)
    resources = tmp_path / "resources"
    resources.mkdir()
    shutil.move(tmp_path / "Gain.fmu", resources / "Gain.fmu")
    shutil.copy(fmu_file("WheelDrive"), resources / "WheelDrive.fmu")
    (tmp_path / "SystemStructure.ssd").write_text(SSD)
    out = tmp_path / "run.csv"
    # A PythonFMU binary embeds CPython but does not link libpython: a host that is not
    # itself Python must preload it, and give the interpreter the packages' path.
    env = dict(os.environ)
    env["LD_PRELOAD"] = os.path.join(sysconfig.get_config_var("LIBDIR"), sysconfig.get_config_var("LDLIBRARY"))
    env["PYTHONPATH"] = os.pathsep.join(site.getsitepackages())
    run = subprocess.run([str(diffdrive), "simulate", str(tmp_path / "SystemStructure.ssd"), "--step", "0.001",
                          "--show-order", "--record", "wheel.omega,gain.y", "-o", str(out)],
                         cwd=REPO_ROOT, capture_output=True, text=True, env=env)
    assert run.returncode == 0, run.stderr
    assert run.stdout.splitlines()[:2] == ["get wheel[omega]", "set gain[u]"]
    rows = list(csv.DictReader(out.open()))
    assert len(rows) == 501
    omega = [float(r["wheel.omega"]) for r in rows]
    y = [float(r["gain.y"]) for r in rows]
    assert omega[-1] > 0.9 * 21.23 * 1.5 * (1 - 2.718281828 ** (-0.5 / 0.1394))
    for k in range(2, len(rows)):
        assert y[k] == pytest.approx(3.0 * omega[k - 1], rel=1e-12, abs=1e-12)
