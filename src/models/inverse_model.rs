//! The inverse neural model of eq. (23) and the direct-inverse controller around it
//! (Section 3.2, Fig. 4), as plain Rust.
//!
//! The model predicts the voltage that takes the wheel from its recent past to a given
//! speed one sample later: `u(k) = f^-1(w(k+1), omega(k), omega(k-1), omega(k-2), u(k-1))`.
//! In training `w(k+1)` is the measured `omega(k+1)`; as a controller it is the reference.
//! The network is a multi-layer perceptron whose inputs and output are scaled affinely, so
//! its weights work on numbers of order one whatever the units of the data.

use serde::{Deserialize, Serialize};

/// The inputs of eq. (23), in the order the network takes them.
pub const INPUTS: [&str; 5] = ["w(k+1)", "omega(k)", "omega(k-1)", "omega(k-2)", "u(k-1)"];
/// The output of eq. (23).
pub const OUTPUT: &str = "u(k)";

/// The regressor of eq. (23) in the order of [`INPUTS`]; the one place that order is made.
pub fn regressor(w_next: f64, omega: f64, omega_1: f64, omega_2: f64, u_prev: f64) -> [f64; 5] {
    [w_next, omega, omega_1, omega_2, u_prev]
}

/// A neuron's activation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    #[default]
    Tanh,
    Linear,
}

impl Activation {
    pub fn apply(self, z: f64) -> f64 {
        match self {
            Activation::Tanh => tanh(z),
            Activation::Linear => z,
        }
    }

    /// The derivative at the activation value `a = apply(z)` (tanh' = 1 - tanh^2).
    pub fn derivative_at(self, a: f64) -> f64 {
        match self {
            Activation::Tanh => 1.0 - a * a,
            Activation::Linear => 1.0,
        }
    }
}

/// tanh by one `exp`: `tanh |z| = 1 - 2 / (exp(2 |z|) + 1)`, odd. A third faster than
/// `f64::tanh` here (12.5 against 17 ns), and the training evaluates it some 10^5 times
/// per iteration; the absolute error stays below 5e-16 (the relative error grows near 0,
/// where the value is tiny beside the other terms of a neuron's sum). Training and the
/// FMU share it, so they compute the same network; `exp` is `libm`'s, the same on every
/// platform, so the win64 and linux64 binaries do too.
pub fn tanh(z: f64) -> f64 {
    let t = 1.0 - 2.0 / (libm::exp(2.0 * z.abs()) + 1.0);
    t.copysign(z)
}

/// One fully connected layer: `a = act(W x + b)`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Layer {
    pub inputs: usize,
    pub outputs: usize,
    pub activation: Activation,
    /// Row-major `outputs x inputs`: row `j` holds the weights into neuron `j`.
    pub weights: Vec<f64>,
    pub biases: Vec<f64>,
}

impl Layer {
    /// A zero layer of the given shape.
    pub fn zeros(inputs: usize, outputs: usize, activation: Activation) -> Self {
        Layer {
            inputs,
            outputs,
            activation,
            weights: vec![0.0; inputs * outputs],
            biases: vec![0.0; outputs],
        }
    }

    fn n_params(&self) -> usize {
        self.weights.len() + self.biases.len()
    }

    fn forward(&self, x: &[f64], out: &mut [f64]) {
        let rows = self.weights.chunks_exact(self.inputs).zip(&self.biases);
        for (o, (row, b)) in out.iter_mut().zip(rows) {
            let z = row.iter().zip(x).fold(*b, |s, (w, v)| s + w * v);
            *o = self.activation.apply(z);
        }
    }
}

/// An affine map per component: `scaled = (raw - offset) / scale`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Scaling {
    pub offset: Vec<f64>,
    pub scale: Vec<f64>,
}

impl Scaling {
    /// Maps the range `[min, max]` of each column onto `[-1, 1]` (a constant column gets
    /// scale 1, so it maps to 0 and cannot divide by zero).
    pub fn min_max(min: &[f64], max: &[f64]) -> Self {
        let offset = min.iter().zip(max).map(|(a, b)| 0.5 * (a + b)).collect();
        let scale = min
            .iter()
            .zip(max)
            .map(|(a, b)| {
                let s = 0.5 * (b - a);
                if s > 0.0 { s } else { 1.0 }
            })
            .collect();
        Scaling { offset, scale }
    }

