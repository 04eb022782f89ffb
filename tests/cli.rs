//! The `diffdrive` command line as a user meets it: numbers that cannot run are refused
//! with the option and the value (never an abort or a run without end), a cut or broken
//! system file is refused with its name and line, a dataset saved with a byte order mark
//! trains, an old output file stays whole when a run fails or is interrupted, the
//! temporary directories go with an interrupted run, and the streamed CSV is the bytes
//! the in-memory path writes.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use diffdrive::master::{Options, Simulation};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_diffdrive"))
}

fn diffdrive(args: &[&str]) -> Output {
    bin()
        .args(args)
        .output()
        .expect("the diffdrive binary runs")
}

fn report(out: &Output) -> String {
    format!(
        "status {:?}\nstdout: {}\nstderr: {}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    )
}

/// Refused as a user error: exit status 1 or 2 (not a signal, not an abort), and the
/// message has every one of `needles`.
fn refused(args: &[&str], needles: &[&str]) {
    let out = diffdrive(args);
    let code = out.status.code();
    assert!(
        matches!(code, Some(1) | Some(2)),
        "diffdrive {args:?} should be refused with status 1 or 2:\n{}",
        report(&out)
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    for n in needles {
        assert!(
            stderr.contains(n),
            "diffdrive {args:?}: '{n}' not in:\n{stderr}"
        );
    }
}

fn s(p: &Path) -> &str {
    p.to_str().expect("UTF-8 path")
}

fn pi_loop() -> PathBuf {
    common::ssp_file("pi_loop")
}

/// A dataset of `rows` rows at 5 ms: a first-order wheel under voltage steps.
fn dataset(rows: usize) -> String {
    let mut t = String::from("time,u,omega\n");
    let (mut w, mut u) = (0.0, 0.0);
    for k in 0..rows {
        if k % 37 == 0 {
            u = ((k * 7919) % 400) as f64 / 100.0;
        }
        t.push_str(&format!("{},{},{}\n", k as f64 * 0.005, u, w));
        w = 0.96 * w + 0.7 * u;
    }
    t
}

#[test]
fn numbers_that_cannot_run_are_refused_with_the_option_and_value() {
    let ssp = pi_loop();
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.csv");
    let sim = |extra: &[&str], needles: &[&str]| {
        let mut args = vec!["simulate", s(&ssp), "-o", s(&out)];
        args.extend_from_slice(extra);
        refused(&args, needles);
        assert!(!out.exists(), "{extra:?} wrote {}", out.display());
    };
    sim(
        &["--step=1e-12"],
        &["--step 1e-12", "1e13 communication points", "at most 1e9"],
    );
    sim(
        &["--step=1e-20"],
        &["--step 1e-20", "1e21 communication points"],
    );
    sim(&["--stop=inf"], &["'inf'", "--stop", "finite"]);
    sim(&["--stop=nan"], &["'nan'", "--stop", "finite"]);
    sim(
        &["--stop=1e12"],
        &["--stop 1e12", "1e15 communication points"],
    );
    sim(&["--step=0"], &["'0'", "--step", "positive"]);
    sim(&["--step", "-0.001"], &["'-0.001'", "--step", "positive"]);
    sim(&["--step=100"], &["--step 100", "longer than the run"]);
    sim(&["--every=0"], &["'0'", "--every", "at least 1"]);
    sim(&["--every", "-2"], &["'-2'", "--every", "at least 1"]);
    // A negative value parses without `=` and is refused for what it is.
    sim(
        &["--stop", "-1"],
        &["--stop -1", "not after the start time 0"],
    );

    let data = dir.path().join("data.csv");
    let generate = |extra: &[&str], needles: &[&str]| {
        let mut args = vec!["train", "generate", "--out", s(&data)];
        args.extend_from_slice(extra);
        refused(&args, needles);
        assert!(!data.exists());
    };
    generate(
        &["--duration=1e9"],
        &[
            "--duration 1e9 s at --dt 0.005 s is 2e11 samples",
            "at most 1e7",
        ],
    );
    generate(
        &["--dt=1e-9"],
        &["--dt 1e-9 s is 6e10 samples", "at most 1e7"],
    );
    generate(&["--dt", "-0.005"], &["'-0.005'", "--dt", "positive"]);
    generate(&["--duration=nan"], &["'nan'", "--duration", "finite"]);
    generate(&["--hold-max", "-1"], &["'-1'", "--hold-max", "positive"]);
    generate(
        &["--u-min", "-1", "--u-max", "-2"],
        &["--u-min -1 .. --u-max -2"],
    );

    let weights = dir.path().join("w.json");
    let train_data = dir.path().join("train.csv");
    std::fs::write(&train_data, dataset(2000)).unwrap();
    let fit = |extra: &[&str], needles: &[&str]| {
        let mut args = vec![
            "train",
            "fit",
            "--quiet",
            "--data",
            s(&train_data),
            "-o",
            s(&weights),
        ];
        args.extend_from_slice(extra);
        refused(&args, needles);
        assert!(!weights.exists());
    };
    fit(
        &["--hidden", "100000"],
        &["--hidden 100000", "5-100000-1", "at most 4 GB"],
    );
    fit(&["--hidden", "8,0"], &["'0'", "--hidden", "at least 1"]);
    fit(
        &["--split", "0.7,nan,0.15"],
        &["'nan'", "--split", "finite"],
    );
    fit(
        &["--split", "0.5,0.3,0.3"],
        &["--split 0.5,0.3,0.3", "sum to 1"],
    );
    fit(&["--patience", "0"], &["'0'", "--patience"]);
    // `train` alone says it before generating an hour of data.
    refused(
        &["train", "--hidden", "100000", "--data-out", s(&data)],
        &["--hidden 100000", "at most 4 GB"],
    );
    assert!(!data.exists());
}

#[test]
fn the_help_states_the_bounds() {
    let help = |args: &[&str]| String::from_utf8_lossy(&diffdrive(args).stdout).into_owned();
    assert!(help(&["simulate", "--help"]).contains("at most 1e9 communication points"));
    assert!(help(&["train", "generate", "--help"]).contains("at most 1e7 samples"));
    assert!(help(&["train", "fit", "--help"]).contains("at most 4 GB"));
}

/// The shipped PI loop unpacked into a folder: `SystemStructure.ssd` beside `resources/`.
fn unpacked_pi_loop(dir: &Path) -> PathBuf {
    let file = std::fs::File::open(pi_loop()).unwrap();
    zip::ZipArchive::new(file).unwrap().extract(dir).unwrap();
    dir.join("SystemStructure.ssd")
}

#[test]
fn a_cut_or_broken_system_file_is_refused_with_its_name_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let ssd = unpacked_pi_loop(dir.path());
    let whole = std::fs::read_to_string(&ssd).unwrap();
    let out = dir.path().join("out.csv");
    let run = |name: &str, text: &str, needles: &[&str]| {
        let path = dir.path().join(name);
        std::fs::write(&path, text).unwrap();
        let mut all = vec![s(&path)];
        all.extend_from_slice(needles);
        refused(&["simulate", s(&path), "-o", s(&out)], &all);
    };
    // Cut after the default experiment: everything a run needs is there, and it is
    // still refused.
    let end = whole.rfind("</ssd:SystemStructureDescription>").unwrap();
    let lines = whole[..end].trim_end().lines().count();
    run(
        "cut.ssd",
        &whole[..end],
        &[
            &format!("cut.ssd:{lines}: the file ends inside <ssd:SystemStructureDescription>"),
            "truncated",
        ],
    );
    run("half.ssd", &whole[..whole.len() / 2], &["half.ssd:"]);
    let experiment = whole
        .lines()
        .position(|l| l.contains("<ssd:DefaultExperiment"))
        .unwrap()
        + 1;
    let stop = whole
        .lines()
        .nth(experiment - 1)
        .unwrap()
        .split("stopTime=\"")
        .nth(1)
        .unwrap()
        .split('"')
        .next()
        .unwrap()
        .to_string();
    for bad in ["NaN", "inf", "-10"] {
        let text = whole.replace(
            &format!("stopTime=\"{stop}\""),
            &format!("stopTime=\"{bad}\""),
        );
        run(
            "times.ssd",
            &text,
            &[&format!(
                "times.ssd:{experiment}: stopTime=\"{bad}\" must be a finite"
            )],
        );
    }
    let text = whole.replace("startTime=\"0\"", "startTime=\"NaN\"");
    run(
        "start.ssd",
        &text,
        &[&format!("start.ssd:{experiment}: startTime=\"NaN\"")],
    );
    let text = whole.replace("baseStepSize=\"0.001\"", "baseStepSize=\"-0.001\"");
    run("step.ssd", &text, &["step.ssd:", "baseStepSize=\"-0.001\""]);
    assert!(!out.exists());
    // The whole file runs.
    let ok = diffdrive(&["simulate", s(&ssd), "--stop", "0.1", "-o", s(&out)]);
    assert!(ok.status.success(), "{}", report(&ok));
}

#[test]
fn a_dataset_with_a_byte_order_mark_trains() {
    let dir = tempfile::tempdir().unwrap();
    let plain = dir.path().join("plain.csv");
    let bom = dir.path().join("excel.csv");
    std::fs::write(&plain, dataset(600)).unwrap();
    std::fs::write(&bom, format!("\u{feff}{}", dataset(600))).unwrap();
    let fit = |data: &Path, out: &Path| {
        let o = diffdrive(&[
            "train",
            "fit",
            "--quiet",
            "--max-iterations",
            "3",
            "--data",
            s(data),
            "-o",
            s(out),
        ]);
        assert!(o.status.success(), "{}", report(&o));
        let w: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap();
        w["layers"].clone()
    };
    let a = fit(&plain, &dir.path().join("a.json"));
    let b = fit(&bom, &dir.path().join("b.json"));
    assert!(!a.is_null());
    assert_eq!(a, b, "the byte order mark changes nothing");
}

/// The names in `dir`.
fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

/// Waits until `ready` holds (or the child ended), at most 60 s.
fn wait_until(child: &mut Child, ready: impl Fn() -> bool) {
    let start = Instant::now();
    while !ready() {
        if child.try_wait().unwrap().is_some() {
            panic!("the run ended before it could be interrupted");
        }
        assert!(start.elapsed() < Duration::from_secs(60), "never ready");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn signal(child: &Child, name: &str) {
    let ok = Command::new("kill")
        .args([format!("-{name}"), child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
}

/// Ctrl-C while a large system file is read (150 MB of a vendor's annotation, inside an
/// `.ssp`) ends the load at once, before any run, and removes the unpacked archive.
#[test]
fn an_interrupt_during_the_load_ends_it_and_leaves_no_temporary_files() {
    let work = tempfile::tempdir().unwrap();
    let unpacked = work.path().join("unpacked");
    let ssd = std::fs::read_to_string(unpacked_pi_loop(&unpacked)).unwrap();
    let vendor = format!(
        "<ssd:Annotations><ssc:Annotation type=\"com.example\">{}</ssc:Annotation></ssd:Annotations></ssd:SystemStructureDescription>",
        "<v a=\"1\"/>\n".repeat(12_000_000)
    );
    let big = ssd.replace("</ssd:SystemStructureDescription>", &vendor);
    let ssp = work.path().join("big.ssp");
    let mut zip = zip::ZipWriter::new(std::fs::File::create(&ssp).unwrap());
    // Stored: deflating 150 MB in a test build takes seconds.
    let opts = zip::write::SimpleFileOptions::default()
        .compression_method(zip::CompressionMethod::Stored)
        .large_file(true);
    zip.start_file("SystemStructure.ssd", opts).unwrap();
    std::io::Write::write_all(&mut zip, big.as_bytes()).unwrap();
    // The FMUs under resources/, and the parameter sets under resources/parameters/.
    for dir in ["resources", "resources/parameters"] {
        for e in std::fs::read_dir(unpacked.join(dir)).unwrap() {
            let path = e.unwrap().path();
            if path.is_dir() {
                continue;
            }
            let name = format!("{dir}/{}", path.file_name().unwrap().to_string_lossy());
            zip.start_file(name, opts).unwrap();
            std::io::Write::write_all(&mut zip, &std::fs::read(&path).unwrap()).unwrap();
        }
    }
    zip.finish().unwrap();
    let size = big.len() as u64;
    drop(big);
    let tmp = tempfile::tempdir().unwrap();
    let out = work.path().join("out.csv");
    let mut child = bin()
        .args(["simulate", s(&ssp), "--stop", "0.01", "-o", s(&out)])
        .env("TMPDIR", tmp.path())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The system file is unpacked whole: the reading has begun.
    let reading = || {
        std::fs::read_dir(tmp.path()).unwrap().any(|e| {
            let e = e.unwrap();
            let ssd = e.path().join("SystemStructure.ssd");
            e.file_name()
                .to_string_lossy()
                .starts_with("diffdrive-ssp-")
                && std::fs::metadata(ssd).is_ok_and(|m| m.len() == size)
        })
    };
    wait_until(&mut child, reading);
    signal(&child, "INT");
    let done = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted while reading it"), "{stderr}");
    assert!(names(tmp.path()).is_empty(), "{:?}", names(tmp.path()));
    assert!(!out.exists());
}

#[test]
fn an_interrupted_simulation_leaves_the_old_output_and_no_temporary_files() {
    let ssp = pi_loop();
    for sig in ["TERM", "INT"] {
        let tmp = tempfile::tempdir().unwrap();
        let work = tempfile::tempdir().unwrap();
        let out = work.path().join("run.csv");
        let old = b"time,robot.x\n0,1\n".repeat(1000);
        std::fs::write(&out, &old).unwrap();
        let mut child = bin()
            .args(["simulate", s(&ssp), "--stop", "3600", "-o", s(&out)])
            .env("TMPDIR", tmp.path())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        // Streaming has begun: the temporary file beside the output has rows.
        let streaming = || {
            std::fs::read_dir(work.path()).unwrap().any(|e| {
                let e = e.unwrap();
                e.file_name().to_string_lossy().ends_with(".tmp")
                    && e.metadata().unwrap().len() > 100_000
            })
        };
        wait_until(&mut child, streaming);
        assert!(
            names(tmp.path())
                .iter()
                .any(|n| n.starts_with("diffdrive-")),
            "the run unpacks into TMPDIR: {:?}",
            names(tmp.path())
        );
        signal(&child, sig);
        let done = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&done.stderr);
        assert_eq!(done.status.code(), Some(130), "SIG{sig}: {stderr}");
        assert!(stderr.contains("interrupted"), "{stderr}");
        assert_eq!(std::fs::read(&out).unwrap(), old, "SIG{sig}: the old file");
        assert_eq!(names(work.path()), ["run.csv"], "SIG{sig}: no partial file");
        assert!(
            names(tmp.path()).is_empty(),
            "SIG{sig}: left in TMPDIR: {:?}",
            names(tmp.path())
        );
    }
}

/// `diffdrive simulate` on the PI loop for an hour of simulated time, unpacking into
/// `tmp`, once its run has begun.
fn simulating_into(tmp: &Path, out: &Path) -> Child {
    let ssp = pi_loop();
    let mut child = bin()
        .args(["simulate", s(&ssp), "--stop", "3600", "-o", s(out)])
        .env("TMPDIR", tmp)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let dir = out.parent().unwrap().to_path_buf();
    wait_until(&mut child, || {
        std::fs::read_dir(&dir).unwrap().any(|e| {
            let e = e.unwrap();
            e.file_name().to_string_lossy().ends_with(".tmp") && e.metadata().unwrap().len() > 0
        })
    });
    assert!(
        names(tmp).iter().any(|n| n.starts_with("diffdrive-")),
        "the run unpacks into TMPDIR: {:?}",
        names(tmp)
    );
    child
}

#[test]
fn a_second_interrupt_ends_the_run_at_once_and_still_removes_the_temporary_files() {
    // The second signal ends the process from the handler, before the run unwinds: the
    // child is stopped while both arrive, so the handler sees them back to back.
    let mut at_once = 0;
    for _ in 0..5 {
        let tmp = tempfile::tempdir().unwrap();
        let work = tempfile::tempdir().unwrap();
        let child = simulating_into(tmp.path(), &work.path().join("run.csv"));
        signal(&child, "STOP");
        signal(&child, "INT");
        // Not coalesced with the first, as a second SIGINT pending beside it would be.
        signal(&child, "TERM");
        signal(&child, "CONT");
        let done = child.wait_with_output().unwrap();
        let stderr = String::from_utf8_lossy(&done.stderr);
        assert_eq!(done.status.code(), Some(130), "{stderr}");
        assert!(
            names(tmp.path()).is_empty(),
            "left in TMPDIR: {:?} ({stderr})",
            names(tmp.path())
        );
        // Neither the partial output beside run.csv (which never existed).
        assert!(names(work.path()).is_empty(), "{:?}", names(work.path()));
        // The run's own unwinding prints "error: interrupted at t = ...".
        at_once += usize::from(!stderr.contains("interrupted"));
        if at_once > 0 {
            break;
        }
    }
    assert!(at_once > 0, "the second signal never ended the run at once");

    // Two SIGINTs a moment apart, as a user presses Ctrl-C twice.
    let tmp = tempfile::tempdir().unwrap();
    let work = tempfile::tempdir().unwrap();
    let child = simulating_into(tmp.path(), &work.path().join("run.csv"));
    signal(&child, "INT");
    signal(&child, "INT");
    let done = child.wait_with_output().unwrap();
    assert_eq!(done.status.code(), Some(130), "{}", report(&done));
    assert!(names(tmp.path()).is_empty(), "{:?}", names(tmp.path()));
    assert!(names(work.path()).is_empty(), "{:?}", names(work.path()));
}

#[test]
fn sigquit_interrupts_a_run_as_sigterm_does() {
    let tmp = tempfile::tempdir().unwrap();
    let work = tempfile::tempdir().unwrap();
    let out = work.path().join("run.csv");
    std::fs::write(&out, "old").unwrap();
    let child = simulating_into(tmp.path(), &out);
    signal(&child, "QUIT");
    let done = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    // Not the default action (a core dump, status None).
    assert_eq!(done.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted"), "{stderr}");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "old");
    assert_eq!(names(work.path()), ["run.csv"], "no partial file");
    assert!(names(tmp.path()).is_empty(), "{:?}", names(tmp.path()));
}

#[test]
fn an_interrupted_generator_leaves_the_old_dataset_and_no_temporary_files() {
    common::fmu_file("WheelDrive");
    let tmp = tempfile::tempdir().unwrap();
    let work = tempfile::tempdir().unwrap();
    let out = work.path().join("data.csv");
    std::fs::write(&out, "old").unwrap();
    let mut child = bin()
        .args(["train", "generate", "--duration", "40000", "--out", s(&out)])
        .env("TMPDIR", tmp.path())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    wait_until(&mut child, || {
        names(tmp.path())
            .iter()
            .any(|n| n.starts_with("diffdrive-fmu-"))
    });
    std::thread::sleep(Duration::from_millis(100));
    signal(&child, "TERM");
    let done = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(130), "{stderr}");
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "old");
    assert_eq!(names(work.path()), ["data.csv"]);
    assert!(names(tmp.path()).is_empty(), "{:?}", names(tmp.path()));
}

#[test]
fn a_failed_run_leaves_the_old_output_whole() {
    let dir = tempfile::tempdir().unwrap();
    let ssd = unpacked_pi_loop(dir.path());
    let out = dir.path().join("old.csv");
    std::fs::write(&out, "the old results\n").unwrap();
    // A system that fails while loading, with the output already there.
    let broken = dir.path().join("broken.ssd");
    let whole = std::fs::read_to_string(&ssd).unwrap();
    std::fs::write(&broken, whole.replace("resources/", "missing/")).unwrap();
    // (the first file it misses is a parameter set's)
    refused(
        &["simulate", s(&broken), "-o", s(&out)],
        &["missing/parameters/", "No such file"],
    );
    // A fit refused after reading its data.
    let data = dir.path().join("short.csv");
    std::fs::write(&data, dataset(120)).unwrap();
    refused(
        &[
            "train",
            "fit",
            "--quiet",
            "--data",
            s(&data),
            "--split",
            "0.9,0.05,0.05",
            "-o",
            s(&out),
        ],
        &["at least 10"],
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "the old results\n");
    let mut left = names(dir.path());
    left.retain(|n| n.ends_with(".tmp"));
    assert!(left.is_empty(), "{left:?}");
}

#[test]
fn a_replaced_output_keeps_its_mode_and_dev_null_stays_a_device() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out.csv");
    std::fs::write(&out, "old").unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&out, std::fs::Permissions::from_mode(0o640)).unwrap();
    }
    let ok = diffdrive(&["simulate", s(&pi_loop()), "--stop", "0.05", "-o", s(&out)]);
    assert!(ok.status.success(), "{}", report(&ok));
    assert!(std::fs::read_to_string(&out).unwrap().starts_with("time,"));
    #[cfg(unix)]
    {
        use std::os::unix::fs::{FileTypeExt, PermissionsExt};
        let mode = std::fs::metadata(&out).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, 0o640);
        let ok = diffdrive(&[
            "simulate",
            s(&pi_loop()),
            "--stop",
            "0.05",
            "-o",
            "/dev/null",
        ]);
        assert!(ok.status.success(), "{}", report(&ok));
        let dev = std::fs::metadata("/dev/null").unwrap().file_type();
        assert!(dev.is_char_device());
    }
    assert_eq!(names(dir.path()), ["out.csv"]);
}

