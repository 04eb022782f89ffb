//! The sweep engine: a specification's runs and errors, runs on several threads equal to
//! runs on one, every loop metric equal through the sweep and through the experiment, and
//! a failing run that loses no other.

mod common;

use std::path::PathBuf;
use std::process::Command;
use std::sync::Arc;

use diffdrive::experiment::{Controller, run_loop, summarize_loop};
use diffdrive::ssp::ParamValue;
use diffdrive::sweep::metrics::{LOOP_METRICS, Rule, measure_figures};
use diffdrive::sweep::spec::{DEFAULT_MAX_RUNS, MAX_RUNS};
use diffdrive::sweep::{Spec, Study, Worker, run_local};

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

fn runs_err(text: &str) -> String {
    match spec(text).runs() {
        Ok(r) => panic!("accepted ({} runs):\n{text}", r.count),
        Err(e) => format!("{e:#}"),
    }
}

#[test]
fn a_sweep_above_its_bound_is_refused_before_anything_is_allocated_for_its_runs() {
    let grid = |count: u64| {
        format!(
            "[[parameters]]\nname = 'a.p'\ngrid = {{ from = 0.0, to = 1.0, count = {count} }}\n"
        )
    };
    let list = "[[parameters]]\nname = 'b.q'\nvalues = [1, 2, 3]\n";
    let random = "[[parameters]]\nname = 'c.r'\nuniform = { low = 0.0, high = 1.0 }\n";
    let raise = |n: u64| format!("set max_runs = {n} in the specification to allow them");
    let cases = [
        // Samples alone, no parameters: the form that skipped the check.
        (
            "system = 'x'\nsamples = 1000000000000\n".to_string(),
            "has 1000000000000 runs".to_string(),
        ),
        (
            "system = 'x'\nsamples = 1000000000000\n".to_string(),
            "above 100000000, the most one sweep may have".to_string(),
        ),
        (
            format!("system = 'x'\nsamples = 1000001\n{random}"),
            raise(1_000_001),
        ),
        // A grid within the old bound, above the new one.
        (
            format!("system = 'x'\n{}", grid(100_000_000)),
            raise(100_000_000),
        ),
        (
            format!("system = 'x'\n{}", grid(100_000_000)),
            "above the bound of 1000000 runs".to_string(),
        ),
        // Grid times list times samples.
        (
            format!("system = 'x'\nsamples = 1000\n{}{list}", grid(400)),
            raise(1_200_000),
        ),
        // A product beyond u64: counted with checked arithmetic.
        (
            format!("system = 'x'\nsamples = 9223372036854775807\n{list}"),
            "more than 18446744073709551615 runs".to_string(),
        ),
        (
            format!(
                "system = 'x'\nsamples = 4294967296\n{}{}",
                grid(4_294_967_296),
                list.replace("b.q", "d.s")
            ),
            "more than 18446744073709551615 runs".to_string(),
        ),
        // The bound raised, but not past MAX_RUNS.
        (
            "system = 'x'\nmax_runs = 100000000\nsamples = 100000001\n".to_string(),
            "above 100000000".to_string(),
        ),
        (
            "system = 'x'\nmax_runs = 100000001\n".to_string(),
            "max_runs = 100000001 must be 1 to 100000000".to_string(),
        ),
        (
            "system = 'x'\nmax_runs = 0\n".to_string(),
            "max_runs = 0 must be 1 to 100000000".to_string(),
        ),
    ];
    for (text, want) in &cases {
        let e = runs_err(text);
        assert!(
            e.contains(want.as_str()),
            "want '{want}' in: {e}\nspec:\n{text}"
        );
    }
    // The help states the bounds the code applies.
    let help = Command::new(env!("CARGO_BIN_EXE_diffdrive"))
        .args(["sweep", "--help"])
        .output()
        .unwrap();
    let help = String::from_utf8_lossy(&help.stdout);
    let stated = format!("{DEFAULT_MAX_RUNS} unless the spec raises it, to at most {MAX_RUNS}");
    assert!(help.contains(&stated), "want '{stated}' in:\n{help}");
    // At the bound it is accepted, and so is a raised bound: a grid of two million points
    // holds no point until asked (the check above and this take no memory per run).
    let runs = spec(&format!("system = 'x'\nsamples = 1000\n{}", grid(1000)))
        .runs()
        .unwrap();
    assert_eq!(runs.count, 1_000_000);
    let big = spec(&format!(
        "system = 'x'\nmax_runs = 2000000\n{}",
        grid(2_000_000)
    ))
    .runs()
    .unwrap();
    assert_eq!(big.count, 2_000_000);
    assert_eq!(big.values(1_999_999), [ParamValue::Real(1.0)]);
    assert_eq!(big.values(0), [ParamValue::Real(0.0)]);
    // The command refuses it with the message and status 1, not an abort.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("huge.toml");
    std::fs::write(
        &path,
        format!(
            "system = '{}'\nsamples = 1000000000000\n",
            system("pi_loop")
        ),
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_diffdrive"))
        .args([
            "sweep".as_ref(),
            path.as_os_str(),
            "-o".as_ref(),
            dir.path().join("o.csv").as_os_str(),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(stderr.contains("has 1000000000000 runs"), "{stderr}");
}

#[test]
fn a_uniform_range_near_the_largest_number_draws_finite_values_over_all_of_it() {
    let s = spec(
        "system = 'x'\nsamples = 2000\nseed = 5\n[[parameters]]\nname = 'a.p'\nuniform = { low = -1.7e308, high = 1.7e308 }\n[[parameters]]\nname = 'b.q'\nlog_uniform = { low = 1e-300, high = 1e300 }\n",
    );
    let runs = s.runs().unwrap();
    let (mut below, mut above) = (0, 0);
    for k in 0..runs.count {
        let v = runs.values(k);
        let [ParamValue::Real(x), ParamValue::Real(y)] = v[..] else {
            panic!("{v:?}")
        };
        assert!(
            x.is_finite() && (-1.7e308..=1.7e308).contains(&x),
            "run {k}: {x}"
        );
        assert!((1e-300..=1e300).contains(&y), "run {k}: {y}");
        below += usize::from(x < -8.5e307);
        above += usize::from(x > 8.5e307);
    }
    // About a quarter of the draws in each outer quarter of the range.
    assert!(below > 400 && above > 400, "{below} and {above} of 2000");
}

#[test]
fn a_range_with_a_bound_that_is_not_finite_is_refused_naming_the_parameter() {
    let cases = [
        (
            "uniform = { low = -inf, high = 1.0 }",
            "parameter 'a.p': uniform.low = -inf is not finite",
        ),
        (
            "uniform = { low = 0.0, high = inf }",
            "parameter 'a.p': uniform.high = inf is not finite",
        ),
        (
            "uniform = { low = nan, high = 1.0 }",
            "parameter 'a.p': uniform.low = NaN is not finite",
        ),
        (
            "log_uniform = { low = 1.0, high = inf }",
            "parameter 'a.p': log_uniform.high = inf is not finite",
        ),
        (
            "grid = { from = 0.0, to = inf, count = 3 }",
            "parameter 'a.p': grid.to = inf is not finite",
        ),
        (
            "normal = { mean = 0.0, sd = inf }",
            "parameter 'a.p': normal.sd = inf is not finite",
        ),
        // Finite, but its draws could overflow.
        (
            "normal = { mean = 0.0, sd = 1e308 }",
            "parameter 'a.p': normal = { mean = 0, sd = 100000000000000000000",
        ),
    ];
    for (axis, want) in cases {
        let e = runs_err(&format!(
            "system = 'x'\n[[parameters]]\nname = 'a.p'\n{axis}\n"
        ));
        assert!(e.contains(want), "want '{want}' in: {e}");
    }
    // The widest normal that is accepted draws finite values.
    let runs = spec("system = 'x'\nsamples = 500\n[[parameters]]\nname = 'a.p'\nnormal = { mean = 0.0, sd = 2e307 }\n").runs().unwrap();
    for k in 0..runs.count {
        let ParamValue::Real(x) = runs.values(k)[0] else {
            panic!()
        };
        assert!(x.is_finite(), "run {k}: {x}");
    }
}

#[test]
fn threads_beyond_the_cores_are_lowered_with_a_note_and_the_workers_share_one_system() {
    let pi = system("pi_loop");
    let dir = tempfile::tempdir().unwrap();
    let tmp = dir.path().join("tmp");
    std::fs::create_dir(&tmp).unwrap();
    let path = dir.path().join("s.toml");
    std::fs::write(
        &path,
        format!("system = '{pi}'\nstop = 0.05\nmetrics = ['final:robot.x']\n[[parameters]]\nname = 'robot.M'\nvalues = [0.4, 0.5, 0.6]\n"),
    )
    .unwrap();
    let csv = dir.path().join("o.csv");
    let out = Command::new(env!("CARGO_BIN_EXE_diffdrive"))
        .args([
            "sweep".as_ref(),
            path.as_os_str(),
            "--threads".as_ref(),
            "1000000".as_ref(),
            "-o".as_ref(),
            csv.as_os_str(),
        ])
        .env("TMPDIR", &tmp)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let want = format!(
        "note: --threads 1000000 lowered to {} (the machine has {cores} cores, the sweep 3 runs)",
        cores.min(3)
    );
    assert!(stderr.contains(&want), "want '{want}' in: {stderr}");
    assert_eq!(std::fs::read_to_string(&csv).unwrap().lines().count(), 4);
    // The one unpacked system is removed at the end.
    assert_eq!(
        std::fs::read_dir(&tmp).unwrap().count(),
        0,
        "left in TMPDIR"
    );
    // Workers load their instances from the study's system, not a system of their own.
    let study = Study::new(Spec::from_file(&path).unwrap()).unwrap();
    let (a, b) = (Worker::new(&study).unwrap(), Worker::new(&study).unwrap());
    assert!(Arc::ptr_eq(a.simulation().system(), study.structure()));
    assert!(Arc::ptr_eq(b.simulation().system(), study.structure()));
}

/// The PI loop as a `.ssd` in `dir` beside its FMUs, with a chain of `depth` empty systems
/// nested among its elements.
fn nested_pi_loop(dir: &std::path::Path, depth: usize) -> PathBuf {
    let root = env!("CARGO_MANIFEST_DIR");
    let ssd =
        std::fs::read_to_string(format!("{root}/systems/pi_loop/SystemStructure.ssd")).unwrap();
    std::fs::create_dir_all(dir.join("resources")).unwrap();
    for fmu in [
        "DiffDriveRobot",
        "LineReference",
        "PostureNavigator",
        "PiWheelController",
    ] {
        std::fs::copy(
            common::fmu_file(fmu),
            dir.join(format!("resources/{fmu}.fmu")),
        )
        .unwrap();
    }
    let chain: String = (0..depth)
        .map(|i| format!("<ssd:System name=\"n{i}\"><ssd:Elements>"))
        .chain((0..depth).map(|_| "</ssd:Elements></ssd:System>".to_string()))
        .collect();
    let end = ssd
        .find("</ssd:Elements>")
        .expect("the root's elements end");
    diffdrive::package::copy_shared_parameters(dir).unwrap();
    let path = dir.join("SystemStructure.ssd");
    std::fs::write(&path, format!("{}{chain}\n{}", &ssd[..end], &ssd[end..])).unwrap();
    path
}

#[test]
fn a_nested_system_is_checked_once_and_its_workers_run_it_without_parsing_it_again() {
    use diffdrive::ssp::MAX_SYSTEM_DEPTH;
    let dir = tempfile::tempdir().unwrap();
    let text = |ssd: &std::path::Path| {
        format!(
            "system = '{}'\nstop = 0.01\nmetrics = ['final:robot.x']\n[[parameters]]\nname = 'robot.M'\nvalues = [0.4, 0.5, 0.6, 0.7]\n",
            ssd.display()
        )
    };
    // Nested as deep as the bound: every worker runs it from the one checked system.
    let ok = nested_pi_loop(&dir.path().join("ok"), MAX_SYSTEM_DEPTH);
    let study = Study::new(spec(&text(&ok))).unwrap();
    let table = run_local(&study, &study.all_runs(), 2, false, false).unwrap();
    assert_eq!(table.rows.len(), 4);
    for r in &table.rows {
        assert!(r.error.is_none() && r.values[1].is_finite(), "{r:?}");
    }
    // One deeper, and as deep as overflowed a worker's stack before: refused before any
    // worker, by the system's bound and by the XML's.
    for depth in [MAX_SYSTEM_DEPTH + 1, 2600] {
        let deep = nested_pi_loop(&dir.path().join(format!("deep{depth}")), depth);
        let e = plan_err(&text(&deep));
        let want = if depth == 2600 {
            "is nested more than".to_string()
        } else {
            format!("is nested more than {MAX_SYSTEM_DEPTH} systems deep")
        };
        assert!(e.contains(&want), "want '{want}' in: {e}");
    }
}
