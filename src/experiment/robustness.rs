//! Robustness maps: the PI and the neural velocity loops over a grid of two plant
//! parameters each, run by the sweep engine (one loaded system per thread, fmi2Reset per
//! run). The controllers keep their nominal designs; only the robot changes.
//!
//! A run fails when the navigated point ends more than [`FAIL_DISTANCE`] from the goal
//! or never stays within the settling threshold before the stop time.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};

use super::report::{fmt_short, markdown_table};
use crate::output::{write_table, write_text};
use crate::package::ssp_dir;
use crate::plot::{HeatPanel, heatmaps};
use crate::sweep::spec::{Grid, Names, ParamSpec, Spec};
use crate::sweep::{Study, Table, run_local};

/// The final distance from the goal above which a run counts as failed [m].
pub const FAIL_DISTANCE: f64 = 0.01;
/// The grid of each map, per axis.
pub const GRID: u64 = 20;

/// One swept axis: the robot's variable, its label and range.
#[derive(Clone, Copy, Debug)]
pub struct MapAxis {
    pub variable: &'static str,
    pub label: &'static str,
    pub from: f64,
    pub to: f64,
}

/// One map: x across, y up.
#[derive(Clone, Copy, Debug)]
pub struct Map {
    pub name: &'static str,
    pub title: &'static str,
    pub x: MapAxis,
    pub y: MapAxis,
}

pub const MAPS: [Map; 2] = [
    Map {
        name: "load_mass",
        title: "right wheel's load torque against the robot's mass",
        x: MapAxis {
            variable: "robot.tau_zR",
            label: "tau_zR [N.m]",
            from: 0.0,
            to: 6e-3,
        },
        y: MapAxis {
            variable: "robot.M",
            label: "M [kg]",
            from: 0.25,
            to: 2.5,
        },
    },
    Map {
        name: "friction_voltage",
        title: "viscous friction against the battery voltage",
        x: MapAxis {
            variable: "robot.B_e",
            label: "B_e [N.m.s/rad]",
            from: 0.0,
            to: 3e-3,
        },
        y: MapAxis {
            variable: "robot.U_max",
            label: "U_max [V]",
            from: 0.5,
            to: 6.0,
        },
    },
];

/// The two loops: label, system (the uneven load's, tau_zR = 3 mN.m unless swept).
pub const LOOPS: [(&str, &str); 2] = [("PI", "uneven_pi"), ("neural", "uneven_neural_shared")];

const METRICS: [&str; 7] = [
    "final_position_error",
    "final_heading_error",
    "settling_time",
    "turn_after_stop",
    "peak_current",
    "time_at_voltage_bounds",
    "energy",
];

/// The sweep of one map on one loop.
pub fn map_spec(map: &Map, system: &str, grid: u64) -> Spec {
    let axis = |a: &MapAxis| ParamSpec {
        name: Names::One(a.variable.to_string()),
        grid: Some(Grid {
            from: a.from,
            to: a.to,
            count: grid,
        }),
        values: None,
        uniform: None,
        log_uniform: None,
        normal: None,
    };
    Spec {
        system: ssp_dir()
            .join(format!("{system}.ssp"))
            .to_string_lossy()
            .into_owned(),
        stop: Some(10.0),
        step: Some(1e-3),
        seed: 0,
        samples: 1,
        max_runs: None,
        metrics: Some(METRICS.map(String::from).to_vec()),
        settle_threshold: 0.01,
        parameter_sets: Vec::new(),
        // y outermost: run k is the cell (k / grid, k % grid).
        parameters: vec![axis(&map.y), axis(&map.x)],
        solver: None,
        rtol: None,
        atol: None,
        solver_step: None,
        event_iterations: None,
        dir: PathBuf::new(),
    }
}

/// A metric as `[y][x]` cells.
fn cells(table: &Table, metric: &str, grid: usize) -> Result<Vec<Vec<f64>>> {
    let col = table
        .column(metric)
        .with_context(|| format!("the sweep has no column '{metric}'"))?;
    Ok(col.chunks(grid).map(<[f64]>::to_vec).collect())
}

