"""How long `diffdrive simulate` takes to load a system, and how that grows with the
system file: the shipped PI loop as packaged (its own "loading the system took" figure
and the whole process), the same system with a vendor annotation of 1.4, 2.7, 5.4 and
10.8 MB, and with a chain of system connectors padded to 10,000, 20,000 and 40,000
connections. Each figure is the median of several runs; the growth per doubling of the
input is printed beside it (2.0: linear; 4.0: quadratic). Not a test: the machines are
shared and noisy, so compare figures of one run. A second binary
(DIFFDRIVE_BASELINE=path/to/diffdrive) is measured beside the current one on the same
files.

    cargo run --release -- package
    python3 benches/loading.py
"""

import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
SSP = TARGET / "ssp" / "pi_loop.ssp"


LIMIT = 60.0  # seconds: a load slower than this is not waited for


def run(binary, system, work, runs):
    """(median of the CLI's own loading figure [ms], median of the whole process [ms]);
    None when a run takes longer than LIMIT."""
    loads, walls = [], []
    for _ in range(runs):
        t0 = time.perf_counter()
        try:
            p = subprocess.run(
                [binary, "simulate", str(system), "--stop", "0.001", "-o", str(work / "o.csv")],
                capture_output=True,
                text=True,
                timeout=LIMIT,
            )
        except subprocess.TimeoutExpired:
            return None
        walls.append((time.perf_counter() - t0) * 1e3)
        if p.returncode != 0:
            sys.exit(f"{binary} {system}: {p.stderr.strip()}")
        m = re.search(r"loading the system .* took ([0-9.e-]+) s", p.stdout + p.stderr)
        loads.append(float(m.group(1)) * 1e3 if m else float("nan"))
    return statistics.median(loads), statistics.median(walls)


def unpacked(work):
    d = work / "pi_loop"
    with zipfile.ZipFile(SSP) as z:
        z.extractall(d)
    return d, (d / "SystemStructure.ssd").read_text()


def with_vendor(d, ssd, megabytes):
    element = '<v a="1"/>\n'
    n = int(megabytes * 1e6 / len(element))
    body = (
        '<ssd:Annotations><ssc:Annotation type="com.example">'
        + element * n
        + "</ssc:Annotation></ssd:Annotations></ssd:SystemStructureDescription>"
    )
    path = d / f"vendor_{megabytes}.ssd"
    path.write_text(ssd.replace("</ssd:SystemStructureDescription>", body))
    return path


def with_chain(d, ssd, connections):
    """robot.x reaches the navigator through a chain of the system's own connectors."""
    hops = connections // 2
    connectors = "".join(
        f'<ssd:Connector name="c{i}" kind="inout"><ssc:Real/></ssd:Connector>' for i in range(hops)
    )
    chain = '<ssd:Connection startElement="robot" startConnector="x" endConnector="c0"/>'
    chain += "".join(
        f'<ssd:Connection startConnector="c{i}" endConnector="c{i + 1}"/>' for i in range(hops - 1)
    )
    chain += f'<ssd:Connection startConnector="c{hops - 1}" endElement="navigator" endConnector="x"/>'
    text = ssd.replace(
        '<ssd:Connection startElement="robot" startConnector="x" endElement="navigator" endConnector="x"/>',
        chain,
    )
    text = text.replace('<ssd:System name="PiLoop">', f'<ssd:System name="PiLoop"><ssd:Connectors>{connectors}</ssd:Connectors>', 1)
    path = d / f"chain_{connections}.ssd"
    path.write_text(text)
    return path


def main():
    if not SSP.exists():
        sys.exit("run `cargo run --release -- package` first")
    binaries = [("current", str(TARGET / "release" / "diffdrive"))]
    if os.environ.get("DIFFDRIVE_BASELINE"):
        binaries.append(("baseline", os.environ["DIFFDRIVE_BASELINE"]))
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        d, ssd = unpacked(work)
        cases = [("pi_loop.ssp as packaged", SSP, 21)]
        cases += [(f"vendor annotation {mb} MB", with_vendor(d, ssd, mb), 3) for mb in (1.4, 2.7, 5.4, 10.8)]
        cases += [(f"connector chain, {n} connections", with_chain(d, ssd, n), 3) for n in (10_000, 20_000, 40_000)]
        print(f"{'system':38} {'binary':9} {'load ms':>9} {'process ms':>11} {'growth':>7}")
        for label, binary in binaries:
            previous = None
            slow = set()
            for name, system, runs in cases:
                group = name.split(" ")[0]
                measured = None if group in slow else run(binary, system, work, runs)
                if measured is None:
                    # Larger inputs of a group would take longer still.
                    slow.add(group)
                    print(f"{name:38} {label:9} {'> ' + str(int(LIMIT * 1e3)):>9} {'':>11}")
                    previous = None
                    continue
                load, wall = measured
                growth = ""
                if previous is not None and group == previous[0]:
                    growth = f"{load / previous[1]:.2f}"
                previous = (group, load)
                print(f"{name:38} {label:9} {load:9.1f} {wall:11.1f} {growth:>7}")


if __name__ == "__main__":
    main()
