"""Hostile systems through the Python package: a system nested thousands of levels deep
(which once overflowed the stack and killed the interpreter with SIGSEGV) and a source
of a megabyte are refused with a Python exception whose message stays short, and
nothing is left in TMPDIR."""

import os
import subprocess
import sys
import textwrap
import zipfile
from pathlib import Path

import pytest

import diffdrive


@pytest.fixture
def unpacked_pi_loop(tmp_path):
    d = tmp_path / "pi_loop"
    with zipfile.ZipFile(diffdrive.ssp_path("pi_loop")) as z:
        z.extractall(d)
    return d / "SystemStructure.ssd"


def nested(ssd: Path, levels: int) -> Path:
    """The system with `levels` empty systems nested inside its own."""
    text = ssd.read_text()
    deep = '<ssd:System name="n"><ssd:Elements>' * levels + "</ssd:Elements></ssd:System>" * levels
    path = ssd.with_name(f"nested_{levels}.ssd")
    path.write_text(text.replace("<ssd:Elements>", "<ssd:Elements>" + deep, 1))
    return path


def in_child(code: str, tmp: Path) -> subprocess.CompletedProcess:
    """`code` run by a fresh interpreter with a private TMPDIR: a crash kills only it."""
    env = dict(os.environ, TMPDIR=str(tmp))
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True, env=env, timeout=300
    )


@pytest.mark.parametrize("levels, message", [(100, "nested more than 64 systems deep"), (5000, "nested more than 1000 elements deep")])
def test_a_deeply_nested_system_is_an_exception_not_a_crash(unpacked_pi_loop, tmp_path, levels, message):
    system = nested(unpacked_pi_loop, levels)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    done = in_child(
        f"""
        import diffdrive
        for load in (
            lambda: diffdrive.Simulation({str(system)!r}, stop=0.01),
            lambda: diffdrive.sweep({{"system": {str(system)!r}, "stop": 0.01, "metrics": ["final_position_error"],
                                     "parameters": [{{"name": "robot.M", "values": [0.5]}}]}}),
        ):
            try:
                load()
            except Exception as e:
                assert {message!r} in str(e), str(e)
                print("refused:", type(e).__name__)
            else:
                raise SystemExit("accepted")
        """,
        tmp,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.count("refused:") == 2, done.stdout
    assert [p.name for p in tmp.iterdir() if p.name.startswith("diffdrive")] == []


def test_a_huge_value_is_quoted_short(unpacked_pi_loop):
    text = unpacked_pi_loop.read_text()
    long = "x" * 1_000_000
    path = unpacked_pi_loop.with_name("long.ssd")
    path.write_text(text.replace('source="resources/DiffDriveRobot.fmu"', f'source="{long}"', 1))
    with pytest.raises(Exception) as e:
        diffdrive.Simulation(str(path), stop=0.01)
    assert len(str(e.value)) < 5000, len(str(e.value))
    assert "more bytes)" in str(e.value)
