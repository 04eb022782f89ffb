//! One ETDRK4 call: substeps, the graded ladder after an input jump, and the location of
//! mode switches.

use nalgebra::SVector;

use super::*;

/// A point of a trial trajectory used while locating a switch.
#[derive(Clone, Copy)]
struct GuardSample<const N: usize, const K: usize, const Q: usize> {
    t: f64,
    p: Point<N, Q>,
    guards: [f64; K],
    rates: [f64; K],
}

impl<const N: usize, M: Copy + PartialEq + fmt::Debug> Etdrk4<N, M> {
    /// A stepper that splits calls into substeps of at most `max_substep` seconds
    /// (`f64::INFINITY`: never split).
    pub fn with_max_substep(max_substep: f64) -> Self {
        Self {
            max_substep,
            ..Self::default()
        }
    }

    /// Largest internal step.
    pub fn max_substep(&self) -> f64 {
        self.max_substep
    }

    /// Change the largest internal step (the cache stays valid for unchanged substeps).
    pub fn set_max_substep(&mut self, max_substep: f64) {
        self.max_substep = max_substep;
    }

    /// Forget all cached coefficients (the system's linear parts changed).
    pub fn clear_cache(&mut self) {
        self.keys.clear();
        self.coefficients.clear();
    }

    /// Counters since construction.
    pub fn stats(&self) -> IntegratorStats {
        self.stats
    }

    /// Advance `p` by `h` seconds. Fails on a bad `h` or a non-finite result.
    pub fn step<S, const K: usize, const Q: usize>(
        &mut self,
        system: &S,
        p: &Point<N, Q>,
        h: f64,
    ) -> Result<Point<N, Q>, StepFailure>
    where
        S: PiecewiseAffineSystem<N, K, Q, Mode = M>,
    {
        if !(h.is_finite() && h >= 0.0) {
            return Err(StepFailure::InvalidStepSize(h));
        }
        let mut state = *p;
        if h > 0.0 {
            let substeps = (h / self.max_substep)
                .ceil()
                .clamp(1.0, MAX_SUBSTEPS_PER_CALL);
            let substep = h / substeps;
            for _ in 0..substeps as u64 {
                state = self.substep(system, &state, substep);
            }
        }
        if state.is_finite() {
            self.stats.steps += 1;
            Ok(state)
        } else {
            Err(StepFailure::NonFiniteState)
        }
    }

    /// One substep: a single segment, or a graded ladder of segments while a fast
    /// transient is under way.
    fn substep<S, const K: usize, const Q: usize>(
        &mut self,
        system: &S,
        p0: &Point<N, Q>,
        h: f64,
    ) -> Point<N, Q>
    where
        S: PiecewiseAffineSystem<N, K, Q, Mode = M>,
    {
        let mode = Self::starting_mode(system, &p0.x);
        let rungs = system
            .fast_transient(mode, &p0.x)
            .map_or(0, |tau| ladder_rungs(h, tau));
        if rungs == 0 {
            return self.segment(system, mode, p0, h);
        }
        self.stats.ladders += 1;
        self.prepare_ladder(system, mode, h, rungs);
        let mut p = *p0;
        let mut mode = mode;
        for k in 0..=rungs {
            if k > 0 {
                mode = Self::starting_mode(system, &p.x);
            }
            let rung = h * 0.5f64.powi(ladder_level(rungs, k) as i32);
            p = self.segment(system, mode, &p, rung);
        }
        p
    }

    /// Cache the coefficients of every rung of the ladder over `h` in `mode` from one
    /// [`phi_levels`] (rungs taken in another mode, after a switch, are built singly).
    fn prepare_ladder<S, const K: usize, const Q: usize>(
        &mut self,
        system: &S,
        mode: M,
        h: f64,
        rungs: u32,
    ) where
        S: PiecewiseAffineSystem<N, K, Q, Mode = M>,
    {
        let rung = |level: u32| h * 0.5f64.powi(level as i32);
        if (1..=rungs).all(|level| self.lookup(mode, rung(level)).is_some()) {
            return;
        }
        self.stats.coefficient_builds += 1;
        let levels = phi_levels(&(system.linear_part(mode) * h), rungs as usize + 1);
        for level in 1..=rungs {
            if self.lookup(mode, rung(level)).is_none() {
                let coefficients = Coefficients::from_levels(&levels, level as usize, h);
                self.insert(mode, rung(level), coefficients);
            }
        }
    }

