//! The PI loop of Section 5 through the master, the single-wheel PI step against the
//! pole-placement design, and the job that writes their CSV, figures and metrics.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};

use super::figures::{write_pi_loop_figures, write_step_figure};
use super::pi_metrics::pi_loop_metrics;
use super::report::{fmt_num, fmt_short, metrics_markdown, value_text, write_metrics_csv};
use super::signals::{
    Columns, StepMetrics, pi_closed_loop, poles_only_overshoot, step_metrics, tf2_step_response,
};
use crate::master::{Options, Simulation};
use crate::output::Recording;
use crate::output::{real_cell, write_csv, write_table, write_text};
use crate::package::{fmu_path, ssp_dir};
use crate::ssp::ParamValue;
use crate::ssp::write::{ComponentSpec, ConnectionSpec, SystemSpec, system_ssd};
use crate::sweep::metrics::{Rule, Side, measure_figures};

/// The time-varying variables of the PI loop that go into `pi_loop.csv`.
pub const PI_LOOP_SIGNALS: &[&str] = &[
    "robot.x",
    "robot.y",
    "robot.phi",
    "robot.v",
    "robot.omega",
    "robot.omega_R",
    "robot.omega_L",
    "robot.i_R",
    "robot.i_L",
    "robot.u_R",
    "robot.u_L",
    "robot.u_R_applied",
    "robot.u_L_applied",
    "reference.x_ref",
    "reference.y_ref",
    "reference.phi_ref",
    "navigator.v_ref",
    "navigator.omega_ref",
    "navigator.omega_Rref",
    "navigator.omega_Lref",
    "navigator.rho",
    "navigator.alpha",
    "navigator.beta",
    "pi_R.u",
    "pi_L.u",
];

/// The parameters (and calculated parameters) the metrics use; constant, so they go into
/// `pi_loop_parameters.csv` rather than into every row.
pub const PI_LOOP_PARAMETERS: &[&str] = &[
    "robot.d",
    "robot.I_max",
    "robot.U_min",
    "robot.U_max",
    "reference.speed",
    "reference.duration",
    "reference.heading",
    "navigator.k_rho",
    "navigator.k_alpha",
    "navigator.k_beta",
    "navigator.nav_offset",
    "navigator.v_max",
    "navigator.omega_max",
    "navigator.Ts",
    "pi_R.Ts",
    "pi_R.r0",
    "pi_R.r_1",
    "pi_R.q0",
    "pi_R.q1",
    "pi_R.Z",
    "pi_R.T1",
    "pi_R.T2",
    "pi_R.pole_re",
    "pi_R.pole_im",
    "pi_R.U_min",
    "pi_R.U_max",
    "pi_L.r0",
    "pi_L.r_1",
    "pi_L.q0",
    "pi_L.q1",
    "pi_L.U_min",
    "pi_L.U_max",
];

/// Table 2 and eq. (36) as published.
pub const TABLE2_R0: f64 = 0.1598;
pub const TABLE2_R_1: f64 = 2.9529;
pub const TABLE2_TS: f64 = 0.002;
pub const EQ36_Z: f64 = 21.23;
pub const EQ36_T1: f64 = 2.3216e-5;
pub const EQ36_T2: f64 = 0.1394;

/// Runs the PI loop system (10 s at 1 ms) recording the signals and the parameters.
pub fn run_pi_loop(ssp: &Path) -> Result<Recording> {
    let record = PI_LOOP_SIGNALS
        .iter()
        .chain(PI_LOOP_PARAMETERS)
        .map(|s| s.to_string())
        .collect();
    let options = Options {
        record: Some(record),
        ..Options::default()
    };
    let mut sim =
        Simulation::load(ssp, options).with_context(|| format!("loading {}", ssp.display()))?;
    sim.run_in_memory()
        .with_context(|| format!("running {}", ssp.display()))
}

