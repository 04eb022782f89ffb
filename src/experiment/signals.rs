//! Measures on sampled signals (`t`, `y` slices of the same length, `t` increasing): values
//! and means in windows, settling, step metrics, the second-order step response
//! of the PI design, smoothness and oscillation; and the recorded columns by name.

use std::f64::consts::PI;

use anyhow::{Result, anyhow};

use crate::output::Recording;

/// `y` at time `tq` by linear interpolation; `None` outside `[t[0], t[last]]`.
pub fn value_at(t: &[f64], y: &[f64], tq: f64) -> Option<f64> {
    let n = t.len().min(y.len());
    if n == 0 || !(tq >= t[0] && tq <= t[n - 1]) {
        return None;
    }
    let k = t[..n].partition_point(|&s| s < tq);
    if k < n && t[k] == tq {
        return Some(y[k]);
    }
    let (t0, t1, y0, y1) = (t[k - 1], t[k], y[k - 1], y[k]);
    Some(y0 + (y1 - y0) * (tq - t0) / (t1 - t0))
}

/// Indices of the samples with `t0 <= t <= t1`.
pub fn window(t: &[f64], t0: f64, t1: f64) -> std::ops::Range<usize> {
    let a = t.partition_point(|&s| s < t0);
    let b = t.partition_point(|&s| s <= t1);
    a..b.max(a)
}

/// The time average of `y` over the samples in `[t0, t1]` (trapezoidal rule); a single
/// sample is its own mean; `None` when the window holds no sample.
pub fn mean_between(t: &[f64], y: &[f64], t0: f64, t1: f64) -> Option<f64> {
    let w = window(t, t0, t1);
    match w.len() {
        0 => None,
        1 => Some(y[w.start]),
        _ => {
            let mut area = 0.0;
            for k in w.start..w.end - 1 {
                area += 0.5 * (y[k] + y[k + 1]) * (t[k + 1] - t[k]);
            }
            Some(area / (t[w.end - 1] - t[w.start]))
        }
    }
}

/// Smallest and largest `y` over the samples in `[t0, t1]`.
pub fn min_max_between(t: &[f64], y: &[f64], t0: f64, t1: f64) -> Option<(f64, f64)> {
    let w = window(t, t0, t1);
    y[w].iter().fold(None, |acc, &v| match acc {
        None => Some((v, v)),
        Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
    })
}

/// The first sample time `t_s >= after` from which `|y| < threshold` at every later
/// sample; `None` when the last sample is not below the threshold.
pub fn settled_below(t: &[f64], y: &[f64], after: f64, threshold: f64) -> Option<f64> {
    let start = t.partition_point(|&s| s < after);
    let mut settled = None;
    for k in (start..t.len().min(y.len())).rev() {
        if y[k].abs() < threshold {
            settled = Some(t[k]);
        } else {
            break;
        }
    }
    settled
}

/// What a step response shows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StepMetrics {
    /// Largest value in the direction of the step.
    pub peak: f64,
    /// Time of the peak from the first sample.
    pub peak_time: f64,
    /// `(peak - final) / (final - initial)` in percent, 0 when the response never passes
    /// the final value.
    pub overshoot_percent: f64,
    /// Time from the first sample after which `|y - final|` stays within `band` times the
    /// step size; `None` when the last sample is outside.
    pub settling_time: Option<f64>,
}

/// Overshoot and settling of a step from `initial` to `final_value` sampled at `t`.
pub fn step_metrics(
    t: &[f64],
    y: &[f64],
    initial: f64,
    final_value: f64,
    band: f64,
) -> StepMetrics {
    let n = t.len().min(y.len());
    let step = final_value - initial;
    let sign = if step < 0.0 { -1.0 } else { 1.0 };
    let (mut peak, mut peak_time) = (initial, t.first().copied().unwrap_or(0.0));
    for k in 0..n {
        if sign * y[k] > sign * peak {
            peak = y[k];
            peak_time = t[k];
        }
    }
    let overshoot_percent = if step == 0.0 {
        0.0
    } else {
        ((peak - final_value) / step * 100.0).max(0.0)
    };
    let tol = band * step.abs();
    let mut settling_time = None;
    for k in (0..n).rev() {
        if (y[k] - final_value).abs() <= tol {
            settling_time = Some(t[k] - t[0]);
        } else {
            break;
        }
    }
    StepMetrics {
        peak,
        peak_time: peak_time - t.first().copied().unwrap_or(0.0),
        overshoot_percent,
        settling_time,
    }
}

