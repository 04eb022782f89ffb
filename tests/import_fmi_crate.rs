//! The packaged FMUs (target/fmu/*.fmu) through an independent Rust importer, the `fmi`
//! crate 0.8 (rust-fmi): it unzips the archive, loads `binaries/linux64/<id>.so`,
//! instantiates for co-simulation and steps, and for model exchange, where the test
//! integrates with a fixed-step method of its own. Checks the physics with that importer,
//! and model exchange against co-simulation.
//!
//! What the crate's model-exchange side lacks, and the tests work around: the states and
//! derivatives of the description (`continuous_states`, `derivatives`: compiled out in
//! 0.8), so the state vector's value references are read here from ModelStructure and the
//! `derivative=` attributes; `nominal=` (not parsed); and `get_directional_derivative`
//! asserts `known_vrs.len() == dv_unknown_values.len()` where it means the seed's length,
//! so a call with as many knowns as unknowns is all it can make (each test call is one).

mod common;

use fmi::EventFlags;
use fmi::fmi2::import::Fmi2Import;
use fmi::fmi2::instance::{CoSimulation, Common, InstanceCS, InstanceME, ModelExchange};
use fmi::fmi2::schema::ScalarVariableElement;
use fmi::traits::FmiImport;

/// Steady-state wheel speed per volt of the default drive, rad/s/V (eq. (36)).
const GAIN: f64 = 21.23;
/// Wheel radius, m.
const R: f64 = 0.025;
const H: f64 = 1e-3;

/// What the tests check, as docs/compatibility.md lists it.
const CS_CHECK: &str = "steady state, current limit, straight line, turn, feedthrough";
const ME_CHECK: &str =
    "RK4 with events follows co-simulation; Jacobian; a controller's time events";

/// A record of docs/compatibility.md: the `fmi` crate ran `check` on these FMUs.
fn compat(interface: &str, check: &str, subjects: &[&str]) {
    let version = common::compat::locked_version("fmi");
    let record = common::compat::Record {
        importer: "fmi (Rust crate)",
        version: &version,
        interface,
        platform: "linux64",
        check,
        test: file!(),
    };
    common::compat::record(&record, subjects.iter().copied());
}

fn import(model_name: &str) -> Fmi2Import {
    fmi::import::from_path(common::fmu_file(model_name))
        .unwrap_or_else(|e| panic!("the fmi crate cannot import {model_name}.fmu: {e}"))
}

/// Value reference of a variable, looked up by name in the parsed model description.
fn vr(import: &Fmi2Import, name: &str) -> u32 {
    import
        .model_description()
        .model_variable_by_name(name)
        .unwrap_or_else(|e| panic!("{name}: {e}"))
        .value_reference
}

fn get(inst: &mut InstanceCS, vr: u32) -> f64 {
    let mut v = [f64::NAN];
    inst.get_real(&[vr], &mut v).expect("fmi2GetReal");
    v[0]
}

fn set(inst: &mut InstanceCS, pairs: &[(u32, f64)]) {
    let vrs: Vec<u32> = pairs.iter().map(|p| p.0).collect();
    let values: Vec<f64> = pairs.iter().map(|p| p.1).collect();
    inst.set_real(&vrs, &values).expect("fmi2SetReal");
}

/// Instantiates, sets `inputs` in Initialization Mode and leaves it.
fn start(import: &Fmi2Import, name: &str, inputs: &[(u32, f64)]) -> InstanceCS {
    let mut inst = import
        .instantiate_cs(name, false, false)
        .expect("fmi2Instantiate");
    assert_eq!(Common::get_version(&inst), "2.0");
    assert_eq!(inst.get_types_platform(), "default");
    assert_eq!(fmi::traits::FmiInstance::name(&inst), name);
    inst.setup_experiment(Some(1e-6), 0.0, None)
        .expect("fmi2SetupExperiment");
    Common::enter_initialization_mode(&mut inst).expect("fmi2EnterInitializationMode");
    set(&mut inst, inputs);
    Common::exit_initialization_mode(&mut inst).expect("fmi2ExitInitializationMode");
    inst
}

/// `n` steps of `H` from step `*k0` on, each at tc = k H (no accumulated rounding).
fn steps(inst: &mut InstanceCS, k0: &mut u64, n: u64) {
    for _ in 0..n {
        inst.do_step(*k0 as f64 * H, H, true).expect("fmi2DoStep");
        *k0 += 1;
    }
}