/// The single-wheel loop: `WheelDrive` and `PiWheelController` with `pi.u -> wheel.u`,
/// `wheel.omega -> pi.omega`, and a step of `omega_ref` bound as a value; run for
/// `stop` s at communication step `step`.
pub fn run_wheel_step(omega_ref: f64, stop: f64, step: f64) -> Result<Recording> {
    let dir = tempfile::Builder::new()
        .prefix("diffdrive-step-")
        .tempdir()
        .context("creating a temporary directory for the step-response system")?;
    let res = dir.path().join("resources");
    std::fs::create_dir(&res).with_context(|| format!("creating {}", res.display()))?;
    for name in ["WheelDrive", "PiWheelController"] {
        let from = fmu_path(name);
        let to = res.join(format!("{name}.fmu"));
        std::fs::copy(&from, &to)
            .with_context(|| format!("copying {} to {}", from.display(), to.display()))?;
    }
    let wheel = [("tau_z", ParamValue::Real(0.0))];
    let pi = [("omega_ref", ParamValue::Real(omega_ref))];
    let ssd = system_ssd(&SystemSpec {
        name: "PiStep",
        comment: "One wheel under its PI controller: a step of omega_ref from rest.",
        components: &[
            ComponentSpec {
                name: "wheel",
                source: "resources/WheelDrive.fmu",
                parameters: &wheel,
            },
            ComponentSpec {
                name: "pi",
                source: "resources/PiWheelController.fmu",
                parameters: &pi,
            },
        ],
        connections: &[
            ConnectionSpec {
                from: ("pi", "u"),
                to: ("wheel", "u"),
            },
            ConnectionSpec {
                from: ("wheel", "omega"),
                to: ("pi", "omega"),
            },
        ],
        stop_time: stop,
    })?;
    let path = dir.path().join("SystemStructure.ssd");
    write_text(&path, &ssd)?;
    let record = [
        "wheel.omega",
        "wheel.i",
        "wheel.u_applied",
        "pi.u",
        "pi.omega_ref",
        "pi.r0",
        "pi.r_1",
        "pi.Z",
        "pi.T2",
        "pi.pole_re",
        "pi.pole_im",
        "pi.U_min",
        "pi.U_max",
        "wheel.I_max",
    ]
    .map(String::from)
    .to_vec();
    let options = Options {
        stop_time: Some(stop),
        step: Some(step),
        record: Some(record),
        ..Options::default()
    };
    let mut sim = Simulation::load(&path, options)
        .with_context(|| format!("loading the step-response system {}", path.display()))?;
    sim.run_in_memory()
        .with_context(|| format!("running the step-response system {}", path.display()))
}

/// The step response of the discrete loop (FMUs) and of the continuous design.
pub struct StepComparison {
    pub omega_ref: f64,
    pub measured: StepMetrics,
    pub predicted: StepMetrics,
    pub poles_only_overshoot: f64,
    /// The design's closed-loop poles re +- j im.
    pub poles: (f64, f64),
    /// (t, omega) of the FMUs, (t, omega_ref * y) of the design.
    pub measured_curve: Vec<(f64, f64)>,
    pub predicted_curve: Vec<(f64, f64)>,
    pub voltage: Vec<(f64, f64)>,
    pub u_bounds: (f64, f64),
    /// Seconds the PI output spent at a voltage bound.
    pub u_bounds_hit: f64,
    pub peak_current: f64,
    pub i_max: f64,
}

