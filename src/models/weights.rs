//! The weights file of an inverse neural model: versioned JSON holding the architecture,
//! the weights, the scaling and how the network was trained.
//!
//! ```json
//! {
//!   "format": "diffdrive-inverse-neural-model",
//!   "version": 1,
//!   "inputs": ["w(k+1)", "omega(k)", "omega(k-1)", "omega(k-2)", "u(k-1)"],
//!   "input_units": ["rad/s", "rad/s", "rad/s", "rad/s", "V"],
//!   "output": "u(k)", "output_unit": "V",
//!   "dt": 0.005,
//!   "sizes": [5, 8, 1],
//!   "layers": [{"activation": "tanh", "weights": [[..5 numbers..], ..8 rows..], "biases": [..8..]},
//!              {"activation": "linear", "weights": [[..8..]], "biases": [..1..]}],
//!   "input_scaling": {"offset": [..5..], "scale": [..5..]},
//!   "output_scaling": {"offset": 2.0, "scale": 2.0},
//!   "training": {..}
//! }
//! ```
//!
//! A scaled input is `(x - offset) / scale`; the voltage is `offset + scale * y` of the
//! network's output `y`. `weights[j]` of a layer holds the weights into its neuron `j`.
//! `training` is free-form metadata for people (the trainer writes [`TrainingInfo`]); the
//! FMU ignores it. The file carries no date, so the same training writes the same bytes.
//!
//! Everything the FMU relies on is checked when the file is read, and each problem is
//! named: the format and version, the count and names of the inputs (eq. 23 has five),
//! layer sizes against the arrays, positive scales, finite numbers and `dt`.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::models::inverse_model::{Activation, INPUTS, Layer, Mlp, OUTPUT, Scaling};

/// The `format` every weights file carries.
pub const FORMAT: &str = "diffdrive-inverse-neural-model";
/// The version this build reads and writes; a change of meaning bumps it.
pub const VERSION: u32 = 1;

/// One layer as stored.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LayerFile {
    pub activation: Activation,
    /// One row per neuron of this layer, one column per input.
    pub weights: Vec<Vec<f64>>,
    pub biases: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InputScaling {
    pub offset: Vec<f64>,
    pub scale: Vec<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputScaling {
    pub offset: f64,
    pub scale: f64,
}

/// The whole file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WeightsFile {
    pub format: String,
    pub version: u32,
    pub inputs: Vec<String>,
    pub input_units: Vec<String>,
    pub output: String,
    pub output_unit: String,
    /// The sample period the network was trained at \[s\]; the controller must run at it.
    pub dt: f64,
    /// Layer sizes, inputs first.
    pub sizes: Vec<usize>,
    pub layers: Vec<LayerFile>,
    pub input_scaling: InputScaling,
    pub output_scaling: OutputScaling,
    /// How it was trained (see [`TrainingInfo`]); not needed to run the network.
    #[serde(default)]
    pub training: serde_json::Value,
}

/// Mean squared errors of the three sets, in V^2.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct SetMse {
    pub train: f64,
    pub validation: f64,
    pub test: f64,
}

/// The dataset a network was trained on, as far as it is reproducible (no paths, no dates).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DatasetInfo {
    /// The file's name (without its directory).
    pub file: String,
    /// Its `#` comment lines, which say where the data came from.
    pub comments: Vec<String>,
    pub rows: usize,
    pub dt: f64,
    pub u_range: [f64; 2],
    pub omega_range: [f64; 2],
}

/// What the trainer records in `training`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrainingInfo {
    pub algorithm: String,
    /// Criterion (24): J = 1/(2n) sum (u - u_hat)^2, i.e. half the MSE.
    pub criterion: String,
    pub seed: u64,
    pub dataset: DatasetInfo,
    /// Fractions of the regressor rows in the training, validation and test blocks.
    pub split: [f64; 3],
    /// Regressor rows in each block.
    pub samples: [usize; 3],
    pub mse: SetMse,
    /// Iterations run, and the one whose weights were kept (best validation error).
    pub iterations: usize,
    pub best_iteration: usize,
    pub stop_reason: String,
    pub max_iterations: usize,
    /// Iterations without a validation improvement that stop the training.
    pub patience: usize,
}

