//! Training data by the general training structure (Fig. 5): `WheelDrive.fmu` driven by
//! random voltage steps over the operating range, sampled every dt_INN.
//!
//! The voltage is drawn uniformly from `[u_min, u_max]` and held for a time drawn
//! uniformly from `[hold_min, hold_max]` (rounded to whole samples), the way a discrete
//! controller would command it: it changes only at sample instants. Each row is the
//! voltage commanded at `t_k` and the speed measured at `t_k`. The random numbers come
//! from a seeded ChaCha8 stream turned into uniforms by this module's own arithmetic,
//! so a seed gives the same data on every platform and with every version of `rand`.

use std::path::{Path, PathBuf};

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::{Rng, SeedableRng};

use crate::importer::Fmu;
use crate::output::number;
use crate::training::dataset::Dataset;

/// How to excite the wheel.
#[derive(Clone, Debug, PartialEq)]
pub struct GenerateOptions {
    pub fmu: PathBuf,
    pub u_min: f64,
    pub u_max: f64,
    pub hold_min: f64,
    pub hold_max: f64,
    pub duration: f64,
    pub dt: f64,
    pub seed: u64,
    /// The driver's current limit for the run (the FMU's `I_max`); `None` keeps its default.
    pub i_max: Option<f64>,
    /// A constant disturbance torque on the wheel for the run \[N m\] (positive brakes):
    /// data of a loaded wheel, for a model trained per wheel.
    pub tau_z: f64,
}

/// A uniform number in `[0, 1)` from the top 53 bits of the stream.
pub fn uniform(rng: &mut ChaCha8Rng) -> f64 {
    (rng.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// The generator of a seed.
pub fn rng(seed: u64) -> ChaCha8Rng {
    ChaCha8Rng::seed_from_u64(seed)
}

/// The most samples a run may take (a dataset of 1e7 rows is 240 MB in memory, 14 hours
/// of data at 5 ms); more is a mistyped duration or dt.
pub const MAX_SAMPLES: f64 = 1e7;

impl GenerateOptions {
    /// Refuses, naming the command line's option and its value, what cannot be run.
    pub fn check(&self) -> Result<(), String> {
        let named = [
            ("--u-min", self.u_min),
            ("--u-max", self.u_max),
            ("--hold-min", self.hold_min),
            ("--hold-max", self.hold_max),
            ("--duration", self.duration),
            ("--dt", self.dt),
            ("--tau-z", self.tau_z),
            ("--i-max", self.i_max.unwrap_or(1.0)),
        ];
        for (option, v) in named {
            if !v.is_finite() {
                return Err(format!("{option} {}: must be a finite number", number(v)));
            }
        }
        for (option, v) in [
            ("--dt", self.dt),
            ("--duration", self.duration),
            ("--i-max", self.i_max.unwrap_or(1.0)),
        ] {
            if v <= 0.0 {
                return Err(format!("{option} {}: must be a positive number", number(v)));
            }
        }
        if self.u_min >= self.u_max {
            return Err(format!(
                "--u-min {} .. --u-max {}: the voltage bounds are empty",
                self.u_min, self.u_max
            ));
        }
        if !(self.hold_min >= self.dt && self.hold_max >= self.hold_min) {
            return Err(format!(
                "need --dt ({} s) <= --hold-min ({} s) <= --hold-max ({} s)",
                self.dt, self.hold_min, self.hold_max
            ));
        }
        let samples = (self.duration / self.dt).round();
        if samples > MAX_SAMPLES {
            return Err(format!(
                "--duration {} s at --dt {} s is {samples:e} samples; at most {MAX_SAMPLES:e} \
                 are allowed",
                number(self.duration),
                number(self.dt)
            ));
        }
        if samples < 100.0 {
            return Err(format!(
                "--duration {} s gives fewer than 100 samples at --dt {} s",
                self.duration, self.dt
            ));
        }
        Ok(())
    }
}

/// Runs the wheel and returns the sampled log; `name` becomes the dataset's name.
pub fn generate(opts: &GenerateOptions, name: &str) -> Result<Dataset, String> {
    opts.check()?;
    // A signal sets the interrupt flag while the FMU is unpacked; the loop polls it.
    let _polling = crate::master::interrupt::Polling::new();
    let fmu = Fmu::open(&opts.fmu).map_err(|e| {
        format!("{e} (run `cargo run --release -- package` to build the FMUs first)")
    })?;
    let mut wheel = fmu.instantiate("wheel", false)?;
    let e = |e: crate::importer::CallError| e.to_string();
    if let Some(i_max) = opts.i_max {
        wheel.set_real(&[fmu.vr("I_max")?], &[i_max]).map_err(e)?;
    }
    wheel
        .set_real(&[fmu.vr("tau_z")?], &[opts.tau_z])
        .map_err(e)?;
    wheel.initialize(0.0, None).map_err(e)?;
    let i_max = wheel.get_real(&[fmu.vr("I_max")?]).map_err(e)?[0];
    let (u_vr, omega_vr) = (fmu.vr("u")?, fmu.vr("omega")?);
    let n = (opts.duration / opts.dt).round() as usize;
    let mut rng = rng(opts.seed);
    let mut data = Dataset {
        name: name.to_string(),
        comments: vec![
            format!(
                "generated by the data generator of `diffdrive train`: {} driven by random \
                 voltage steps (Fig. 5)",
                opts.fmu
                    .file_name()
                    .map_or("WheelDrive.fmu".into(), |n| n.to_string_lossy())
            ),
            format!(
                "u uniform in [{}, {}] V, held {}..{} s, dt = {} s, {} s, seed {}, I_max {} A",
                opts.u_min,
                opts.u_max,
                opts.hold_min,
                opts.hold_max,
                opts.dt,
                opts.duration,
                opts.seed,
                i_max
            ),
            "columns: time [s], u [V] commanded at time and held, omega [rad/s] at time".into(),
        ],
        dt: opts.dt,
        time: Vec::with_capacity(n),
        u: Vec::with_capacity(n),
        omega: Vec::with_capacity(n),
    };
    if opts.tau_z != 0.0 {
        data.comments.push(format!(
            "the wheel is loaded by a disturbance torque tau_z = {} N.m",
            opts.tau_z
        ));
    }
    let mut u = 0.0;
    let mut hold_left = 0usize;
    for k in 0..n {
        let t = k as f64 * opts.dt;
        if k % 1000 == 0 && crate::master::interrupt::interrupted() {
            return Err(format!("interrupted at t = {t} s"));
        }
        if hold_left == 0 {
            u = opts.u_min + (opts.u_max - opts.u_min) * uniform(&mut rng);
            let hold = opts.hold_min + (opts.hold_max - opts.hold_min) * uniform(&mut rng);
            hold_left = ((hold / opts.dt).round() as usize).max(1);
        }
        hold_left -= 1;
        wheel.set_real(&[u_vr], &[u]).map_err(e)?;
        let omega = wheel.get_real(&[omega_vr]).map_err(e)?[0];
        data.time.push(t);
        data.u.push(u);
        data.omega.push(omega);
        wheel.do_step(t, opts.dt).map_err(e)?;
    }
    wheel.terminate().map_err(e)?;
    Ok(data)
}

/// The default location of `target/fmu/WheelDrive.fmu`.
pub fn default_fmu() -> PathBuf {
    crate::package::fmu_path("WheelDrive")
}

/// Writes a dataset (replacing `path` only once it is complete), with the path in the error.
pub fn write(data: &Dataset, path: &Path) -> Result<(), String> {
    data.write(path).map_err(|e| format!("{e:#}"))
}
