//! Many runs of one system: a sweep unpacks and checks the system once, its threads share
//! it and each loads only the FMU binaries and instances, and each run starts from
//! `fmi2Reset` with its own parameter values ([`crate::master::Simulation::reset`]).
//! Each run gives one row of figures ([`metrics`]); trajectories are kept only when asked.
//!
//! Every name, type and range is checked against the FMUs' descriptions before the first
//! run ([`Study::new`]). A run that fails (an FMU error at some parameter values) gets its
//! message in the table's `error` column and NaN figures; the other runs go on.

pub mod metrics;
pub mod spec;

use std::borrow::Cow;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Arc, Mutex};

use anyhow::{Context, Result, anyhow, bail};

use crate::interrupt;
use crate::master::{Options, Setting, Simulation};
use crate::output::{Recording, RowSink};
use crate::ssp::{ParamValue, System};
use metrics::MetricSet;
pub use spec::Spec;
use spec::{Axis, Runs};

/// A checked sweep: its runs, its metrics and how to load its system.
#[derive(Clone, Debug)]
pub struct Study {
    pub spec: Spec,
    pub runs: Runs,
    pub metrics: MetricSet,
    pub system: PathBuf,
    /// The system checked once, shared by every worker: each loads its binaries only.
    structure: Arc<System>,
    options: Options,
    /// The values of the base parameter sets, checked once, set before each run's own.
    base: Vec<Setting>,
}

/// One run's row: its parameter values and metrics (in [`Study::columns`] order after
/// `run`), and why it failed or ended early.
#[derive(Clone, Debug)]
pub struct RunRow {
    pub run: usize,
    pub values: Vec<f64>,
    pub error: Option<String>,
    /// The recorded signals (time, then [`MetricSet::record`]) when asked.
    pub trajectory: Option<Recording>,
}

/// The rows of a sweep, in run order.
#[derive(Clone, Debug)]
pub struct Table {
    /// `run`, the parameters' columns, the metrics (then `error` in the CSV).
    pub columns: Vec<String>,
    pub rows: Vec<RunRow>,
}

fn number(v: &ParamValue) -> f64 {
    match v {
        ParamValue::Real(x) => *x,
        ParamValue::Integer(i) => f64::from(*i),
        ParamValue::Boolean(b) => f64::from(u8::from(*b)),
        ParamValue::String(_) | ParamValue::Enumeration(_) => f64::NAN,
    }
}

/// What a failure to load the system names: the system and what the metrics need of it.
fn load_context(system: &Path, metrics: &MetricSet) -> String {
    format!(
        "system {} (the metrics {} record {})",
        system.display(),
        metrics.names.join(", "),
        metrics.record.join(", ")
    )
}

impl Study {
    /// Checks a specification: its runs and metrics, then, on the system loaded once,
    /// every parameter name and every grid or listed value (a random parameter: the
    /// ends of its range, or its mean), before any run.
    pub fn new(spec: Spec) -> Result<Study> {
        let runs = spec.runs()?;
        let metrics = MetricSet::new(spec.metrics.as_deref(), spec.settle_threshold)?;
        let solver = spec.solver_options()?;
        let system = spec.system_path();
        if !system.is_file() {
            bail!(
                "system '{}': {} not found{}",
                spec.system,
                system.display(),
                if spec.names_shipped_system() {
                    " (a shipped system: run `diffdrive package` first)"
                } else {
                    ""
                }
            );
        }
        let options = Options {
            stop_time: spec.stop,
            step: spec.step,
            record: Some(metrics.record.clone()),
            solver,
            ..Options::default()
        };
        let structure = System::open(&system)
            .map(Arc::new)
            .with_context(|| load_context(&system, &metrics))?;
        let mut study = Study {
            spec,
            runs,
            metrics,
            system,
            structure,
            options,
            base: Vec::new(),
        };
        let sim = study.load()?;
        for set in &study.spec.parameter_sets {
            let path = study.spec.parameter_set_path(set);
            let settings = sim
                .parameter_file(&path, &set.prefixes())
                .context("parameter_sets")?;
            study.base.extend(settings);
        }
        for (names, axis) in &study.runs.axes {
            let probes: Vec<ParamValue> = match axis {
                // Every point lies between the ends.
                Axis::Grid { from, to, .. } => {
                    vec![ParamValue::Real(*from), ParamValue::Real(*to)]
                }
                Axis::Points(p) => p.clone(),
                Axis::Uniform(lo, hi) | Axis::LogUniform(lo, hi) => {
                    vec![ParamValue::Real(*lo), ParamValue::Real(*hi)]
                }
                Axis::Normal(m, _) => vec![ParamValue::Real(*m)],
            };
            for name in names {
                for v in &probes {
                    sim.setting(name, v.clone())
                        .with_context(|| format!("parameter '{}'", names[0]))?;
                }
            }
        }
        Ok(study)
    }

