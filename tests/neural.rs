//! The inverse neural controller and its training through the packaged FMUs and the
//! `diffdrive train` command: the committed weights are what the command trains, the
//! controller tracks wheel-speed steps on WheelDrive, a bad weights file fails
//! fmi2Instantiate (or leaving Initialization Mode, for `weights_file`) with the reason,
//! a bad dataset is refused with its line and column, and the seed decides the weights.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use common::*;
use diffdrive::importer::{Fmu, Slave};
use diffdrive::models::weights::WeightsFile;

fn committed_weights() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("fmu/inverse_neural_controller/resources/weights.json")
}

/// The CLI; `train generate` drives the packaged WheelDrive.fmu, packaged first.
fn diffdrive(args: &[&str]) -> Output {
    diffdrive::package::ensure_packaged().unwrap_or_else(|e| panic!("{e:#}"));
    Command::new(env!("CARGO_BIN_EXE_diffdrive"))
        .args(args)
        .output()
        .expect("the diffdrive binary runs")
}

fn ok(args: &[&str]) -> String {
    let out = diffdrive(args);
    assert!(
        out.status.success(),
        "diffdrive {args:?} failed:\n{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("UTF-8 temporary path")
}

/// One wheel under the neural controller in the Gauss-Seidel order of the loop: get the
/// wheel's omega, set the controller's inputs, get u, set the wheel's u, step both.
/// Returns (t, omega_ref, omega, u) at each communication point.
fn track(
    weights: Option<&Path>,
    h: f64,
    stop: f64,
    reference: impl Fn(f64) -> f64,
) -> Vec<(f64, f64, f64, f64)> {
    let wheel_fmu = open("WheelDrive");
    let ctrl_fmu = open("InverseNeuralController");
    let mut wheel = initialized(&wheel_fmu, "wheel", &[]);
    let mut ctrl = ctrl_fmu.instantiate("inn", false).unwrap();
    if let Some(w) = weights {
        ctrl.set_string(&[ctrl_fmu.vr("weights_file").unwrap()], &[path_str(w)])
            .unwrap();
    }
    ctrl.initialize(0.0, None).unwrap();
    let w_omega = wheel_fmu.vr("omega").unwrap();
    let w_u = wheel_fmu.vr("u").unwrap();
    let c_in = [
        ctrl_fmu.vr("omega_ref").unwrap(),
        ctrl_fmu.vr("omega").unwrap(),
    ];
    let c_u = ctrl_fmu.vr("u").unwrap();
    let n = (stop / h).round() as usize;
    let mut rows = Vec::with_capacity(n);
    for k in 0..n {
        let t = k as f64 * h;
        let omega = wheel.get_real(&[w_omega]).unwrap()[0];
        let r = reference(t);
        ctrl.set_real(&c_in, &[r, omega]).unwrap();
        let u = ctrl.get_real(&[c_u]).unwrap()[0];
        wheel.set_real(&[w_u], &[u]).unwrap();
        rows.push((t, r, omega, u));
        wheel.do_step(t, h).unwrap();
        ctrl.do_step(t, h).unwrap();
    }
    rows
}

/// The largest relative tracking error over `[from, to)`.
fn worst_error(rows: &[(f64, f64, f64, f64)], from: f64, to: f64) -> f64 {
    rows.iter()
        .filter(|r| r.0 >= from - 1e-9 && r.0 < to - 1e-9)
        .map(|&(_, r, w, _)| ((w - r) / r).abs())
        .fold(0.0, f64::max)
}

#[test]
fn tracks_single_wheel_steps_at_5_ms_and_1_ms() {
    // Up to 40 rad/s (1.9 V at steady state), then down to 15 rad/s.
    let reference = |t: f64| if t < 1.0 { 40.0 } else { 15.0 };
    for h in [0.005, 0.001] {
        let rows = track(None, h, 2.0, reference);
        let up = worst_error(&rows, 0.6, 1.0);
        let down = worst_error(&rows, 1.6, 2.0);
        assert!(
            up < 0.02 && down < 0.02,
            "h = {h}: omega is {:.1} % / {:.1} % off the reference after the steps settled",
            100.0 * up,
            100.0 * down
        );
        // The first sample asks for far more than 4 V: the output is saturated.
        assert_eq!(rows[0].3, 4.0);
        assert!(rows.iter().all(|r| (0.0..=4.0).contains(&r.3)));
    }
}

#[test]
fn train_command_reproduces_the_committed_weights() {
    let committed = committed_weights();
    let (file, _) = WeightsFile::load(&committed).unwrap_or_else(|e| panic!("{e}"));
    let info = file
        .training_info()
        .expect("the committed file has training metadata");
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("weights.json");
    let data = dir.path().join("wheel_drive.csv");
    let started = std::time::Instant::now();
    ok(&[
        "train",
        "--quiet",
        "--out",
        path_str(&out),
        "--data-out",
        path_str(&data),
    ]);
    let seconds = started.elapsed().as_secs_f64();
    let (again, _) = WeightsFile::load(&out).unwrap();
    let fresh = again.training_info().unwrap();
    assert_eq!(again.sizes, file.sizes);
    assert_eq!(fresh.seed, info.seed);
    assert_eq!(fresh.dataset.rows, info.dataset.rows);
    assert_eq!(fresh.dataset.comments, info.dataset.comments);
    let rel = (fresh.mse.test - info.mse.test).abs() / info.mse.test;
    assert!(
        rel < 0.05,
        "test MSE {:.4e} V^2 against the committed {:.4e} ({:.1} % apart); retrain with \
         `cargo run --release -- train` and commit the weights",
        fresh.mse.test,
        info.mse.test,
        100.0 * rel
    );
    eprintln!(
        "default training: {seconds:.1} s, test MSE {:.4e}",
        fresh.mse.test
    );
}

/// The packaged controller with its shipped weights replaced by `text` (None: removed).
fn with_shipped(text: Option<&str>) -> Fmu {
    let fmu = open("InverseNeuralController");
    let path = fmu.dir.join("resources").join("weights.json");
    match text {
        Some(t) => std::fs::write(&path, t).unwrap(),
        None => std::fs::remove_file(&path).unwrap(),
    }
    fmu
}

fn shipped_json() -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(committed_weights()).unwrap()).unwrap()
}

