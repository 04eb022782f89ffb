//! `diffdrive train`: generate the training data (Fig. 5) and train the inverse model
//! (eqs. 23-24, Fig. 6); each step alone or both in one go.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};
use clap::{Args, Command, FromArgMatches, Subcommand};

use crate::cli;
use crate::training::dataset::Dataset;
use crate::training::generate::{self, GenerateOptions};
use crate::training::train::{self, Fit, FitOptions};

/// Where the trained weights go by default: the InverseNeuralController's resources,
/// which the packager ships in the FMU.
pub fn default_weights() -> PathBuf {
    crate::package::workspace_root()
        .join("fmu")
        .join("inverse_neural_controller")
        .join("resources")
        .join("weights.json")
}

/// Where `diffdrive train` keeps the dataset it generates.
pub fn default_dataset() -> PathBuf {
    crate::package::target_dir()
        .join("train")
        .join("wheel_drive.csv")
}

#[derive(Args, Debug)]
#[command(
    args_conflicts_with_subcommands = true,
    after_help = crate::training::dataset::FORMAT_HELP
)]
pub struct TrainArgs {
    #[command(subcommand)]
    pub step: Option<TrainStep>,
    #[command(flatten)]
    pub generate: GenerateArgs,
    #[command(flatten)]
    pub fit: FitArgs,
    /// The weights file to write [default: fmu/inverse_neural_controller/resources/weights.json].
    #[arg(long, short)]
    pub out: Option<PathBuf>,
    /// Where to keep the generated dataset [default: target/train/wheel_drive.csv].
    #[arg(long)]
    pub data_out: Option<PathBuf>,
}

#[derive(Subcommand, Debug)]
pub enum TrainStep {
    /// Drive WheelDrive.fmu with random voltage steps and write the sampled log (Fig. 5).
    #[command(after_help = crate::training::dataset::FORMAT_HELP)]
    Generate {
        /// The dataset (CSV) to write.
        #[arg(long, short)]
        out: PathBuf,
        #[command(flatten)]
        opts: GenerateArgs,
    },
    /// Train the inverse model (23) by Levenberg-Marquardt on a dataset (simulated or logged
    /// on a real robot) and write the weights file.
    #[command(after_help = crate::training::dataset::FORMAT_HELP)]
    Fit {
        /// The dataset (CSV, format below).
        #[arg(long)]
        data: PathBuf,
        /// The weights file to write [default: fmu/inverse_neural_controller/resources/weights.json].
        #[arg(long, short)]
        out: Option<PathBuf>,
        #[command(flatten)]
        opts: FitArgs,
    },
}

/// The excitation of the wheel.
#[derive(Args, Debug, Clone)]
pub struct GenerateArgs {
    /// Lowest voltage step [V] (Table 3: 0).
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = cli::finite)]
    pub u_min: f64,
    /// Highest voltage step [V] (Table 3: 4).
    #[arg(long, default_value_t = 4.0, allow_negative_numbers = true, value_parser = cli::finite)]
    pub u_max: f64,
    /// Shortest hold of a voltage step [s].
    #[arg(long, default_value_t = 0.05, allow_negative_numbers = true, value_parser = cli::positive)]
    pub hold_min: f64,
    /// Longest hold of a voltage step [s].
    #[arg(long, default_value_t = 0.5, allow_negative_numbers = true, value_parser = cli::positive)]
    pub hold_max: f64,
    /// Length of the run [s]; duration / dt is at most 1e7 samples.
    #[arg(long, default_value_t = 60.0, allow_negative_numbers = true, value_parser = cli::positive)]
    pub duration: f64,
    /// Sample period dt_INN [s].
    #[arg(long, default_value_t = 0.005, allow_negative_numbers = true, value_parser = cli::positive)]
    pub dt: f64,
    /// Seed of the random steps.
    #[arg(long, default_value_t = 1)]
    pub data_seed: u64,
    /// The wheel FMU [default: target/fmu/WheelDrive.fmu].
    #[arg(long)]
    pub fmu: Option<PathBuf>,
    /// The driver's current limit I_max for the run [A] [default: the FMU's, Table 3's 1 A].
    #[arg(long, allow_negative_numbers = true, value_parser = cli::positive)]
    pub i_max: Option<f64>,
    /// A constant disturbance torque on the wheel [N.m] (positive brakes): the data of a
    /// loaded wheel, to train a model for that wheel alone.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true, value_parser = cli::finite)]
    pub tau_z: f64,
}

/// The options as the command line gives them when it names none.
fn command_line_defaults<T: Args + FromArgMatches>() -> T {
    let matches = T::augment_args(Command::new("train"))
        .try_get_matches_from(["train"])
        .expect("every option has a default");
    T::from_arg_matches(&matches).expect("the defaults parse")
}

/// The defaults of `diffdrive train generate`.
impl Default for GenerateArgs {
    fn default() -> Self {
        command_line_defaults()
    }
}

/// The defaults of `diffdrive train fit`.
impl Default for FitArgs {
    fn default() -> Self {
        command_line_defaults()
    }
}

impl GenerateArgs {
    /// The samples the run takes: duration / dt.
    fn samples(&self) -> f64 {
        (self.duration / self.dt).round()
    }

