//! `diffdrive._diffdrive`: the co-simulation master and the sweep engine for Python, in the
//! calling process. The pure-Python part (`python/diffdrive/`) builds the DataFrames and
//! splits sweeps over Dask.
//!
//! Errors cross as Python exceptions carrying the whole anyhow chain (`{e:#}`): what the
//! caller gave (names, values, a specification) as `ValueError`, a failing run as
//! `SimulationError`. PyO3 turns a panic into `PanicException`, so none unwinds into
//! the interpreter.
//!
//! Every object may be used, and is freed, on any thread (the core's `Simulation` is
//! `Send`: FMI 2.0 lets an instance be called from another thread as long as no two calls
//! overlap). A `Mutex` keeps the calls of a `Simulation` or `SweepWorker` one at a time: a
//! second call while one runs raises `RuntimeError` rather than waiting (a wait could not
//! be interrupted, and a signal handler re-entering the same object would wait forever).

use std::path::PathBuf;
use std::sync::{Mutex, MutexGuard, TryLockError};

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyUserWarning, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString};

use diffdrive::interrupt;
use diffdrive::master::{Method, Options, Setting, Simulation, SolverOptions};
use diffdrive::ssp::ParamValue;
use diffdrive::sweep::{self, RunRow, Spec, Study, Worker};

create_exception!(
    _diffdrive,
    SimulationError,
    PyRuntimeError,
    "A run that failed: an FMU error, or a system that cannot be stepped."
);

/// A message as the CLI prints it: a huge input quoted is cut in its middle.
fn message(e: &anyhow::Error) -> String {
    diffdrive::quote::clip_lines(&format!("{e:#}")).into_owned()
}

fn value_error(e: anyhow::Error) -> PyErr {
    PyValueError::new_err(message(&e))
}

fn run_error(e: anyhow::Error) -> PyErr {
    SimulationError::new_err(message(&e))
}

thread_local! {
    /// What Python's signal handlers raised while a run asked (Ctrl-C: KeyboardInterrupt).
    static PENDING: std::cell::RefCell<Option<PyErr>> = const { std::cell::RefCell::new(None) };
}

/// The master's interrupt asker: runs Python's pending signal handlers (they run on the
/// main thread only; elsewhere nothing is pending) and keeps what they raised.
fn python_signal() -> bool {
    Python::attach(|py| match py.check_signals() {
        Ok(()) => false,
        Err(e) => {
            PENDING.with(|p| *p.borrow_mut() = Some(e));
            true
        }
    })
}

/// Runs `f` without the GIL, stopped by Ctrl-C: the master polls Python's signals about
/// every 1000 communication points and between runs, and the exception a handler raised
/// (KeyboardInterrupt) is raised here once `f` has unwound and cleaned up.
fn detached<T, F>(py: Python<'_>, f: F, error: fn(anyhow::Error) -> PyErr) -> PyResult<T>
where
    F: FnOnce() -> anyhow::Result<T> + Send,
    T: Send,
{
    let (result, interrupted) = py.detach(|| interrupt::with_asker(python_signal, f));
    if interrupted {
        let raised = PENDING.with(|p| p.borrow_mut().take());
        return Err(
            raised.unwrap_or_else(|| pyo3::exceptions::PyKeyboardInterrupt::new_err("interrupted"))
        );
    }
    result.map_err(error)
}

/// The object's state for one call; `RuntimeError` while another call (on another thread,
/// or re-entered from a signal handler) holds it. A panic of an earlier call left it as a
/// run leaves it, and the next run resets every component anyway.
fn exclusive<'a, T>(state: &'a Mutex<T>, what: &str) -> PyResult<MutexGuard<'a, T>> {
    match state.try_lock() {
        Ok(guard) => Ok(guard),
        Err(TryLockError::Poisoned(e)) => Ok(e.into_inner()),
        Err(TryLockError::WouldBlock) => Err(PyRuntimeError::new_err(format!(
            "this {what} is busy with a call on another thread: it runs one call at a \
             time, so give each thread its own"
        ))),
    }
}

