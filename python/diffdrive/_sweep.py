"""Sweeps as pandas DataFrames, on the local cores or over Dask."""

import json
import math
import os
import threading

import numpy as np
import pandas as pd

from ._diffdrive import Study, SweepWorker

# The loaded systems of a worker thread, per specification. A SweepWorker runs one call
# at a time, so each thread keeps its own; the process id has a forked child drop its
# parent's entries (their files stay the parent's) and load its own.
_LOCAL = threading.local()
_MAX_CACHED = 4
# The checked specifications of this process, shared by its threads: a Study holds the
# system checked and unpacked once, and each thread's SweepWorker loads only the binaries.
_STUDIES: dict = {}
_STUDIES_LOCK = threading.Lock()
_STUDIES_PID = os.getpid()


def _recent(cache: dict, key, make):
    """The entry of `key` in `cache`, made by `make()` when missing; at most `_MAX_CACHED`
    entries, the least recently used dropped first."""
    value = cache.pop(key, None)
    if value is None:
        value = make()
        while len(cache) >= _MAX_CACHED:
            cache.pop(next(iter(cache)))
    cache[key] = value  # most recently used last
    return value


def _shared_study(spec_json: str, spec_dir: str) -> Study:
    global _STUDIES_PID
    with _STUDIES_LOCK:
        if _STUDIES_PID != os.getpid():
            _STUDIES.clear()
            _STUDIES_PID = os.getpid()
        return _recent(_STUDIES, (spec_json, spec_dir), lambda: Study(spec_json, spec_dir))


def study(spec) -> Study:
    """A checked specification: a dict, a path to a TOML or JSON file, or a Study.

    Relative system paths start from the file's directory (from the current directory
    for a dict). Raises ValueError naming the field at fault.
    """
    if isinstance(spec, Study):
        return spec
    if isinstance(spec, (str, os.PathLike)):
        return Study.from_file(os.path.abspath(os.fspath(spec)))
    if isinstance(spec, dict):
        return Study(json.dumps(spec, allow_nan=False), os.getcwd())
    raise TypeError(f"a sweep specification is a dict or a file path, not {type(spec).__name__}")


def run_chunk(spec_json: str, spec_dir: str, indices) -> tuple:
    """Runs `indices` of a sweep; what a Dask task calls on a worker.

    Pure: the result depends on the arguments alone (every run starts from fmi2Reset with
    its own values, and a random value depends on the run's index only), so a task that
    Dask recomputes after losing a worker gives the same rows.
    """
    cache = getattr(_LOCAL, "workers", None)
    if cache is None or _LOCAL.pid != os.getpid():
        cache = _LOCAL.workers = {}
        _LOCAL.pid = os.getpid()
    worker = _recent(
        cache,
        (spec_json, spec_dir),
        lambda: SweepWorker(_shared_study(spec_json, spec_dir)),
    )
    return worker.run([int(k) for k in indices])


def _frame(p: Study, runs, values, errors) -> pd.DataFrame:
    order = np.argsort(runs, kind="stable")
    data = {"run": np.asarray(runs, dtype=np.int64)[order]}
    for i, name in enumerate(p.columns[1:]):
        data[name] = np.ascontiguousarray(values[order, i], dtype=np.float64)
    data["error"] = pd.Series([errors[i] for i in order], dtype=object)
    return pd.DataFrame(data)


def sweep(spec, client=None, chunk_size=None, threads=0, *, workers=None) -> pd.DataFrame:
    """One row per run of a sweep: `run`, the parameters, the metrics, `error`.

    `spec` is a dict or a path to a TOML/JSON specification (see `diffdrive sweep`). It is
    checked here, on the system loaded once, before any run. Without `client`, the runs
    go on `threads` threads of this process (0: one per core). With a
    `dask.distributed.Client`, they are split into chunks of `chunk_size` runs (default:
    about four chunks per worker thread), each a task, on `workers` (addresses; default:
    any); every worker needs this package installed (the same wheel), and the system
    file when it is given by path.
    """
    p = study(spec)
    if client is None:
        return _frame(p, *p.run_local(None, threads))
    count = p.count
    if chunk_size is None:
        nthreads = client.nthreads()
        if workers is not None:
            nthreads = {w: n for w, n in nthreads.items() if w in set(workers)}
        chunk_size = max(1, math.ceil(count / (4 * (sum(nthreads.values()) or 1))))
    elif int(chunk_size) < 1:
        raise ValueError(f"chunk_size = {chunk_size} must be at least 1")
    chunk_size = int(chunk_size)
    chunks = [list(range(a, min(a + chunk_size, count))) for a in range(0, count, chunk_size)]
    n = len(chunks)
    futures = client.map(
        run_chunk, [p.spec_json] * n, [str(p.dir)] * n, chunks, pure=True, workers=workers
    )
    parts = client.gather(futures)
    runs = np.concatenate([r for r, _, _ in parts])
    values = np.concatenate([v for _, v, _ in parts])
    errors = [e for _, _, es in parts for e in es]
    if not np.array_equal(np.sort(runs), np.arange(count)):
        raise RuntimeError(f"the sweep's tasks returned {len(runs)} rows for {count} runs")
    return _frame(p, runs, values, errors)
