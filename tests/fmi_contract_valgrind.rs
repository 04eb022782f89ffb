//! The packaged FMUs' linux64 binaries under valgrind's memcheck: the C driver of
//! tests/wine/driver.c, built with the system's C compiler as tests/windows.rs builds it,
//! through a co-simulation sequence (its `contract` command: wrong calls, a run, FMU states
//! saved, restored, serialized, corrupt bytes refused) and a model-exchange one
//! (`exchange`: initialization, event iteration, an integration with its events, the
//! Jacobian, an FMU state, the wrong calls) of each plant and of the PI controller. Every
//! run must end with no memcheck error and no definite leak.
//!
//! Skipped, saying so, only when valgrind is not installed (scripts/test.sh installs it).

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use diffdrive::importer::ModelDescription;
use diffdrive::importer::description::{Causality, VarType};

/// The plants and one controller; the inputs of the model-exchange run, whose plant
/// currents start at the 1 A limit and leave it when the driver drops them halfway.
const FMUS: &[(&str, &[(&str, f64)])] = &[
    ("DiffDriveRobot", &[("u_R", 4.0), ("u_L", 2.0)]),
    ("WheelDrive", &[("u", 4.0)]),
    ("PiWheelController", &[("omega_ref", 10.0), ("omega", 4.0)]),
];