/// A Python value as an FMI value: bool, int (Integer), float (Real), str (String).
fn param_value(name: &str, v: &Bound<'_, PyAny>) -> PyResult<ParamValue> {
    if v.is_instance_of::<PyBool>() {
        return Ok(ParamValue::Boolean(v.extract()?));
    }
    if v.is_instance_of::<PyInt>() {
        // Beyond an FMI Integer, as a Real: the variable's type decides (a Real takes it,
        // an Integer refuses it with the master's message).
        if let Ok(i) = v.extract::<i32>() {
            return Ok(ParamValue::Integer(i));
        }
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(ParamValue::Real(v.extract()?));
    }
    if v.is_instance_of::<PyString>() {
        return Ok(ParamValue::String(v.extract()?));
    }
    // numpy scalars and the like: a number if it converts to one.
    match v.extract::<f64>() {
        Ok(x) => Ok(ParamValue::Real(x)),
        Err(_) => Err(PyValueError::new_err(format!(
            "'{name}' = {}: a {} value: give a bool, a str, or a number a float can hold",
            v.repr()?,
            v.get_type().name()?
        ))),
    }
}

/// The base parameter sets of `Simulation(parameters=...)`: one `.ssv` path (its names
/// `component.variable`), or a list of paths and `(path, prefix)` pairs, the prefix a str
/// or a list of str (the set applied once per prefix).
fn parameter_sets(p: &Bound<'_, PyAny>) -> PyResult<Vec<(PathBuf, Vec<String>)>> {
    let bad = || {
        PyValueError::new_err(
            "parameters: a .ssv path, or a list of paths and (path, prefix) pairs, the \
             prefix a str or a list of str",
        )
    };
    if let Ok(path) = p.extract::<PathBuf>() {
        return Ok(vec![(path, Vec::new())]);
    }
    let mut sets = Vec::new();
    for item in p.try_iter().map_err(|_| bad())? {
        let item = item?;
        if let Ok(path) = item.extract::<PathBuf>() {
            sets.push((path, Vec::new()));
            continue;
        }
        let (path, prefix): (PathBuf, Bound<'_, PyAny>) = item.extract().map_err(|_| bad())?;
        let prefixes = if let Ok(one) = prefix.extract::<String>() {
            vec![one]
        } else {
            prefix.extract::<Vec<String>>().map_err(|_| bad())?
        };
        sets.push((path, prefixes));
    }
    Ok(sets)
}

/// A loaded system that runs many times, each run from `fmi2Reset` with its own values.
#[pyclass(frozen, module = "diffdrive._diffdrive", name = "Simulation")]
struct PySimulation {
    sim: Mutex<Simulation>,
    /// The values of the base parameter sets (`parameters=`), set before each run's own.
    base: Vec<Setting>,
    // What the getters answer, kept outside the lock so they answer during a run.
    header: Vec<String>,
    step: f64,
    stop_time: f64,
    start_time: f64,
    /// Why the last finished run ended early.
    stopped: Mutex<Option<String>>,
}

#[pymethods]
impl PySimulation {
    #[new]
    /// `solver`, `rtol`, `atol`, `solver_step` and `event_iterations` set how the
    /// model-exchange components are integrated, as `diffdrive simulate`'s options of
    /// those names do (None: its defaults).
    #[pyo3(signature = (
        path, stop=None, step=None, record=None, allow_outside_sources=false, *,
        solver=None, rtol=None, atol=None, solver_step=None, event_iterations=None,
        parameters=None
    ))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        path: PathBuf,
        stop: Option<f64>,
        step: Option<f64>,
        record: Option<Vec<String>>,
        allow_outside_sources: bool,
        solver: Option<&str>,
        rtol: Option<f64>,
        atol: Option<f64>,
        solver_step: Option<f64>,
        event_iterations: Option<usize>,
        parameters: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<PySimulation> {
        let sets = match parameters {
            Some(p) => parameter_sets(p)?,
            None => Vec::new(),
        };
        let defaults = SolverOptions::default();
        let solver = SolverOptions {
            method: match solver {
                Some(s) => s.parse::<Method>().map_err(PyValueError::new_err)?,
                None => defaults.method,
            },
            rtol,
            atol,
            fixed_step: solver_step,
            max_event_iterations: event_iterations.unwrap_or(defaults.max_event_iterations),
        };
        solver.check().map_err(PyValueError::new_err)?;
        let options = Options {
            stop_time: stop,
            step,
            record,
            sources_outside: allow_outside_sources,
            solver,
            ..Options::default()
        };
        // Unpacking and loading the FMUs: seconds for a large system, without the GIL.
        let sim = py
            .detach(|| Simulation::load(&path, options))
            .map_err(value_error)?;
        let mut base = Vec::new();
        for (file, prefixes) in &sets {
            base.extend(sim.parameter_file(file, prefixes).map_err(value_error)?);
        }
        Ok(PySimulation {
            base,
            header: sim.header(),
            step: sim.step(),
            stop_time: sim.stop_time(),
            start_time: sim.start_time(),
            sim: Mutex::new(sim),
            stopped: Mutex::new(None),
        })
    }

    /// Runs from the start to the stop time after resetting every component and setting
    /// `parameters` (`component.variable` -> value); returns time and each recorded
    /// variable as arrays.
    #[pyo3(signature = (parameters=None))]
    fn run<'py>(
        &self,
        py: Python<'py>,
        parameters: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut sim = exclusive(&self.sim, "Simulation")?;
        let mut settings: Vec<Setting> = self.base.clone();
        if let Some(parameters) = parameters {
            for (k, v) in parameters.iter() {
                let name: String = k.extract().map_err(|_| {
                    PyValueError::new_err("parameter names must be str (component.variable)")
                })?;
                let value = param_value(&name, &v)?;
                settings.push(sim.setting(&name, value).map_err(value_error)?);
            }
        }
        let sim = &mut *sim;
        let recording = detached(
            py,
            || {
                let result = sim.reset(&settings).and_then(|()| sim.run_in_memory());
                *self.stopped.lock().unwrap_or_else(|e| e.into_inner()) =
                    sim.stopped.as_ref().map(ToString::to_string);
                result
            },
            run_error,
        )?;
        let out = PyDict::new(py);
        for (i, name) in recording.header.iter().enumerate() {
            let column: Vec<f64> = recording.rows.iter().map(|r| r[i]).collect();
            out.set_item(name, PyArray1::from_vec(py, column))?;
        }
        Ok(out)
    }

    /// `time`, then the recorded variables.
    #[getter]
    fn header(&self) -> Vec<String> {
        self.header.clone()
    }

    #[getter]
    fn step(&self) -> f64 {
        self.step
    }

    #[getter]
    fn stop_time(&self) -> f64 {
        self.stop_time
    }

    #[getter]
    fn start_time(&self) -> f64 {
        self.start_time
    }

    /// Why the last run ended before the stop time (an FMU asked to), or None.
    #[getter]
    fn stopped(&self) -> Option<String> {
        self.stopped
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .clone()
    }
}

