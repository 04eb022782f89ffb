//! The integrators of the model-exchange components between two instants: BDF with error
//! control and root finding (diffsol's, the method family of CVODE), and fixed-step
//! explicit Euler and RK4 for runs that must take the same steps on every machine.
//!
//! An integrator sees the components only as an [`Ode`]: right-hand side, Jacobian
//! action, event indicators and the end of each accepted step. It stops at the stop
//! time, at a sign change of an event indicator (BDF: located by diffsol's root finder
//! to 100 machine epsilons of the step; fixed step: at the end of the step in which it
//! changed), or where a completed step asks for an event.

use crate::interrupt;
use diffsol::{
    BdfState, NalgebraLU, NalgebraMat, NalgebraVec, OdeBuilder, OdeSolverMethod,
    OdeSolverStopReason,
};

type M = NalgebraMat<f64>;
type LS = NalgebraLU<f64>;
/// The BDF solver's history (order, step, differences), carried from one communication
/// interval to the next while nothing changed at the point between them.
pub(super) type Carried = BdfState<NalgebraVec<f64>>;

/// How the model-exchange components are integrated.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Method {
    /// Variable order and step BDF with error control and root finding.
    #[default]
    Bdf,
    /// Forward Euler with a fixed step.
    Euler,
    /// The classical fourth-order Runge-Kutta method with a fixed step.
    Rk4,
}

impl std::str::FromStr for Method {
    type Err = String;
    fn from_str(s: &str) -> Result<Method, String> {
        match s {
            "bdf" => Ok(Method::Bdf),
            "euler" => Ok(Method::Euler),
            "rk4" => Ok(Method::Rk4),
            _ => Err(format!(
                "unknown solver '{}': one of bdf, euler, rk4",
                crate::quote::clip(s)
            )),
        }
    }
}

impl Method {
    pub fn name(self) -> &'static str {
        match self {
            Method::Bdf => "bdf",
            Method::Euler => "euler",
            Method::Rk4 => "rk4",
        }
    }
}

/// The solver settings of a run with model-exchange components.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolverOptions {
    pub method: Method,
    /// Relative tolerance (BDF); default: the system file's (OMSimulator's
    /// `VariableStepSolver relativeTolerance` annotation), else the smallest
    /// DefaultExperiment tolerance of the model-exchange FMUs, else 1e-6.
    pub rtol: Option<f64>,
    /// Absolute tolerance, scaled by each state's nominal (BDF); default: `rtol`.
    pub atol: Option<f64>,
    /// The step of the fixed-step methods; default: the communication step.
    pub fixed_step: Option<f64>,
    /// The most fmi2NewDiscreteStates rounds at one instant, and the most events in a row
    /// at one instant, before the run is stopped as chattering.
    pub max_event_iterations: usize,
}

impl SolverOptions {
    /// Refuses settings no run can use, naming them as the sweep specification and the
    /// Python package do (`rtol`, `atol`, `solver_step`, `event_iterations`; the command
    /// line's parsers refuse them before this).
    pub fn check(&self) -> Result<(), String> {
        for (name, value) in [
            ("rtol", self.rtol),
            ("atol", self.atol),
            ("solver_step", self.fixed_step),
        ] {
            if let Some(v) = value
                && !(v.is_finite() && v > 0.0)
            {
                return Err(format!("{name} = {v} must be a positive number"));
            }
        }
        if self.max_event_iterations == 0 {
            return Err("event_iterations = 0 must be at least 1".into());
        }
        Ok(())
    }
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            method: Method::Bdf,
            rtol: None,
            atol: None,
            fixed_step: None,
            max_event_iterations: 100,
        }
    }
}

