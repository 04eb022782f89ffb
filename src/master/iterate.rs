//! `--loops iterate`: algebraic loops solved by fixed-point iteration at each communication
//! point.
//!
//! The scheme: the plan orders the loop as `--loops delay` does, with the connections
//! inside each loop left out of the order (cut); a cut connection's Set reads its output's
//! live slot, so within a pass it takes the value read earlier in the same pass where the
//! order has one, else the previous pass's (Gauss-Seidel on the loop's inputs). A pass is
//! the whole plan; passes repeat until every loop variable (the outputs of the cut
//! connections) changes by at most `tolerance * (1 + |value|)` from the pass before (the
//! first pass is compared with the values the inputs started from). Before the first pass
//! each FMU on a loop saves its state (fmi2GetFMUstate), and every further pass starts by
//! restoring it (fmi2SetFMUstate), so a pass sees each FMU as the step left it and the
//! inputs of an abandoned pass leave no trace (in FMUs that act on a Set). The loop lies
//! within one instant (a cycle of declared feedthrough), so the DoStep after the point is
//! taken once, from the converged inputs: no step is redone. The same iteration runs in
//! Initialization Mode, before the first point.

use std::collections::HashMap;

use anyhow::{Context, Result, bail};

use super::{Action, Simulation, plan};
use crate::importer::FmuState;
use crate::importer::description::VarType;
use crate::output::number as num;
use crate::ssp::System;

/// The settings of the iteration: how close successive passes must be, and how many passes
/// a communication point may take.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Iterate {
    /// Relative and absolute: a change of at most `tolerance * (1 + |value|)` is settled.
    pub tolerance: f64,
    pub max_iterations: usize,
}

impl Default for Iterate {
    fn default() -> Self {
        Iterate {
            tolerance: 1e-10,
            max_iterations: 50,
        }
    }
}

/// The loops of a system and what the iteration keeps between passes.
pub(super) struct LoopSolver {
    settings: Iterate,
    /// The loop variables: the slot of each cut connection's output, and whether it is a
    /// String (compared as text).
    vars: Vec<(usize, bool)>,
    pub(super) names: Vec<String>,
    previous: Vec<f64>,
    previous_text: Vec<String>,
    /// The components on the loops and their saved states.
    pub(super) components: Vec<usize>,
    states: Vec<Option<FmuState>>,
}

impl LoopSolver {
    /// The solver of the loops whose connections `cut` left out of the order; refused when
    /// an FMU on a loop cannot get and set its state.
    pub(super) fn new(
        settings: Iterate,
        system: &System,
        cut: &plan::Delayed,
        slot_of: &HashMap<(usize, u32), usize>,
    ) -> Result<LoopSolver> {
        let mut on: Vec<usize> = cut.iter().map(|(_, to)| to.0).collect();
        on.sort();
        on.dedup();
        let mut outputs: Vec<(usize, u32)> = cut.iter().map(|(from, _)| *from).collect();
        outputs.sort();
        outputs.dedup();
        let names: Vec<String> = outputs.iter().map(|&v| system.name_of(v)).collect();
        for &u in &on {
            let c = &system.components[u];
            if !system.description(u).can_get_and_set_fmu_state {
                bail!(
                    "--loops iterate: component '{}' is on the algebraic loop through {}, but its \
                     FMU cannot get and set its state (canGetAndSetFMUstate is not true), which \
                     the iteration needs to repeat a communication point: use --loops delay",
                    c.name,
                    names.join(", ")
                );
            }
        }
        let vars: Vec<(usize, bool)> = outputs
            .iter()
            .map(|&(u, i)| {
                let var = system.variable((u, i));
                (slot_of[&(u, i)], var.type_name == VarType::String)
            })
            .collect();
        Ok(LoopSolver {
            settings,
            previous: vec![0.0; vars.len()],
            previous_text: vec![String::new(); vars.len()],
            vars,
            names,
            states: on.iter().map(|_| None).collect(),
            components: on,
        })
    }
}