#[test]
fn model_description_parses_in_the_fmi_crate() {
    for (model_name, outputs) in [
        ("WheelDrive", &["omega", "i", "u_applied"][..]),
        (
            "DiffDriveRobot",
            &[
                "x", "y", "phi", "v", "omega", "omega_R", "omega_L", "i_R", "i_L",
            ][..],
        ),
    ] {
        let import = import(model_name);
        let md = import.model_description();
        assert_eq!(md.fmi_version, "2.0");
        assert_eq!(md.model_name, model_name);
        let cs = md.co_simulation.as_ref().expect("a CoSimulation element");
        assert_eq!(cs.model_identifier, model_name);
        let me = md.model_exchange.as_ref().expect("a ModelExchange element");
        assert_eq!(me.model_identifier, model_name, "one binary serves both");
        for name in outputs {
            vr(&import, name);
        }
        let exp = md.default_experiment.as_ref().expect("DefaultExperiment");
        assert_eq!(exp.step_size, Some(1e-3));
    }
    compat(
        "description",
        "the model description parses",
        &["WheelDrive", "DiffDriveRobot"],
    );
}

#[test]
fn wheel_steady_state_is_21_23_rad_s_per_volt() {
    let import = import("WheelDrive");
    let (u, omega, i, u_applied) = (
        vr(&import, "u"),
        vr(&import, "omega"),
        vr(&import, "i"),
        vr(&import, "u_applied"),
    );
    for volts in [0.5, 1.0, 1.5] {
        let mut inst = start(&import, "wheel", &[(u, volts)]);
        let mut k = 0;
        let mut last = 0.0;
        for _ in 0..20 {
            steps(&mut inst, &mut k, 100);
            let w = get(&mut inst, omega);
            assert!(w.is_finite() && w >= last, "the speed rises monotonically");
            last = w;
        }
        // 2 s, more than 10 time constants of 0.1394 s
        let w = get(&mut inst, omega);
        let rel = (w / (GAIN * volts) - 1.0).abs();
        assert!(
            rel < 0.005,
            "u = {volts} V: omega = {w} rad/s, expected {} (error {:.3} %)",
            GAIN * volts,
            100.0 * rel
        );
        // the current is the friction torque over the torque constant, far below I_max
        let current = get(&mut inst, i);
        assert!(current > 0.0 && current < 0.05 * volts, "i = {current} A");
        assert!((get(&mut inst, u_applied) - volts).abs() < 1e-12);
        Common::terminate(&mut inst).expect("fmi2Terminate");
    }
    compat("co-simulation", CS_CHECK, &["WheelDrive"]);
}

#[test]
fn wheel_current_limit_holds() {
    let import = import("WheelDrive");
    let (u, i) = (vr(&import, "u"), vr(&import, "i"));
    let mut inst = start(&import, "wheel", &[(u, 4.0)]);
    let mut k = 0;
    let mut peak: f64 = 0.0;
    for _ in 0..500 {
        steps(&mut inst, &mut k, 1);
        let current = get(&mut inst, i);
        assert!(
            current.abs() <= 1.0 + 1e-3,
            "t = {} s: i = {current} A",
            k as f64 * H
        );
        peak = peak.max(current);
    }
    assert!(peak > 0.99, "the limit is active at first: peak {peak} A");
    compat("co-simulation", CS_CHECK, &["WheelDrive"]);
}

#[test]
fn robot_equal_voltages_drive_a_straight_line() {
    let import = import("DiffDriveRobot");
    let names = ["u_R", "u_L", "x", "y", "phi", "v", "omega_R", "omega_L"];
    let [u_r, u_l, x, y, phi, v, omega_r, omega_l] = names.map(|n| vr(&import, n));
    let mut inst = start(&import, "robot", &[(u_r, 2.0), (u_l, 2.0)]);
    let mut k = 0;
    let mut last_x = 0.0;
    for _ in 0..30 {
        steps(&mut inst, &mut k, 100);
        let (xv, yv, pv) = (get(&mut inst, x), get(&mut inst, y), get(&mut inst, phi));
        assert!(xv > last_x, "x increases: {xv} after {last_x}");
        assert!(yv.abs() < 1e-9 && pv.abs() < 1e-9, "y = {yv}, phi = {pv}");
        last_x = xv;
    }
    let (wr, wl) = (get(&mut inst, omega_r), get(&mut inst, omega_l));
    assert!((wr - wl).abs() < 1e-9);
    assert!((wr / (2.0 * GAIN) - 1.0).abs() < 0.005, "omega_R = {wr}");
    let speed = get(&mut inst, v);
    assert!(
        (speed / (R * 2.0 * GAIN) - 1.0).abs() < 0.005,
        "v = {speed}"
    );
    // 3 s, most of it near 1.06 m/s
    assert!(
        last_x > 2.7 && last_x < 3.0 * R * 2.0 * GAIN,
        "x = {last_x}"
    );
    Common::terminate(&mut inst).expect("fmi2Terminate");
    compat("co-simulation", CS_CHECK, &["DiffDriveRobot"]);
}

