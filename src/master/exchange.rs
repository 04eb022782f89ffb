//! The model-exchange components of a system, integrated as one ODE (as OMSimulator's
//! strongly coupled systems are): their continuous states form one vector, and at every
//! evaluation of its right-hand side the plan's Gets and Sets among them run, so their
//! connections act continuously. Co-simulation components step at the communication
//! points around them; their outputs into model-exchange inputs hold over a step, and
//! model-exchange outputs reach them sampled at the points.
//!
//! Events: time events (each FMU's nextEventTime), state events (a sign change of an
//! event indicator, located by the solver), step events (fmi2CompletedIntegratorStep),
//! each followed by the event iteration (fmi2NewDiscreteStates of every member, then the
//! part of the plan among them, until no member asks for another round and no value
//! changed). An event due at a communication point is handled after that point's
//! evaluation, so it sees the co-simulation outputs there; the point is then evaluated
//! again. A jump of the inputs at a point that moves an indicator across zero is an
//! event at that point.

use std::cell::RefCell;
use std::collections::HashSet;
use std::ops::Range;

use anyhow::{Context, Result, anyhow, bail};

use super::evaluation::Evaluation;
use super::solver::{
    Carried, Integration, Method, Ode, Reached, SolverOptions, SolverStats, crossed,
};
use super::{Action, Component, Stopped};
use crate::fmi2::model::Variability;
use crate::fmi2::types::Status;
use crate::importer::description::VarType;
use crate::importer::{Interface, MeInstance};
use crate::output::number as num;
use crate::ssp::System;

/// One model-exchange component: where its states and indicators sit in the group's
/// vectors, and its state and derivative value references.
struct Member {
    component: usize,
    x: Range<usize>,
    z: Range<usize>,
    states: Vec<u32>,
    derivatives: Vec<u32>,
    /// fmi2CompletedIntegratorStep is needed after each step.
    step_call: bool,
}

/// What the model-exchange part of a run did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ExchangeStats {
    pub solver: SolverStats,
    pub rhs_calls: u64,
    pub jacobian_products: u64,
    pub time_events: u64,
    pub state_events: u64,
    pub step_events: u64,
}

/// The statistics in a line, for the command line.
pub fn describe_stats(s: &ExchangeStats) -> String {
    format!(
        "model exchange: {} solver steps ({} rejected), {} right-hand sides, {} Jacobians \
         ({} Jacobian-vector products), {} time, {} state and {} step events",
        s.solver.steps,
        s.solver.rejected_steps,
        s.rhs_calls,
        s.solver.jacobians,
        s.jacobian_products,
        s.time_events,
        s.state_events,
        s.step_events
    )
}

/// How the Jacobian action is computed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JacobianSource {
    /// fmi2GetDirectionalDerivative of each member by its own states: exact where no
    /// continuous output of one member feeds another.
    Directional,
    /// Forward differences of the whole right-hand side.
    Differences,
}

/// What [`Exchange::events_at`] found at a communication point.
pub(super) enum AtPoint {
    Nothing,
    /// An event was handled: the point must be evaluated again.
    Event,
    Stopped(Stopped),
}

pub(super) struct Exchange {
    members: Vec<Member>,
    /// The plan's actions among the members (indices into the plan, in its order).
    inner: Vec<usize>,
    /// The plan's Sets into the members, whose values are compared at each point.
    inputs: Vec<usize>,
    seen: Vec<f64>,
    x: Vec<f64>,
    z: Vec<f64>,
    atol: Vec<f64>,
    rtol: f64,
    fixed_step: f64,
    next_time_event: Option<f64>,
    carried: Option<Carried>,
    pub(super) jacobian: JacobianSource,
    pub(super) options: SolverOptions,
    pub(super) stats: ExchangeStats,
    /// Events in a row at one instant: (instant, count).
    streak: (f64, usize),
}

