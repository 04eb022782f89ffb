//! One evaluation of a communication point: the plan's typed Get and Set batches over the
//! value slots (one per connected output, delayed copy and recorded variable), built from a
//! system's connections, and run at every point.

use std::collections::{HashMap, HashSet};

use anyhow::{Context, Result};

use super::batch::*;
use super::iterate::LoopSolver;
use super::record::Recorder;
use super::{Action, Component, Options, RecordGet, plan};
use crate::importer::description::VarType;
use crate::ssp::System;
use crate::ssp::system::VarRef;

/// A system's connections as maps on variables.
pub(super) struct Wiring {
    /// The output that drives each connected input.
    pub(super) source_of: HashMap<VarRef, VarRef>,
    /// The end of each connection whose value is not the start's: end = factor * start +
    /// offset.
    pub(super) scale_of: HashMap<VarRef, (f64, f64)>,
    pub(super) map_of: MapOf,
    /// The connected outputs, in the order of the connections.
    pub(super) outputs: Vec<VarRef>,
}

impl Wiring {
    fn of(system: &System) -> Wiring {
        let mut wiring = Wiring {
            source_of: HashMap::new(),
            scale_of: HashMap::new(),
            map_of: HashMap::new(),
            outputs: Vec::new(),
        };
        let mut seen = HashSet::new();
        for c in &system.connections {
            wiring.source_of.insert(c.to, c.from);
            if let Some(scale) = c.scale {
                wiring.scale_of.insert(c.to, scale);
            }
            if let Some(map) = &c.map {
                wiring.map_of.insert(c.to, map.clone());
            }
            if seen.insert(c.from) {
                wiring.outputs.push(c.from);
            }
        }
        wiring
    }
}

/// The slots of the delayed connections (`--loops delay`): each reads a slot of its own,
/// filled by a Get of its output at the start of each evaluation, before any Set of that
/// point (the output as the last step, or Initialization Mode, left it).
struct DelaySlots {
    outputs: Vec<VarRef>,
    slot: HashMap<VarRef, usize>,
    inputs: HashSet<VarRef>,
}

impl DelaySlots {
    fn of(delayed: &plan::Delayed, first_slot: usize) -> DelaySlots {
        let mut outputs: Vec<VarRef> = Vec::new();
        for (from, _) in delayed {
            if !outputs.contains(from) {
                outputs.push(*from);
            }
        }
        let slot = outputs
            .iter()
            .enumerate()
            .map(|(i, o)| (*o, first_slot + i))
            .collect();
        DelaySlots {
            outputs,
            slot,
            inputs: delayed.iter().map(|(_, to)| *to).collect(),
        }
    }
}

/// The plan of a communication point and the values it moves.
pub(super) struct Evaluation {
    pub(super) actions: Vec<Action>,
    pub(super) slots: Vec<f64>,
    /// The text slots of String values, indexed like `slots` (a String's numeric slot is
    /// unused), so the numeric path carries no text.
    pub(super) texts: Vec<String>,
    /// Scratch space for one Get or Set batch, so a communication point allocates nothing.
    pub(super) batch: Vec<f64>,
    /// The Gets of the delayed connections' outputs into their delayed slots, run at the
    /// start of the first evaluation of each point (not part of `actions`: between the points the
    /// model-exchange part of the plan leaves a delayed connection as it was).
    delay_gets: Vec<Action>,
    /// Whether the next evaluation reads the delayed outputs: once per communication point
    /// (the first evaluation after a step, or at the start), so a point evaluated again
    /// (Initialization Mode, then the start point; an event) does not feed the delayed
    /// inputs it has just set back through the FMUs a second time.
    delays_due: bool,
    /// Set by the master while the FMUs are in Initialization Mode: the delayed
    /// connections' Sets wait for the outputs Initialization Mode leaves, so their inputs
    /// keep their bound or start values there (libcosim transfers nothing before
    /// fmi2ExitInitializationMode either).
    pub(super) initializing: bool,
    /// Which actions are Sets that read a delayed slot.
    reads_delayed: Vec<bool>,
    /// Reads of the iterated outputs in Initialization Mode, before the first evaluation.
    pub(super) seed_gets: Vec<RecordGet>,
    /// The outputs whose connections are delayed (`delay_loops`).
    pub(super) delayed: Vec<String>,
    /// The loops solved by iteration (`iterate_loops`).
    pub(super) loops: Option<LoopSolver>,
}

