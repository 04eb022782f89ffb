//! Cost of a robot plant step, and accuracy against cost compared with fixed-step RK4.
//!
//! `cargo bench --bench plant_step` first prints a table (max abs error over all seven
//! states on a 2 s run against a Dop853 reference at rtol = atol = 1e-13, and wall time per
//! simulated millisecond), then runs the criterion groups `robot_step` and
//! `accuracy_vs_cost`. Total run time is about a minute.

use criterion::{BenchmarkId, Criterion};
use diffdrive::models::robot::{RobotInputs, RobotParams, RobotPlant, RobotState, derivatives};

#[path = "../tests/common/scenario.rs"]
mod scenario;
use scenario::{RUN_TIME, robot_inputs, robot_reference};
use std::hint::black_box;
use std::time::{Duration, Instant};

/// RK4 substeps per millisecond. 15 (66.7 us) is just beyond RK4's stability limit for the
/// electrical pole at -R_a/L_a = -43200 1/s (|h lambda| <= 2.785, h <= 64 us).
const RK4_SUBSTEPS: [u32; 6] = [15, 16, 20, 50, 100, 200];

/// Inputs at time `t` of the scenario, repeated every `RUN_TIME`.
fn inputs_at(t: f64) -> RobotInputs {
    robot_inputs(t % RUN_TIME)
}

/// Dop853 reference at the communication points of step `h`.
fn reference(params: &RobotParams, h: f64) -> Vec<[f64; 7]> {
    robot_reference(params, h, 1e-13)
        .iter()
        .map(RobotState::to_array)
        .collect()
}

/// Classical RK4 over `h` in `n` equal substeps.
fn rk4_step(p: &RobotParams, s: &RobotState, inp: &RobotInputs, h: f64, n: u32) -> RobotState {
    let dt = h / f64::from(n);
    let f = |x: &[f64; 7]| derivatives(p, &RobotState::from_array(*x), inp).to_array();
    let axpy = |x: &[f64; 7], k: &[f64; 7], a: f64| -> [f64; 7] {
        std::array::from_fn(|i| x[i] + a * k[i])
    };
    let mut x = s.to_array();
    for _ in 0..n {
        let k1 = f(&x);
        let k2 = f(&axpy(&x, &k1, 0.5 * dt));
        let k3 = f(&axpy(&x, &k2, 0.5 * dt));
        let k4 = f(&axpy(&x, &k3, dt));
        x = std::array::from_fn(|i| x[i] + dt / 6.0 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]));
    }
    RobotState::from_array(x)
}

fn max_error(run: &[[f64; 7]], reference: &[[f64; 7]]) -> f64 {
    run.iter()
        .zip(reference)
        .flat_map(|(a, b)| a.iter().zip(b).map(|(x, y)| (x - y).abs()))
        // NaN (an unstable run) must not be hidden by f64::max.
        .fold(0.0, |m, e| {
            if e.is_nan() || m.is_nan() {
                f64::NAN
            } else {
                m.max(e)
            }
        })
}

/// Run the plant over the schedule; returns the states and the wall time.
fn run_plant(params: &RobotParams, h: f64) -> (Vec<[f64; 7]>, Duration) {
    let steps = (RUN_TIME / h).round() as usize;
    let mut plant = RobotPlant::new(*params, RobotState::default());
    let mut out = Vec::with_capacity(steps);
    let start = Instant::now();
    for k in 0..steps {
        plant
            .step(&inputs_at(k as f64 * h), h)
            .expect("plant step failed");
        out.push(plant.state.to_array());
    }
    (out, start.elapsed())
}

fn run_rk4(params: &RobotParams, h: f64, n: u32) -> (Vec<[f64; 7]>, Duration) {
    let steps = (RUN_TIME / h).round() as usize;
    let mut s = RobotState::default();
    let mut out = Vec::with_capacity(steps);
    let start = Instant::now();
    for k in 0..steps {
        s = rk4_step(params, &s, &inputs_at(k as f64 * h), h, n);
        out.push(s.to_array());
    }
    (out, start.elapsed())
}

/// Best of a few repetitions, in ns per simulated millisecond.
fn ns_per_ms(mut run: impl FnMut() -> Duration) -> f64 {
    let best = (0..5).map(|_| run()).min().unwrap_or_default();
    best.as_nanos() as f64 / (RUN_TIME * 1e3)
}

