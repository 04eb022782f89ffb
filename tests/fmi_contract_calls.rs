//! The packaged FMUs through their C ABI: the wrong-call table of the FMI checklist, the
//! state machine, lazy outputs, tunable parameters, Reset, FMU state, logging, threads and
//! repeated instantiation.

mod common;

use std::ffi::CString;
use std::ptr::{null, null_mut};

use common::*;
use diffdrive::fmi2::types::*;
use diffdrive::importer::{Fmu, Slave};

fn error_of<T: std::fmt::Debug>(
    r: Result<T, diffdrive::importer::CallError>,
) -> diffdrive::importer::CallError {
    r.expect_err("the call should have failed")
}

fn logged(inst: &Slave, needle: &str) -> bool {
    inst.take_messages()
        .iter()
        .any(|m| m.message.contains(needle))
}

#[test]
fn null_component_is_an_error_everywhere() {
    let fmu = open("DiffDriveRobot");
    let api = &fmu.api;
    let c: fmi2Component = null_mut();
    let mut x = 0.0;
    let vr = 10u32;
    // SAFETY: every function must accept a NULL component and return fmi2Error.
    unsafe {
        assert_eq!(
            (api.cosimulation.as_ref().unwrap().fmi2DoStep)(c, 0.0, 1e-3, 1),
            fmi2Error
        );
        assert_eq!((api.fmi2GetReal)(c, &vr, 1, &mut x), fmi2Error);
        assert_eq!((api.fmi2SetReal)(c, &vr, 1, &x), fmi2Error);
        assert_eq!((api.fmi2EnterInitializationMode)(c), fmi2Error);
        assert_eq!((api.fmi2ExitInitializationMode)(c), fmi2Error);
        assert_eq!((api.fmi2SetupExperiment)(c, 0, 0.0, 0.0, 0, 0.0), fmi2Error);
        assert_eq!((api.fmi2Terminate)(c), fmi2Error);
        assert_eq!((api.fmi2Reset)(c), fmi2Error);
        assert_eq!((api.fmi2SetDebugLogging)(c, 1, 0, null()), fmi2Error);
        let mut s: fmi2FMUstate = null_mut();
        assert_eq!((api.fmi2GetFMUstate)(c, &mut s), fmi2Error);
        assert_eq!(
            (api.cosimulation.as_ref().unwrap().fmi2GetRealStatus)(
                c,
                fmi2LastSuccessfulTime,
                &mut x
            ),
            fmi2Error
        );
        assert_eq!(
            (api.cosimulation.as_ref().unwrap().fmi2CancelStep)(c),
            fmi2Error
        );
        (api.fmi2FreeInstance)(c);
    }
}

#[test]
fn types_platform_and_version() {
    let fmu = open("WheelDrive");
    // SAFETY: both return static strings.
    unsafe {
        assert_eq!(
            std::ffi::CStr::from_ptr((fmu.api.fmi2GetTypesPlatform)())
                .to_str()
                .unwrap(),
            "default"
        );
        assert_eq!(
            std::ffi::CStr::from_ptr((fmu.api.fmi2GetVersion)())
                .to_str()
                .unwrap(),
            "2.0"
        );
    }
}

#[test]
fn empty_arrays_with_null_pointers_are_ok() {
    let fmu = open("DiffDriveRobot");
    let inst = initialized(&fmu, "r", &[]);
    let (api, c) = inst.raw();
    // SAFETY: nvr = 0, so the NULL arrays are never read.
    unsafe {
        assert_eq!((api.fmi2GetReal)(c, null(), 0, null_mut()), fmi2OK);
        assert_eq!((api.fmi2SetReal)(c, null(), 0, null()), fmi2OK);
        assert_eq!((api.fmi2GetInteger)(c, null(), 0, null_mut()), fmi2OK);
        assert_eq!((api.fmi2SetBoolean)(c, null(), 0, null()), fmi2OK);
        assert_eq!((api.fmi2GetString)(c, null(), 0, null_mut()), fmi2OK);
        assert_eq!((api.fmi2SetString)(c, null(), 0, null()), fmi2OK);
    }
}

