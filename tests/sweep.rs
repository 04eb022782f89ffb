//! The sweep engine: a specification's runs and errors, runs on several threads equal to
//! runs on one, every loop metric equal through the sweep and through the experiment, and
//! a failing run that loses no other.

mod common;

use std::path::PathBuf;

use diffdrive::experiment::{Controller, run_loop, summarize_loop};
use diffdrive::ssp::ParamValue;
use diffdrive::sweep::metrics::{LOOP_METRICS, Rule, measure_figures};
use diffdrive::sweep::{Spec, Study, run_local};

fn spec(text: &str) -> Spec {
    Spec::parse(text, false).unwrap_or_else(|e| panic!("{e:#}"))
}

fn system(name: &str) -> String {
    common::ssp_file(name).to_string_lossy().into_owned()
}

fn plan_err(text: &str) -> String {
    match Spec::parse(text, false).and_then(Study::new) {
        Ok(_) => panic!("accepted:\n{text}"),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn runs_are_the_grid_product_first_parameter_outermost_times_samples() {
    let s = spec(
        r#"system = "x"
samples = 2
[[parameters]]
name = "a.p"
values = [1, 2, 3]
[[parameters]]
name = "b.q"
grid = { from = 0.0, to = 1.0, count = 2 }
[[parameters]]
name = "c.r"
uniform = { low = 5.0, high = 6.0 }
"#,
    );
    let runs = s.runs().unwrap();
    assert_eq!(runs.count, 3 * 2 * 2);
    let v: Vec<Vec<ParamValue>> = (0..runs.count).map(|k| runs.values(k)).collect();
    // Runs 2k and 2k + 1 share their grid point and differ in the draw.
    assert_eq!(v[0][..2], [ParamValue::Integer(1), ParamValue::Real(0.0)]);
    assert_eq!(v[1][..2], v[0][..2]);
    assert_ne!(v[1][2], v[0][2]);
    assert_eq!(v[2][..2], [ParamValue::Integer(1), ParamValue::Real(1.0)]);
    assert_eq!(v[11][..2], [ParamValue::Integer(3), ParamValue::Real(1.0)]);
    for row in &v {
        let ParamValue::Real(x) = row[2] else {
            panic!()
        };
        assert!((5.0..6.0).contains(&x));
    }
    // A run's draw depends on its index and the seed only.
    assert_eq!(runs.values(7), s.runs().unwrap().values(7));
    let mut other = s.clone();
    other.seed = 9;
    assert_ne!(other.runs().unwrap().values(7)[2], v[7][2]);
}

#[test]
fn a_bad_specification_is_refused_before_any_run_naming_what_is_wrong() {
    let pi = system("pi_loop");
    let head = format!("system = '{pi}'\nstop = 0.1\n");
    let cases = [
        (format!("{head}stpo = 1\n"), "unknown field `stpo`"),
        (
            format!(
                "{head}[[parameters]]\nname = 'robot.M'\ngrid = {{ from = 0.4, to = 0.6, count = 0 }}\n"
            ),
            "parameter 'robot.M': grid.count = 0",
        ),
        (
            format!("{head}[[parameters]]\nname = 'robot.M'\n"),
            "parameter 'robot.M': give exactly one of grid, values",
        ),
        (
            format!("{head}[[parameters]]\nname = 'robot.mass'\nvalues = [1.0]\n"),
            "component 'robot' has no variable 'mass'",
        ),
        (
            format!("{head}[[parameters]]\nname = 'robot.M'\nvalues = [0.5, -1.0]\n"),
            "'robot.M': parameter 'robot.M' = -1 is outside its declared range",
        ),
        (
            format!("{head}[[parameters]]\nname = 'robot.x'\nvalues = [1.0]\n"),
            "'robot.x' is an output",
        ),
        (
            format!("{head}metrics = ['final_error']\n"),
            "unknown metric 'final_error'",
        ),
        (
            format!("{head}metrics = ['max:robot.nope']\n"),
            "robot.nope",
        ),
        ("system = 'no/such.ssp'\n".to_string(), "not found"),
        (
            format!(
                "{head}[[parameters]]\nname = 'robot.M'\nvalues = [0.5]\n[[parameters]]\nname = ['robot.U_max', 'robot.M']\nvalues = [1.0]\n"
            ),
            "parameter 'robot.M' is swept twice",
        ),
    ];
    for (text, want) in cases {
        let e = plan_err(&text);
        assert!(e.contains(want), "want '{want}' in: {e}\nspec:\n{text}");
    }
}

#[test]
fn threads_give_the_same_table_as_one_thread_and_rows_match_fresh_runs() {
    let s = spec(&format!(
        r#"system = '{}'
stop = 2.0
step = 0.001
[[parameters]]
name = "robot.M"
values = [0.4, 0.5, 0.7]
[[parameters]]
name = ["robot.U_max", "pi_R.U_max", "pi_L.U_max"]
uniform = {{ low = 3.0, high = 5.0 }}
"#,
        system("uneven_pi")
    ));
    let study = Study::new(s).unwrap();
    let runs = study.all_runs();
    let one = run_local(&study, &runs, 1, false, false).unwrap();
    let two = run_local(&study, &runs, 2, true, false).unwrap();
    assert_eq!(one.rows.len(), 3);
    for (a, b) in one.rows.iter().zip(&two.rows) {
        assert_eq!(a.run, b.run);
        assert!(a.error.is_none(), "{:?}", a.error);
        let bits = |r: &[f64]| r.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&a.values), bits(&b.values));
    }
    // The tied parameter set all three variables: the trajectory's recorded robot.U_max
    // is the run's value (U_max is recorded by time_at_voltage_bounds).
    let u_col = two.rows[1]
        .trajectory
        .as_ref()
        .unwrap()
        .column("robot.U_max")
        .unwrap();
    assert_eq!(u_col[0], two.rows[1].values[1]);
    // Heavier robots draw more energy.
    let energy = one.column("energy").unwrap();
    assert!(energy[0] < energy[1] && energy[1] < energy[2], "{energy:?}");
}

