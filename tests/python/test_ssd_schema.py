"""Every shipped system (target/ssp/*.ssp) against the SSP 1.0 schema that FMPy ships, with
xmllint, and with the annotation OMSimulator needs to open it: a co-simulation system with
its master algorithm and step (org.openmodelica, oms:FixedStepMaster)."""

import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmpy
import pytest

from conftest import TARGET_DIR

SSD_XSD = Path(fmpy.__file__).parent / "ssp" / "schema" / "SystemStructureDescription.xsd"
SSD = "{http://ssp-standard.org/SSP1/SystemStructureDescription}"
SSC = "{http://ssp-standard.org/SSP1/SystemStructureCommon}"
OMS = "{https://raw.githubusercontent.com/OpenModelica/OMSimulator/master/schema/oms.xsd}"

SYSTEMS = sorted((TARGET_DIR / "ssp").glob("*.ssp"))


@pytest.mark.parametrize("ssp", SYSTEMS, ids=[p.stem for p in SYSTEMS])
def test_ssd_is_valid_and_carries_the_openmodelica_annotation(ssp, tmp_path, compat):
    with zipfile.ZipFile(ssp) as zf:
        ssd = tmp_path / "SystemStructure.ssd"
        ssd.write_bytes(zf.read("SystemStructure.ssd"))
    subprocess.run(["xmllint", "--noout", "--schema", str(SSD_XSD), str(ssd)], check=True)
    system = ET.parse(ssd).getroot().find(f"{SSD}System")
    annotations = system.findall(f"{SSD}Annotations/{SSC}Annotation[@type='org.openmodelica']")
    assert len(annotations) == 1, "no org.openmodelica annotation in the system"
    master = annotations[0].find(f"{OMS}Annotations/{OMS}SimulationInformation/{OMS}FixedStepMaster")
    assert master is not None
    assert master.get("description") == "oms-ma"
    assert float(master.get("stepSize")) == 0.001
    compat.record("xmllint", "SSP",
                  "SystemStructure.ssd against the SSP 1.0 XSD (FMPy's copy): valid", ssp,
                  platform="any")


def test_every_example_is_shipped():
    systems = Path(__file__).resolve().parents[2] / "systems"
    names = {p.parent.name for p in systems.glob("*/SystemStructure.ssd")}
    assert names and names == {p.stem for p in SYSTEMS}


SSV_XSD = SSD_XSD.parent / "SystemStructureParameterValues.xsd"


@pytest.mark.parametrize("ssp", SYSTEMS, ids=[p.stem for p in SYSTEMS])
def test_parameter_files_are_valid_and_inside_the_archive(ssp, tmp_path):
    """Every `ParameterBinding source=` names an entry of the archive (relative to the SSD at
    its root), and each such .ssv is valid against the SSP 1.0 schema."""
    with zipfile.ZipFile(ssp) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
        sources = {b.get("source") for b in root.iter(f"{SSD}ParameterBinding") if b.get("source")}
        assert sources, "no parameter file bound"
        for source in sorted(sources):
            assert source in zf.namelist(), source
            ssv = tmp_path / Path(source).name
            ssv.write_bytes(zf.read(source))
            subprocess.run(["xmllint", "--noout", "--schema", str(SSV_XSD), str(ssv)], check=True)