impl Exchange {
    /// The group of `system`'s model-exchange components, or None when it has none.
    pub(super) fn build(
        system: &System,
        eval: &Evaluation,
        options: SolverOptions,
        step: f64,
    ) -> Result<Option<Exchange>> {
        let is_member = |u: usize| system.components[u].interface == Interface::ModelExchange;
        let on: Vec<usize> = system.model_exchange_components().collect();
        if on.is_empty() {
            return Ok(None);
        }
        if let Some(loops) = &eval.loops
            && let Some(&u) = loops.components.iter().find(|&&u| is_member(u))
        {
            bail!(
                "component '{}' runs through model exchange and is on an algebraic loop: \
                 --loops iterate saves and restores co-simulation states only; use --loops \
                 delay, or run it as co-simulation (implementation=\"CoSimulation\")",
                system.components[u].name
            );
        }
        let (mut members, mut nx, mut nz) = (Vec::new(), 0, 0);
        let mut tolerance: Option<f64> = None;
        for &u in &on {
            let md = system.description(u);
            let states = md.continuous_states.iter();
            let me = md
                .model_exchange
                .as_ref()
                .expect("a member declares <ModelExchange>");
            members.push(Member {
                component: u,
                x: nx..nx + md.continuous_states.len(),
                z: nz..nz + md.number_of_event_indicators,
                states: states
                    .clone()
                    .map(|s| md.variables[s.state].value_reference)
                    .collect(),
                derivatives: states
                    .map(|s| md.variables[s.derivative].value_reference)
                    .collect(),
                step_call: !me.completed_integrator_step_not_needed,
            });
            nx += md.continuous_states.len();
            nz += md.number_of_event_indicators;
            if let Some(t) = md.default_experiment.tolerance.filter(|t| *t > 0.0) {
                tolerance = Some(tolerance.map_or(t, |s| s.min(t)));
            }
        }
        let (inner, inputs, continuous_coupling) = plan_part(system, eval, &is_member);
        let directional = on.iter().all(|&u| {
            let me = system.description(u).model_exchange.as_ref();
            me.is_some_and(|me| me.provides_directional_derivative)
        });
        let rtol = options
            .rtol
            .or(system.desc.relative_tolerance)
            .or(tolerance)
            .unwrap_or(1e-6);
        let fixed_step = options.fixed_step.unwrap_or(step);
        Ok(Some(Exchange {
            seen: vec![f64::NAN; inputs.iter().map(|&i| set_len(&eval.actions[i])).sum()],
            members,
            inner,
            inputs,
            x: vec![0.0; nx],
            z: vec![0.0; nz],
            atol: vec![options.atol.unwrap_or(rtol); nx],
            rtol,
            fixed_step,
            next_time_event: None,
            carried: None,
            jacobian: if directional && !continuous_coupling {
                JacobianSource::Directional
            } else {
                JacobianSource::Differences
            },
            options,
            stats: ExchangeStats::default(),
            streak: (f64::NAN, 0),
        }))
    }

    fn parts(&self) -> (&[Member], &[usize], JacobianSource) {
        (&self.members, &self.inner, self.jacobian)
    }

    /// The group in a line: its size, the solver and its settings.
    pub(super) fn describe(&self) -> String {
        let o = &self.options;
        let solver = match o.method {
            Method::Bdf => format!(
                "bdf, rtol {}, atol {} times each state's nominal, Jacobian by {}",
                num(self.rtol),
                num(o.atol.unwrap_or(self.rtol)),
                match self.jacobian {
                    JacobianSource::Directional => "directional derivatives",
                    JacobianSource::Differences => "differences",
                }
            ),
            m => format!(
                "{} with a fixed step of {} s",
                m.name(),
                num(self.fixed_step)
            ),
        };
        format!(
            "model exchange: {} components, {} states, {} event indicators, integrated \
             together: {solver}",
            self.members.len(),
            self.x.len(),
            self.z.len()
        )
    }

    /// After Initialization Mode (the members are in Event Mode): the initial event
    /// iteration, then the states, nominals and indicators.
    pub(super) fn start(
        &mut self,
        components: &mut [Component],
        eval: &mut Evaluation,
        t0: f64,
    ) -> Result<Option<Stopped>> {
        self.stats = ExchangeStats::default();
        self.streak = (f64::NAN, 0);
        self.carried = None;
        self.seen.fill(f64::NAN);
        let scale = self.options.atol.unwrap_or(self.rtol);
        let stopped = self.iterate_events(components, eval, t0, true)?;
        for m in &self.members {
            let mut nominals = vec![1.0; m.x.len()];
            let u = &mut components[m.component];
            me(u)
                .get_nominals(&mut nominals)
                .with_context(|| at(u, t0))?;
            for (a, n) in self.atol[m.x.clone()].iter_mut().zip(nominals) {
                *a = scale * if n.is_finite() && n > 0.0 { n } else { 1.0 };
            }
        }
        Ok(stopped)
    }

