//! `diffdrive`: package the FMUs and run the experiments.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use diffdrive::cli;
use diffdrive::interrupt;

#[derive(Parser)]
#[command(
    name = "diffdrive",
    version,
    about = "FMI 2.0 units (co-simulation and model exchange) of a differential-drive robot"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Build every FMU and write target/fmu/<ModelName>.fmu; refresh modelDescription/.
    Package {
        /// Use the debug profile (faster to build, slower to run).
        #[arg(long)]
        debug: bool,
        /// Platforms to build, e.g. `linux64,win64` (default: every platform whose
        /// toolchain is installed; the skipped ones are named with the reason).
        #[arg(long, value_delimiter = ',')]
        platforms: Option<Vec<diffdrive::package::Platform>>,
        /// Then write the FMI cross-check tree of every FMU into DIR (a new or empty
        /// directory): DIR/fmus/2.0/{cs,me}/<platform>/diffdrive-fmu/<version>/<Model>/
        /// with the .fmu, its _in.csv, _ref.csv, _ref.opt and a ReadMe.txt, for each
        /// interface and platform the FMU has. Built beside DIR and renamed into place
        /// whole.
        #[arg(long, value_name = "DIR")]
        cross_check: Option<PathBuf>,
    },
    /// Run an SSP 1.0 system of FMI 2.0 co-simulation FMUs and write the recorded variables to CSV.
    ///
    /// Supported: connections of Real, Integer, Boolean, Enumeration and String variables, with
    /// ssc:LinearTransformation and unit conversion through the system's ssd:Units on Real
    /// ones, mapping transformations on the others; inline ssv values (an Enumeration by
    /// its item's name, a Real with unit= converted to the variable's unit through
    /// ssd:Units), .ssv parameter files
    /// and parameter mappings (inline or .ssm); parameter bindings on systems (names
    /// element.variable) and ParameterBinding prefix (prepended to the bound set's names);
    /// step annotations of OSP and OMSimulator;
    /// percent-encoded sources; nested systems and system connectors (flattened:
    /// components named sub.comp). Vendor annotations and elements of other XML namespaces
    /// are ignored. Inputs left unconnected keep their start values (a note; --strict
    /// refuses them). An FMU that asks to stop ends the run there (status 0, a note).
    /// Refused by nature:
    /// algebraic loops (unless --loops delay or iterate), units of different base units, a stop off
    /// the step grid for FMUs that cannot take a shorter step, values outside a variable's
    /// declared range. Refused as not supported: components other than FMUs (an SSD or SSP
    /// used as a component); connections to a system connector the system does not declare.
    Simulate {
        /// The system: an .ssp archive (or a SystemStructure.ssd beside its resources/).
        system: PathBuf,
        /// Stop time [s], after the start; default: the system's DefaultExperiment.
        #[arg(long, allow_negative_numbers = true, value_parser = cli::finite)]
        stop: Option<f64>,
        /// Communication step [s], positive; default: the system's step annotation (OSP
        /// FixedStepAlgorithm baseStepSize, OMSimulator FixedStepMaster stepSize), else the
        /// largest step dividing every FMU's DefaultExperiment stepSize. A stop time off the
        /// step grid gets a shorter last step when every FMU can handle a variable step, and
        /// is refused otherwise. A run has at most 1e9 communication points.
        #[arg(long, allow_negative_numbers = true, value_parser = cli::positive)]
        step: Option<f64>,
        /// Variables to record, as component.variable, comma-separated; default: every output
        /// (Integers, Booleans as 0/1 and Enumerations as numbers; Strings as text, quoted
        /// where CSV needs it, in the last columns).
        #[arg(long, value_delimiter = ',')]
        record: Option<Vec<String>>,
        /// Record every n-th communication point (n >= 1; the last point is always recorded).
        #[arg(long, default_value_t = 1, allow_negative_numbers = true, value_parser = cli::at_least_one)]
        every: usize,
        /// The CSV file to write, streamed as the run goes; it replaces an old file only
        /// once the run is complete.
        #[arg(long, short, default_value = "simulation.csv")]
        out: PathBuf,
        /// Print the evaluation order derived from the FMUs' feedthrough.
        #[arg(long)]
        show_order: bool,
        /// Let an unpacked SystemStructure.ssd name FMUs and parameter files outside its
        /// folder (by default a source= that leaves it, by `..`, an absolute path or a
        /// link, is refused; an .ssp archive's sources are always its own entries).
        #[arg(long)]
        allow_outside_sources: bool,
        /// Refuse inputs that are neither connected nor bound; by default they keep their
        /// start values, listed in a note on stderr.
        #[arg(long)]
        strict: bool,
        /// What to do with an algebraic loop (outputs that depend on each other without
        /// delay through the connections): `refuse` (the default) names the variables on
        /// it; `delay` breaks it, every connection inside the loop taking its output as the
        /// step to the point left it, before the point's inputs are set (as libcosim and
        /// FMPy do); `iterate` solves it at
        /// each communication point, Initialization Mode included, by fixed-point
        /// iteration: passes of the evaluation (Gauss-Seidel on the loop's inputs, the
        /// connections inside it taking the latest value read) until every loop variable
        /// changes by at most --loop-tolerance * (1 + |value|); each FMU on the loop saves
        /// its state before the first pass and restores it before every further one, and
        /// steps once, from the converged inputs. It needs canGetAndSetFMUstate of every
        /// FMU on the loop (refused otherwise, naming the component); not converging within
        /// --loop-iterations passes is an error naming the loop, the time and the last
        /// change. Use `refuse` to find loops, `delay` when a step of lag is acceptable (or
        /// the FMUs cannot save their state), `iterate` when the loop must hold at each
        /// point (a contraction: it may diverge otherwise).
        #[arg(long, value_enum, default_value = "refuse")]
        loops: Loops,
        /// `--loops iterate`: the relative and absolute tolerance on the change of a loop
        /// variable between passes.
        #[arg(long, default_value_t = 1e-10, value_parser = cli::positive)]
        loop_tolerance: f64,
        /// `--loops iterate`: the most passes at one communication point.
        #[arg(long, default_value_t = 50, value_parser = cli::at_least_one)]
        loop_iterations: usize,
        /// How the model-exchange components (SSP implementation="ModelExchange", or an
        /// FMU without co-simulation) are integrated, all together between the
        /// communication points: `bdf` (variable order and step, error control by
        /// --rtol/--atol, events located by root finding), or `euler` / `rk4` with the
        /// fixed step --solver-step, the same steps on every machine (an event indicator's
        /// sign change is handled at the end of the step in which it happened).
        #[arg(long, default_value = "bdf")]
        solver: diffdrive::master::Method,
        /// `bdf`: the relative tolerance; default: the system file's (OMSimulator's
        /// VariableStepSolver relativeTolerance annotation), else the smallest
        /// DefaultExperiment tolerance of the model-exchange FMUs, else 1e-6.
        #[arg(long, value_parser = cli::positive)]
        rtol: Option<f64>,
        /// `bdf`: the absolute tolerance, times each state's nominal; default: the
        /// relative tolerance.
        #[arg(long, value_parser = cli::positive)]
        atol: Option<f64>,
        /// `euler`, `rk4`: the fixed step [s]; default: the communication step.
        #[arg(long, value_parser = cli::positive)]
        solver_step: Option<f64>,
        /// The most fmi2NewDiscreteStates rounds at one instant, and the most events in a
        /// row at one instant, before the run stops as chattering (naming the component
        /// and the time).
        #[arg(long, default_value_t = 100, value_parser = cli::at_least_one)]
        event_iterations: usize,
    },
    /// Generate training data on WheelDrive.fmu (Fig. 5) and train the inverse neural model
    /// (eqs. 23-24) by Levenberg-Marquardt: `train generate`, `train fit`, or both.
    ///
    /// Without a subcommand: generate the dataset with the options below, train on it and
    /// write the weights into the InverseNeuralController's resources
    /// (fmu/inverse_neural_controller/resources/weights.json, shipped by `package`).
    Train(Box<diffdrive::training::cli::TrainArgs>),
    /// Run one system many times over a grid, list or random draws of parameter values
    /// and write one row of figures per run (CSV).
    ///
    /// SPEC is a TOML file (JSON when it ends in .json): the system (a shipped one by name,
    /// e.g. `uneven_pi`, or a path relative to SPEC), `stop`, `step`, `seed`, `samples`,
    /// `max_runs`, `metrics`, `settle_threshold`, the model-exchange solver's `solver`,
    /// `rtol`, `atol`, `solver_step` and `event_iterations` (as `simulate`'s options),
    /// `[[parameter_sets]]`, base values from an .ssv file (`source`, relative to SPEC; its
    /// names `component.variable`, or with `prefix`, a string or a list, in front), set
    /// over the system's bindings and before the swept ones, and `[[parameters]]`, each with a `name` (or a list of names set to one value) and one
    /// of `grid = { from, to, count }`, `values = [...]`, `uniform = { low, high }`,
    /// `log_uniform = { low, high }`, `normal = { mean, sd }`. The runs (samples times the
    /// points of every grid and list) may be at most `max_runs`: 1000000 unless the spec
    /// raises it, to at most 100000000. Every name, type and range is checked before the
    /// first run. The system is unpacked and checked once, each thread loads its own FMU
    /// instances, and each run starts from fmi2Reset. A run that fails gets its message in
    /// the `error` column.
    #[command(after_long_help = diffdrive::sweep::metrics::help_text())]
    Sweep {
        spec: PathBuf,
        /// The table to write (one row per run).
        #[arg(long, short, default_value = "sweep.csv")]
        out: PathBuf,
        /// Threads, each with its own FMU instances (0: one per core; at most one per core
        /// and one per run).
        #[arg(long, default_value_t = 0)]
        threads: usize,
        /// Also write each run's recorded signals to DIR/run_<k>.csv.
        #[arg(long, value_name = "DIR")]
        trajectories: Option<PathBuf>,
    },
    /// The main job: package the FMUs and run the experiment, writing results/.
    Experiment {
        /// Where the CSV files and plots go.
        #[arg(long, default_value = "results")]
        out: PathBuf,
    },
}