    pub fn apply(&self, raw: &[f64], scaled: &mut [f64]) {
        for (i, s) in scaled.iter_mut().enumerate() {
            *s = (raw[i] - self.offset[i]) / self.scale[i];
        }
    }
}

/// A multi-layer perceptron with one output and affine input and output scaling.
///
/// Its parameter vector (for training) is every layer's weights (row-major) followed by
/// its biases, layer by layer.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Mlp {
    pub layers: Vec<Layer>,
    pub input_scaling: Scaling,
    /// `u = output_offset + output_scale * y` for the network's raw output `y`.
    pub output_offset: f64,
    pub output_scale: f64,
}

/// The activations of one forward pass, reused between calls to avoid allocation.
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    input: Vec<f64>,
    acts: Vec<Vec<f64>>,
    deltas: Vec<Vec<f64>>,
}

impl Mlp {
    /// Zero weights of the given layer sizes (`sizes[0]` inputs, one output), `hidden`
    /// activation on every layer but the last, which is linear; identity scaling.
    pub fn zeros(sizes: &[usize], hidden: Activation) -> Self {
        let n = sizes.len();
        let layers = (1..n)
            .map(|l| {
                let act = if l + 1 == n {
                    Activation::Linear
                } else {
                    hidden
                };
                Layer::zeros(sizes[l - 1], sizes[l], act)
            })
            .collect();
        Mlp {
            layers,
            input_scaling: Scaling {
                offset: vec![0.0; sizes[0]],
                scale: vec![1.0; sizes[0]],
            },
            output_offset: 0.0,
            output_scale: 1.0,
        }
    }

    /// Layer sizes, inputs first: `[5, 8, 1]` for the default network.
    pub fn sizes(&self) -> Vec<usize> {
        let mut s: Vec<usize> = self.layers.first().map(|l| l.inputs).into_iter().collect();
        s.extend(self.layers.iter().map(|l| l.outputs));
        s
    }

    pub fn n_inputs(&self) -> usize {
        self.layers.first().map_or(0, |l| l.inputs)
    }

    pub fn n_params(&self) -> usize {
        self.layers.iter().map(Layer::n_params).sum()
    }

    /// The parameter vector (see the type's documentation for the order).
    pub fn params(&self) -> Vec<f64> {
        let mut p = Vec::with_capacity(self.n_params());
        for l in &self.layers {
            p.extend_from_slice(&l.weights);
            p.extend_from_slice(&l.biases);
        }
        p
    }

    /// Sets the parameter vector; `p.len()` must be `n_params()`.
    pub fn set_params(&mut self, p: &[f64]) {
        assert_eq!(p.len(), self.n_params(), "one value per parameter");
        let mut at = 0;
        for l in &mut self.layers {
            let (nw, nb) = (l.weights.len(), l.biases.len());
            l.weights.copy_from_slice(&p[at..at + nw]);
            l.biases.copy_from_slice(&p[at + nw..at + nw + nb]);
            at += nw + nb;
        }
    }

    fn prepare(&self, ws: &mut Workspace) {
        if ws.acts.len() != self.layers.len() {
            ws.acts = self.layers.iter().map(|l| vec![0.0; l.outputs]).collect();
            ws.deltas = ws.acts.clone();
        }
    }

    /// The network's output for a scaled input, in scaled units.
    pub fn forward_scaled(&self, x: &[f64], ws: &mut Workspace) -> f64 {
        self.prepare(ws);
        for (l, layer) in self.layers.iter().enumerate() {
            let (before, rest) = ws.acts.split_at_mut(l);
            let input = if l == 0 { x } else { &before[l - 1] };
            layer.forward(input, &mut rest[0]);
        }
        ws.acts.last().map_or(0.0, |a| a[0])
    }