/// Kinds of bad weights file, each with what the message must name.
fn bad_weights() -> Vec<(&'static str, String, &'static str)> {
    let good = serde_json::to_string_pretty(&shipped_json()).unwrap();
    let edit = |f: &dyn Fn(&mut serde_json::Value)| {
        let mut v = shipped_json();
        f(&mut v);
        serde_json::to_string_pretty(&v).unwrap()
    };
    vec![
        (
            "corrupt JSON",
            good[..good.len() / 2].to_string(),
            "not valid JSON",
        ),
        (
            "wrong version",
            edit(&|v| v["version"] = 7.into()),
            "version 7 is not supported",
        ),
        (
            "wrong format",
            edit(&|v| v["format"] = "keras".into()),
            "the format is 'keras'",
        ),
        (
            "wrong input count",
            edit(&|v| {
                v["sizes"][0] = 4.into();
                v["inputs"].as_array_mut().unwrap().pop();
            }),
            "eq. (23) needs 5",
        ),
        (
            "sizes against the arrays",
            edit(&|v| v["sizes"][1] = 9.into()),
            "rows of weights for 9 neurons",
        ),
        (
            "NaN",
            good.replacen("\"biases\": [\n", "\"biases\": [\n NaN,", 1),
            "non-finite",
        ),
        (
            "zero scale",
            edit(&|v| v["output_scaling"]["scale"] = 0.0.into()),
            "must be positive",
        ),
    ]
}

#[test]
fn bad_shipped_weights_make_instantiate_return_null_with_the_reason() {
    let fmu = with_shipped(None);
    let e = fmu
        .instantiate("inn", false)
        .err()
        .expect("NULL without weights");
    assert!(
        e.contains("returned NULL") && e.contains("weights.json") && e.contains("No such file"),
        "{e}"
    );
    for (kind, text, expect) in bad_weights() {
        let fmu = with_shipped(Some(&text));
        let e = fmu
            .instantiate("inn", false)
            .err()
            .unwrap_or_else(|| panic!("{kind}: instantiated anyway"));
        assert!(
            e.contains("returned NULL") && e.contains("weights.json") && e.contains(expect),
            "{kind}: {e}"
        );
    }
    // The same file unchanged instantiates, so the cases above fail for their reason.
    let fmu = with_shipped(Some(&std::fs::read_to_string(committed_weights()).unwrap()));
    fmu.instantiate("inn", false).unwrap();
}

