#!/usr/bin/env python3
"""docs/compatibility.md, written from the runs of the importers and checkers.

Every importer test of the test command that passes leaves a record, one JSON file, in
<target>/compatibility/runs/ (tests/python/conftest.py's `compat` fixture, and
tests/common/compat.rs for the Rust tests). The scripts that run checkers the test command
cannot install (scripts/omsimulator.sh, scripts/fmucheck.sh) keep theirs in the committed
tests/compatibility/outside.json, each with the date of its run. The page is the table of
both, so it says what was run and nothing else:

  python3 scripts/compatibility.py write    # rewrite docs/compatibility.md from the records
  python3 scripts/compatibility.py check    # exit 1, with the difference, when it is stale
  python3 scripts/compatibility.py outside CHECKER RECORDS.json
                                            # replace CHECKER's records in outside.json

`check` is the last stage of scripts/test.sh, which clears the runs directory first.
`--ignore IMPORTER` leaves an importer's rows out of the comparison (the test command passes
`--ignore Wine` under DIFFDRIVE_SKIP_WINE=1, when the Wine tests do not run).
"""

import argparse
import difflib
import json
import os
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "compatibility.md"
OUTSIDE = ROOT / "tests" / "compatibility" / "outside.json"
FIELDS = ("importer", "version", "interface", "platform", "check", "subject", "test")


def target_dir() -> Path:
    target = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
    return target if target.is_absolute() else ROOT / target


def runs_dir() -> Path:
    return target_dir() / "compatibility" / "runs"


def checked(record: dict, where: str) -> dict:
    """A record with every field a non-empty string, or SystemExit naming what is wrong."""
    for field in FIELDS:
        value = record.get(field)
        if not isinstance(value, str) or not value.strip():
            sys.exit(f"{where}: field {field!r} is missing or empty in {record!r}")
    extra = set(record) - set(FIELDS) - {"result", "date"}
    if extra:
        sys.exit(f"{where}: unknown fields {sorted(extra)} in {record!r}")
    return record


def write_record(record: dict, directory: Path | None = None) -> None:
    """One record of a passed run, as its own file (parallel tests never share one)."""
    directory = directory or runs_dir()
    checked(record, "record")
    directory.mkdir(parents=True, exist_ok=True)
    text = json.dumps(record, sort_keys=True)
    name = f"{os.getpid()}-{abs(hash(text)):x}.json"
    tmp = directory / (name + ".tmp")
    tmp.write_text(text + "\n", encoding="utf-8")
    tmp.replace(directory / name)


def read_runs(directory: Path) -> list:
    if not directory.is_dir():
        sys.exit(f"{directory}: no records; the page is written from the runs of "
                 "`bash scripts/test.sh`")
    records = []
    for path in sorted(directory.glob("*.json")):
        try:
            records.append(checked(json.loads(path.read_text(encoding="utf-8")), str(path)))
        except json.JSONDecodeError as e:
            sys.exit(f"{path}: line {e.lineno}: {e.msg}")
    if not records:
        sys.exit(f"{directory}: no records; run `bash scripts/test.sh` first")
    return records


