//! The neural loop against the PI loop: the runs, what they measure, the comparison table,
//! the paper's claims (a)-(d) decided from the numbers, and the job that writes them.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};

use super::figures::comparison_figures;
use super::pi_loop::PI_LOOP_SIGNALS;
use super::report::{fmt_num, fmt_short, markdown_table, opt};
use super::signals::{
    Columns, high_frequency_rms, mean_between, sign_changes, total_variation, value_at,
};
use crate::master::{Options, Simulation};
use crate::output::Recording;
use crate::output::{write_table, write_text};
use crate::package::ssp_dir;
use crate::sweep::metrics::{
    FINAL_POSITION_ERROR, LOOP_METRICS, LOOP_POSTURE, PostureFigure, RMS_OMEGA_ERROR, RMS_V_ERROR,
    Rule, SETTLING_TIME, Side, measure_figures,
};

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Controller {
    /// `pi_R`, `pi_L`: PiWheelController.
    Pi,
    /// `nn_R`, `nn_L`: InverseNeuralController.
    Neural,
}

impl Controller {
    pub fn prefix(self) -> &'static str {
        match self {
            Controller::Pi => "pi",
            Controller::Neural => "nn",
        }
    }

    /// The time the (right, left) wheel controller's output `u` is at a bound `U_min`,
    /// `U_max` of its own (the sweep's rule on the command rather than on the applied
    /// voltage).
    pub fn at_bounds(self, side: Side) -> [Rule<'static>; 2] {
        let wheel = |u, lo, hi| Rule::AtBounds { u, lo, hi, side };
        match self {
            Controller::Pi => [
                wheel(&["pi_R.u"], "pi_R.U_min", "pi_R.U_max"),
                wheel(&["pi_L.u"], "pi_L.U_min", "pi_L.U_max"),
            ],
            Controller::Neural => [
                wheel(&["nn_R.u"], "nn_R.U_min", "nn_R.U_max"),
                wheel(&["nn_L.u"], "nn_L.U_min", "nn_L.U_max"),
            ],
        }
    }
}

