//! Training of the inverse model (Section 3.2): criterion (24) minimised by
//! Levenberg-Marquardt ([`super::lm`]) on the training block, stopped early on the
//! validation block, judged on the test block (Fig. 6).
//!
//! The regressor rows of eq. (23) are split, in time order, into three contiguous
//! blocks (default 70 / 15 / 15 %): contiguous rather than shuffled so that the
//! validation and test blocks are stretches of operation the network has not seen, not
//! neighbours of training samples 5 ms away. The scaling maps each input's and the
//! output's range on the training block onto [-1, 1]. The training stops once the
//! validation error has not improved for `patience` iterations (MATLAB's `max_fail`,
//! 6) and keeps the weights of the best validation error. The initial weights come from
//! the seed, so one seed gives the same weights bit for bit.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::models::inverse_model::{Activation, Mlp, Scaling};
use crate::models::weights::{DatasetInfo, SetMse, TrainingInfo, WeightsFile};
use crate::random::{rng, uniform};
use crate::training::dataset::Dataset;
use crate::training::lm::{Damping, MlpProblem, Outcome, Solver, sse_of};

/// What to train.
#[derive(Clone, Debug, PartialEq)]
pub struct FitOptions {
    /// Neurons of each hidden layer (default one layer of 8: the 5-8-1 network).
    pub hidden: Vec<usize>,
    pub max_iterations: usize,
    pub seed: u64,
    /// Fractions of the training, validation and test blocks; they sum to 1.
    pub split: [f64; 3],
    /// Iterations without a validation improvement that end the training.
    pub patience: usize,
    /// Show a progress bar on a terminal.
    pub progress: bool,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            hidden: vec![8],
            max_iterations: 1000,
            seed: 1,
            split: [0.70, 0.15, 0.15],
            patience: 6,
            progress: false,
        }
    }
}

/// The fewest regressor rows a block may have.
pub const MIN_BLOCK: usize = 10;

/// One iteration as it went, for the progress report and the benchmarks.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct TraceRow {
    pub iteration: usize,
    /// Since the start of the iterations (after the data were prepared).
    pub seconds: f64,
    pub mu: f64,
    pub mse: SetMse,
}

/// The three blocks, scaled: inputs and targets.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Blocks {
    pub x: [Vec<[f64; 5]>; 3],
    pub y: [Vec<f64>; 3],
}

/// A trained network and how it got there.
#[derive(Clone, Debug)]
pub struct Fit {
    /// The weights of the best validation error.
    pub net: Mlp,
    /// The seeded initial weights, with the same scaling.
    pub initial: Mlp,
    pub blocks: Blocks,
    pub info: TrainingInfo,
    pub trace: Vec<TraceRow>,
    /// Wall time of the iterations.
    pub seconds: f64,
    pub dt: f64,
}

impl Fit {
    /// The weights file of the trained network.
    pub fn weights_file(&self) -> WeightsFile {
        let training = serde_json::to_value(&self.info).unwrap_or_default();
        WeightsFile::from_mlp(&self.net, self.dt, training)
    }

    /// A few lines for a person: the error of each set, the iterations, the time.
    pub fn report(&self) -> String {
        let i = &self.info;
        format!(
            "MSE [V^2]: training {:.4e}, validation {:.4e}, test {:.4e} \
             (RMS {:.4} / {:.4} / {:.4} V)\n\
             samples: {} / {} / {}; {} iterations, weights of iteration {} kept; \
             stopped: {}; {:.2} s",
            i.mse.train,
            i.mse.validation,
            i.mse.test,
            i.mse.train.sqrt(),
            i.mse.validation.sqrt(),
            i.mse.test.sqrt(),
            i.samples[0],
            i.samples[1],
            i.samples[2],
            i.iterations,
            i.best_iteration,
            i.stop_reason,
            self.seconds
        )
    }
}

/// The MSE of a network on the three blocks, in V^2 (the blocks are scaled).
pub fn block_mse(net: &Mlp, blocks: &Blocks) -> SetMse {
    let m = |b: usize| {
        sse_of(net, &blocks.x[b], &blocks.y[b]) / blocks.y[b].len() as f64
            * net.output_scale
            * net.output_scale
    };
    SetMse {
        train: m(0),
        validation: m(1),
        test: m(2),
    }
}