    /// One cached step of length `h` from `mode`, continued across located mode switches.
    fn segment<S, const K: usize, const Q: usize>(
        &mut self,
        system: &S,
        mut mode: M,
        p0: &Point<N, Q>,
        h: f64,
    ) -> Point<N, Q>
    where
        S: PiecewiseAffineSystem<N, K, Q, Mode = M>,
    {
        let mut p = *p0;
        let mut remaining = h;
        let mut switches = 0;
        loop {
            // Only the full segment is cached: pieces after a switch have arbitrary lengths.
            let p_end = if remaining == h {
                let entry = self.cached(system, mode, h);
                self.stats.stages += 1;
                Self::etdrk4(system, mode, &self.coefficients[entry], &p)
            } else {
                self.fresh_step(system, mode, &p, remaining)
            };
            if switches == MAX_SWITCHES_PER_SEGMENT {
                return p_end;
            }
            let guards_end = system.guards(mode, &p_end.x);
            if !guards_end.iter().any(|g| *g < 0.0) {
                return p_end;
            }
            let event = self.locate_switch(system, mode, &p, &p_end, guards_end, remaining);
            for (k, g) in event.guards.iter().enumerate() {
                if *g < 0.0 {
                    mode = system.mode_after_crossing(mode, k);
                }
            }
            self.stats.switches_located += 1;
            switches += 1;
            p = event.p;
            remaining -= event.t;
            if remaining <= 0.0 {
                return p;
            }
        }
    }

    /// The mode at the start of a step. A guard within `GUARD_AMBIGUITY` of zero that is
    /// decreasing means the state is on the switching surface and leaving the mode; it is
    /// put in the next mode at once instead of locating a switch at t = 0 (or chattering).
    fn starting_mode<S, const K: usize, const Q: usize>(system: &S, x: &SVector<f64, N>) -> M
    where
        S: PiecewiseAffineSystem<N, K, Q, Mode = M>,
    {
        let mut mode = system.mode_at(x);
        // Two rounds at most: the surface of a limiter is left to one side only.
        for _ in 0..2 {
            let guards = system.guards(mode, x);
            if !guards.iter().any(|g| *g <= S::GUARD_AMBIGUITY) {
                break;
            }
            let xdot = system.linear_part(mode) * x + system.remainder(mode, x);
            let rates = system.guard_rates(mode, x, &xdot);
            match (0..K).find(|&k| guards[k] <= S::GUARD_AMBIGUITY && rates[k] < 0.0) {
                Some(k) => mode = system.mode_after_crossing(mode, k),
                None => break,
            }
        }
        mode
    }

    /// Index of the cache entry for (mode, h), building it if missing.
    fn cached<S, const K: usize, const Q: usize>(&mut self, system: &S, mode: M, h: f64) -> usize
    where
        S: PiecewiseAffineSystem<N, K, Q, Mode = M>,
    {
        if let Some(index) = self.lookup(mode, h) {
            return index;
        }
        self.stats.coefficient_builds += 1;
        let coefficients = Coefficients::new(&system.linear_part(mode), h);
        self.insert(mode, h, coefficients)
    }

    /// Index of the entry for (mode, h), marking it used.
    fn lookup(&mut self, mode: M, h: f64) -> Option<usize> {
        let step = step_key(h);
        let matches = |key: &CacheKey<M>| key.step == step && key.mode == mode;
        let index = if self.keys.get(self.last_hit).is_some_and(matches) {
            self.last_hit
        } else {
            self.keys.iter().position(matches)?
        };
        self.clock += 1;
        self.keys[index].last_used = self.clock;
        self.last_hit = index;
        Some(index)
    }

