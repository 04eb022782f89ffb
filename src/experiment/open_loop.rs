//! The open-loop demo: the robot FMU through the importer under a voltage schedule.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow};

use crate::importer::Fmu;
use crate::output::write_csv;
use crate::package::fmu_path;
use crate::plot::{Figure, GREEN, Marker, MarkerShape, Panel, RED, Series, line_plot};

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

pub fn open_loop(out: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let path = fmu_path("DiffDriveRobot");
    let fmu = Fmu::open(&path).map_err(|e| anyhow!("{}: {e}", path.display()))?;
    let rows = run_open_loop(&fmu).with_context(|| format!("running {}", path.display()))?;
    let mut header = vec!["t"];
    header.extend_from_slice(RECORDED);
    let csv_path = out.join("open_loop.csv");
    write_csv(&csv_path, &header, &rows)?;
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let series = |x: &str, y: &str, label: &'static str| {
        Series::new(label, rows.iter().map(|r| (r[col(x)], r[col(y)])).collect())
    };
    let t_range = Some((0.0, 6.0));
    let mut written = vec![csv_path];

    let mut p = Panel::new("x [m]", "y [m]");
    p.equal_axes = true;
    p.series.push(series("x", "y", "robot reference point P"));
    let start = (rows[0][col("x")], rows[0][col("y")]);
    p.markers
        .push(Marker::new("start", start, MarkerShape::Square, GREEN));
    let file = out.join("open_loop_path.png");
    line_plot(&file, &Figure::new("Open loop: path of the robot", vec![p]))?;
    written.push(file);

    let mut p = Panel::new("t [s]", "i [A]");
    p.x_range = t_range;
    p.series.push(series("t", "i_R", "i_R"));
    p.series.push(series("t", "i_L", "i_L"));
    let file = out.join("open_loop_currents.png");
    line_plot(&file, &Figure::new("Open loop: armature currents", vec![p]))?;
    written.push(file);

    let mut pv = Panel::new("t [s]", "v [m/s]");
    pv.x_range = t_range;
    pv.series.push(series("t", "v", "v"));
    let mut po = Panel::new("t [s]", "omega [rad/s]");
    po.x_range = t_range;
    po.series.push(series("t", "omega", "omega").color(RED));
    let file = out.join("open_loop_velocities.png");
    line_plot(&file, &Figure::new("Open loop: velocities", vec![pv, po]))?;
    written.push(file);

    let last = rows.last().unwrap();
    println!(
        "open-loop demo: 6 s at 1 ms; final x = {:.4} m, y = {:.4} m, phi = {:.4} rad; wrote {}",
        last[col("x")],
        last[col("y")],
        last[col("phi")],
        out.display()
    );
    Ok(written)
}