/// The seeded initial weights: uniform in +-sqrt(6 / (fan_in + fan_out)) (Glorot), the
/// biases in +-0.1.
pub fn initial_params(net: &Mlp, seed: u64) -> Vec<f64> {
    let mut rng = rng(seed);
    let mut p = Vec::with_capacity(net.n_params());
    for l in &net.layers {
        let a = (6.0 / (l.inputs + l.outputs) as f64).sqrt();
        p.extend((0..l.weights.len()).map(|_| a * (2.0 * uniform(&mut rng) - 1.0)));
        p.extend((0..l.biases.len()).map(|_| 0.1 * (2.0 * uniform(&mut rng) - 1.0)));
    }
    p
}

/// The most memory the Levenberg-Marquardt matrices of one fit may take.
pub const MAX_FIT_BYTES: f64 = 4e9;

/// Refuses a network whose Levenberg-Marquardt matrices on `rows` training rows would
/// not fit in [`MAX_FIT_BYTES`]: the Jacobian and its transpose (2 n p numbers), J^T J and
/// its factor (2 p^2), the activations and deltas of the batch (2 n per neuron).
pub fn check_size(hidden: &[usize], rows: usize) -> Result<(), String> {
    if hidden.contains(&0) {
        return Err("--hidden: a hidden layer needs at least one neuron".into());
    }
    let mut sizes = vec![5.0];
    sizes.extend(hidden.iter().map(|&h| h as f64));
    sizes.push(1.0);
    let params: f64 = sizes.windows(2).map(|w| (w[0] + 1.0) * w[1]).sum();
    let neurons: f64 = sizes[1..].iter().sum();
    let n = rows as f64;
    let bytes = 8.0 * (2.0 * n * params + 2.0 * params * params + 2.0 * n * neurons);
    if bytes > MAX_FIT_BYTES {
        let layers = sizes
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>()
            .join("-");
        let hidden = hidden
            .iter()
            .map(|h| h.to_string())
            .collect::<Vec<_>>()
            .join(",");
        return Err(format!(
            "--hidden {hidden}: the {layers} network has {params} weights; Levenberg-Marquardt \
             on {rows} training rows needs {:.3} GB; at most {} GB are allowed",
            bytes / 1e9,
            MAX_FIT_BYTES / 1e9
        ));
    }
    Ok(())
}

fn check(opts: &FitOptions) -> Result<(), String> {
    let [a, b, c] = opts.split;
    if !(a > 0.0 && b > 0.0 && c > 0.0 && ((a + b + c) - 1.0).abs() < 1e-9) {
        return Err(format!(
            "--split {a},{b},{c}: must be three positive fractions that sum to 1"
        ));
    }
    if opts.hidden.contains(&0) {
        return Err("--hidden: a hidden layer needs at least one neuron".into());
    }
    if opts.max_iterations == 0 || opts.patience == 0 {
        return Err("max-iterations and patience must be at least 1".into());
    }
    Ok(())
}

/// Splits the regressors of `data` into scaled blocks and builds the untrained network
/// with the training block's scaling.
pub fn prepare(data: &Dataset, opts: &FitOptions) -> Result<(Mlp, Blocks, [usize; 3]), String> {
    check(opts)?;
    let (x, y) = data.regressors();
    let n = y.len();
    let n_train = (opts.split[0] * n as f64).round() as usize;
    let n_val = (opts.split[1] * n as f64).round() as usize;
    let sizes = [n_train, n_val, n.saturating_sub(n_train + n_val)];
    check_size(&opts.hidden, n_train)?;
    if sizes.iter().any(|&s| s < MIN_BLOCK) {
        return Err(format!(
            "{}: {n} regressor rows split {:?} give blocks of {sizes:?}; each needs at least \
             {MIN_BLOCK}",
            data.name, opts.split
        ));
    }
    let mut layer_sizes = vec![5];
    layer_sizes.extend(&opts.hidden);
    layer_sizes.push(1);
    let mut net = Mlp::zeros(&layer_sizes, Activation::Tanh);
    let (xt, yt) = (&x[..n_train], &y[..n_train]);
    let mut lo = [f64::INFINITY; 5];
    let mut hi = [f64::NEG_INFINITY; 5];
    for r in xt {
        for c in 0..5 {
            lo[c] = lo[c].min(r[c]);
            hi[c] = hi[c].max(r[c]);
        }
    }
    net.input_scaling = Scaling::min_max(&lo, &hi);
    let out = Scaling::min_max(&[Dataset::range(yt)[0]], &[Dataset::range(yt)[1]]);
    net.output_offset = out.offset[0];
    net.output_scale = out.scale[0];
    let mut blocks = Blocks::default();
    let mut start = 0;
    for (b, &len) in sizes.iter().enumerate() {
        blocks.x[b] = x[start..start + len]
            .iter()
            .map(|r| {
                let mut s = [0.0; 5];
                net.input_scaling.apply(r, &mut s);
                s
            })
            .collect();
        blocks.y[b] = y[start..start + len]
            .iter()
            .map(|u| (u - net.output_offset) / net.output_scale)
            .collect();
        start += len;
    }
    Ok((net, blocks, sizes))
}