impl Evaluation {
    /// The plan of `system` with its value slots, and what is recorded (riding on the
    /// plan's Gets where it can).
    pub(super) fn build(system: &System, options: &Options) -> Result<(Evaluation, Recorder)> {
        let wiring = Wiring::of(system);
        let iterate = options.iterate_loops;
        let (order, cut) = plan::plan(system, &wiring, options.delay_loops || iterate.is_some())?;
        let slot_of: HashMap<VarRef, usize> = wiring
            .outputs
            .iter()
            .enumerate()
            .map(|(i, o)| (*o, i))
            .collect();
        // Iterated loops keep their connections on the live slots (see iterate.rs).
        let no_delays = Vec::new();
        let delays = DelaySlots::of(
            if iterate.is_some() { &no_delays } else { &cut },
            wiring.outputs.len(),
        );
        let mut actions = with_slots(order, &wiring, &slot_of, &delays);
        let mut seed_gets = Vec::new();
        let (delayed, delay_gets) = delayed_gets(system, &delays);
        let loops = match iterate {
            // Without loops there is nothing to iterate: one pass, as without the option.
            Some(settings) if !cut.is_empty() => {
                seed_iterated(system, &cut, &slot_of, &mut seed_gets);
                Some(LoopSolver::new(settings, system, &cut, &slot_of)?)
            }
            _ => None,
        };
        let slot_count = wiring.outputs.len() + delays.outputs.len();
        let delayed_slots = wiring.outputs.len()..slot_count;
        let recorder = Recorder::build(
            system,
            &mut actions,
            &slot_of,
            slot_count,
            options.record.as_ref(),
        )?;
        // From variable indices to batches of value references of one type each.
        let actions: Vec<Action> = actions
            .into_iter()
            .flat_map(|a| typed(system, a, &wiring.map_of))
            .collect();
        let reads_delayed = actions
            .iter()
            .map(|a| match a {
                Action::Set { slots, .. } => slots.iter().any(|s| delayed_slots.contains(s)),
                _ => false,
            })
            .collect();
        let slot_count = recorder.slot_count;
        let eval = Evaluation {
            actions,
            slots: vec![0.0; slot_count],
            texts: vec![String::new(); slot_count],
            batch: vec![0.0; slot_count + wiring.source_of.len()],
            delay_gets,
            delays_due: true,
            initializing: false,
            reads_delayed,
            seed_gets,
            delayed,
            loops,
        };
        Ok((eval, recorder))
    }

    /// Runs the plan once: the Gets of the delayed outputs (at the first evaluation of a
    /// point, and not in Initialization Mode, where the delayed Sets wait too), then every
    /// Get and every Set whose values changed.
    pub(super) fn evaluate(&mut self, components: &mut [Component]) -> Result<()> {
        let initializing = self.initializing;
        let delayed: &mut [Action] = if self.delays_due && !initializing {
            self.delays_due = false;
            &mut self.delay_gets
        } else {
            &mut []
        };
        let plan = self
            .actions
            .iter_mut()
            .zip(&self.reads_delayed)
            .filter(|(_, reads)| !(initializing && **reads))
            .map(|(action, _)| action);
        for action in delayed.iter_mut().chain(plan) {
            run_action(
                action,
                components,
                &mut self.batch,
                &mut self.slots,
                &mut self.texts,
            )?;
        }
        Ok(())
    }

