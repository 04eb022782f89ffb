//! The seeded fuzzer of FMI 2.0 call sequences shared by `fmi_contract_fuzz_co_simulation.rs`
//! and `fmi_contract_fuzz_model_exchange.rs`: over every FMU of `fmu_models::ALL`, through
//! the C ABI of the packaged binaries, with an oracle of both state machines: co-simulation
//! (FMI 2.0.4 section 4.2.4) and model exchange (section 3.2.3).
//!
//! Each sequence runs in a child process (the test binary started again with
//! `DIFFDRIVE_FUZZ_CHILD` set), so a crash, an abort or a hang is seen by the parent and
//! charged to the sequence that caused it; the parent kills a child that outlives its
//! time limit. Of the seeds a campaign draws, the even ones instantiate for co-simulation
//! and the odd ones for model exchange; each test binary runs those of its interface, so
//! the two run together what one campaign of `FUZZ_SEQUENCES` seeds per FMU holds.
//! The oracle follows the state tables: a call the current state does not allow must
//! answer fmi2Error with a logged message; so must wrong arguments (array lengths off the
//! declared nx and ni by one, NULL arrays, unknown value references); a legal call with
//! good arguments must not answer fmi2Error; after fmi2Error only Get*, Reset, FreeInstance
//! and SetFMUstate work; a restored FMU state gives back the outputs and continuous
//! states it was saved with, and one saved in a state of one interface only is refused by
//! an instance of the other. Anything an FMU writes to stdout or stderr is a failure too:
//! messages go through the logger callback only.
//!
//! This file: the oracle's states and state tables, the tally, and the campaign (the
//! parent's and the child's side); `calls.rs`: the judging of answers, the calls both
//! interfaces make, FMU states and the generator of calls; `exchange.rs`: the calls of
//! model exchange. Included with `#[path]` by the two fuzz tests only.

mod calls;
mod exchange;

use std::io::Read;
use std::ops::{Deref, DerefMut};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::common::{self, Rng};
use diffdrive::fmu_models::ALL;
use diffdrive::importer::description::{Causality, ScalarVariable, VarType, Variability};
use diffdrive::importer::{Fmu, Instance, MeInstance, Slave};

const CHILD_ENV: &str = "DIFFDRIVE_FUZZ_CHILD";
/// Calls per sequence.
const CALLS: usize = 60;
/// A sequence of 60 calls takes milliseconds; a child alive after this has hung.
const TIME_LIMIT: Duration = Duration::from_secs(20);

/// The states of both machines the oracle tracks: those of one interface are never
/// reached by an instance of the other.
#[derive(Clone, Copy, Debug, PartialEq)]
enum State {
    Instantiated,
    Initialization,
    StepComplete,
    StepFailed,
    EventMode,
    ContinuousTime,
    Terminated,
    Error,
}
use State::*;

/// The interface a sequence instantiates: co-simulation or model exchange.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Interface {
    Cs,
    Me,
}

impl Interface {
    fn label(self) -> &'static str {
        match self {
            Interface::Cs => "co-simulation",
            Interface::Me => "model exchange",
        }
    }

    /// The states a campaign of this interface must make calls in: its running states.
    fn running_states(self) -> &'static [State] {
        match self {
            Interface::Cs => &[StepComplete],
            Interface::Me => &[EventMode, ContinuousTime],
        }
    }
}

impl State {
    /// Whether an instance of `iface` can be in this state.
    fn belongs_to(self, iface: Interface) -> bool {
        match self {
            StepComplete | StepFailed => iface == Interface::Cs,
            EventMode | ContinuousTime => iface == Interface::Me,
            _ => true,
        }
    }
}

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

#[derive(Default, Debug, Clone)]
struct Tally {
    sequences: usize,
    calls: usize,
    ok_where_error: usize,
    error_where_ok: usize,
    errors_without_message: usize,
    restore_mismatches: usize,
    /// The calls made in each state of the oracle (by `State as usize`): how deep the
    /// sequences got.
    by_state: [usize; 8],
    crashes: usize,
    hangs: usize,
    output_on_std_streams: usize,
}