/// A checked sweep specification (every name, type and range, on the system loaded once).
#[pyclass(frozen, module = "diffdrive._diffdrive", name = "Study")]
struct PyStudy {
    study: Study,
}

/// Rows as (run, values, errors): an int64 array, a float64 array of one row per run
/// (the parameters' columns, then the metrics'), a list of str or None.
type Rows<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray2<f64>>,
    Vec<Option<String>>,
);

fn rows_to_py<'py>(py: Python<'py>, width: usize, rows: Vec<RunRow>) -> PyResult<Rows<'py>> {
    let runs: Vec<i64> = rows.iter().map(|r| r.run as i64).collect();
    let mut flat = Vec::with_capacity(rows.len() * width);
    let mut errors = Vec::with_capacity(rows.len());
    for r in rows {
        flat.extend_from_slice(&r.values);
        errors.push(r.error);
    }
    let values = Array2::from_shape_vec((runs.len(), width), flat)
        .map_err(|e| PyRuntimeError::new_err(format!("sweep rows: {e}")))?;
    Ok((
        PyArray1::from_vec(py, runs),
        values.into_pyarray(py),
        errors,
    ))
}

#[pymethods]
impl PyStudy {
    /// A specification as JSON text; relative system paths start from `dir`.
    #[new]
    fn new(py: Python<'_>, spec_json: &str, dir: PathBuf) -> PyResult<PyStudy> {
        let mut spec = Spec::parse(spec_json, true).map_err(value_error)?;
        spec.dir = dir;
        let study = py.detach(|| Study::new(spec)).map_err(value_error)?;
        Ok(PyStudy { study })
    }

