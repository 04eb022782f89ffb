//! A seeded fuzzer of FMI 2.0 call sequences over every FMU of `fmu_models::ALL`, through the C
//! ABI of the packaged binaries, with an oracle of the co-simulation state machine.
//!
//! Each sequence runs in a child process (this test binary started again with
//! `DIFFDRIVE_FUZZ_CHILD` set), so a crash, an abort or a hang is seen by the parent and
//! charged to the sequence that caused it; the parent kills a child that outlives its
//! time limit. The oracle follows the FMI 2.0 state table: a call the current state does
//! not allow must answer fmi2Error; a legal call with good arguments must not; after
//! fmi2Error only Get*, Reset, FreeInstance and SetFMUstate work; a restored FMU state
//! gives back the outputs it was saved with. Anything an FMU writes to stdout or stderr
//! is a failure too: messages go through the logger callback only.
//!
//! `cargo test --release --test fmi_contract_fuzz` runs `FUZZ_SEQUENCES` sequences per FMU
//! (200 by default) from seed `FUZZ_SEED` (1); `scripts/fuzz.sh` runs a longer campaign.

mod common;

use std::io::Read;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use common::Rng;
use diffdrive::fmi2::types::Status;
use diffdrive::fmu_models::ALL;
use diffdrive::importer::description::{Causality, ScalarVariable, VarType, Variability};
use diffdrive::importer::{CallError, Fmu, Slave};

const CHILD_ENV: &str = "DIFFDRIVE_FUZZ_CHILD";
/// Calls per sequence.
const CALLS: usize = 60;
/// A sequence of 60 calls takes milliseconds; a child alive after this has hung.
const TIME_LIMIT: Duration = Duration::from_secs(20);

/// The states of FMI 2.0 co-simulation (section 4.2.4) the oracle tracks.
#[derive(Clone, Copy, Debug, PartialEq)]
enum State {
    Instantiated,
    Initialization,
    StepComplete,
    StepFailed,
    Terminated,
    Error,
}
use State::*;

/// What the standard allows an answer to be.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Expect {
    /// The call is illegal here or its arguments are wrong: fmi2Error.
    Error,
    /// A legal call with good arguments: anything but fmi2Error.
    NotError,
    /// A value the FMU must refuse (NaN, infinite): fmi2Discard or fmi2Error.
    Refused,
    /// A legal call whose arguments the FMU may refuse (values out of range, parameters it
    /// checks): any status but fmi2Fatal.
    Any,
}

/// How a drawn value should fare.
#[derive(Clone, Copy, PartialEq, PartialOrd)]
enum Value {
    /// Near the start value: what a user sets.
    Good,
    /// Far off: inside or outside the declared range, which the fuzzer does not know.
    Maybe,
    /// Not finite: always refused.
    Bad,
}

#[derive(Default, Debug)]
struct Tally {
    sequences: usize,
    calls: usize,
    ok_where_error: usize,
    error_where_ok: usize,
    restore_mismatches: usize,
    crashes: usize,
    hangs: usize,
    output_on_std_streams: usize,
}

/// One FMU's variables as the fuzzer sees them.
struct Ports {
    reals: Vec<ScalarVariable>,
    others: Vec<ScalarVariable>,
    outputs: Vec<u32>,
}

impl Ports {
    fn of(fmu: &Fmu) -> Self {
        let vars = &fmu.description.variables;
        let (reals, others) = vars
            .iter()
            .cloned()
            .partition(|v| v.type_name == VarType::Real);
        let outputs = vars
            .iter()
            .filter(|v| v.causality == Causality::Output && v.type_name == VarType::Real)
            .map(|v| v.value_reference)
            .collect();
        Ports {
            reals,
            others,
            outputs,
        }
    }
}

