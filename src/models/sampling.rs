//! Sample instants of a discrete controller inside a co-simulation.
//!
//! A controller samples its inputs at `t_k = start + k Ts` and holds its output in between.
//! The master only meets the FMU at communication points, so the controller samples at the
//! first communication point at or after each instant it has not taken yet. When the
//! communication step `h` divides `Ts` every instant is a communication point and the
//! co-simulation is the sampled-data loop exactly; otherwise the sampler says so once.

use serde::{Deserialize, Serialize};

use crate::fmi2::model::Log;

/// The tolerance of a time comparison at `t`: 1e-9 relative (absolute below 1 s), as the
/// export layer's clock uses, so a point the clock accepts is one the sampler accepts.
pub fn time_tolerance(t: f64) -> f64 {
    1e-9 * t.abs().max(1.0)
}

/// Sample instants `start + k ts` and the index of the next one not yet taken.
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct Sampler {
    ts: f64,
    start: f64,
    /// Index of the next instant not yet taken.
    next: u64,
    /// Whether the "not the sampled-data loop" warning was given (it is given once).
    warned: bool,
    /// The bits of the last step found to divide `ts`, so that a fixed step is checked
    /// once, not at every call (0: none yet).
    #[serde(skip)]
    divisor_checked: u64,
}

impl Sampler {
    /// Instants at `start`, `start + ts`, ...; none taken yet. `ts` must be positive.
    pub fn new(ts: f64, start: f64) -> Self {
        Sampler {
            ts,
            start,
            next: 0,
            warned: false,
            divisor_checked: 0,
        }
    }

    /// The sample period.
    pub fn ts(&self) -> f64 {
        self.ts
    }

    /// Instant `k`, computed from `start` (no accumulated rounding).
    pub fn instant(&self, k: u64) -> f64 {
        self.start + k as f64 * self.ts
    }

    /// Whether `t` is on the sample grid, within the time tolerance.
    pub fn is_sample_instant(&self, t: f64) -> bool {
        let k = ((t - self.start) / self.ts).round();
        k >= 0.0 && (t - self.instant(k as u64)).abs() <= time_tolerance(t)
    }

    /// Whether the controller samples at the communication point `t`: an instant not yet
    /// taken lies at or before `t`. Equals [`Self::is_sample_instant`] when `h` divides `Ts`.
    pub fn is_due(&self, t: f64) -> bool {
        self.instant(self.next) <= t + time_tolerance(t)
    }

    /// Whether the communication step `h` divides `Ts` (`Ts / h` an integer, 1e-9
    /// relative), i.e. whether every sample instant is a communication point.
    pub fn divides(&self, h: f64) -> bool {
        let n = (self.ts / h).round();
        n >= 1.0 && (n * h - self.ts).abs() <= 1e-9 * self.ts
    }

    /// Checks a communication step; warns once when it does not divide `Ts`.
    pub fn check_step(&mut self, h: f64, log: &mut dyn Log) {
        if self.warned || h.to_bits() == self.divisor_checked {
            return;
        }
        if self.divides(h) {
            self.divisor_checked = h.to_bits();
        } else {
            self.warned = true;
            log.warning(&format!(
                "communication step h = {h} s does not divide Ts = {} s; the controller \
                 samples at the first communication point at or after each sample instant, \
                 so the loop is not the sampled-data loop",
                self.ts
            ));
        }
    }

    /// Takes the sample due at `t`: marks every instant at or before `t` as taken. Warns
    /// once when the instant is taken late (communication points off the grid although
    /// each step divided `Ts`, e.g. after a change of step size).
    pub fn take(&mut self, t: f64, log: &mut dyn Log) {
        let tol = time_tolerance(t);
        let due = self.instant(self.next);
        if !self.warned && due < t - tol {
            self.warned = true;
            log.warning(&format!(
                "sample instant {due} s was taken late, at t = {t} s (communication points \
                 off the sample grid of Ts = {} s); the controller samples at the first \
                 communication point at or after each sample instant, so the loop is not the \
                 sampled-data loop",
                self.ts
            ));
        }
        // First instant after t: estimate by division, then correct the rounding.
        let mut k = (((t - self.start) / self.ts).floor().max(0.0) as u64).max(self.next);
        while self.instant(k) <= t + tol {
            k += 1;
        }
        while k > self.next && self.instant(k - 1) > t + tol {
            k -= 1;
        }
        self.next = k;
    }
}

/// The sample-and-hold every discrete controller of the project shares: its sample grid,
/// its own clock (the communication point it is at) and the output of the last sample.
///
/// The rule it owns: at a sample instant the output follows the current inputs at once (a
/// Get after a Set sees them, direct feedthrough) without touching the controller's memory;
/// the memory is committed, and the new output held, only when fmi2DoStep leaves the
/// instant, so repeated Gets and Sets at one instant are harmless.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize)]
pub struct SampleHold<T> {
    /// The output of the last sample, held until the next.
    held: T,
    /// The controller's own time: the communication point it is at.
    time: f64,
    /// Present from leaving Initialization Mode on.
    sampler: Option<Sampler>,
}