    /// Store coefficients, replacing the least recently used entry when full.
    fn insert(&mut self, mode: M, h: f64, coefficients: Coefficients<N>) -> usize {
        self.clock += 1;
        let key = CacheKey {
            step: step_key(h),
            mode,
            last_used: self.clock,
        };
        let index = if self.keys.len() < CACHE_CAPACITY {
            self.keys.push(key);
            self.coefficients.push(coefficients);
            self.keys.len() - 1
        } else {
            let oldest = (0..self.keys.len())
                .min_by_key(|&i| self.keys[i].last_used)
                .unwrap_or(0);
            self.keys[oldest] = key;
            self.coefficients[oldest] = coefficients;
            oldest
        };
        self.last_hit = index;
        index
    }

    /// An ETDRK4 step of an arbitrary length, not cached.
    fn fresh_step<S, const K: usize, const Q: usize>(
        &mut self,
        system: &S,
        mode: M,
        p: &Point<N, Q>,
        h: f64,
    ) -> Point<N, Q>
    where
        S: PiecewiseAffineSystem<N, K, Q, Mode = M>,
    {
        self.stats.coefficient_builds += 1;
        self.stats.stages += 1;
        let coefficients = Coefficients::new(&system.linear_part(mode), h);
        Self::etdrk4(system, mode, &coefficients, p)
    }

    /// Cox-Matthews ETDRK4: exact for `A_m` and for constant `g`, fourth order otherwise;
    /// the quadrature states take RK4's weights at the same stages (what ETDRK4 reduces
    /// to for them).
    fn etdrk4<S, const K: usize, const Q: usize>(
        system: &S,
        mode: M,
        c: &Coefficients<N>,
        p: &Point<N, Q>,
    ) -> Point<N, Q>
    where
        S: PiecewiseAffineSystem<N, K, Q, Mode = M>,
    {
        let x = &p.x;
        let g_start = system.remainder(mode, x);
        let decayed_half = c.e_half * x;
        let a = decayed_half + c.p_half * g_start;
        let g_a = system.remainder(mode, &a);
        let b = decayed_half + c.p_half * g_a;
        let g_b = system.remainder(mode, &b);
        let end = c.e_half * a + c.p_half * (g_b * 2.0 - g_start);
        let g_end = system.remainder(mode, &end);
        let q_rate = if Q == 0 {
            SVector::zeros()
        } else {
            system.quadrature(mode, x)
                + (system.quadrature(mode, &a) + system.quadrature(mode, &b)) * 2.0
                + system.quadrature(mode, &end)
        };
        Point {
            x: c.e_full * x + c.w_start * g_start + c.w_mid * (g_a + g_b) + c.w_end * g_end,
            q: p.q + q_rate * (c.h / 6.0),
        }
    }

    /// Find where the first guard of `mode` crosses zero on the step from `x0` (t = 0) to
    /// `x_end` (t = `h`). Returns a point just past the crossing (its crossed guards are
    /// negative), so that the next mode starts with its own guards non-negative.
    fn locate_switch<S, const K: usize, const Q: usize>(
        &mut self,
        system: &S,
        mode: M,
        p0: &Point<N, Q>,
        p_end: &Point<N, Q>,
        guards_end: [f64; K],
        h: f64,
    ) -> GuardSample<N, K, Q>
    where
        S: PiecewiseAffineSystem<N, K, Q, Mode = M>,
    {
        let a = system.linear_part(mode);
        let sample = |t: f64, p: Point<N, Q>, guards: [f64; K]| {
            let xdot = a * p.x + system.remainder(mode, &p.x);
            GuardSample {
                t,
                p,
                guards,
                rates: system.guard_rates(mode, &p.x, &xdot),
            }
        };
        let mut before = sample(0.0, *p0, system.guards(mode, &p0.x).map(|g| g.max(0.0)));
        let mut after = sample(h, *p_end, guards_end);
        for _ in 0..MAX_LOCATION_TRIALS {
            let width = after.t - before.t;
            if width <= LOCATION_TIME_TOLERANCE {
                break;
            }
            let mut t = (0..K)
                .filter(|&k| after.guards[k] < 0.0)
                .map(|k| {
                    let fraction = hermite_first_root(
                        before.guards[k],
                        before.rates[k] * width,
                        after.guards[k],
                        after.rates[k] * width,
                    );
                    before.t + fraction * width
                })
                .fold(after.t, f64::min);
            // Aim just past the estimate so that the bracket closes from the `after` side.
            t = (t + 0.5 * LOCATION_TIME_TOLERANCE).min(after.t);
            if t <= before.t {
                t = before.t + 0.5 * width;
            }
            if t >= after.t {
                break;
            }
            let p = self.fresh_step(system, mode, p0, t);
            let guards = system.guards(mode, &p.x);
            let trial = sample(t, p, guards);
            if guards.iter().any(|g| *g < 0.0) {
                let converged = (0..K).all(|k| {
                    guards[k] >= 0.0 || -guards[k] <= trial.rates[k].abs() * LOCATION_TIME_TOLERANCE
                });
                after = trial;
                if converged {
                    break;
                }
            } else {
                before = trial;
            }
        }
        after
    }
}