/// Whether fmi2Set* may write `v` in `state` (FMI 2.0 section 3.2.3 / 4.2.4).
fn settable(v: &ScalarVariable, state: State) -> bool {
    let writable = matches!(v.causality, Causality::Input | Causality::Parameter)
        && v.variability != Variability::Constant;
    match state {
        Instantiated | Initialization => writable,
        StepComplete => v.causality == Causality::Input || v.variability == Variability::Tunable,
        _ => false,
    }
}

fn allowed(function: &str, state: State) -> bool {
    let table: &[State] = match function {
        "fmi2SetupExperiment" | "fmi2EnterInitializationMode" => &[Instantiated],
        "fmi2ExitInitializationMode" => &[Initialization],
        "fmi2DoStep" => &[StepComplete],
        "fmi2Terminate" => &[StepComplete, StepFailed],
        "fmi2Reset" | "fmi2SetDebugLogging" => &[
            Instantiated,
            Initialization,
            StepComplete,
            StepFailed,
            Terminated,
            Error,
        ],
        "fmi2SetReal" => &[Instantiated, Initialization, StepComplete],
        "fmi2GetReal" | "fmi2GetInteger" | "fmi2GetBoolean" | "fmi2GetString" => {
            &[Initialization, StepComplete, StepFailed, Terminated, Error]
        }
        "fmi2GetFMUstate" | "fmi2SerializeFMUstate" => &[
            Instantiated,
            Initialization,
            StepComplete,
            StepFailed,
            Terminated,
        ],
        other => panic!("no table row for {other}"),
    };
    table.contains(&state)
}

/// The child's side: one sequence on one FMU, every call judged by the oracle.
struct Run<'a> {
    fmu: &'a Fmu,
    slave: Slave,
    ports: &'a Ports,
    rng: Rng,
    state: State,
    start: f64,
    time: f64,
    stop: Option<f64>,
    tally: Tally,
    log: Vec<String>,
}

