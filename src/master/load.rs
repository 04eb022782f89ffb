//! Loading a checked system: each FMU binary once per source (unless it can be
//! instantiated only once per process: then a copy per component), each component
//! instantiated and its bindings set.

use std::sync::Arc;

use anyhow::{Result, anyhow};

use super::Component;
use crate::importer::{Fmu, Instance, Interface, Unpacked};
use crate::interrupt;
use crate::ssp::System;
use crate::ssp::system::{Binding, Value};

/// The live components of `system`, in its order.
pub(super) fn components(system: &System) -> Result<Vec<Component>> {
    // Per source and interface: the two may be two binaries.
    let mut loaded: Vec<[Option<Arc<Fmu>>; 2]> = vec![[None, None]; system.fmus.len()];
    let mut components = Vec::with_capacity(system.components.len());
    for c in &system.components {
        let at = system.desc.at(c.line);
        let slot = &mut loaded[c.fmu][c.interface as usize];
        let fmu = match slot {
            Some(fmu) if !fmu.description.can_be_instantiated_only_once_per_process => {
                Arc::clone(fmu)
            }
            _ => {
                let fmu = Arc::new(
                    load_binary(&system.fmus[c.fmu], c.interface)
                        .map_err(|e| anyhow!("{at}: component '{}': {e}", c.name))?,
                );
                *slot = Some(Arc::clone(&fmu));
                interrupt::check()?;
                fmu
            }
        };
        let mut instance = instantiate(&fmu, &c.name, c.interface)
            .map_err(|e| anyhow!("{at}: component '{}': {e:#}", c.name))?;
        for b in &c.bindings {
            bind(&mut instance, &fmu, &c.name, b)
                .map_err(|e| anyhow!("{}: {e}", system.desc.at(b.line)))?;
        }
        components.push(Component {
            name: c.name.clone(),
            instance,
            fmu,
        });
    }
    Ok(components)
}

/// The binary of an unpacked FMU. One that can be instantiated only once per process is
/// unpacked again from its archive for every load, so each instance has a library of its
/// own (the dynamic loader shares a library loaded twice from one path).
fn load_binary(unpacked: &Arc<Unpacked>, interface: Interface) -> Result<Fmu, String> {
    if unpacked
        .description
        .can_be_instantiated_only_once_per_process
        && let Some(again) = unpacked.again()
    {
        return Fmu::load_for(Arc::new(again?), interface);
    }
    Fmu::load_for(Arc::clone(unpacked), interface)
}

/// An instance of `fmu` named `name`, with its warnings logged where the FMU has the
/// category for them: what loading does, and a reset whose fmi2Reset failed.
pub(super) fn instantiate(fmu: &Fmu, name: &str, interface: Interface) -> Result<Instance> {
    let mut instance: Instance = match interface {
        Interface::CoSimulation => fmu.instantiate(name, false).map(Instance::from),
        Interface::ModelExchange => fmu
            .instantiate_model_exchange(name, false)
            .map(Instance::from),
    }
    .map_err(|e| anyhow!(e))?;
    if fmu
        .description
        .log_categories
        .iter()
        .any(|n| n == "logStatusWarning")
    {
        instance.set_debug_logging(true, &["logStatusWarning"])?;
    }
    Ok(instance)
}

/// Sets one checked parameter or start value of an instantiated component: the bind
/// stage of loading, and of every [`super::Simulation::reset`].
pub(super) fn bind(instance: &mut Instance, fmu: &Fmu, component: &str, b: &Binding) -> Result<()> {
    let vr = [fmu.description.variables[b.variable].value_reference];
    let result = match &b.value {
        Value::Real(v) => instance.set_real(&vr, &[*v]),
        Value::Integer(v) => instance.set_integer(&vr, &[*v]),
        Value::Boolean(v) => instance.set_boolean(&vr, &[*v]),
        Value::String(v) => instance.set_string(&vr, &[v.as_str()]),
    };
    result.map_err(|e| anyhow!("parameter '{component}.{}': {e}", b.name))?;
    Ok(())
}