#[test]
fn null_arrays_with_values_are_errors() {
    let fmu = open("DiffDriveRobot");
    let inst = initialized(&fmu, "r", &[]);
    let (api, c) = inst.raw();
    let vr = fmu.vr("x").unwrap();
    let mut x = 0.0;
    // SAFETY: NULL arrays with nvr > 0 must be refused without being read.
    unsafe {
        assert_eq!((api.fmi2GetReal)(c, null(), 1, &mut x), fmi2Error);
    }
    assert!(logged(&inst, "vr is NULL"));
    let inst = initialized(&fmu, "r", &[]);
    let (api, c) = inst.raw();
    // SAFETY: as above.
    unsafe {
        assert_eq!((api.fmi2GetReal)(c, &vr, 1, null_mut()), fmi2Error);
    }
    assert!(logged(&inst, "value is NULL"));
}

#[test]
fn unknown_vr_wrong_type_and_non_settable_are_errors() {
    let fmu = open("DiffDriveRobot");
    let mut inst = initialized(&fmu, "r", &[]);
    let e = error_of(inst.get_real(&[9999]));
    assert_eq!(e.status, Status::Error);
    assert!(
        e.messages
            .iter()
            .any(|m| m.contains("unknown value reference 9999")),
        "{e}"
    );

    let mut inst = initialized(&fmu, "r", &[]);
    let e = error_of(inst.get_integer(&[fmu.vr("x").unwrap()]));
    assert!(
        e.messages
            .iter()
            .any(|m| m.contains("is a Real, not a Integer")),
        "{e}"
    );

    let mut inst = initialized(&fmu, "r", &[]);
    let e = error_of(inst.set_real(&[fmu.vr("x").unwrap()], &[1.0]));
    assert!(
        e.messages
            .iter()
            .any(|m| m.contains("'x' is a continuous output and cannot be set")),
        "{e}"
    );

    let mut inst = initialized(&fmu, "r", &[]);
    let e = error_of(inst.set_real(&[fmu.vr("r").unwrap()], &[0.03]));
    assert!(
        e.messages
            .iter()
            .any(|m| m.contains("cannot change after initialization")),
        "{e}"
    );
}

#[test]
fn nan_and_out_of_range_values_are_discarded_and_the_instance_goes_on() {
    let fmu = open("DiffDriveRobot");
    let mut inst = initialized(&fmu, "r", &[]);
    let u_r = fmu.vr("u_R").unwrap();
    inst.set_real(&[u_r], &[1.5]).unwrap();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let e = error_of(inst.set_real(&[u_r], &[bad]));
        assert_eq!(e.status, Status::Discard);
        assert!(
            e.messages.iter().any(|m| m.contains("must be finite")),
            "{e}"
        );
    }
    assert_eq!(
        inst.get_real(&[u_r]).unwrap(),
        vec![1.5],
        "the refused value was not stored"
    );
    inst.do_step(0.0, 1e-3).unwrap();

    let mut fresh = fmu.instantiate("p", false).unwrap();
    let r = fmu.vr("r").unwrap();
    let e = error_of(fresh.set_real(&[r, u_r], &[-1.0, 2.0]));
    assert_eq!(e.status, Status::Discard);
    assert!(
        e.messages.iter().any(|m| m.contains("outside its range")),
        "{e}"
    );
    fresh.initialize(0.0, None).unwrap();
    assert_eq!(
        fresh.get_real(&[r, u_r]).unwrap(),
        vec![0.025, 0.0],
        "nothing of the refused call was stored"
    );
}

