"""Static checks of the packaged FMUs by third-party tools: FMPy's validator (API and
CLI), xmllint against the FMI 2.0 XSD that FMPy ships, fmu-manipulation-toolbox's
checker, the ZIP layout, and the committed modelDescription/ copies."""

import math
import os
import shutil
import subprocess
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import fmpy
from fmpy.validation import validate_fmu

from conftest import read_model_description_xml, venv_tool

FMI2_XSD = Path(fmpy.__file__).parent / "schema" / "fmi2" / "fmi2ModelDescription.xsd"


def test_fmpy_validate_api(any_fmu, compat):
    problems = validate_fmu(str(any_fmu))
    assert problems == [], "\n".join(problems)
    compat.record("FMPy", "description", "`validate_fmu`: no problem",
                  any_fmu, platform="any")


def test_fmpy_reads_display_units(any_fmu, compat):
    """FMPy reads every variable's display unit from the description's unit definitions,
    with FMI's convention display = factor * value + offset: a quarter turn is 90 deg and
    2 pi / 60 rad/s is 1 rpm."""
    md = fmpy.read_model_description(str(any_fmu))
    units = {u.name: {d.name: d for d in u.displayUnits} for u in md.unitDefinitions}
    shown = {"deg": math.pi / 2, "rpm": 2 * math.pi / 60}
    reads = {"deg": 90.0, "rpm": 1.0}
    seen = 0
    for v in md.modelVariables:
        if v.displayUnit is None:
            continue
        seen += 1
        d = units[v.unit][v.displayUnit]
        assert d.offset == 0.0, (v.name, d.offset)
        if v.displayUnit in shown:
            assert math.isclose(d.factor * shown[v.displayUnit] + d.offset, reads[v.displayUnit]), (
                v.name,
                d.factor,
            )
        if v.unit == "rad":
            assert v.displayUnit == "deg", v.name
    assert seen > 0, f"{any_fmu.name} declares no display unit"
    compat.record("FMPy", "description",
                  "display units read with their factors (deg, rpm)", any_fmu, platform="any")


def test_fmpy_validate_cli(any_fmu, compat):
    proc = subprocess.run(
        [venv_tool("fmpy"), "validate", str(any_fmu)], capture_output=True, text=True, timeout=120
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "No problems found" in proc.stdout
    compat.record("FMPy", "description",
                  "`fmpy validate`: no problem, exit status 0", any_fmu, platform="any")


def test_xmllint_fmi2_schema(any_fmu, tmp_path, compat):
    assert FMI2_XSD.is_file(), FMI2_XSD
    md = tmp_path / "modelDescription.xml"
    md.write_bytes(read_model_description_xml(any_fmu))
    proc = subprocess.run(
        ["xmllint", "--noout", "--schema", str(FMI2_XSD), str(md)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "validates" in proc.stderr
    compat.record("xmllint", "description",
                  "modelDescription.xml against the FMI 2.0 XSD (FMPy's copy): valid", any_fmu,
                  platform="any")


def test_fmutool_check(any_fmu, compat):
    proc = subprocess.run(
        [venv_tool("fmutool"), "-input", str(any_fmu), "-check"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    output = proc.stdout + proc.stderr
    assert proc.returncode == 0, output
    assert "ERROR" not in output, output
    assert "compliant with FMI-2.0" in output, output
    assert "No semantic error" in output, output
    compat.record("fmu-manipulation-toolbox", "description",
                  "`fmutool -check`: compliant with FMI-2.0, no semantic error", any_fmu,
                  platform="any")


def test_zip_layout(any_fmu):
    root = ET.fromstring(read_model_description_xml(any_fmu))
    assert root.get("fmiVersion") == "2.0"
    cs = root.find("CoSimulation")
    assert cs is not None, "no CoSimulation element"
    me = root.find("ModelExchange")
    assert me is not None, "no ModelExchange element"
    identifier = cs.get("modelIdentifier")
    assert me.get("modelIdentifier") == identifier, "one binary serves both interfaces"
    assert identifier == any_fmu.stem
    assert identifier.replace("_", "").isalnum() and identifier.isascii()

    with zipfile.ZipFile(any_fmu) as zf:
        assert zf.testzip() is None, "corrupt ZIP member"
        infos = zf.infolist()
        names = [i.filename for i in infos]
        for info in infos:
            name = info.filename
            assert not name.startswith("./") and "/./" not in name, name
            assert not name.startswith("/"), name
            assert "\\" not in name and ":" not in name, name
            assert ".." not in name.split("/"), name
            assert info.compress_type in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED), name
            # no symbolic links (Unix mode in the high 16 bits of external_attr)
            assert (info.external_attr >> 16) & 0o170000 != 0o120000, name
        assert len(names) == len(set(names)), "duplicate entries"

        assert "modelDescription.xml" in names
        so = f"binaries/linux64/{identifier}.so"
        assert so in names, names
        assert f"binaries/linux64/lib{identifier}.so" not in names
        assert zf.read(so)[:4] == b"\x7fELF"
        binaries = [n for n in names if n.startswith("binaries/") and not n.endswith("/")]
        # linux64 always; win64 and darwin64 when the packager had their toolchains.
        dll = f"binaries/win64/{identifier}.dll"
        dylib = f"binaries/darwin64/{identifier}.dylib"
        assert set(binaries) <= {so, dll, dylib}, binaries
        if dll in names:
            assert zf.read(dll)[:2] == b"MZ"

        assert "documentation/index.html" in names
        html = zf.read("documentation/index.html").decode("utf-8")
        assert "<html" in html.lower() and len(html) > 200
        assert "model.png" in names
        assert zf.read("model.png")[:8] == b"\x89PNG\r\n\x1a\n"
        assert any(n == "resources/" or n.startswith("resources/") for n in names), names


def test_committed_description_matches(any_fmu, repo_root):
    """`package` rewrites modelDescription/<Name>.xml, so in a fresh clone (CI) the file on
    disk always matches: there the committed blob itself is compared as well."""
    committed = repo_root / "modelDescription" / f"{any_fmu.stem}.xml"
    assert committed.is_file(), f"{committed} is missing"
    assert committed.read_bytes() == read_model_description_xml(any_fmu), (
        f"{committed} differs from the one in {any_fmu.name}: run `cargo run --release -- package`"
    )

    git = shutil.which("git")
    inside = git and subprocess.run(
        [git, "-C", str(repo_root), "rev-parse", "--is-inside-work-tree"], capture_output=True
    ).returncode == 0
    if inside:
        rel = f"modelDescription/{any_fmu.stem}.xml"
        tracked = subprocess.run([git, "-C", str(repo_root), "ls-files", "--error-unmatch", rel],
                                 capture_output=True)
        assert tracked.returncode == 0, f"{rel} is not committed"
        if os.environ.get("CI"):
            blob = subprocess.run([git, "-C", str(repo_root), "show", f"HEAD:{rel}"],
                                  capture_output=True, check=True).stdout
            assert blob == read_model_description_xml(any_fmu), (
                f"the committed {rel} is stale: run `cargo run --release -- package` and commit it"
            )