impl Tally {
    fn failures(&self) -> usize {
        self.ok_where_error
            + self.error_where_ok
            + self.errors_without_message
            + self.restore_mismatches
            + self.crashes
            + self.hangs
            + self.output_on_std_streams
    }

    fn add(&mut self, t: &Tally) {
        self.sequences += t.sequences;
        self.calls += t.calls;
        self.ok_where_error += t.ok_where_error;
        self.error_where_ok += t.error_where_ok;
        self.errors_without_message += t.errors_without_message;
        self.restore_mismatches += t.restore_mismatches;
        for (a, b) in self.by_state.iter_mut().zip(&t.by_state) {
            *a += b;
        }
        self.crashes += t.crashes;
        self.hangs += t.hangs;
        self.output_on_std_streams += t.output_on_std_streams;
    }
}

/// One FMU's variables as the fuzzer sees them.
struct Ports {
    reals: Vec<ScalarVariable>,
    others: Vec<ScalarVariable>,
    outputs: Vec<u32>,
    inputs: Vec<u32>,
    /// The continuous states and their derivatives, in the state vector's order.
    states: Vec<u32>,
    derivatives: Vec<u32>,
    ni: usize,
    /// Whether the ModelExchange element declares fmi2GetDirectionalDerivative.
    me_jacobian: bool,
}

impl Ports {
    fn of(fmu: &Fmu) -> Self {
        let md = &fmu.description;
        let vars = &md.variables;
        let (reals, others) = vars
            .iter()
            .cloned()
            .partition(|v| v.type_name == VarType::Real);
        let real_refs = |c: Causality| {
            vars.iter()
                .filter(|v| v.causality == c && v.type_name == VarType::Real)
                .map(|v| v.value_reference)
                .collect()
        };
        Ports {
            reals,
            others,
            outputs: real_refs(Causality::Output),
            inputs: real_refs(Causality::Input),
            states: md.state_references(),
            derivatives: md.derivative_references(),
            ni: md.number_of_event_indicators,
            me_jacobian: md
                .model_exchange
                .as_ref()
                .is_some_and(|me| me.provides_directional_derivative),
        }
    }

    fn nx(&self) -> usize {
        self.states.len()
    }
}

/// Whether fmi2Set* may write `v` in `state` (FMI 2.0.4 sections 3.2.3 and 4.2.4).
fn settable(v: &ScalarVariable, state: State) -> bool {
    let writable = matches!(v.causality, Causality::Input | Causality::Parameter)
        && v.variability != Variability::Constant;
    match state {
        Instantiated | Initialization => writable,
        StepComplete | EventMode => {
            v.causality == Causality::Input || v.variability == Variability::Tunable
        }
        // While the solver integrates: continuous-time inputs only.
        ContinuousTime => {
            v.causality == Causality::Input && v.variability == Variability::Continuous
        }
        _ => false,
    }
}

