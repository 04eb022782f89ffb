//! The Get and Set batches of a communication point: values of each FMI type into and
//! out of the value slots, one call per component and type.

use std::collections::HashMap;

use anyhow::{Context, Result};

use super::{Action, Component, RecordGet};
use crate::importer::description::VarType;
use crate::ssp::System;

/// The Get batches of `gets` (a run's initial reads or its recorded reads), in order.
#[inline]
pub(super) fn read_gets(
    gets: &[RecordGet],
    components: &mut [Component],
    batch: &mut [f64],
    slots: &mut [f64],
    texts: &mut [String],
) -> Result<()> {
    for (component, kind, vrs, targets) in gets {
        read_into_slots(
            &mut components[*component],
            *kind,
            vrs,
            targets,
            batch,
            slots,
            texts,
        )?;
    }
    Ok(())
}

/// One Get batch: the values `vrs` of type `kind` of `component` into the value slots
/// `targets` (Integers and Booleans as numbers, Strings into the text slots), through the
/// scratch spaces.
#[inline]
pub(super) fn read_into_slots(
    component: &mut Component,
    kind: VarType,
    vrs: &[u32],
    targets: &[usize],
    batch: &mut [f64],
    slots: &mut [f64],
    texts: &mut [String],
) -> Result<()> {
    if kind != VarType::Real {
        if kind == VarType::String {
            return read_texts(component, vrs, targets, texts);
        }
        return read_discrete(component, kind, vrs, targets, slots);
    }
    let batch = &mut batch[..vrs.len()];
    component
        .instance
        .get_real_into(vrs, batch)
        .with_context(|| format!("component '{}'", component.name))?;
    for (&s, &v) in targets.iter().zip(batch.iter()) {
        slots[s] = v;
    }
    Ok(())
}

/// The Integer or Boolean case of [`read_into_slots`], off the Real path.
#[cold]
#[inline(never)]
pub(super) fn read_discrete(
    component: &mut Component,
    kind: VarType,
    vrs: &[u32],
    targets: &[usize],
    slots: &mut [f64],
) -> Result<()> {
    let mut ints = vec![0; vrs.len()];
    let got = match kind {
        VarType::Integer => component.instance.get_integer_into(vrs, &mut ints),
        _ => component.instance.get_boolean_into(vrs, &mut ints),
    };
    got.with_context(|| format!("component '{}'", component.name))?;
    for (&s, &v) in targets.iter().zip(ints.iter()) {
        slots[s] = if kind == VarType::Boolean {
            f64::from(u8::from(v != 0))
        } else {
            f64::from(v)
        };
    }
    Ok(())
}

/// The String case of [`read_into_slots`]: fmi2GetString into the text slots.
#[cold]
#[inline(never)]
fn read_texts(
    component: &mut Component,
    vrs: &[u32],
    targets: &[usize],
    texts: &mut [String],
) -> Result<()> {
    let got = component
        .instance
        .get_string(vrs)
        .with_context(|| format!("component '{}'", component.name))?;
    for (&s, v) in targets.iter().zip(got) {
        texts[s] = v;
    }
    Ok(())
}

/// A String Set: the text slots into `vrs` when any differs from what was sent last.
#[cold]
#[inline(never)]
pub(super) fn write_texts(
    component: &mut Component,
    vrs: &[u32],
    slots: &[usize],
    texts: &[String],
    last: &mut [Option<String>],
) -> Result<bool> {
    let changed = slots
        .iter()
        .zip(last.iter())
        .any(|(&s, l)| l.as_deref() != Some(texts[s].as_str()));
    if !changed {
        return Ok(false);
    }
    let values: Vec<&str> = slots.iter().map(|&s| texts[s].as_str()).collect();
    component
        .instance
        .set_string(vrs, &values)
        .with_context(|| format!("component '{}'", component.name))?;
    for (&s, l) in slots.iter().zip(last.iter_mut()) {
        *l = Some(texts[s].clone());
    }
    Ok(true)
}

