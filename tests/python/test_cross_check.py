"""The FMI cross-check tree of `diffdrive package --cross-check DIR`, checked by FMPy's own
cross-check tools: `fmpy.cross_check.validate_vendor_repo.validate_repo` finds no problem
in the tree, and FMPy's cross-check runner (`fmpy.cross_check.cross_check.cross_check`)
simulates every linux64 FMU in both interfaces from its `_in.csv` and `_ref.opt` and
passes it against its `_ref.csv`; the results it writes validate too.

`python -m fmpy.cross_check`'s own simulate() calls simulate_fmu without fmi_type, so an
FMU with both interfaces would run co-simulation in the me tree as well: the callback here
picks the interface from the tree. The runner plots each result (fmpy.util.plot_result:
plotly and kaleido, not installed); the plot is replaced by nothing, as nothing checks it.
"""

import os
import subprocess
import sys
from pathlib import Path

import fmpy
import pytest
from fmpy.util import read_csv

import fmpy.cross_check.cross_check as fmpy_cross_check
from fmpy.cross_check.validate_vendor_repo import validate_repo

from conftest import MODEL_NAMES, TARGET_DIR

BINARY = TARGET_DIR / "release" / ("diffdrive.exe" if os.name == "nt" else "diffdrive")
VERSION_DIRS = 2 * 2  # cs, me; linux64, win64
TYPES = {"cs": "CoSimulation", "me": "ModelExchange"}


@pytest.fixture(scope="module")
def tree(tmp_path_factory) -> Path:
    """The tree `package --cross-check` writes: packaging first (incremental: nothing is
    rebuilt when the FMUs are current), then the tree."""
    if not BINARY.is_file():
        pytest.fail(f"{BINARY} is missing: run `cargo build --release` first", pytrace=False)
    root = tmp_path_factory.mktemp("xc") / "repo"
    run = subprocess.run(
        [str(BINARY), "package", "--cross-check", str(root)],
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert run.returncode == 0, run.stderr
    assert f"{root}: the cross-check tree of" in run.stdout
    return root


def test_the_tree_is_a_valid_vendor_repository(tree, compat):
    fmu_count, result_count, problems = validate_repo(str(tree))
    assert problems == []
    assert (fmu_count, result_count) == (len(MODEL_NAMES) * VERSION_DIRS, 0)
    version_dirs = sorted(p.relative_to(tree / "fmus" / "2.0").parts[:2]
                          for p in (tree / "fmus" / "2.0").glob("*/*"))
    assert version_dirs == [("cs", "linux64"), ("cs", "win64"), ("me", "linux64"), ("me", "win64")]
    compat.record("FMPy", "description", "`validate_vendor_repo` of the cross-check tree: no problem",
                  MODEL_NAMES, platform="linux64, win64")


def simulate(options):
    """The cross-check's simulation of one FMU, in the interface of its tree."""
    inputs = read_csv(options["input_filename"]) if "input_filename" in options else None
    return fmpy.simulate_fmu(
        filename=options["fmu_filename"],
        validate=False,
        fmi_type=TYPES[options["fmi_type"]],
        step_size=options["step_size"],
        output_interval=options["step_size"],
        stop_time=options["stop_time"],
        input=inputs,
        output=options["output_variable_names"],
    )


def readme():
    return f"FMPy {fmpy.__version__}'s cross-check runner (tests/python/test_cross_check.py), Python {sys.version}\n"


def test_fmpy_cross_check_passes_every_fmu_in_both_interfaces(tree, tmp_path, monkeypatch, compat):
    monkeypatch.setattr(fmpy_cross_check, "plot_result", lambda *args, **kwargs: None)
    results = tree / "results"
    fmpy_cross_check.cross_check(
        fmus_dir=str(tree / "fmus"),
        report=str(tmp_path / "report.html"),
        result_dir=str(results),
        simulate=simulate,
        tool_name="FMPy",
        tool_version=fmpy.__version__,
        skip=lambda options: options["platform"] != "linux64",
        readme=readme,
    )
    indicators = {}
    for kind in TYPES:
        base = results / "2.0" / kind / "linux64" / "FMPy" / fmpy.__version__ / "diffdrive-fmu"
        for model_dir in base.glob("*/*"):
            marks = [m for m in ("passed", "failed", "rejected") if (model_dir / m).exists()]
            indicators[(kind, model_dir.name)] = marks
    expected = {(kind, model): ["passed"] for kind in TYPES for model in MODEL_NAMES}
    assert indicators == expected, (tmp_path / "report.html").read_text()

    # The results (and the tree) validate as FMPy validates a vendor repository.
    fmu_count, result_count, problems = validate_repo(str(tree))
    assert problems == []
    assert (fmu_count, result_count) == (len(MODEL_NAMES) * VERSION_DIRS, len(expected))
    for kind, interface in (("cs", "co-simulation"), ("me", "model exchange")):
        compat.record("FMPy", interface, "the cross-check runner against the FMU's reference "
                      "result: passed", MODEL_NAMES)