    /// Events at the communication point `t`, after its evaluation: a time event due, or
    /// an indicator the inputs' jump moved across zero.
    pub(super) fn events_at(
        &mut self,
        components: &mut [Component],
        eval: &mut Evaluation,
        t: f64,
    ) -> Result<AtPoint> {
        if self.inputs_changed(eval) {
            self.carried = None;
        }
        let time_event = self.next_time_event.is_some_and(|te| te <= t);
        let mut z = vec![0.0; self.z.len()];
        read_indicators(&self.members, components, t, &mut z)?;
        let state_event = self.z.iter().zip(&z).any(|(a, b)| crossed(*a, *b));
        self.z = z;
        if !(time_event || state_event) {
            return Ok(AtPoint::Nothing);
        }
        if time_event {
            self.stats.time_events += 1;
        } else {
            self.stats.state_events += 1;
        }
        Ok(match self.iterate_events(components, eval, t, false)? {
            Some(stopped) => AtPoint::Stopped(stopped),
            None => AtPoint::Event,
        })
    }

    /// Integrates the members from the communication point `t` to `stop`, handling the
    /// events inside; an event due at `stop` itself waits for [`Exchange::events_at`].
    pub(super) fn advance(
        &mut self,
        components: &mut [Component],
        eval: &mut Evaluation,
        mut t: f64,
        stop: f64,
    ) -> Result<Option<Stopped>> {
        while t < stop {
            let time_event = self.next_time_event.filter(|te| *te < stop);
            if time_event.is_some_and(|te| te <= t) {
                self.stats.time_events += 1;
                if let Some(s) = self.iterate_events(components, eval, t, false)? {
                    return Ok(Some(s));
                }
                continue;
            }
            let target = time_event.unwrap_or(stop);
            let (reached_t, reached, terminated) = self.integrate(components, eval, t, target)?;
            t = reached_t;
            if let Some(u) = terminated {
                return Ok(Some(stop_request(&mut components[u], t)));
            }
            match reached {
                Reached::Stop if t < stop => self.stats.time_events += 1,
                Reached::Stop => break,
                Reached::StateEvent => self.stats.state_events += 1,
                Reached::StepEvent => self.stats.step_events += 1,
            }
            // The members at the event's time and state (the solver's last evaluation
            // may have been elsewhere).
            self.place(components, eval, t)?;
            if let Some(s) = self.iterate_events(components, eval, t, false)? {
                return Ok(Some(s));
            }
        }
        // The members at (stop, x), their part of the plan evaluated, and the indicators
        // there: what the next point's jump is compared with.
        self.place(components, eval, stop)?;
        read_indicators(&self.members, components, stop, &mut self.z)?;
        Ok(None)
    }

    /// The members at (t, self.x), their part of the plan evaluated.
    fn place(&self, components: &mut [Component], eval: &mut Evaluation, t: f64) -> Result<()> {
        let group = Group::new(self.parts(), components, eval);
        group.place_checked(t, &self.x)
    }

    /// One integration from (t, self.x) to `target`: the time reached, why, and the
    /// component that asked to end the run in a completed step, if one did.
    fn integrate(
        &mut self,
        components: &mut [Component],
        eval: &mut Evaluation,
        t: f64,
        target: f64,
    ) -> Result<(f64, Reached, Option<usize>)> {
        // Too short an interval to step (a time event an ulp away): the time moves only.
        if target - t <= 4.0 * f64::EPSILON * t.abs().max(1.0) {
            return Ok((target, Reached::Stop, None));
        }
        let mut x = std::mem::take(&mut self.x);
        let mut solver_stats = self.stats.solver;
        let group = Group::new(
            (&self.members, &self.inner, self.jacobian),
            components,
            eval,
        );
        let result = Integration {
            ode: &group,
            options: &self.options,
            rtol: self.rtol,
            atol: &self.atol,
            nz: self.z.len(),
            stats: &mut solver_stats,
        }
        .run(t, &mut x, target, &mut self.carried, self.fixed_step);
        let world = group.world.into_inner();
        self.stats.solver = solver_stats;
        self.stats.rhs_calls += world.rhs_calls;
        self.stats.jacobian_products += world.jacobian_products;
        self.x = x;
        if let Some(e) = world.error {
            return Err(e);
        }
        let (reached_t, reached) = result.map_err(|e| anyhow!(e))?;
        Ok((reached_t, reached, world.terminated))
    }

