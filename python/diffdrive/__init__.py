"""The differential-drive robot's FMUs, its co-simulation master and its sweep engine,
run in the calling process.

- ``Simulation(path, stop=None, step=None, record=None, allow_outside_sources=False, *,
  solver=None, rtol=None, atol=None, solver_step=None, event_iterations=None)``: a
  loaded SSP system; each ``run(parameters)`` starts from fmi2Reset and returns time and
  the recorded variables as numpy arrays. An unpacked ``SystemStructure.ssd`` may name
  files outside its folder only with ``allow_outside_sources=True``. The keywords after
  ``*`` set how model-exchange components are integrated, as ``diffdrive simulate``'s
  ``--solver``, ``--rtol``, ``--atol``, ``--solver-step`` and ``--event-iterations``.
- ``sweep(spec, client=None)``: one row of metrics per run of a sweep specification, on
  the local cores or over a ``dask.distributed.Client``, as a pandas DataFrame.
- ``fmu_path(name)``, ``ssp_path(name)``: the FMUs and systems shipped in the package.
"""

import os
from pathlib import Path

DATA_DIR = Path(__file__).resolve().parent / "data"

# A bare system name in a sweep specification ("uneven_pi") is one of the package's
# systems: the Rust side resolves such names in DIFFDRIVE_SSP_DIR. Set before the
# extension is loaded, in every process that imports the package (Dask workers too);
# a directory the caller chose is kept.
if (DATA_DIR / "ssp").is_dir():
    os.environ.setdefault("DIFFDRIVE_SSP_DIR", str(DATA_DIR / "ssp"))

from ._diffdrive import Simulation, SimulationError, Study, SweepWorker, __version__  # noqa: E402
from ._diffdrive import _remove_scratch  # noqa: E402
from ._sweep import sweep  # noqa: E402

# The unpacked archives of objects still alive when the process ends: an object is not
# always dropped by then (a cycle, a module global at shutdown), and a child forked by
# multiprocessing ends with os._exit, past atexit, after running multiprocessing's own
# finalizers. Each process removes only the directories it made.
import atexit  # noqa: E402
import multiprocessing.util  # noqa: E402

atexit.register(_remove_scratch)


class _AfterFork:
    pass


_AFTER_FORK = _AfterFork()
multiprocessing.util.register_after_fork(
    _AFTER_FORK, lambda _: multiprocessing.util.Finalize(None, _remove_scratch, exitpriority=0)
)

__all__ = [
    "Study",
    "Simulation",
    "SimulationError",
    "SweepWorker",
    "fmu_path",
    "ssp_path",
    "sweep",
    "__version__",
]


def _data_file(kind: str, name: str, ext: str) -> Path:
    stem = name[: -len(ext)] if name.endswith(ext) else name
    path = DATA_DIR / kind / f"{stem}{ext}"
    if not path.is_file():
        have = sorted(p.stem for p in (DATA_DIR / kind).glob(f"*{ext}"))
        raise FileNotFoundError(
            f"{path}: no {kind.upper()} '{stem}' in the package"
            + (f" (it has {', '.join(have)})" if have else
               " (it has none: run `cargo run --release -- package` before installing it)")
        )
    return path


def fmu_path(name: str) -> Path:
    """The packaged FMU of a model name, e.g. ``fmu_path("DiffDriveRobot")``."""
    return _data_file("fmu", name, ".fmu")


def ssp_path(name: str) -> Path:
    """The packaged system of a name, e.g. ``ssp_path("pi_loop")``."""
    return _data_file("ssp", name, ".ssp")
