//! The win64 binaries of the packaged FMUs, checked on this Linux machine: their import and
//! export tables (mingw's objdump), and their behaviour under Wine through a C driver
//! (tests/wine/driver.c) built twice, with mingw for Windows and with the system's C
//! compiler for Linux, so that every line the DLL gives can be compared with the .so's:
//! the FMI contract (wrong calls refused, states saved, restored and serialized), model
//! exchange (an importer's integration loop with its events, the Jacobian, the wrong
//! calls) and the PI and neural loops of target/ssp, which must agree with the Linux
//! master's runs.
//!
//! Needs `wine`, `x86_64-w64-mingw32-gcc` and FMUs packaged with win64 binaries (the
//! Rust target x86_64-pc-windows-gnu); scripts/test.sh installs them. Without them every
//! test here fails, unless DIFFDRIVE_SKIP_WINE=1 is set.
//!
//! Wine 8 has no bcryptprimitives.dll, whose ProcessPrng Rust's std imports (Windows 10 and
//! later have it): tests/wine/bcryptprimitives.c is a stand-in built beside the driver,
//! never put in an FMU.

mod common;

use std::collections::HashMap;
use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use diffdrive::package;
use diffdrive::ssp::{ParamValue, SystemDesc};

/// The DLLs a win64 FMU binary may import: parts of every Windows 10 and later, never a
/// mingw runtime (libgcc_s_seh-1.dll, libwinpthread-1.dll, libstdc++-6.dll).
const WINDOWS_DLLS: &[&str] = &[
    "kernel32.dll",
    "ntdll.dll",
    "msvcrt.dll",
    "advapi32.dll",
    "bcrypt.dll",
    "bcryptprimitives.dll",
    "userenv.dll",
    "ws2_32.dll",
    "api-ms-win-core-synch-l1-2-0.dll",
];

/// The functions of the FMI 2.0 API, both interfaces.
const FMI2_FUNCTIONS: &[&str] = &[
    "fmi2GetTypesPlatform",
    "fmi2GetVersion",
    "fmi2SetDebugLogging",
    "fmi2Instantiate",
    "fmi2FreeInstance",
    "fmi2SetupExperiment",
    "fmi2EnterInitializationMode",
    "fmi2ExitInitializationMode",
    "fmi2Terminate",
    "fmi2Reset",
    "fmi2GetReal",
    "fmi2GetInteger",
    "fmi2GetBoolean",
    "fmi2GetString",
    "fmi2SetReal",
    "fmi2SetInteger",
    "fmi2SetBoolean",
    "fmi2SetString",
    "fmi2GetFMUstate",
    "fmi2SetFMUstate",
    "fmi2FreeFMUstate",
    "fmi2SerializedFMUstateSize",
    "fmi2SerializeFMUstate",
    "fmi2DeSerializeFMUstate",
    "fmi2GetDirectionalDerivative",
    "fmi2SetRealInputDerivatives",
    "fmi2GetRealOutputDerivatives",
    "fmi2DoStep",
    "fmi2CancelStep",
    "fmi2GetStatus",
    "fmi2GetRealStatus",
    "fmi2GetIntegerStatus",
    "fmi2GetBooleanStatus",
    "fmi2GetStringStatus",
    "fmi2EnterEventMode",
    "fmi2NewDiscreteStates",
    "fmi2EnterContinuousTimeMode",
    "fmi2CompletedIntegratorStep",
    "fmi2SetTime",
    "fmi2SetContinuousStates",
    "fmi2GetDerivatives",
    "fmi2GetEventIndicators",
    "fmi2GetContinuousStates",
    "fmi2GetNominalsOfContinuousStates",
];

const MINGW_GCC: &str = "x86_64-w64-mingw32-gcc";
const MINGW_OBJDUMP: &str = "x86_64-w64-mingw32-objdump";

fn skipped() -> bool {
    if std::env::var_os("DIFFDRIVE_SKIP_WINE").is_some_and(|v| v == "1") {
        eprintln!("DIFFDRIVE_SKIP_WINE=1: the win64 tests are skipped");
        return true;
    }
    false
}