fn exit_init_error(inst: &mut Slave) -> String {
    inst.setup_experiment(0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.exit_initialization_mode()
        .expect_err("exit initialization fails")
        .to_string()
}

#[test]
fn weights_file_loads_a_users_own_weights_per_instance() {
    let dir = tempfile::tempdir().unwrap();
    let fmu = open("InverseNeuralController");
    let vr_file = fmu.vr("weights_file").unwrap();
    // A copy whose output is offset by 0.5 V: the instance that loads it outputs 0.5 V more.
    let own = dir.path().join("right wheel.json");
    let mut v = shipped_json();
    let offset = v["output_scaling"]["offset"].as_f64().unwrap();
    v["output_scaling"]["offset"] = (offset + 0.5).into();
    std::fs::write(&own, serde_json::to_string(&v).unwrap()).unwrap();
    let mut left = fmu.instantiate("left", false).unwrap();
    let mut right = fmu.instantiate("right", false).unwrap();
    right.set_string(&[vr_file], &[path_str(&own)]).unwrap();
    let mut uri_user = fmu.instantiate("uri", false).unwrap();
    let uri = format!("file://{}", path_str(&own).replace(' ', "%20"));
    uri_user.set_string(&[vr_file], &[&uri]).unwrap();
    let ins = [fmu.vr("omega_ref").unwrap(), fmu.vr("omega").unwrap()];
    let u = fmu.vr("u").unwrap();
    let mut outputs = vec![];
    for inst in [&mut left, &mut right, &mut uri_user] {
        inst.initialize(0.0, None).unwrap();
        inst.set_real(&ins, &[1.0, 0.0]).unwrap();
        outputs.push(inst.get_real(&[u]).unwrap()[0]);
    }
    assert!(outputs[0] > 0.1 && outputs[0] < 3.0, "{outputs:?}");
    assert!((outputs[1] - outputs[0] - 0.5).abs() < 1e-12, "{outputs:?}");
    assert_eq!(outputs[2], outputs[1]);
    assert_eq!(right.get_string(&[vr_file]).unwrap()[0], path_str(&own));

    // A bad weights_file fails leaving Initialization Mode, with the file and the reason.
    for (kind, text, expect) in bad_weights() {
        let bad = dir.path().join("bad.json");
        std::fs::write(&bad, text).unwrap();
        let mut inst = fmu.instantiate("bad", false).unwrap();
        inst.set_string(&[vr_file], &[path_str(&bad)]).unwrap();
        let e = exit_init_error(&mut inst);
        assert!(e.contains("bad.json") && e.contains(expect), "{kind}: {e}");
    }
    let mut inst = fmu.instantiate("missing", false).unwrap();
    inst.set_string(&[vr_file], &["/nonexistent/weights.json"])
        .unwrap();
    let e = exit_init_error(&mut inst);
    assert!(
        e.contains("/nonexistent/weights.json") && e.contains("No such file"),
        "{e}"
    );
}

#[test]
fn ts_must_match_the_sample_period_the_network_was_trained_at() {
    let fmu = open("InverseNeuralController");
    let mut inst = fmu.instantiate("inn", false).unwrap();
    inst.set_real(&[fmu.vr("Ts").unwrap()], &[0.002]).unwrap();
    let e = exit_init_error(&mut inst);
    assert!(e.contains("Ts = 0.002") && e.contains("dt = 0.005"), "{e}");
}

#[test]
fn bad_datasets_are_refused_with_file_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let mut good = String::from("# a log\ntime,u,omega\n");
    for k in 0..150 {
        good.push_str(&format!(
            "{},{},{}\n",
            k as f64 * 0.005,
            1.5,
            0.1 * k as f64
        ));
    }
    let lines: Vec<&str> = good.lines().collect();
    let replace = |n: usize, row: &str| {
        let mut l = lines.clone();
        l[n - 1] = row;
        l.join("\n")
    };
    let cases = [
        ("header", replace(2, "time,omega,u"), "line 2, column 2 (u)"),
        (
            "non-numeric",
            replace(20, "0.085,fast,1.7"),
            "line 20, column 2 (u): 'fast'",
        ),
        (
            "missing column",
            replace(20, "0.085,1.5"),
            "line 20, column 3 (omega)",
        ),
        (
            "NaN",
            replace(20, "0.085,1.5,NaN"),
            "line 20, column 3 (omega): 'NaN' is not a finite",
        ),
        (
            "time step",
            replace(20, "0.0851,1.5,1.7"),
            "line 20, column 1 (time)",
        ),
        (
            "too few rows",
            lines[..60].join("\n"),
            "line 60: the data ends after 58 rows",
        ),
    ];
    for (kind, text, expect) in cases {
        let path = dir.path().join(format!("{}.csv", kind.replace(' ', "_")));
        std::fs::write(&path, text).unwrap();
        let out = diffdrive(&[
            "train",
            "fit",
            "--quiet",
            "--data",
            path_str(&path),
            "--out",
            "/dev/null",
        ]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{kind}: accepted");
        assert!(
            stderr.contains(path_str(&path)) && stderr.contains(expect),
            "{kind}: {stderr}"
        );
    }
}

#[test]
fn the_seed_decides_the_weights_bit_for_bit() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("short.csv");
    ok(&[
        "train",
        "generate",
        "--duration",
        "6",
        "--out",
        path_str(&data),
    ]);
    let fit = |seed: &str, name: &str| {
        let out = dir.path().join(name);
        ok(&[
            "train",
            "fit",
            "--quiet",
            "--data",
            path_str(&data),
            "--seed",
            seed,
            "--max-iterations",
            "40",
            "--out",
            path_str(&out),
        ]);
        std::fs::read(out).unwrap()
    };
    let a = fit("7", "a.json");
    assert_eq!(a, fit("7", "b.json"), "same seed, same bytes");
    let c = fit("8", "c.json");
    assert_ne!(a, c);
    let weights = |bytes: &[u8]| {
        let (_, net) = WeightsFile::parse(std::str::from_utf8(bytes).unwrap()).unwrap();
        net.params()
    };
    assert_ne!(
        weights(&a),
        weights(&c),
        "different seed, different weights"
    );
    // The dataset of a seed is reproduced too, and another seed gives other data.
    let again = dir.path().join("again.csv");
    ok(&[
        "train",
        "generate",
        "--duration",
        "6",
        "--out",
        path_str(&again),
    ]);
    assert_eq!(
        std::fs::read(&data).unwrap(),
        std::fs::read(&again).unwrap()
    );
    let other = dir.path().join("other.csv");
    ok(&[
        "train",
        "generate",
        "--duration",
        "6",
        "--data-seed",
        "2",
        "--out",
        path_str(&other),
    ]);
    assert_ne!(
        std::fs::read(&data).unwrap(),
        std::fs::read(&other).unwrap()
    );
}