    /// A specification file (TOML, or JSON when it ends in .json).
    #[staticmethod]
    fn from_file(py: Python<'_>, path: PathBuf) -> PyResult<PyStudy> {
        let study = py
            .detach(|| {
                Spec::from_file(&path)
                    .and_then(Study::new)
                    .map_err(|e| e.context(path.display().to_string()))
            })
            .map_err(value_error)?;
        Ok(PyStudy { study })
    }

    /// The specification as JSON (what a Dask worker rebuilds the study from).
    #[getter]
    fn spec_json(&self) -> String {
        self.study.spec.to_json()
    }

    /// Where relative system paths start.
    #[getter]
    fn dir(&self) -> PathBuf {
        self.study.spec.dir.clone()
    }

    /// The system file the study loads.
    #[getter]
    fn system(&self) -> PathBuf {
        self.study.system.clone()
    }

    /// `run`, the parameters' columns, the metrics.
    #[getter]
    fn columns(&self) -> Vec<String> {
        self.study.columns()
    }

    /// The parameters' columns.
    #[getter]
    fn parameters(&self) -> Vec<String> {
        self.study.runs.columns.clone()
    }

    #[getter]
    fn metrics(&self) -> Vec<String> {
        self.study.metrics.names.clone()
    }

    #[getter]
    fn count(&self) -> usize {
        self.study.runs.count
    }

    /// Runs `indices` (default: every run) on `threads` threads of this process (0: one
    /// per core; at most one per core and one per run, with a warning when lowered),
    /// without the GIL.
    #[pyo3(signature = (indices=None, threads=0))]
    fn run_local<'py>(
        &self,
        py: Python<'py>,
        indices: Option<Vec<usize>>,
        threads: usize,
    ) -> PyResult<Rows<'py>> {
        let study = &self.study;
        let indices = indices.unwrap_or_else(|| study.all_runs());
        if let (_, Some(note)) = sweep::thread_count(threads, indices.len()) {
            let text = std::ffi::CString::new(format!("threads = {threads} {note}"))?;
            PyErr::warn(py, &py.get_type::<PyUserWarning>(), &text, 1)?;
        }
        let table = detached(
            py,
            || sweep::run_local(study, &indices, threads, false, false),
            run_error,
        )?;
        rows_to_py(py, study.width(), table.rows)
    }
}

/// One loaded system of a study that runs its runs one after another: a Dask worker
/// thread keeps one per specification.
#[pyclass(frozen, module = "diffdrive._diffdrive", name = "SweepWorker")]
struct PySweepWorker {
    worker: Mutex<Worker<'static>>,
    width: usize,
}

#[pymethods]
impl PySweepWorker {
    #[new]
    fn new(py: Python<'_>, study: &PyStudy) -> PyResult<PySweepWorker> {
        let study = study.study.clone();
        let width = study.width();
        let worker = py.detach(|| Worker::owning(study)).map_err(value_error)?;
        Ok(PySweepWorker {
            worker: Mutex::new(worker),
            width,
        })
    }

    /// Runs `indices`, in that order.
    fn run<'py>(&self, py: Python<'py>, indices: Vec<usize>) -> PyResult<Rows<'py>> {
        let mut worker = exclusive(&self.worker, "SweepWorker")?;
        let worker = &mut *worker;
        let rows = detached(
            py,
            move || {
                indices
                    .iter()
                    .map(|&k| worker.run(k, false))
                    .collect::<anyhow::Result<Vec<RunRow>>>()
            },
            run_error,
        )?;
        rows_to_py(py, self.width, rows)
    }
}

/// Removes this process's unpacked archives that are still live: for the end of a process
/// whose objects are not dropped (a forked child ends with `os._exit`).
#[pyfunction]
fn _remove_scratch() {
    diffdrive::scratch::remove_all();
}

#[pymodule]
fn _diffdrive(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(_remove_scratch, m)?)?;
    m.add_class::<PySimulation>()?;
    m.add_class::<PyStudy>()?;
    m.add_class::<PySweepWorker>()?;
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