    /// The event iteration at `t` (the members already in Event Mode after
    /// Initialization Mode with `in_event_mode`), then Continuous-Time Mode, the new
    /// states, the next time event and the indicators.
    fn iterate_events(
        &mut self,
        components: &mut [Component],
        eval: &mut Evaluation,
        t: f64,
        in_event_mode: bool,
    ) -> Result<Option<Stopped>> {
        let limit = self.options.max_event_iterations.max(1);
        let same_instant = (t - self.streak.0).abs() <= 100.0 * f64::EPSILON * t.abs().max(1.0);
        self.streak = (t, if same_instant { self.streak.1 + 1 } else { 1 });
        if self.streak.1 > limit {
            bail!(
                "the model-exchange components chatter: {} events in a row at t = {} s \
                 (each event's iteration ended, and at once asked for another event)",
                self.streak.1,
                num(t)
            );
        }
        self.carried = None;
        if !in_event_mode {
            for m in &self.members {
                let u = &mut components[m.component];
                me(u).enter_event_mode().with_context(|| at(u, t))?;
            }
        }
        let mut next = vec![None; self.members.len()];
        for round in 1..=limit {
            let mut asking = None;
            for (k, m) in self.members.iter().enumerate() {
                let u = &mut components[m.component];
                let info = me(u).new_discrete_states().with_context(|| at(u, t))?;
                if info.terminate_simulation {
                    return Ok(Some(stop_request(u, t)));
                }
                if info.new_discrete_states_needed {
                    asking.get_or_insert(m.component);
                }
                next[k] = info.next_event_time;
            }
            let sent = eval.evaluate_part(&self.inner, components)?;
            if asking.is_none() && !sent {
                break;
            }
            if round == limit {
                let why = match asking {
                    Some(u) => format!(
                        "component '{}' still asks for another round \
                         (newDiscreteStatesNeeded)",
                        components[u].name
                    ),
                    None => "the values among the components still change".to_string(),
                };
                bail!(
                    "the event iteration at t = {} s did not settle in {limit} rounds of \
                     fmi2NewDiscreteStates: {why}; the FMU chatters",
                    num(t)
                );
            }
        }
        for m in &self.members {
            let u = &mut components[m.component];
            me(u)
                .enter_continuous_time_mode()
                .with_context(|| at(u, t))?;
            if !m.x.is_empty() {
                me(u)
                    .get_continuous_states(&mut self.x[m.x.clone()])
                    .with_context(|| at(u, t))?;
            }
        }
        self.next_time_event = next.into_iter().flatten().reduce(f64::min);
        read_indicators(&self.members, components, t, &mut self.z)?;
        Ok(None)
    }

    /// Whether the plan's Sets into the members sent other values than at the last
    /// point (a jump of the co-simulation outputs); remembers these.
    fn inputs_changed(&mut self, eval: &Evaluation) -> bool {
        let mut changed = false;
        let mut k = 0;
        for &i in &self.inputs {
            if let Action::Set { last, .. } = &eval.actions[i] {
                for v in last {
                    changed |= v.to_bits() != self.seen[k].to_bits();
                    self.seen[k] = *v;
                    k += 1;
                }
            }
        }
        changed
    }
}