/// The unit-step response of `(b1 s + b0) / (a2 s^2 + a1 s + a0)` from rest, by the
/// classical Runge-Kutta method at step `dt` on the controllable canonical form
/// (`x1' = x2`, `x2' = (u - a0 x1 - a1 x2) / a2`, `y = b0 x1 + b1 x2`): (t, y) from 0 to
/// `t_end`.
pub fn tf2_step_response(
    (b1, b0): (f64, f64),
    (a2, a1, a0): (f64, f64, f64),
    dt: f64,
    t_end: f64,
) -> (Vec<f64>, Vec<f64>) {
    let f = |x: [f64; 2]| [x[1], (1.0 - a0 * x[0] - a1 * x[1]) / a2];
    let n = (t_end / dt).round() as usize;
    let (mut t, mut y) = (Vec::with_capacity(n + 1), Vec::with_capacity(n + 1));
    let mut x = [0.0, 0.0];
    for k in 0..=n {
        t.push(k as f64 * dt);
        y.push(b0 * x[0] + b1 * x[1]);
        let add = |x: [f64; 2], k: [f64; 2], s: f64| [x[0] + s * k[0], x[1] + s * k[1]];
        let k1 = f(x);
        let k2 = f(add(x, k1, dt / 2.0));
        let k3 = f(add(x, k2, dt / 2.0));
        let k4 = f(add(x, k3, dt));
        for i in 0..2 {
            x[i] += dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
        }
    }
    (t, y)
}

/// The closed loop of the continuous PI `r0 + r_1/s` on `Z / (T2 s + 1)`:
/// `Z (r0 s + r_1) / (T2 s^2 + (1 + Z r0) s + Z r_1)` as (numerator, denominator).
pub fn pi_closed_loop(z: f64, t2: f64, r0: f64, r_1: f64) -> ((f64, f64), (f64, f64, f64)) {
    ((z * r0, z * r_1), (t2, 1.0 + z * r0, z * r_1))
}

/// The overshoot in percent of a second-order system with poles `re +- j im` and no zero.
pub fn poles_only_overshoot(re: f64, im: f64) -> f64 {
    if im == 0.0 {
        0.0
    } else {
        100.0 * (-PI * re.abs() / im.abs()).exp()
    }
}

/// For a tracking error `e = y - y_ref` that starts negative (a step up from rest): the
/// index where `e` first reaches 0, the index of the largest `e` after it (the overshoot)
/// and of the smallest `e` after that (the undershoot). `None` when `e` never reaches 0.
pub fn overshoot_undershoot(e: &[f64]) -> Option<(usize, usize, usize)> {
    let reach = e.iter().position(|&v| v >= 0.0)?;
    let over = (reach..e.len()).max_by(|&i, &j| e[i].total_cmp(&e[j]).then(j.cmp(&i)))?;
    let under = (over..e.len()).min_by(|&i, &j| e[i].total_cmp(&e[j]).then(j.cmp(&i)))?;
    Some((reach, over, under))
}

/// The stored columns of a recording by name.
pub struct Columns<'a> {
    rec: &'a Recording,
    source: String,
}

impl<'a> Columns<'a> {
    pub fn new(rec: &'a Recording, source: impl Into<String>) -> Self {
        Columns {
            rec,
            source: source.into(),
        }
    }

    pub fn get(&self, name: &str) -> Result<Vec<f64>> {
        self.rec
            .column(name)
            .ok_or_else(|| anyhow!("{}: no recorded variable '{name}'", self.source))
    }

    /// A parameter: the value at the first communication point.
    pub fn first(&self, name: &str) -> Result<f64> {
        self.get(name)?
            .first()
            .copied()
            .ok_or_else(|| anyhow!("{}: the recording is empty", self.source))
    }
}

/// The sum of `|y(k+1) - y(k)|`: how much a signal moves in all (its smoothness).
pub fn total_variation(y: &[f64]) -> f64 {
    y.windows(2).map(|w| (w[1] - w[0]).abs()).sum()
}

/// How often `y` crosses from below `-deadband` to above `deadband` or back: sign changes
/// that a band of `deadband` around 0 does not hide (noise-free chatter counting).
pub fn sign_changes(y: &[f64], deadband: f64) -> usize {
    let mut last: Option<bool> = None;
    let mut n = 0;
    for &v in y {
        let side = if v > deadband {
            Some(true)
        } else if v < -deadband {
            Some(false)
        } else {
            None
        };
        if let Some(s) = side {
            if last.is_some_and(|l| l != s) {
                n += 1;
            }
            last = Some(s);
        }
    }
    n
}