/// The peak |current| of the right and of the left motor.
pub const PEAK_CURRENTS: [Rule<'static>; 2] =
    [Rule::PeakAbs(&["robot.i_R"]), Rule::PeakAbs(&["robot.i_L"])];

/// The signals and parameters a loop comparison records for a controller (every loop
/// metric's among them).
pub fn loop_record(ctrl: Controller) -> Vec<String> {
    let p = ctrl.prefix();
    let mut names: Vec<String> = PI_LOOP_SIGNALS
        .iter()
        .filter(|s| !s.starts_with("pi_"))
        .map(|s| s.to_string())
        .collect();
    for wheel in ["R", "L"] {
        for var in ["u", "U_min", "U_max"] {
            names.push(format!("{p}_{wheel}.{var}"));
        }
    }
    names.extend(
        [
            "robot.I_max",
            "robot.tau_zR",
            "robot.tau_zL",
            "reference.speed",
            "reference.duration",
            "navigator.k_rho",
            "navigator.nav_offset",
        ]
        .map(String::from),
    );
    // What the sweep's loop metrics read, so that they measure these runs too.
    for v in LOOP_METRICS.iter().flat_map(|m| m.rule.signals()) {
        if !names.iter().any(|n| n == v) {
            names.push(v.to_string());
        }
    }
    names
}

/// Runs a loop system (the Section 5 schedule, 10 s) at a 1 ms communication step.
pub fn run_loop(ssp: &Path, ctrl: Controller) -> Result<Recording> {
    if !ssp.is_file() {
        bail!(
            "{}: not found; run `diffdrive package` first",
            ssp.display()
        );
    }
    let options = Options {
        step: Some(1e-3),
        record: Some(loop_record(ctrl)),
        ..Options::default()
    };
    let mut sim =
        Simulation::load(ssp, options).with_context(|| format!("loading {}", ssp.display()))?;
    sim.run_in_memory()
        .with_context(|| format!("running {}", ssp.display()))
}

/// What the comparison measures on one loop run.
#[derive(Clone, Debug, PartialEq)]
pub struct LoopSummary {
    pub final_position_error: f64,
    pub final_heading_error: f64,
    pub rho_5: Option<f64>,
    pub rho_8: Option<f64>,
    pub rho_10: Option<f64>,
    /// Mean rho while following the line (1.5 s .. the reference stop).
    pub line_rho: Option<f64>,
    /// Seconds after the reference stops until rho stays below 1 cm / 1 mm.
    pub settle_1cm: Option<f64>,
    pub settle_1mm: Option<f64>,
    pub rms_v: f64,
    pub rms_omega: f64,
    /// Sign changes of omega - omega_ref beyond a 0.01 rad/s band, and the RMS of its part
    /// faster than a 50 ms moving average.
    pub omega_sign_changes: usize,
    pub omega_hf_rms: f64,
    pub peak_i: (f64, f64),
    pub i_max: f64,
    /// Seconds at either voltage bound, right and left controller.
    pub bound_time: (f64, f64),
    /// Total variation of i_R and i_L.
    pub current_tv: (f64, f64),
    pub t_end: f64,
}

pub const OMEGA_DEADBAND: f64 = 0.01;

/// A figure that may be missing (NaN: never reached) as an option.
pub fn not_nan(v: f64) -> Option<f64> {
    (!v.is_nan()).then_some(v)
}

pub fn summarize_loop(rec: &Recording, ctrl: Controller, source: &str) -> Result<LoopSummary> {
    let c = Columns::new(rec, source);
    let t = c.get("time")?;
    let t_end = *t.last().ok_or_else(|| anyhow!("{source}: empty"))?;
    let [bound_r, bound_l] = ctrl.at_bounds(Side::Either);
    let rules = [
        FINAL_POSITION_ERROR.rule,
        // Signed: the experiment's tables show the side.
        Rule::FinalPosture(LOOP_POSTURE, PostureFigure::Heading),
        SETTLING_TIME.rule,
        RMS_V_ERROR.rule,
        RMS_OMEGA_ERROR.rule,
        PEAK_CURRENTS[0],
        PEAK_CURRENTS[1],
        bound_r,
        bound_l,
    ];
    let [
        dist,
        eph,
        settle_1cm,
        rms_v,
        rms_omega,
        peak_r,
        peak_l,
        at_r,
        at_l,
    ] = measure_figures(rec, &rules, 1e-2).with_context(|| source.to_string())?[..]
    else {
        unreachable!("one figure per rule")
    };
    let settle_1mm =
        measure_figures(rec, &[SETTLING_TIME.rule], 1e-3).with_context(|| source.to_string())?[0];
    let rho = c.get("navigator.rho")?;
    let duration = c.first("reference.duration")?;
    let (om, om_ref) = (c.get("robot.omega")?, c.get("navigator.omega_ref")?);
    let e_om: Vec<f64> = om.iter().zip(&om_ref).map(|(a, b)| a - b).collect();
    let dt = if t.len() > 1 { t[1] - t[0] } else { 1e-3 };
    let half = ((0.025 / dt).round() as usize).max(1);
    let (i_r, i_l) = (c.get("robot.i_R")?, c.get("robot.i_L")?);
    Ok(LoopSummary {
        final_position_error: dist,
        final_heading_error: eph,
        rho_5: value_at(&t, &rho, 5.0),
        rho_8: value_at(&t, &rho, 8.0),
        rho_10: value_at(&t, &rho, 10.0),
        line_rho: mean_between(&t, &rho, 1.5, duration),
        settle_1cm: not_nan(settle_1cm),
        settle_1mm: not_nan(settle_1mm),
        rms_v,
        rms_omega,
        omega_sign_changes: sign_changes(&e_om, OMEGA_DEADBAND),
        omega_hf_rms: high_frequency_rms(&e_om, half),
        peak_i: (peak_r, peak_l),
        i_max: c.first("robot.I_max")?,
        bound_time: (at_r, at_l),
        current_tv: (total_variation(&i_r), total_variation(&i_l)),
        t_end,
    })
}

pub fn comparison_rows(s: &[&LoopSummary]) -> Vec<(String, &'static str, Vec<String>)> {
    let row = |q: &str, unit: &'static str, f: &dyn Fn(&LoopSummary) -> String| {
        (q.to_string(), unit, s.iter().map(|x| f(x)).collect())
    };
    vec![
        row("final position error |midpoint - ref|", "m", &|x| {
            fmt_num(x.final_position_error)
        }),
        row("final heading error", "rad", &|x| {
            fmt_num(x.final_heading_error)
        }),
        row("rho at t = 5 s", "m", &|x| opt(x.rho_5)),
        row("rho at t = 8 s", "m", &|x| opt(x.rho_8)),
        row("rho at t = 10 s", "m", &|x| opt(x.rho_10)),
        row(
            "mean rho while following the line (1.5 .. 3 s)",
            "m",
            &|x| opt(x.line_rho),
        ),
        row("settling after the stop: rho < 1 cm", "s", &|x| {
            opt(x.settle_1cm)
        }),
        row("settling after the stop: rho < 1 mm", "s", &|x| {
            opt(x.settle_1mm)
        }),
        row("RMS of v_ref - v", "m/s", &|x| fmt_num(x.rms_v)),
        row("RMS of omega_ref - omega", "rad/s", &|x| {
            fmt_num(x.rms_omega)
        }),
        row(
            "sign changes of omega - omega_ref (beyond +-0.01 rad/s)",
            "",
            &|x| x.omega_sign_changes.to_string(),
        ),
        row(
            "high-frequency RMS of omega - omega_ref (minus 50 ms moving mean)",
            "rad/s",
            &|x| fmt_num(x.omega_hf_rms),
        ),
        row("peak |i_R|", "A", &|x| fmt_num(x.peak_i.0)),
        row("peak |i_L|", "A", &|x| fmt_num(x.peak_i.1)),
        row("time of u_R at a voltage bound", "s", &|x| {
            fmt_num(x.bound_time.0)
        }),
        row("time of u_L at a voltage bound", "s", &|x| {
            fmt_num(x.bound_time.1)
        }),
        row(
            "total variation of i_R (sum of |i(k+1) - i(k)|)",
            "A",
            &|x| fmt_num(x.current_tv.0),
        ),
        row("total variation of i_L", "A", &|x| fmt_num(x.current_tv.1)),
    ]
}