/// The part of the plan among the members: the Gets of member outputs that members read
/// and the Sets into members that read them; every Set into a member; and whether a
/// continuous Real output of one member feeds another (then the members' own directional
/// derivatives miss the coupling).
fn plan_part(
    system: &System,
    eval: &Evaluation,
    is_member: &dyn Fn(usize) -> bool,
) -> (Vec<usize>, Vec<usize>, bool) {
    let mut fed = HashSet::new();
    let mut inputs = Vec::new();
    for (i, a) in eval.actions.iter().enumerate() {
        if let Action::Set {
            component, slots, ..
        } = a
            && is_member(*component)
        {
            fed.extend(slots.iter().copied());
            inputs.push(i);
        }
    }
    let (mut inner, mut produced, mut continuous) = (Vec::new(), HashSet::new(), false);
    for (i, a) in eval.actions.iter().enumerate() {
        match a {
            Action::Get {
                component,
                slots,
                vrs,
                kind,
            } if is_member(*component) && slots.iter().any(|s| fed.contains(s)) => {
                inner.push(i);
                produced.extend(slots.iter().copied());
                let md = system.description(*component);
                continuous |= *kind == VarType::Real
                    && vrs.iter().any(|vr| {
                        md.variables.iter().any(|v| {
                            v.value_reference == *vr
                                && v.type_name == VarType::Real
                                && v.variability == Variability::Continuous
                        })
                    });
            }
            Action::Set {
                component, slots, ..
            } if is_member(*component) && slots.iter().any(|s| produced.contains(s)) => {
                inner.push(i);
            }
            _ => {}
        }
    }
    (inner, inputs, continuous)
}

fn set_len(a: &Action) -> usize {
    match a {
        Action::Set { last, .. } => last.len(),
        Action::Get { .. } => 0,
    }
}

fn me(u: &mut Component) -> &mut MeInstance {
    u.instance
        .as_exchange()
        .expect("a member runs through model exchange")
}

fn at(u: &Component, t: f64) -> String {
    format!("component '{}' at t = {} s", u.name, num(t))
}

/// A member's request to end the run, with what it logged.
fn stop_request(u: &mut Component, t: f64) -> Stopped {
    Stopped {
        component: u.name.clone(),
        time: t,
        status: Status::Ok,
        messages: u
            .instance
            .take_messages()
            .into_iter()
            .map(|m| m.message)
            .collect(),
        interface: Interface::ModelExchange,
    }
}

/// The event indicators of the members as they stand, NaN refused by name.
fn read_indicators(
    members: &[Member],
    components: &mut [Component],
    t: f64,
    z: &mut [f64],
) -> Result<()> {
    for m in members.iter().filter(|m| !m.z.is_empty()) {
        let u = &mut components[m.component];
        let part = &mut z[m.z.clone()];
        me(u).get_event_indicators(part).with_context(|| at(u, t))?;
        if let Some(k) = part.iter().position(|v| !v.is_finite()) {
            bail!(
                "{}: event indicator {k} is {}: the FMU cannot say where its events are",
                at(u, t),
                part[k]
            );
        }
    }
    Ok(())
}

/// The members and the plan as an [`Ode`] for one integration.
struct Group<'a> {
    members: &'a [Member],
    inner: &'a [usize],
    jacobian: JacobianSource,
    world: RefCell<World<'a>>,
}

/// What the [`Ode`] calls change: the instances, the plan's slots, what they cost, and
/// the first error.
struct World<'a> {
    components: &'a mut [Component],
    eval: &'a mut Evaluation,
    /// The (t, x) the members hold, so the right-hand side, the indicators and the step's
    /// end at one point set them once.
    placed: Option<(f64, Vec<f64>)>,
    error: Option<anyhow::Error>,
    terminated: Option<usize>,
    rhs_calls: u64,
    jacobian_products: u64,
}

impl<'a> Group<'a> {
    fn new(
        (members, inner, jacobian): (&'a [Member], &'a [usize], JacobianSource),
        components: &'a mut [Component],
        eval: &'a mut Evaluation,
    ) -> Self {
        Group {
            members,
            inner,
            jacobian,
            world: RefCell::new(World {
                components,
                eval,
                placed: None,
                error: None,
                terminated: None,
                rhs_calls: 0,
                jacobian_products: 0,
            }),
        }
    }

    /// The members at (t, x) with their part of the plan evaluated.
    fn place_checked(&self, t: f64, x: &[f64]) -> Result<()> {
        let mut w = self.world.borrow_mut();
        w.place(self.members, self.inner, t, x)
    }

