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
        Cmd::Experiment { out } => {
            diffdrive::package::package(false)?;
            diffdrive::experiment::open_loop(&out)?;
        }
    }
    Ok(())
}