    /// Loads the checked system with what the metrics record: its FMU binaries and
    /// instances, no unpacking or checking again.
    fn load(&self) -> Result<Simulation> {
        Simulation::new(Arc::clone(&self.structure), self.options.clone())
            .with_context(|| load_context(&self.system, &self.metrics))
    }

    /// The user's files a sweep reads: its specification and its system's.
    pub fn input_files(&self, spec: &Path) -> Vec<PathBuf> {
        let mut files = vec![spec.to_path_buf()];
        files.extend(self.structure.input_files(&self.system));
        files.extend(
            self.spec
                .parameter_sets
                .iter()
                .map(|set| self.spec.parameter_set_path(set)),
        );
        files
    }

    /// `run`, the parameters' columns, the metrics.
    pub fn columns(&self) -> Vec<String> {
        let mut c = vec!["run".to_string()];
        c.extend(self.runs.columns.iter().cloned());
        c.extend(self.metrics.names.iter().cloned());
        c
    }

    /// The numbers of a row after `run`: the parameters' values and the metrics.
    pub fn width(&self) -> usize {
        self.runs.columns.len() + self.metrics.names.len()
    }

    /// The system checked once, that every worker's simulation shares.
    pub fn structure(&self) -> &Arc<System> {
        &self.structure
    }

    /// Every run index.
    pub fn all_runs(&self) -> Vec<usize> {
        (0..self.runs.count).collect()
    }
}

/// FMU instances of the study's system that run its runs one after another.
pub struct Worker<'p> {
    /// Borrowed by the threads of [`run_local`]; owned by a worker that outlives its
    /// caller's frame (the Python binding caches one per thread).
    study: Cow<'p, Study>,
    sim: Simulation,
}

/// Hands each row to the metrics and, when kept, to the trajectory.
struct Tee<'a> {
    metrics: &'a mut metrics::MetricSink,
    keep: Option<&'a mut Recording>,
}

impl RowSink for Tee<'_> {
    fn row(&mut self, row: &[f64]) -> Result<()> {
        self.metrics.row(row)?;
        if let Some(r) = &mut self.keep {
            r.row(row)?;
        }
        Ok(())
    }
}

impl<'p> Worker<'p> {
    pub fn new(study: &'p Study) -> Result<Worker<'p>> {
        Ok(Worker {
            study: Cow::Borrowed(study),
            sim: study.load()?,
        })
    }

    /// A worker that owns its study.
    pub fn owning(study: Study) -> Result<Worker<'static>> {
        let sim = study.load()?;
        Ok(Worker {
            study: Cow::Owned(study),
            sim,
        })
    }

    pub fn study(&self) -> &Study {
        &self.study
    }

    /// The loaded simulation of the study's system.
    pub fn simulation(&self) -> &Simulation {
        &self.sim
    }

    /// Run `k`: reset, its values, the run, its metrics.
    pub fn run(&mut self, k: usize, keep_trajectory: bool) -> Result<RunRow> {
        let study: &Study = &self.study;
        if k >= study.runs.count {
            bail!(
                "run {k}: the sweep has runs 0 to {}",
                study.runs.count.saturating_sub(1)
            );
        }
        let values = study.runs.values(k);
        let mut settings: Vec<Setting> = study.base.clone();
        let mut error = None;
        for ((names, _), v) in study.runs.axes.iter().zip(&values) {
            for name in names {
                match self.sim.setting(name, v.clone()) {
                    Ok(s) => settings.push(s),
                    // A random draw outside the declared range.
                    Err(e) => error = Some(format!("{e:#}")),
                }
            }
        }
        let mut row: Vec<f64> = values.iter().map(number).collect();
        let mut trajectory = keep_trajectory.then(|| Recording {
            header: self.sim.header(),
            rows: Vec::new(),
        });
        if error.is_none() {
            let mut sink = study.metrics.sink();
            let result = self.sim.reset(&settings).and_then(|()| {
                let mut tee = Tee {
                    metrics: &mut sink,
                    keep: trajectory.as_mut(),
                };
                self.sim.run(&mut tee)
            });
            match result {
                Ok(()) => {
                    row.extend(sink.finish());
                    error = self
                        .sim
                        .stopped
                        .as_ref()
                        .map(|s| format!("stopped early: {s}"));
                }
                Err(e) => {
                    if interrupt::interrupted() {
                        return Err(e);
                    }
                    error = Some(format!("{e:#}"));
                }
            }
        }
        row.resize(study.width(), f64::NAN);
        Ok(RunRow {
            run: k,
            values: row,
            error,
            trajectory,
        })
    }
}