    /// Runs the actions `which` (indices into the plan, in its order), without the
    /// delayed Gets: the model-exchange components' part of the plan between the
    /// communication points. Whether any Set sent a changed value.
    pub(super) fn evaluate_part(
        &mut self,
        which: &[usize],
        components: &mut [Component],
    ) -> Result<bool> {
        let mut sent = false;
        for &i in which {
            sent |= run_action(
                &mut self.actions[i],
                components,
                &mut self.batch,
                &mut self.slots,
                &mut self.texts,
            )?;
        }
        Ok(sent)
    }

    /// Forgets what was sent and read: nothing of the previous run may decide what the
    /// next one sends or reads.
    /// The components stepped: the next evaluation is of a new point.
    #[inline]
    pub(super) fn stepped(&mut self) {
        self.delays_due = true;
    }

    pub(super) fn clear(&mut self) {
        self.delays_due = true;
        for action in &mut self.actions {
            if let Action::Set {
                last, last_text, ..
            } = action
            {
                last.fill(f64::NAN);
                last_text.fill(None);
            }
        }
        self.slots.fill(0.0);
        self.texts.fill(String::new());
    }

    /// The evaluation order as text: `get robot[x, y]`, `set nav[x]`, ...
    pub(super) fn text(&self, system: &System) -> Vec<String> {
        let names = |u: usize, kind: VarType, vrs: &[u32]| {
            let md = system.description(u);
            vrs.iter()
                .map(|vr| {
                    md.variables
                        .iter()
                        .find(|v| v.value_reference == *vr && v.type_name == kind)
                        .map(|v| v.name.clone())
                        .unwrap_or_default()
                })
                .collect::<Vec<_>>()
                .join(", ")
        };
        self.delay_gets
            .iter()
            .chain(&self.actions)
            .map(|a| {
                let (what, component, kind, vrs) = match a {
                    Action::Get {
                        component,
                        kind,
                        vrs,
                        ..
                    } => ("get", component, kind, vrs),
                    Action::Set {
                        component,
                        kind,
                        vrs,
                        ..
                    } => ("set", component, kind, vrs),
                };
                let name = &system.components[*component].name;
                format!("{what} {name}[{}]", names(*component, *kind, vrs))
            })
            .collect()
    }
}

/// One action of the plan: a Get, or a Set whose values changed; whether it sent any.
#[inline(always)]
fn run_action(
    action: &mut Action,
    components: &mut [Component],
    batch: &mut [f64],
    slots: &mut [f64],
    texts: &mut [String],
) -> Result<bool> {
    match action {
        Action::Get {
            kind,
            component,
            vrs,
            slots: targets,
        } => {
            read_into_slots(
                &mut components[*component],
                *kind,
                vrs,
                targets,
                batch,
                slots,
                texts,
            )?;
            Ok(false)
        }
        Action::Set {
            kind,
            component,
            vrs,
            slots: sources,
            last,
            scale,
            maps,
            last_text,
        } => {
            if !fill_set(last, sources, scale.as_deref(), slots) {
                // A String batch (no numbers, so never changed): write_texts sends what
                // changed.
                if !last_text.is_empty() {
                    let u = &mut components[*component];
                    return write_texts(u, vrs, sources, texts, last_text);
                }
                return Ok(false);
            }
            let u = &mut components[*component];
            if *kind != VarType::Real {
                write_discrete(u, *kind, vrs, last, maps)?;
                return Ok(true);
            }
            u.instance
                .set_real(vrs, last)
                .with_context(|| format!("component '{}'", u.name))?;
            Ok(true)
        }
    }
}

/// The values of a Set batch from the slots (through its scales), into `last`; whether
/// any differs from what was sent last.
#[inline]
fn fill_set(
    last: &mut [f64],
    slots: &[usize],
    scale: Option<&[(f64, f64)]>,
    values: &[f64],
) -> bool {
    let mut changed = false;
    match scale {
        None => {
            for (l, s) in last.iter_mut().zip(slots.iter()) {
                let v = values[*s];
                changed |= v.to_bits() != l.to_bits();
                *l = v;
            }
        }
        Some(scale) => {
            for ((l, s), (f, o)) in last.iter_mut().zip(slots.iter()).zip(scale) {
                let v = *f * values[*s] + *o;
                changed |= v.to_bits() != l.to_bits();
                *l = v;
            }
        }
    }
    changed
}