/// The integrated system as the integrators see it. Its calls cannot fail: a failing FMU
/// call is recorded by the implementation (then [`Ode::failed`]) and answered with NaN,
/// which ends the integration.
pub(super) trait Ode {
    fn rhs(&self, t: f64, x: &[f64], dx: &mut [f64]);
    /// `jv` = the Jacobian of the right-hand side at (t, x) times `v`.
    fn jacobian_times(&self, t: f64, x: &[f64], v: &[f64], jv: &mut [f64]);
    fn indicators(&self, t: f64, x: &[f64], z: &mut [f64]);
    /// A step to (t, x) was accepted; whether an event is due there.
    fn accepted(&self, t: f64, x: &[f64]) -> bool;
    fn failed(&self) -> bool;
}

/// Why an integration stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Reached {
    Stop,
    /// An event indicator changed sign.
    StateEvent,
    /// A completed step asked for an event.
    StepEvent,
}

/// What the integrators did, for the run's statistics.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct SolverStats {
    pub steps: u64,
    pub rejected_steps: u64,
    pub jacobians: u64,
}

/// One integration from (t, x) towards `stop`, with `nz` event indicators: the time
/// reached and why; `x` holds the state there.
pub(super) struct Integration<'a, O: Ode> {
    pub ode: &'a O,
    pub options: &'a SolverOptions,
    pub rtol: f64,
    /// Per state.
    pub atol: &'a [f64],
    pub nz: usize,
    pub stats: &'a mut SolverStats,
}