fn failed(error: f64, settle: f64) -> bool {
    error.is_nan() || error > FAIL_DISTANCE || settle.is_nan()
}

/// How a failed run fails: it circles the goal (more than a full turn after the
/// reference stops: the wheels cannot reverse, so a robot that overshoots its goal
/// orbits it), it ends short of the goal, or it is within reach but not settled.
fn failure_form(error: f64, settle: f64, turn: f64) -> &'static str {
    if !failed(error, settle) {
        ""
    } else if turn > std::f64::consts::TAU {
        "circles the goal"
    } else if error.is_nan() || error > FAIL_DISTANCE {
        "ends short of the goal"
    } else {
        "not settled"
    }
}

/// Where a loop fails, row by row of the map (merged where rows agree).
fn failure_text(map: &Map, xs: &[f64], ys: &[f64], fail: &[Vec<bool>]) -> String {
    let describe = |row: &[bool]| -> String {
        let n = row.iter().filter(|f| **f).count();
        if n == 0 {
            return "holds at every".to_string();
        }
        if n == row.len() {
            return "fails at every".to_string();
        }
        let first = row.iter().position(|f| *f).unwrap();
        let last = row.iter().rposition(|f| *f).unwrap();
        if row[first..=last].iter().all(|f| *f) {
            format!(
                "fails for {} {} .. {}",
                map.x.variable,
                fmt_short(xs[first]),
                fmt_short(xs[last])
            )
        } else {
            format!("fails at {n} of {} values of", row.len())
        }
    };
    let mut text = String::new();
    let mut i = 0;
    while i < ys.len() {
        let what = describe(&fail[i]);
        let mut j = i;
        while j + 1 < ys.len() && describe(&fail[j + 1]) == what {
            j += 1;
        }
        let range = if i == j {
            format!("{} = {}", map.y.variable, fmt_short(ys[i]))
        } else {
            format!(
                "{} {} .. {}",
                map.y.variable,
                fmt_short(ys[i]),
                fmt_short(ys[j])
            )
        };
        let what = if what.ends_with(" of") || what.ends_with("every") {
            format!("{what} {}", map.x.variable)
        } else {
            what
        };
        let _ = writeln!(text, "- {range}: {what}");
        i = j + 1;
    }
    text
}

/// The map's figure: per loop, the final position error (one log scale shared by the
/// loops) and the settling time (one linear scale).
fn map_figure(
    png: &Path,
    map: &Map,
    tables: &[(&str, &str, Table)],
    xs: &[f64],
    ys: &[f64],
    errors: &[Vec<Vec<f64>>],
    settles: &[Vec<Vec<f64>>],
) -> Result<()> {
    let range = |sets: &[Vec<Vec<f64>>], floor: f64| {
        let finite = sets
            .iter()
            .flatten()
            .flatten()
            .copied()
            .filter(|v| v.is_finite());
        let lo = finite.clone().fold(f64::INFINITY, f64::min).max(floor);
        let hi = finite.fold(f64::NEG_INFINITY, f64::max);
        (lo, hi.max(lo))
    };
    let err_range = range(errors, 1e-9);
    let settle_range = range(settles, 0.0);
    // Each panel's quantity and unit, read along its colour bar and in its title.
    const QUANTITIES: [&str; 2] = ["final position error [m]", "settling time [s]"];
    let titles: Vec<String> = tables
        .iter()
        .flat_map(|(label, _, _)| QUANTITIES.map(|q| format!("{label}: {q}")))
        .collect();
    let mut panels = Vec::new();
    for k in 0..tables.len() {
        for (j, (values, log, range)) in [
            (&errors[k], true, err_range),
            (&settles[k], false, settle_range),
        ]
        .into_iter()
        .enumerate()
        {
            panels.push(HeatPanel {
                title: &titles[2 * k + j],
                bar_label: QUANTITIES[j],
                x_label: map.x.label,
                y_label: map.y.label,
                x: xs.to_vec(),
                y: ys.to_vec(),
                values: values.clone(),
                log,
                range: Some(range),
                nan_label: "never settled",
            });
        }
    }
    let title = format!("Robustness: {}", map.title);
    heatmaps(png, &title, &panels, 2, (1300, 1000))
}