#[test]
fn robot_turns_left_and_outputs_follow_inputs_at_once() {
    let import = import("DiffDriveRobot");
    let names = ["u_R", "u_L", "phi", "omega", "u_R_applied"];
    let [u_r, u_l, phi, omega, u_r_applied] = names.map(|n| vr(&import, n));
    let mut inst = start(&import, "robot", &[(u_r, 3.0), (u_l, 1.5)]);
    let mut k = 0;
    steps(&mut inst, &mut k, 1000);
    assert!(get(&mut inst, phi) > 0.5, "phi = {}", get(&mut inst, phi));
    assert!(get(&mut inst, omega) > 0.0);
    // a Get after a Set sees the new input without a step in between
    set(&mut inst, &[(u_r, 1.0)]);
    assert!((get(&mut inst, u_r_applied) - 1.0).abs() < 1e-12);
    Common::terminate(&mut inst).expect("fmi2Terminate");
    compat("co-simulation", CS_CHECK, &["DiffDriveRobot"]);
}

// ---- model exchange ----

/// The state vector's value references and their derivatives', in the order of
/// ModelStructure/Derivatives, read from the description as the crate parsed it.
fn state_references(import: &Fmi2Import) -> (Vec<u32>, Vec<u32>) {
    let md = import.model_description();
    let vars = &md.model_variables.variables;
    md.model_structure
        .derivatives
        .unknowns
        .iter()
        .map(|u| {
            let der = &vars[u.index as usize - 1];
            let ScalarVariableElement::Real(real) = &der.elem else {
                panic!("{} is no Real", der.name)
            };
            let state = real.derivative.expect("a derivative names its state");
            (
                vars[state as usize - 1].value_reference,
                der.value_reference,
            )
        })
        .unzip()
}

/// fmi2NewDiscreteStates until no further iteration is needed; the next time event.
fn event_iteration(inst: &mut InstanceME) -> Option<f64> {
    let mut flags = EventFlags::default();
    for _ in 0..10 {
        flags.reset();
        inst.new_discrete_states(&mut flags)
            .expect("fmi2NewDiscreteStates");
        assert!(!flags.terminate_simulation);
        if !flags.discrete_states_need_update {
            return flags.next_event_time;
        }
    }
    panic!("the event iteration does not settle");
}

/// Instantiated for model exchange, `inputs` set in Initialization Mode, the initial event
/// iteration done, in Continuous-Time Mode; the next time event.
fn start_me(import: &Fmi2Import, inputs: &[(u32, f64)]) -> (InstanceME, Option<f64>) {
    let mut inst = import
        .instantiate_me("me", false, false)
        .expect("fmi2Instantiate for model exchange");
    inst.setup_experiment(None, 0.0, None)
        .expect("fmi2SetupExperiment");
    Common::enter_initialization_mode(&mut inst).expect("fmi2EnterInitializationMode");
    inst.set_real(
        &inputs.iter().map(|p| p.0).collect::<Vec<_>>(),
        &inputs.iter().map(|p| p.1).collect::<Vec<_>>(),
    )
    .expect("fmi2SetReal");
    Common::exit_initialization_mode(&mut inst).expect("fmi2ExitInitializationMode");
    let next = event_iteration(&mut inst);
    inst.enter_continuous_time_mode()
        .expect("fmi2EnterContinuousTimeMode");
    (inst, next)
}

/// Classic RK4 over `[t, t + h]`, each stage's time and states set, its derivatives read.
fn rk4_step(inst: &mut InstanceME, t: f64, h: f64, nx: usize) {
    let mut x = vec![0.0; nx];
    inst.get_continuous_states(&mut x)
        .expect("fmi2GetContinuousStates");
    let mut stage = |tau: f64, y: &[f64]| {
        inst.set_time(tau).expect("fmi2SetTime");
        inst.set_continuous_states(y)
            .expect("fmi2SetContinuousStates");
        let mut dx = vec![0.0; nx];
        inst.get_derivatives(&mut dx).expect("fmi2GetDerivatives");
        dx
    };
    let along =
        |k: &[f64], a: f64| -> Vec<f64> { x.iter().zip(k).map(|(x, k)| x + a * k).collect() };
    let k1 = stage(t, &x);
    let k2 = stage(t + h / 2.0, &along(&k1, h / 2.0));
    let k3 = stage(t + h / 2.0, &along(&k2, h / 2.0));
    let k4 = stage(t + h, &along(&k3, h));
    let next: Vec<f64> = (0..nx)
        .map(|i| x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]))
        .collect();
    stage(t + h, &next);
}

