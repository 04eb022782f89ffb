//! A sweep specification (TOML or JSON) and the list of runs it stands for.
//!
//! ```toml
//! system = "uneven_pi"          # a shipped system, or a path relative to this file
//! stop = 10.0                   # default: the system's DefaultExperiment
//! step = 0.001                  # default: the system's step
//! seed = 1                      # of the random parameters
//! samples = 1                   # random draws per grid point
//! metrics = ["final_position_error", "max:robot.i_R"]
//!
//! [[parameters]]
//! name = "robot.tau_zR"
//! grid = { from = 0.0, to = 6e-3, count = 20 }
//!
//! [[parameters]]
//! name = ["robot.U_max", "pi_R.U_max", "pi_L.U_max"]   # one value for all three
//! uniform = { low = 4.0, high = 6.0 }
//! ```
//!
//! The runs are the grid points (the `grid` and `values` parameters, the first one
//! outermost) times `samples`; a random parameter's value in run k is drawn from a stream
//! of its own seeded by (seed, parameter, k), so a run's values do not depend on which
//! other runs are computed with it, or where.

use std::path::{Path, PathBuf};

use anyhow::{Result, anyhow, bail};
use serde::{Deserialize, Serialize};

use crate::random::{rng, uniform};
use crate::ssp::ParamValue;

/// The most runs one sweep may have.
pub const MAX_RUNS: u64 = 100_000_000;

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Spec {
    /// A shipped system's name (`pi_loop`, `uneven_pi`, ...) or a path to an .ssp or .ssd,
    /// relative to the specification's directory.
    pub system: String,
    #[serde(default)]
    pub stop: Option<f64>,
    #[serde(default)]
    pub step: Option<f64>,
    #[serde(default)]
    pub seed: u64,
    #[serde(default = "one")]
    pub samples: u64,
    /// The metrics per run (see [`super::metrics`]); default: every loop metric.
    #[serde(default)]
    pub metrics: Option<Vec<String>>,
    /// The settling threshold of `settling_time` [m].
    #[serde(default = "settle_default")]
    pub settle_threshold: f64,
    #[serde(default)]
    pub parameters: Vec<ParamSpec>,
    /// Where the specification came from: relative system paths start there.
    #[serde(skip)]
    pub dir: PathBuf,
}

fn one() -> u64 {
    1
}

fn settle_default() -> f64 {
    0.01
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(untagged)]
pub enum Names {
    One(String),
    Many(Vec<String>),
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(untagged)]
pub enum SpecValue {
    Boolean(bool),
    Integer(i64),
    Real(f64),
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Grid {
    pub from: f64,
    pub to: f64,
    pub count: u64,
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Uniform {
    pub low: f64,
    pub high: f64,
}

#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Normal {
    pub mean: f64,
    pub sd: f64,
}

/// One swept parameter: its variable(s) and exactly one of the ways to give its values.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ParamSpec {
    pub name: Names,
    #[serde(default)]
    pub grid: Option<Grid>,
    #[serde(default)]
    pub values: Option<Vec<SpecValue>>,
    #[serde(default)]
    pub uniform: Option<Uniform>,
    #[serde(default)]
    pub log_uniform: Option<Uniform>,
    #[serde(default)]
    pub normal: Option<Normal>,
}

/// How a parameter's values are found.
#[derive(Clone, Debug, PartialEq)]
pub enum Axis {
    /// The grid points or listed values.
    Points(Vec<ParamValue>),
    Uniform(f64, f64),
    LogUniform(f64, f64),
    Normal(f64, f64),
}

impl ParamSpec {
    /// The variables this parameter sets, the first naming its column.
    pub fn names(&self) -> Vec<String> {
        match &self.name {
            Names::One(n) => vec![n.clone()],
            Names::Many(n) => n.clone(),
        }
    }

    pub fn column(&self) -> String {
        self.names().first().cloned().unwrap_or_default()
    }