#[test]
fn wrong_time_bad_step_and_past_stop_time_are_errors() {
    let fmu = open("WheelDrive");
    let mut inst = initialized(&fmu, "w", &[]);
    let e = error_of(inst.do_step(0.5, 1e-3));
    assert!(
        e.messages
            .iter()
            .any(|m| m.contains("does not match the instance's time 0")),
        "{e}"
    );

    let mut inst = initialized(&fmu, "w", &[]);
    assert_eq!(error_of(inst.do_step(0.0, 0.0)).status, Status::Error);
    let mut inst = initialized(&fmu, "w", &[]);
    assert_eq!(error_of(inst.do_step(0.0, -1e-3)).status, Status::Error);
    let mut inst = initialized(&fmu, "w", &[]);
    assert_eq!(error_of(inst.do_step(0.0, f64::NAN)).status, Status::Error);

    let mut inst = fmu.instantiate("w", false).unwrap();
    inst.initialize(0.0, Some(0.01)).unwrap();
    for k in 0..10 {
        inst.do_step(k as f64 * 1e-3, 1e-3).unwrap();
    }
    let e = error_of(inst.do_step(0.01, 1e-3));
    assert!(
        e.messages.iter().any(|m| m.contains("past the stop time")),
        "{e}"
    );
}

#[test]
fn a_master_accumulating_time_is_accepted() {
    let fmu = open("WheelDrive");
    let mut inst = initialized(&fmu, "w", &[]);
    let mut t = 0.0;
    for _ in 0..10_000 {
        inst.do_step(t, 1e-4).unwrap();
        t += 1e-4;
    }
    assert!((inst.last_successful_time().unwrap() - 1.0).abs() < 1e-12);
}

#[test]
fn after_an_error_only_reset_free_get_and_set_state_work() {
    let fmu = open("WheelDrive");
    let mut inst = initialized(&fmu, "w", &[]);
    let omega = fmu.vr("omega").unwrap();
    let saved = inst.get_state(None).unwrap();
    assert_eq!(error_of(inst.get_real(&[9999])).status, Status::Error);
    assert_eq!(error_of(inst.do_step(0.0, 1e-3)).status, Status::Error);
    assert!(logged(
        &inst,
        "illegal call sequence: fmi2DoStep is not allowed in state Error"
    ));
    assert_eq!(
        error_of(inst.set_real(&[fmu.vr("u").unwrap()], &[1.0])).status,
        Status::Error
    );
    assert_eq!(inst.get_real(&[omega]).unwrap(), vec![0.0]);
    inst.set_state(&saved).unwrap();
    inst.do_step(0.0, 1e-3).unwrap();
    inst.free_state(saved).unwrap();
    assert_eq!(error_of(inst.get_real(&[9999])).status, Status::Error);
    inst.reset().unwrap();
    inst.initialize(0.0, None).unwrap();
    inst.do_step(0.0, 1e-3).unwrap();
}

#[test]
fn illegal_call_sequences_are_errors() {
    let fmu = open("WheelDrive");
    let mut inst = fmu.instantiate("w", false).unwrap();
    assert_eq!(error_of(inst.do_step(0.0, 1e-3)).status, Status::Error);
    let mut inst = fmu.instantiate("w", false).unwrap();
    assert_eq!(
        error_of(inst.exit_initialization_mode()).status,
        Status::Error
    );
    let mut inst = fmu.instantiate("w", false).unwrap();
    assert_eq!(
        error_of(inst.get_real(&[fmu.vr("omega").unwrap()])).status,
        Status::Error
    );
    let mut inst = initialized(&fmu, "w", &[]);
    assert_eq!(
        error_of(inst.setup_experiment(0.0, None)).status,
        Status::Error
    );
    let mut inst = initialized(&fmu, "w", &[]);
    inst.terminate().unwrap();
    assert_eq!(error_of(inst.do_step(0.0, 1e-3)).status, Status::Error);
}

