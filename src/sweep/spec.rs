//! A sweep specification (TOML or JSON) and the list of runs it stands for.
//!
//! ```toml
//! system = "uneven_pi"          # a shipped system, or a path relative to this file
//! stop = 10.0                   # default: the system's DefaultExperiment
//! step = 0.001                  # default: the system's step
//! seed = 1                      # of the random parameters
//! samples = 1                   # random draws per grid point
//! max_runs = 1000000            # the bound on the runs (at most MAX_RUNS)
//! metrics = ["final_position_error", "max:robot.i_R"]
//! rtol = 1e-8                   # model-exchange components: as `diffdrive simulate`'s
//!                               # --solver, --rtol, --atol, --solver-step, --event-iterations
//!
//! [[parameter_sets]]           # base values: a .ssv file, relative to this file
//! source = "robot_heavy.ssv"    # its names are component.variable, or with
//! prefix = "robot."             # a prefix (or a list of them) in front of each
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
//! A run's values, last one winning: the system file's own bindings, then the
//! `parameter_sets` in order, then the swept `parameters`.
//!
//! The runs are the grid points (the `grid` and `values` parameters, the first one
//! outermost) times `samples`; a random parameter's value in run k is drawn from a stream
//! of its own seeded by (seed, parameter, k), so a run's values do not depend on which
//! other runs are computed with it, or where.

use std::path::{Path, PathBuf};

use anyhow::{Result, anyhow, bail};
use serde::{Deserialize, Serialize};

use crate::master::{Method, SolverOptions};
use crate::random::{rng, uniform};
use crate::ssp::ParamValue;

/// The runs a sweep may have unless its `max_runs` says more: a sweep's table holds about
/// 200 bytes per run, and a run of the project's loops takes milliseconds, so a million
/// runs is hours of computing and a few hundred MB.
pub const DEFAULT_MAX_RUNS: u64 = 1_000_000;
/// The most runs `max_runs` may allow: beyond it one process cannot hold the table.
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
    /// The bound on the runs (default [`DEFAULT_MAX_RUNS`], at most [`MAX_RUNS`]).
    #[serde(default)]
    pub max_runs: Option<u64>,
    /// The metrics per run (see [`super::metrics`]); default: every loop metric.
    #[serde(default)]
    pub metrics: Option<Vec<String>>,
    /// The settling threshold of `settling_time` [m].
    #[serde(default = "settle_default")]
    pub settle_threshold: f64,
    /// Base parameter sets (`.ssv` files): applied over the system's own bindings, in
    /// order, before the swept parameters.
    #[serde(default)]
    pub parameter_sets: Vec<ParameterSetSpec>,
    #[serde(default)]
    pub parameters: Vec<ParamSpec>,
    /// How the system's model-exchange components are integrated, as `diffdrive simulate`
    /// takes it (`--solver`, `--rtol`, `--atol`, `--solver-step`, `--event-iterations`):
    /// `bdf` (the default), `euler` or `rk4`.
    #[serde(default)]
    pub solver: Option<String>,
    /// `bdf`: the relative tolerance; default: as `diffdrive simulate --rtol` (the system
    /// file's annotation, else the model-exchange FMUs' DefaultExperiment, else 1e-6).
    #[serde(default)]
    pub rtol: Option<f64>,
    /// `bdf`: the absolute tolerance, times each state's nominal; default: `rtol`.
    #[serde(default)]
    pub atol: Option<f64>,
    /// `euler`, `rk4`: the fixed step [s]; default: the communication step.
    #[serde(default)]
    pub solver_step: Option<f64>,
    /// The most event iterations at one instant before a run stops as chattering.
    #[serde(default)]
    pub event_iterations: Option<usize>,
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

/// A base parameter set: an `.ssv` file, relative to the specification's directory, whose
/// names are `component.variable`, or a component's own names with `prefix` (one, or a
/// list: the set is applied once per prefix) in front.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ParameterSetSpec {
    pub source: String,
    #[serde(default)]
    pub prefix: Option<Names>,
}