impl<T: Copy> SampleHold<T> {
    /// Starts the grid `start + k ts` when Initialization Mode is left.
    pub fn start(&mut self, ts: f64, start: f64) {
        self.time = start;
        self.sampler = Some(Sampler::new(ts, start));
    }

    /// Whether the controller samples at its current time (always before initialization
    /// is left: the first sample is at the start time).
    pub fn is_due(&self) -> bool {
        self.sampler.is_none_or(|s| s.is_due(self.time))
    }

    /// The output now: `sample()` (the current inputs through the controller, memory
    /// untouched) at a sample instant, else the held output.
    pub fn output(&self, sample: impl FnOnce() -> T) -> T {
        if self.is_due() { sample() } else { self.held }
    }

    /// The step from `t` to `t + h`: when it leaves a sample instant, `commit()` updates the
    /// controller's memory and returns the output to hold until the next sample.
    pub fn step(
        &mut self,
        t: f64,
        h: f64,
        log: &mut dyn Log,
        commit: impl FnOnce() -> T,
    ) -> Result<(), String> {
        let sampler = self
            .sampler
            .as_mut()
            .ok_or("the controller is not initialized")?;
        sampler.check_step(h, log);
        if sampler.is_due(t) {
            sampler.take(t, log);
            self.held = commit();
        }
        self.time = t + h;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Default)]
    struct Recorder(Vec<String>);
    impl Log for Recorder {
        fn event(&mut self, _message: &str) {}
        fn warning(&mut self, message: &str) {
            self.0.push(message.to_string());
        }
    }

    /// Communication points `start + n h` at which the sampler samples, over `steps` steps.
    fn sampled_points(ts: f64, h: f64, steps: u64, log: &mut Recorder) -> Vec<u64> {
        let mut s = Sampler::new(ts, 0.0);
        let mut points = Vec::new();
        for n in 0..steps {
            let t = n as f64 * h;
            s.check_step(h, log);
            if s.is_due(t) {
                points.push(n);
                s.take(t, log);
            }
        }
        points
    }

    #[test]
    fn divisor_step_samples_exactly_on_the_grid() {
        let mut log = Recorder::default();
        // Ts = 2 ms at h = 1 ms: every second point, and those are the sample instants.
        let points = sampled_points(0.002, 0.001, 10_000, &mut log);
        assert_eq!(points, (0..5_000).map(|k| 2 * k).collect::<Vec<_>>());
        let s = Sampler::new(0.002, 0.0);
        assert!(
            points
                .iter()
                .all(|&n| s.is_sample_instant(n as f64 * 0.001))
        );
        assert!(!s.is_sample_instant(0.001));
        // A tenth of Ts, where 0.1 has no exact binary form.
        let points = sampled_points(0.01, 0.001, 1000, &mut log);
        assert_eq!(points, (0..100).map(|k| 10 * k).collect::<Vec<_>>());
        assert!(log.0.is_empty(), "{:?}", log.0);
    }

    #[test]
    fn non_divisor_step_samples_late_and_warns_once() {
        let mut log = Recorder::default();
        // Ts = 2 ms at h = 3 ms: instants {0}, {2}, {4, 6}, {8}, {10, 12} are taken at
        // 0, 3, 6, 9, 12 ms.
        let points = sampled_points(0.002, 0.003, 5, &mut log);
        assert_eq!(points, vec![0, 1, 2, 3, 4]);
        assert_eq!(log.0.len(), 1, "{:?}", log.0);
        assert!(log.0[0].contains("does not divide Ts = 0.002"));
        assert!(log.0[0].contains("h = 0.003"));
        // A multiple of Ts does not divide it either: the loop runs at 4 ms.
        let mut log = Recorder::default();
        sampled_points(0.002, 0.004, 3, &mut log);
        assert_eq!(log.0.len(), 1);
    }

    #[test]
    fn off_grid_points_with_divisor_steps_warn_once() {
        let mut log = Recorder::default();
        let mut s = Sampler::new(0.002, 0.0);
        // 0 -> 1 ms -> 3 ms (h = 2 ms divides Ts, but the point 2 ms is skipped).
        for (t, h) in [(0.0, 0.001), (0.001, 0.002), (0.003, 0.002), (0.005, 0.002)] {
            s.check_step(h, &mut log);
            if s.is_due(t) {
                s.take(t, &mut log);
            }
        }
        assert_eq!(log.0.len(), 1, "{:?}", log.0);
        assert!(log.0[0].contains("taken late"));
    }

    #[test]
    fn take_skips_every_passed_instant() {
        let mut log = Recorder::default();
        let mut s = Sampler::new(0.002, 1.0);
        assert!(!s.is_due(0.999));
        assert!(s.is_due(1.0));
        s.take(1.0101, &mut log);
        assert!(!s.is_due(1.0101));
        assert!(!s.is_due(1.0119));
        assert!(s.is_due(1.012));
        assert!(s.is_due(1.012 - 1e-10), "within the tolerance");
    }
}