#[cfg(unix)]
#[test]
fn a_new_output_gets_the_mode_of_the_users_umask() {
    use std::os::unix::fs::PermissionsExt;
    let dir = tempfile::tempdir().unwrap();
    for (umask, want) in [("022", 0o644), ("027", 0o640), ("077", 0o600)] {
        let out = dir.path().join(format!("new-{umask}.csv"));
        let status = std::process::Command::new("sh")
            .arg("-c")
            .arg(format!(
                "umask {umask} && exec \"$0\" simulate \"$1\" --stop 0.05 -o \"$2\""
            ))
            .arg(env!("CARGO_BIN_EXE_diffdrive"))
            .arg(pi_loop())
            .arg(&out)
            .status()
            .unwrap();
        assert!(status.success());
        let mode = std::fs::metadata(&out).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode, want, "umask {umask}");
    }
}

#[test]
fn the_streamed_csv_is_the_in_memory_csv() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = pi_loop();
    for (record, every) in [(None, "1"), (Some("robot.x,navigator.rho,pi_R.u"), "7")] {
        let streamed = dir.path().join("streamed.csv");
        let mut args = vec!["simulate", s(&ssp), "--stop", "3", "--every", every];
        if let Some(r) = record {
            args.extend(["--record", r]);
        }
        args.extend(["-o", s(&streamed)]);
        let ok = diffdrive(&args);
        assert!(ok.status.success(), "{}", report(&ok));
        let options = Options {
            stop_time: Some(3.0),
            record: record.map(|r| r.split(',').map(String::from).collect()),
            record_every: every.parse().unwrap(),
            ..Options::default()
        };
        let rec = Simulation::load(&ssp, options)
            .unwrap()
            .run_in_memory()
            .unwrap();
        let in_memory = dir.path().join("in_memory.csv");
        let header: Vec<&str> = rec.header.iter().map(String::as_str).collect();
        diffdrive::output::write_csv(&in_memory, &header, &rec.rows).unwrap();
        let a = std::fs::read(&streamed).unwrap();
        assert!(a.len() > 1000);
        assert!(
            a == std::fs::read(&in_memory).unwrap(),
            "{record:?}: the streamed file differs"
        );
    }
}

