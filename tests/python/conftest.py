"""Shared fixtures of the third-party importer tests.

The FMUs are the ones `cargo run --release -- package` writes to target/fmu (or to
$CARGO_TARGET_DIR/fmu). Nothing is skipped: a missing FMU is a failure.
"""

import os
import sys
import zipfile
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
TARGET_DIR = Path(os.environ.get("CARGO_TARGET_DIR", REPO_ROOT / "target"))
if not TARGET_DIR.is_absolute():
    TARGET_DIR = REPO_ROOT / TARGET_DIR
FMU_DIR = TARGET_DIR / "fmu"
MODEL_NAMES = (
    "DiffDriveRobot",
    "WheelDrive",
    "PiWheelController",
    "PostureNavigator",
    "LineReference",
    "InverseNeuralController",
)

# The console scripts (fmpy, fmutool) of the interpreter running the tests (.venv/bin).
VENV_BIN = Path(sys.executable).parent


_LOGGER_PROXY_TARGETS = []


def restore_fmpy_default_logger():
    """FMPy 0.3.32's variadic-logger proxy (fmpy.logging) calls the last logger it was
    given, from a global: after simulate_fmu(logger=f) returns, f's callback is freed, and
    the next FMU that logs through FMPy's default callbacks calls freed memory (a
    segfault). Hand the proxy a printing logger that lives as long as the process."""
    from ctypes import byref

    from fmpy.fmi2 import fmi2CallbackFunctions, fmi2CallbackLoggerTYPE, printLogMessage
    from fmpy.logging import addLoggerProxy

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(printLogMessage)
    _LOGGER_PROXY_TARGETS.append(callbacks)
    addLoggerProxy(byref(callbacks))


def fmu_file(model_name: str) -> Path:
    path = FMU_DIR / f"{model_name}.fmu"
    if not path.is_file():
        pytest.fail(
            f"{path} is missing: run `cargo run --release -- package` first",
            pytrace=False,
        )
    return path


def venv_tool(name: str) -> str:
    tool = VENV_BIN / name
    if not tool.exists():
        pytest.fail(f"{tool} is missing: pip install -r tests/python/requirements.txt", pytrace=False)
    return str(tool)


def read_model_description_xml(fmu: Path) -> bytes:
    with zipfile.ZipFile(fmu) as zf:
        return zf.read("modelDescription.xml")


def value_references(fmu: Path) -> dict:
    """Name -> value reference of the Real and Boolean variables of an FMU."""
    root = ET.fromstring(read_model_description_xml(fmu))
    return {sv.get("name"): int(sv.get("valueReference")) for sv in root.iter("ScalarVariable")}


@pytest.fixture(scope="session")
def robot_fmu() -> Path:
    return fmu_file("DiffDriveRobot")


@pytest.fixture(scope="session")
def wheel_fmu() -> Path:
    return fmu_file("WheelDrive")


@pytest.fixture(scope="session", params=MODEL_NAMES)
def any_fmu(request) -> Path:
    """Each of the packaged FMUs in turn."""
    return fmu_file(request.param)


@pytest.fixture(scope="session")
def repo_root() -> Path:
    return REPO_ROOT


# The records of docs/compatibility.md (scripts/compatibility.py): a test names what it
# checked through the `compat` fixture, and the record is written only when it passes.
sys.path.insert(0, str(REPO_ROOT / "scripts"))
import compatibility  # noqa: E402

_PENDING = pytest.StashKey[list]()


def distribution_version(distribution: str) -> str:
    from importlib.metadata import version

    return version(distribution)


def xmllint_version() -> str:
    """libxml2's version as `xmllint --version` gives it (20914 -> 2.9.14)."""
    import re
    import subprocess

    out = subprocess.run(["xmllint", "--version"], capture_output=True, text=True).stderr
    m = re.search(r"libxml version (\d+)", out)
    assert m, out
    n = int(m.group(1))
    return f"libxml2 {n // 10000}.{n // 100 % 100}.{n % 100}"


# The version each importer of the records is shown with.
VERSIONS = {
    "FMPy": lambda: distribution_version("fmpy"),
    "libcosim": lambda: "libcosimpy " + distribution_version("libcosimpy"),
    "fmu-manipulation-toolbox": lambda: distribution_version("fmu-manipulation-toolbox"),
    "xmllint": xmllint_version,
}


class Compat:
    def __init__(self, item):
        self.item = item

    def record(self, importer, interface, check, subjects, platform="linux64", result=None):
        """What this test checked with which importer, for docs/compatibility.md: written
        when the test passes. A subject is a model name, an .fmu or an .ssp path."""
        test = Path(str(self.item.fspath)).relative_to(REPO_ROOT).as_posix()
        if isinstance(subjects, (str, Path)):
            subjects = [subjects]
        for subject in subjects:
            if isinstance(subject, Path):
                subject = subject.stem if subject.suffix == ".fmu" else subject.name
            rec = dict(importer=importer, version=VERSIONS[importer](), interface=interface,
                       platform=platform, check=check, subject=subject, test=test)
            if result is not None:
                rec["result"] = result
            self.item.stash.setdefault(_PENDING, []).append(rec)


@pytest.fixture
def compat(request) -> Compat:
    return Compat(request.node)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    outcome = yield
    report = outcome.get_result()
    if report.when == "call" and report.passed:
        for rec in item.stash.get(_PENDING, []):
            compatibility.write_record(rec, TARGET_DIR / "compatibility" / "runs")

