//! Exponential integrator for the plants: ETDRK4 on a piecewise-affine system with a small
//! nonlinear remainder, with location of the mode switches.
//!
//! The plants have a 23 us electrical time constant but are stepped at 1e-5 .. 0.1 s per
//! call, so an explicit method needs substeps below 64 us just to stay stable (RK4), and an
//! implicit one needs a solve per stage and smears the transient at large steps. Writing the
//! right-hand side as
//! `x' = A_m x + g_m(x)`, where `A_m` holds the stiff linear coupling of the active mode `m`
//! and `g_m` the constant inputs plus the slow nonlinear terms, the Cox-Matthews
//! exponential Runge-Kutta method (ETDRK4) treats `A_m` exactly and `g_m` to fourth order.
//! Its coefficients are the matrix functions `phi_k(h A_m)`; they cost 5-50 us, so they
//! are cached per (mode, step size) and a fixed communication step pays once.
//!
//! ETDRK4 assumes `g_m` smooth along the step. Right after a jump of the input the
//! currents relax with the 23 us time constant, the velocities `g_m` depends on inherit a
//! small fast component, and the step's error becomes O(h tau). While the system reports
//! such a transient, the step is taken as a graded ladder of doubling substeps starting
//! below tau (all cached, built from one scaling-and-squaring run).
//!
//! Mode switches inside a step (the current limiter engaging or releasing) keep the
//! right-hand side continuous but make its slope jump. A switch is detected by a guard
//! going negative at the end of a trial step, located by cubic Hermite interpolation of
//! the guard refined by a few further trial steps, and the step is then continued from the
//! switching point in the new mode.

use nalgebra::{SMatrix, SVector};
use std::fmt;

/// A system `x' = A_m x + g_m(x)` whose linear part `A_m` depends on a discrete mode.
///
/// The mode `m` stays valid while all of its guards are non-negative; when guard `k` goes
/// negative the system enters `mode_after_crossing(m, k)`. `linear_part` must not change
/// while an [`Etdrk4`] caches its coefficients: call [`Etdrk4::clear_cache`] when it does.
pub trait PiecewiseAffineSystem<const N: usize, const K: usize, const Q: usize = 0> {
    /// Discrete mode selecting the linear part.
    type Mode: Copy + PartialEq + fmt::Debug;

    /// Guards within this distance of zero are treated as being on the switching surface:
    /// the mode is then chosen by the direction the state moves in (avoids chattering on
    /// the first step after a switch). In the units of the guards.
    const GUARD_AMBIGUITY: f64;

    /// `A_m`.
    fn linear_part(&self, mode: Self::Mode) -> SMatrix<f64, N, N>;

    /// `g_m(x) = x' - A_m x`.
    fn remainder(&self, mode: Self::Mode, x: &SVector<f64, N>) -> SVector<f64, N>;

    /// `f_m(x) = q'`: the derivatives of the quadrature states `q`, which neither `A_m`,
    /// `g_m` nor the guards depend on (positions integrated from velocities). ETDRK4 on a
    /// state whose row and column of `A` are zero is classical RK4, so they are integrated
    /// with RK4's weights at ETDRK4's stages, and the matrices stay `N x N`.
    fn quadrature(&self, _mode: Self::Mode, _x: &SVector<f64, N>) -> SVector<f64, Q> {
        SVector::zeros()
    }

    /// The mode a state is in; all of that mode's guards must be non-negative at `x`.
    fn mode_at(&self, x: &SVector<f64, N>) -> Self::Mode;

    /// Guards of `mode` at `x`. Unused guards return `f64::INFINITY`.
    fn guards(&self, mode: Self::Mode, x: &SVector<f64, N>) -> [f64; K];

    /// Time derivatives of the guards given the state derivative `xdot`.
    fn guard_rates(
        &self,
        mode: Self::Mode,
        x: &SVector<f64, N>,
        xdot: &SVector<f64, N>,
    ) -> [f64; K];