impl<O: Ode> Integration<'_, O> {
    pub fn run(
        &mut self,
        t: f64,
        x: &mut [f64],
        stop: f64,
        carried: &mut Option<Carried>,
        fixed_step: f64,
    ) -> Result<(f64, Reached), String> {
        if x.is_empty() {
            *carried = None;
            return self.stateless(t, stop);
        }
        match self.options.method {
            Method::Bdf => self.bdf(t, x, stop, carried),
            method => {
                *carried = None;
                self.fixed(method, t, x, stop, fixed_step)
            }
        }
    }

    fn bdf(
        &mut self,
        t: f64,
        x: &mut [f64],
        stop: f64,
        carried: &mut Option<Carried>,
    ) -> Result<(f64, Reached), String> {
        let n = x.len();
        let x0 = x.to_vec();
        let ode = self.ode;
        // An indicator-free system still gets one root function, never crossing.
        let nz = self.nz.max(1);
        let has_indicators = self.nz > 0;
        let problem = OdeBuilder::<M>::new()
            .t0(t)
            .h0((stop - t).max(f64::MIN_POSITIVE))
            .rtol(self.rtol)
            .atol(self.atol.iter().copied())
            .rhs_implicit(
                |x: &[f64], _p: &[f64], t: f64, dx: &mut [f64]| ode.rhs(t, x, dx),
                |x: &[f64], _p: &[f64], t: f64, v: &[f64], jv: &mut [f64]| {
                    ode.jacobian_times(t, x, v, jv)
                },
            )
            .init(
                move |_p: &[f64], _t: f64, y: &mut [f64]| y.copy_from_slice(&x0),
                n,
            )
            .root(
                |x: &[f64], _p: &[f64], t: f64, z: &mut [f64]| {
                    if has_indicators {
                        ode.indicators(t, x, z);
                        // FMI's domains are z > 0 and z <= 0: a zero is on the negative
                        // side, so an indicator resting at zero (a command held at its
                        // clamp) is no root at every step.
                        for v in z.iter_mut().filter(|v| **v == 0.0) {
                            *v = -f64::MIN_POSITIVE;
                        }
                    } else {
                        z.fill(1.0)
                    }
                },
                nz,
            )
            .build()
            .map_err(|e| format!("the BDF solver cannot be set up: {e}"))?;
        let started = match carried.take() {
            Some(state) => problem.bdf_solver::<LS>(state),
            None => problem.bdf::<LS>(),
        };
        let mut solver = started.map_err(|e| self.failure(t, &e.to_string()))?;
        solver
            .set_stop_time(stop)
            .map_err(|e| self.failure(t, &e.to_string()))?;
        let before = solver.get_statistics().clone();
        let result = loop {
            let t_before = solver.state().t;
            match solver.step() {
                Ok(OdeSolverStopReason::InternalTimestep) => {
                    let state = solver.state();
                    if ode.accepted(state.t, state.y.batch_as_slice(0)) {
                        break Ok((state.t, Reached::StepEvent, false));
                    }
                }
                Ok(OdeSolverStopReason::TstopReached) => {
                    let state = solver.state();
                    let due = ode.accepted(state.t, state.y.batch_as_slice(0));
                    let reached = if due {
                        Reached::StepEvent
                    } else {
                        Reached::Stop
                    };
                    break Ok((stop, reached, !due));
                }
                Ok(OdeSolverStopReason::RootFound(t_root, _)) => {
                    let interpolate = |t: f64| {
                        solver
                            .interpolate(t)
                            .map(|y| y.batch_as_slice(0).to_vec())
                            .map_err(|e| e.to_string())
                    };
                    match self.real_crossing(&interpolate, t_before, t_root) {
                        Ok(true) => break Ok((t_root, Reached::StateEvent, false)),
                        Ok(false) => {}
                        Err(e) => break Err(e),
                    }
                }
                Err(e) => {
                    let at = solver.state().t;
                    break Err(self.failure(at, &e.to_string()));
                }
            }
            if ode.failed() {
                break Err(String::new());
            }
            if interrupt::interrupted() {
                break Err(format!(
                    "interrupted at t = {} s",
                    crate::output::number(t_before)
                ));
            }
        };
        let after = solver.get_statistics().clone();
        self.stats.steps += (after.number_of_steps - before.number_of_steps) as u64;
        self.stats.rejected_steps +=
            (after.number_of_error_test_failures - before.number_of_error_test_failures) as u64;
        self.stats.jacobians +=
            (after.number_of_linear_solver_setups - before.number_of_linear_solver_setups) as u64;
        let (reached_t, reached, keep) = result?;
        if reached == Reached::StateEvent {
            let y = solver
                .interpolate(reached_t)
                .map_err(|e| self.failure(reached_t, &e.to_string()))?;
            x.copy_from_slice(y.batch_as_slice(0));
        } else {
            x.copy_from_slice(solver.state().y.batch_as_slice(0));
        }
        if keep {
            *carried = Some(solver.into_state());
        }
        Ok((reached_t, reached))
    }

    /// Components without states: nothing to integrate, but their indicators may move
    /// with time. A sign change between `t` and `stop` is located by bisection to 100
    /// machine epsilons.
    fn stateless(&mut self, t: f64, stop: f64) -> Result<(f64, Reached), String> {
        let (mut z0, mut z1, mut zm) = (vec![0.0; self.nz], vec![0.0; self.nz], vec![0.0; self.nz]);
        self.ode.indicators(t, &[], &mut z0);
        self.ode.indicators(stop, &[], &mut z1);
        if self.ode.failed() {
            return Err(String::new());
        }
        let changed = |a: &[f64], b: &[f64]| a.iter().zip(b).any(|(a, b)| crossed(*a, *b));
        if !changed(&z0, &z1) {
            let due = self.ode.accepted(stop, &[]);
            let reached = if due {
                Reached::StepEvent
            } else {
                Reached::Stop
            };
            return Ok((stop, reached));
        }
        let (mut lo, mut hi) = (t, stop);
        while hi - lo > 100.0 * f64::EPSILON * hi.abs().max(1.0) {
            let mid = 0.5 * (lo + hi);
            self.ode.indicators(mid, &[], &mut zm);
            if self.ode.failed() {
                return Err(String::new());
            }
            if changed(&z0, &zm) {
                hi = mid;
            } else {
                lo = mid;
                std::mem::swap(&mut z0, &mut zm);
            }
        }
        Ok((hi, Reached::StateEvent))
    }

    /// Whether a root the solver reports between `t_before` (its last step's start) and
    /// `t_root` is a change of domain by FMI's rule ([`crossed`]): an indicator leaving
    /// zero is none (the ball leaving the floor it was put on).
    fn real_crossing(
        &self,
        interpolate: &dyn Fn(f64) -> Result<Vec<f64>, String>,
        t_before: f64,
        t_root: f64,
    ) -> Result<bool, String> {
        let at = |t: f64| interpolate(t).map_err(|e| self.failure(t, &e));
        let (x0, x1) = (at(t_before)?, at(t_root)?);
        let (mut z0, mut z1) = (vec![0.0; self.nz], vec![0.0; self.nz]);
        self.ode.indicators(t_before, &x0, &mut z0);
        self.ode.indicators(t_root, &x1, &mut z1);
        if self.ode.failed() {
            return Err(String::new());
        }
        Ok(z0.iter().zip(&z1).any(|(a, b)| crossed(*a, *b)))
    }

    /// A solver error, or the FMU's (recorded by the [`Ode`]) when one failed first.
    fn failure(&self, t: f64, e: &str) -> String {
        if self.ode.failed() {
            String::new()
        } else {
            format!(
                "the BDF solver failed at t = {} s: {e}",
                crate::output::number(t)
            )
        }
    }

    fn fixed(
        &mut self,
        method: Method,
        mut t: f64,
        x: &mut [f64],
        stop: f64,
        step: f64,
    ) -> Result<(f64, Reached), String> {
        let n = x.len();
        let mut z0 = vec![0.0; self.nz];
        let mut z1 = vec![0.0; self.nz];
        self.ode.indicators(t, x, &mut z0);
        let mut k = vec![vec![0.0; n]; if method == Method::Rk4 { 4 } else { 1 }];
        let mut y = vec![0.0; n];
        while t < stop {
            // The last step of an interval ends on its stop exactly.
            let h = if stop - t <= step * (1.0 + 1e-9) {
                stop - t
            } else {
                step
            };
            self.ode.rhs(t, x, &mut k[0]);
            if method == Method::Rk4 {
                for (stage, c) in [(1, 0.5), (2, 0.5), (3, 1.0)] {
                    for i in 0..n {
                        y[i] = x[i] + c * h * k[stage - 1][i];
                    }
                    let (done, rest) = k.split_at_mut(stage);
                    let _ = done;
                    self.ode.rhs(t + c * h, &y, &mut rest[0]);
                }
                for i in 0..n {
                    x[i] += h / 6.0 * (k[0][i] + 2.0 * k[1][i] + 2.0 * k[2][i] + k[3][i]);
                }
            } else {
                for i in 0..n {
                    x[i] += h * k[0][i];
                }
            }
            t = if h == stop - t { stop } else { t + h };
            self.stats.steps += 1;
            if self.stats.steps.is_multiple_of(4096) && interrupt::interrupted() {
                return Err(format!("interrupted at t = {} s", crate::output::number(t)));
            }
            if self.ode.failed() {
                return Err(String::new());
            }
            let due = self.ode.accepted(t, x);
            self.ode.indicators(t, x, &mut z1);
            if self.ode.failed() {
                return Err(String::new());
            }
            if z0.iter().zip(&z1).any(|(a, b)| crossed(*a, *b)) {
                return Ok((t, Reached::StateEvent));
            }
            if due {
                return Ok((t, Reached::StepEvent));
            }
            std::mem::swap(&mut z0, &mut z1);
        }
        Ok((t, Reached::Stop))
    }
}

/// An event indicator's change of domain from `before` to `after` (FMI 2.0.4 section
/// 3.1: z > 0 and z <= 0), leaving zero excepted: an indicator an event put on zero
/// (the ball put on the floor) moves off it without another event.
pub(super) fn crossed(before: f64, after: f64) -> bool {
    before != 0.0 && (before > 0.0) != (after > 0.0)
}