/// One of the paper's claims and what the measurements say about it.
#[derive(Clone, Debug, PartialEq)]
pub struct Verdict {
    pub claim: &'static str,
    pub confirmed: Option<bool>,
    pub evidence: String,
}

impl Verdict {
    pub fn word(&self) -> &'static str {
        match self.confirmed {
            Some(true) => "confirmed",
            Some(false) => "not confirmed",
            None => "partly confirmed",
        }
    }
}

/// `Some(true)` when every check holds, `Some(false)` when none does, `None` otherwise.
fn all_or_none(checks: &[bool]) -> Option<bool> {
    if checks.iter().all(|&c| c) {
        Some(true)
    } else if checks.iter().all(|&c| !c) {
        Some(false)
    } else {
        None
    }
}

/// `a < b` where "not reached" counts as infinitely late.
fn earlier(a: Option<f64>, b: Option<f64>) -> bool {
    a.unwrap_or(f64::INFINITY) < b.unwrap_or(f64::INFINITY)
}

/// The claims (a)-(d) decided from the PI and neural summaries.
pub fn claims(pi: &LoopSummary, nn: &LoopSummary) -> Vec<Verdict> {
    let mut v = Vec::new();
    v.push(Verdict {
        claim: "(a) the neural loop tracks v_ref nearly ideally (better than PI)",
        confirmed: Some(nn.rms_v < pi.rms_v),
        evidence: format!(
            "RMS of v_ref - v: neural {} m/s vs PI {} m/s (ratio {})",
            fmt_num(nn.rms_v),
            fmt_num(pi.rms_v),
            fmt_num(nn.rms_v / pi.rms_v)
        ),
    });
    let osc = [
        nn.omega_sign_changes > pi.omega_sign_changes,
        nn.omega_hf_rms > pi.omega_hf_rms,
    ];
    v.push(Verdict {
        claim: "(b) omega oscillates around omega_ref in the neural loop",
        confirmed: all_or_none(&osc),
        evidence: format!(
            "sign changes of omega - omega_ref beyond +-{} rad/s: neural {} vs PI {}; \
             high-frequency RMS: neural {} vs PI {} rad/s; RMS of omega_ref - omega: neural {} \
             vs PI {} rad/s",
            fmt_short(OMEGA_DEADBAND),
            nn.omega_sign_changes,
            pi.omega_sign_changes,
            fmt_num(nn.omega_hf_rms),
            fmt_num(pi.omega_hf_rms),
            fmt_num(nn.rms_omega),
            fmt_num(pi.rms_omega)
        ),
    });
    let faster = [
        earlier(nn.settle_1cm, pi.settle_1cm),
        earlier(nn.settle_1mm, pi.settle_1mm),
        nn.rho_5.unwrap_or(f64::INFINITY) < pi.rho_5.unwrap_or(f64::INFINITY),
    ];
    v.push(Verdict {
        claim: "(c) the posture error decays faster with the neural loop",
        confirmed: all_or_none(&faster),
        evidence: format!(
            "after the reference stops, rho < 1 cm after neural {} s vs PI {} s; rho < 1 mm \
             after neural {} s vs PI {} s; rho at 5 s: neural {} m vs PI {} m",
            opt(nn.settle_1cm),
            opt(pi.settle_1cm),
            opt(nn.settle_1mm),
            opt(pi.settle_1mm),
            opt(nn.rho_5),
            opt(pi.rho_5)
        ),
    });
    let smoother = [
        pi.current_tv.0 < nn.current_tv.0,
        pi.current_tv.1 < nn.current_tv.1,
    ];
    v.push(Verdict {
        claim: "(d) the PI loop's currents are smoother",
        confirmed: all_or_none(&smoother),
        evidence: format!(
            "total variation of i_R: PI {} A vs neural {} A; of i_L: PI {} A vs neural {} A",
            fmt_num(pi.current_tv.0),
            fmt_num(nn.current_tv.0),
            fmt_num(pi.current_tv.1),
            fmt_num(nn.current_tv.1)
        ),
    });
    v
}