fn on_path(name: &str) -> Option<PathBuf> {
    std::env::split_paths(&std::env::var_os("PATH")?)
        .map(|d| d.join(name))
        .find(|p| p.is_file())
}

fn run(cmd: &mut Command) -> std::process::Output {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("cannot run {cmd:?}: {e}"));
    if !out.status.success() {
        panic!(
            "{cmd:?} failed ({}):\n{}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    }
    out
}

/// The built driver, the stand-in DLL and the Wine prefix, once per test process.
struct Wine {
    wine: PathBuf,
    prefix: PathBuf,
    dir: PathBuf,
}

impl Wine {
    fn command(&self, cwd: &Path) -> Command {
        let mut cmd = Command::new(&self.wine);
        cmd.env("WINEPREFIX", &self.prefix)
            .env("WINEDEBUG", "-all")
            // No Mono or Gecko installer dialogs when the prefix is created.
            .env("WINEDLLOVERRIDES", "mscoree,mshtml=")
            .current_dir(cwd)
            .arg(self.dir.join("driver.exe"));
        cmd
    }

    fn linux_driver(&self, cwd: &Path) -> Command {
        let mut cmd = Command::new(self.dir.join("driver"));
        cmd.current_dir(cwd);
        cmd
    }
}

fn wine() -> Option<&'static Wine> {
    static WINE: OnceLock<Wine> = OnceLock::new();
    if skipped() {
        return None;
    }
    Some(WINE.get_or_init(|| {
        package::ensure_packaged().unwrap();
        let wine = on_path("wine64")
            .or_else(|| on_path("wine"))
            .unwrap_or_else(|| {
                panic!(
                    "wine is not installed (Debian: apt-get install wine64 wine; scripts/test.sh \
                 installs it); set DIFFDRIVE_SKIP_WINE=1 to skip the win64 tests"
                )
            });
        if on_path(MINGW_GCC).is_none() {
            panic!("{MINGW_GCC} is missing (Debian: apt-get install gcc-mingw-w64-x86-64)");
        }
        let src = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/wine");
        let dir = package::target_dir().join("wine/bin");
        std::fs::create_dir_all(&dir).unwrap();
        let flags = ["-O1", "-Wall", "-Wextra", "-Werror", "-std=c99"];
        run(Command::new(MINGW_GCC)
            .args(flags)
            .arg("-o")
            .arg(dir.join("driver.exe"))
            .arg(src.join("driver.c")));
        run(Command::new(MINGW_GCC)
            .args(["-O1", "-Wall", "-Werror", "-shared", "-o"])
            .arg(dir.join("bcryptprimitives.dll"))
            .arg(src.join("bcryptprimitives.c"))
            .arg("-ladvapi32"));
        let cc = std::env::var_os("CC").unwrap_or_else(|| "cc".into());
        run(Command::new(cc)
            .args(flags)
            .arg("-D_DEFAULT_SOURCE")
            .arg("-o")
            .arg(dir.join("driver"))
            .arg(src.join("driver.c"))
            .arg("-ldl"));
        let w = Wine {
            wine,
            prefix: package::target_dir().join("wine/prefix"),
            dir,
        };
        // Creates the prefix on the first run (some seconds), before tests run side by side.
        let out = w.command(&w.dir).output().expect("cannot run wine");
        assert_eq!(
            out.status.code(),
            Some(2),
            "the driver did not start under wine: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        w
    }))
}

/// A path as Wine names it: Unix `/` is drive Z:.
/// A record of docs/compatibility.md: a win64 run under this Wine passed `check`.
fn compat(wine: &Wine, interface: &str, check: &str, subjects: &[String]) {
    let version = common::compat::tool_version(&wine.wine);
    let record = common::compat::Record {
        importer: "Wine",
        version: &version,
        interface,
        platform: "win64",
        check,
        test: file!(),
    };
    common::compat::record(&record, subjects);
}

fn wine_path(p: &Path) -> String {
    assert!(p.is_absolute(), "{}", p.display());
    format!("Z:{}", p.display()).replace('/', "\\")
}

fn unzip(bytes: &[u8], dir: &Path) {
    let mut archive = zip::ZipArchive::new(std::io::Cursor::new(bytes)).unwrap();
    archive.extract(dir).unwrap();
}

/// What the tests need of a modelDescription.xml.
struct Description {
    guid: String,
    model_identifier: String,
    /// name -> (value reference, causality, type)
    variables: Vec<(String, u32, String, String)>,
}

impl Description {
    fn read(fmu_dir: &Path) -> Description {
        use quick_xml::events::Event;
        let xml = std::fs::read_to_string(fmu_dir.join("modelDescription.xml")).unwrap();
        let mut reader = quick_xml::Reader::from_str(&xml);
        let mut d = Description {
            guid: String::new(),
            model_identifier: String::new(),
            variables: Vec::new(),
        };
        let mut current: Option<(String, u32, String)> = None;
        loop {
            match reader.read_event().unwrap() {
                Event::Eof => break,
                Event::Start(e) | Event::Empty(e) => {
                    let attr = |name: &str| {
                        e.attributes()
                            .flatten()
                            .find(|a| a.key.as_ref() == name.as_bytes())
                            .map(|a| a.unescape_value().unwrap().into_owned())
                    };
                    match e.name().as_ref() {
                        b"fmiModelDescription" => d.guid = attr("guid").unwrap(),
                        b"CoSimulation" => d.model_identifier = attr("modelIdentifier").unwrap(),
                        b"ScalarVariable" => {
                            current = Some((
                                attr("name").unwrap(),
                                attr("valueReference").unwrap().parse().unwrap(),
                                attr("causality").unwrap_or_else(|| "local".into()),
                            ))
                        }
                        t @ (b"Real" | b"Integer" | b"Boolean" | b"String" | b"Enumeration") => {
                            if let Some((name, vr, causality)) = current.take() {
                                let t = String::from_utf8_lossy(t).into_owned();
                                d.variables.push((name, vr, causality, t));
                            }
                        }
                        _ => {}
                    }
                }
                _ => {}
            }
        }
        d
    }

    fn variable(&self, name: &str) -> &(String, u32, String, String) {
        self.variables
            .iter()
            .find(|v| v.0 == name)
            .unwrap_or_else(|| panic!("no variable '{name}'"))
    }

    fn reals(&self, causality: &str) -> Vec<&(String, u32, String, String)> {
        self.variables
            .iter()
            .filter(|v| v.2 == causality && v.3 == "Real")
            .collect()
    }
}

fn packaged_fmus() -> Vec<(String, Vec<u8>)> {
    diffdrive::fmu_models::ALL
        .iter()
        .map(|f| {
            let name = (f.info)().model_name.to_string();
            let bytes = std::fs::read(package::fmu_path(&name)).unwrap();
            (name, bytes)
        })
        .collect()
}

fn entry_bytes(fmu: &[u8], entry: &str) -> Option<Vec<u8>> {
    let mut archive = zip::ZipArchive::new(std::io::Cursor::new(fmu)).ok()?;
    let mut file = archive.by_name(entry).ok()?;
    let mut bytes = Vec::new();
    file.read_to_end(&mut bytes).ok()?;
    Some(bytes)
}

#[test]
fn every_fmu_carries_linux64_and_win64_binaries_that_need_only_windows_dlls() {
    if skipped() {
        return;
    }
    package::ensure_packaged().unwrap();
    if on_path(MINGW_OBJDUMP).is_none() {
        panic!("{MINGW_OBJDUMP} is missing (Debian: apt-get install binutils-mingw-w64-x86-64)");
    }
    let tmp = tempfile::tempdir().unwrap();
    for (name, fmu) in packaged_fmus() {
        let id = name.as_str();
        assert!(
            entry_bytes(&fmu, &format!("binaries/linux64/{id}.so")).is_some(),
            "{name}.fmu has no linux64 binary"
        );
        let dll = entry_bytes(&fmu, &format!("binaries/win64/{id}.dll")).unwrap_or_else(|| {
            panic!(
                "{name}.fmu has no binaries/win64/{id}.dll: the packager skipped win64 \
                 (rustup target add x86_64-pc-windows-gnu; apt-get install gcc-mingw-w64-x86-64)"
            )
        });
        let path = tmp.path().join(format!("{id}.dll"));
        std::fs::write(&path, dll).unwrap();
        let out = run(Command::new(MINGW_OBJDUMP).arg("-p").arg(&path));
        let text = String::from_utf8_lossy(&out.stdout);
        let imports: Vec<String> = text
            .lines()
            .filter_map(|l| l.trim().strip_prefix("DLL Name: "))
            .map(str::to_string)
            .collect();
        eprintln!("{name}.dll imports {}", imports.join(", "));
        assert!(!imports.is_empty(), "{name}.dll: no import table found");
        for dll in &imports {
            assert!(
                WINDOWS_DLLS.contains(&dll.to_ascii_lowercase().as_str()),
                "{name}.dll imports {dll}, which is not part of Windows"
            );
        }
        // The export table: "[   n] name" lines after "[Ordinal/Name Pointer] Table".
        let exports: Vec<&str> = text
            .split("[Ordinal/Name Pointer] Table")
            .nth(1)
            .unwrap_or_else(|| panic!("{name}.dll: no export table"))
            .lines()
            .filter_map(|l| l.trim().strip_prefix('[')?.split_once(']'))
            .map(|(_, n)| n.trim())
            .collect();
        for f in FMI2_FUNCTIONS {
            assert!(exports.contains(f), "{name}.dll does not export {f}");
        }
    }
}

#[test]
fn the_fmi_contract_holds_under_wine_as_on_linux() {
    let Some(wine) = wine() else { return };
    for (name, fmu) in packaged_fmus() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join(&name);
        unzip(&fmu, &dir);
        let d = Description::read(&dir);
        let list = |vars: Vec<&(String, u32, String, String)>| {
            if vars.is_empty() {
                "-".to_string()
            } else {
                let vrs: Vec<String> = vars.iter().map(|v| v.1.to_string()).collect();
                vrs.join(",")
            }
        };
        let outs = list(d.reals("output"));
        let ins = list(d.reals("input"));
        let resources = dir.join("resources");
        let uri = common::file_uri(&resources);
        let windows_uri = format!("file:///{}", wine_path(&resources).replace('\\', "/"));
        let id = &d.model_identifier;
        let dll = dir.join(format!("binaries/win64/{id}.dll"));
        let so = dir.join(format!("binaries/linux64/{id}.so"));
        let win = wine
            .command(tmp.path())
            .args(["contract", &wine_path(&dll), &d.guid, &uri, &outs, &ins])
            .arg(&windows_uri)
            .output()
            .unwrap();
        let lin = wine
            .linux_driver(tmp.path())
            .arg("contract")
            .arg(&so)
            .args([&d.guid, &uri, &outs, &ins])
            .arg(&windows_uri)
            .output()
            .unwrap();
        let (lin_out, win_out) = both_succeeded(&name, &lin, &win);
        // Whether the DLL took a Windows drive URI (file:///Z:/...).
        let win_uri = win_out
            .lines()
            .find(|l| l.starts_with("windows-uri"))
            .unwrap_or("windows-uri: no answer");
        let strip = |s: &str| -> String {
            s.lines()
                .filter(|l| !l.starts_with("windows-uri"))
                .collect::<Vec<_>>()
                .join("\n")
        };
        assert_eq!(
            strip(&win_out),
            strip(&lin_out),
            "{name}: the DLL under wine and the .so differ"
        );
        let checks = win_out.lines().filter(|l| l.starts_with("ok ")).count();
        eprintln!("{name}: {checks} checks pass under wine as on Linux; {win_uri}");
        if name == "InverseNeuralController" {
            assert_eq!(
                win_uri, "windows-uri accepted",
                "{name}: the DLL refuses {windows_uri}"
            );
        }
    }
    let names: Vec<String> = packaged_fmus().into_iter().map(|(name, _)| name).collect();
    compat(
        wine,
        "co-simulation",
        "the C driver's calls and outputs equal its Linux run",
        &names,
    );
}

