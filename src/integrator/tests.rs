use super::step::hermite_first_root;
use super::*;
use nalgebra::{DMatrix, Matrix3};

#[test]
fn phi_functions_match_block_exponential() {
    let a = Matrix3::new(-4.0e4, 0.0, -4.1e4, 1.0, -0.3, 2.0, 3.6, 0.0, -0.26);
    for h in [1e-5, 1e-3, 0.1] {
        let x = a * h;
        let mut block = DMatrix::<f64>::zeros(12, 12);
        block.view_mut((0, 0), (3, 3)).copy_from(&x);
        for k in 0..3 {
            block
                .view_mut((3 * k, 3 * k + 3), (3, 3))
                .copy_from(&Matrix3::identity());
        }
        let e = block.exp();
        let levels = phi_levels(&x, 3);
        for (k, phi_k) in levels[0].iter().enumerate() {
            let reference = e.view((0, 3 * k), (3, 3));
            let err = (phi_k - reference).abs().max();
            assert!(err < 1e-12, "h = {h}, phi_{k}: {err:e}");
        }
        // Level 2 must be phi of x/4, as computed directly.
        let direct = phi_levels(&(x * 0.25), 1);
        for k in 0..4 {
            let err = (levels[2][k] - direct[0][k]).abs().max();
            assert!(err < 1e-13, "h = {h}, level 2 phi_{k}: {err:e}");
        }
        let mut half_block = DMatrix::<f64>::zeros(6, 6);
        half_block.view_mut((0, 0), (3, 3)).copy_from(&(x * 0.5));
        half_block
            .view_mut((0, 3), (3, 3))
            .copy_from(&Matrix3::identity());
        let e_half = half_block.exp();
        for (k, half_k) in levels[1].iter().take(2).enumerate() {
            let err = (half_k - e_half.view((0, 3 * k), (3, 3))).abs().max();
            assert!(err < 1e-12, "h = {h}, half phi_{k}: {err:e}");
        }
    }
}

#[test]
fn hermite_root_of_a_line_and_of_a_cubic() {
    // Line from 1 to -1: root at 1/2.
    assert!((hermite_first_root(1.0, -2.0, -1.0, -2.0) - 0.5).abs() < 1e-12);
    // p(s) = (s - 0.2)(s - 0.5)(s - 0.9) * -1 is >= 0 at 0? p(0) = 0.09 > 0; p(1) < 0.
    let p = |s: f64| -(s - 0.2) * (s - 0.5) * (s - 0.9);
    let dp = |s: f64| -((s - 0.5) * (s - 0.9) + (s - 0.2) * (s - 0.9) + (s - 0.2) * (s - 0.5));
    let root = hermite_first_root(p(0.0), dp(0.0), p(1.0), dp(1.0));
    assert!((root - 0.2).abs() < 1e-12, "{root}");
}

/// Scalar relay system: x' = -x + u, u = 1 while x < 0.5 (mode 0), u = 0 after (mode 1).
struct Relay;

impl PiecewiseAffineSystem<1, 1> for Relay {
    type Mode = u8;
    const GUARD_AMBIGUITY: f64 = 1e-12;
    fn linear_part(&self, _mode: u8) -> SMatrix<f64, 1, 1> {
        SMatrix::<f64, 1, 1>::new(-1.0)
    }
    fn remainder(&self, mode: u8, _x: &SVector<f64, 1>) -> SVector<f64, 1> {
        SVector::<f64, 1>::new(if mode == 0 { 1.0 } else { 0.0 })
    }
    fn mode_at(&self, x: &SVector<f64, 1>) -> u8 {
        u8::from(x[0] >= 0.5)
    }
    fn guards(&self, mode: u8, x: &SVector<f64, 1>) -> [f64; 1] {
        [if mode == 0 { 0.5 - x[0] } else { f64::INFINITY }]
    }
    fn guard_rates(&self, mode: u8, _x: &SVector<f64, 1>, xdot: &SVector<f64, 1>) -> [f64; 1] {
        [if mode == 0 { -xdot[0] } else { 0.0 }]
    }
    fn mode_after_crossing(&self, _mode: u8, _guard: usize) -> u8 {
        1
    }
}

#[test]
fn switch_inside_a_step_is_located() {
    // x(t) = 1 - e^-t reaches 0.5 at ln 2, then decays: x(1) = 0.5 e^-(1 - ln 2).
    let mut stepper = Etdrk4::<1, u8>::with_max_substep(f64::INFINITY);
    let x = stepper
        .step(&Relay, &SVector::<f64, 1>::new(0.0).into(), 1.0)
        .unwrap()
        .x;
    let exact = 0.5 * (-(1.0 - 2f64.ln())).exp();
    assert!((x[0] - exact).abs() < 1e-9, "{} vs {exact}", x[0]);
    assert_eq!(stepper.stats().switches_located, 1);
}

#[test]
fn cache_is_reused_for_a_fixed_step() {
    let mut stepper = Etdrk4::<1, u8>::default();
    let mut x = SVector::<f64, 1>::new(0.6);
    for _ in 0..10 {
        x = stepper.step(&Relay, &x.into(), 1e-3).unwrap().x;
    }
    assert_eq!(stepper.stats().coefficient_builds, 1);
    assert!((x[0] - 0.6 * (-0.01f64).exp()).abs() < 1e-15);
}

#[test]
fn steps_that_differ_in_their_last_bits_share_the_cache() {
    // h as a master computes it from communication times: (k + 1) h - k h, over
    // 0.15 s (the relay stays in its first mode).
    let h = 1e-3;
    let mut exact = Etdrk4::<1, u8>::default();
    let mut jittered = Etdrk4::<1, u8>::default();
    let (mut x, mut y) = (SVector::<f64, 1>::new(0.6), SVector::<f64, 1>::new(0.6));
    let mut distinct = std::collections::HashSet::new();
    for k in 0..150 {
        let hk = (k + 1) as f64 * h - k as f64 * h;
        distinct.insert(hk.to_bits());
        x = exact.step(&Relay, &x.into(), h).unwrap().x;
        y = jittered.step(&Relay, &y.into(), hk).unwrap().x;
    }
    assert!(distinct.len() > 5, "the steps differ: {}", distinct.len());
    // One entry, or two if a rounding boundary of the key falls among them.
    let builds = jittered.stats().coefficient_builds;
    assert!(builds <= 2, "{builds} coefficient builds");
    assert!((x[0] - y[0]).abs() < 1e-12, "{} vs {}", x[0], y[0]);
    // Steps that really differ get their own entries.
    let mut two = Etdrk4::<1, u8>::default();
    for hk in [h, h * (1.0 + 1e-9), h, h * (1.0 + 1e-9)] {
        two.step(&Relay, &x.into(), hk).unwrap();
    }
    assert_eq!(two.stats().coefficient_builds, 2);
}

#[test]
fn bad_steps_are_refused() {
    let mut stepper = Etdrk4::<1, u8>::default();
    let x = SVector::<f64, 1>::new(0.0).into();
    assert_eq!(
        stepper.step(&Relay, &x, -1.0),
        Err(StepFailure::InvalidStepSize(-1.0))
    );
    assert!(matches!(
        stepper.step(&Relay, &x, f64::NAN),
        Err(StepFailure::InvalidStepSize(_))
    ));
    assert_eq!(
        stepper.step(&Relay, &SVector::<f64, 1>::new(f64::NAN).into(), 1e-3),
        Err(StepFailure::NonFiniteState)
    );
    assert!(!StepFailure::NonFiniteState.to_string().is_empty());
}