fn write_comparison_csv(
    path: &Path,
    names: &[&str],
    rows: &[(String, &'static str, Vec<String>)],
) -> Result<()> {
    let mut header = vec!["quantity", "unit"];
    header.extend_from_slice(names);
    let rows = rows.iter().map(|(q, unit, values)| {
        let mut r = vec![q.as_str(), unit];
        r.extend(values.iter().map(String::as_str));
        r
    });
    write_table(path, &header, rows)
}

fn table_of(names: &[&str], rows: &[(String, &'static str, Vec<String>)]) -> String {
    let mut header = vec!["quantity", "unit"];
    header.extend_from_slice(names);
    let cells: Vec<Vec<String>> = rows
        .iter()
        .map(|(q, u, v)| {
            let mut r = vec![q.clone(), u.to_string()];
            r.extend(v.iter().cloned());
            r
        })
        .collect();
    markdown_table(&header, &cells)
}

/// The neural loop beside the PI loop: runs both, writes the overlay figures and
/// `comparison.md`/`.csv` with the claims, prints the table. Returns the files written.
pub fn neural_comparison(out: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let pi = run_loop(&ssp_dir().join("pi_loop.ssp"), Controller::Pi)?;
    let nn = run_loop(&ssp_dir().join("neural_loop.ssp"), Controller::Neural)?;
    let sp = summarize_loop(&pi, Controller::Pi, "the PI-loop run")?;
    let sn = summarize_loop(&nn, Controller::Neural, "the neural-loop run")?;
    let mut written = comparison_figures(out, &pi, &nn)?;
    let names = ["PI loop", "neural loop"];
    let rows = comparison_rows(&[&sp, &sn]);
    let table = table_of(&names, &rows);
    let verdicts = claims(&sp, &sn);
    let mut claims_md = String::new();
    for v in &verdicts {
        writeln!(
            claims_md,
            "- **{}**: {}. {}.",
            v.claim,
            v.word(),
            v.evidence
        )
        .unwrap();
    }
    let md = format!(
        "# PI vs inverse neural velocity loops\n\n\
         The Section 5 experiment through the co-simulation master on `target/ssp/pi_loop.ssp` \
         and `target/ssp/neural_loop.ssp` (one shipped model shared by both wheels), 10 s at a \
         1 ms communication step. Written by `cargo run --release -- experiment`.\n\n{table}\n\
         ## The paper's claims\n\nDecided by the code from the numbers above (\"partly\" when \
         some of the checks hold and some do not).\n\n{claims_md}"
    );
    let md_path = out.join("comparison.md");
    write_text(&md_path, &md)?;
    let csv_path = out.join("comparison.csv");
    write_comparison_csv(&csv_path, &names, &rows)?;
    written.push(md_path);
    written.push(csv_path);
    println!("\nPI vs neural velocity loops:\n\n{table}\n{claims_md}");
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn summary(rms_v: f64, settle: f64, tv: f64, changes: usize) -> LoopSummary {
        LoopSummary {
            final_position_error: 0.0,
            final_heading_error: 0.0,
            rho_5: Some(settle * 1e-3),
            rho_8: None,
            rho_10: None,
            line_rho: None,
            settle_1cm: Some(settle),
            settle_1mm: Some(2.0 * settle),
            rms_v,
            rms_omega: 0.1,
            omega_sign_changes: changes,
            omega_hf_rms: changes as f64,
            peak_i: (1.0, 1.0),
            i_max: 1.0,
            bound_time: (0.0, 0.0),
            current_tv: (tv, tv),
            t_end: 10.0,
        }
    }

    #[test]
    fn claims_follow_the_numbers() {
        let pi = summary(0.1, 2.0, 5.0, 3);
        let nn = summary(0.05, 1.0, 50.0, 30);
        let v = claims(&pi, &nn);
        assert!(v.iter().all(|v| v.confirmed == Some(true)), "{v:?}");
        let v = claims(&nn, &pi);
        assert!(v.iter().all(|v| v.confirmed == Some(false)), "{v:?}");
        let mut mixed = nn.clone();
        mixed.settle_1mm = None;
        assert_eq!(claims(&pi, &mixed)[2].confirmed, None);
        assert_eq!(claims(&pi, &mixed)[2].word(), "partly confirmed");
    }
}