/// Number of rungs above the first for a ladder over `h` whose first rung must not exceed
/// `LADDER_FIRST_RUNG * tau`; 0 when `h` itself is short enough.
fn ladder_rungs(h: f64, tau: f64) -> u32 {
    let mut rungs = 0;
    let mut first = h;
    while first > LADDER_FIRST_RUNG * tau && rungs < LADDER_MAX_RUNGS {
        first *= 0.5;
        rungs += 1;
    }
    rungs
}

/// Halvings of `h` giving rung `k` (0 ..= `rungs`) of the ladder: `h/2^m, h/2^m,
/// h/2^(m-1), .., h/2`, which sum to `h` (m = `rungs`). Each rung is an exact power-of-two
/// fraction of `h`: a fixed step finds them in the cache, and one [`phi_levels`] of `h A`
/// yields them all.
fn ladder_level(rungs: u32, k: u32) -> u32 {
    if k == 0 { rungs } else { rungs - k + 1 }
}

/// First zero in [0, 1] of the cubic Hermite interpolant of a guard with values
/// `g0 >= 0`, `g1 < 0` and derivatives (with respect to the unit interval) `d0`, `d1`.
pub(super) fn hermite_first_root(g0: f64, d0: f64, g1: f64, d1: f64) -> f64 {
    // p(s) = c0 + c1 s + c2 s^2 + c3 s^3
    let c0 = g0;
    let c1 = d0;
    let c2 = -3.0 * g0 - 2.0 * d0 + 3.0 * g1 - d1;
    let c3 = 2.0 * g0 + d0 - 2.0 * g1 + d1;
    let p = |s: f64| c0 + s * (c1 + s * (c2 + s * c3));
    // Split [0, 1] at the critical points so that p is monotone on each piece, then take the
    // first piece on which it goes from >= 0 to < 0.
    let mut breaks = [0.0, 1.0, 1.0, 1.0];
    let (qa, qb, qc) = (3.0 * c3, 2.0 * c2, c1);
    let mut count = 1;
    let mut push = |s: f64| {
        if s > 0.0 && s < 1.0 {
            breaks[count] = s;
            count += 1;
        }
    };
    if qa.abs() > 1e-14 * (qb.abs() + qc.abs()) {
        let disc = qb * qb - 4.0 * qa * qc;
        if disc > 0.0 {
            let q = -0.5 * (qb + qb.signum() * disc.sqrt());
            let (r1, r2) = (q / qa, if q != 0.0 { qc / q } else { 0.0 });
            push(r1.min(r2));
            push(r1.max(r2));
        }
    } else if qb != 0.0 {
        push(-qc / qb);
    }
    breaks[count] = 1.0;
    let breaks = &breaks[..=count];
    for pair in breaks.windows(2) {
        let (mut lo, mut hi) = (pair[0], pair[1]);
        if p(lo) >= 0.0 && p(hi) < 0.0 {
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if p(mid) >= 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            return 0.5 * (lo + hi);
        }
    }
    // Unreachable for g0 >= 0 > g1 (the sign change must occur on some piece); the secant
    // is a safe answer if rounding says otherwise.
    (g0 / (g0 - g1)).clamp(0.0, 1.0)
}