/// Trains the inverse model on `data`.
pub fn fit(data: &Dataset, opts: &FitOptions) -> Result<Fit, String> {
    let (mut net, blocks, samples) = prepare(data, opts)?;
    let p0 = initial_params(&net, opts.seed);
    net.set_params(&p0);
    let initial = net.clone();
    let problem = MlpProblem::new(net.clone(), &blocks.x[0], &blocks.y[0]);
    let bar = if opts.progress {
        indicatif::ProgressBar::new(opts.max_iterations as u64)
    } else {
        indicatif::ProgressBar::hidden()
    };
    bar.set_style(
        indicatif::ProgressStyle::with_template("training {bar:30} {pos}/{len} iterations  {msg}")
            .map_err(|e| e.to_string())?,
    );
    let started = Instant::now();
    let mut solver = Solver::new(&problem, p0, Damping::default());
    let mse0 = block_mse(&initial, &blocks);
    let mut trace = vec![TraceRow {
        iteration: 0,
        seconds: started.elapsed().as_secs_f64(),
        mu: solver.damping.mu,
        mse: mse0,
    }];
    let (mut best, mut best_val, mut best_iteration) = (solver.params.clone(), mse0.validation, 0);
    let mut fails = 0;
    let mut iterations = 0;
    let stop_reason = loop {
        if iterations == opts.max_iterations {
            break format!("max_iterations ({})", opts.max_iterations);
        }
        let outcome = solver.iterate(&problem);
        if outcome == Outcome::Stalled {
            break format!(
                "mu passed {:e}: no step lowers the training error",
                solver.damping.mu_max
            );
        }
        iterations += 1;
        // The training error is the solver's; only the other two need a pass.
        let net_now = problem.with(&solver.params);
        let per_set = |b: usize| {
            sse_of(&net_now, &blocks.x[b], &blocks.y[b]) / blocks.y[b].len() as f64
                * net_now.output_scale.powi(2)
        };
        let mse = SetMse {
            train: solver.sse / blocks.y[0].len() as f64 * net_now.output_scale.powi(2),
            validation: per_set(1),
            test: per_set(2),
        };
        trace.push(TraceRow {
            iteration: iterations,
            seconds: started.elapsed().as_secs_f64(),
            mu: solver.damping.mu,
            mse,
        });
        if mse.validation < best_val {
            best_val = mse.validation;
            best = solver.params.clone();
            best_iteration = iterations;
            fails = 0;
        } else {
            fails += 1;
        }
        bar.inc(1);
        bar.set_message(format!(
            "MSE train {:.3e} val {:.3e} (best {:.3e} at {best_iteration}) mu {:.0e}",
            mse.train, mse.validation, best_val, solver.damping.mu
        ));
        if fails >= opts.patience {
            break format!(
                "validation error not improved for {} iterations",
                opts.patience
            );
        }
    };
    let seconds = started.elapsed().as_secs_f64();
    bar.finish_and_clear();
    net.set_params(&best);
    let mse = block_mse(&net, &blocks);
    if ![mse.train, mse.validation, mse.test]
        .iter()
        .all(|v| v.is_finite())
    {
        return Err(format!("the training diverged (MSE {mse:?})"));
    }
    let info = TrainingInfo {
        algorithm: "Levenberg-Marquardt (own step on nalgebra, Jacobian by backpropagation; \
                    mu0 1e-3, x0.1 / x10, mu_max 1e10)"
            .into(),
        criterion: "(24): J = 1/(2n) sum (u(k) - u_hat(k))^2 on the training block; mse = 2 J"
            .into(),
        seed: opts.seed,
        dataset: DatasetInfo {
            file: data.name.clone(),
            comments: data.comments.clone(),
            rows: data.len(),
            dt: data.dt,
            u_range: Dataset::range(&data.u),
            omega_range: Dataset::range(&data.omega),
        },
        split: opts.split,
        samples,
        mse,
        iterations,
        best_iteration,
        stop_reason,
        max_iterations: opts.max_iterations,
        patience: opts.patience,
    };
    Ok(Fit {
        net,
        initial,
        blocks,
        info,
        trace,
        seconds,
        dt: data.dt,
    })
}