    pub fn axis(&self) -> Result<Axis> {
        let col = self.column();
        let given = [
            self.grid.is_some(),
            self.values.is_some(),
            self.uniform.is_some(),
            self.log_uniform.is_some(),
            self.normal.is_some(),
        ];
        if given.iter().filter(|g| **g).count() != 1 {
            bail!(
                "parameter '{col}': give exactly one of grid, values, uniform, log_uniform, normal"
            );
        }
        let finite = |what: &str, x: f64| {
            if x.is_finite() {
                Ok(x)
            } else {
                Err(anyhow!("parameter '{col}': {what} = {x} is not finite"))
            }
        };
        if let Some(g) = &self.grid {
            let (a, b) = (finite("grid.from", g.from)?, finite("grid.to", g.to)?);
            if g.count == 0 || g.count > MAX_RUNS {
                bail!(
                    "parameter '{col}': grid.count = {} must be 1 to {MAX_RUNS}",
                    g.count
                );
            }
            if g.count == 1 && a != b {
                bail!("parameter '{col}': a grid of count 1 from {a} to {b}: make from = to");
            }
            let n = g.count as usize;
            let points = (0..n)
                .map(|i| {
                    // The ends exactly, the inner points by linear interpolation.
                    let x = if i + 1 == n && n > 1 {
                        b
                    } else {
                        a + (b - a) * i as f64 / (n.max(2) - 1) as f64
                    };
                    ParamValue::Real(x)
                })
                .collect();
            return Ok(Axis::Points(points));
        }
        if let Some(values) = &self.values {
            if values.is_empty() {
                bail!("parameter '{col}': values is empty");
            }
            let mut points = Vec::with_capacity(values.len());
            for v in values {
                points.push(match v {
                    SpecValue::Boolean(b) => ParamValue::Boolean(*b),
                    SpecValue::Integer(i) => {
                        ParamValue::Integer(i32::try_from(*i).map_err(|_| {
                            anyhow!("parameter '{col}': value {i} does not fit an FMI Integer")
                        })?)
                    }
                    SpecValue::Real(x) => ParamValue::Real(finite("a value", *x)?),
                });
            }
            return Ok(Axis::Points(points));
        }
        if let Some(u) = &self.uniform {
            let (lo, hi) = (
                finite("uniform.low", u.low)?,
                finite("uniform.high", u.high)?,
            );
            if lo > hi {
                bail!("parameter '{col}': uniform.low = {lo} is above uniform.high = {hi}");
            }
            return Ok(Axis::Uniform(lo, hi));
        }
        if let Some(u) = &self.log_uniform {
            let (lo, hi) = (
                finite("log_uniform.low", u.low)?,
                finite("log_uniform.high", u.high)?,
            );
            if lo <= 0.0 || lo > hi {
                bail!("parameter '{col}': log_uniform needs 0 < low <= high (got {lo}, {hi})");
            }
            return Ok(Axis::LogUniform(lo, hi));
        }
        let n = self.normal.as_ref().expect("one way is given");
        let (m, sd) = (finite("normal.mean", n.mean)?, finite("normal.sd", n.sd)?);
        if sd < 0.0 {
            bail!("parameter '{col}': normal.sd = {sd} is negative");
        }
        Ok(Axis::Normal(m, sd))
    }
}

