//! Levenberg-Marquardt for the network's least-squares problem (24), on nalgebra, with the
//! Jacobian by backpropagation.
//!
//! Each iteration linearises the residuals `r = u_hat - u` once: one forward and one
//! backward pass over the whole training block, a layer at a time with the samples
//! contiguous (so the loops vectorise), writing `J` column by column. It forms `J^T J`
//! with nalgebra's blocked product and `J^T r`, and solves `(J^T J + mu I) delta = -J^T r` by Cholesky. A step that lowers the
//! sum of squares is taken and `mu` shrinks tenfold; otherwise `mu` grows tenfold and the
//! same linearisation is solved again (the adaptation of MATLAB's `trainlm`: mu0 = 1e-3,
//! factors 0.1 and 10, mu_max = 1e10). The caller checks the validation error between
//! iterations, which early stopping (Fig. 6) needs.
//!
//! Why this step and not the `levenberg-marquardt` crate. The crate (0.15) is built on the
//! same nalgebra 0.34 as the project, so the versions did not decide; the measurement did.
//! `cargo bench --bench lm_choice`: the default dataset (12 000 rows, 8 398 in the
//! training block), the 5-8-1 network (57 weights), the same seeded initial weights and
//! the same batched residuals and Jacobian for both; time until the test MSE first
//! reaches the target 1.652e-3 V^2 (this step's final test MSE + 1 %), judged at every
//! evaluation off the clock; 2-core machine under other builds' load (load average
//! 3.6), three runs:
//!
//! | solver | time to the target | work until then |
//! |---|---|---|
//! | this module | 0.57-0.96 s | 120 iterations |
//! | `levenberg-marquardt` 0.15 | 6.1-8.7 s (7.7 to 10.6 times longer) | 134 residual evaluations |
//!
//! Left to its own convergence the crate ran 84 s (1 160 evaluations, "lost patience").
//! It factors the N x P Jacobian by column-pivoted Householder QR in every iteration
//! (MINPACK's `lmder`), unblocked, against one blocked `J^T J` here; and its only hooks
//! are the residual and Jacobian calls, so stopping on the validation error would have
//! to abuse them. `scipy.optimize.least_squares(method='lm')`, MINPACK itself, needs
//! 3.2-3.5 s to the same target (`benches/train_vs_scipy.py`: 4.7 to 4.9 times this step).

use std::cell::RefCell;

use nalgebra::{DMatrix, DVector};

use crate::models::inverse_model::{Mlp, Workspace};

/// A least-squares problem in the form the iteration needs.
pub trait LeastSquares {
    fn n_params(&self) -> usize;
    fn n_residuals(&self) -> usize;
    /// The sum of squared residuals at `p`.
    fn sse(&self, p: &[f64]) -> f64;
    /// The residuals at `p` and the Jacobian (`n_residuals x n_params`, column-major).
    fn linearise(&self, p: &[f64], r: &mut DVector<f64>, j: &mut DMatrix<f64>);
}

/// The sum of squared errors of `net` on scaled data, sample by sample.
pub fn sse_of(net: &Mlp, x: &[[f64; 5]], y: &[f64]) -> f64 {
    let mut ws = Workspace::default();
    x.iter()
        .zip(y)
        .map(|(xi, yi)| {
            let e = net.forward_scaled(xi, &mut ws) - yi;
            e * e
        })
        .sum()
}

/// Activations and deltas of a whole batch, neuron-major: `acts[l][j]` holds neuron `j`
/// of layer `l` for every sample, so each loop runs over contiguous samples.
#[derive(Default)]
struct Batch {
    acts: Vec<Vec<Vec<f64>>>,
    deltas: Vec<Vec<Vec<f64>>>,
}