impl WeightsFile {
    /// The file of a network; `training` is the trainer's metadata (or `Null`).
    pub fn from_mlp(net: &Mlp, dt: f64, training: serde_json::Value) -> Self {
        WeightsFile {
            format: FORMAT.into(),
            version: VERSION,
            inputs: INPUTS.iter().map(|s| s.to_string()).collect(),
            input_units: ["rad/s", "rad/s", "rad/s", "rad/s", "V"]
                .map(String::from)
                .to_vec(),
            output: OUTPUT.into(),
            output_unit: "V".into(),
            dt,
            sizes: net.sizes(),
            layers: net
                .layers
                .iter()
                .map(|l| LayerFile {
                    activation: l.activation,
                    weights: l.weights.chunks(l.inputs).map(<[f64]>::to_vec).collect(),
                    biases: l.biases.clone(),
                })
                .collect(),
            input_scaling: InputScaling {
                offset: net.input_scaling.offset.clone(),
                scale: net.input_scaling.scale.clone(),
            },
            output_scaling: OutputScaling {
                offset: net.output_offset,
                scale: net.output_scale,
            },
            training,
        }
    }

    /// The training metadata, when the trainer wrote it.
    pub fn training_info(&self) -> Option<TrainingInfo> {
        serde_json::from_value(self.training.clone()).ok()
    }

    /// Checks everything the network relies on and builds it.
    pub fn to_mlp(&self) -> Result<Mlp, String> {
        if self.inputs.len() != INPUTS.len() || self.sizes.first() != Some(&INPUTS.len()) {
            return Err(format!(
                "the network has {} inputs ({} named); eq. (23) needs {}: {}",
                self.sizes.first().copied().unwrap_or(0),
                self.inputs.len(),
                INPUTS.len(),
                INPUTS.join(", ")
            ));
        }
        if let Some((i, name)) = self
            .inputs
            .iter()
            .enumerate()
            .find(|(i, n)| n.as_str() != INPUTS[*i])
        {
            return Err(format!(
                "input {} is '{name}'; eq. (23) needs {} in the order {}",
                i + 1,
                INPUTS[i],
                INPUTS.join(", ")
            ));
        }
        if self.output != OUTPUT {
            return Err(format!(
                "the output is '{}'; eq. (23) predicts {OUTPUT}",
                self.output
            ));
        }
        if !(self.dt.is_finite() && self.dt > 0.0) {
            return Err(format!("dt = {} s must be positive and finite", self.dt));
        }
        let n = self.sizes.len();
        if n < 2 || self.sizes.contains(&0) {
            return Err(format!(
                "sizes {:?}: at least an input and an output layer, none empty",
                self.sizes
            ));
        }
        if self.sizes[n - 1] != 1 {
            return Err(format!(
                "the network has {} outputs; eq. (23) has one, u(k)",
                self.sizes[n - 1]
            ));
        }
        if self.layers.len() != n - 1 {
            return Err(format!(
                "sizes {:?} describe {} layers, but the file has {}",
                self.sizes,
                n - 1,
                self.layers.len()
            ));
        }
        let mut layers = Vec::with_capacity(n - 1);
        for (l, lf) in self.layers.iter().enumerate() {
            let (inputs, outputs) = (self.sizes[l], self.sizes[l + 1]);
            let which = format!("layer {} ({inputs} -> {outputs})", l + 1);
            if lf.weights.len() != outputs {
                return Err(format!(
                    "{which}: {} rows of weights for {outputs} neurons",
                    lf.weights.len()
                ));
            }
            if let Some((j, row)) = lf
                .weights
                .iter()
                .enumerate()
                .find(|(_, r)| r.len() != inputs)
            {
                return Err(format!(
                    "{which}: row {} of the weights has {} entries for {inputs} inputs",
                    j + 1,
                    row.len()
                ));
            }
            if lf.biases.len() != outputs {
                return Err(format!(
                    "{which}: {} biases for {outputs} neurons",
                    lf.biases.len()
                ));
            }
            let weights: Vec<f64> = lf.weights.iter().flatten().copied().collect();
            if let Some(v) = weights.iter().chain(&lf.biases).find(|v| !v.is_finite()) {
                return Err(format!("{which}: the non-finite number {v}"));
            }
            layers.push(Layer {
                inputs,
                outputs,
                activation: lf.activation,
                weights,
                biases: lf.biases.clone(),
            });
        }
        let s = &self.input_scaling;
        if s.offset.len() != self.sizes[0] || s.scale.len() != self.sizes[0] {
            return Err(format!(
                "input_scaling has {} offsets and {} scales for {} inputs",
                s.offset.len(),
                s.scale.len(),
                self.sizes[0]
            ));
        }
        let o = &self.output_scaling;
        let scales = s.scale.iter().chain([&o.scale]);
        if let Some(v) = scales.clone().find(|v| !v.is_finite() || **v <= 0.0) {
            return Err(format!(
                "the scale {v} must be positive and finite (input_scaling or output_scaling)"
            ));
        }
        if let Some(v) = s.offset.iter().chain([&o.offset]).find(|v| !v.is_finite()) {
            return Err(format!(
                "the non-finite offset {v} (input_scaling or output_scaling)"
            ));
        }
        Ok(Mlp {
            layers,
            input_scaling: Scaling {
                offset: s.offset.clone(),
                scale: s.scale.clone(),
            },
            output_offset: o.offset,
            output_scale: o.scale,
        })
    }

