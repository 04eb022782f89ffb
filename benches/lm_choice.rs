//! The measurement behind the choice of Levenberg-Marquardt solver for the inverse model
//! (see `diffdrive::training::lm`): the project's own step against the
//! `levenberg-marquardt` crate, on the default dataset and network from the same seeded
//! initial weights, as the time until the test MSE first reaches a common target (the test
//! MSE the project's training stops at, + 1 %).
//!
//! `cargo bench --bench lm_choice` (needs `target/fmu/WheelDrive.fmu`: run
//! `cargo run --release -- package` first).

use std::cell::Cell;
use std::time::Instant;

use diffdrive::models::inverse_model::Mlp;
use diffdrive::training::generate::{self, GenerateOptions};
use diffdrive::training::lm::{LeastSquares, MlpProblem};
use diffdrive::training::train::{self, Blocks, FitOptions};
use levenberg_marquardt::{LeastSquaresProblem, LevenbergMarquardt};
use nalgebra::storage::Owned;
use nalgebra::{DMatrix, DVector, Dyn};

/// The MLP's problem in the crate's form, on the same batched residuals and Jacobian as
/// the own step. It judges the test MSE at every residual evaluation, off the clock (the
/// time is subtracted), and ends the minimisation (returns no residuals) at the target.
struct CrateProblem<'a> {
    inner: MlpProblem<'a>,
    net: Mlp,
    blocks: &'a Blocks,
    target: f64,
    p: DVector<f64>,
    started: Instant,
    /// Judging time so far, evaluations, and (time, evaluation) at the target.
    excluded: Cell<f64>,
    evaluations: Cell<usize>,
    reached: Cell<Option<(f64, usize)>>,
}

impl LeastSquaresProblem<f64, Dyn, Dyn> for CrateProblem<'_> {
    type ResidualStorage = Owned<f64, Dyn>;
    type JacobianStorage = Owned<f64, Dyn, Dyn>;
    type ParameterStorage = Owned<f64, Dyn>;

    fn set_params(&mut self, x: &DVector<f64>) {
        self.p.copy_from(x);
    }

    fn params(&self) -> DVector<f64> {
        self.p.clone()
    }

    fn residuals(&self) -> Option<DVector<f64>> {
        let now = self.started.elapsed().as_secs_f64() - self.excluded.get();
        let judge = Instant::now();
        self.evaluations.set(self.evaluations.get() + 1);
        if test_mse(&self.net, self.p.as_slice(), self.blocks) <= self.target {
            self.reached.set(Some((now, self.evaluations.get())));
        }
        self.excluded
            .set(self.excluded.get() + judge.elapsed().as_secs_f64());
        if self.reached.get().is_some() || now > 120.0 {
            return None;
        }
        let mut r = DVector::zeros(self.inner.n_residuals());
        self.inner.residuals(self.p.as_slice(), &mut r);
        Some(r)
    }

    fn jacobian(&self) -> Option<DMatrix<f64>> {
        let mut r = DVector::zeros(self.inner.n_residuals());
        let mut j = DMatrix::zeros(self.inner.n_residuals(), self.inner.n_params());
        self.inner.linearise(self.p.as_slice(), &mut r, &mut j);
        Some(j)
    }
}

fn test_mse(net: &Mlp, p: &[f64], blocks: &Blocks) -> f64 {
    let mut n = net.clone();
    n.set_params(p);
    train::block_mse(&n, blocks).test
}

fn main() {
    let opts = GenerateOptions {
        fmu: generate::default_fmu(),
        u_min: 0.0,
        u_max: 4.0,
        hold_min: 0.05,
        hold_max: 0.5,
        duration: 60.0,
        dt: 0.005,
        seed: 1,
        i_max: None,
        tau_z: 0.0,
    };
    let data = generate::generate(&opts, "wheel_drive.csv").unwrap_or_else(|e| panic!("{e}"));
    let fit = train::fit(&data, &FitOptions::default()).unwrap();
    let target = fit.info.mse.test * 1.01;
    let own = fit
        .trace
        .iter()
        .find(|r| r.mse.test <= target)
        .expect("the fit reaches its own test MSE");
    println!(
        "dataset: {} rows; training block {} rows; network {:?} ({} weights)",
        data.len(),
        fit.info.samples[0],
        fit.net.sizes(),
        fit.net.n_params()
    );
    println!(
        "target test MSE {target:.4e} V^2 (the own step's final {:.4e} + 1 %)",
        fit.info.mse.test
    );
    println!(
        "own step:  {:.3} s to the target (iteration {}); {:.3} s for all {} iterations with \
         early stopping",
        own.seconds, own.iteration, fit.seconds, fit.info.iterations
    );

    let problem = CrateProblem {
        inner: MlpProblem::new(fit.initial.clone(), &fit.blocks.x[0], &fit.blocks.y[0]),
        net: fit.initial.clone(),
        blocks: &fit.blocks,
        target,
        p: DVector::from_vec(fit.initial.params()),
        started: Instant::now(),
        excluded: Cell::new(0.0),
        evaluations: Cell::new(0),
        reached: Cell::new(None),
    };
    let (problem, report) = LevenbergMarquardt::new().minimize(problem);
    let total = problem.started.elapsed().as_secs_f64() - problem.excluded.get();
    match problem.reached.get() {
        Some((t, i)) => println!(
            "crate:     {t:.3} s to the target (evaluation {i}); ratio crate / own = {:.1}",
            t / own.seconds
        ),
        None => println!(
            "crate:     did not reach the target in {total:.3} s and {} evaluations ({:?}); \
             ratio crate / own > {:.1}",
            problem.evaluations.get(),
            report.termination,
            total / own.seconds
        ),
    }
}