    /// Time constant \[s\] of a fast transient under way at `x` that the nonlinear terms
    /// would notice, or `None` (the default) if there is none worth resolving.
    ///
    /// ETDRK4 integrates `g` along the step as if it were smooth in time. When the stiff
    /// states are away from their slow manifold (after a jump of the input) the states `g`
    /// depends on carry a component decaying with the fast time constant, and the error of
    /// that step becomes O(h tau) instead of O(h^5). The integrator then takes the substep
    /// as a graded ladder of doubling steps whose first is at most `tau`.
    fn fast_transient(&self, _mode: Self::Mode, _x: &SVector<f64, N>) -> Option<f64> {
        None
    }

    /// The mode entered when guard `guard` of `mode` goes negative. When several guards
    /// cross at once this is applied once per guard, in index order, to the updated mode,
    /// so guard indices should keep their meaning across modes (e.g. one block per wheel).
    fn mode_after_crossing(&self, mode: Self::Mode, guard: usize) -> Self::Mode;
}

/// Why a step was refused. The state it was asked to advance is left unchanged.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum StepFailure {
    /// The step size was negative, NaN or infinite.
    InvalidStepSize(f64),
    /// The step produced NaN or infinity (non-finite inputs, parameters or state).
    NonFiniteState,
}

impl fmt::Display for StepFailure {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::InvalidStepSize(h) => write!(
                f,
                "invalid step size {h} s: it must be finite and non-negative; state left unchanged"
            ),
            Self::NonFiniteState => write!(
                f,
                "the step produced a non-finite state (check inputs, parameters and the \
                 initial state for NaN or infinity); state left unchanged"
            ),
        }
    }
}

impl std::error::Error for StepFailure {}

/// A state of a [`PiecewiseAffineSystem`]: `x`, which evolves under `A_m x + g_m(x)`, and
/// the quadrature states `q`, which evolve under `f_m(x)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Point<const N: usize, const Q: usize> {
    pub x: SVector<f64, N>,
    pub q: SVector<f64, Q>,
}

impl<const N: usize> From<SVector<f64, N>> for Point<N, 0> {
    fn from(x: SVector<f64, N>) -> Self {
        Point {
            x,
            q: SVector::zeros(),
        }
    }
}

impl<const N: usize, const Q: usize> Point<N, Q> {
    fn is_finite(&self) -> bool {
        self.x.iter().chain(self.q.iter()).all(|v| v.is_finite())
    }
}

/// Counters for checking that the cache is warm and that switches are being located.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct IntegratorStats {
    /// Calls to [`Etdrk4::step`] that succeeded.
    pub steps: u64,
    /// ETDRK4 steps taken (substeps, trial steps and location trials included).
    pub stages: u64,
    /// Runs of the `phi_k` computation: cache misses (one per ladder), and the partial
    /// steps around located switches.
    pub coefficient_builds: u64,
    /// Mode switches located inside a step.
    pub switches_located: u64,
    /// Substeps taken as a graded ladder because of a fast transient.
    pub ladders: u64,
}

/// Largest internal step. Longer calls are split into equal substeps: ETDRK4 is stable at
/// any step, but the error of the nonlinear terms grows as h^5 per step. With 5 ms every
/// robot state stays within 1e-7 of the reference in the standard scenario and within
/// 3e-7 in the worst of 400 random ones (`tests/plant_accuracy.rs`); one step per call
/// gives 1e-6 at 10 ms and 3e-3 at 100 ms.
pub const DEFAULT_MAX_SUBSTEP: f64 = 5e-3;

/// Entries of the coefficient cache: a fixed step visits a few mode combinations, each
/// with the step itself and the rungs of its graded ladder.
const CACHE_CAPACITY: usize = 48;
/// The first rung is at most this multiple of the fast time constant. With doubling rungs
/// and a first rung of tau the robot's error after 2 A current jumps is 2e-9 at 1 ms steps
/// (rungs growing 4x: 4e-8; no ladder: 7e-6); a shorter first rung gains nothing.
const LADDER_FIRST_RUNG: f64 = 1.0;
/// Deepest ladder (2^16 = 65536: a 5 ms substep down to 76 ns).
const LADDER_MAX_RUNGS: u32 = 16;
/// Mode switches located per segment (guards against chattering); beyond it the segment
/// is finished in the last mode and the next step starts in the mode its state is in.
const MAX_SWITCHES_PER_SEGMENT: usize = 6;
/// Trial steps spent locating one switch.
const MAX_LOCATION_TRIALS: usize = 5;
/// A switch located to this time is good enough: a slope jump of the applied voltage
/// misplaced by dt perturbs the current by about |du/dt| dt^2 / L_a, i.e. < 1e-12 A here.
const LOCATION_TIME_TOLERANCE: f64 = 1e-9;
/// Cap on the number of internal substeps of one call (keeps absurd step sizes finite).
const MAX_SUBSTEPS_PER_CALL: f64 = 1e6;