impl Run<'_> {
    fn judge(
        &mut self,
        function: &str,
        expect: Expect,
        answer: Result<Status, CallError>,
    ) -> Status {
        self.tally.calls += 1;
        let status = match &answer {
            Ok(s) => *s,
            Err(e) => e.status,
        };
        let bad = match expect {
            Expect::Error if status != Status::Error => {
                self.tally.ok_where_error += 1;
                true
            }
            Expect::NotError if status >= Status::Error => {
                self.tally.error_where_ok += 1;
                true
            }
            Expect::Refused if status < Status::Discard => {
                self.tally.ok_where_error += 1;
                true
            }
            Expect::Any | Expect::Refused if status == Status::Fatal => {
                self.tally.error_where_ok += 1;
                true
            }
            _ => false,
        };
        if bad {
            self.log.push(format!(
                "{function} in {:?} (t = {}): {status:?}, expected {expect:?}; {}",
                self.state,
                self.time,
                answer.err().map(|e| e.to_string()).unwrap_or_default()
            ));
        }
        if status == Status::Error {
            self.state = Error;
        }
        status
    }

    /// Whether a call is allowed in the current state; if not it must answer fmi2Error.
    fn legal(&self, function: &str) -> bool {
        allowed(function, self.state)
    }

    fn expect_if_legal(&self, function: &str, good: Expect) -> Expect {
        if self.legal(function) {
            good
        } else {
            Expect::Error
        }
    }

    fn value_for(&mut self, v: &ScalarVariable) -> (f64, Value) {
        let start: f64 = v
            .start
            .as_deref()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0.0);
        match self.rng.below(10) {
            0 => (f64::NAN, Value::Bad),
            1 => (
                *self.rng.pick(&[f64::INFINITY, f64::NEG_INFINITY]),
                Value::Bad,
            ),
            2 => (*self.rng.pick(&[1e300, -1e300, -start - 1.0]), Value::Maybe),
            _ => (
                start * (1.0 + 0.05 * (self.rng.below(5) as f64 - 2.0)),
                Value::Good,
            ),
        }
    }

    fn set_reals(&mut self) {
        let n = 1 + self.rng.below(3);
        let mut vrs = Vec::new();
        let mut values = Vec::new();
        let mut worst = Value::Good;
        for _ in 0..n {
            let v = self.rng.pick(&self.ports.reals).clone();
            let (value, class) = self.value_for(&v);
            if class > worst {
                worst = class;
            }
            vrs.push(v.value_reference);
            values.push(value);
        }
        if self.rng.chance(0.05) {
            vrs.push(999_999);
            values.push(1.0);
        }
        let any_unsettable = vrs.iter().any(|vr| {
            self.ports
                .reals
                .iter()
                .find(|v| v.value_reference == *vr)
                .is_none_or(|v| !settable(v, self.state))
        });
        // Not settable here, or an unknown reference: an error, unless a bad value before
        // it was refused first (fmi2Discard). A value that is not finite is refused.
        let expect = match (self.legal("fmi2SetReal"), any_unsettable, worst) {
            (false, _, _) | (true, true, Value::Good) => Expect::Error,
            (true, true, _) | (true, false, Value::Bad) => Expect::Refused,
            (true, false, Value::Maybe) => Expect::Any,
            (true, false, Value::Good) => Expect::NotError,
        };
        let answer = self.slave.set_real(&vrs, &values);
        self.judge("fmi2SetReal", expect, answer);
    }

    fn get_reals(&mut self) {
        let mut vrs: Vec<u32> = (0..1 + self.rng.below(4))
            .map(|_| self.rng.pick(&self.ports.reals).value_reference)
            .collect();
        let unknown = self.rng.chance(0.05);
        if unknown {
            vrs.push(999_999);
        }
        let expect = if unknown {
            Expect::Error
        } else {
            self.expect_if_legal("fmi2GetReal", Expect::NotError)
        };
        let answer = self.slave.get_real(&vrs).map(|_| Status::Ok);
        self.judge("fmi2GetReal", expect, answer);
    }

    fn get_other(&mut self) {
        let Some(v) =
            (!self.ports.others.is_empty()).then(|| self.rng.pick(&self.ports.others).clone())
        else {
            return;
        };
        let vr = [v.value_reference];
        let (function, answer) = match v.type_name.as_str() {
            "Integer" | "Enumeration" => (
                "fmi2GetInteger",
                self.slave.get_integer(&vr).map(|_| Status::Ok),
            ),
            "Boolean" => (
                "fmi2GetBoolean",
                self.slave.get_boolean(&vr).map(|_| Status::Ok),
            ),
            _ => (
                "fmi2GetString",
                self.slave.get_string(&vr).map(|_| Status::Ok),
            ),
        };
        let expect = self.expect_if_legal(function, Expect::NotError);
        self.judge(function, expect, answer);
    }

    fn setup(&mut self) {
        // 1e16 s: beyond the times at which a 2 ms sample grid can be told apart in f64, so
        // the controllers must refuse it rather than hang.
        let start = *self.rng.pick(&[0.0, 0.0, 0.0, 1.5, -2.0, 1e16, f64::NAN]);
        let stop = *self
            .rng
            .pick(&[None, None, Some(start + 10.0), Some(start - 1.0)]);
        let good = start.is_finite() && stop.is_none_or(|s| s > start);
        let expect = if !self.legal("fmi2SetupExperiment") {
            Expect::Error
        } else if good {
            Expect::NotError
        } else {
            Expect::Any
        };
        let answer = self.slave.setup_experiment(start, stop);
        if self.judge("fmi2SetupExperiment", expect, answer) < Status::Error {
            (self.start, self.time, self.stop) = (start, start, stop);
        }
    }

    fn do_step(&mut self) {
        let h = *self
            .rng
            .pick(&[1e-3, 1e-3, 2e-3, 5e-3, 1e-2, 0.0, -1e-3, 1e20, f64::NAN]);
        let tc = if self.rng.chance(0.9) {
            self.time
        } else {
            self.time + 0.5
        };
        let good = tc == self.time && h > 0.0 && self.stop.is_none_or(|s| tc + h <= s + 1e-9);
        // A step to a time too large for a controller's sample grid may be refused.
        let huge = (tc + h).abs() > 1e9;
        let expect = if !self.legal("fmi2DoStep") || !good {
            Expect::Error
        } else if huge {
            Expect::Any
        } else {
            Expect::NotError
        };
        let answer = self.slave.do_step(tc, h);
        match self.judge("fmi2DoStep", expect, answer) {
            Status::Ok | Status::Warning if self.state == StepComplete => self.time = tc + h,
            Status::Discard if self.state == StepComplete => self.state = StepFailed,
            _ => {}
        }
    }

    fn simple(&mut self, function: &str, next: State) {
        let expect = self.expect_if_legal(function, Expect::NotError);
        let answer = match function {
            "fmi2EnterInitializationMode" => self.slave.enter_initialization_mode(),
            "fmi2Terminate" => self.slave.terminate(),
            "fmi2Reset" => self.slave.reset(),
            other => unreachable!("{other}"),
        };
        if self.judge(function, expect, answer) < Status::Error {
            self.state = next;
            if next == Instantiated {
                (self.start, self.time, self.stop) = (0.0, 0.0, None);
            }
        }
    }

    fn exit_initialization(&mut self) {
        // The FMU checks its parameters here and may refuse them.
        let expect = self.expect_if_legal("fmi2ExitInitializationMode", Expect::Any);
        let answer = self.slave.exit_initialization_mode();
        if self.judge("fmi2ExitInitializationMode", expect, answer) < Status::Error {
            self.state = StepComplete;
            self.time = self.start;
        }
    }

    fn debug_logging(&mut self) {
        const CHOICES: [&[&str]; 4] = [
            &[],
            &["logAll"],
            &["logEvents", "logFmiCalls"],
            &["noSuchCategory"],
        ];
        let categories = *self.rng.pick(&CHOICES);
        let good = !categories.contains(&"noSuchCategory");
        let expect = if !self.legal("fmi2SetDebugLogging") || !good {
            Expect::Error
        } else {
            Expect::NotError
        };
        let on = self.rng.chance(0.5);
        let answer = self.slave.set_debug_logging(on, categories);
        self.judge("fmi2SetDebugLogging", expect, answer);
    }

    fn outputs(&mut self) -> Option<Vec<f64>> {
        if matches!(self.state, Instantiated) {
            return None;
        }
        self.slave.get_real(&self.ports.outputs).ok()
    }

    /// Saves the FMU state, runs on, restores it (directly or through its bytes) and
    /// checks that the outputs are those of the saved point.
    fn state_roundtrip(&mut self) {
        let expect = self.expect_if_legal("fmi2GetFMUstate", Expect::NotError);
        let saved_outputs = self.outputs();
        let answer = self.slave.get_state(None);
        let status = match &answer {
            Ok(_) => Status::Ok,
            Err(e) => e.status,
        };
        self.judge(
            "fmi2GetFMUstate",
            expect,
            answer.as_ref().map(|_| Status::Ok).map_err(Clone::clone),
        );
        let Ok(saved) = answer else { return };
        if status >= Status::Error {
            return;
        }
        let (mode, time) = (self.state, self.time);
        let via_bytes = self.rng.chance(0.5);
        let bytes = if via_bytes {
            match self.slave.serialize_state(&saved) {
                Ok(b) => Some(b),
                Err(e) => {
                    self.judge("fmi2SerializeFMUstate", Expect::NotError, Err(e));
                    None
                }
            }
        } else {
            None
        };
        if mode == StepComplete {
            for _ in 0..self.rng.below(4) {
                if self.slave.do_step(self.time, 1e-3).is_ok() {
                    self.time += 1e-3;
                }
            }
        }
        let restore = match &bytes {
            Some(b) => self.slave.deserialize_state(b).and_then(|s| {
                let r = self.slave.set_state(&s);
                let _ = self.slave.free_state(s);
                r
            }),
            None => self.slave.set_state(&saved),
        };
        self.judge("fmi2SetFMUstate", Expect::NotError, restore);
        let _ = self.slave.free_state(saved);
        if self.state == Error {
            return;
        }
        (self.state, self.time) = (mode, time);
        let restored = self.outputs();
        if saved_outputs.is_some() && restored != saved_outputs {
            self.tally.restore_mismatches += 1;
            self.log.push(format!(
                "{}: outputs after restoring the state of t = {time} differ: {saved_outputs:?} -> {restored:?}",
                self.fmu.description.model_name
            ));
        }
    }

    fn step(&mut self) {
        // Mostly calls the state allows, so sequences get deep; sometimes anything.
        let wanted = if self.rng.chance(0.75) {
            Some(self.state)
        } else {
            None
        };
        let choice = match wanted {
            Some(Instantiated) => *self.rng.pick(&[0, 0, 3, 3, 1, 9, 10]),
            Some(Initialization) => *self.rng.pick(&[3, 3, 4, 4, 5, 2, 9]),
            Some(StepComplete) => *self.rng.pick(&[6, 6, 6, 6, 3, 4, 4, 5, 9, 9, 7, 10]),
            Some(StepFailed) | Some(Terminated) | Some(Error) => *self.rng.pick(&[4, 5, 8, 8, 7]),
            None => self.rng.below(11),
        };
        match choice {
            0 => self.setup(),
            1 => self.simple("fmi2EnterInitializationMode", Initialization),
            2 => self.exit_initialization(),
            3 => self.set_reals(),
            4 => self.get_reals(),
            5 => self.get_other(),
            6 => self.do_step(),
            7 => self.simple("fmi2Terminate", Terminated),
            8 => self.simple("fmi2Reset", Instantiated),
            9 => self.state_roundtrip(),
            _ => self.debug_logging(),
        }
    }
}