#[test]
fn a_sweep_writes_one_row_per_run_and_a_bad_spec_leaves_the_old_table() {
    let dir = tempfile::tempdir().unwrap();
    let spec = dir.path().join("spec.toml");
    let out = dir.path().join("table.csv");
    let system = s(&pi_loop()).to_string();
    std::fs::write(
        &spec,
        format!(
            "system = '{system}'\nstop = 0.5\nmetrics = ['final:robot.x', 'energy']\n\
             [[parameters]]\nname = 'robot.M'\nvalues = [0.4, 0.6]\n\
             [[parameters]]\nname = 'robot.x0'\ngrid = {{ from = 0.0, to = 1.0, count = 3 }}\n"
        ),
    )
    .unwrap();
    let traj = dir.path().join("runs");
    let run = diffdrive(&[
        "sweep",
        s(&spec),
        "-o",
        s(&out),
        "--threads",
        "2",
        "--trajectories",
        s(&traj),
    ]);
    assert!(run.status.success(), "{}", report(&run));
    // One trajectory per run, each starting at its own x0.
    for (k, x0) in [(0, 0.0), (1, 0.5), (5, 1.0)] {
        let t = std::fs::read_to_string(traj.join(format!("run_{k}.csv"))).unwrap();
        let mut lines = t.lines();
        let header: Vec<&str> = lines.next().unwrap().split(',').collect();
        let ix = header.iter().position(|h| *h == "robot.x").unwrap();
        let first: Vec<&str> = lines.next().unwrap().split(',').collect();
        assert_eq!(first[ix].parse::<f64>().unwrap(), x0, "run {k}");
        assert_eq!(
            t.lines().count(),
            502,
            "run {k}: 0.5 s at 1 ms and the header"
        );
    }
    let text = std::fs::read_to_string(&out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "run,robot.M,robot.x0,final:robot.x,energy,error");
    assert_eq!(lines.len(), 7, "{text}");
    // Run 4 is M = 0.6 (outer), x0 = 0.5 (inner); the robot starts at its x0.
    let cells: Vec<&str> = lines[5].split(',').collect();
    assert_eq!(&cells[..3], ["4", "0.6", "0.5"]);
    assert!(cells[5].is_empty(), "{}", lines[5]);

    // A bad spec: refused naming the file, line and field; the old table stays.
    std::fs::write(
        &spec,
        format!("system = '{system}'\nsamples = 2\nsamlpes = 3\n"),
    )
    .unwrap();
    refused(
        &["sweep", s(&spec), "-o", s(&out)],
        &[s(&spec), "line 3", "unknown field `samlpes`"],
    );
    std::fs::write(
        &spec,
        format!("system = '{system}'\n[[parameters]]\nname = 'robot.M'\nvalues = [0.5, 0]\n"),
    )
    .unwrap();
    refused(
        &["sweep", s(&spec), "-o", s(&out)],
        &["parameter 'robot.M'", "= 0 is outside its declared range"],
    );
    assert_eq!(std::fs::read_to_string(&out).unwrap(), text);
}