/// The ETDRK4 coefficient matrices for one (A, h).
#[derive(Clone, Debug)]
struct Coefficients<const N: usize> {
    /// `e^{hA/2}`.
    e_half: SMatrix<f64, N, N>,
    /// `(h/2) phi_1(hA/2)`.
    p_half: SMatrix<f64, N, N>,
    /// `e^{hA}`.
    e_full: SMatrix<f64, N, N>,
    /// `h (phi_1 - 3 phi_2 + 4 phi_3)`, weight of g at the step start.
    w_start: SMatrix<f64, N, N>,
    /// `2 h (phi_2 - 2 phi_3)`, weight of the two midpoint stages.
    w_mid: SMatrix<f64, N, N>,
    /// `h (4 phi_3 - phi_2)`, weight of the end stage.
    w_end: SMatrix<f64, N, N>,
    /// The step, for the RK4 weights of the quadrature states.
    h: f64,
}

/// `phi_0 .. phi_3` of one matrix.
type PhiSet<const N: usize> = [SMatrix<f64, N, N>; 4];

impl<const N: usize> Coefficients<N> {
    fn new(a: &SMatrix<f64, N, N>, h: f64) -> Self {
        Self::from_levels(&phi_levels(&(a * h), 1), 0, h)
    }

    /// Coefficients for the step `h / 2^level` from the levels of [`phi_levels`] of `h A`.
    fn from_levels(levels: &[PhiSet<N>], level: usize, h: f64) -> Self {
        let h = h / 2f64.powi(level as i32);
        let [phi0, phi1, phi2, phi3] = levels[level];
        let half = &levels[level + 1];
        Self {
            e_half: half[0],
            p_half: half[1] * (0.5 * h),
            e_full: phi0,
            w_start: (phi1 - phi2 * 3.0 + phi3 * 4.0) * h,
            w_mid: (phi2 - phi3 * 2.0) * (2.0 * h),
            w_end: (phi3 * 4.0 - phi2) * h,
            h,
        }
    }
}

/// `phi_0 .. phi_3` of `x / 2^j` for `j = 0 ..= s` (index j), where
/// `phi_k(z) = sum_j z^j / (j + k)!` and `s >= min_halvings`.
///
/// Scaling and squaring: `x` is scaled by `2^-s` to 1-norm at most 1/2, `phi_3` is summed by
/// Horner's rule to degree 12 (truncation below 1e-17), `phi_2, phi_1, phi_0` follow from
/// `phi_{k-1} = I/(k-1)! + z phi_k`, and each doubling uses
/// `phi_k(2z) = 2^-k [phi_0(z) phi_k(z) + sum_{j=1..k} phi_j(z)/(k-j)!]`.
/// All matrices are functions of the same `x` and commute, so these scalar identities hold.
/// The intermediate levels are the coefficients of the half step and of a graded ladder,
/// so one call serves them all.
fn phi_levels<const N: usize>(x: &SMatrix<f64, N, N>, min_halvings: usize) -> Vec<PhiSet<N>> {
    const TARGET_NORM: f64 = 0.5;
    const DEGREE: usize = 12;
    let norm = (0..N)
        .map(|j| x.column(j).iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max);
    let mut halvings = min_halvings;
    let mut scale = 0.5f64.powi(halvings as i32);
    // The bound on halvings keeps a non-finite norm from looping; the result is then NaN.
    while norm * scale > TARGET_NORM && halvings < 1100 {
        scale *= 0.5;
        halvings += 1;
    }
    let y = x * scale;
    let identity = SMatrix::<f64, N, N>::identity();
    // 1/(j+3)! for j = DEGREE down to 0.
    let mut inv_factorial = 1.0 / (1..=DEGREE + 3).map(|k| k as f64).product::<f64>();
    let mut phi3 = identity * inv_factorial;
    for j in (0..DEGREE).rev() {
        inv_factorial *= (j + 4) as f64;
        phi3 = y * phi3 + identity * inv_factorial;
    }
    let phi2 = identity * 0.5 + y * phi3;
    let phi1 = identity + y * phi2;
    let phi0 = identity + y * phi1;
    let mut levels = vec![[phi0, phi1, phi2, phi3]];
    for _ in 0..halvings {
        let [phi0, phi1, phi2, phi3] = levels[levels.len() - 1];
        levels.push([
            phi0 * phi0,
            (phi0 * phi1 + phi1) * 0.5,
            (phi0 * phi2 + phi1 + phi2) * 0.25,
            (phi0 * phi3 + phi1 * 0.5 + phi2 + phi3) * 0.125,
        ]);
    }
    levels.reverse();
    levels
}