/// The child: runs sequence `seed` on the FMU unpacked in `dir`, prints its tally.
fn child(spec: &str) {
    let (dir, seed) = spec.rsplit_once(':').expect("DIR:SEED");
    let seed: u64 = seed.parse().expect("seed");
    let fmu = Fmu::from_dir(Path::new(dir)).unwrap_or_else(|e| panic!("{e}"));
    let ports = Ports::of(&fmu);
    let slave = fmu
        .instantiate("fuzz", false)
        .unwrap_or_else(|e| panic!("{e}"));
    let mut run = Run {
        fmu: &fmu,
        slave,
        ports: &ports,
        rng: Rng(seed),
        state: Instantiated,
        start: 0.0,
        time: 0.0,
        stop: None,
        tally: Tally::default(),
        log: Vec::new(),
    };
    for _ in 0..CALLS {
        run.step();
    }
    let t = &run.tally;
    // The report is the only thing the child prints; an FMU printing would show as
    // extra lines.
    println!(
        "TALLY {} {} {} {}",
        t.calls, t.ok_where_error, t.error_where_ok, t.restore_mismatches
    );
    for line in &run.log {
        println!("NOTE {line}");
    }
}

/// The parent's side: one child per sequence, its crash or hang caught.
fn run_sequence(
    exe: &Path,
    dir: &Path,
    seed: u64,
    tally: &mut Tally,
    notes: &mut Vec<String>,
    name: &str,
) {
    let mut child = Command::new(exe)
        .env(CHILD_ENV, format!("{}:{seed}", dir.display()))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the fuzz child starts");
    let began = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().unwrap() {
            break Some(status);
        }
        if began.elapsed() > TIME_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            break None;
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    let mut out = String::new();
    let mut err = String::new();
    child
        .stdout
        .take()
        .unwrap()
        .read_to_string(&mut out)
        .unwrap();
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    tally.sequences += 1;
    let Some(status) = status else {
        tally.hangs += 1;
        notes.push(format!(
            "{name} seed {seed}: hung (killed after {TIME_LIMIT:?})"
        ));
        return;
    };
    if !status.success() {
        tally.crashes += 1;
        notes.push(format!(
            "{name} seed {seed}: child ended with {status}: {}",
            err.trim()
        ));
        return;
    }
    let mut lines = out.lines();
    let report = lines.next().unwrap_or_default();
    let numbers: Vec<usize> = report
        .strip_prefix("TALLY ")
        .map(|r| r.split(' ').filter_map(|n| n.parse().ok()).collect())
        .unwrap_or_default();
    if numbers.len() != 4 {
        tally.output_on_std_streams += 1;
        notes.push(format!("{name} seed {seed}: unexpected output: {report:?}"));
        return;
    }
    tally.calls += numbers[0];
    tally.ok_where_error += numbers[1];
    tally.error_where_ok += numbers[2];
    tally.restore_mismatches += numbers[3];
    for line in lines {
        match line.strip_prefix("NOTE ") {
            Some(note) => notes.push(format!("{name} seed {seed}: {note}")),
            None => {
                tally.output_on_std_streams += 1;
                notes.push(format!("{name} seed {seed}: printed {line:?}"));
            }
        }
    }
    if !err.is_empty() {
        tally.output_on_std_streams += 1;
        notes.push(format!(
            "{name} seed {seed}: wrote to stderr: {}",
            err.trim()
        ));
    }
}

