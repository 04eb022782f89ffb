"""The master against FMPy on the C test FMU of the Rust tests (tests/c/test_fmu.c): an FMU
that allocates its instance through the importer's memory callbacks and asks to end the
simulation at a given time (fmi2Discard with fmi2Terminated). Both importers must run it
and stop at the same point with the same values."""

import csv
import subprocess
import zipfile

import numpy as np
from fmpy import simulate_fmu

from conftest import REPO_ROOT, TARGET_DIR

MODEL_DESCRIPTION = """<?xml version="1.0" encoding="UTF-8"?>
<fmiModelDescription fmiVersion="2.0" modelName="TestFmu" guid="{test-fmu}" variableNamingConvention="flat">
  <CoSimulation modelIdentifier="test_fmu"/>
  <ModelVariables>
    <ScalarVariable name="u" valueReference="0" causality="input" variability="continuous"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="y" valueReference="1" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="x" valueReference="2" causality="output" variability="continuous"><Real/></ScalarVariable>
    <ScalarVariable name="gain" valueReference="3" causality="parameter" variability="tunable"><Real start="1"/></ScalarVariable>
    <ScalarVariable name="stop_at" valueReference="4" causality="parameter" variability="fixed"><Real start="1e300"/></ScalarVariable>
    <ScalarVariable name="t" valueReference="11" causality="output" variability="continuous"><Real/></ScalarVariable>
  </ModelVariables>
  <ModelStructure>
    <Outputs>
      <Unknown index="2" dependencies="1"/>
      <Unknown index="3" dependencies=""/>
      <Unknown index="6" dependencies=""/>
    </Outputs>
  </ModelStructure>
</fmiModelDescription>
"""

SSD = """<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription version="1.0" name="c_fmu"
  xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription"
  xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues">
  <ssd:System name="s"><ssd:Elements>
    <ssd:Component name="a" source="resources/test.fmu">
      <ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>
        <ssv:ParameterSet version="1.0" name="p"><ssv:Parameters>
          <ssv:Parameter name="u"><ssv:Real value="2"/></ssv:Parameter>
          <ssv:Parameter name="gain"><ssv:Real value="3"/></ssv:Parameter>
          <ssv:Parameter name="stop_at"><ssv:Real value="0.5"/></ssv:Parameter>
        </ssv:Parameters></ssv:ParameterSet>
      </ssd:ParameterValues></ssd:ParameterBinding></ssd:ParameterBindings>
    </ssd:Component>
  </ssd:Elements></ssd:System>
  <ssd:DefaultExperiment startTime="0" stopTime="1"/>
</ssd:SystemStructureDescription>
"""


def build_fmu(tmp_path):
    binary = tmp_path / "test_fmu.so"
    subprocess.run(
        ["cc", "-shared", "-fPIC", "-fvisibility=hidden", "-O1", "-o", str(binary),
         str(REPO_ROOT / "tests" / "c" / "test_fmu.c")],
        check=True,
    )
    fmu = tmp_path / "resources" / "test.fmu"
    fmu.parent.mkdir()
    with zipfile.ZipFile(fmu, "w") as z:
        z.writestr("modelDescription.xml", MODEL_DESCRIPTION)
        z.write(binary, "binaries/linux64/test_fmu.so")
    return fmu


def test_fmpy_and_the_master_stop_where_the_fmu_asks(tmp_path):
    fmu = build_fmu(tmp_path)
    fmpy = simulate_fmu(
        str(fmu),
        fmi_type="CoSimulation",
        stop_time=1.0,
        output_interval=0.1,
        start_values={"u": 2.0, "gain": 3.0, "stop_at": 0.5},
        output=["x", "y", "t"],
    )
    ssd = tmp_path / "SystemStructure.ssd"
    ssd.write_text(SSD)
    out = tmp_path / "out.csv"
    run = subprocess.run(
        [str(TARGET_DIR / "release" / "diffdrive"), "simulate", str(ssd), "--step", "0.1",
         "-o", str(out)],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr
    assert "component 'a' asked to end the simulation in its step from t = 0.5 s" in run.stderr
    with open(out) as f:
        rows = list(csv.DictReader(f))
    ours = {k: np.array([float(r[k]) for r in rows]) for k in ("time", "a.x", "a.y", "a.t")}
    # FMPy ends at the same point: its last row is t = 0.5.
    assert np.isclose(fmpy["time"][-1], 0.5)
    assert np.isclose(ours["time"][-1], 0.5)
    for name in ("x", "y", "t"):
        at = np.interp(ours["time"], fmpy["time"], fmpy[name])
        assert np.allclose(ours[f"a.{name}"], at, rtol=0, atol=1e-12), name
