"""scripts/compatibility.py, the writer and checker of docs/compatibility.md: rows grouped
from the records of passed runs, a stale page refused with the difference, a bad record
refused by file and field."""

import json
import subprocess
import sys

from conftest import REPO_ROOT

SCRIPT = REPO_ROOT / "scripts" / "compatibility.py"


def run(*args):
    return subprocess.run([sys.executable, str(SCRIPT), *args], capture_output=True, text=True,
                          timeout=60)


def record(**changes):
    r = dict(importer="ImporterX", version="1.2", interface="co-simulation", platform="linux64",
             check="steps", subject="WheelDrive", test="tests/python/test_x.py")
    r.update(changes)
    return r


def write_runs(directory, records):
    directory.mkdir(parents=True, exist_ok=True)
    for k, r in enumerate(records):
        (directory / f"{k}.json").write_text(json.dumps(r))


def table_rows(page):
    return [line for line in page.read_text().splitlines() if line.startswith("| ImporterX |")]


def test_records_of_one_check_are_one_row_and_every_fmu_is_named_as_such(tmp_path):
    runs, page = tmp_path / "runs", tmp_path / "page.md"
    fmus = sorted(p.stem for p in (REPO_ROOT / "modelDescription").glob("*.xml"))
    write_runs(runs, [record(subject=m) for m in fmus]
               + [record(interface="model exchange", subject="WheelDrive", result="passes; slow")]
               + [record(subject="WheelDrive")])  # a second test of the same check
    done = run("write", "--runs", str(runs), "--page", str(page))
    assert done.returncode == 0, done.stderr
    rows = table_rows(page)
    assert len(rows) == 2, rows
    assert f"| all {len(fmus)} FMUs | passes |" in rows[0]
    assert "| model exchange |" in rows[1] and "| WheelDrive | passes; slow |" in rows[1]
    assert run("check", "--runs", str(runs), "--page", str(page)).returncode == 0


def test_a_page_that_differs_from_the_runs_fails_the_check_with_the_difference(tmp_path):
    runs, page = tmp_path / "runs", tmp_path / "page.md"
    write_runs(runs, [record(), record(subject="DiffDriveRobot")])
    assert run("write", "--runs", str(runs), "--page", str(page)).returncode == 0
    # the next run's robot test did not pass, so it left no record
    (runs / "1.json").unlink()
    done = run("check", "--runs", str(runs), "--page", str(page))
    assert done.returncode == 1
    assert "-| ImporterX | 1.2 | co-simulation | linux64 | steps | DiffDriveRobot, WheelDrive" in done.stdout
    assert "+| ImporterX | 1.2 | co-simulation | linux64 | steps | WheelDrive |" in done.stdout
    assert "differs from this run's records" in done.stderr
    # an importer left out of the comparison, as under DIFFDRIVE_SKIP_WINE=1
    assert run("check", "--runs", str(runs), "--page", str(page), "--ignore", "ImporterX").returncode == 0


def test_a_bad_record_is_refused_naming_its_file_and_field(tmp_path):
    runs = tmp_path / "runs"
    write_runs(runs, [record(version="")])
    done = run("write", "--runs", str(runs), "--page", str(tmp_path / "page.md"))
    assert done.returncode == 1
    assert "0.json" in done.stderr and "'version'" in done.stderr
    assert not (tmp_path / "page.md").exists(), "no page from bad records"
    (runs / "0.json").write_text('{"importer": ')
    done = run("check", "--runs", str(runs), "--page", str(tmp_path / "page.md"))
    assert done.returncode == 1 and "0.json: line 1" in done.stderr
    done = run("check", "--runs", str(tmp_path / "none"), "--page", str(tmp_path / "page.md"))
    assert done.returncode == 1 and "no records" in done.stderr
