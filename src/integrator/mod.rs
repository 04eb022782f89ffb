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

mod step;
#[cfg(test)]
mod tests;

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
