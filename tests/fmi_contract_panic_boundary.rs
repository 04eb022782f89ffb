//! A model that panics, exported with the same macro as the real FMUs and called through
//! its C functions: the panic must come back as a logged fmi2Error, never cross the
//! boundary, and leave the instance resettable. It also shows that a new FMU is a struct
//! and a variable table, with no unsafe code.

use std::ffi::{CString, c_void};
use std::sync::Mutex;

use diffdrive::fmi2::model::{
    DefaultExperiment, Log, Model, ModelInfo, Start, StepError, Variable,
};
use diffdrive::fmi2::types::*;
use serde::{Deserialize, Serialize};

#[derive(Clone, Default, Serialize, Deserialize)]
pub struct Fragile {
    trigger: f64,
    out: f64,
}

impl Model for Fragile {
    fn info() -> ModelInfo {
        ModelInfo {
            model_identifier: "Fragile",
            model_name: "Fragile",
            description: "panics when trigger > 0",
            version: "0",
            generation_date: "2026-12-13T00:00:00Z",
            default_experiment: DefaultExperiment {
                start_time: 0.0,
                stop_time: 1.0,
                step_size: 0.1,
                tolerance: 1e-6,
            },
            needs_resources: false,
            documentation: "",
        }
    }
    fn variables() -> Vec<Variable<Self>> {
        vec![
            Variable::real("trigger", 1, |m: &mut Fragile| &mut m.trigger).input(Start::Real(0.0)),
            Variable::real("out", 2, |m: &mut Fragile| &mut m.out)
                .output()
                .feedthrough(&[1]),
        ]
    }
    fn calculate(&mut self) {
        assert!(
            self.trigger < 2.0,
            "calculate saw trigger = {}",
            self.trigger
        );
        self.out = self.trigger;
    }
    fn do_step(&mut self, _t: f64, _h: f64, _log: &mut dyn Log) -> Result<(), StepError> {
        assert!(
            self.trigger <= 0.0,
            "do_step saw trigger = {}",
            self.trigger
        );
        Ok(())
    }
}

diffdrive::export_fmu!(Fragile);
use __fmi2_exports::*;

static MESSAGES: Mutex<Vec<String>> = Mutex::new(Vec::new());

extern "C" fn record(_: *mut c_void, _: fmi2String, _: fmi2Status, _: fmi2String, msg: fmi2String) {
    // SAFETY: the FMU passes a NUL-terminated message.
    let text = unsafe { std::ffi::CStr::from_ptr(msg) }
        .to_string_lossy()
        .into_owned();
    MESSAGES.lock().unwrap().push(text);
}

fn callbacks() -> fmi2CallbackFunctions {
    fmi2CallbackFunctions {
        logger: diffdrive::importer::as_variadic_logger(record),
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: std::ptr::null_mut(),
    }
}

#[test]
fn panics_become_logged_errors_and_reset_recovers() {
    assert!(diffdrive::fmi2::description::problems::<Fragile>().is_empty());
    let functions = callbacks();
    let name = CString::new("fragile").unwrap();
    let guid = CString::new(diffdrive::fmi2::description::guid::<Fragile>()).unwrap();
    let (trigger, out) = (1u32, 2u32);
    // SAFETY: the exported functions are called as an importer would, with valid pointers.
    unsafe {
        let c = fmi2Instantiate(
            name.as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &functions,
            0,
            0,
        );
        assert!(!c.is_null());
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        assert_eq!(fmi2SetReal(c, &trigger, 1, &1.0), fmi2OK);
        assert_eq!(fmi2DoStep(c, 0.0, 0.1, 1), fmi2Error);
        assert!(
            MESSAGES
                .lock()
                .unwrap()
                .iter()
                .any(|m| m.contains("internal error (panic): do_step saw trigger = 1"))
        );
        assert_eq!(
            fmi2DoStep(c, 0.0, 0.1, 1),
            fmi2Error,
            "the instance is in the Error state"
        );

        assert_eq!(fmi2Reset(c), fmi2OK);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(fmi2SetReal(c, &trigger, 1, &3.0), fmi2OK);
        let mut value = 0.0;
        assert_eq!(
            fmi2GetReal(c, &out, 1, &mut value),
            fmi2Error,
            "a panic in a Get is caught too"
        );
        assert_eq!(fmi2Reset(c), fmi2OK);
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        assert_eq!(fmi2DoStep(c, 0.0, 0.1, 1), fmi2OK);
        assert_eq!(fmi2GetReal(c, &out, 1, &mut value), fmi2OK);
        fmi2FreeInstance(c);
    }
}

/// One panic in fmi2DoStep, caught at the boundary; run in a child process by the test
/// below, with the panic hook of an FMU binary installed when `QUIET` is set.
#[test]
#[ignore = "run in a child process by panics_print_nothing_on_the_importers_stderr"]
fn caught_panic_child() {
    if std::env::var_os("QUIET").is_some() {
        diffdrive::fmi2::ffi::quiet_panics();
    }
    let functions = callbacks();
    let name = CString::new("fragile").unwrap();
    let guid = CString::new(diffdrive::fmi2::description::guid::<Fragile>()).unwrap();
    // SAFETY: the exported functions are called as an importer would, with valid pointers.
    unsafe {
        let c = fmi2Instantiate(
            name.as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            std::ptr::null(),
            &functions,
            0,
            0,
        );
        assert_eq!(fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0), fmi2OK);
        assert_eq!(fmi2EnterInitializationMode(c), fmi2OK);
        assert_eq!(fmi2ExitInitializationMode(c), fmi2OK);
        assert_eq!(fmi2SetReal(c, &1u32, 1, &1.0), fmi2OK);
        assert_eq!(fmi2DoStep(c, 0.0, 0.1, 1), fmi2Error);
        fmi2FreeInstance(c);
    }
}

/// An FMU binary's caught panic reaches the importer through the logger only: its
/// message is not also printed to the process's stderr (the FMU crates install the quiet
/// hook, feature `fmu-binary`). Without the hook std prints it, which shows the check sees
/// stderr.
#[test]
fn panics_print_nothing_on_the_importers_stderr() {
    let run = |quiet: bool| {
        let mut cmd = std::process::Command::new(std::env::current_exe().unwrap());
        cmd.args([
            "--ignored",
            "--exact",
            "caught_panic_child",
            "--nocapture",
            "--test-threads=1",
        ]);
        if quiet {
            cmd.env("QUIET", "1");
        }
        let out = cmd.output().unwrap();
        assert!(out.status.success(), "the child failed: {out:?}");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    assert!(run(false).contains("do_step saw trigger = 1"));
    let quiet = run(true);
    assert!(
        !quiet.contains("do_step saw trigger"),
        "the panic was printed: {quiet}"
    );
}
