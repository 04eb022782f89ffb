//! The closed loops of Section 5 through the co-simulation master: the inverse neural
//! velocity loop (target/ssp/neural_loop.ssp) reaches the final posture within the
//! driver's current limit, as the PI loop does.

mod common;

use diffdrive::experiment::{Controller, run_loop, summarize_loop};

fn ssp(name: &str) -> std::path::PathBuf {
    common::ssp_file(name)
}

/// A record of docs/compatibility.md: the project's master ran these systems.
fn compat(systems: &[&str]) {
    let version = env!("CARGO_PKG_VERSION");
    let record = common::compat::Record {
        importer: "diffdrive simulate (this project's master)",
        version,
        interface: "SSP",
        platform: "linux64",
        check: "co-simulation: the loop reaches the final posture",
        test: file!(),
    };
    common::compat::record(&record, systems.iter().map(|s| format!("{s}.ssp")));
}

#[test]
fn the_neural_loop_converges_to_the_final_posture() {
    let rec = run_loop(&ssp("neural_loop"), Controller::Neural).unwrap();
    let s = summarize_loop(&rec, Controller::Neural, "neural_loop").unwrap();
    assert!((s.t_end - 10.0).abs() < 1e-9, "{}", s.t_end);
    let rho_10 = s.rho_10.unwrap();
    assert!(rho_10 < 1e-3, "rho at 10 s = {rho_10}");
    assert!(s.final_position_error < 1e-3, "{}", s.final_position_error);
    assert!(
        s.final_heading_error.abs() < 1e-2,
        "{}",
        s.final_heading_error
    );
    // The robot did travel: rho was large while following the line.
    assert!(s.line_rho.unwrap() > 0.1, "{:?}", s.line_rho);
    for peak in [s.peak_i.0, s.peak_i.1] {
        assert!(
            peak <= s.i_max + 1e-6,
            "peak current {peak} > I_max {}",
            s.i_max
        );
        assert!(peak > 0.1, "peak current {peak}: the motors barely ran");
    }
    compat(&["neural_loop"]);
}

#[test]
fn the_pi_loop_converges_within_the_current_limit() {
    let rec = run_loop(&ssp("pi_loop"), Controller::Pi).unwrap();
    let s = summarize_loop(&rec, Controller::Pi, "pi_loop").unwrap();
    assert!(s.rho_10.unwrap() < 1e-3, "{:?}", s.rho_10);
    assert!(s.peak_i.0 <= s.i_max + 1e-6 && s.peak_i.1 <= s.i_max + 1e-6);
    compat(&["pi_loop"]);
}

#[test]
fn the_uneven_load_brakes_the_right_wheel_and_both_loops_still_converge() {
    for (name, ctrl) in [
        ("uneven_pi", Controller::Pi),
        ("uneven_neural_shared", Controller::Neural),
    ] {
        let rec = run_loop(&ssp(name), ctrl).unwrap();
        let tau = rec.column("robot.tau_zR").unwrap();
        assert!(tau.iter().all(|&v| v > 0.0), "{name}: tau_zR not bound");
        let s = summarize_loop(&rec, ctrl, name).unwrap();
        assert!(
            s.rho_10.unwrap() < 1e-2,
            "{name}: rho at 10 s {:?}",
            s.rho_10
        );
    }
    compat(&["uneven_pi", "uneven_neural_shared"]);
}