/// `-o` naming an input (the archive, a link to it, an unpacked system's FMU, a sweep's
/// specification or system), a directory or a missing folder is refused before anything
/// runs, and the input stays byte for byte; a variable recorded twice is refused by name.
#[test]
fn an_output_that_would_destroy_an_input_is_refused_before_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let ssp = dir.path().join("pi_loop.ssp");
    std::fs::copy(pi_loop(), &ssp).unwrap();
    let original = std::fs::read(&ssp).unwrap();
    let link = dir.path().join("link.ssp");
    std::os::unix::fs::symlink(&ssp, &link).unwrap();
    let simulate = |system: &Path, out: &Path| {
        ["simulate", s(system), "--stop", "0.01", "-o", s(out)]
            .map(String::from)
            .to_vec()
    };
    let refuse = |args: Vec<String>, needle: &str| {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        refused(&args, &[needle]);
    };
    refuse(simulate(&ssp, &ssp), "writing it would destroy it");
    refuse(simulate(&ssp, &link), "writing it would destroy it");
    refuse(simulate(&link, &ssp), "writing it would destroy it");
    assert_eq!(
        std::fs::read(&ssp).unwrap(),
        original,
        "the archive changed"
    );

    let unpacked = dir.path().join("unpacked");
    let ssd = unpacked_pi_loop(&unpacked);
    let fmu = unpacked.join("resources").join("DiffDriveRobot.fmu");
    let fmu_bytes = std::fs::read(&fmu).unwrap();
    refuse(simulate(&ssd, &fmu), "writing it would destroy it");
    refuse(simulate(&ssd, &ssd), "writing it would destroy it");
    assert_eq!(std::fs::read(&fmu).unwrap(), fmu_bytes, "the FMU changed");
    // A parameter file the unpacked system reads is an input too.
    let ssv = unpacked.join("resources").join("robot.ssv");
    let ssv_text = "<ssv:ParameterSet version=\"1.0\" name=\"robot\" \
         xmlns:ssv=\"http://ssp-standard.org/SSP1/SystemStructureParameterValues\">\
         <ssv:Parameters><ssv:Parameter name=\"M\"><ssv:Real value=\"5\"/></ssv:Parameter>\
         </ssv:Parameters></ssv:ParameterSet>";
    std::fs::write(&ssv, ssv_text).unwrap();
    let with_file = std::fs::read_to_string(&ssd).unwrap().replacen(
        "<ssd:System name=\"PiLoop\">",
        "<ssd:System name=\"PiLoop\"><ssd:ParameterBindings><ssd:ParameterBinding \
         source=\"resources/robot.ssv\" prefix=\"robot.\"/></ssd:ParameterBindings>",
        1,
    );
    std::fs::write(&ssd, with_file).unwrap();
    refuse(simulate(&ssd, &ssv), "writing it would destroy it");
    assert_eq!(std::fs::read_to_string(&ssv).unwrap(), ssv_text);

    refuse(simulate(&ssp, dir.path()), "is a directory");
    refuse(
        simulate(&ssp, &dir.path().join("no/such/folder.csv")),
        "does not exist",
    );
    let twice = [
        "simulate",
        s(&ssp),
        "--stop",
        "0.01",
        "--record",
        "robot.x,robot.x",
    ];
    let out = dir.path().join("twice.csv");
    refused(
        &[&twice[..], &["-o", s(&out)]].concat(),
        &["'robot.x' is named twice"],
    );
    assert!(!out.exists(), "a refused run wrote its output");

    let spec = dir.path().join("spec.toml");
    let text = format!(
        "system = \"{}\"\nstop = 0.01\nmetrics = [\"max:robot.x\"]\n[[parameters]]\nname = \
         \"robot.M\"\nvalues = [0.5]\n",
        s(&ssp)
    );
    std::fs::write(&spec, &text).unwrap();
    refused(
        &["sweep", s(&spec), "-o", s(&spec)],
        &["writing it would destroy it"],
    );
    refused(
        &["sweep", s(&spec), "-o", s(&ssp)],
        &["writing it would destroy it"],
    );
    assert_eq!(
        std::fs::read_to_string(&spec).unwrap(),
        text,
        "the spec changed"
    );
    assert_eq!(
        std::fs::read(&ssp).unwrap(),
        original,
        "the archive changed"
    );
    // The same command to a new file runs.
    let ok = diffdrive(&["sweep", s(&spec), "-o", s(&dir.path().join("table.csv"))]);
    assert!(ok.status.success(), "{}", report(&ok));
}