pub fn wheel_step_comparison(omega_ref: f64) -> Result<(StepComparison, Recording)> {
    let (stop, step) = (1.0, 1e-4);
    let rec = run_wheel_step(omega_ref, stop, step)?;
    let c = Columns::new(&rec, "the step-response run");
    let t = c.get("time")?;
    let omega = c.get("wheel.omega")?;
    let measured = step_metrics(&t, &omega, 0.0, omega_ref, 0.02);
    let (z, t2, r0, r_1) = (
        c.first("pi.Z")?,
        c.first("pi.T2")?,
        c.first("pi.r0")?,
        c.first("pi.r_1")?,
    );
    let (num, den) = pi_closed_loop(z, t2, r0, r_1);
    let (tp, yp) = tf2_step_response(num, den, 1e-5, stop);
    let predicted = step_metrics(&tp, &yp, 0.0, 1.0, 0.02);
    let u = c.get("pi.u")?;
    let (u_min, u_max) = (c.first("pi.U_min")?, c.first("pi.U_max")?);
    let [u_bounds_hit, peak_current] = measure_figures(
        &rec,
        &[
            Rule::AtBounds {
                u: &["pi.u"],
                lo: "pi.U_min",
                hi: "pi.U_max",
                side: Side::Either,
            },
            Rule::PeakAbs(&["wheel.i"]),
        ],
        0.0,
    )
    .context("the step-response run")?[..] else {
        unreachable!("one figure per rule")
    };
    if u_bounds_hit > 0.0 {
        eprintln!(
            "warning: the PI output reached a voltage bound in the step to {omega_ref} rad/s; \
             the response is not the linear one"
        );
    }
    let (pole_re, pole_im) = (c.first("pi.pole_re")?, c.first("pi.pole_im")?);
    let comparison = StepComparison {
        omega_ref,
        measured,
        predicted,
        poles_only_overshoot: poles_only_overshoot(pole_re, pole_im),
        poles: (pole_re, pole_im),
        measured_curve: t.iter().copied().zip(omega.iter().copied()).collect(),
        predicted_curve: tp
            .iter()
            .zip(&yp)
            .step_by(10)
            .map(|(&t, &y)| (t, omega_ref * y))
            .collect(),
        voltage: t.iter().copied().zip(u.iter().copied()).collect(),
        u_bounds: (u_min, u_max),
        u_bounds_hit,
        peak_current,
        i_max: c.first("wheel.I_max")?,
    };
    Ok((comparison, rec))
}

/// Writes `pi_loop.csv` (signals and the navigated point) and `pi_loop_parameters.csv`.
fn write_pi_loop_csv(out: &Path, rec: &Recording) -> Result<Vec<PathBuf>> {
    let c = Columns::new(rec, "the PI-loop run");
    let mut names: Vec<String> = vec!["time".into()];
    names.extend(PI_LOOP_SIGNALS.iter().map(|s| s.to_string()));
    let mut cols: Vec<Vec<f64>> = names.iter().map(|n| c.get(n)).collect::<Result<_>>()?;
    let (x, y, phi) = (c.get("robot.x")?, c.get("robot.y")?, c.get("robot.phi")?);
    let a = c.first("navigator.nav_offset")?;
    cols.push(x.iter().zip(&phi).map(|(x, p)| x + a * p.cos()).collect());
    cols.push(y.iter().zip(&phi).map(|(y, p)| y + a * p.sin()).collect());
    names.push("midpoint.x".into());
    names.push("midpoint.y".into());
    let rows: Vec<Vec<f64>> = (0..rec.rows.len())
        .map(|k| cols.iter().map(|col| col[k]).collect())
        .collect();
    let header: Vec<&str> = names.iter().map(String::as_str).collect();
    let data = out.join("pi_loop.csv");
    write_csv(&data, &header, &rows)?;
    let params = out.join("pi_loop_parameters.csv");
    let rows = PI_LOOP_PARAMETERS
        .iter()
        .map(|name| Ok([name.to_string(), real_cell(c.first(name)?)]))
        .collect::<Result<Vec<_>>>()?;
    write_table(&params, &["variable", "value"], rows)?;
    Ok(vec![data, params])
}

