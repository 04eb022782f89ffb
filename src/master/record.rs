//! What a run records: the variables (`--record`, else every output), each read by a Get of
//! the plan where one settles it, else by a Get of its own before the row is taken; and
//! the rows handed to the sink.

use std::collections::HashMap;

use anyhow::{Result, anyhow, bail};

use super::batch::{by_type, read_gets};
use super::{Action, Component, RecordGet, plan};
use crate::importer::description::{Causality, VarType};
use crate::output::RowSink;
use crate::ssp::System;
use crate::ssp::system::VarRef;

/// The recorded columns and how each is read.
pub(super) struct Recorder {
    /// The slot of each numeric column, in `names` order.
    slots: Vec<usize>,
    /// Recorded variables no Get of the plan can carry, read before a row is taken.
    gets: Vec<RecordGet>,
    /// The numeric recorded columns after time.
    pub(super) names: Vec<String>,
    /// The text slot of each String column, in `text_names` order.
    text_slots: Vec<usize>,
    /// The recorded String columns, after the numbers.
    pub(super) text_names: Vec<String>,
    /// Every slot of the run, the recorded ones included.
    pub(super) slot_count: usize,
    /// One recorded row (time, then the recorded values), handed to the sink.
    row: Vec<f64>,
    /// One recorded row of Strings, handed to the sink.
    text_row: Vec<String>,
}

impl Recorder {
    /// The recorder of `record` (else every output) over the plan `actions`, whose slots
    /// so far number `slot_count`; a recorded variable the plan reads already takes its
    /// slot (`slot_of`).
    pub(super) fn build(
        system: &System,
        actions: &mut [Action],
        slot_of: &HashMap<VarRef, usize>,
        slot_count: usize,
        record: Option<&Vec<String>>,
    ) -> Result<Recorder> {
        let recorded = match record {
            Some(wanted) => named(system, wanted)?,
            None => every_output(system),
        };
        let mut r = Recorder {
            slots: Vec::with_capacity(recorded.len()),
            gets: Vec::new(),
            names: Vec::with_capacity(recorded.len()),
            text_slots: Vec::new(),
            text_names: Vec::new(),
            slot_count,
            row: Vec::new(),
            text_row: Vec::new(),
        };
        // Variables read by a Get of their own, grouped by component as they come.
        let mut own_gets: Vec<(usize, Vec<u32>, Vec<usize>)> = Vec::new();
        for ((u, vr), name) in recorded {
            let s = r.column(system, (u, vr), name, slot_of);
            if slot_of.contains_key(&(u, vr)) {
                continue;
            }
            // A recorded variable rides on a Get of the plan where one reads its component
            // after every input it depends on is set: no FMI call of its own at each point.
            match plan::settled_get(actions, system.description(u), u, vr) {
                Some(Action::Get { vrs, slots, .. }) => {
                    vrs.push(vr);
                    slots.push(s);
                }
                _ => match own_gets.last_mut() {
                    Some((last, vrs, slots)) if *last == u => {
                        vrs.push(vr);
                        slots.push(s);
                    }
                    _ => own_gets.push((u, vec![vr], vec![s])),
                },
            }
        }
        r.gets = own_gets
            .into_iter()
            .flat_map(|(u, indices, slots)| {
                by_type(system, u, &indices, &slots)
                    .into_iter()
                    .map(move |(kind, vrs, slots, _)| (u, kind, vrs, slots))
            })
            .collect();
        r.row = Vec::with_capacity(r.slots.len() + 1);
        r.text_row = Vec::with_capacity(r.text_names.len());
        Ok(r)
    }

    /// Adds the column of `var` (a String among the text columns) and returns its slot: the
    /// plan's where it reads the variable, else a new one.
    fn column(
        &mut self,
        system: &System,
        var: VarRef,
        name: String,
        slot_of: &HashMap<VarRef, usize>,
    ) -> usize {
        let slot = slot_of.get(&var).copied().unwrap_or_else(|| {
            self.slot_count += 1;
            self.slot_count - 1
        });
        if system.variable(var).type_name == VarType::String {
            self.text_names.push(name);
            self.text_slots.push(slot);
        } else {
            self.names.push(name);
            self.slots.push(slot);
        }
        slot
    }

    /// Reads what no Get of the plan carried, then hands the row at `t` to the sink.
    pub(super) fn sample(
        &mut self,
        t: f64,
        components: &mut [Component],
        batch: &mut [f64],
        slots: &mut [f64],
        texts: &mut [String],
        sink: &mut dyn RowSink,
    ) -> Result<()> {
        read_gets(&self.gets, components, batch, slots, texts)?;
        self.row.clear();
        self.row.push(t);
        self.row.extend(self.slots.iter().map(|&s| slots[s]));
        sink.row(&self.row)?;
        if self.text_slots.is_empty() {
            return Ok(());
        }
        self.text_row.clear();
        self.text_row
            .extend(self.text_slots.iter().map(|&s| texts[s].clone()));
        sink.text_row(&self.text_row)
    }
}

/// The variables `--record` names, in its order.
fn named(system: &System, wanted: &[String]) -> Result<Vec<(VarRef, String)>> {
    let mut recorded = Vec::with_capacity(wanted.len());
    for (k, full) in wanted.iter().enumerate() {
        if wanted[..k].contains(full) {
            bail!("record '{full}' is named twice");
        }
        // The longest component name before a dot: components of nested systems have
        // dotted names, and so may variables.
        let (c, _) = full
            .split_once('.')
            .ok_or_else(|| anyhow!("record '{full}': write component.variable"))?;
        let (u, v) = system
            .split_name(full)
            .ok_or_else(|| anyhow!("record '{full}': no component '{c}'"))?;
        let c = system.components[u].name.as_str();
        let index = system
            .description(u)
            .variables
            .iter()
            .position(|x| x.name == v)
            .ok_or_else(|| anyhow!("record '{full}': component '{c}' has no variable '{v}'"))?;
        recorded.push(((u, index as u32), full.clone()));
    }
    Ok(recorded)
}

/// Every output of every component, in the system's order.
fn every_output(system: &System) -> Vec<(VarRef, String)> {
    let mut recorded = Vec::new();
    for (u, component) in system.components.iter().enumerate() {
        let outputs = system
            .description(u)
            .variables
            .iter()
            .enumerate()
            .filter(|(_, v)| v.causality == Causality::Output);
        for (i, v) in outputs {
            recorded.push(((u, i as u32), format!("{}.{}", component.name, v.name)));
        }
    }
    recorded
}