fn print_accuracy_table(params: &RobotParams) {
    println!("accuracy vs cost, 2 s scenario, max abs error over all states and points");
    println!(
        "{:<34} {:>12} {:>16}",
        "method", "max error", "ns per sim. ms"
    );
    let reference_1ms = reference(params, 1e-3);
    for h in [1e-4, 1e-3, 1e-2, 0.1] {
        let reference_h = if h == 1e-3 {
            reference_1ms.clone()
        } else {
            reference(params, h)
        };
        let (run, _) = run_plant(params, h);
        let cost = ns_per_ms(|| run_plant(params, h).1);
        println!(
            "{:<34} {:>12.2e} {:>16.0}",
            format!("ETDRK4 plant, h = {h:e} s"),
            max_error(&run, &reference_h),
            cost
        );
    }
    for n in RK4_SUBSTEPS {
        let (run, _) = run_rk4(params, 1e-3, n);
        let cost = ns_per_ms(|| run_rk4(params, 1e-3, n).1);
        println!(
            "{:<34} {:>12.2e} {:>16.0}",
            format!("RK4, {n} substeps/ms ({:.1} us)", 1e3 / f64::from(n)),
            max_error(&run, &reference_1ms),
            cost
        );
    }
    println!();
}

/// One step per iteration, fixed `h`, so the coefficient cache is warm.
fn bench_robot_step(c: &mut Criterion, params: &RobotParams) {
    let mut group = c.benchmark_group("robot_step");
    group
        .sample_size(30)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    for h in [1e-4, 1e-3, 1e-2] {
        // Constant voltages, limiter inactive: the bare cost of a step.
        group.bench_with_input(BenchmarkId::new("steady", h), &h, |b, &h| {
            let mut plant = RobotPlant::new(*params, RobotState::default());
            let inputs = RobotInputs {
                u_r: 2.5,
                u_l: 2.0,
                ..RobotInputs::default()
            };
            for _ in 0..(0.5 / h) as usize {
                plant.step(&inputs, h).unwrap();
            }
            b.iter(|| plant.step(black_box(&inputs), black_box(h)).unwrap());
        });
        // A fresh plant per step: the cost of building the coefficients (cold cache).
        group.bench_with_input(BenchmarkId::new("cold", h), &h, |b, &h| {
            let inputs = RobotInputs {
                u_r: 2.5,
                u_l: 2.0,
                ..RobotInputs::default()
            };
            b.iter(|| {
                let mut plant = RobotPlant::new(*params, RobotState::default());
                plant.step(black_box(&inputs), black_box(h)).unwrap();
                plant.state
            });
        });
        // The test scenario on repeat: amortises the ladders after voltage jumps and the
        // located limiter switches.
        group.bench_with_input(BenchmarkId::new("scenario", h), &h, |b, &h| {
            let mut plant = RobotPlant::new(*params, RobotState::default());
            let mut k = 0u64;
            b.iter(|| {
                let inputs = inputs_at(k as f64 * h);
                k += 1;
                plant.step(black_box(&inputs), black_box(h)).unwrap();
            });
        });
    }
    group.finish();
}

/// Cost of one simulated millisecond (scenario inputs): the plant against RK4.
fn bench_accuracy_vs_cost(c: &mut Criterion, params: &RobotParams) {
    let mut group = c.benchmark_group("accuracy_vs_cost");
    group
        .sample_size(20)
        .warm_up_time(Duration::from_millis(500))
        .measurement_time(Duration::from_secs(2));
    let h = 1e-3;
    group.bench_function("etdrk4_plant_1ms", |b| {
        let mut plant = RobotPlant::new(*params, RobotState::default());
        let mut k = 0u64;
        b.iter(|| {
            let inputs = inputs_at(k as f64 * h);
            k += 1;
            plant.step(black_box(&inputs), h).unwrap();
        });
    });
    for n in RK4_SUBSTEPS.into_iter().filter(|n| (16..=100).contains(n)) {
        group.bench_with_input(BenchmarkId::new("rk4_substeps_per_ms", n), &n, |b, &n| {
            let mut s = RobotState::default();
            let mut k = 0u64;
            b.iter(|| {
                let inputs = inputs_at(k as f64 * h);
                k += 1;
                s = rk4_step(params, black_box(&s), &inputs, h, n);
            });
        });
    }
    group.finish();
}

fn main() {
    let params = RobotParams::default();
    // `cargo test --benches` runs this binary with --test: keep that quick.
    let quick = std::env::args().any(|a| a == "--test" || a == "--list");
    if !quick {
        print_accuracy_table(&params);
    }
    let mut c = Criterion::default().configure_from_args();
    bench_robot_step(&mut c, &params);
    bench_accuracy_vs_cost(&mut c, &params);
    c.final_summary();
}