/// The inputs the model-exchange run sets (the driver drops them to a quarter halfway): the
/// plants at voltages whose currents start at the driver's 1 A limit and leave it then
/// (state events), the PI controller off its reference.
const EXCHANGE_INPUTS: &[(&str, f64)] = &[
    ("u", 4.0),
    ("u_R", 4.0),
    ("u_L", 2.0),
    ("omega_ref", 10.0),
    ("omega", 4.0),
];

/// The numbers of two driver outputs, line by line (the labels must agree): the largest
/// difference, relative to the value's magnitude where that exceeds 1.
fn largest_difference(a: &str, b: &str) -> f64 {
    let mut worst = 0.0f64;
    for (la, lb) in a.lines().zip(b.lines()) {
        for (x, y) in la.split([' ', '=']).zip(lb.split([' ', '='])) {
            if let (Ok(x), Ok(y)) = (x.parse::<f64>(), y.parse::<f64>()) {
                worst = worst.max((x - y).abs() / x.abs().max(1.0));
            }
        }
    }
    worst
}

#[test]
fn model_exchange_under_wine_as_on_linux() {
    let Some(wine) = wine() else { return };
    for (name, fmu) in packaged_fmus() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join(&name);
        unzip(&fmu, &dir);
        let xml = std::fs::read_to_string(dir.join("modelDescription.xml")).unwrap();
        let md = diffdrive::importer::ModelDescription::parse(&xml).unwrap();
        let me = md.model_exchange.as_ref().expect("a ModelExchange element");
        let id = &me.model_identifier;
        let list = |vrs: Vec<u32>| {
            let v: Vec<String> = vrs.iter().map(u32::to_string).collect();
            if v.is_empty() {
                "-".into()
            } else {
                v.join(",")
            }
        };
        let inputs: Vec<String> = EXCHANGE_INPUTS
            .iter()
            .filter_map(|(n, v)| {
                let var = md.variable(n)?;
                (var.causality == diffdrive::importer::description::Causality::Input)
                    .then(|| format!("{}={v:?}", var.value_reference))
            })
            .collect();
        let inputs = if inputs.is_empty() {
            "-".into()
        } else {
            inputs.join(",")
        };
        let args = [
            md.guid.clone(),
            common::file_uri(&dir.join("resources")),
            md.continuous_states.len().to_string(),
            md.number_of_event_indicators.to_string(),
            list(md.state_references()),
            list(md.derivative_references()),
            inputs,
        ];
        let dll = dir.join(format!("binaries/win64/{id}.dll"));
        let so = dir.join(format!("binaries/linux64/{id}.so"));
        let win = wine
            .command(tmp.path())
            .arg("exchange")
            .arg(wine_path(&dll))
            .args(&args)
            .output()
            .unwrap();
        let lin = wine
            .linux_driver(tmp.path())
            .arg("exchange")
            .arg(&so)
            .args(&args)
            .output()
            .unwrap();
        let (lin_out, win_out) = both_succeeded(&name, &lin, &win);
        let events: usize = lin_out
            .lines()
            .find_map(|l| l.strip_prefix("events "))
            .and_then(|n| n.parse().ok())
            .expect("the driver counts the events");
        let checks = win_out.lines().filter(|l| l.starts_with("ok ")).count();
        eprintln!(
            "{name}: model exchange, {checks} checks and {events} events under wine as on \
             Linux; largest difference of the numbers {:e}",
            largest_difference(&win_out, &lin_out)
        );
        // The states, derivatives, indicators and Jacobian, line for line and digit for
        // digit (the models' libm is the same code on both platforms).
        let lines = |s: &str| s.lines().map(str::to_string).collect::<Vec<_>>();
        assert_eq!(
            lines(&win_out),
            lines(&lin_out),
            "{name}: the DLL under wine and the .so differ"
        );
        // The plants' drives leave the current limit when the inputs drop halfway, the
        // PI samples every 2 ms: 4 ms of integration passes events.
        if !md.continuous_states.is_empty() || name == "PiWheelController" {
            assert!(events >= 1, "{name}: no event in the run:\n{lin_out}");
        }
        if !md.continuous_states.is_empty() {
            assert!(lin_out.contains("\nok jacobian-column-0\n"), "{lin_out}");
        }
    }
    let names: Vec<String> = packaged_fmus().into_iter().map(|(name, _)| name).collect();
    compat(
        wine,
        "model exchange",
        "the C driver's calls and outputs equal its Linux run",
        &names,
    );
}