    /// Runs `f` on the world unless an error came first; records its error.
    fn with(&self, f: impl FnOnce(&mut World<'a>) -> Result<()>) -> bool {
        let mut w = self.world.borrow_mut();
        if w.error.is_some() {
            return false;
        }
        if let Err(e) = f(&mut w) {
            w.error = Some(e);
            return false;
        }
        true
    }

    fn derivatives(&self, t: f64, x: &[f64], dx: &mut [f64]) -> bool {
        self.with(|w| {
            w.rhs_calls += 1;
            w.place(self.members, self.inner, t, x)?;
            for m in self.members.iter().filter(|m| !m.x.is_empty()) {
                let u = &mut w.components[m.component];
                let part = &mut dx[m.x.clone()];
                me(u).get_derivatives(part).with_context(|| at(u, t))?;
                if let Some(k) = part.iter().position(|v| !v.is_finite()) {
                    bail!("{}: the derivative of state {k} is {}", at(u, t), part[k]);
                }
            }
            Ok(())
        })
    }
}

impl World<'_> {
    fn place(&mut self, members: &[Member], inner: &[usize], t: f64, x: &[f64]) -> Result<()> {
        if let Some((pt, px)) = &self.placed
            && pt.to_bits() == t.to_bits()
            && px.as_slice() == x
        {
            return Ok(());
        }
        self.placed = None;
        for m in members {
            let u = &mut self.components[m.component];
            me(u).set_time(t).with_context(|| at(u, t))?;
            if !m.x.is_empty() {
                me(u)
                    .set_continuous_states(&x[m.x.clone()])
                    .with_context(|| at(u, t))?;
            }
        }
        self.eval.evaluate_part(inner, self.components)?;
        self.placed = Some((t, x.to_vec()));
        Ok(())
    }
}

impl Ode for Group<'_> {
    fn rhs(&self, t: f64, x: &[f64], dx: &mut [f64]) {
        if !self.derivatives(t, x, dx) {
            dx.fill(f64::NAN);
        }
    }

    fn jacobian_times(&self, t: f64, x: &[f64], v: &[f64], jv: &mut [f64]) {
        self.world.borrow_mut().jacobian_products += 1;
        let done = match self.jacobian {
            JacobianSource::Directional => self.with(|w| {
                w.place(self.members, self.inner, t, x)?;
                for m in self.members.iter().filter(|m| !m.x.is_empty()) {
                    let u = &mut w.components[m.component];
                    me(u)
                        .get_directional_derivative(
                            &m.derivatives,
                            &m.states,
                            &v[m.x.clone()],
                            &mut jv[m.x.clone()],
                        )
                        .with_context(|| at(u, t))?;
                }
                Ok(())
            }),
            JacobianSource::Differences => {
                let scale = v.iter().fold(0.0f64, |a, b| a.max(b.abs()));
                if scale == 0.0 {
                    jv.fill(0.0);
                    return;
                }
                let size = x.iter().fold(1.0f64, |a, b| a.max(b.abs()));
                let sigma = f64::EPSILON.sqrt() * size / scale;
                let mut f0 = vec![0.0; x.len()];
                let shifted: Vec<f64> = x.iter().zip(v).map(|(a, b)| a + sigma * b).collect();
                let ok = self.derivatives(t, x, &mut f0) && self.derivatives(t, &shifted, jv);
                if ok {
                    for (j, f) in jv.iter_mut().zip(&f0) {
                        *j = (*j - f) / sigma;
                    }
                }
                ok
            }
        };
        if !done {
            jv.fill(f64::NAN);
        }
    }

    fn indicators(&self, t: f64, x: &[f64], z: &mut [f64]) {
        let done = self.with(|w| {
            w.place(self.members, self.inner, t, x)?;
            read_indicators(self.members, w.components, t, z)
        });
        if !done {
            z.fill(f64::NAN);
        }
    }

    fn accepted(&self, t: f64, x: &[f64]) -> bool {
        if !self.members.iter().any(|m| m.step_call) {
            return false;
        }
        let mut due = false;
        self.with(|w| {
            w.place(self.members, self.inner, t, x)?;
            for m in self.members.iter().filter(|m| m.step_call) {
                let u = &mut w.components[m.component];
                let end = me(u)
                    .completed_integrator_step(true)
                    .with_context(|| at(u, t))?;
                if end.terminate_simulation {
                    w.terminated = Some(m.component);
                }
                due |= end.enter_event_mode || end.terminate_simulation;
            }
            Ok(())
        });
        due
    }

    fn failed(&self) -> bool {
        self.world.borrow().error.is_some()
    }
}