/// The state table of both interfaces: the states in which each call is legal.
fn allowed(function: &str, state: State) -> bool {
    const ALL_BUT_FATAL: &[State] = &[
        Instantiated,
        Initialization,
        StepComplete,
        StepFailed,
        EventMode,
        ContinuousTime,
        Terminated,
        Error,
    ];
    let table: &[State] = match function {
        "fmi2SetupExperiment" | "fmi2EnterInitializationMode" => &[Instantiated],
        "fmi2ExitInitializationMode" => &[Initialization],
        "fmi2DoStep" => &[StepComplete],
        "fmi2Terminate" => &[StepComplete, StepFailed, EventMode, ContinuousTime],
        "fmi2Reset" | "fmi2SetDebugLogging" => ALL_BUT_FATAL,
        "fmi2SetReal" => &[
            Instantiated,
            Initialization,
            StepComplete,
            EventMode,
            ContinuousTime,
        ],
        "fmi2GetReal" | "fmi2GetInteger" | "fmi2GetBoolean" | "fmi2GetString" => &[
            Initialization,
            StepComplete,
            StepFailed,
            EventMode,
            ContinuousTime,
            Terminated,
            Error,
        ],
        "fmi2GetFMUstate" | "fmi2SerializeFMUstate" => &[
            Instantiated,
            Initialization,
            StepComplete,
            StepFailed,
            EventMode,
            ContinuousTime,
            Terminated,
        ],
        // Model exchange only (no co-simulation state is in these rows).
        "fmi2EnterEventMode" | "fmi2SetTime" => &[EventMode, ContinuousTime],
        "fmi2NewDiscreteStates" | "fmi2EnterContinuousTimeMode" => &[EventMode],
        "fmi2CompletedIntegratorStep" | "fmi2SetContinuousStates" => &[ContinuousTime],
        // fmi2GetDerivatives in Initialization Mode too: the FMUs allow it, for the
        // initial derivatives importers ask for there (src/fmi2/instance/machine.rs).
        "fmi2GetContinuousStates"
        | "fmi2GetEventIndicators"
        | "fmi2GetDerivatives"
        | "fmi2GetDirectionalDerivative" => {
            &[Initialization, EventMode, ContinuousTime, Terminated, Error]
        }
        "fmi2GetNominalsOfContinuousStates" => {
            &[Instantiated, EventMode, ContinuousTime, Terminated, Error]
        }
        other => panic!("no table row for {other}"),
    };
    table.contains(&state)
}

/// The instance of a sequence, of either interface.
enum Inst {
    Cs(Slave),
    Me(MeInstance),
}

impl Deref for Inst {
    type Target = Instance;
    fn deref(&self) -> &Instance {
        match self {
            Inst::Cs(s) => s,
            Inst::Me(m) => m,
        }
    }
}

impl DerefMut for Inst {
    fn deref_mut(&mut self) -> &mut Instance {
        match self {
            Inst::Cs(s) => s,
            Inst::Me(m) => m,
        }
    }
}

/// How an array argument is passed: the declared count, one off it, or NULL.
#[derive(Clone, Copy, PartialEq)]
enum Shape {
    Right,
    OneMore,
    OneLess,
    Null,
}

/// What the oracle knows of the instance, saved and restored with an FMU state.
#[derive(Clone, Copy)]
struct Known {
    state: State,
    time: f64,
    /// The next time event, as fmi2NewDiscreteStates last said.
    next_event: Option<f64>,
    /// An event update told the next time event, and time has not passed it since: a
    /// fmi2SetTime up to it must be accepted.
    events_known: bool,
    /// A continuous state was set far off (1e300): derivatives and outputs may overflow,
    /// which the FMU reports as an error.
    wild: bool,
}

/// The child's side: one sequence on one FMU, every call judged by the oracle.
struct Run<'a> {
    fmu: &'a Fmu,
    iface: Interface,
    inst: Inst,
    ports: &'a Ports,
    rng: Rng,
    known: Known,
    start: f64,
    stop: Option<f64>,
    tally: Tally,
    log: Vec<String>,
}

/// The calls a sequence draws from.
#[derive(Clone, Copy)]
enum Call {
    Setup,
    EnterInit,
    ExitInit,
    SetReals,
    GetReals,
    GetOther,
    DoStep,
    Terminate,
    Reset,
    Roundtrip,
    Logging,
    EnterEvent,
    NewDiscreteStates,
    EnterContinuousTime,
    CompletedStep,
    SetTime,
    SetStates,
    MeArray,
    Jacobian,
}

impl Call {
    const EVERY: [Call; 19] = [
        Call::Setup,
        Call::EnterInit,
        Call::ExitInit,
        Call::SetReals,
        Call::GetReals,
        Call::GetOther,
        Call::DoStep,
        Call::Terminate,
        Call::Reset,
        Call::Roundtrip,
        Call::Logging,
        Call::EnterEvent,
        Call::NewDiscreteStates,
        Call::EnterContinuousTime,
        Call::CompletedStep,
        Call::SetTime,
        Call::SetStates,
        Call::MeArray,
        Call::Jacobian,
    ];
}