impl Simulation {
    /// One communication point: the plan once, or with loops to iterate, passes of it until
    /// the loop variables settle (see the module's documentation).
    pub(super) fn settle(&mut self, t: f64) -> Result<()> {
        let Some(mut solver) = self.eval.loops.take() else {
            return self.eval.evaluate(&mut self.components);
        };
        let result = self.iterate(&mut solver, t);
        self.eval.loops = Some(solver);
        result
    }

    fn iterate(&mut self, solver: &mut LoopSolver, t: f64) -> Result<()> {
        for (state, &u) in solver.states.iter_mut().zip(&solver.components) {
            let c = &mut self.components[u];
            let saved = c.instance.get_state(state.take()).with_context(|| {
                format!("component '{}': saving its state (--loops iterate)", c.name)
            })?;
            *state = Some(saved);
        }
        for (k, &(s, text)) in solver.vars.iter().enumerate() {
            solver.previous[k] = self.eval.slots[s];
            if text {
                solver.previous_text[k].clone_from(&self.eval.texts[s]);
            }
        }
        let Iterate {
            tolerance,
            max_iterations,
        } = solver.settings;
        let mut worst = (f64::NAN, 0);
        for pass in 0..max_iterations.max(1) {
            if pass > 0 {
                self.restore_loop_states(solver)?;
            }
            self.eval.evaluate(&mut self.components)?;
            let mut settled = true;
            worst = (0.0, 0);
            for (k, &(s, text)) in solver.vars.iter().enumerate() {
                let change = if text {
                    let same = self.eval.texts[s] == solver.previous_text[k];
                    solver.previous_text[k].clone_from(&self.eval.texts[s]);
                    if same { 0.0 } else { f64::INFINITY }
                } else {
                    let (new, old) = (self.eval.slots[s], solver.previous[k]);
                    solver.previous[k] = new;
                    let change = (new - old).abs();
                    // A NaN is never settled.
                    let within = change <= tolerance * (1.0 + new.abs());
                    settled &= within;
                    change
                };
                if text && change > 0.0 {
                    settled = false;
                }
                if change > worst.0 || change.is_nan() {
                    worst = (change, k);
                }
            }
            if settled {
                return Ok(());
            }
        }
        bail!(
            "--loops iterate: the algebraic loop through {} did not converge at t = {} s in {} \
             iterations: the last change was {} (of {}), above the tolerance {} (relative and \
             absolute); raise --loop-iterations or --loop-tolerance, or use --loops delay",
            solver.names.join(", "),
            num(t),
            max_iterations,
            num(worst.0),
            solver.names[worst.1],
            num(tolerance)
        )
    }

    /// Every FMU on a loop back to the state saved before the first pass, and every Set of
    /// theirs to be sent again (the restored FMUs have the inputs of the saved state).
    fn restore_loop_states(&mut self, solver: &LoopSolver) -> Result<()> {
        for (state, &u) in solver.states.iter().zip(&solver.components) {
            let c = &mut self.components[u];
            let state = state.as_ref().expect("saved before the first pass");
            c.instance.set_state(state).with_context(|| {
                format!(
                    "component '{}': restoring its state (--loops iterate)",
                    c.name
                )
            })?;
        }
        // The restored FMUs have the inputs of the saved state: send every Set again.
        for action in &mut self.eval.actions {
            if let Action::Set {
                component,
                last,
                last_text,
                ..
            } = action
                && solver.components.contains(component)
            {
                last.fill(f64::NAN);
                last_text.fill(None);
            }
        }
        Ok(())
    }

    /// Frees the states the iteration saved.
    pub(super) fn free_loop_states(&mut self) {
        if let Some(solver) = &mut self.eval.loops {
            for (state, &u) in solver.states.iter_mut().zip(&solver.components) {
                if let Some(s) = state.take() {
                    // A state that cannot be freed is the FMU's to reclaim with its instance.
                    let _ = self.components[u].instance.free_state(s);
                }
            }
        }
    }
}