/// Each plant through the crate's model exchange, by RK4 at 10 us (under half the 23 us
/// electrical time constant; RK4 is stable to 2.78 of it) over 0.4 s with its state events
/// handled, against the same FMU through the crate's co-simulation at 1 ms. The currents
/// start at the 1 A limit, which lets go on the way: at least one state event.
#[test]
fn plants_in_model_exchange_follow_their_co_simulation() {
    for (model_name, inputs, outputs) in [
        ("WheelDrive", &[("u", 4.0)][..], &["omega", "i"][..]),
        (
            "DiffDriveRobot",
            &[("u_R", 4.0), ("u_L", 2.0)][..],
            common::ROBOT_STATES,
        ),
    ] {
        let import = import(model_name);
        let md = import.model_description();
        let (nx, ni) = (md.num_states(), md.num_event_indicators());
        assert_eq!(state_references(&import).0.len(), nx);
        assert!(nx > 0 && ni > 0, "{model_name}: nx = {nx}, ni = {ni}");
        let inputs: Vec<(u32, f64)> = inputs.iter().map(|(n, v)| (vr(&import, n), *v)).collect();
        let outs: Vec<u32> = outputs.iter().map(|n| vr(&import, n)).collect();

        let (mut me, next) = start_me(&import, &inputs);
        assert_eq!(next, None, "{model_name}: a plant has no time events");
        let h = 1e-5;
        let mut z = vec![0.0; ni];
        assert!(
            me.get_event_indicators(&mut z)
                .expect("fmi2GetEventIndicators")
        );
        let mut events = 0;
        for k in 0..40_000 {
            rk4_step(&mut me, k as f64 * h, h, nx);
            let (mut enter, mut terminate) = (false, false);
            me.completed_integrator_step(true, &mut enter, &mut terminate)
                .expect("fmi2CompletedIntegratorStep");
            assert!(!terminate);
            let mut z_new = vec![0.0; ni];
            assert!(
                me.get_event_indicators(&mut z_new)
                    .expect("fmi2GetEventIndicators")
            );
            if enter || z.iter().zip(&z_new).any(|(a, b)| (*a > 0.0) != (*b > 0.0)) {
                events += 1;
                ModelExchange::enter_event_mode(&mut me).expect("fmi2EnterEventMode");
                assert_eq!(event_iteration(&mut me), None);
                me.enter_continuous_time_mode()
                    .expect("fmi2EnterContinuousTimeMode");
                me.get_event_indicators(&mut z_new)
                    .expect("fmi2GetEventIndicators");
            }
            z = z_new;
        }
        let mut got = vec![0.0; outs.len()];
        me.get_real(&outs, &mut got).expect("fmi2GetReal");
        Common::terminate(&mut me).expect("fmi2Terminate");

        let mut cs = start(&import, "cs", &inputs);
        let mut k = 0;
        steps(&mut cs, &mut k, 400);
        let want: Vec<f64> = outs.iter().map(|&v| get(&mut cs, v)).collect();
        let worst = got
            .iter()
            .zip(&want)
            .map(|(g, w)| (g - w).abs() / w.abs().max(1.0))
            .fold(0.0, f64::max);
        eprintln!(
            "{model_name}: {events} state events; model exchange against co-simulation: \
             largest difference {worst:e}"
        );
        assert!(events >= 1, "{model_name}: the current limit never let go");
        // Both integrators are accurate to about 1e-12 here; the bound is for the state
        // events, which this loop locates to its 10 us step only: the limiter's kink in
        // the derivative then costs up to h^2 times its jump, about 1e-10.
        for ((n, g), w) in outputs.iter().zip(&got).zip(&want) {
            assert!(
                (g - w).abs() <= 1e-8 * w.abs().max(1.0),
                "{model_name}.{n}: model exchange {g}, co-simulation {w}"
            );
        }
    }
    compat(
        "model exchange",
        ME_CHECK,
        &["WheelDrive", "DiffDriveRobot"],
    );
}