/// Runs every map on both loops and writes `robustness_<map>.png`, `robustness_<map>.csv`
/// and `robustness.md` into `out`.
pub fn robustness(out: &Path) -> Result<Vec<PathBuf>> {
    robustness_with(out, GRID)
}

/// [`robustness`] on a `grid` x `grid` grid (tests use a small one).
pub fn robustness_with(out: &Path, grid: u64) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let started = std::time::Instant::now();
    let mut written = Vec::new();
    let mut md = format!(
        "# Robustness maps\n\nThe uneven-load loops (the right wheel braked by tau_zR = 3 mN.m \
         unless swept) over {grid} x {grid} grids of robot parameters, 10 s at a 1 ms step, \
         through the sweep engine. The controllers keep their nominal designs (the PI gains \
         for M = 0.5 kg, the neural model trained on the unloaded wheel, the controllers' \
         own output limits 0 .. 4 V): only the robot changes. A run **fails** when the \
         navigated point ends more than {} m from the goal or rho never stays below 1 cm \
         before 10 s; a failed run circles the goal (more than a full turn after the \
         reference stops: wheels that cannot reverse, U_min = 0 V, orbit a goal they \
         overshoot; the goal disc of the navigator holds only a robot that arrives within \
         rho_goal), ends short of it, or is within reach but not settled. Tables: `robustness_<map>.csv` (one row per run); figures: \
         `robustness_<map>.png` (final position error, log scale, and settling time after \
         the reference stops; grey: never settled).\n",
        fmt_short(FAIL_DISTANCE)
    );
    let mut runs = 0usize;
    for map in &MAPS {
        let mut tables = Vec::new();
        for (label, system) in LOOPS {
            let study = Study::new(map_spec(map, system, grid))
                .with_context(|| format!("robustness map {} on {system}", map.name))?;
            let table = run_local(&study, &study.all_runs(), 0, false, false)?;
            runs += table.rows.len();
            tables.push((label, system, table));
        }
        let g = grid as usize;
        let xs = tables[0].2.column(map.x.variable).unwrap()[..g].to_vec();
        let ys: Vec<f64> = tables[0]
            .2
            .column(map.y.variable)
            .unwrap()
            .iter()
            .step_by(g)
            .copied()
            .collect();
        let mut errors = Vec::new();
        let mut settles = Vec::new();
        // Each run's failure form ("" where it holds), in run order: the one judgement
        // the table, the counts and the text all read.
        let mut forms: Vec<Vec<&'static str>> = Vec::new();
        for (_, _, t) in &tables {
            errors.push(cells(t, "final_position_error", g)?);
            settles.push(cells(t, "settling_time", g)?);
            let col = |name: &str| {
                t.column(name)
                    .with_context(|| format!("no column '{name}'"))
            };
            let (e, st, tu) = (
                col("final_position_error")?,
                col("settling_time")?,
                col("turn_after_stop")?,
            );
            forms.push(
                (0..e.len())
                    .map(|i| failure_form(e[i], st[i], tu[i]))
                    .collect(),
            );
        }
        let png = out.join(format!("robustness_{}.png", map.name));
        map_figure(&png, map, &tables, &xs, &ys, &errors, &settles)?;
        written.push(png);

        // The table: one row per (loop, run).
        let mut header: Vec<String> = vec!["loop".into(), "system".into()];
        header.extend(tables[0].2.columns.iter().cloned());
        header.push("failure".into());
        header.push("error".into());
        let mut rows = Vec::new();
        for ((label, system, t), form) in tables.iter().zip(&forms) {
            for (r, f) in t.rows.iter().zip(form) {
                let mut row = vec![label.to_string(), system.to_string(), r.run.to_string()];
                row.extend(r.values.iter().map(|v| crate::output::real_cell(*v)));
                row.push(f.to_string());
                row.push(r.error.clone().unwrap_or_default());
                rows.push(row);
            }
        }
        let csv = out.join(format!("robustness_{}.csv", map.name));
        let header_refs: Vec<&str> = header.iter().map(String::as_str).collect();
        write_table(&csv, &header_refs, &rows)?;
        written.push(csv);

        // The text: counts, then where each loop fails.
        let fails: Vec<Vec<Vec<bool>>> = forms
            .iter()
            .map(|f| {
                f.chunks(g)
                    .map(|row| row.iter().map(|x| !x.is_empty()).collect())
                    .collect()
            })
            .collect();
        let count = |f: &Vec<Vec<bool>>| f.iter().flatten().filter(|x| **x).count();
        let only = |a: usize, b: usize| {
            fails[a]
                .iter()
                .flatten()
                .zip(fails[b].iter().flatten())
                .filter(|(x, y)| **x && !**y)
                .count()
        };
        let _ = write!(
            md,
            "\n## {}\n\n{} from {} to {} (x) against {} from {} to {} (y): `robustness_{}.png`.\n\n",
            map.title,
            map.x.variable,
            fmt_short(map.x.from),
            fmt_short(map.x.to),
            map.y.variable,
            fmt_short(map.y.from),
            fmt_short(map.y.to),
            map.name
        );
        let form_names = ["circles the goal", "ends short of the goal", "not settled"];
        let summary_rows: Vec<Vec<String>> = tables
            .iter()
            .enumerate()
            .map(|(k, (label, _, _))| {
                let mut row = vec![
                    label.to_string(),
                    format!("{} of {}", count(&fails[k]), g * g),
                    format!("{}", only(k, 1 - k)),
                ];
                row.extend(
                    form_names
                        .iter()
                        .map(|f| forms[k].iter().filter(|x| *x == f).count().to_string()),
                );
                row
            })
            .collect();
        md.push_str(&markdown_table(
            &[
                "loop",
                "failed runs",
                "failed where the other holds",
                "of them: circles the goal",
                "ends short of the goal",
                "not settled",
            ],
            &summary_rows,
        ));
        for (k, (label, _, _)) in tables.iter().enumerate() {
            let _ = write!(
                md,
                "\nWhere the {label} loop fails:\n\n{}",
                failure_text(map, &xs, &ys, &fails[k])
            );
        }
    }
    let _ = write!(
        md,
        "\n{runs} runs in {:.1} s.\n",
        started.elapsed().as_secs_f64()
    );
    let md_path = out.join("robustness.md");
    write_text(&md_path, &md)?;
    println!("\n{md}");
    written.push(md_path);
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failure_rows_are_merged_where_they_agree() {
        let map = MAPS[0];
        let xs = [0.0, 1.0, 2.0];
        let ys = [1.0, 2.0, 3.0, 4.0];
        let fail = vec![
            vec![false, false, false],
            vec![false, false, false],
            vec![false, true, true],
            vec![true, true, true],
        ];
        let text = failure_text(&map, &xs, &ys, &fail);
        assert_eq!(
            text,
            "- robot.M 1 .. 2: holds at every robot.tau_zR\n\
             - robot.M = 3: fails for robot.tau_zR 1 .. 2\n\
             - robot.M = 4: fails at every robot.tau_zR\n"
        );
    }

    #[test]
    fn a_failure_is_an_orbit_a_stop_short_or_no_settling() {
        assert_eq!(failure_form(1e-7, 1.5, 0.1), "");
        assert_eq!(failure_form(0.05, f64::NAN, 12.0), "circles the goal");
        assert_eq!(failure_form(0.9, f64::NAN, 0.0), "ends short of the goal");
        assert_eq!(failure_form(0.005, f64::NAN, 0.2), "not settled");
    }

    #[test]
    fn a_run_fails_far_from_the_goal_or_unsettled() {
        assert!(!failed(1e-7, 1.5));
        assert!(failed(0.05, 1.5));
        assert!(failed(1e-7, f64::NAN));
        assert!(failed(f64::NAN, 1.0));
    }
}