def read_outside() -> list:
    if not OUTSIDE.is_file():
        return []
    try:
        data = json.loads(OUTSIDE.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        sys.exit(f"{OUTSIDE}: line {e.lineno}: {e.msg}")
    if not isinstance(data, list):
        sys.exit(f"{OUTSIDE}: not a list of records")
    return [checked(r, str(OUTSIDE)) for r in data]


def known_subjects() -> tuple:
    fmus = sorted(p.stem for p in (ROOT / "modelDescription").glob("*.xml"))
    systems = sorted(f"{p.name}.ssp" for p in (ROOT / "systems").iterdir()
                     if (p / "SystemStructure.ssd").is_file())
    return fmus, systems


def subjects_text(subjects: set, fmus: list, systems: list) -> str:
    parts = []
    rest = set(subjects)
    for group, word in ((fmus, "FMUs"), (systems, "shipped systems")):
        if group and set(group) <= rest:
            parts.append(f"all {len(group)} {word}")
            rest -= set(group)
    return ", ".join(parts + sorted(rest))


def cell(text: str) -> str:
    return text.replace("|", "\\|").replace("\n", " ")


def render(records: list) -> str:
    fmus, systems = known_subjects()
    rows = {}
    for r in records:
        key = (r["importer"], r["version"], r["interface"], r["platform"], r["check"],
               r.get("result", "passes"), r["test"], r.get("date", ""))
        rows.setdefault(key, set()).add(r["subject"])
    lines = [
        "# Compatibility",
        "",
        "Every importer and checker the project's tests ran on its FMUs and systems, with the",
        "version, the interface, what was checked and the result. The page is written by",
        "`python3 scripts/compatibility.py write` from the records the passing tests of",
        "`bash scripts/test.sh` leave, and from `tests/compatibility/outside.json`, the",
        "records of the checkers run by their scripts outside the test command (those rows",
        "carry the date of the run). The test command's last stage rewrites the table in",
        "memory and fails when this page differs, so a row is here only if its test ran and",
        "passed in the last full run.",
        "",
        "Interfaces: *co-simulation* and *model exchange* are the FMI 2.0 interfaces of one",
        "`.fmu`; *description* is the model description and the archive, read without running",
        "the binary; *SSP* a shipped system run as a whole. Platforms as FMI 2.0 names them.",
        "",
        "| Importer or checker | Version | Interface | Platform | Checked | FMUs and systems | Result | Where |",
        "|---|---|---|---|---|---|---|---|",
    ]
    order = sorted(rows, key=lambda k: (k[0].lower(), k[2], k[4].lower(), k[3], k[6]))
    for key in order:
        importer, version, interface, platform, check, result, test, date = key
        where = f"`{test}`" + (f", run {date}" if date else "")
        lines.append("| " + " | ".join(cell(x) for x in (
            importer, version, interface, platform, check,
            subjects_text(rows[key], fmus, systems), result)) + f" | {cell(where)} |")
    lines.append("")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for name in ("write", "check"):
        p = sub.add_parser(name)
        p.add_argument("--runs", type=Path, default=None, help="the records' directory")
        p.add_argument("--ignore", action="append", default=[], metavar="IMPORTER",
                       help="leave this importer's rows out of the comparison")
        p.add_argument("--page", type=Path, default=PAGE, help="the page (docs/compatibility.md)")
    p = sub.add_parser("outside")
    p.add_argument("checker", help="the importer name whose records are replaced")
    p.add_argument("records", type=Path, help="a JSON list of records")
    args = parser.parse_args()

    if args.command == "outside":
        try:
            new = json.loads(args.records.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as e:
            sys.exit(f"{args.records}: {e}")
        if not isinstance(new, list) or not new:
            sys.exit(f"{args.records}: not a non-empty list of records")
        for r in new:
            checked(r, str(args.records))
            if r["importer"] != args.checker:
                sys.exit(f"{args.records}: a record of {r['importer']!r}, not {args.checker!r}")
        kept = [r for r in read_outside() if r["importer"] != args.checker]
        merged = sorted(kept + new, key=lambda r: json.dumps(r, sort_keys=True))
        OUTSIDE.parent.mkdir(parents=True, exist_ok=True)
        tmp = OUTSIDE.with_suffix(".tmp")
        tmp.write_text(json.dumps(merged, indent=1, sort_keys=True) + "\n", encoding="utf-8")
        tmp.replace(OUTSIDE)
        print(f"{OUTSIDE}: {len(new)} records of {args.checker}")
        return

    records = read_runs(args.runs or runs_dir()) + read_outside()
    page = args.page
    if args.command == "write":
        tmp = page.with_suffix(".tmp")
        tmp.write_text(render(records), encoding="utf-8")
        tmp.replace(page)
        print(f"{page}: {len(records)} records")
        return

    ignored = set(args.ignore)

    def comparable(page: str) -> list:
        return [line for line in page.splitlines()
                if not any(line.startswith(f"| {name} |") for name in ignored)]

    want = comparable(render(records))
    have = comparable(page.read_text(encoding="utf-8")) if page.is_file() else []
    if want != have:
        sys.stdout.writelines(difflib.unified_diff(
            [line + "\n" for line in have], [line + "\n" for line in want],
            f"{page} (committed)", "this run's records"))
        sys.exit(f"{page} differs from this run's records: after a full "
                 "`bash scripts/test.sh`, run `python3 scripts/compatibility.py write` and "
                 "commit the page")
    print(f"{page}: current ({len(records)} records)")


if __name__ == "__main__":
    main()