/// The Jacobian through the crate's fmi2GetDirectionalDerivative, one state column at a
/// time (nx unknowns by nx knowns, seed e_k: the square call the crate can make), against
/// central differences of fmi2GetDerivatives; and the nominals.
#[test]
fn the_jacobian_through_the_crate_is_the_differences_of_the_derivatives() {
    let import = import("WheelDrive");
    let (states, ders) = state_references(&import);
    let nx = states.len();
    let (mut me, _) = start_me(&import, &[(vr(&import, "u"), 1.0)]);
    for k in 0..2_000 {
        rk4_step(&mut me, k as f64 * 1e-5, 1e-5, nx);
    }
    let mut nominals = vec![0.0; nx];
    me.get_nominals_of_continuous_states(&mut nominals)
        .expect("fmi2GetNominalsOfContinuousStates");
    assert!(
        nominals.iter().all(|n| n.is_finite() && *n > 0.0),
        "{nominals:?}"
    );
    let mut x = vec![0.0; nx];
    me.get_continuous_states(&mut x).unwrap();
    for k in 0..nx {
        let seed: Vec<f64> = (0..nx).map(|j| (j == k) as u8 as f64).collect();
        let mut column = vec![0.0; nx];
        me.get_directional_derivative(&ders, &states, &seed, &mut column)
            .expect("fmi2GetDirectionalDerivative");
        let d = 1e-6 * x[k].abs().max(1e-3);
        let mut at = |a: f64| {
            let mut y = x.clone();
            y[k] += a;
            me.set_continuous_states(&y).unwrap();
            let mut dx = vec![0.0; nx];
            me.get_derivatives(&mut dx).unwrap();
            dx
        };
        let (up, down) = (at(d), at(-d));
        for i in 0..nx {
            let diff = (up[i] - down[i]) / (2.0 * d);
            assert!(
                (column[i] - diff).abs() <= 1e-6 * column[i].abs().max(1.0),
                "d der[{i}] / d x[{k}]: {} against {diff}",
                column[i]
            );
        }
        me.set_continuous_states(&x).unwrap();
    }
    // A wrong length is refused by the FMU, not by the crate.
    assert!(me.get_derivatives(&mut vec![0.0; nx + 1]).is_err());
    compat("model exchange", ME_CHECK, &["WheelDrive"]);
}

/// The PI controller through the crate's model exchange: a time event every Ts = 2 ms, at
/// which its output takes a new sample (held in between), equal to the crate's
/// co-simulation at a step of Ts.
#[test]
fn a_sampled_controller_takes_its_time_events_through_the_crate() {
    let import = import("PiWheelController");
    assert_eq!(import.model_description().num_states(), 0);
    let inputs = [
        (vr(&import, "omega_ref"), 10.0),
        (vr(&import, "omega"), 4.0),
    ];
    let u = vr(&import, "u");
    let read = |inst: &mut InstanceME| {
        let mut v = [f64::NAN];
        inst.get_real(&[u], &mut v).expect("fmi2GetReal");
        v[0]
    };
    let (mut me, mut next) = start_me(&import, &inputs);
    let mut me_u = vec![read(&mut me)];
    for k in 1..=25 {
        let t = next.expect("a next sample instant");
        assert!((t - k as f64 * 2e-3).abs() < 1e-12, "event {k} at {t}");
        me.set_time(t - 1e-3).expect("fmi2SetTime");
        assert_eq!(read(&mut me), *me_u.last().unwrap(), "held between samples");
        me.set_time(t).expect("fmi2SetTime");
        let (mut enter, mut terminate) = (false, false);
        me.completed_integrator_step(true, &mut enter, &mut terminate)
            .expect("fmi2CompletedIntegratorStep");
        ModelExchange::enter_event_mode(&mut me).expect("fmi2EnterEventMode");
        next = event_iteration(&mut me);
        me.enter_continuous_time_mode()
            .expect("fmi2EnterContinuousTimeMode");
        me_u.push(read(&mut me));
    }
    Common::terminate(&mut me).expect("fmi2Terminate");
    let mut cs = import.instantiate_cs("cs", false, false).unwrap();
    cs.setup_experiment(None, 0.0, None).unwrap();
    Common::enter_initialization_mode(&mut cs).unwrap();
    set(&mut cs, &inputs);
    Common::exit_initialization_mode(&mut cs).unwrap();
    let mut cs_u = vec![get(&mut cs, u)];
    for k in 0..25 {
        cs.do_step(k as f64 * 2e-3, 2e-3, true).unwrap();
        cs_u.push(get(&mut cs, u));
    }
    assert_eq!(
        me_u, cs_u,
        "model exchange against co-simulation at the samples"
    );
    assert!(me_u.windows(2).any(|w| w[0] != w[1]), "{me_u:?}");
    compat("model exchange", ME_CHECK, &["PiWheelController"]);
}