/// The stack of each thread a sweep starts: the main thread's 8 MiB, not the 2 MiB a
/// spawned thread gets by default, so a system the main thread checked runs on any worker.
pub const WORKER_STACK: usize = 8 << 20;

/// The threads a sweep of `runs` runs uses for a request of `requested` (0: one per core):
/// at most one per core and one per run, since a worker beyond the cores only adds its FMU
/// instances' memory. With a note when a request was lowered, for the caller to show.
pub fn thread_count(requested: usize, runs: usize) -> (usize, Option<String>) {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let wanted = if requested == 0 { cores } else { requested };
    let threads = wanted.min(cores).min(runs).max(1);
    let note = (requested > threads).then(|| {
        format!("lowered to {threads} (the machine has {cores} cores, the sweep {runs} runs)")
    });
    (threads, note)
}

/// Runs `indices` on `threads` threads (0: every core; see [`thread_count`]), each with
/// its own FMU instances of the study's one system.
pub fn run_local(
    study: &Study,
    indices: &[usize],
    threads: usize,
    keep_trajectories: bool,
    progress: bool,
) -> Result<Table> {
    let keep = if keep_trajectories {
        Trajectories::InMemory
    } else {
        Trajectories::Dropped
    };
    run_pool(study, indices, threads, progress, &keep)
}

/// What becomes of each run's recorded signals.
#[derive(Clone, Debug)]
pub enum Trajectories {
    Dropped,
    /// In each row's `trajectory`.
    InMemory,
    /// Written to `DIR/run_<k>.csv` as each run ends, then dropped: memory stays at one
    /// trajectory per thread however many runs.
    Files(PathBuf),
}

/// [`run_local`], each trajectory going where `keep` says.
pub fn run_pool(
    study: &Study,
    indices: &[usize],
    threads: usize,
    progress: bool,
    keep: &Trajectories,
) -> Result<Table> {
    if let Trajectories::Files(dir) = keep {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    let keep_trajectories = !matches!(keep, Trajectories::Dropped);
    let (threads, _) = thread_count(threads, indices.len());
    let next = AtomicUsize::new(0);
    // Grown as runs end, so memory follows the runs done, not the runs asked for.
    let rows: Mutex<Vec<RunRow>> = Mutex::new(Vec::new());
    let bar = (progress && indices.len() > 1).then(|| {
        let bar = indicatif::ProgressBar::new(indices.len() as u64);
        bar.set_style(
            indicatif::ProgressStyle::with_template(
                "{bar:40} {pos}/{len} runs, {elapsed} ({eta} left)",
            )
            .unwrap(),
        );
        bar
    });
    let work = || -> Result<()> {
        let mut worker = Worker::new(study)?;
        loop {
            let i = next.fetch_add(1, Ordering::Relaxed);
            let Some(&k) = indices.get(i) else {
                return Ok(());
            };
            let mut row = worker.run(k, keep_trajectories)?;
            if let Trajectories::Files(dir) = keep
                && let Some(t) = row.trajectory.take()
            {
                let header: Vec<&str> = t.header.iter().map(String::as_str).collect();
                let path = dir.join(format!("run_{k}.csv"));
                crate::output::write_csv(&path, &header, &t.rows)?;
            }
            rows.lock()
                .map_err(|_| anyhow!("a sweep thread panicked"))?
                .push(row);
            if let Some(bar) = &bar {
                bar.inc(1);
            }
        }
    };
    // The calling thread is one of the workers: its polls reach an embedding's asker
    // (interrupt::with_asker), and one thread fewer is started. The others work for the
    // same call, so its interrupt stops them too.
    let call = interrupt::Call::current();
    let results: Vec<Result<()>> = std::thread::scope(|scope| {
        let handles: Vec<_> = (1..threads)
            .map(|_| spawn(scope, || call.enter(work)))
            .collect();
        let mut results = vec![work()];
        results.extend(handles.into_iter().map(|h| {
            match h {
                Ok(h) => h
                    .join()
                    .unwrap_or_else(|_| Err(anyhow!("a sweep thread panicked"))),
                Err(e) => Err(anyhow!("cannot start a sweep thread: {e}")),
            }
        }));
        results
    });
    if let Some(bar) = bar {
        bar.finish_and_clear();
    }
    for r in results {
        r?;
    }
    let mut rows = rows
        .into_inner()
        .map_err(|_| anyhow!("a sweep thread panicked"))?;
    rows.sort_by_key(|r| r.run);
    Ok(Table {
        columns: study.columns(),
        rows,
    })
}

/// A sweep thread in `scope`, with a stack of [`WORKER_STACK`].
fn spawn<'scope, T: Send + 'scope>(
    scope: &'scope std::thread::Scope<'scope, '_>,
    f: impl FnOnce() -> T + Send + 'scope,
) -> std::io::Result<std::thread::ScopedJoinHandle<'scope, T>> {
    std::thread::Builder::new()
        .name("sweep".into())
        .stack_size(WORKER_STACK)
        .spawn_scoped(scope, f)
}