/// The plan's actions with their value slots: a Get reads into its outputs' slots, a Set
/// from its sources' (or their delayed copies'), with the connections' scales.
fn with_slots(
    order: Vec<Action>,
    wiring: &Wiring,
    slot_of: &HashMap<VarRef, usize>,
    delays: &DelaySlots,
) -> Vec<Action> {
    let source_slot = |to: VarRef| {
        let from = wiring.source_of[&to];
        if delays.inputs.contains(&to) {
            delays.slot[&from]
        } else {
            slot_of[&from]
        }
    };
    order
        .into_iter()
        .map(|a| match a {
            Action::Get {
                kind,
                component,
                vrs,
                ..
            } => {
                let slots = vrs.iter().map(|vr| slot_of[&(component, *vr)]).collect();
                Action::Get {
                    kind,
                    component,
                    vrs,
                    slots,
                }
            }
            Action::Set {
                kind,
                component,
                vrs,
                ..
            } => {
                let slots = vrs.iter().map(|vr| source_slot((component, *vr))).collect();
                let scale: Vec<(f64, f64)> = vrs
                    .iter()
                    .map(|vr| {
                        let to = (component, *vr);
                        wiring.scale_of.get(&to).copied().unwrap_or((1.0, 0.0))
                    })
                    .collect();
                let scale = scale.iter().any(|s| *s != (1.0, 0.0)).then_some(scale);
                Action::Set {
                    kind,
                    component,
                    last: vec![f64::NAN; vrs.len()],
                    vrs,
                    slots,
                    scale,
                    maps: Vec::new(),
                    last_text: Vec::new(),
                }
            }
        })
        .collect()
}

/// The delayed outputs' names, and their Gets into the delayed slots. Read at the start
/// of every evaluation, before the point's Sets, a delayed input takes its output as the
/// FMU was left by the step to this point (in Initialization Mode, as the FMU was entered;
/// at the start time, as Initialization Mode left it): its state at this point, with the
/// inputs of the point before. This is the Jacobi exchange of libcosim's fixed-step
/// algorithm; an output without feedthrough is then not delayed at all.
fn delayed_gets(system: &System, delays: &DelaySlots) -> (Vec<String>, Vec<Action>) {
    let names = delays.outputs.iter().map(|o| system.name_of(*o)).collect();
    // One batch per component and type, in the components' order.
    let mut of: Vec<(usize, Vec<u32>, Vec<usize>)> = Vec::new();
    for &(u, index) in &delays.outputs {
        let slot = delays.slot[&(u, index)];
        match of.iter_mut().find(|(v, _, _)| *v == u) {
            Some((_, indices, slots)) => {
                indices.push(index);
                slots.push(slot);
            }
            None => of.push((u, vec![index], vec![slot])),
        }
    }
    of.sort_by_key(|(u, _, _)| *u);
    let gets = of
        .into_iter()
        .flat_map(|(u, indices, slots)| {
            by_type(system, u, &indices, &slots)
                .into_iter()
                .map(move |(kind, vrs, slots, _)| Action::Get {
                    kind,
                    component: u,
                    vrs,
                    slots,
                })
        })
        .collect();
    (names, gets)
}

/// The outputs of iterated loops are read once in Initialization Mode too: the first pass
/// starts from the FMUs' initial outputs.
fn seed_iterated(
    system: &System,
    cut: &plan::Delayed,
    slot_of: &HashMap<VarRef, usize>,
    seed_gets: &mut Vec<RecordGet>,
) {
    let mut from: Vec<VarRef> = cut.iter().map(|(f, _)| *f).collect();
    from.sort();
    from.dedup();
    for (u, index) in from {
        let slot = slot_of[&(u, index)];
        for (kind, vrs, slots, _) in by_type(system, u, &[index], &[slot]) {
            seed_gets.push((u, kind, vrs, slots));
        }
    }
}