/// Every Real column of the master's CSV against the driver's: the largest difference.
fn compare(master: &Path, driver: &Path) -> (f64, usize, Vec<(String, f64, f64)>) {
    let read = |p: &Path| -> (Vec<String>, Vec<Vec<f64>>) {
        let text = std::fs::read_to_string(p).unwrap();
        let mut lines = text.lines();
        let header: Vec<String> = lines
            .next()
            .unwrap()
            .split(',')
            .map(str::to_string)
            .collect();
        let rows = lines
            .map(|l| l.split(',').map(|v| v.parse::<f64>().unwrap()).collect())
            .collect();
        (header, rows)
    };
    let (mh, mr) = read(master);
    let (dh, dr) = read(driver);
    assert_eq!(mr.len(), dr.len(), "the runs have different lengths");
    let mut worst = 0.0f64;
    let mut compared = 0;
    for (j, col) in dh.iter().enumerate() {
        let Some(i) = mh.iter().position(|c| c == col) else {
            continue;
        };
        compared += 1;
        for (a, b) in mr.iter().zip(&dr) {
            let d = (a[i] - b[j]).abs();
            assert!(!d.is_nan(), "{col}: NaN");
            worst = worst.max(d);
        }
    }
    let last = mr.len() - 1;
    let finals = ["robot.x", "robot.y", "robot.phi"]
        .iter()
        .filter_map(|c| {
            let i = mh.iter().position(|h| h == c)?;
            let j = dh.iter().position(|h| h == c)?;
            Some((c.to_string(), mr[last][i], dr[last][j]))
        })
        .collect();
    (worst, compared, finals)
}