impl ParameterSetSpec {
    /// The prefixes, none for component-qualified names.
    pub fn prefixes(&self) -> Vec<String> {
        match &self.prefix {
            None => Vec::new(),
            Some(Names::One(p)) => vec![p.clone()],
            Some(Names::Many(p)) => p.clone(),
        }
    }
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
    /// `count` points from `from` to `to`, computed when asked rather than held, so a
    /// grid's memory does not grow with its count.
    Grid {
        from: f64,
        to: f64,
        count: u64,
    },
    /// The listed values.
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
            if g.count == 0 {
                bail!("parameter '{col}': grid.count = 0 must be at least 1");
            }
            if g.count == 1 && a != b {
                bail!("parameter '{col}': a grid of count 1 from {a} to {b}: make from = to");
            }
            return Ok(Axis::Grid {
                from: a,
                to: b,
                count: g.count,
            });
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
        // A draw is at most NORMAL_REACH sd from the mean (see Runs::values).
        let reach = sd * NORMAL_REACH;
        if !(m - reach).is_finite() || !(m + reach).is_finite() {
            bail!(
                "parameter '{col}': normal = {{ mean = {m}, sd = {sd} }} can draw values \
                 beyond the largest finite number: make sd smaller"
            );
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

    /// The number of runs: `samples` times the size of every grid and list, with checked
    /// arithmetic and from the specification alone, so it is known before anything is
    /// allocated for the runs. None: more than `u64::MAX`.
    pub fn run_count(&self) -> Option<u64> {
        self.parameters.iter().try_fold(self.samples, |total, p| {
            let points = match (&p.grid, &p.values) {
                (Some(g), _) => g.count,
                (None, Some(v)) => v.len() as u64,
                _ => 1,
            };
            total.checked_mul(points)
        })
    }

    /// The bound on the runs: `max_runs`, checked, or [`DEFAULT_MAX_RUNS`].
    pub fn max_runs(&self) -> Result<u64> {
        match self.max_runs {
            None => Ok(DEFAULT_MAX_RUNS),
            Some(n @ 1..=MAX_RUNS) => Ok(n),
            Some(n) => bail!("max_runs = {n} must be 1 to {MAX_RUNS}"),
        }
    }

    /// Refuses a sweep of more runs than its bound allows, naming both and how to raise
    /// the bound; the count and the bound come before any allocation for the runs.
    fn check_run_count(&self) -> Result<u64> {
        let bound = self.max_runs()?;
        let sizes = "samples times the number of points of every grid and list";
        let Some(count) = self.run_count() else {
            bail!(
                "the sweep has more than {} runs ({sizes}); one sweep may have at most \
                 {MAX_RUNS}",
                u64::MAX
            );
        };
        if count > MAX_RUNS {
            bail!(
                "the sweep has {count} runs ({sizes}), above {MAX_RUNS}, the most one sweep \
                 may have: split it into smaller sweeps"
            );
        }
        if count > bound {
            bail!(
                "the sweep has {count} runs ({sizes}), above the bound of {bound} runs: set \
                 max_runs = {count} in the specification to allow them (at most {MAX_RUNS})"
            );
        }
        Ok(count)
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
        let count = self.check_run_count()?;
        let mut axes = Vec::new();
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
            columns.push(p.column());
            axes.push((names, p.axis()?));
        }
        Ok(Runs {
            axes,
            columns,
            samples: self.samples,
            seed: self.seed,
            count: usize::try_from(count)?,
        })
    }