/// `simulate --loops`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum Loops {
    Refuse,
    Delay,
    Iterate,
}

use diffdrive::quote::clip_lines;

fn main() {
    let cli = Cli::parse();
    // Ctrl-C and SIGTERM set a flag the run loops poll; without the handler they would end
    // the process before the temporary files are removed. A signal that ends it at once
    // (a second one) still removes the unpacked archives.
    if let Err(e) = interrupt::install(diffdrive::scratch::remove_all) {
        eprintln!("warning: no handler for Ctrl-C and SIGTERM: {e:#}");
    }
    let result = run(cli);
    // Every temporary file and directory of the run is dropped by now.
    if interrupt::interrupted() {
        match result {
            Err(e) => eprintln!("error: {}", clip_lines(&format!("{e:#}"))),
            Ok(()) => eprintln!("interrupted"),
        }
        std::process::exit(interrupt::EXIT_STATUS);
    }
    if let Err(e) = result {
        // A message quoting a huge input is cut in its middle, never printed whole.
        eprintln!("error: {}", clip_lines(&format!("{e:#}")));
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Cmd::Package {
            debug,
            platforms,
            cross_check,
        } => {
            // A DIR that cannot take the tree is refused before anything is built.
            if let Some(dir) = &cross_check {
                diffdrive::package::cross_check::check_target(dir)?;
            }
            let written = match platforms {
                Some(p) => diffdrive::package::package_for(debug, &p)?,
                None => diffdrive::package::package(debug)?,
            };
            for path in written {
                println!("{}", path.display());
            }
            if let Some(dir) = &cross_check {
                let models = diffdrive::package::write_cross_check(dir)?;
                println!(
                    "{}: the cross-check tree of {} FMU folders",
                    dir.display(),
                    models.len()
                );
            }
        }
        Cmd::Simulate {
            system,
            stop,
            step,
            record,
            every,
            out,
            show_order,
            allow_outside_sources,
            strict,
            loops,
            loop_tolerance,
            loop_iterations,
            solver,
            rtol,
            atol,
            solver_step,
            event_iterations,
        } => {
            let options = diffdrive::master::Options {
                stop_time: stop,
                step,
                record,
                record_every: every,
                progress: true,
                strict,
                delay_loops: loops == Loops::Delay,
                iterate_loops: (loops == Loops::Iterate).then_some(diffdrive::master::Iterate {
                    tolerance: loop_tolerance,
                    max_iterations: loop_iterations,
                }),
                sources_outside: allow_outside_sources,
                solver: diffdrive::master::SolverOptions {
                    method: solver,
                    rtol,
                    atol,
                    fixed_step: solver_step,
                    max_event_iterations: event_iterations,
                },
            };
            let loading = std::time::Instant::now();
            let mut sim = diffdrive::master::Simulation::load(&system, options)?;
            let loaded = loading.elapsed().as_secs_f64();
            if !sim.unconnected().is_empty() {
                eprintln!(
                    "note: unconnected input(s) keep their start values: {} (--strict refuses them)",
                    sim.unconnected().join(", ")
                );
            }
            if show_order {
                for line in sim.plan_text() {
                    println!("{line}");
                }
                for line in sim.interfaces_text() {
                    println!("{line}");
                }
            }
            diffdrive::output::check_output(&out, &sim.system().input_files(&system))?;
            let header = sim.header();
            let header: Vec<&str> = header.iter().map(String::as_str).collect();
            let text_header: Vec<&str> = sim.text_names().iter().map(String::as_str).collect();
            // The rows go to the file as they are taken, through a temporary file that
            // replaces `out` only once the run is complete; recorded Strings are the last
            // columns.
            let mut csv =
                diffdrive::output::CsvStream::create_with_text(&out, &header, &text_header)?;
            let started = std::time::Instant::now();
            sim.run(&mut csv)?;
            let wall = started.elapsed().as_secs_f64();
            let writing = std::time::Instant::now();
            let rows = csv.finish()?;
            let written = writing.elapsed().as_secs_f64();
            if !sim.delayed().is_empty() {
                eprintln!(
                    "note: --loops delay: the connections from {} take their output as the \
                     step to each point left it",
                    sim.delayed().join(", ")
                );
            }
            if !sim.iterated().is_empty() {
                eprintln!(
                    "note: --loops iterate: the loop variables {} were iterated to \
                     --loop-tolerance at each communication point",
                    sim.iterated().join(", ")
                );
            }
            if let Some(stopped) = &sim.stopped {
                eprintln!("note: {stopped}");
            }
            if let Some(stats) = sim.exchange_stats() {
                eprintln!("note: {}", diffdrive::master::describe_stats(&stats));
            }
            let end = sim.stopped.as_ref().map_or(sim.stop_time(), |s| s.time);
            let simulated = end - sim.start_time();
            println!(
                "{}: {simulated} s at h = {} s in {wall:.5} s ({:.0} x real time); wrote {} ({rows} \
                 rows, streamed; {written:.3} s more to finish); loading the system ({} FMUs for \
                 {} components) took {loaded:.3} s",
                system.display(),
                sim.step(),
                simulated / wall,
                out.display(),
                sim.loaded_fmus(),
                sim.component_count()
            );
        }
        Cmd::Train(args) => diffdrive::training::cli::run(*args)?,
        Cmd::Sweep {
            spec,
            out,
            threads,
            trajectories,
        } => {
            let _polling = interrupt::Polling::new();
            let started = std::time::Instant::now();
            let study = diffdrive::sweep::Study::new(diffdrive::sweep::Spec::from_file(&spec)?)
                .with_context(|| format!("{}", spec.display()))?;
            diffdrive::output::check_output(&out, &study.input_files(&spec))?;
            let keep = match trajectories {
                Some(dir) => diffdrive::sweep::Trajectories::Files(dir),
                None => diffdrive::sweep::Trajectories::Dropped,
            };
            let runs = study.all_runs();
            if let (_, Some(note)) = diffdrive::sweep::thread_count(threads, runs.len()) {
                eprintln!("note: --threads {threads} {note}");
            }
            let table = diffdrive::sweep::run_pool(&study, &runs, threads, true, &keep)?;
            table.write_csv(&out)?;
            let failed = table.rows.iter().filter(|r| r.error.is_some()).count();
            let wall = started.elapsed().as_secs_f64();
            println!(
                "{}: {} runs in {wall:.2} s ({:.0} runs/s); wrote {}{}",
                spec.display(),
                table.rows.len(),
                table.rows.len() as f64 / wall,
                out.display(),
                if failed > 0 {
                    format!("; {failed} run(s) failed (see the error column)")
                } else {
                    String::new()
                }
            );
        }
        Cmd::Experiment { out } => {
            // A signal sets the flag; the experiment's runs poll it.
            let _polling = interrupt::Polling::new();
            let started = std::time::Instant::now();
            diffdrive::package::package(false)?;
            let packaged = started.elapsed().as_secs_f64();
            let mut written = diffdrive::experiment::open_loop(&out)?;
            written.extend(diffdrive::experiment::paper_experiment(&out)?);
            written.extend(diffdrive::experiment::uneven_load(&out)?);
            written.extend(diffdrive::experiment::neural_comparison(&out)?);
            written.extend(diffdrive::experiment::robustness(&out)?);
            println!(
                "packaged the FMUs into {} and {} in {packaged:.1} s; wrote {} files in {} \
                 ({:.1} s in all):",
                diffdrive::package::fmu_dir().display(),
                diffdrive::package::ssp_dir().display(),
                written.len(),
                out.display(),
                started.elapsed().as_secs_f64()
            );
            for path in &written {
                println!("  {}", path.display());
            }
        }
    }
    Ok(())
}