#[test]
fn every_loop_metric_is_the_same_figure_through_the_sweep_and_the_experiment() {
    let ssp = common::ssp_file("uneven_pi");
    let s = spec(&format!(
        "system = '{}'\nstop = 10.0\nstep = 0.001\n",
        ssp.display()
    ));
    // The experiment's settling figure below is the 1 cm one.
    assert_eq!(s.settle_threshold, 0.01);
    let study = Study::new(s).unwrap();
    let table = run_local(&study, &[0], 1, false, false).unwrap();
    let sweep = |name: &str| table.column(name).unwrap()[0];
    // The experiment's own run of the system: its recording has other columns in another
    // order, and its figures come from the recording after the run.
    let rec = run_loop(&ssp, Controller::Pi).unwrap();
    let rules: Vec<Rule> = LOOP_METRICS.iter().map(|m| m.rule).collect();
    let experiment = measure_figures(&rec, &rules, 0.01).unwrap();
    let same = |a: f64, b: f64| a.to_bits() == b.to_bits();
    for (m, &e) in LOOP_METRICS.iter().zip(&experiment) {
        let w = sweep(m.name);
        assert!(same(w, e), "{}: sweep {w}, experiment {e}", m.name);
    }
    // The figures the experiment's tables report, from its summary of the run.
    let summary = summarize_loop(&rec, Controller::Pi, "uneven_pi").unwrap();
    let reported = [
        ("final_position_error", summary.final_position_error),
        ("final_heading_error", summary.final_heading_error.abs()),
        ("settling_time", summary.settle_1cm.unwrap()),
        ("rms_v_error", summary.rms_v),
        ("rms_omega_error", summary.rms_omega),
        ("peak_current", summary.peak_i.0.max(summary.peak_i.1)),
    ];
    for (name, e) in reported {
        assert!(
            same(sweep(name), e),
            "{name}: sweep {}, experiment {e}",
            sweep(name)
        );
    }
    // Not vacuous: the run moves, turns, draws current and energy.
    for name in ["settling_time", "turn_after_stop", "rms_current", "energy"] {
        assert!(sweep(name) > 0.0, "{name} = {}", sweep(name));
    }
}

#[test]
fn a_run_that_fails_gets_its_message_and_the_others_go_on() {
    // A normal draw of the mass: some draws are negative, outside M's declared range.
    let s = spec(&format!(
        "system = '{}'\nstop = 0.5\nsamples = 12\nseed = 3\n[[parameters]]\nname = 'robot.M'\nnormal = {{ mean = 0.3, sd = 0.4 }}\n",
        system("pi_loop")
    ));
    let study = Study::new(s).unwrap();
    let table = run_local(&study, &study.all_runs(), 2, false, false).unwrap();
    assert_eq!(table.rows.len(), 12);
    let failed: Vec<_> = table.rows.iter().filter(|r| r.error.is_some()).collect();
    let ok: Vec<_> = table.rows.iter().filter(|r| r.error.is_none()).collect();
    assert!(
        !failed.is_empty() && !ok.is_empty(),
        "draws: {:?}",
        table.column("robot.M")
    );
    for r in &failed {
        assert!(r.values[0] < 0.0, "{r:?}");
        assert!(
            r.error
                .as_ref()
                .unwrap()
                .contains("outside its declared range"),
            "{r:?}"
        );
        assert!(r.values[1].is_nan());
    }
    for r in &ok {
        assert!(r.values[1].is_finite(), "{r:?}");
    }
    // The CSV has every row and the error column.
    let dir = tempfile::tempdir().unwrap();
    let out: PathBuf = dir.path().join("t.csv");
    table.write_csv(&out).unwrap();
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(text.lines().count(), 13);
    assert!(text.lines().next().unwrap().ends_with(",error"));
}