    /// The model-exchange solver's settings, checked; the defaults of `diffdrive
    /// simulate` where the specification gives none.
    pub fn solver_options(&self) -> Result<SolverOptions> {
        let defaults = SolverOptions::default();
        let method = match &self.solver {
            None => defaults.method,
            Some(s) => s.parse::<Method>().map_err(|e| anyhow!("solver: {e}"))?,
        };
        let options = SolverOptions {
            method,
            rtol: self.rtol,
            atol: self.atol,
            fixed_step: self.solver_step,
            max_event_iterations: self
                .event_iterations
                .unwrap_or(defaults.max_event_iterations),
        };
        options.check().map_err(|e| anyhow!(e))?;
        Ok(options)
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

    /// The file of a base parameter set, from the specification's directory.
    pub fn parameter_set_path(&self, set: &ParameterSetSpec) -> PathBuf {
        self.dir.join(&set.source)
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
            match axis {
                Axis::Grid { from, to, count } => {
                    values[i] = ParamValue::Real(grid_point(*from, *to, *count, rest % count));
                    rest /= count;
                }
                Axis::Points(points) => {
                    let n = points.len() as u64;
                    values[i] = points[(rest % n) as usize].clone();
                    rest /= n;
                }
                _ => {}
            }
        }
        for (i, (_, axis)) in self.axes.iter().enumerate() {
            let draw = || {
                let mut r = rng(stream_seed(self.seed, i as u64, k as u64));
                uniform(&mut r)
            };
            let v = match *axis {
                Axis::Grid { .. } | Axis::Points(_) => continue,
                Axis::Uniform(lo, hi) => between(lo, hi, draw()),
                Axis::LogUniform(lo, hi) => {
                    let x = libm::exp(between(libm::log(lo), libm::log(hi), draw()));
                    // exp(log(hi)) may round above hi.
                    x.clamp(lo, hi)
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

/// The farthest a normal draw goes from its mean, in sd: u1 is at least 2^-53, so
/// sqrt(-2 ln u1) is at most sqrt(106 ln 2) = 8.58.
const NORMAL_REACH: f64 = 8.6;

/// The point at fraction `t` in [0, 1] from `a` to `b`: `a + (b - a) t`, the figures of
/// every ordinary range unchanged (see [`within`]).
fn between(a: f64, b: f64, t: f64) -> f64 {
    within(a, b, t, a + (b - a) * t)
}

/// `x`, the point at fraction `t` from `a` to `b` as computed, when it is finite and
/// between the ends; else `a (1 - t) + b t`, whose terms cannot overflow, so any finite
/// ends give finite points (`b - a` overflows for ends beyond half the largest finite
/// number). Either way within [a, b] (or [b, a]): rounding may step one ulp past an end.
fn within(a: f64, b: f64, t: f64, x: f64) -> f64 {
    let x = if x.is_finite() {
        x
    } else {
        a * (1.0 - t) + b * t
    };
    // Even the second form rounds to infinity for ends at the largest finite number.
    x.clamp(a.min(b), a.max(b))
}

/// Point `i` of a grid of `n` points from `a` to `b`: the ends exactly, the inner points
/// by linear interpolation.
pub fn grid_point(a: f64, b: f64, n: u64, i: u64) -> f64 {
    if i + 1 == n && n > 1 {
        return b;
    }
    let last = (n.max(2) - 1) as f64;
    within(a, b, i as f64 / last, a + (b - a) * i as f64 / last)
}

/// A seed per (sweep seed, parameter, run): SplitMix64 over the three.
fn stream_seed(seed: u64, param: u64, run: u64) -> u64 {
    let mut z =
        seed ^ param.wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ run.wrapping_mul(0xD1B5_4A32_D192_ED03);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

#[cfg(test)]
mod tests {
    use super::{Spec, between, grid_point};
    use crate::master::{Method, SolverOptions};

    /// Fractions from 0 to the largest uniform below 1, and some between.
    const FRACTIONS: [f64; 6] = [
        0.0,
        1e-300,
        0.25,
        0.5,
        0.75,
        1.0 - 1.0 / (1u64 << 53) as f64,
    ];

    #[test]
    fn a_point_between_any_finite_ends_is_finite_and_between_them() {
        let max = f64::MAX;
        let ends = [
            (-1.7e308, 1.7e308),
            (-max, max),
            (max, max),
            (-max, -max),
            (1.7e308, -1.7e308),
            (0.1, 0.1),
            (-3.0, 5.0),
            (1e-320, 2e-320),
        ];
        for (a, b) in ends {
            for t in FRACTIONS {
                let x = between(a, b, t);
                assert!(
                    x.is_finite() && a.min(b) <= x && x <= a.max(b),
                    "{a} to {b} at {t}: {x}"
                );
            }
        }
        // The whole range is reached, not one end of it.
        assert!(between(-1.7e308, 1.7e308, 0.25) < -8e307);
        assert!(between(-1.7e308, 1.7e308, 0.75) > 8e307);
        // Ordinary ranges keep the arithmetic of before.
        assert_eq!(
            between(-3.0, 5.0, 0.3).to_bits(),
            (-3.0 + 8.0 * 0.3f64).to_bits()
        );
    }

    #[test]
    fn grid_points_over_any_finite_range_are_finite_and_ordered() {
        let n = 101;
        for (a, b) in [(-1.7e308, 1.7e308), (0.0, f64::MAX), (1.7e308, -1.7e308)] {
            let points: Vec<f64> = (0..n).map(|i| grid_point(a, b, n, i)).collect();
            assert_eq!((points[0], points[n as usize - 1]), (a, b));
            for w in points.windows(2) {
                assert!(w[0].is_finite() && w[1].is_finite(), "{points:?}");
                assert!((w[1] - w[0]) * (b - a).signum() > 0.0, "{points:?}");
            }
        }
        // The grid of before, bit for bit.
        assert_eq!(
            grid_point(0.4, 0.6, 7, 3).to_bits(),
            (0.4 + (0.6f64 - 0.4) * 3.0 / 6.0).to_bits()
        );
    }

    #[test]
    fn the_solver_settings_are_the_simulate_options_and_checked_by_name() {
        let parse = |text: &str| Spec::parse(text, false).unwrap_or_else(|e| panic!("{e:#}"));
        let plain = parse("system = \"pi_loop_all_me\"\n");
        // The shipped model-exchange systems are shipped names like the others.
        assert!(plain.names_shipped_system());
        assert!(plain.system_path().ends_with("pi_loop_all_me.ssp"));
        assert_eq!(plain.solver_options().unwrap(), SolverOptions::default());
        let given = parse(
            "system = \"pi_loop_me\"\nsolver = \"rk4\"\nrtol = 1e-8\natol = 1e-10\n\
             solver_step = 1e-4\nevent_iterations = 7\n",
        );
        assert_eq!(
            given.solver_options().unwrap(),
            SolverOptions {
                method: Method::Rk4,
                rtol: Some(1e-8),
                atol: Some(1e-10),
                fixed_step: Some(1e-4),
                max_event_iterations: 7,
            }
        );
        // Through JSON (the Python package, Dask workers) as through TOML.
        let json = Spec::parse(&given.to_json(), true).unwrap();
        assert_eq!(
            json.solver_options().unwrap(),
            given.solver_options().unwrap()
        );
        for (field, message) in [
            (
                "solver = \"cvode\"",
                "solver: unknown solver 'cvode': one of bdf, euler, rk4",
            ),
            ("rtol = 0.0", "rtol = 0 must be a positive number"),
            ("atol = -1e-6", "atol = -0.000001 must be a positive number"),
            (
                "solver_step = nan",
                "solver_step = NaN must be a positive number",
            ),
            (
                "event_iterations = 0",
                "event_iterations = 0 must be at least 1",
            ),
        ] {
            let spec = parse(&format!("system = \"pi_loop_me\"\n{field}\n"));
            let e = spec.solver_options().unwrap_err();
            assert_eq!(format!("{e:#}"), message, "{field}");
        }
        assert!(Spec::parse("system = \"x\"\nevent_iterations = -1\n", false).is_err());
    }
}
