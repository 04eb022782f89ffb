//! `diffdrive._diffdrive`: the co-simulation master and the sweep engine for Python, in the
//! calling process. The pure-Python part (`python/diffdrive/`) builds the DataFrames and
//! splits sweeps over Dask.
//!
//! Errors cross as Python exceptions carrying the whole anyhow chain (`{e:#}`): what the
//! caller gave (names, values, a specification) as `ValueError`, a failing run as
//! `SimulationError`. PyO3 turns a panic into `PanicException`, so none unwinds into
//! the interpreter.

use std::path::PathBuf;

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1, PyArray2};
use pyo3::create_exception;
use pyo3::exceptions::{PyRuntimeError, PyUserWarning, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyString};

use diffdrive::interrupt;
use diffdrive::master::{Options, Setting, Simulation};
use diffdrive::ssp::ParamValue;
use diffdrive::sweep::{self, RunRow, Spec, Study, Worker};

create_exception!(
    _diffdrive,
    SimulationError,
    PyRuntimeError,
    "A run that failed: an FMU error, or a system that cannot be stepped."
);

fn value_error(e: anyhow::Error) -> PyErr {
    PyValueError::new_err(format!("{e:#}"))
}

fn run_error(e: anyhow::Error) -> PyErr {
    SimulationError::new_err(format!("{e:#}"))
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

/// A value that may be moved into `Python::detach` although it is not `Send`.
///
/// `detach` only requires `Send` to keep GIL-bound references out of the closure; it runs
/// the closure on the calling thread, synchronously, and returns before the caller goes
/// on. A `Simulation` (its `Rc<Fmu>` and the FMUs' raw instance pointers) inside is
/// therefore still used by the one thread that created it: the pyclasses holding one are
/// `unsendable`, so PyO3 refuses any access from another thread, and the exclusive
/// borrow of `&mut self` refuses a second call while one runs.
struct OnThisThread<T>(T);

#[allow(unsafe_code)] // the crate's only unsafe item
// SAFETY: see the type's comment: the wrapped value is only moved into closures that
// `Python::detach` runs on the thread owning it, and never reaches another thread.
unsafe impl<T> Send for OnThisThread<T> {}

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
            "'{name}': a {} value: give a bool, a str, or a number a float can hold",
            v.get_type().name()?
        ))),
    }
}

/// A loaded system that runs many times, each run from `fmi2Reset` with its own values.
#[pyclass(unsendable, module = "diffdrive._diffdrive", name = "Simulation")]
struct PySimulation {
    sim: OnThisThread<Simulation>,
}

#[pymethods]
impl PySimulation {
    #[new]
    #[pyo3(signature = (path, stop=None, step=None, record=None))]
    fn new(
        py: Python<'_>,
        path: PathBuf,
        stop: Option<f64>,
        step: Option<f64>,
        record: Option<Vec<String>>,
    ) -> PyResult<PySimulation> {
        let options = Options {
            stop_time: stop,
            step,
            record,
            ..Options::default()
        };
        // Unpacking and loading the FMUs: seconds for a large system, without the GIL.
        let sim = py
            .detach(|| Simulation::load(&path, options).map(OnThisThread))
            .map_err(value_error)?;
        Ok(PySimulation { sim })
    }

    /// Runs from the start to the stop time after resetting every component and setting
    /// `parameters` (`component.variable` -> value); returns time and each recorded
    /// variable as arrays.
    #[pyo3(signature = (parameters=None))]
    fn run<'py>(
        &mut self,
        py: Python<'py>,
        parameters: Option<&Bound<'py, PyDict>>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let mut settings: Vec<Setting> = Vec::new();
        if let Some(parameters) = parameters {
            for (k, v) in parameters.iter() {
                let name: String = k.extract().map_err(|_| {
                    PyValueError::new_err("parameter names must be str (component.variable)")
                })?;
                let value = param_value(&name, &v)?;
                settings.push(self.sim.0.setting(&name, value).map_err(value_error)?);
            }
        }
        let sim = &mut self.sim;
        let recording = detached(
            py,
            move || {
                sim.0.reset(&settings)?;
                sim.0.run_in_memory().map(OnThisThread)
            },
            run_error,
        )?
        .0;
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
        self.sim.0.header()
    }

    #[getter]
    fn step(&self) -> f64 {
        self.sim.0.step()
    }

    #[getter]
    fn stop_time(&self) -> f64 {
        self.sim.0.stop_time()
    }

    #[getter]
    fn start_time(&self) -> f64 {
        self.sim.0.start_time()
    }

    /// Why the last run ended before the stop time (an FMU asked to), or None.
    #[getter]
    fn stopped(&self) -> Option<String> {
        self.sim.0.stopped.as_ref().map(ToString::to_string)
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
#[pyclass(unsendable, module = "diffdrive._diffdrive", name = "SweepWorker")]
struct PySweepWorker {
    worker: OnThisThread<Worker<'static>>,
}

#[pymethods]
impl PySweepWorker {
    #[new]
    fn new(py: Python<'_>, study: &PyStudy) -> PyResult<PySweepWorker> {
        let study = study.study.clone();
        let worker = py
            .detach(|| Worker::owning(study).map(OnThisThread))
            .map_err(value_error)?;
        Ok(PySweepWorker { worker })
    }

    /// Runs `indices`, in that order.
    fn run<'py>(&mut self, py: Python<'py>, indices: Vec<usize>) -> PyResult<Rows<'py>> {
        let worker = &mut self.worker;
        let rows = detached(
            py,
            move || {
                indices
                    .iter()
                    .map(|&k| worker.0.run(k, false))
                    .collect::<anyhow::Result<Vec<RunRow>>>()
                    .map(OnThisThread)
            },
            run_error,
        )?
        .0;
        let width = self.worker.0.study().width();
        rows_to_py(py, width, rows)
    }
}

#[pymodule]
fn _diffdrive(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<PySimulation>()?;
    m.add_class::<PyStudy>()?;
    m.add_class::<PySweepWorker>()?;
    m.add("SimulationError", m.py().get_type::<SimulationError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