/// Step sizes within this many units in the last place of each other share a cache
/// entry (2^12 ulp: 1e-12 relative). A master that computes each step as a difference of
/// communication times passes steps that differ in their last bits; without this, every
/// such step would rebuild the coefficients (10-40 us instead of 0.4 us). Using the
/// coefficients of a step 1e-12 longer or shorter changes a step's result by about 1e-12
/// of its increment, far below the method's error.
const STEP_KEY_ULPS_LOG2: u32 = 12;

/// The cache key of a step size: its bits rounded to a multiple of 2^STEP_KEY_ULPS_LOG2
/// ulp (positive finite steps only, where the bit pattern is monotonic in the value).
fn step_key(h: f64) -> u64 {
    (h.to_bits() + (1 << (STEP_KEY_ULPS_LOG2 - 1))) >> STEP_KEY_ULPS_LOG2
}

/// Key of a cache entry: the (rounded) step size and the mode.
#[derive(Clone, Copy, Debug)]
struct CacheKey<M> {
    step: u64,
    mode: M,
    last_used: u64,
}

/// ETDRK4 stepper with a small least-recently-used cache of coefficients, keyed on the
/// mode and the (sub)step size, rounded as [`step_key`] does.
#[derive(Clone, Debug)]
pub struct Etdrk4<const N: usize, M> {
    /// Keys apart from the (large) coefficients, so that a lookup scans a few cache lines.
    keys: Vec<CacheKey<M>>,
    coefficients: Vec<Coefficients<N>>,
    /// Entry of the last hit, tried first.
    last_hit: usize,
    clock: u64,
    max_substep: f64,
    stats: IntegratorStats,
}

impl<const N: usize, M> Default for Etdrk4<N, M> {
    fn default() -> Self {
        Self {
            keys: Vec::new(),
            coefficients: Vec::new(),
            last_hit: 0,
            clock: 0,
            max_substep: DEFAULT_MAX_SUBSTEP,
            stats: IntegratorStats::default(),
        }
    }
}

/// An [`Etdrk4`] whose cached coefficients belong to one set of parameters: a step with
/// other parameters clears the cache first. The part every plant around a
/// [`PiecewiseAffineSystem`] shares.
#[derive(Clone, Debug)]
pub struct ParameterBoundStepper<P, const N: usize, M> {
    integrator: Etdrk4<N, M>,
    built_for: Option<P>,
}

impl<P, const N: usize, M> Default for ParameterBoundStepper<P, N, M> {
    fn default() -> Self {
        Self {
            integrator: Etdrk4::default(),
            built_for: None,
        }
    }
}