/// The network's problem: residuals `net(x_i) - y_i` in scaled units, evaluated a layer
/// at a time over the whole block (the Jacobian by backpropagation of the batch).
pub struct MlpProblem<'a> {
    pub net: Mlp,
    pub x: &'a [[f64; 5]],
    pub y: &'a [f64],
    /// The inputs neuron-major: `xt[i]` is input `i` of every sample.
    xt: Vec<Vec<f64>>,
    batch: RefCell<Batch>,
}

impl<'a> MlpProblem<'a> {
    pub fn new(net: Mlp, x: &'a [[f64; 5]], y: &'a [f64]) -> Self {
        let xt = (0..5).map(|i| x.iter().map(|r| r[i]).collect()).collect();
        MlpProblem {
            net,
            x,
            y,
            xt,
            batch: RefCell::new(Batch::default()),
        }
    }

    /// The network with the parameters `p`.
    pub fn with(&self, p: &[f64]) -> Mlp {
        let mut net = self.net.clone();
        net.set_params(p);
        net
    }

    /// The residuals alone at `p` (for solvers that ask for them apart from the Jacobian).
    pub fn residuals(&self, p: &[f64], r: &mut DVector<f64>) {
        let mut b = self.batch.borrow_mut();
        self.forward(&self.with(p), &mut b);
        let out = &b.acts[b.acts.len() - 1][0];
        for (ri, (o, y)) in r.iter_mut().zip(out.iter().zip(self.y)) {
            *ri = o - y;
        }
    }

    fn forward(&self, net: &Mlp, b: &mut Batch) {
        let n = self.y.len();
        if b.acts.len() != net.layers.len() {
            b.acts = net
                .layers
                .iter()
                .map(|l| vec![vec![0.0; n]; l.outputs])
                .collect();
            b.deltas = b.acts.clone();
        }
        for (l, layer) in net.layers.iter().enumerate() {
            let (before, rest) = b.acts.split_at_mut(l);
            let input = if l == 0 { &self.xt } else { &before[l - 1] };
            let rows = layer.weights.chunks_exact(layer.inputs).zip(&layer.biases);
            for (z, (w, bias)) in rest[0].iter_mut().zip(rows) {
                z.fill(*bias);
                for (wi, xi) in w.iter().zip(input) {
                    for (zs, xs) in z.iter_mut().zip(xi) {
                        *zs += wi * xs;
                    }
                }
                for zs in z.iter_mut() {
                    *zs = layer.activation.apply(*zs);
                }
            }
        }
    }
}

impl LeastSquares for MlpProblem<'_> {
    fn n_params(&self) -> usize {
        self.net.n_params()
    }

    fn n_residuals(&self) -> usize {
        self.y.len()
    }

    fn sse(&self, p: &[f64]) -> f64 {
        let mut b = self.batch.borrow_mut();
        self.forward(&self.with(p), &mut b);
        let out = &b.acts[b.acts.len() - 1][0];
        out.iter().zip(self.y).map(|(o, y)| (o - y) * (o - y)).sum()
    }

    fn linearise(&self, p: &[f64], r: &mut DVector<f64>, j: &mut DMatrix<f64>) {
        let net = self.with(p);
        let mut guard = self.batch.borrow_mut();
        let b = &mut *guard;
        self.forward(&net, b);
        let last = net.layers.len() - 1;
        for (ri, (o, y)) in r.iter_mut().zip(b.acts[last][0].iter().zip(self.y)) {
            *ri = o - y;
        }
        let n = self.y.len();
        // Layers backwards, so their parameters (columns of J) are filled from the end.
        let mut end = net.n_params();
        for l in (0..=last).rev() {
            let layer = &net.layers[l];
            let (lower, upper) = b.deltas.split_at_mut(l + 1);
            let delta = &mut lower[l];
            let act = &b.acts[l];
            if l == last {
                for (d, a) in delta[0].iter_mut().zip(&act[0]) {
                    *d = layer.activation.derivative_at(*a);
                }
            } else {
                let next = &net.layers[l + 1];
                for (k, (dk, ak)) in delta.iter_mut().zip(act).enumerate() {
                    dk.fill(0.0);
                    for (i, di) in upper[0].iter().enumerate() {
                        let w = next.weights[i * next.inputs + k];
                        for (d, s) in dk.iter_mut().zip(di) {
                            *d += w * s;
                        }
                    }
                    for (d, a) in dk.iter_mut().zip(ak) {
                        *d *= layer.activation.derivative_at(*a);
                    }
                }
            }
            let input = if l == 0 { &self.xt } else { &b.acts[l - 1] };
            let start = end - layer.weights.len() - layer.biases.len();
            end = start;
            let cols = &mut j.as_mut_slice()[start * n..];
            let (wcols, bcols) = cols.split_at_mut(layer.weights.len() * n);
            for (k, dk) in delta.iter().enumerate() {
                for (i, xi) in input.iter().enumerate() {
                    let col = &mut wcols[(k * layer.inputs + i) * n..][..n];
                    for ((c, d), x) in col.iter_mut().zip(dk).zip(xi) {
                        *c = d * x;
                    }
                }
                bcols[k * n..][..n].copy_from_slice(dk);
            }
        }
    }
}