#[test]
fn unsupported_optional_functions_are_logged_errors() {
    let fmu = open("DiffDriveRobot");
    let vr = fmu.vr("u_R").unwrap();
    let order = 1;
    let value = 0.0;
    let mut out = 0.0;
    type Call = fn(&Api, fmi2Component, u32, &i32, &f64, &mut f64) -> fmi2Status;
    use diffdrive::importer::Api;
    let calls: [(&str, Call); 4] = [
        // SAFETY (all four): valid pointers to single elements.
        ("fmi2GetDirectionalDerivative", |a, c, vr, _, v, o| unsafe {
            let f = a.fmi2GetDirectionalDerivative.expect("exported");
            f(c, &vr, 1, &vr, 1, v, o)
        }),
        (
            "fmi2SetRealInputDerivatives",
            |a, c, vr, ord, v, _| unsafe {
                (a.cosimulation.as_ref().unwrap().fmi2SetRealInputDerivatives)(c, &vr, 1, ord, v)
            },
        ),
        (
            "fmi2GetRealOutputDerivatives",
            |a, c, vr, ord, _, o| unsafe {
                (a.cosimulation
                    .as_ref()
                    .unwrap()
                    .fmi2GetRealOutputDerivatives)(c, &vr, 1, ord, o)
            },
        ),
        ("fmi2CancelStep", |a, c, _, _, _, _| unsafe {
            (a.cosimulation.as_ref().unwrap().fmi2CancelStep)(c)
        }),
    ];
    for (name, call) in calls {
        let inst = initialized(&fmu, "r", &[]);
        let (api, c) = inst.raw();
        assert_eq!(
            call(api, c, vr, &order, &value, &mut out),
            fmi2Error,
            "{name}"
        );
        assert!(
            logged(&inst, &format!("{name} is not supported")),
            "{name} logs why"
        );
    }
}

#[test]
fn debug_logging_categories_are_checked_and_honoured() {
    let fmu = open("WheelDrive");
    let mut inst = fmu.instantiate("w", false).unwrap();
    inst.initialize(0.0, None).unwrap();
    inst.do_step(0.0, 1e-3).unwrap();
    assert!(
        inst.take_messages().is_empty(),
        "nothing is logged with logging off"
    );

    inst.set_debug_logging(true, &["logEvents"]).unwrap();
    inst.do_step(1e-3, 1e-3).unwrap();
    inst.set_real(&[fmu.vr("U_max").unwrap()], &[3.0]).unwrap();
    let msgs = inst.take_messages();
    assert!(msgs.iter().all(|m| m.category == "logEvents"), "{msgs:?}");
    assert!(
        msgs.iter()
            .any(|m| m.message.contains("parameters changed")),
        "{msgs:?}"
    );

    inst.set_debug_logging(true, &["logFmiCalls"]).unwrap();
    inst.do_step(2e-3, 1e-3).unwrap();
    assert!(
        inst.take_messages()
            .iter()
            .any(|m| m.category == "logFmiCalls" && m.message.contains("fmi2DoStep"))
    );

    inst.set_debug_logging(false, &[]).unwrap();
    inst.do_step(3e-3, 1e-3).unwrap();
    assert!(inst.take_messages().is_empty());

    let e = error_of(inst.set_debug_logging(true, &["logNoSuchThing"]));
    assert!(
        e.messages
            .iter()
            .any(|m| m.contains("unknown log category 'logNoSuchThing'")),
        "{e}"
    );

    let inst = initialized(&fmu, "w", &[]);
    let (api, c) = inst.raw();
    // SAFETY: categories NULL with n > 0 must be refused without being read.
    assert_eq!(
        unsafe { (api.fmi2SetDebugLogging)(c, 1, 2, null()) },
        fmi2Error
    );
}

#[test]
fn errors_are_logged_even_with_logging_off() {
    let fmu = open("WheelDrive");
    let mut inst = fmu.instantiate("w", false).unwrap();
    let _ = inst.do_step(0.0, 1e-3);
    let msgs = inst.take_messages();
    assert_eq!(msgs.len(), 1, "{msgs:?}");
    assert_eq!(msgs[0].status, fmi2Error);
    assert_eq!(msgs[0].category, "logStatusError");
    assert_eq!(msgs[0].instance, "w");
}

extern "C" fn count_log(
    env: *mut std::ffi::c_void,
    _: fmi2String,
    _: fmi2Status,
    _: fmi2String,
    _: fmi2String,
) {
    // SAFETY: env is the counter the test registered.
    unsafe { *(env as *mut usize) += 1 };
}

