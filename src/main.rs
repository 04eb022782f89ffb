//! `diffdrive`: package the FMUs and run the experiments.

use std::path::PathBuf;

use anyhow::Result;
use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "diffdrive",
    version,
    about = "FMI 2.0 co-simulation units of a differential-drive robot"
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
    },
    /// Run an SSP 1.0 system of FMI 2.0 co-simulation FMUs and write the recorded variables to CSV.
    Simulate {
        /// The system: an .ssp archive (or a SystemStructure.ssd beside its resources/).
        system: PathBuf,
        /// Stop time [s]; default: the system's DefaultExperiment.
        #[arg(long)]
        stop: Option<f64>,
        /// Communication step [s]; default: the largest step dividing every component's period.
        #[arg(long)]
        step: Option<f64>,
        /// Variables to record, as component.variable, comma-separated; default: every output.
        #[arg(long, value_delimiter = ',')]
        record: Option<Vec<String>>,
        /// Record every n-th communication point.
        #[arg(long, default_value_t = 1)]
        every: usize,
        /// The CSV file to write.
        #[arg(long, short, default_value = "simulation.csv")]
        out: PathBuf,
        /// Print the evaluation order derived from the FMUs' feedthrough.
        #[arg(long)]
        show_order: bool,
    },
    /// Generate training data on WheelDrive.fmu (Fig. 5) and train the inverse neural model
    /// (eqs. 23-24) by Levenberg-Marquardt: `train generate`, `train fit`, or both.
    ///
    /// Without a subcommand: generate the dataset with the options below, train on it and
    /// write the weights into the InverseNeuralController's resources
    /// (fmu/inverse_neural_controller/resources/weights.json, shipped by `package`).
    Train(Box<diffdrive::training::cli::TrainArgs>),
    /// The main job: package the FMUs and run the experiment, writing results/.
    Experiment {
        /// Where the CSV files and plots go.
        #[arg(long, default_value = "results")]
        out: PathBuf,
    },
}

fn main() {
    if let Err(e) = run(Cli::parse()) {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Cmd::Package { debug } => {
            for path in diffdrive::package::package(debug)? {
                println!("{}", path.display());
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
        } => {
            let options = diffdrive::master::Options {
                stop_time: stop,
                step,
                record,
                record_every: every,
                progress: true,
            };
            let loading = std::time::Instant::now();
            let mut sim = diffdrive::master::Simulation::load(&system, options)?;
            let loaded = loading.elapsed().as_secs_f64();
            if show_order {
                for line in sim.plan_text() {
                    println!("{line}");
                }
            }
            let started = std::time::Instant::now();
            let rec = sim.run()?;
            let wall = started.elapsed().as_secs_f64();
            let writing = std::time::Instant::now();
            let header: Vec<&str> = rec.header.iter().map(String::as_str).collect();
            diffdrive::output::write_csv(&out, &header, &rec.rows)?;
            let written = writing.elapsed().as_secs_f64();
            let simulated = sim.stop_time - sim.start_time;
            println!(
                "{}: {simulated} s at h = {} s in {wall:.5} s ({:.0} x real time); wrote {} ({} rows) \
                 in {written:.3} s; loading the system ({} FMUs for {} components) took \
                 {loaded:.3} s",
                system.display(),
                sim.step,
                simulated / wall,
                out.display(),
                rec.rows.len(),
                sim.loaded_fmus(),
                sim.components()
            );
        }
        Cmd::Train(args) => diffdrive::training::cli::run(*args)?,
        Cmd::Experiment { out } => {
            let started = std::time::Instant::now();
            diffdrive::package::package(false)?;
            let packaged = started.elapsed().as_secs_f64();
            let mut written = diffdrive::experiment::open_loop(&out)?;
            written.extend(diffdrive::experiment::paper_experiment(&out)?);
            written.extend(diffdrive::experiment::uneven_load(&out)?);
            written.extend(diffdrive::experiment::neural_comparison(&out)?);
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