/// The damping and its adaptation.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Damping {
    pub mu: f64,
    pub decrease: f64,
    pub increase: f64,
    pub mu_max: f64,
}

impl Default for Damping {
    fn default() -> Self {
        Damping {
            mu: 1e-3,
            decrease: 0.1,
            increase: 10.0,
            mu_max: 1e10,
        }
    }
}

/// What one iteration did.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// A step was taken; the new sum of squares.
    Accepted { sse: f64 },
    /// No step lowered the sum of squares before `mu` passed `mu_max`: a minimum (or a
    /// plateau) as far as this method can tell.
    Stalled,
}

/// The iteration's state: parameters, damping and the linearisation at the parameters.
pub struct Solver {
    pub params: Vec<f64>,
    pub damping: Damping,
    pub sse: f64,
    r: DVector<f64>,
    j: DMatrix<f64>,
    jt: DMatrix<f64>,
    /// J^T J and J^T r at `params`.
    jtj: DMatrix<f64>,
    jtr: DVector<f64>,
}

impl Solver {
    pub fn new(problem: &impl LeastSquares, params: Vec<f64>, damping: Damping) -> Self {
        let (p, n) = (problem.n_params(), problem.n_residuals());
        let mut s = Solver {
            params,
            damping,
            sse: f64::NAN,
            r: DVector::zeros(n),
            j: DMatrix::zeros(n, p),
            jt: DMatrix::zeros(p, n),
            jtj: DMatrix::zeros(p, p),
            jtr: DVector::zeros(p),
        };
        s.relinearise(problem);
        s
    }

    fn relinearise(&mut self, problem: &impl LeastSquares) {
        problem.linearise(&self.params, &mut self.r, &mut self.j);
        self.sse = self.r.norm_squared();
        // Both factors contiguous, so the product goes to nalgebra's blocked kernel (not
        // through a strided view of J: nalgebra 0.34's unblocked path for small sizes
        // overruns a strided vector's buffer).
        self.j.transpose_to(&mut self.jt);
        self.jtj.gemm(1.0, &self.jt, &self.j, 0.0);
        self.jtr.gemv(1.0, &self.jt, &self.r, 0.0);
    }

    /// The gradient of half the sum of squares, `J^T r`, at the parameters.
    pub fn gradient(&self) -> &DVector<f64> {
        &self.jtr
    }