/// The paper's experiment with the PI loops: run, CSV, figures, metrics; prints the table
/// and a summary. Returns the files written.
pub fn paper_experiment(out: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let ssp = ssp_dir().join("pi_loop.ssp");
    if !ssp.is_file() {
        bail!(
            "{}: not found; run `diffdrive package` first",
            ssp.display()
        );
    }
    let started = Instant::now();
    let rec = run_pi_loop(&ssp)?;
    let run_time = started.elapsed().as_secs_f64();
    let simulated =
        fmt_short(rec.rows.last().map_or(0.0, |r| r[0]) - rec.rows.first().map_or(0.0, |r| r[0]));
    let mut written = write_pi_loop_csv(out, &rec)?;
    written.extend(write_pi_loop_figures(out, &rec)?);

    let (step, step_rec) = wheel_step_comparison(10.0)?;
    let step_csv = out.join("pi_step.csv");
    let header: Vec<&str> = step_rec.header.iter().map(String::as_str).collect();
    let keep: Vec<usize> = header
        .iter()
        .enumerate()
        .filter(|(_, h)| {
            [
                "time",
                "wheel.omega",
                "wheel.i",
                "wheel.u_applied",
                "pi.u",
                "pi.omega_ref",
            ]
            .contains(h)
        })
        .map(|(k, _)| k)
        .collect();
    let rows: Vec<Vec<f64>> = step_rec
        .rows
        .iter()
        .map(|r| keep.iter().map(|&k| r[k]).collect())
        .collect();
    let kept: Vec<&str> = keep.iter().map(|&k| header[k]).collect();
    write_csv(&step_csv, &kept, &rows)?;
    written.push(step_csv);
    written.push(write_step_figure(out, &step)?);

    let metrics = pi_loop_metrics(&rec, &step)?;
    let table = metrics_markdown(&metrics);
    let md = format!(
        "# Metrics: the paper's experiment with the PI velocity loops\n\n\
         Section 5 of the paper: the robot starts at [0.5 0 pi] at rest; the reference moves \
         from the origin along heading pi/4 at 0.5 m/s and stops after 3 s; navigation \
         k_rho = 2, k_alpha = 5, k_beta = -1 at 10 ms; PI wheel loops at 2 ms. Run through the \
         co-simulation master on `target/ssp/pi_loop.ssp`, 10 s at a 1 ms communication step \
         ({} points). The navigated point is the axle midpoint. Written by \
         `cargo run --release -- experiment`.\n\n{table}",
        rec.rows.len()
    );
    let md_path = out.join("metrics.md");
    write_text(&md_path, &md)?;
    let csv_path = out.join("metrics.csv");
    write_metrics_csv(&csv_path, &metrics)?;
    written.push(md_path);
    written.push(csv_path);

    println!();
    println!("{table}");
    let c = Columns::new(&rec, "the PI-loop run");
    let predicted_rho = c.first("reference.speed")? / c.first("navigator.k_rho")?;
    let find = |q: &str| metrics.iter().find(|m| m.quantity.starts_with(q));
    let show = |q: &str| find(q).map(value_text).unwrap_or_default();
    println!(
        "PI loop (paper Section 5): {simulated} s through the master in {run_time:.2} s; final \
         position error of the axle midpoint {} m, heading error {} rad; mean rho while following \
         the line {} m (v/k_rho = {} m); settled (rho < 1 mm) {} s after the reference stops; \
         peak currents {} / {} A.",
        show("position error"),
        show("heading error"),
        show("mean rho"),
        fmt_num(predicted_rho),
        show("settling after"),
        show("peak |i_R|"),
        show("peak |i_L|"),
    );
    println!(
        "wheel PI step to {} rad/s: overshoot {} % (design {} %), 2 % settling {} s (design {} s); \
         gains r0 = {}, r_-1 = {} (Table 2: 0.1598, 2.9529).",
        fmt_num(step.omega_ref),
        fmt_num(step.measured.overshoot_percent),
        fmt_num(step.predicted.overshoot_percent),
        step.measured
            .settling_time
            .map(fmt_num)
            .unwrap_or("-".into()),
        step.predicted
            .settling_time
            .map(fmt_num)
            .unwrap_or("-".into()),
        show("r0"),
        show("r_-1"),
    );
    Ok(written)
}