impl Table {
    /// Writes the table as CSV (`run`, parameters, metrics, `error`), numbers in their
    /// shortest exact form; the file appears only when complete.
    pub fn write_csv(&self, path: &Path) -> Result<()> {
        let mut header: Vec<&str> = self.columns.iter().map(String::as_str).collect();
        header.push("error");
        let rows = self.rows.iter().map(|r| {
            let mut cells = vec![r.run.to_string()];
            cells.extend(r.values.iter().map(|v| crate::output::real_cell(*v)));
            cells.push(r.error.clone().unwrap_or_default());
            cells
        });
        crate::output::write_table(path, &header, rows)
    }

    /// A column of numbers by name (`run` included).
    pub fn column(&self, name: &str) -> Option<Vec<f64>> {
        let i = self.columns.iter().position(|c| c == name)?;
        Some(
            self.rows
                .iter()
                .map(|r| {
                    if i == 0 {
                        r.run as f64
                    } else {
                        r.values[i - 1]
                    }
                })
                .collect(),
        )
    }
}

#[cfg(test)]
mod tests {
    use std::hint::black_box;

    /// Recurses until the stack below `top` (an address in the first frame) is `want`
    /// bytes deep, whatever a frame's size in this build; returns the depth reached.
    fn deep(top: usize, want: usize) -> usize {
        let here = black_box(0u8);
        let used = top.abs_diff(std::ptr::from_ref(&here) as usize);
        if used >= want {
            return used;
        }
        // Not a tail call: the frame stays while the callee runs.
        black_box(deep(top, want)) + usize::from(black_box(here))
    }

    #[test]
    fn a_sweep_thread_has_the_stated_stack() {
        assert_eq!(super::WORKER_STACK, 8 << 20);
        // 6 MiB: past the 2 MiB of a default spawned thread, within 8 MiB.
        let want = 6 << 20;
        let used = std::thread::scope(|s| {
            super::spawn(s, || {
                let top = black_box(0u8);
                deep(std::ptr::from_ref(&top) as usize, want)
            })
            .unwrap()
            .join()
        });
        assert!(used.unwrap() >= want);
    }

    #[test]
    fn threads_are_at_most_the_cores_and_the_runs_with_a_note_when_lowered() {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        assert_eq!(super::thread_count(0, 1000), (cores, None));
        assert_eq!(super::thread_count(0, 0).0, 1);
        assert_eq!(super::thread_count(1, 1000), (1, None));
        let (n, note) = super::thread_count(1_000_000, 3);
        assert_eq!(n, cores.min(3));
        let note = note.unwrap();
        assert!(
            note.contains(&format!(
                "lowered to {n} (the machine has {cores} cores, the sweep 3 runs)"
            )),
            "{note}"
        );
        let (n, note) = super::thread_count(cores + 1, 1000);
        assert_eq!(n, cores);
        assert!(note.is_some());
    }
}