    /// One iteration: damped Gauss-Newton steps with growing `mu` until one lowers the
    /// sum of squares (then `mu` shrinks) or `mu` passes `mu_max`.
    pub fn iterate(&mut self, problem: &impl LeastSquares) -> Outcome {
        let p = self.params.len();
        loop {
            if self.damping.mu > self.damping.mu_max {
                return Outcome::Stalled;
            }
            let mut a = self.jtj.clone();
            for i in 0..p {
                a[(i, i)] += self.damping.mu;
            }
            let Some(chol) = a.cholesky() else {
                self.damping.mu *= self.damping.increase;
                continue;
            };
            let delta = chol.solve(&(-&self.jtr));
            let trial: Vec<f64> = self
                .params
                .iter()
                .zip(delta.iter())
                .map(|(a, d)| a + d)
                .collect();
            let sse = problem.sse(&trial);
            if sse < self.sse {
                self.params = trial;
                self.damping.mu *= self.damping.decrease;
                self.relinearise(problem);
                return Outcome::Accepted { sse: self.sse };
            }
            self.damping.mu *= self.damping.increase;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fits y = a exp(b t): the textbook nonlinear least-squares problem.
    struct Exp {
        t: Vec<f64>,
        y: Vec<f64>,
    }

    impl LeastSquares for Exp {
        fn n_params(&self) -> usize {
            2
        }
        fn n_residuals(&self) -> usize {
            self.t.len()
        }
        fn sse(&self, p: &[f64]) -> f64 {
            self.t
                .iter()
                .zip(&self.y)
                .map(|(t, y)| (p[0] * (p[1] * t).exp() - y).powi(2))
                .sum()
        }
        fn linearise(&self, p: &[f64], r: &mut DVector<f64>, j: &mut DMatrix<f64>) {
            for (i, (t, y)) in self.t.iter().zip(&self.y).enumerate() {
                let e = (p[1] * t).exp();
                r[i] = p[0] * e - y;
                j[(i, 0)] = e;
                j[(i, 1)] = p[0] * t * e;
            }
        }
    }

    #[test]
    fn batched_jacobian_is_the_per_sample_backpropagation() {
        use crate::models::inverse_model::Activation;
        let mut net = Mlp::zeros(&[5, 4, 3, 1], Activation::Tanh);
        let p: Vec<f64> = (0..net.n_params())
            .map(|i| ((i * 31) % 17) as f64 / 17.0 - 0.5)
            .collect();
        net.set_params(&p);
        let x: Vec<[f64; 5]> = (0..9)
            .map(|s| std::array::from_fn(|i| ((s * 5 + i) % 7) as f64 / 3.0 - 1.0))
            .collect();
        let y: Vec<f64> = (0..9).map(|s| s as f64 / 9.0).collect();
        let problem = MlpProblem::new(net.clone(), &x, &y);
        let mut r = DVector::zeros(9);
        let mut j = DMatrix::zeros(9, p.len());
        problem.linearise(&p, &mut r, &mut j);
        let mut ws = Workspace::default();
        let mut grad = vec![0.0; p.len()];
        for s in 0..9 {
            let out = net.gradient_scaled(&x[s], &mut ws, &mut grad);
            assert!((r[s] - (out - y[s])).abs() < 1e-15);
            for (c, g) in grad.iter().enumerate() {
                assert!((j[(s, c)] - g).abs() < 1e-15, "sample {s}, parameter {c}");
            }
        }
        assert!((problem.sse(&p) - r.norm_squared()).abs() < 1e-14);
        assert!((sse_of(&net, &x, &y) - r.norm_squared()).abs() < 1e-14);
    }

    #[test]
    fn converges_on_an_exponential_fit() {
        let t: Vec<f64> = (0..20).map(|i| i as f64 * 0.1).collect();
        let y = t.iter().map(|t| 2.0 * (-1.5 * t).exp()).collect();
        let problem = Exp { t, y };
        let mut s = Solver::new(&problem, vec![1.0, 0.0], Damping::default());
        let mut last = s.sse;
        for _ in 0..100 {
            match s.iterate(&problem) {
                Outcome::Accepted { sse } => {
                    assert!(sse < last);
                    last = sse;
                }
                Outcome::Stalled => break,
            }
        }
        assert!((s.params[0] - 2.0).abs() < 1e-8, "{:?}", s.params);
        assert!((s.params[1] + 1.5).abs() < 1e-8, "{:?}", s.params);
    }
}