/// Ctrl-C inside one long step of the model-exchange solver (the whole run one
/// communication interval of tiny fixed steps) ends the run there, not at the next point.
#[test]
fn an_interrupt_inside_a_model_exchange_interval_ends_the_run() {
    let ssp = common::ssp_file("pi_loop_all_me");
    let work = tempfile::tempdir().unwrap();
    let out = work.path().join("run.csv");
    let mut child = bin()
        .args(["simulate", s(&ssp), "--stop", "3600", "--step", "3600"])
        .args(["--solver", "rk4", "--solver-step", "1e-7", "-o", s(&out)])
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = || {
        std::fs::read_dir(work.path())
            .unwrap()
            .any(|e| e.unwrap().file_name().to_string_lossy().ends_with(".tmp"))
    };
    wait_until(&mut child, started);
    std::thread::sleep(Duration::from_millis(300));
    let sent = Instant::now();
    signal(&child, "INT");
    let done = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&done.stderr);
    assert_eq!(done.status.code(), Some(130), "{stderr}");
    assert!(stderr.contains("interrupted at t = "), "{stderr}");
    assert!(
        sent.elapsed() < Duration::from_secs(10),
        "took {:?}",
        sent.elapsed()
    );
    assert_eq!(names(work.path()), Vec::<String>::new(), "no partial file");
}