/// What `benches/train_vs_scipy.py` needs to run the same problem: the scaled blocks,
/// the initial parameters in [`Mlp::params`] order, and this fit's trace and result.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Export {
    pub sizes: Vec<usize>,
    /// "tanh" on the hidden layers, "linear" on the output.
    pub activations: Vec<Activation>,
    /// Parameter order: per layer, weights row-major (outputs x inputs), then biases.
    pub initial_params: Vec<f64>,
    /// Multiply a scaled MSE by this to get V^2.
    pub output_scale: f64,
    pub x: [Vec<[f64; 5]>; 3],
    pub y: [Vec<f64>; 3],
    pub rust_seconds: f64,
    pub rust_trace: Vec<TraceRow>,
    pub rust_mse: SetMse,
    pub rust_best_iteration: usize,
}

impl Fit {
    pub fn export(&self) -> Export {
        Export {
            sizes: self.net.sizes(),
            activations: self.net.layers.iter().map(|l| l.activation).collect(),
            initial_params: self.initial.params(),
            output_scale: self.net.output_scale,
            x: self.blocks.x.clone(),
            y: self.blocks.y.clone(),
            rust_seconds: self.seconds,
            rust_trace: self.trace.clone(),
            rust_mse: self.info.mse,
            rust_best_iteration: self.info.best_iteration,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A first-order discrete plant omega(k+1) = a omega(k) + b u(k), whose inverse is
    /// linear in the regressor of eq. (23): the network must learn it almost exactly.
    fn linear_plant(rows: usize, seed: u64) -> Dataset {
        let mut rng = rng(seed);
        let (a, b) = (0.965, 0.74);
        let (mut time, mut u, mut omega) = (vec![], vec![], vec![]);
        let (mut w, mut uk) = (0.0, 0.0);
        for k in 0..rows {
            if k % 40 == 0 {
                uk = 4.0 * uniform(&mut rng);
            }
            time.push(k as f64 * 0.005);
            u.push(uk);
            omega.push(w);
            w = a * w + b * uk;
        }
        Dataset {
            name: "linear.csv".into(),
            comments: vec![],
            dt: 0.005,
            time,
            u,
            omega,
        }
    }

    #[test]
    fn learns_a_linear_inverse_and_keeps_the_best_validation_weights() {
        let data = linear_plant(2000, 3);
        let fit = fit(&data, &FitOptions::default()).unwrap();
        let i = &fit.info;
        assert_eq!(i.samples.iter().sum::<usize>(), 1997);
        assert_eq!(i.samples, [1398, 300, 299]);
        assert!(i.mse.test < 1e-6, "{}", fit.report());
        let best = fit.trace[i.best_iteration].mse.validation;
        assert!(fit.trace.iter().all(|r| r.mse.validation >= best));
        assert_eq!(block_mse(&fit.net, &fit.blocks), i.mse);
    }

    #[test]
    fn same_seed_same_weights_different_seed_different() {
        let data = linear_plant(600, 5);
        let opts = FitOptions {
            max_iterations: 20,
            ..FitOptions::default()
        };
        let a = fit(&data, &opts).unwrap();
        let b = fit(&data, &opts).unwrap();
        let bits = |f: &Fit| {
            f.net
                .params()
                .iter()
                .map(|v| v.to_bits())
                .collect::<Vec<_>>()
        };
        assert_eq!(bits(&a), bits(&b));
        let c = fit(&data, &FitOptions { seed: 2, ..opts }).unwrap();
        assert_ne!(bits(&a), bits(&c));
    }

    #[test]
    fn refuses_bad_options() {
        let data = linear_plant(600, 5);
        let bad = |o: FitOptions| fit(&data, &o).unwrap_err();
        assert!(
            bad(FitOptions {
                split: [0.5, 0.3, 0.3],
                ..Default::default()
            })
            .contains("sum to 1")
        );
        assert!(
            bad(FitOptions {
                split: [0.98, 0.01, 0.01],
                ..Default::default()
            })
            .contains("at least 10")
        );
        assert!(
            bad(FitOptions {
                hidden: vec![0],
                ..Default::default()
            })
            .contains("neuron")
        );
    }
}