impl<P: Copy + PartialEq, const N: usize, M: Copy + PartialEq + fmt::Debug>
    ParameterBoundStepper<P, N, M>
{
    /// [`Etdrk4::step`] of `system`, built from `params`, in substeps of at most
    /// `max_substep`.
    pub fn step<S, const K: usize, const Q: usize>(
        &mut self,
        params: &P,
        max_substep: f64,
        system: &S,
        p: &Point<N, Q>,
        h: f64,
    ) -> Result<Point<N, Q>, StepFailure>
    where
        S: PiecewiseAffineSystem<N, K, Q, Mode = M>,
    {
        if self.built_for.as_ref() != Some(params) {
            self.integrator.clear_cache();
            self.built_for = Some(*params);
        }
        self.integrator.set_max_substep(max_substep);
        self.integrator.step(system, p, h)
    }

    /// The integrator's counters.
    pub fn stats(&self) -> IntegratorStats {
        self.integrator.stats()
    }
}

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
fn hermite_first_root(g0: f64, d0: f64, g1: f64, d1: f64) -> f64 {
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

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{DMatrix, Matrix3};

    #[test]
    fn phi_functions_match_block_exponential() {
        let a = Matrix3::new(-4.0e4, 0.0, -4.1e4, 1.0, -0.3, 2.0, 3.6, 0.0, -0.26);
        for h in [1e-5, 1e-3, 0.1] {
            let x = a * h;
            let mut block = DMatrix::<f64>::zeros(12, 12);
            block.view_mut((0, 0), (3, 3)).copy_from(&x);
            for k in 0..3 {
                block
                    .view_mut((3 * k, 3 * k + 3), (3, 3))
                    .copy_from(&Matrix3::identity());
            }
            let e = block.exp();
            let levels = phi_levels(&x, 3);
            for (k, phi_k) in levels[0].iter().enumerate() {
                let reference = e.view((0, 3 * k), (3, 3));
                let err = (phi_k - reference).abs().max();
                assert!(err < 1e-12, "h = {h}, phi_{k}: {err:e}");
            }
            // Level 2 must be phi of x/4, as computed directly.
            let direct = phi_levels(&(x * 0.25), 1);
            for k in 0..4 {
                let err = (levels[2][k] - direct[0][k]).abs().max();
                assert!(err < 1e-13, "h = {h}, level 2 phi_{k}: {err:e}");
            }
            let mut half_block = DMatrix::<f64>::zeros(6, 6);
            half_block.view_mut((0, 0), (3, 3)).copy_from(&(x * 0.5));
            half_block
                .view_mut((0, 3), (3, 3))
                .copy_from(&Matrix3::identity());
            let e_half = half_block.exp();
            for (k, half_k) in levels[1].iter().take(2).enumerate() {
                let err = (half_k - e_half.view((0, 3 * k), (3, 3))).abs().max();
                assert!(err < 1e-12, "h = {h}, half phi_{k}: {err:e}");
            }
        }
    }

    #[test]
    fn hermite_root_of_a_line_and_of_a_cubic() {
        // Line from 1 to -1: root at 1/2.
        assert!((hermite_first_root(1.0, -2.0, -1.0, -2.0) - 0.5).abs() < 1e-12);
        // p(s) = (s - 0.2)(s - 0.5)(s - 0.9) * -1 is >= 0 at 0? p(0) = 0.09 > 0; p(1) < 0.
        let p = |s: f64| -(s - 0.2) * (s - 0.5) * (s - 0.9);
        let dp = |s: f64| -((s - 0.5) * (s - 0.9) + (s - 0.2) * (s - 0.9) + (s - 0.2) * (s - 0.5));
        let root = hermite_first_root(p(0.0), dp(0.0), p(1.0), dp(1.0));
        assert!((root - 0.2).abs() < 1e-12, "{root}");
    }

    /// Scalar relay system: x' = -x + u, u = 1 while x < 0.5 (mode 0), u = 0 after (mode 1).
    struct Relay;

    impl PiecewiseAffineSystem<1, 1> for Relay {
        type Mode = u8;
        const GUARD_AMBIGUITY: f64 = 1e-12;
        fn linear_part(&self, _mode: u8) -> SMatrix<f64, 1, 1> {
            SMatrix::<f64, 1, 1>::new(-1.0)
        }
        fn remainder(&self, mode: u8, _x: &SVector<f64, 1>) -> SVector<f64, 1> {
            SVector::<f64, 1>::new(if mode == 0 { 1.0 } else { 0.0 })
        }
        fn mode_at(&self, x: &SVector<f64, 1>) -> u8 {
            u8::from(x[0] >= 0.5)
        }
        fn guards(&self, mode: u8, x: &SVector<f64, 1>) -> [f64; 1] {
            [if mode == 0 { 0.5 - x[0] } else { f64::INFINITY }]
        }
        fn guard_rates(&self, mode: u8, _x: &SVector<f64, 1>, xdot: &SVector<f64, 1>) -> [f64; 1] {
            [if mode == 0 { -xdot[0] } else { 0.0 }]
        }
        fn mode_after_crossing(&self, _mode: u8, _guard: usize) -> u8 {
            1
        }
    }

    #[test]
    fn switch_inside_a_step_is_located() {
        // x(t) = 1 - e^-t reaches 0.5 at ln 2, then decays: x(1) = 0.5 e^-(1 - ln 2).
        let mut stepper = Etdrk4::<1, u8>::with_max_substep(f64::INFINITY);
        let x = stepper
            .step(&Relay, &SVector::<f64, 1>::new(0.0).into(), 1.0)
            .unwrap()
            .x;
        let exact = 0.5 * (-(1.0 - 2f64.ln())).exp();
        assert!((x[0] - exact).abs() < 1e-9, "{} vs {exact}", x[0]);
        assert_eq!(stepper.stats().switches_located, 1);
    }

    #[test]
    fn cache_is_reused_for_a_fixed_step() {
        let mut stepper = Etdrk4::<1, u8>::default();
        let mut x = SVector::<f64, 1>::new(0.6);
        for _ in 0..10 {
            x = stepper.step(&Relay, &x.into(), 1e-3).unwrap().x;
        }
        assert_eq!(stepper.stats().coefficient_builds, 1);
        assert!((x[0] - 0.6 * (-0.01f64).exp()).abs() < 1e-15);
    }

    #[test]
    fn steps_that_differ_in_their_last_bits_share_the_cache() {
        // h as a master computes it from communication times: (k + 1) h - k h, over
        // 0.15 s (the relay stays in its first mode).
        let h = 1e-3;
        let mut exact = Etdrk4::<1, u8>::default();
        let mut jittered = Etdrk4::<1, u8>::default();
        let (mut x, mut y) = (SVector::<f64, 1>::new(0.6), SVector::<f64, 1>::new(0.6));
        let mut distinct = std::collections::HashSet::new();
        for k in 0..150 {
            let hk = (k + 1) as f64 * h - k as f64 * h;
            distinct.insert(hk.to_bits());
            x = exact.step(&Relay, &x.into(), h).unwrap().x;
            y = jittered.step(&Relay, &y.into(), hk).unwrap().x;
        }
        assert!(distinct.len() > 5, "the steps differ: {}", distinct.len());
        // One entry, or two if a rounding boundary of the key falls among them.
        let builds = jittered.stats().coefficient_builds;
        assert!(builds <= 2, "{builds} coefficient builds");
        assert!((x[0] - y[0]).abs() < 1e-12, "{} vs {}", x[0], y[0]);
        // Steps that really differ get their own entries.
        let mut two = Etdrk4::<1, u8>::default();
        for hk in [h, h * (1.0 + 1e-9), h, h * (1.0 + 1e-9)] {
            two.step(&Relay, &x.into(), hk).unwrap();
        }
        assert_eq!(two.stats().coefficient_builds, 2);
    }

    #[test]
    fn bad_steps_are_refused() {
        let mut stepper = Etdrk4::<1, u8>::default();
        let x = SVector::<f64, 1>::new(0.0).into();
        assert_eq!(
            stepper.step(&Relay, &x, -1.0),
            Err(StepFailure::InvalidStepSize(-1.0))
        );
        assert!(matches!(
            stepper.step(&Relay, &x, f64::NAN),
            Err(StepFailure::InvalidStepSize(_))
        ));
        assert_eq!(
            stepper.step(&Relay, &SVector::<f64, 1>::new(f64::NAN).into(), 1e-3),
            Err(StepFailure::NonFiniteState)
        );
        assert!(!StepFailure::NonFiniteState.to_string().is_empty());
    }
}