/// Runs `system` through the driver twice, with the linux64 binaries (a control: the
/// driver's evaluation must give the master's numbers) and with the win64 ones under Wine,
/// and compares both with the Linux master; the win64 run must agree within `tolerance`.
fn loop_under_wine(system: &str, tolerance: f64) {
    let Some(wine) = wine() else { return };
    let ssp = package::ssp_dir().join(format!("{system}.ssp"));
    let tmp = tempfile::tempdir().unwrap();
    unzip(&std::fs::read(&ssp).unwrap(), tmp.path());
    let ssd_path = tmp.path().join("SystemStructure.ssd");
    let desc = SystemDesc::parse(&std::fs::read_to_string(&ssd_path).unwrap(), &ssd_path).unwrap();

    // The Linux run of the project's master.
    let master_csv = tmp.path().join("master.csv");
    run(Command::new(env!("CARGO_BIN_EXE_diffdrive"))
        .arg("simulate")
        .arg(&ssp)
        .arg("-o")
        .arg(&master_csv));
    let text = std::fs::read_to_string(&master_csv).unwrap();
    let times: Vec<f64> = text
        .lines()
        .skip(1)
        .map(|l| l.split(',').next().unwrap().parse().unwrap())
        .collect();
    let h = times[1] - times[0];
    let steps = times.len() - 1;

    // The same system as a wiring of the binaries of one platform.
    let mut wirings = [
        format!("step {h:?}\nsteps {steps}\n"),
        format!("step {h:?}\nsteps {steps}\n"),
    ];
    let mut index = HashMap::new();
    let mut descs = Vec::new();
    for (i, c) in desc.components.iter().enumerate() {
        let dir = tmp.path().join("fmus").join(&c.name);
        unzip(&std::fs::read(tmp.path().join(&c.source)).unwrap(), &dir);
        let d = Description::read(&dir);
        let id = &d.model_identifier;
        let so = dir.join(format!("binaries/linux64/{id}.so"));
        let dll = dir.join(format!("binaries/win64/{id}.dll"));
        let uri = common::file_uri(&dir.join("resources"));
        wirings[0] += &format!("comp {} {} {} {uri}\n", c.name, so.display(), d.guid);
        wirings[1] += &format!("comp {} {} {} {uri}\n", c.name, wine_path(&dll), d.guid);
        let mut lines = String::new();
        for (name, value, ..) in &c.parameters {
            let vr = d.variable(name).1;
            lines += &match value {
                ParamValue::Real(v) => format!("real {i} {vr} {v:?}\n"),
                ParamValue::Integer(v) => format!("int {i} {vr} {v}\n"),
                ParamValue::Boolean(v) => format!("bool {i} {vr} {}\n", *v as i32),
                ParamValue::String(_) | ParamValue::Enumeration(_) => {
                    panic!("{}.{name}: no String or Enumeration parameters", c.name)
                }
            };
        }
        index.insert(c.name.clone(), i);
        descs.push(d);
        for w in &mut wirings {
            *w += &lines;
        }
    }
    let mut lines = String::new();
    for conn in &desc.connections {
        let (s, e) = (index[&conn.start_element], index[&conn.end_element]);
        lines += &format!(
            "conn {s} {} {e} {}\n",
            descs[s].variable(&conn.start_connector).1,
            descs[e].variable(&conn.end_connector).1
        );
    }
    for (i, c) in desc.components.iter().enumerate() {
        for v in descs[i].reals("output") {
            lines += &format!("rec {i} {} {}.{}\n", v.1, c.name, v.0);
        }
    }
    for w in &mut wirings {
        *w += &lines;
    }

    // The control: the driver with the linux64 binaries gives the master's numbers.
    let linux_wiring = tmp.path().join("wiring-linux64.txt");
    std::fs::write(&linux_wiring, &wirings[0]).unwrap();
    let linux_csv = tmp.path().join("linux64.csv");
    run(wine
        .linux_driver(tmp.path())
        .arg("loop")
        .arg(&linux_wiring)
        .arg(&linux_csv));
    let (worst, columns, _) = compare(&master_csv, &linux_csv);
    eprintln!(
        "{system}: the driver with linux64 against the master: {columns} columns, largest difference {worst:e}"
    );
    assert!(
        worst <= 1e-12,
        "{system}: the driver's evaluation differs from the master's by {worst:e}"
    );
    let wiring_path = tmp.path().join("wiring-win64.txt");
    std::fs::write(&wiring_path, &wirings[1]).unwrap();
    let out_csv = tmp.path().join("wine.csv");
    let t = std::time::Instant::now();
    run(wine
        .command(tmp.path())
        .args(["loop", &wine_path(&wiring_path), &wine_path(&out_csv)]));
    let secs = t.elapsed().as_secs_f64();
    let (worst, columns, finals) = compare(&master_csv, &out_csv);
    eprintln!(
        "{system}: win64 under wine ({secs:.1} s) against the Linux master: {columns} columns, \
         {} points, largest difference {worst:e}",
        steps + 1
    );
    for (c, m, w) in &finals {
        eprintln!(
            "  final {c}: Linux {m:.17} win64 {w:.17} (difference {:e})",
            (m - w).abs()
        );
    }
    assert!(columns > 5, "{system}: too few columns compared");
    assert!(
        worst <= tolerance,
        "{system}: the win64 run differs from the Linux master by {worst:e} (allowed {tolerance:e})"
    );
    compat(
        wine,
        "SSP",
        "the win64 master's run equals the Linux master's to 1e-12",
        &[format!("{system}.ssp")],
    );
}