/// The mapping entries of the non-Real connections, by their end (component, index).
pub(super) type MapOf = HashMap<(usize, u32), Vec<(f64, f64)>>;

/// The Integer or Boolean case of a Set, off the Real path: each value through its
/// connection's mapping first.
#[cold]
#[inline(never)]
pub(super) fn write_discrete(
    component: &mut Component,
    kind: VarType,
    vrs: &[u32],
    values: &[f64],
    maps: &[Vec<(f64, f64)>],
) -> Result<()> {
    let ints: Vec<i32> = values
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let mapped = maps
                .get(i)
                .and_then(|m| m.iter().find(|(from, _)| from == v))
                .map_or(*v, |(_, to)| *to);
            mapped as i32
        })
        .collect();
    let set = if kind == VarType::Integer {
        component.instance.set_integer(vrs, &ints)
    } else {
        component.instance.set_boolean_raw(vrs, &ints)
    };
    set.with_context(|| format!("component '{}'", component.name))?;
    Ok(())
}

/// Splits variable indices (with their slots, and their scales for a Set) into batches of
/// one type each, Real first: (type, value references, slots, scales).
pub(super) type Batch = (VarType, Vec<u32>, Vec<usize>, Vec<(f64, f64)>);

pub(super) fn by_type(system: &System, u: usize, indices: &[u32], slots: &[usize]) -> Vec<Batch> {
    let vars = &system.description(u).variables;
    [
        VarType::Real,
        VarType::Integer,
        VarType::Boolean,
        VarType::String,
    ]
    .into_iter()
    .filter_map(|kind| {
        let (mut vrs, mut ss) = (Vec::new(), Vec::new());
        for (&i, &s) in indices.iter().zip(slots) {
            if vars[i as usize].type_name == kind {
                vrs.push(vars[i as usize].value_reference);
                ss.push(s);
            }
        }
        (!vrs.is_empty()).then_some((kind, vrs, ss, Vec::new()))
    })
    .collect()
}

/// An action of the plan on variable indices as actions on value references, one per type.
pub(super) fn typed(system: &System, action: Action, map_of: &MapOf) -> Vec<Action> {
    match action {
        Action::Get {
            component,
            vrs,
            slots,
            ..
        } => by_type(system, component, &vrs, &slots)
            .into_iter()
            .map(|(kind, vrs, slots, _)| Action::Get {
                kind,
                component,
                vrs,
                slots,
            })
            .collect(),
        Action::Set {
            component,
            vrs,
            slots,
            scale,
            ..
        } => {
            let vars = &system.description(component).variables;
            by_type(system, component, &vrs, &slots)
                .into_iter()
                .map(|(kind, typed_vrs, slots, _)| {
                    // Only Real connections convert; their scales in the batch's order.
                    let scale = scale.as_ref().filter(|_| kind == VarType::Real).map(|sc| {
                        vrs.iter()
                            .zip(sc)
                            .filter(|(i, _)| vars[**i as usize].type_name == VarType::Real)
                            .map(|(_, s)| *s)
                            .collect()
                    });
                    let maps = if kind == VarType::Real {
                        Vec::new()
                    } else {
                        vrs.iter()
                            .filter(|i| vars[**i as usize].type_name == kind)
                            .map(|i| map_of.get(&(component, *i)).cloned().unwrap_or_default())
                            .collect()
                    };
                    Action::Set {
                        kind,
                        component,
                        // A String batch has no numbers: evaluate tells it by its empty
                        // `last`, off the path of the numeric batches.
                        last: if kind == VarType::String {
                            Vec::new()
                        } else {
                            vec![f64::NAN; typed_vrs.len()]
                        },
                        last_text: if kind == VarType::String {
                            vec![None; typed_vrs.len()]
                        } else {
                            Vec::new()
                        },
                        vrs: typed_vrs,
                        slots,
                        scale,
                        maps,
                    }
                })
                .collect()
        }
    }
}