    /// Reads a file's text; see [`parse`](Self::parse) for the checks.
    pub fn parse(text: &str) -> Result<(WeightsFile, Mlp), String> {
        // Syntax first, then format and version (so a future version is named as such
        // rather than as a missing field), then the structure, then the contents.
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| json_error(text, &e))?;
        let format = value.get("format").and_then(|f| f.as_str());
        if format != Some(FORMAT) {
            return Err(match format {
                Some(f) => format!("the format is '{f}', not '{FORMAT}'"),
                None => format!("no \"format\": \"{FORMAT}\"; not a weights file"),
            });
        }
        match value.get("version").and_then(|v| v.as_u64()) {
            Some(v) if v == u64::from(VERSION) => {}
            Some(v) => {
                return Err(format!(
                    "version {v} is not supported; this build reads version {VERSION}"
                ));
            }
            None => return Err("no numeric \"version\"".into()),
        }
        let file: WeightsFile = serde_json::from_str(text).map_err(|e| json_error(text, &e))?;
        let net = file.to_mlp()?;
        Ok((file, net))
    }

    /// Reads and checks a weights file; the error names the file and the problem.
    pub fn load(path: &Path) -> Result<(WeightsFile, Mlp), String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("weights file {}: {e}", path.display()))?;
        Self::parse(&text).map_err(|e| format!("weights file {}: {e}", path.display()))
    }

    /// The file's text: pretty JSON with a final newline, the same bytes for the same
    /// network. Refuses non-finite numbers (JSON has none; serde_json would write null).
    pub fn to_json(&self) -> Result<String, String> {
        self.to_mlp()?;
        let mut s = serde_json::to_string_pretty(self).map_err(|e| e.to_string())?;
        s.push('\n');
        Ok(s)
    }
}