impl Spec {
    /// Reads a specification: JSON when the file ends in `.json`, else TOML. Errors name
    /// the file and, where the reader knows it, the line.
    pub fn from_file(path: &Path) -> Result<Spec> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow!("{}: cannot read: {e}", path.display()))?;
        let json = path.extension().is_some_and(|e| e == "json");
        let mut spec = Spec::parse(&text, json).map_err(|e| anyhow!("{}: {e}", path.display()))?;
        spec.dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
        Ok(spec)
    }

    /// Reads a specification from text (JSON or TOML).
    pub fn parse(text: &str, json: bool) -> Result<Spec> {
        let text = text.strip_prefix('\u{feff}').unwrap_or(text);
        if json {
            serde_json::from_str(text).map_err(|e| anyhow!("{e}"))
        } else {
            toml::from_str(text).map_err(|e| anyhow!("{}", e.to_string().trim_end()))
        }
    }

    pub fn to_json(&self) -> String {
        serde_json::to_string(self).expect("a Spec serializes")
    }

    /// The grid points, the random parameters and the number of runs, checked.
    pub fn runs(&self) -> Result<Runs> {
        if self.samples == 0 {
            bail!("samples = 0: a sweep needs at least one sample per grid point");
        }
        if !(self.settle_threshold > 0.0 && self.settle_threshold.is_finite()) {
            bail!(
                "settle_threshold = {} must be positive",
                self.settle_threshold
            );
        }
        let mut axes = Vec::new();
        let mut total: u64 = self.samples;
        let mut columns: Vec<String> = Vec::new();
        for p in &self.parameters {
            let names = p.names();
            if names.is_empty() {
                bail!("a parameter has an empty name list");
            }
            for n in &names {
                if self
                    .parameters
                    .iter()
                    .flat_map(|q| q.names())
                    .filter(|m| m == n)
                    .count()
                    > 1
                {
                    bail!("parameter '{n}' is swept twice");
                }
            }
            let axis = p.axis()?;
            if let Axis::Points(points) = &axis {
                total = total.saturating_mul(points.len() as u64);
            }
            if total > MAX_RUNS {
                bail!(
                    "the sweep has more than {MAX_RUNS} runs at parameter '{}'",
                    p.column()
                );
            }
            columns.push(p.column());
            axes.push((names, axis));
        }
        Ok(Runs {
            axes,
            columns,
            samples: self.samples,
            seed: self.seed,
            count: total as usize,
        })
    }

    /// The system file: a shipped system by name, else a path from the specification's
    /// directory.
    pub fn system_path(&self) -> PathBuf {
        if !self.names_shipped_system() {
            return self.dir.join(&self.system);
        }
        let dir = std::env::var_os("DIFFDRIVE_SSP_DIR")
            .map_or_else(crate::package::ssp_dir, PathBuf::from);
        dir.join(format!("{}.ssp", self.system))
    }

    /// Whether `system` is a bare name (no separator, no extension): a shipped system.
    pub fn names_shipped_system(&self) -> bool {
        !self.system.contains(['/', '\\', '.'])
    }
}

/// The runs of a sweep: run k's values from its index alone.
#[derive(Clone, Debug)]
pub struct Runs {
    /// Per parameter: the variables it sets and its values.
    pub axes: Vec<(Vec<String>, Axis)>,
    /// The table column of each parameter (its first variable).
    pub columns: Vec<String>,
    samples: u64,
    seed: u64,
    pub count: usize,
}

impl Runs {
    /// The parameter values of run `k`, in `columns` order.
    pub fn values(&self, k: usize) -> Vec<ParamValue> {
        // Mixed-radix digits of k / samples over the grid axes, the last one fastest.
        let mut rest = k as u64 / self.samples;
        let mut values = vec![ParamValue::Real(f64::NAN); self.axes.len()];
        for (i, (_, axis)) in self.axes.iter().enumerate().rev() {
            if let Axis::Points(points) = axis {
                let n = points.len() as u64;
                values[i] = points[(rest % n) as usize].clone();
                rest /= n;
            }
        }
        for (i, (_, axis)) in self.axes.iter().enumerate() {
            let draw = || {
                let mut r = rng(stream_seed(self.seed, i as u64, k as u64));
                uniform(&mut r)
            };
            let v = match *axis {
                Axis::Points(_) => continue,
                Axis::Uniform(lo, hi) => lo + (hi - lo) * draw(),
                Axis::LogUniform(lo, hi) => {
                    libm::exp(libm::log(lo) + (libm::log(hi) - libm::log(lo)) * draw())
                }
                Axis::Normal(m, sd) => {
                    // Box-Muller from two uniforms of the run's own stream.
                    let mut r = rng(stream_seed(self.seed, i as u64, k as u64));
                    let u1 = 1.0 - uniform(&mut r);
                    let u2 = uniform(&mut r);
                    m + sd
                        * libm::sqrt(-2.0 * libm::log(u1))
                        * libm::cos(std::f64::consts::TAU * u2)
                }
            };
            values[i] = ParamValue::Real(v);
        }
        values
    }
}

/// A seed per (sweep seed, parameter, run): SplitMix64 over the three.
fn stream_seed(seed: u64, param: u64, run: u64) -> u64 {
    let mut z =
        seed ^ param.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ run.wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}