#[test]
fn instantiate_refuses_bad_arguments_with_null_and_a_message() {
    let fmu = open("DiffDriveRobot");
    let mut count = 0usize;
    let logger = diffdrive::importer::as_variadic_logger(count_log);
    let functions = fmi2CallbackFunctions {
        logger,
        allocateMemory: None,
        freeMemory: None,
        stepFinished: None,
        componentEnvironment: &mut count as *mut usize as *mut std::ffi::c_void,
    };
    let no_logger = fmi2CallbackFunctions {
        logger: None,
        ..functions
    };
    let name = CString::new("robot").unwrap();
    let empty = CString::new("").unwrap();
    let guid = CString::new(fmu.description.guid.clone()).unwrap();
    let wrong = CString::new("{00000000-0000-0000-0000-000000000000}").unwrap();
    let res = CString::new(fmu.resource_uri()).unwrap();
    let cases: Vec<(
        &str,
        fmi2String,
        fmi2Type,
        fmi2String,
        *const fmi2CallbackFunctions,
        bool,
    )> = vec![
        (
            "NULL functions",
            name.as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            null(),
            false,
        ),
        (
            "NULL logger",
            name.as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            &no_logger,
            false,
        ),
        (
            "NULL name",
            null(),
            fmi2CoSimulation,
            guid.as_ptr(),
            &functions,
            true,
        ),
        (
            "empty name",
            empty.as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            &functions,
            true,
        ),
        (
            "NULL GUID",
            name.as_ptr(),
            fmi2CoSimulation,
            null(),
            &functions,
            true,
        ),
        (
            "wrong GUID",
            name.as_ptr(),
            fmi2CoSimulation,
            wrong.as_ptr(),
            &functions,
            true,
        ),
        (
            "an fmuType that is neither model exchange nor co-simulation",
            name.as_ptr(),
            2,
            guid.as_ptr(),
            &functions,
            true,
        ),
    ];
    for (what, n, ty, g, f, logs) in cases {
        let before = count;
        // SAFETY: all pointers are NULL or valid strings/structs.
        let c = unsafe { (fmu.api.fmi2Instantiate)(n, ty, g, res.as_ptr(), f, 0, 0) };
        assert!(c.is_null(), "{what} must be refused");
        assert_eq!(count > before, logs, "{what}: logged");
    }
    // SAFETY: valid arguments; the component is freed at once.
    let c = unsafe {
        (fmu.api.fmi2Instantiate)(
            name.as_ptr(),
            fmi2CoSimulation,
            guid.as_ptr(),
            res.as_ptr(),
            &functions,
            0,
            0,
        )
    };
    assert!(!c.is_null());
    // SAFETY: a live component, freed once.
    unsafe { (fmu.api.fmi2FreeInstance)(c) };
}

