use super::*;
use crate::output::{Recording, RowSink};

/// A recording of `time` and the named signals, sampled on `t`.
fn recording(names: &[&str], t: &[f64], f: impl Fn(f64) -> Vec<f64>) -> Recording {
    let mut header = vec!["time".to_string()];
    header.extend(names.iter().map(|n| n.to_string()));
    let rows = t
        .iter()
        .map(|&t| {
            let mut r = vec![t];
            r.extend(f(t));
            r
        })
        .collect();
    Recording { header, rows }
}

fn grid(t_end: f64, dt: f64) -> Vec<f64> {
    let n = (t_end / dt).round() as usize;
    (0..=n).map(|k| k as f64 * dt).collect()
}

#[test]
fn time_at_bounds_holds_each_row_until_the_next() {
    let at = |side| Rule::AtBounds {
        u: &["c.u"],
        lo: "c.lo",
        hi: "c.hi",
        side,
    };
    // A clamped sine over two periods: half of each at 0; at 1.5 while sin >= 0.75.
    let t = grid(2.0, 1e-5);
    let rec = recording(&["c.u", "c.lo", "c.hi"], &t, |t| {
        let u = (2.0 * (2.0 * std::f64::consts::PI * t).sin()).clamp(0.0, 1.5);
        vec![u, 0.0, 1.5]
    });
    let f = measure_figures(
        &rec,
        &[at(Side::Lower), at(Side::Upper), at(Side::Either)],
        0.0,
    )
    .unwrap();
    let hi = 2.0 * (0.5 - 0.75f64.asin() / std::f64::consts::PI);
    assert!((f[0] - 1.0).abs() < 1e-4, "{f:?}");
    assert!((f[1] - hi).abs() < 1e-4, "{f:?} vs {hi}");
    assert_eq!(f[2], f[0] + f[1], "{f:?}");
    // At the bound at the first row only: its interval counts; at the last row only:
    // nothing follows it.
    let t = [0.0, 0.5, 1.5];
    let first = recording(&["c.u", "c.lo", "c.hi"], &t, |t| {
        vec![if t == 0.0 { 1.0 } else { 0.5 }, 0.0, 1.0]
    });
    assert_eq!(
        measure_figures(&first, &[at(Side::Either)], 0.0).unwrap(),
        [0.5]
    );
    let last = recording(&["c.u", "c.lo", "c.hi"], &t, |t| {
        vec![if t == 1.5 { 1.0 } else { 0.5 }, 0.0, 1.0]
    });
    assert_eq!(
        measure_figures(&last, &[at(Side::Either)], 0.0).unwrap(),
        [0.0]
    );
}

#[test]
fn rms_peak_settling_and_posture_over_named_signals() {
    let t = grid(1.0, 0.25);
    // Columns deliberately out of the rules' order: they are found by name.
    let names = ["a.ref", "a.i", "a.v", "a.rho", "a.stop"];
    let values = [[0.0, -3.0, 2.0, 3.0, 1.0], [0.5, 0.5, 0.0, 0.0, 0.0]];
    let rec = recording(&names, &t, |t| {
        let k = (t / 0.25).round() as usize;
        vec![0.0, values[0][k], 1.0, values[1][k], 0.25]
    });
    let rules = [
        Rule::RmsError(&[("a.v", "a.ref")]),
        Rule::PeakAbs(&["a.i"]),
        Rule::Rms(&["a.i", "a.v"]),
        Rule::Settling {
            rho: "a.rho",
            stop: "a.stop",
        },
    ];
    let sink = measure(&rec, &rules, 0.1).unwrap();
    let f = sink.finish();
    assert_eq!(f[0], 1.0);
    assert_eq!(f[1], 3.0);
    assert_eq!(sink.peak_time(1), 0.25, "the first row of the peak");
    assert!((f[2] - ((9.0 + 4.0 + 9.0 + 1.0 + 5.0) / 10.0f64).sqrt()).abs() < 1e-15);
    assert_eq!(f[3], 0.25, "below from t = 0.5 s, the stop at 0.25 s");
    assert!(measure(&rec, &[Rule::Final("a.nope")], 0.1).is_err());
    // P at (0.2, 0) heading -0.1 rad; the navigated point 0.3 m ahead along it.
    let p = Posture {
        x: "p.x",
        y: "p.y",
        phi: "p.phi",
        x_ref: "r.x",
        y_ref: "r.y",
        phi_ref: "r.phi",
        offset: "p.a",
    };
    let rec = recording(
        &["p.x", "p.y", "p.phi", "r.x", "r.y", "r.phi", "p.a"],
        &[0.0, 1.0],
        |_| vec![0.2, 0.0, -0.1, 1.0, 0.0, 0.0, 0.3],
    );
    let f = measure_figures(
        &rec,
        &[
            Rule::FinalPosture(p, PostureFigure::Distance),
            Rule::FinalPosture(p, PostureFigure::Heading),
            Rule::FinalPosture(p, PostureFigure::HeadingMagnitude),
        ],
        0.0,
    )
    .unwrap();
    let (xn, yn) = (0.2 + 0.3 * 0.1f64.cos(), -0.3 * 0.1f64.sin());
    assert!((f[0] - (1.0 - xn).hypot(yn)).abs() < 1e-12, "{f:?}");
    assert!((f[1] + 0.1).abs() < 1e-15 && f[2] == -f[1], "{f:?}");
}

#[test]
fn a_set_records_each_signal_once_and_reads_it_by_name() {
    let names: Vec<String> = ["rms_wheel_error", "max_abs:robot.omega_R", "energy"]
        .map(String::from)
        .to_vec();
    let set = MetricSet::new(Some(&names), 0.01).unwrap();
    assert_eq!(
        set.record,
        [
            "robot.omega_R",
            "robot.omega_L",
            "navigator.omega_Rref",
            "navigator.omega_Lref",
            "robot.u_R_applied",
            "robot.u_L_applied",
            "robot.i_R",
            "robot.i_L"
        ]
    );
    let mut sink = set.sink();
    // time, then `record`.
    sink.row(&[0.0, 1.0, 2.0, 0.0, 0.0, 1.0, 1.0, 1.0, -1.0])
        .unwrap();
    sink.row(&[0.5, -3.0, 2.0, 0.0, 0.0, 2.0, 1.0, 1.0, -1.0])
        .unwrap();
    let f = sink.finish();
    assert_eq!(f[0], ((1.0 + 4.0 + 9.0 + 4.0) / 4.0f64).sqrt());
    assert_eq!(f[1], 3.0);
    // The second row's power, 2 W (the left motor's is negative), over 0.5 s.
    assert_eq!(f[2], 1.0);
}

#[test]
fn the_help_names_every_loop_metric_once_with_its_unit() {
    let help = help_text();
    for m in &LOOP_METRICS {
        let line = format!("  {} [{}]: {}\n", m.name, m.unit, m.meaning);
        assert_eq!(help.matches(&line).count(), 1, "{line}");
        assert_eq!(LOOP_METRICS.iter().filter(|o| o.name == m.name).count(), 1);
        assert!(!m.rule.signals().is_empty(), "{}", m.name);
    }
    let default = MetricSet::new(None, 0.01).unwrap();
    assert_eq!(default.names, LOOP_METRICS.map(|m| m.name));
}