    /// The output for a scaled input and its gradient with respect to every parameter
    /// (one row of the Jacobian), by backpropagation. `grad.len()` must be `n_params()`.
    pub fn gradient_scaled(&self, x: &[f64], ws: &mut Workspace, grad: &mut [f64]) -> f64 {
        let y = self.forward_scaled(x, ws);
        let n = self.layers.len();
        // Layers are walked backwards, so their parameters are filled from the end.
        let mut end = grad.len();
        for l in (0..n).rev() {
            let layer = &self.layers[l];
            let (lower, upper) = ws.deltas.split_at_mut(l + 1);
            let delta = &mut lower[l];
            let act = &ws.acts[l];
            // delta_l = dy/dz_l, from delta_(l+1) through the next layer's weights.
            if l + 1 == n {
                delta[0] = layer.activation.derivative_at(act[0]);
            } else {
                let next = &self.layers[l + 1];
                delta.fill(0.0);
                for (row, d) in next.weights.chunks_exact(next.inputs).zip(&upper[0]) {
                    for (dj, w) in delta.iter_mut().zip(row) {
                        *dj += w * d;
                    }
                }
                for (dj, a) in delta.iter_mut().zip(act) {
                    *dj *= layer.activation.derivative_at(*a);
                }
            }
            let input = if l == 0 { x } else { &ws.acts[l - 1][..] };
            let start = end - layer.n_params();
            let (gw, gb) = grad[start..end].split_at_mut(layer.weights.len());
            end = start;
            for (row, d) in gw.chunks_exact_mut(layer.inputs).zip(delta.iter()) {
                for (g, xi) in row.iter_mut().zip(input) {
                    *g = d * xi;
                }
            }
            gb.copy_from_slice(delta);
        }
        y
    }

    /// The prediction for a raw (unscaled) input, in the output's units.
    pub fn predict(&self, raw: &[f64], ws: &mut Workspace) -> f64 {
        let mut scaled = std::mem::take(&mut ws.input);
        scaled.resize(raw.len(), 0.0);
        self.input_scaling.apply(raw, &mut scaled);
        let y = self.forward_scaled(&scaled, ws);
        ws.input = scaled;
        self.output_offset + self.output_scale * y
    }
}

/// The direct-inverse controller: eq. (23) with `w(k+1)` the reference, its output
/// saturated to the driver's bounds, and its memory `omega(k-1)`, `omega(k-2)`, `u(k-1)`.
///
/// The memory starts at rest (all zero), as the PI's does. The saturated output is what
/// `u(k-1)` stores: the network then sees the voltage the wheel really got.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct InverseController {
    omega_1: f64,
    omega_2: f64,
    u_prev: f64,
}

impl InverseController {
    /// `u(k)` for the reference `w(k+1)` and the measurement `omega(k)`, saturated to
    /// `[u_min, u_max]`, without changing the memory.
    pub fn output(
        &self,
        net: &Mlp,
        ws: &mut Workspace,
        w_next: f64,
        omega: f64,
        u_min: f64,
        u_max: f64,
    ) -> f64 {
        let x = regressor(w_next, omega, self.omega_1, self.omega_2, self.u_prev);
        // max/min rather than clamp: clamp panics on inverted bounds. A NaN prediction
        // (impossible with finite weights and inputs) would give u_min.
        net.predict(&x, ws).max(u_min).min(u_max)
    }

    /// Takes the sample: computes `u(k)` and shifts the memory.
    pub fn update(
        &mut self,
        net: &Mlp,
        ws: &mut Workspace,
        w_next: f64,
        omega: f64,
        u_min: f64,
        u_max: f64,
    ) -> f64 {
        let u = self.output(net, ws, w_next, omega, u_min, u_max);
        self.omega_2 = self.omega_1;
        self.omega_1 = omega;
        self.u_prev = u;
        u
    }

