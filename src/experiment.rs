//! The main job. For now: an open-loop run of the packaged robot FMU through the
//! importer, with voltage steps that drive it straight, turn it and hit the current limit.

use std::path::Path;

use anyhow::{Context, Result, anyhow};

use crate::importer::Fmu;
use crate::package::fmu_path;
use crate::plot::{Figure, Series, line_plot};

/// The voltage schedule of the open-loop demo: (from time, u_R, u_L).
pub const OPEN_LOOP_SCHEDULE: &[(f64, f64, f64)] = &[
    (0.0, 2.0, 2.0),
    (1.0, 2.4, 2.0),
    (2.5, 4.0, 4.0),
    (3.5, 1.6, 2.2),
    (5.0, 0.0, 0.0),
];

pub fn voltages_at(t: f64) -> (f64, f64) {
    let mut u = (0.0, 0.0);
    for &(from, ur, ul) in OPEN_LOOP_SCHEDULE {
        if t + 1e-12 >= from {
            u = (ur, ul);
        }
    }
    u
}

pub const RECORDED: &[&str] = &[
    "x",
    "y",
    "phi",
    "v",
    "omega",
    "omega_R",
    "omega_L",
    "i_R",
    "i_L",
    "u_R_applied",
    "u_L_applied",
];

/// Runs the robot for 6 s at 1 ms and returns the rows (t, then `RECORDED`).
pub fn run_open_loop(fmu: &Fmu) -> Result<Vec<Vec<f64>>> {
    let h = 1e-3;
    let n = 6000;
    let mut robot = fmu.instantiate("robot", false).map_err(|e| anyhow!(e))?;
    let inputs = [
        fmu.vr("u_R").map_err(|e| anyhow!(e))?,
        fmu.vr("u_L").map_err(|e| anyhow!(e))?,
    ];
    let outputs: Vec<u32> = RECORDED
        .iter()
        .map(|n| fmu.vr(n))
        .collect::<Result<_, _>>()
        .map_err(|e| anyhow!(e))?;
    robot.setup_experiment(0.0, Some(n as f64 * h))?;
    robot.enter_initialization_mode()?;
    robot.exit_initialization_mode()?;
    let mut rows = Vec::with_capacity(n + 1);
    for k in 0..=n {
        let t = k as f64 * h;
        let (ur, ul) = voltages_at(t);
        robot.set_real(&inputs, &[ur, ul])?;
        let mut row = vec![t];
        row.extend(robot.get_real(&outputs)?);
        rows.push(row);
        if k < n {
            robot.do_step(t, h)?;
        }
    }
    robot.terminate()?;
    Ok(rows)
}

pub fn write_csv(path: &Path, header: &[&str], rows: &[Vec<f64>]) -> Result<()> {
    let mut w =
        csv::Writer::from_path(path).with_context(|| format!("creating {}", path.display()))?;
    w.write_record(header)?;
    for row in rows {
        w.write_record(row.iter().map(|v| format!("{v}")))?;
    }
    w.flush()?;
    Ok(())
}

pub fn open_loop(out: &Path) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let fmu = Fmu::open(&fmu_path("DiffDriveRobot")).map_err(|e| anyhow!(e))?;
    let rows = run_open_loop(&fmu)?;
    let mut header = vec!["t"];
    header.extend_from_slice(RECORDED);
    let csv_path = out.join("open_loop.csv");
    write_csv(&csv_path, &header, &rows)?;
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let series = |x: &str, y: &str, label: &'static str| Series {
        label,
        points: rows.iter().map(|r| (r[col(x)], r[col(y)])).collect(),
    };
    line_plot(
        &out.join("open_loop_path.png"),
        &Figure {
            title: "Open loop: path of the robot",
            x_label: "x [m]",
            y_label: "y [m]",
            series: vec![series("x", "y", "robot")],
            equal_axes: true,
        },
    )?;
    line_plot(
        &out.join("open_loop_currents.png"),
        &Figure {
            title: "Open loop: armature currents",
            x_label: "t [s]",
            y_label: "i [A]",
            series: vec![series("t", "i_R", "i_R"), series("t", "i_L", "i_L")],
            equal_axes: false,
        },
    )?;
    line_plot(
        &out.join("open_loop_velocities.png"),
        &Figure {
            title: "Open loop: velocities",
            x_label: "t [s]",
            y_label: "v [m/s], omega [rad/s]",
            series: vec![series("t", "v", "v"), series("t", "omega", "omega")],
            equal_axes: false,
        },
    )?;
    let last = rows.last().unwrap();
    println!(
        "open-loop demo: 6 s at 1 ms; final x = {:.4} m, y = {:.4} m, phi = {:.4} rad; wrote {}",
        last[col("x")],
        last[col("y")],
        last[col("phi")],
        out.display()
    );
    Ok(())
}