fn env_number(name: &str, default: u64) -> u64 {
    std::env::var(name)
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

fn main() {
    if let Ok(spec) = std::env::var(CHILD_ENV) {
        child(&spec);
        return;
    }
    // `cargo test -- --list` and filters: this binary has one test, the campaign.
    if std::env::args().any(|a| a == "--list") {
        println!("fmi_contract_fuzz: test");
        return;
    }
    let sequences = env_number("FUZZ_SEQUENCES", 200);
    let first_seed = env_number("FUZZ_SEED", 1);
    let exe = std::env::current_exe().unwrap();
    let mut total = Tally::default();
    let mut notes = Vec::new();
    for entry in ALL {
        let name = (entry.info)().model_name;
        let path: PathBuf = common::fmu_file(name);
        // Unpacked once; every child loads the binary from here.
        let fmu = Fmu::open(&path).unwrap_or_else(|e| panic!("{e}"));
        let dir = fmu.dir.clone();
        let mut tally = Tally::default();
        for k in 0..sequences {
            let seed = first_seed.wrapping_mul(1_000_003).wrapping_add(k);
            run_sequence(&exe, &dir, seed, &mut tally, &mut notes, name);
        }
        println!("{name}: {tally:?}");
        total.sequences += tally.sequences;
        total.calls += tally.calls;
        total.ok_where_error += tally.ok_where_error;
        total.error_where_ok += tally.error_where_ok;
        total.restore_mismatches += tally.restore_mismatches;
        total.crashes += tally.crashes;
        total.hangs += tally.hangs;
        total.output_on_std_streams += tally.output_on_std_streams;
    }
    println!("all FMUs: {total:?}");
    // The findings by kind (function, state, answer), then a few in full.
    let mut kinds = std::collections::BTreeMap::<String, usize>::new();
    for note in &notes {
        let kind = note
            .split_once(": ")
            .map_or(note.as_str(), |(_, rest)| rest);
        let kind = kind.split(" (t =").next().unwrap_or(kind);
        let kind = kind.split(';').next().unwrap_or(kind);
        *kinds.entry(kind.to_string()).or_default() += 1;
    }
    for (kind, n) in &kinds {
        println!("  {n:6} x {kind}");
    }
    for note in notes.iter().take(10) {
        println!("  {note}");
    }
    let failures = total.ok_where_error
        + total.error_where_ok
        + total.restore_mismatches
        + total.crashes
        + total.hangs
        + total.output_on_std_streams;
    assert!(total.calls > 0, "no call was made");
    if failures > 0 {
        eprintln!(
            "fmi_contract_fuzz: {failures} findings ({} notes)",
            notes.len()
        );
        std::process::exit(1);
    }
}