fn on_path(name: &str) -> Option<PathBuf> {
    std::env::split_paths(&std::env::var_os("PATH")?)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

/// tests/wine/driver.c for Linux, with debug information for valgrind's reports.
fn driver(dir: &Path) -> PathBuf {
    let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/wine/driver.c");
    let out = dir.join("driver");
    let cc = std::env::var_os("CC").unwrap_or_else(|| "cc".into());
    let status = Command::new(cc)
        .args(["-O1", "-g", "-Wall", "-Wextra", "-Werror", "-std=c99"])
        .arg("-D_DEFAULT_SOURCE")
        .arg("-o")
        .arg(&out)
        .arg(&src)
        .arg("-ldl")
        .status()
        .expect("a C compiler (cc) is needed for this test");
    assert!(status.success(), "cc failed on {}", src.display());
    out
}

fn list(vrs: impl IntoIterator<Item = u32>) -> String {
    let v: Vec<String> = vrs.into_iter().map(|r| r.to_string()).collect();
    if v.is_empty() {
        "-".into()
    } else {
        v.join(",")
    }
}

/// What memcheck found in one run: its error count and the bytes definitely lost.
struct Findings {
    errors: usize,
    definitely_lost: usize,
}

/// The numbers of memcheck's summary lines in `log`.
fn findings(log: &str) -> Findings {
    let number_after = |key: &str| -> Option<usize> {
        let line = log.lines().rev().find(|l| l.contains(key))?;
        let rest = &line[line.find(key)? + key.len()..];
        rest.split_whitespace()
            .next()?
            .replace(',', "")
            .parse()
            .ok()
    };
    Findings {
        errors: number_after("ERROR SUMMARY:").expect("memcheck's ERROR SUMMARY line"),
        // Absent when no block was leaked ("All heap blocks were freed").
        definitely_lost: number_after("definitely lost:").unwrap_or(0),
    }
}

#[test]
fn the_summary_reader_sees_errors_and_leaks() {
    let log = "==1== LEAK SUMMARY:\n==1==    definitely lost: 1,024 bytes in 2 blocks\n\
               ==1== ERROR SUMMARY: 3 errors from 2 contexts (suppressed: 0 from 0)\n";
    let f = findings(log);
    assert_eq!((f.errors, f.definitely_lost), (3, 1024));
    let clean = "==1== All heap blocks were freed -- no leaks are possible\n\
                 ==1== ERROR SUMMARY: 0 errors from 0 contexts (suppressed: 0 from 0)\n";
    let f = findings(clean);
    assert_eq!((f.errors, f.definitely_lost), (0, 0));
}

#[test]
fn co_simulation_and_model_exchange_are_clean_under_memcheck() {
    let Some(valgrind) = on_path("valgrind") else {
        eprintln!(
            "valgrind is not installed (Debian: apt-get install valgrind; scripts/test.sh \
             installs it): the memcheck test is skipped"
        );
        return;
    };
    diffdrive::package::ensure_packaged().unwrap_or_else(|e| panic!("{e:#}"));
    let tmp = tempfile::tempdir().unwrap();
    let memcheck = |log: &Path| {
        let mut cmd = Command::new(&valgrind);
        cmd.args(["--error-exitcode=1", "--leak-check=full"])
            .arg(format!("--log-file={}", log.display()))
            .current_dir(tmp.path());
        cmd
    };
    // A control: these settings catch a block that is never freed.
    let leak = tmp.path().join("leak.c");
    std::fs::write(
        &leak,
        "#include <stdlib.h>\nint main(void) { void *p = malloc(100); p = 0; return p != 0; }\n",
    )
    .unwrap();
    let cc = std::env::var_os("CC").unwrap_or_else(|| "cc".into());
    let leaker = tmp.path().join("leak");
    assert!(
        Command::new(&cc)
            .args(["-O0", "-g", "-o"])
            .arg(&leaker)
            .arg(&leak)
            .status()
            .unwrap()
            .success()
    );
    let log = tmp.path().join("leak.log");
    let status = memcheck(&log).arg(&leaker).status().unwrap();
    let f = findings(&std::fs::read_to_string(&log).unwrap());
    assert_eq!(
        (status.code(), f.definitely_lost),
        (Some(1), 100),
        "the control's leak is not reported"
    );

    let driver = driver(tmp.path());
    let mut runs = 0;
    for (name, inputs) in FMUS {
        let fmu = diffdrive::importer::Unpacked::open(&diffdrive::package::fmu_path(name))
            .unwrap_or_else(|e| panic!("{e}"));
        let md: &ModelDescription = &fmu.description;
        let id = md.model_identifier.as_deref().unwrap();
        let so = fmu.dir.join(format!("binaries/linux64/{id}.so"));
        let uri = common::file_uri(&fmu.dir.join("resources"));
        let reals = |c: Causality| {
            md.variables
                .iter()
                .filter(move |v| v.causality == c && v.type_name == VarType::Real)
                .map(|v| v.value_reference)
        };
        let me_inputs: Vec<String> = inputs
            .iter()
            .map(|(n, v)| format!("{}={v:?}", md.variable(n).unwrap().value_reference))
            .collect();
        let sequences: [(&str, Vec<String>); 2] = [
            (
                "contract",
                vec![
                    md.guid.clone(),
                    uri.clone(),
                    list(reals(Causality::Output)),
                    list(reals(Causality::Input)),
                ],
            ),
            (
                "exchange",
                vec![
                    md.guid.clone(),
                    uri.clone(),
                    md.continuous_states.len().to_string(),
                    md.number_of_event_indicators.to_string(),
                    list(md.state_references()),
                    list(md.derivative_references()),
                    me_inputs.join(","),
                ],
            ),
        ];
        for (command, args) in sequences {
            let log_path = tmp.path().join(format!("{name}-{command}.log"));
            let started = std::time::Instant::now();
            let out = memcheck(&log_path)
                .arg(&driver)
                .arg(command)
                .arg(&so)
                .args(&args)
                .output()
                .expect("valgrind runs");
            let stdout = String::from_utf8_lossy(&out.stdout);
            let log = std::fs::read_to_string(&log_path).unwrap();
            let f = findings(&log);
            eprintln!(
                "{name} {command}: {} checks, {} memcheck errors, {} bytes definitely lost \
                 ({:.1} s)",
                stdout.lines().filter(|l| l.starts_with("ok ")).count(),
                f.errors,
                f.definitely_lost,
                started.elapsed().as_secs_f64()
            );
            // The driver's own checks ran to the end and passed...
            assert!(
                stdout.lines().any(|l| l == "failures 0"),
                "{name} {command}: the driver failed under valgrind:\n{stdout}"
            );
            // ... and memcheck saw nothing.
            assert_eq!(
                (f.errors, f.definitely_lost),
                (0, 0),
                "{name} {command}: memcheck errors or definite leaks:\n{log}"
            );
            assert!(
                out.status.success(),
                "{name} {command}: valgrind exited with {}:\n{log}",
                out.status
            );
            runs += 1;
        }
    }
    assert_eq!(runs, 2 * FMUS.len());
    let version = common::compat::tool_version(&valgrind);
    for interface in ["co-simulation", "model exchange"] {
        let record = common::compat::Record {
            importer: "valgrind memcheck",
            version: &version,
            interface,
            platform: "linux64",
            check: "the C driver's contract run: no memcheck error, no definite leak",
            test: file!(),
        };
        common::compat::record(&record, FMUS.iter().map(|(name, _)| *name));
    }
}