impl Known {
    fn new() -> Self {
        Known {
            state: Instantiated,
            time: 0.0,
            next_event: None,
            events_known: false,
            wild: false,
        }
    }
}

/// The interface of sequence `seed`: even seeds co-simulation, odd ones model exchange.
fn interface_of(seed: u64) -> Interface {
    if seed.is_multiple_of(2) {
        Interface::Cs
    } else {
        Interface::Me
    }
}

/// The child: runs sequence `seed` on the FMU unpacked in `dir`, prints its tally.
fn child(spec: &str) {
    let (dir, seed) = spec.rsplit_once(':').expect("DIR:SEED");
    let seed: u64 = seed.parse().expect("seed");
    let fmu = Fmu::from_dir(Path::new(dir)).unwrap_or_else(|e| panic!("{e}"));
    let ports = Ports::of(&fmu);
    let iface = interface_of(seed);
    let inst = match iface {
        Interface::Cs => fmu.instantiate("fuzz", false).map(Inst::Cs),
        Interface::Me => fmu.instantiate_model_exchange("fuzz", false).map(Inst::Me),
    }
    .unwrap_or_else(|e| panic!("{e}"));
    let mut run = Run {
        fmu: &fmu,
        iface,
        inst,
        ports: &ports,
        rng: Rng(seed),
        known: Known::new(),
        start: 0.0,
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
    let by_state: Vec<String> = t.by_state.iter().map(|n| n.to_string()).collect();
    println!(
        "TALLY {} {} {} {} {} {}",
        t.calls,
        t.ok_where_error,
        t.error_where_ok,
        t.errors_without_message,
        t.restore_mismatches,
        by_state.join(" ")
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
    if numbers.len() != 5 + 8 {
        tally.output_on_std_streams += 1;
        notes.push(format!("{name} seed {seed}: unexpected output: {report:?}"));
        return;
    }
    tally.calls += numbers[0];
    tally.ok_where_error += numbers[1];
    tally.error_where_ok += numbers[2];
    tally.errors_without_message += numbers[3];
    tally.restore_mismatches += numbers[4];
    for (a, b) in tally.by_state.iter_mut().zip(&numbers[5..]) {
        *a += b;
    }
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

/// A fuzz test's `main`: the sequences of `iface` among the campaign's seeds, on every
/// FMU; `test` is the binary's name, for `--list` and the verdict.
pub fn campaign(iface: Interface, test: &str) {
    if let Ok(spec) = std::env::var(CHILD_ENV) {
        child(&spec);
        return;
    }
    // `cargo test -- --list` and filters: this binary has one test, the campaign.
    if std::env::args().any(|a| a == "--list") {
        println!("{test}: test");
        return;
    }
    let sequences = env_number("FUZZ_SEQUENCES", 200);
    let first_seed = env_number("FUZZ_SEED", 1);
    let exe = std::env::current_exe().unwrap();
    let label = iface.label();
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
            if interface_of(seed) == iface {
                run_sequence(&exe, &dir, seed, &mut tally, &mut notes, name);
            }
        }
        println!("{name} {label}: {tally:?}");
        total.add(&tally);
    }
    println!("all FMUs, {label}: {total:?}");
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
    let failures = total.failures();
    // No seed of this interface among very few (FUZZ_SEQUENCES=1 draws one odd seed).
    assert!(
        total.calls > 0 || total.sequences == 0 && sequences < 2,
        "no call was made"
    );
    // The sequences reach the running states of their machine.
    if sequences >= 20 {
        for &state in iface.running_states() {
            assert!(
                total.by_state[state as usize] > 0,
                "no call was made in {state:?}: {total:?}"
            );
        }
    }
    if failures > 0 {
        eprintln!("{test}: {failures} findings ({} notes)", notes.len());
        std::process::exit(1);
    }
}