/// The RMS of `y` minus its centred moving average over `2 half + 1` samples: the
/// high-frequency part of a signal (the moving average keeps the slow part).
pub fn high_frequency_rms(y: &[f64], half: usize) -> f64 {
    let n = y.len();
    if n == 0 {
        return 0.0;
    }
    let mut prefix = vec![0.0; n + 1];
    for k in 0..n {
        prefix[k + 1] = prefix[k] + y[k];
    }
    let sum: f64 = (0..n)
        .map(|k| {
            let (a, b) = (k.saturating_sub(half), (k + half + 1).min(n));
            let mean = (prefix[b] - prefix[a]) / (b - a) as f64;
            (y[k] - mean).powi(2)
        })
        .sum();
    (sum / n as f64).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(t_end: f64, dt: f64) -> Vec<f64> {
        let n = (t_end / dt).round() as usize;
        (0..=n).map(|k| k as f64 * dt).collect()
    }

    #[test]
    fn value_at_interpolates_and_refuses_outside() {
        let t = [0.0, 1.0, 2.0];
        let y = [0.0, 10.0, 0.0];
        assert_eq!(value_at(&t, &y, 1.0), Some(10.0));
        assert_eq!(value_at(&t, &y, 0.25), Some(2.5));
        assert_eq!(value_at(&t, &y, 2.0), Some(0.0));
        assert_eq!(value_at(&t, &y, 0.0), Some(0.0));
        assert_eq!(value_at(&t, &y, 2.5), None);
        assert_eq!(value_at(&t, &y, -0.1), None);
        assert_eq!(value_at(&t, &y, f64::NAN), None);
    }

    #[test]
    fn mean_between_is_the_time_average() {
        let t = grid(4.0, 1e-3);
        let y: Vec<f64> = t.iter().map(|&t| 2.0 * t).collect();
        // The mean of 2t over [1, 3] is 4.
        assert!((mean_between(&t, &y, 1.0, 3.0).unwrap() - 4.0).abs() < 1e-9);
        assert_eq!(mean_between(&t, &y, 5.0, 6.0), None);
        assert_eq!(min_max_between(&t, &y, 1.0, 3.0), Some((2.0, 6.0)));
    }

    #[test]
    fn settling_below_finds_the_last_entry_into_the_band() {
        let t = grid(10.0, 1e-3);
        let y: Vec<f64> = t.iter().map(|&t| (-t).exp()).collect();
        // exp(-t) < 0.01 from t = ln 100 on.
        let ts = settled_below(&t, &y, 0.0, 0.01).unwrap();
        assert!((ts - 100f64.ln()).abs() < 1.5e-3, "{ts}");
        // A later excursion above the threshold moves the settling time past it.
        let mut bumped = y.clone();
        bumped[7000] = 0.5;
        let ts = settled_below(&t, &bumped, 0.0, 0.01).unwrap();
        assert!((ts - 7.001).abs() < 1e-9, "{ts}");
        // Already below at `after`: settled at `after`.
        assert!((settled_below(&t, &y, 6.0, 0.01).unwrap() - 6.0).abs() < 1e-9);
        // Never below.
        assert_eq!(settled_below(&t, &y, 0.0, 1e-9), None);
        // A negative signal counts by its magnitude.
        let neg: Vec<f64> = y.iter().map(|v| -v).collect();
        assert!((settled_below(&t, &neg, 0.0, 0.01).unwrap() - 100f64.ln()).abs() < 1.5e-3);
    }

    #[test]
    fn step_metrics_of_known_responses() {
        let t = grid(10.0, 1e-4);
        // First order, tau = 0.5: no overshoot, 2 % settling at tau ln 50.
        let y: Vec<f64> = t.iter().map(|&t| 1.0 - (-t / 0.5).exp()).collect();
        let s = step_metrics(&t, &y, 0.0, 1.0, 0.02);
        assert_eq!(s.overshoot_percent, 0.0);
        assert!((s.settling_time.unwrap() - 0.5 * 50f64.ln()).abs() < 2e-4);
        // Second order, zeta = 0.5, wn = 4: overshoot exp(-pi zeta / sqrt(1 - zeta^2)) at
        // t = pi / wd.
        let (zeta, wn) = (0.5f64, 4.0f64);
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        let y: Vec<f64> = t
            .iter()
            .map(|&t| {
                1.0 - (-zeta * wn * t).exp()
                    * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin())
            })
            .collect();
        let s = step_metrics(&t, &y, 0.0, 1.0, 0.02);
        let expected = 100.0 * (-PI * zeta / (1.0 - zeta * zeta).sqrt()).exp();
        assert!((s.overshoot_percent - expected).abs() < 1e-3, "{s:?}");
        assert!((s.peak_time - PI / wd).abs() < 2e-4, "{s:?}");
        // The envelope exp(-zeta wn t) / sqrt(1 - zeta^2) enters the 2 % band at an upper
        // bound of the settling time; the sample just before it is outside the band.
        let ts = s.settling_time.unwrap();
        let bound = (1.0 / (0.02 * (1.0 - zeta * zeta).sqrt())).ln() / (zeta * wn);
        assert!(ts > 1.5 && ts <= bound, "{ts} vs {bound}");
        let k = t.iter().position(|&tk| tk >= ts).unwrap();
        assert!((y[k - 1] - 1.0).abs() > 0.02 && (y[k] - 1.0).abs() <= 0.02);
        // A downward step is measured the same way.
        let down: Vec<f64> = y.iter().map(|v| 5.0 - 2.0 * v).collect();
        let d = step_metrics(&t, &down, 5.0, 3.0, 0.02);
        assert!((d.overshoot_percent - expected).abs() < 1e-3, "{d:?}");
        assert_eq!(d.settling_time, s.settling_time);
        // Not settled at the end.
        let ramp: Vec<f64> = t.iter().map(|&t| t / 20.0).collect();
        assert_eq!(step_metrics(&t, &ramp, 0.0, 1.0, 0.02).settling_time, None);
    }

    #[test]
    fn tf2_step_response_matches_the_analytic_second_order() {
        let (zeta, wn) = (0.3f64, 10.0f64);
        let (t, y) = tf2_step_response((0.0, wn * wn), (1.0, 2.0 * zeta * wn, wn * wn), 1e-4, 3.0);
        let wd = wn * (1.0 - zeta * zeta).sqrt();
        for (&t, &y) in t.iter().zip(&y).step_by(97) {
            let exact = 1.0
                - (-zeta * wn * t).exp()
                    * ((wd * t).cos() + zeta / (1.0 - zeta * zeta).sqrt() * (wd * t).sin());
            assert!((y - exact).abs() < 1e-9, "t = {t}: {y} vs {exact}");
        }
    }

    #[test]
    fn the_pi_design_overshoots_about_12_percent() {
        // Eq. (36)'s first-order part and the gains placed at -15 +- 15j.
        let (z, t2) = (21.23, 0.1394);
        let (r0, r_1) = ((30.0 * t2 - 1.0) / z, 450.0 * t2 / z);
        let (num, den) = pi_closed_loop(z, t2, r0, r_1);
        // The characteristic polynomial is T2 (s^2 + 30 s + 450).
        assert!((den.1 / den.0 - 30.0).abs() < 1e-12 && (den.2 / den.0 - 450.0).abs() < 1e-9);
        let (t, y) = tf2_step_response(num, den, 1e-5, 1.0);
        let s = step_metrics(&t, &y, 0.0, 1.0, 0.02);
        assert!((s.overshoot_percent - 12.2).abs() < 0.3, "{s:?}");
        assert!((y.last().unwrap() - 1.0).abs() < 1e-6);
        // Without the zero the poles give exp(-pi) = 4.3 %.
        assert!((poles_only_overshoot(-15.0, 15.0) - 4.321).abs() < 1e-3);
    }

    #[test]
    fn overshoot_then_undershoot_after_the_first_reach() {
        // Starts below, reaches 0 at index 2, overshoots to 0.3 at 3, undershoots to -0.2
        // at 5; the initial -1 does not count as the undershoot.
        let e = [-1.0, -0.5, 0.0, 0.3, 0.1, -0.2, -0.1, 0.0];
        assert_eq!(overshoot_undershoot(&e), Some((2, 3, 5)));
        assert_eq!(overshoot_undershoot(&[-1.0, -0.5]), None);
    }

    #[test]
    fn smoothness_and_oscillation_measures() {
        assert_eq!(total_variation(&[0.0, 1.0, -1.0, -1.0, 2.0]), 6.0);
        assert_eq!(total_variation(&[]), 0.0);
        // Crossings inside the band do not count; one dip below it does (twice).
        assert_eq!(
            sign_changes(&[1.0, 0.05, -0.05, 0.5, -1.0, 0.0, 2.0], 0.1),
            2
        );
        assert_eq!(sign_changes(&[1.0, 2.0, 3.0], 0.1), 0);
        // A slow ramp has almost no high-frequency part; an alternating sign has all of it.
        let ramp: Vec<f64> = (0..1000).map(|k| k as f64 * 1e-3).collect();
        let alt: Vec<f64> = (0..1000)
            .map(|k| if k % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        assert!(high_frequency_rms(&ramp, 5) < 2e-3);
        assert!(high_frequency_rms(&alt, 5) > 0.9);
    }
}