/// A JSON error with its line and column, and the likely cause when the text there is a
/// non-finite number, which JSON cannot hold.
fn json_error(text: &str, e: &serde_json::Error) -> String {
    // The word around the reported column (serde_json points at the first or the last
    // character of a token, depending on the error).
    let line: Vec<char> = text
        .lines()
        .nth(e.line().saturating_sub(1))
        .unwrap_or("")
        .chars()
        .collect();
    let at = e.column().saturating_sub(1).min(line.len());
    let is_word = |c: &char| c.is_ascii_alphabetic();
    let start = line[..at].iter().rev().take_while(|c| is_word(c)).count();
    let word: String = line[at - start..]
        .iter()
        .take_while(|c| is_word(c))
        .collect();
    let hint = match word.to_ascii_lowercase().as_str() {
        "nan" | "inf" | "infinity" => {
            format!(" ('{word}': a non-finite number; weights must be finite)")
        }
        "null" if e.to_string().contains("f64") => {
            " (null where a number belongs: a non-finite number written by a JSON \
             library; weights must be finite)"
                .into()
        }
        _ => String::new(),
    };
    let kind = match e.classify() {
        serde_json::error::Category::Syntax | serde_json::error::Category::Eof => "not valid JSON",
        _ => "not a valid weights file",
    };
    format!("{kind}: {e}{hint}")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file() -> WeightsFile {
        let mut net = Mlp::zeros(&[5, 3, 1], Activation::Tanh);
        let p: Vec<f64> = (0..net.n_params()).map(|i| i as f64 * 0.1 - 1.0).collect();
        net.set_params(&p);
        net.input_scaling.scale = vec![2.0; 5];
        WeightsFile::from_mlp(&net, 0.005, serde_json::Value::Null)
    }

    fn err(text: &str) -> String {
        WeightsFile::parse(text).unwrap_err()
    }

    #[test]
    fn round_trips_to_the_same_network() {
        let f = file();
        let json = f.to_json().unwrap();
        let (g, net) = WeightsFile::parse(&json).unwrap();
        assert_eq!(g, f);
        assert_eq!(net, f.to_mlp().unwrap());
        assert_eq!(g.to_json().unwrap(), json, "the same bytes");
    }

    #[test]
    fn each_problem_is_named() {
        let json = file().to_json().unwrap();
        let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
        let case = |edit: &dyn Fn(&mut serde_json::Value)| {
            let mut w = v.clone();
            edit(&mut w);
            err(&serde_json::to_string_pretty(&w).unwrap())
        };
        assert!(err("{\"format\": ").starts_with("not valid JSON"));
        let e = case(&|w| w["version"] = 2.into());
        assert!(e.contains("version 2 is not supported"), "{e}");
        let e = case(&|w| w["format"] = "other".into());
        assert!(e.contains("the format is 'other'"), "{e}");
        let e = case(&|w| w["sizes"] = serde_json::json!([4, 3, 1]));
        assert!(e.contains("eq. (23) needs 5"), "{e}");
        let e = case(&|w| w["sizes"] = serde_json::json!([5, 4, 1]));
        assert!(e.contains("3 rows of weights for 4 neurons"), "{e}");
        let e = case(&|w| w["layers"][1]["weights"][0] = serde_json::json!([1.0, 2.0]));
        assert!(e.contains("2 entries for 3 inputs"), "{e}");
        let e = case(&|w| w["input_scaling"]["scale"][2] = 0.0.into());
        assert!(e.contains("must be positive"), "{e}");
        let e = case(&|w| {
            w.as_object_mut().unwrap().remove("layers");
        });
        assert!(e.contains("missing field `layers`"), "{e}");
        let e = case(&|w| w["inputs"][0] = "omega(k+1)".into());
        assert!(e.contains("input 1 is 'omega(k+1)'"), "{e}");
        // JSON has no NaN: the hint names the non-finite number and where it is.
        let nan = json.replacen("-1.0", "NaN", 1);
        let e = err(&nan);
        assert!(e.contains("non-finite") && e.contains("line"), "{e}");
        let null = json.replacen("-1.0", "null", 1);
        let e = err(&null);
        assert!(e.contains("non-finite") && e.contains("line"), "{e}");
        v["dt"] = 0.0.into();
        assert!(err(&v.to_string()).contains("dt = 0"));
    }
}