#[test]
fn the_pi_loop_under_wine_agrees_with_the_linux_master() {
    loop_under_wine("pi_loop", 1e-12);
}

#[test]
fn the_neural_loop_under_wine_agrees_with_the_linux_master() {
    // The models take exp, sin, cos, atan2 and hypot from the libm crate, not from each
    // platform's C library, so the high-gain neural controller has no last bit to carry:
    // with the C libraries' functions this loop differed by 2e-10.
    loop_under_wine("neural_loop", 1e-12);
}

/// The stdout of the same driver command on Linux and under Wine, each of which must have
/// succeeded (the failure shows both outputs).
fn both_succeeded(
    name: &str,
    lin: &std::process::Output,
    win: &std::process::Output,
) -> (String, String) {
    let (lin_out, win_out) = (
        String::from_utf8_lossy(&lin.stdout).into_owned(),
        String::from_utf8_lossy(&win.stdout).into_owned(),
    );
    assert!(
        lin.status.success(),
        "{name}: the Linux driver failed:\n{lin_out}\n{}",
        String::from_utf8_lossy(&lin.stderr)
    );
    assert!(
        win.status.success(),
        "{name}: the driver failed under wine:\n{win_out}\n{}",
        String::from_utf8_lossy(&win.stderr)
    );
    (lin_out, win_out)
}