    fn options(&self) -> GenerateOptions {
        GenerateOptions {
            fmu: self.fmu.clone().unwrap_or_else(generate::default_fmu),
            u_min: self.u_min,
            u_max: self.u_max,
            hold_min: self.hold_min,
            hold_max: self.hold_max,
            duration: self.duration,
            dt: self.dt,
            seed: self.data_seed,
            i_max: self.i_max,
            tau_z: self.tau_z,
        }
    }
}

/// The network and its training.
#[derive(Args, Debug, Clone)]
pub struct FitArgs {
    /// Neurons per hidden layer, comma-separated (8: the 5-8-1 network; 10,6: two layers).
    /// The Levenberg-Marquardt matrices of the network and the data may take at most 4 GB.
    #[arg(long, value_delimiter = ',', default_value = "8", allow_negative_numbers = true, value_parser = cli::at_least_one)]
    pub hidden: Vec<usize>,
    /// Most Levenberg-Marquardt iterations.
    #[arg(long, default_value_t = 1000, allow_negative_numbers = true, value_parser = cli::at_least_one)]
    pub max_iterations: usize,
    /// Seed of the initial weights.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Fractions of the contiguous training, validation and test blocks (Fig. 6).
    #[arg(long, value_delimiter = ',', default_value = "0.7,0.15,0.15", allow_negative_numbers = true, value_parser = cli::positive)]
    pub split: Vec<f64>,
    /// Stop after this many iterations without a validation improvement.
    #[arg(long, default_value_t = 6, allow_negative_numbers = true, value_parser = cli::at_least_one)]
    pub patience: usize,
    /// Also write the scaled data, the initial weights and the trace of the fit (JSON) for
    /// benches/train_vs_scipy.py.
    #[arg(long)]
    pub export_initial: Option<PathBuf>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

impl FitArgs {
    fn options(&self) -> Result<FitOptions> {
        let split: [f64; 3] = self
            .split
            .as_slice()
            .try_into()
            .map_err(|_| anyhow!("--split takes three fractions, e.g. 0.7,0.15,0.15"))?;
        Ok(FitOptions {
            hidden: self.hidden.clone(),
            max_iterations: self.max_iterations,
            seed: self.seed,
            split,
            patience: self.patience,
            progress: !self.quiet,
        })
    }
}

/// What `diffdrive train generate --out OUT` with `opts` does, without its message:
/// generates the dataset, writes it to `out` and returns it.
pub fn generate_dataset(opts: &GenerateArgs, out: &Path) -> Result<Dataset> {
    let name = out
        .file_name()
        .map_or("dataset.csv".into(), |n| n.to_string_lossy().into_owned());
    let data = generate::generate(&opts.options(), &name).map_err(|e| anyhow!(e))?;
    generate::write(&data, out).map_err(|e| anyhow!(e))?;
    Ok(data)
}

fn generate_to(opts: &GenerateArgs, out: &Path) -> Result<Dataset> {
    let data = generate_dataset(opts, out)?;
    println!(
        "wrote {} ({} rows, {} s at dt = {} s)",
        out.display(),
        data.len(),
        opts.duration,
        data.dt
    );
    Ok(data)
}

/// What `diffdrive train fit` with `opts` does to `data`, without its messages (and
/// without `--export-initial`): trains the inverse model, writes the weights file `out`
/// and returns the fit.
pub fn fit_weights(data: &Dataset, opts: &FitArgs, out: &Path) -> Result<Fit> {
    let fit = train::fit(data, &opts.options()?).map_err(|e| anyhow!(e))?;
    let json = fit.weights_file().to_json().map_err(|e| anyhow!(e))?;
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    crate::output::write_text(out, &json)?;
    Ok(fit)
}

fn fit_to(data: &Dataset, opts: &FitArgs, out: &Path) -> Result<()> {
    let fit = fit_weights(data, opts, out)?;
    println!("{}", fit.report());
    println!("wrote {}", out.display());
    if let Some(path) = &opts.export_initial {
        let text = serde_json::to_string(&fit.export())?;
        crate::output::write_text(path, &text)?;
        println!("wrote {}", path.display());
    }
    Ok(())
}

/// Runs `diffdrive train`.
pub fn run(args: TrainArgs) -> Result<()> {
    match args.step {
        Some(TrainStep::Generate { out, opts }) => {
            generate_to(&opts, &out)?;
        }
        Some(TrainStep::Fit { data, out, opts }) => {
            let data = Dataset::load(&data)?;
            fit_to(&data, &opts, &out.unwrap_or_else(default_weights))?;
        }
        None => {
            // The network must fit in memory for the data about to be generated: say so
            // before generating it.
            let rows = args.generate.samples().min(usize::MAX as f64) as usize;
            let split = args.fit.options()?.split;
            train::check_size(&args.fit.hidden, (split[0] * rows as f64) as usize)
                .map_err(|e| anyhow!(e))?;
            let data_out = args.data_out.unwrap_or_else(default_dataset);
            let data = generate_to(&args.generate, &data_out)?;
            fit_to(&data, &args.fit, &args.out.unwrap_or_else(default_weights))?;
        }
    }
    Ok(())
}
