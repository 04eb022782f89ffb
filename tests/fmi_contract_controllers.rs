//! The controller FMUs and the reference through their C ABI: the PI's derived gains
//! beside Table 2, sampling and hold at the communication points, the warning for a step
//! that does not divide Ts, the gain override, the navigator's refusal of gains that
//! violate (35), and the reference line of Section 5.

mod common;

use std::f64::consts::FRAC_PI_4;

use common::*;
use diffdrive::importer::{Fmu, Slave};

const TS: f64 = 0.002;

fn reals(fmu: &Fmu, inst: &mut Slave, names: &[&str]) -> Vec<f64> {
    let vrs: Vec<u32> = names.iter().map(|n| fmu.vr(n).unwrap()).collect();
    inst.get_real(&vrs).unwrap()
}

fn set(fmu: &Fmu, inst: &mut Slave, values: &[(&str, f64)]) {
    let vrs: Vec<u32> = values.iter().map(|(n, _)| fmu.vr(n).unwrap()).collect();
    let vals: Vec<f64> = values.iter().map(|(_, v)| *v).collect();
    inst.set_real(&vrs, &vals).unwrap();
}

fn u(fmu: &Fmu, inst: &mut Slave) -> f64 {
    reals(fmu, inst, &["u"])[0]
}

#[test]
fn pi_derives_the_gains_of_table_2() {
    let fmu = open("PiWheelController");
    let mut inst = fmu.instantiate("pi", false).unwrap();
    inst.setup_experiment(0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    let names = ["r0", "r_1", "q0", "q1", "Z", "T1", "T2"];
    // Visible in Initialization Mode already, and the same after it.
    let during = reals(&fmu, &mut inst, &names);
    inst.exit_initialization_mode().unwrap();
    let g = reals(&fmu, &mut inst, &names);
    assert_eq!(during, g);
    let [r0, r_1, q0, q1, z, t1, t2] = g[..] else {
        unreachable!()
    };
    assert!(
        ((r_1 - 2.9529) / 2.9529).abs() < 1e-3,
        "r_-1 = {r_1}, Table 2: 2.9529"
    );
    // Table 2 prints 0.1598, which does not follow from the design (a typo for 0.1498).
    assert!((r0 - 0.1499).abs() < 1e-4, "r0 = {r0}");
    assert!((q0 - (r0 + r_1 * TS)).abs() < 1e-15 && q1 == -r0);
    assert!(((z - 21.23) / 21.23).abs() < 5e-4);
    assert!(((t2 - 0.1394) / 0.1394).abs() < 1e-3);
    assert!(((t1 - 2.3216e-5) / 2.3216e-5).abs() < 5e-3);
}

/// The PI as the sampled-data loop sees it, with the gains read from the FMU.
struct Reference {
    q0: f64,
    q1: f64,
    u_prev: f64,
    e_prev: f64,
}

impl Reference {
    /// The difference equation with the gains the instance reports, at rest.
    fn of(fmu: &Fmu, inst: &mut Slave) -> Self {
        let q = reals(fmu, inst, &["q0", "q1"]);
        Reference {
            q0: q[0],
            q1: q[1],
            u_prev: 0.0,
            e_prev: 0.0,
        }
    }

    fn output(&self, e: f64) -> f64 {
        (self.u_prev + self.q0 * e + self.q1 * self.e_prev).clamp(0.0, 4.0)
    }
    fn update(&mut self, e: f64) {
        self.u_prev = self.output(e);
        self.e_prev = e;
    }
}

#[test]
fn get_after_set_at_a_sample_instant_sees_the_new_inputs() {
    let fmu = open("PiWheelController");
    let mut inst = initialized(&fmu, "pi", &[]);
    let mut pi = Reference::of(&fmu, &mut inst);
    set(&fmu, &mut inst, &[("omega_ref", 10.0), ("omega", 0.0)]);
    assert!((u(&fmu, &mut inst) - pi.output(10.0)).abs() < 1e-15);
    set(&fmu, &mut inst, &[("omega", 2.0)]);
    assert!((u(&fmu, &mut inst) - pi.output(8.0)).abs() < 1e-15);
    // Leaving t = 0 commits the sample taken with the last inputs.
    inst.do_step(0.0, 0.001).unwrap();
    pi.update(8.0);
    // Between samples a new input changes nothing.
    set(&fmu, &mut inst, &[("omega_ref", 20.0)]);
    assert_eq!(u(&fmu, &mut inst), pi.u_prev);
    inst.do_step(0.001, 0.001).unwrap();
    // At t = Ts the output follows the inputs again, from the committed memory.
    assert!((u(&fmu, &mut inst) - pi.output(18.0)).abs() < 1e-15);
    set(&fmu, &mut inst, &[("omega", 5.0)]);
    assert!((u(&fmu, &mut inst) - pi.output(15.0)).abs() < 1e-15);
    assert!(pi.output(15.0) != pi.output(18.0));
}

#[test]
fn output_holds_between_samples_and_is_the_sampled_data_loop() {
    let fmu = open("PiWheelController");
    let mut inst = initialized(&fmu, "pi", &[]);
    let mut pi = Reference::of(&fmu, &mut inst);
    let h = 0.001;
    // Around 24 rad/s, so that u stays inside its limits.
    let omega = |n: usize| 24.0 + 3.0 * (n as f64 * 0.37).sin();
    let mut previous = f64::NAN;
    let mut changes = 0;
    for n in 0..400 {
        // A new measurement at every communication point, 1 ms apart.
        set(&fmu, &mut inst, &[("omega_ref", 25.0), ("omega", omega(n))]);
        let out = u(&fmu, &mut inst);
        if n % 2 == 1 {
            assert_eq!(out, previous, "held at t = {} ms", n);
        } else {
            let e = 25.0 - omega(n);
            assert!((out - pi.output(e)).abs() < 1e-12, "t = {n} ms");
            pi.update(e);
            changes += (out != previous) as usize;
        }
        previous = out;
        inst.do_step(n as f64 * h, h).unwrap();
    }
    assert!(changes > 150, "the output must move at the samples");
}

#[test]
fn a_step_that_does_not_divide_ts_is_reported_once() {
    let fmu = open("PiWheelController");
    let mut inst = fmu.instantiate("pi", true).unwrap();
    inst.initialize(0.0, None).unwrap();
    inst.take_messages();
    for n in 0..5 {
        inst.do_step(n as f64 * 0.003, 0.003).unwrap();
    }
    let warnings: Vec<String> = inst
        .take_messages()
        .into_iter()
        .map(|m| m.message)
        .filter(|m| m.contains("does not divide"))
        .collect();
    assert_eq!(warnings.len(), 1, "{warnings:?}");
    assert!(
        warnings[0].contains("h = 0.003 s does not divide Ts = 0.002 s")
            && warnings[0].contains("not the sampled-data loop"),
        "{}",
        warnings[0]
    );
    // A divisor is not reported.
    let mut inst = fmu.instantiate("pi", true).unwrap();
    inst.initialize(0.0, None).unwrap();
    for n in 0..5 {
        inst.do_step(n as f64 * 0.001, 0.001).unwrap();
    }
    assert!(
        !inst
            .take_messages()
            .iter()
            .any(|m| m.message.contains("does not divide"))
    );
}

#[test]
fn user_gains_and_tustin_override_the_design() {
    let fmu = open("PiWheelController");
    let mut inst = fmu.instantiate("pi", false).unwrap();
    inst.set_boolean(&[fmu.vr("use_pole_placement").unwrap()], &[false])
        .unwrap();
    inst.set_integer(&[fmu.vr("discretization").unwrap()], &[2])
        .unwrap();
    set(&fmu, &mut inst, &[("r0_user", 0.2), ("r_1_user", 3.5)]);
    inst.initialize(0.0, None).unwrap();
    let g = reals(&fmu, &mut inst, &["r0", "r_1", "q0", "q1"]);
    assert_eq!(&g[..2], &[0.2, 3.5]);
    assert!((g[2] - (0.2 + 3.5 * TS / 2.0)).abs() < 1e-15);
    assert!((g[3] - (-0.2 + 3.5 * TS / 2.0)).abs() < 1e-15);
    set(&fmu, &mut inst, &[("omega_ref", 2.0)]);
    assert!((u(&fmu, &mut inst) - 2.0 * g[2]).abs() < 1e-15);
    // Out of range is refused at the Set.
    let mut inst = fmu.instantiate("pi", false).unwrap();
    assert!(
        inst.set_integer(&[fmu.vr("discretization").unwrap()], &[3])
            .is_err()
    );
}

#[test]
fn navigator_refuses_gains_that_violate_35() {
    let fmu = open("PostureNavigator");
    let mut inst = fmu.instantiate("nav", false).unwrap();
    set(&fmu, &mut inst, &[("k_beta", 1.0)]);
    inst.setup_experiment(0.0, None).unwrap();
    inst.enter_initialization_mode().unwrap();
    let e = inst.exit_initialization_mode().unwrap_err();
    let text = e.messages.join("; ");
    assert!(
        text.contains("(35)") && text.contains("k_beta < 0") && text.contains("k_beta = 1"),
        "{text}"
    );
    // The paper's gains (37) pass.
    let _ok = initialized(&fmu, "nav", &[]);
}

#[test]
fn navigator_outputs_follow_inputs_at_samples_and_hold_between() {
    let fmu = open("PostureNavigator");
    let mut inst = initialized(&fmu, "nav", &[("nav_offset", 0.0)]);
    let outs = [
        "v_ref",
        "omega_ref",
        "rho",
        "alpha",
        "omega_Rref",
        "omega_Lref",
    ];
    set(&fmu, &mut inst, &[("x_ref", 0.3), ("y_ref", 0.0)]);
    let o = reals(&fmu, &mut inst, &outs);
    assert!((o[2] - 0.3).abs() < 1e-15 && (o[0] - 0.6).abs() < 1e-15 && o[1] == 0.0);
    assert!((o[4] - 0.6 / 0.025).abs() < 1e-12 && o[4] == o[5]);
    // 5 ms steps at Ts = 10 ms: the point 5 ms holds.
    inst.do_step(0.0, 0.005).unwrap();
    set(&fmu, &mut inst, &[("x_ref", 0.1)]);
    assert_eq!(reals(&fmu, &mut inst, &outs), o);
    inst.do_step(0.005, 0.005).unwrap();
    let o = reals(&fmu, &mut inst, &outs);
    assert!((o[2] - 0.1).abs() < 1e-15 && (o[0] - 0.2).abs() < 1e-15);
}

#[test]
fn line_reference_moves_for_3_s_and_stops() {
    let fmu = open("LineReference");
    let mut inst = initialized(&fmu, "ref", &[]);
    let names = ["x_ref", "y_ref", "phi_ref"];
    assert_eq!(reals(&fmu, &mut inst, &names), vec![0.0, 0.0, FRAC_PI_4]);
    let h = 0.01;
    let trace = run(&fmu, &mut inst, 0.0, h, 500, &[], &names);
    let at = |t: f64| &trace[(t / h).round() as usize - 1];
    let p = at(1.0);
    assert!(
        (p[0] - 0.3536).abs() < 1e-4 && (p[1] - 0.3536).abs() < 1e-4,
        "{p:?}"
    );
    assert_eq!(p[2], FRAC_PI_4);
    let end = at(3.0);
    assert!((end[0] - 1.0607).abs() < 1e-4 && (end[1] - 1.0607).abs() < 1e-4);
    assert!(at(2.9)[0] < end[0]);
    // Stopped: the same point from 3 s on (up to the rounding of t = 3 s itself).
    assert!(at(3.5).iter().zip(end).all(|(a, b)| (a - b).abs() < 1e-12));
    assert_eq!(at(5.0), at(3.5));
}