#[test]
fn a_saved_state_resumes_the_same_run() {
    // The state holds the network and the memory omega(k-1), omega(k-2), u(k-1).
    let fmu = open("InverseNeuralController");
    let mut inst = fmu.instantiate("inn", false).unwrap();
    inst.initialize(0.0, None).unwrap();
    let ins = [fmu.vr("omega_ref").unwrap(), fmu.vr("omega").unwrap()];
    let u = fmu.vr("u").unwrap();
    let run = |inst: &mut Slave, from: usize, n: usize| -> Vec<f64> {
        (from..from + n)
            .map(|k| {
                let t = k as f64 * 0.005;
                inst.set_real(&ins, &[30.0, 5.0 * k as f64]).unwrap();
                let out = inst.get_real(&[u]).unwrap()[0];
                inst.do_step(t, 0.005).unwrap();
                out
            })
            .collect()
    };
    run(&mut inst, 0, 4);
    let state = inst.get_state(None).unwrap();
    let bytes = inst.serialize_state(&state).unwrap();
    let first = run(&mut inst, 4, 4);
    inst.set_state(&state).unwrap();
    assert_eq!(run(&mut inst, 4, 4), first);
    let restored = inst.deserialize_state(&bytes).unwrap();
    inst.set_state(&restored).unwrap();
    assert_eq!(run(&mut inst, 4, 4), first);
    assert!(first.windows(2).any(|w| w[0] != w[1]), "{first:?}");
    inst.free_state(state).unwrap();
    inst.free_state(restored).unwrap();
}

#[test]
fn tau_z_generates_the_data_of_a_braked_wheel() {
    let dir = tempfile::tempdir().unwrap();
    let read = |tau_z: &str| {
        let path = dir.path().join(format!("d{tau_z}.csv"));
        ok(&[
            "train",
            "generate",
            "--duration",
            "5",
            "--tau-z",
            tau_z,
            "--out",
            path_str(&path),
        ]);
        let text = std::fs::read_to_string(&path).unwrap();
        let rows: Vec<(f64, f64)> = text
            .lines()
            .filter(|l| !l.starts_with('#') && !l.starts_with("time"))
            .map(|l| {
                let f: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
                (f[1], f[2])
            })
            .collect();
        (text, rows)
    };
    let (free_text, free) = read("0");
    let (braked_text, braked) = read("0.003");
    assert_eq!(free.len(), braked.len());
    assert!(
        free.iter().zip(&braked).all(|(a, b)| a.0 == b.0),
        "same voltage steps"
    );
    let mean = |r: &[(f64, f64)]| r.iter().map(|x| x.1).sum::<f64>() / r.len() as f64;
    assert!(
        mean(&braked) < mean(&free) - 1.0,
        "{} vs {}",
        mean(&braked),
        mean(&free)
    );
    assert!(braked_text.contains("tau_z = 0.003 N.m") && !free_text.contains("tau_z"));
}