    /// `(omega(k-1), omega(k-2), u(k-1))`.
    pub fn memory(&self) -> (f64, f64, f64) {
        (self.omega_1, self.omega_2, self.u_prev)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn net() -> Mlp {
        let mut m = Mlp::zeros(&[5, 4, 3, 1], Activation::Tanh);
        let p: Vec<f64> = (0..m.n_params())
            .map(|i| ((i * 7919) % 23) as f64 / 23.0 - 0.5)
            .collect();
        m.set_params(&p);
        m.input_scaling = Scaling {
            offset: vec![1.0, -1.0, 0.5, 0.0, 2.0],
            scale: vec![2.0, 3.0, 0.5, 1.0, 4.0],
        };
        m.output_offset = 2.0;
        m.output_scale = 1.5;
        m
    }

    #[test]
    fn fast_tanh_is_tanh() {
        for i in -4000..=4000 {
            let z = i as f64 * 0.005;
            assert!((tanh(z) - z.tanh()).abs() < 5e-16, "z = {z}");
        }
        assert_eq!(tanh(800.0), 1.0);
        assert_eq!(tanh(-800.0), -1.0);
        assert_eq!(tanh(0.0), 0.0);
    }

    #[test]
    fn parameters_round_trip_and_sizes() {
        let m = net();
        assert_eq!(m.sizes(), vec![5, 4, 3, 1]);
        assert_eq!(m.n_params(), 5 * 4 + 4 + 4 * 3 + 3 + 3 + 1);
        let mut n = Mlp::zeros(&[5, 4, 3, 1], Activation::Tanh);
        n.set_params(&m.params());
        assert_eq!(n.layers, m.layers);
    }

    #[test]
    fn backpropagation_matches_finite_differences() {
        let m = net();
        let x = [0.3, -0.7, 0.1, 0.9, -0.2];
        let mut ws = Workspace::default();
        let mut grad = vec![0.0; m.n_params()];
        let y = m.gradient_scaled(&x, &mut ws, &mut grad);
        assert_eq!(y, m.forward_scaled(&x, &mut ws));
        let p = m.params();
        for i in 0..p.len() {
            let h = 1e-6;
            let mut plus = m.clone();
            let mut q = p.clone();
            q[i] += h;
            plus.set_params(&q);
            let mut minus = m.clone();
            q[i] -= 2.0 * h;
            minus.set_params(&q);
            let fd =
                (plus.forward_scaled(&x, &mut ws) - minus.forward_scaled(&x, &mut ws)) / (2.0 * h);
            assert!(
                (fd - grad[i]).abs() < 1e-8,
                "parameter {i}: backprop {} vs finite difference {fd}",
                grad[i]
            );
        }
    }

    #[test]
    fn prediction_applies_both_scalings() {
        let m = net();
        let raw = [3.0, 2.0, 1.0, 0.0, -2.0];
        let mut scaled = [0.0; 5];
        m.input_scaling.apply(&raw, &mut scaled);
        assert_eq!(scaled, [1.0, 1.0, 1.0, 0.0, -1.0]);
        let mut ws = Workspace::default();
        let y = m.forward_scaled(&scaled, &mut ws);
        assert_eq!(m.predict(&raw, &mut ws), 2.0 + 1.5 * y);
    }

    #[test]
    fn controller_saturates_and_shifts_its_memory() {
        // A linear "network" u = w(k+1) - omega(k) + u(k-1) on unscaled inputs.
        let mut m = Mlp::zeros(&[5, 1], Activation::Linear);
        m.set_params(&[1.0, -1.0, 0.0, 0.0, 1.0, 0.0]);
        let mut ws = Workspace::default();
        let mut c = InverseController::default();
        assert_eq!(c.output(&m, &mut ws, 10.0, 0.0, 0.0, 4.0), 4.0);
        assert_eq!(c.memory(), (0.0, 0.0, 0.0), "output() does not commit");
        assert_eq!(c.update(&m, &mut ws, 1.5, 0.0, 0.0, 4.0), 1.5);
        assert_eq!(c.update(&m, &mut ws, 2.0, 1.0, 0.0, 4.0), 2.5);
        assert_eq!(c.memory(), (1.0, 0.0, 2.5));
        assert_eq!(
            c.update(&m, &mut ws, 0.0, 9.0, 0.0, 4.0),
            0.0,
            "lower bound"
        );
        assert_eq!(
            c.memory(),
            (9.0, 1.0, 0.0),
            "the saturated output is stored"
        );
    }
}