#[test]
fn get_after_set_reflects_new_inputs_in_initialization_mode() {
    let fmu = open("DiffDriveRobot");
    let mut inst = fmu.instantiate("r", false).unwrap();
    let (u_r, applied, x, x0) = (
        fmu.vr("u_R").unwrap(),
        fmu.vr("u_R_applied").unwrap(),
        fmu.vr("x").unwrap(),
        fmu.vr("x0").unwrap(),
    );
    inst.setup_experiment(0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    inst.set_real(&[u_r, x0], &[1.0, 0.5]).unwrap();
    assert_eq!(inst.get_real(&[applied, x]).unwrap(), vec![1.0, 0.5]);
    // At rest the current limit allows R_a I_max = 1.9083 V.
    inst.set_real(&[u_r], &[3.0]).unwrap();
    let a = inst.get_real(&[applied]).unwrap()[0];
    assert!((a - 1.9083).abs() < 1e-12, "{a}");
    inst.exit_initialization_mode().unwrap();
    inst.set_real(&[fmu.vr("I_max").unwrap()], &[0.5]).unwrap();
    let a = inst.get_real(&[applied]).unwrap()[0];
    assert!(
        (a - 0.5 * 1.9083).abs() < 1e-12,
        "tunable I_max applies at once: {a}"
    );
}

#[test]
fn inconsistent_tunable_parameters_are_refused_and_kept() {
    let fmu = open("WheelDrive");
    let mut inst = initialized(&fmu, "w", &[]);
    let (umin, umax) = (fmu.vr("U_min").unwrap(), fmu.vr("U_max").unwrap());
    let e = error_of(inst.set_real(&[umax], &[-1.0]));
    assert_eq!(e.status, Status::Discard);
    assert!(
        e.messages.iter().any(|m| m.contains("must be below U_max")),
        "{e}"
    );
    assert_eq!(inst.get_real(&[umin, umax]).unwrap(), vec![0.0, 4.0]);
    inst.do_step(0.0, 1e-3).unwrap();

    let mut inst = fmu.instantiate("w", false).unwrap();
    inst.set_real(&[umin], &[5.0]).unwrap();
    inst.setup_experiment(0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    let e = error_of(inst.exit_initialization_mode());
    assert!(
        e.messages
            .iter()
            .any(|m| m.contains("U_min = 5 V must be below U_max = 4 V")),
        "{e}"
    );
}

#[test]
fn reset_restores_the_just_instantiated_state() {
    let fmu = open("DiffDriveRobot");
    let mut inst = initialized(&fmu, "r", &[("x0", 1.0)]);
    let first = run(
        &fmu,
        &mut inst,
        0.0,
        1e-3,
        300,
        &[("u_R", 3.0), ("u_L", 2.0)],
        ROBOT_STATES,
    );
    inst.reset().unwrap();
    inst.set_real(&[fmu.vr("x0").unwrap()], &[1.0]).unwrap();
    inst.initialize(0.0, None).unwrap();
    assert_eq!(
        inst.get_real(&[fmu.vr("u_R").unwrap()]).unwrap(),
        vec![0.0],
        "inputs back at start"
    );
    let again = run(
        &fmu,
        &mut inst,
        0.0,
        1e-3,
        300,
        &[("u_R", 3.0), ("u_L", 2.0)],
        ROBOT_STATES,
    );
    assert_eq!(first, again);
}

#[test]
fn saved_and_serialized_states_continue_bit_for_bit() {
    let fmu = open("DiffDriveRobot");
    let inputs = [("u_R", 3.5), ("u_L", 1.0)];
    let mut inst = initialized(&fmu, "r", &[]);
    run(&fmu, &mut inst, 0.0, 1e-3, 400, &inputs, ROBOT_STATES);
    let saved = inst.get_state(None).unwrap();
    let bytes = inst.serialize_state(&saved).unwrap();
    let reference = run(&fmu, &mut inst, 0.4, 1e-3, 400, &inputs, ROBOT_STATES);

    inst.set_state(&saved).unwrap();
    let restored = run(&fmu, &mut inst, 0.4, 1e-3, 400, &inputs, ROBOT_STATES);
    assert_eq!(reference, restored);
    let reused = inst.get_state(Some(saved)).unwrap();
    inst.free_state(reused).unwrap();

    let mut other = fmu.instantiate("other", false).unwrap();
    let state = other.deserialize_state(&bytes).unwrap();
    other.set_state(&state).unwrap();
    other.free_state(state).unwrap();
    let from_bytes = run(&fmu, &mut other, 0.4, 1e-3, 400, &inputs, ROBOT_STATES);
    assert_eq!(reference, from_bytes);
}

#[test]
fn corrupt_or_foreign_state_bytes_are_refused() {
    let fmu = open("DiffDriveRobot");
    let mut inst = initialized(&fmu, "r", &[]);
    run(&fmu, &mut inst, 0.0, 1e-3, 10, &[("u_R", 1.0)], &["x"]);
    let saved = inst.get_state(None).unwrap();
    let bytes = inst.serialize_state(&saved).unwrap();
    let mut flipped = bytes.clone();
    let mid = flipped.len() / 2;
    flipped[mid] ^= 0x40;
    let wheel = open("WheelDrive");
    let mut w = initialized(&wheel, "w", &[]);
    let ws = w.get_state(None).unwrap();
    let wheel_bytes = w.serialize_state(&ws).unwrap();
    let cases: [(&str, Vec<u8>, &str); 4] = [
        ("flipped byte", flipped, "checksum"),
        (
            "truncated",
            bytes[..bytes.len() - 9].to_vec(),
            "payload bytes",
        ),
        ("empty", Vec::new(), "too few"),
        ("another FMU's state", wheel_bytes, "GUID"),
    ];
    for (what, data, needle) in cases {
        let mut fresh = initialized(&fmu, "r", &[]);
        let e = error_of(fresh.deserialize_state(&data));
        assert_eq!(e.status, Status::Error, "{what}");
        assert!(e.messages.iter().any(|m| m.contains(needle)), "{what}: {e}");
    }
}

#[test]
fn a_numerical_failure_is_discarded_with_the_state_kept() {
    let fmu = open("DiffDriveRobot");
    let mut inst = initialized(&fmu, "r", &[]);
    run(
        &fmu,
        &mut inst,
        0.0,
        1e-3,
        5,
        &[("u_R", 2.0), ("u_L", 2.0)],
        &["x"],
    );
    let before = inst
        .get_real(&[fmu.vr("x").unwrap(), fmu.vr("v").unwrap()])
        .unwrap();
    // A finite but absurd torque overflows the wheel speed within the step.
    inst.set_real(&[fmu.vr("tau_zR").unwrap()], &[1e306])
        .unwrap();
    let e = error_of(inst.do_step(5e-3, 1e-3));
    assert_eq!(e.status, Status::Discard, "{e}");
    assert!((inst.last_successful_time().unwrap() - 5e-3).abs() < 1e-15);
    assert!(inst.terminated().unwrap());
    let after = inst
        .get_real(&[fmu.vr("x").unwrap(), fmu.vr("v").unwrap()])
        .unwrap();
    assert_eq!(before, after, "the failed step left the state as it was");
    assert_eq!(
        error_of(inst.do_step(5e-3, 1e-3)).status,
        Status::Error,
        "no step after a failed one"
    );
    inst.reset().unwrap();
    inst.initialize(0.0, None).unwrap();
    inst.do_step(0.0, 1e-3).unwrap();
    inst.terminate().unwrap();
}

#[test]
fn status_kinds_that_do_not_apply_are_discarded() {
    let fmu = open("WheelDrive");
    let inst = initialized(&fmu, "w", &[]);
    let (api, c) = inst.raw();
    let mut s = 0;
    let mut i = 0;
    let mut b = 0;
    let mut x = 0.0;
    let mut p: fmi2String = null();
    // SAFETY: valid writable outputs.
    unsafe {
        assert_eq!(
            (api.cosimulation.as_ref().unwrap().fmi2GetStatus)(c, fmi2DoStepStatus, &mut s),
            fmi2Discard
        );
        assert_eq!(
            (api.cosimulation.as_ref().unwrap().fmi2GetIntegerStatus)(
                c,
                fmi2LastSuccessfulTime,
                &mut i
            ),
            fmi2Discard
        );
        assert_eq!(
            (api.cosimulation.as_ref().unwrap().fmi2GetStringStatus)(c, fmi2PendingStatus, &mut p),
            fmi2Discard
        );
        assert_eq!(
            (api.cosimulation.as_ref().unwrap().fmi2GetBooleanStatus)(c, fmi2DoStepStatus, &mut b),
            fmi2Discard
        );
        assert_eq!(
            (api.cosimulation.as_ref().unwrap().fmi2GetRealStatus)(
                c,
                fmi2LastSuccessfulTime,
                &mut x
            ),
            fmi2OK
        );
        assert_eq!(
            (api.cosimulation.as_ref().unwrap().fmi2GetBooleanStatus)(c, fmi2Terminated, &mut b),
            fmi2OK
        );
    }
    assert_eq!(b, 0);
}

fn robot_run(fmu: &Fmu, name: &str, u: (f64, f64)) -> Vec<Vec<f64>> {
    let mut inst = initialized(fmu, name, &[]);
    run(
        fmu,
        &mut inst,
        0.0,
        1e-3,
        2000,
        &[("u_R", u.0), ("u_L", u.1)],
        ROBOT_STATES,
    )
}

#[test]
fn instances_on_threads_match_a_sequential_run() {
    let fmu = open("DiffDriveRobot");
    let voltages = [(1.0, 2.0), (3.0, 3.0), (4.0, 0.5), (2.5, 2.0)];
    let sequential: Vec<_> = voltages
        .iter()
        .map(|&u| robot_run(&fmu, "seq", u))
        .collect();
    let threaded: Vec<_> = std::thread::scope(|s| {
        let handles: Vec<_> = voltages
            .iter()
            .enumerate()
            .map(|(k, &u)| {
                let fmu = &fmu;
                s.spawn(move || robot_run(fmu, &format!("thread{k}"), u))
            })
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(sequential, threaded);
    assert_ne!(
        sequential[0], sequential[1],
        "the runs differ, so the comparison means something"
    );
}

#[test]
fn a_thousand_instantiate_free_cycles_and_repeated_loads() {
    let fmu = open("WheelDrive");
    for k in 0..1000 {
        let mut inst = fmu.instantiate(&format!("w{k}"), false).unwrap();
        if k % 100 == 0 {
            inst.initialize(0.0, None).unwrap();
            inst.do_step(0.0, 1e-3).unwrap();
        }
    }
    drop(fmu);
    let mut last = None;
    for _ in 0..10 {
        let fmu = open("WheelDrive");
        let mut inst = initialized(&fmu, "w", &[]);
        let out = run(
            &fmu,
            &mut inst,
            0.0,
            1e-3,
            100,
            &[("u", 2.0)],
            &["omega", "i"],
        );
        if let Some(prev) = &last {
            assert_eq!(prev, &out, "a reloaded binary starts clean");
        }
        last = Some(out);
    }
}

/// A live FMU state of another of the project's FMUs is refused, not read as this FMU's:
/// every model tags its states with its own value, and the tag is read first.
#[test]
fn another_fmus_live_state_is_refused() {
    let wheel = open("WheelDrive");
    let w = initialized(&wheel, "w", &[]);
    let robot = open("DiffDriveRobot");
    let r = initialized(&robot, "r", &[]);
    let (wheel_api, wc) = w.raw();
    let (robot_api, rc) = r.raw();
    let mut state: fmi2FMUstate = std::ptr::null_mut();
    // SAFETY: a live component and a writable state handle.
    let got = unsafe { (wheel_api.fmi2GetFMUstate)(wc, &mut state) };
    assert_eq!(got, fmi2OK);
    // SAFETY: a live component; the state is a live state, of another FMU.
    let set = unsafe { (robot_api.fmi2SetFMUstate)(rc, state) };
    assert_eq!(set, fmi2Error);
    assert!(logged(&r, "not a live state of this FMU"));
    let mut foreign = state;
    // SAFETY: as above; FreeFMUstate must refuse it and leave it alone.
    let freed = unsafe { (robot_api.fmi2FreeFMUstate)(rc, &mut foreign) };
    assert_eq!(freed, fmi2Error);
    assert_eq!(foreign, state, "the foreign state was not taken");
    // SAFETY: the wheel's own live state, freed once by its own FMU.
    let own = unsafe { (wheel_api.fmi2FreeFMUstate)(wc, &mut state) };
    assert_eq!(own, fmi2OK);
    assert!(state.is_null());
}

#[test]
fn an_error_carries_the_messages_of_its_own_call_only() {
    let fmu = open("WheelDrive");
    let mut inst = fmu.instantiate("stale", true).unwrap();
    // A refused value: its message belongs to that call.
    let first = error_of(inst.set_real(&[fmu.vr("u").unwrap()], &[f64::NAN]));
    assert!(
        first
            .messages
            .iter()
            .any(|m| m.contains("NaN") || m.contains("finite")),
        "{first}"
    );
    // A later wrong call: its error names its own reason, not the refused value's.
    let second = error_of(inst.do_step(0.0, 1e-3));
    assert!(!second.messages.is_empty(), "{second}");
    assert!(
        second.messages.iter().all(|m| !first.messages.contains(m)),
        "stale messages in {second}"
    );
}
