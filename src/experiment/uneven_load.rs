//! The uneven load of the Conclusions: a disturbance torque on one wheel, the PI loops and
//! the shared neural model against a neural model per wheel trained on its own data.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use super::comparison::{Controller, LoopSummary, run_loop, summarize_loop};
use super::report::{fmt_num, fmt_short, markdown_table, opt};
use super::signals::Columns;
use crate::output::Recording;
use crate::output::{write_table, write_text};
use crate::package::{fmu_path, ssp_dir};
use crate::ssp::write::bind_weights_file;
use crate::training::cli::{self, FitArgs, GenerateArgs};
use crate::training::dataset::Dataset;

/// The data of `train generate` (Fig. 5, its defaults) on WheelDrive.fmu loaded by a
/// disturbance torque `tau_z`, written in the dataset format `train fit` reads.
pub fn generate_loaded_wheel_data(tau_z: f64, seed: u64, path: &Path) -> Result<()> {
    let opts = GenerateArgs {
        tau_z,
        data_seed: seed,
        ..GenerateArgs::default()
    };
    cli::generate_dataset(&opts, path)?;
    Ok(())
}

/// Trains the inverse model on the dataset file `data` as `train fit` does (its
/// defaults, no progress bar) and writes the weights file `weights`.
fn fit_weights(data: &Path, weights: &Path) -> Result<()> {
    let opts = FitArgs {
        quiet: true,
        ..FitArgs::default()
    };
    let data = Dataset::load(data)?;
    cli::fit_weights(&data, &opts, weights)?;
    Ok(())
}

/// The uneven-load system with one model per wheel, each trained on its own wheel's data
/// (the right wheel loaded by the robot's tau_zR, the left by tau_zL); the data and the
/// weights go to `out`. Returns the recording.
fn run_per_wheel_models(out: &Path, tau: (f64, f64)) -> Result<Recording> {
    let out = std::path::absolute(out).with_context(|| format!("resolving {}", out.display()))?;
    let mut weights = Vec::new();
    for (wheel, tau_z) in [("R", tau.0), ("L", tau.1)] {
        let data = out.join(format!("uneven_wheel_{wheel}_data.csv"));
        generate_loaded_wheel_data(tau_z, 1, &data)?;
        let w = out.join(format!("uneven_wheel_{wheel}_weights.json"));
        fit_weights(&data, &w)?;
        weights.push(w);
    }
    let src = crate::package::workspace_root()
        .join("systems")
        .join("uneven_neural_shared")
        .join("SystemStructure.ssd");
    let ssd =
        std::fs::read_to_string(&src).with_context(|| format!("reading {}", src.display()))?;
    let ssd = bind_weights_file(&ssd, "nn_R", &weights[0])?;
    let ssd = bind_weights_file(&ssd, "nn_L", &weights[1])?;
    let dir = tempfile::Builder::new()
        .prefix("diffdrive-uneven-")
        .tempdir()
        .context("creating a temporary directory for the per-wheel system")?;
    let res = dir.path().join("resources");
    std::fs::create_dir(&res).with_context(|| format!("creating {}", res.display()))?;
    for name in [
        "DiffDriveRobot",
        "LineReference",
        "PostureNavigator",
        "InverseNeuralController",
    ] {
        let from = fmu_path(name);
        std::fs::copy(&from, res.join(format!("{name}.fmu")))
            .with_context(|| format!("copying {}", from.display()))?;
    }
    crate::package::copy_shared_parameters(dir.path())?;
    let path = dir.path().join("SystemStructure.ssd");
    write_text(&path, &ssd)?;
    run_loop(&path, Controller::Neural)
}

/// The uneven load: a disturbance torque on the right wheel, PI against the shared neural
/// model. Writes `uneven_load.md`/`.csv` and prints the table.
pub fn uneven_load(out: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let runs = [
        ("PI", "uneven_pi", Controller::Pi),
        (
            "neural, shared model",
            "uneven_neural_shared",
            Controller::Neural,
        ),
    ];
    let mut rows = Vec::new();
    let mut tau = (f64::NAN, f64::NAN);
    let row = |label: &str, system: &str, s: &LoopSummary| {
        vec![
            label.to_string(),
            system.to_string(),
            fmt_num(s.final_position_error),
            fmt_num(s.final_heading_error),
            opt(s.rho_5),
            opt(s.rho_10),
            opt(s.settle_1mm),
            fmt_num(s.peak_i.0),
            fmt_num(s.peak_i.1),
        ]
    };
    for (label, system, ctrl) in runs {
        let rec = run_loop(&ssp_dir().join(format!("{system}.ssp")), ctrl)?;
        let c = Columns::new(&rec, system);
        tau = (c.first("robot.tau_zR")?, c.first("robot.tau_zL")?);
        let s = summarize_loop(&rec, ctrl, system)?;
        rows.push(row(label, &format!("{system}.ssp"), &s));
    }
    let per_wheel = run_per_wheel_models(out, tau)?;
    let s = summarize_loop(&per_wheel, Controller::Neural, "the per-wheel system")?;
    rows.push(row(
        "neural, one model per wheel",
        "uneven_neural_shared + nn_R/nn_L.weights_file",
        &s,
    ));
    let (tau_r, tau_l) = tau;
    let header = [
        "velocity loops",
        "system",
        "final position error [m]",
        "final heading error [rad]",
        "rho at 5 s [m]",
        "rho at 10 s [m]",
        "rho < 1 mm after the stop [s]",
        "peak |i_R| [A]",
        "peak |i_L| [A]",
    ];
    let table = markdown_table(&header, &rows);
    let md = format!(
        "# Uneven load\n\nThe Section 5 experiment with a disturbance torque on one wheel \
         (the paper's Conclusions): tau_zR = {} N.m, tau_zL = {} N.m, bound in \
         `systems/uneven_*/SystemStructure.ssd`. 10 s at a 1 ms communication step through \
         the co-simulation master.\n\n{table}\n\
         The per-wheel models: the experiment generates the Fig. 5 data (random steps \
         0 .. 4 V, held 0.05 .. 0.5 s, 5 ms, 60 s, seed 1) on WheelDrive.fmu with each \
         wheel's own torque (`diffdrive train generate --tau-z`; \
         `uneven_wheel_R_data.csv`, `uneven_wheel_L_data.csv`), fits each with \
         `diffdrive train fit` (defaults) into `uneven_wheel_R_weights.json` / \
         `uneven_wheel_L_weights.json`, and binds them to nn_R.weights_file and \
         nn_L.weights_file.\n",
        fmt_short(tau_r),
        fmt_short(tau_l)
    );
    let md_path = out.join("uneven_load.md");
    write_text(&md_path, &md)?;
    let csv_path = out.join("uneven_load.csv");
    write_table(&csv_path, &header, &rows)?;
    println!(
        "\nuneven load (tau_zR = {} N.m, tau_zL = {} N.m):\n\n{table}",
        fmt_short(tau_r),
        fmt_short(tau_l)
    );
    let mut written = vec![md_path, csv_path];
    for wheel in ["R", "L"] {
        written.push(out.join(format!("uneven_wheel_{wheel}_data.csv")));
        written.push(out.join(format!("uneven_wheel_{wheel}_weights.json")));
    }
    Ok(written)
}
