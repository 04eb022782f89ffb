//! Running one loaded system many times: each run starts from `fmi2Reset` (the FMU binaries
//! stay loaded and the instances stay allocated), the system file's bindings are set again,
//! then the run's own parameter values ([`Setting`]).

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};

use super::load::{bind, instantiate};
use super::{Component, Simulation};
use crate::importer::description::{Causality, ValueType, Variability};
use crate::interrupt;
use crate::ssp::ParamValue;
use crate::ssp::system::{Binding, System, with_article};

/// A value for one variable of one component, checked against its FMU's description by
/// [`Simulation::setting`]: set after the system file's bindings at each [`Simulation::reset`].
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    pub(super) component: usize,
    pub(super) binding: Binding,
    pub name: String,
    pub value: ParamValue,
}

impl Simulation {
    /// Checks a value for the variable `full` (`component.variable`) without calling any FMU:
    /// the variable must be a parameter or an input that no connection drives, not a
    /// constant, and the value of its type and in its declared range. An Integer value
    /// is taken for a Real variable, and an integral Real for an Integer one.
    pub fn setting(&self, full: &str, value: ParamValue) -> Result<Setting> {
        let system = &self.system;
        let (u, var_name) = system.split_name(full).ok_or_else(|| {
            anyhow!(
                "'{full}': no component of that name (the system has {})",
                system
                    .components
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })?;
        let c = &system.components[u];
        let md = system.description(u);
        let variable = md.index_of(var_name).ok_or_else(|| {
            anyhow!(
                "'{full}': component '{}' has no variable '{var_name}'",
                c.name
            )
        })?;
        let var = &md.variables[variable];
        match var.causality {
            Causality::Parameter | Causality::Input => {}
            other => bail!(
                "'{full}' is {}: only parameters and inputs can be given a value",
                with_article(&format!("{other:?}").to_lowercase())
            ),
        }
        if var.variability == Variability::Constant {
            bail!("'{full}' is a constant");
        }
        if var.causality == Causality::Input
            && system
                .connected_inputs
                .binary_search_by(|i| i.as_str().cmp(full))
                .is_ok()
        {
            bail!("'{full}' is an input driven by a connection: its value comes from there");
        }
        let value = match (value, var.type_label()) {
            (ParamValue::Integer(i), ValueType::Real) => ParamValue::Real(f64::from(i)),
            (ParamValue::Real(x), ValueType::Integer | ValueType::Enumeration)
                if x.fract() == 0.0 && x.abs() <= f64::from(i32::MAX) =>
            {
                ParamValue::Integer(x as i32)
            }
            (v, _) => v,
        };
        let binding = system
            .binding(u, variable, &value)
            .map_err(|e| anyhow!("'{full}': {e}"))?;
        Ok(Setting {
            component: u,
            binding,
            name: full.to_string(),
            value,
        })
    }

    /// The values of a parameter file (`.ssv`) as settings: a base parameter set, applied
    /// over the system file's bindings (and before a run's own values). With no
    /// `prefixes` its names are `component.variable`; each prefix (`robot.`) is put in
    /// front of every name, so one set may serve several components. A malformed file, an
    /// unknown name, a value of the wrong type or out of range, and a `unit=` other than
    /// the variable's own are refused naming the file, the line and the value.
    pub fn parameter_file(&self, path: &Path, prefixes: &[String]) -> Result<Vec<Setting>> {
        let parameters = crate::ssp::read_parameter_file(path).map_err(|e| anyhow!(e))?;
        let whole = [String::new()];
        let prefixes = if prefixes.is_empty() {
            &whole[..]
        } else {
            prefixes
        };
        let mut settings = Vec::with_capacity(parameters.len() * prefixes.len());
        for prefix in prefixes {
            for p in &parameters {
                let full = format!("{prefix}{}", p.name);
                let at = || {
                    format!(
                        "{}:{}: parameter '{}' = {}{}",
                        path.display(),
                        p.line,
                        p.name,
                        shown(&p.value),
                        if prefix.is_empty() {
                            String::new()
                        } else {
                            format!(" (prefix '{prefix}')")
                        }
                    )
                };
                let setting = self.setting(&full, p.value.clone()).with_context(at)?;
                if let Some(unit) = &p.unit {
                    let own = self.system.description(setting.component).variables
                        [setting.binding.variable]
                        .unit
                        .as_deref()
                        .unwrap_or("");
                    if unit != own {
                        return Err(anyhow!(
                            "unit=\"{unit}\" is not the variable's unit \"{own}\": a base \
                             parameter set gives values in the variables' own units"
                        ))
                        .with_context(at);
                    }
                }
                settings.push(setting);
            }
        }
        Ok(settings)
    }

    /// Returns every component to its state right after loading, then sets `settings`:
    /// `fmi2Reset`, the system file's bindings again, the settings. A component whose
    /// fmi2Reset fails is instantiated anew from its loaded binary.
    pub fn reset(&mut self, settings: &[Setting]) -> Result<()> {
        interrupt::check()?;
        // States saved by --loops iterate belong to the instances being reset or replaced.
        self.free_loop_states();
        for (c, structure) in self.components.iter_mut().zip(&self.system.components) {
            if c.instance.reset().is_err() {
                c.instance = instantiate(&c.fmu, &c.name, structure.interface).map_err(|e| {
                    anyhow!("component '{}': after a failed fmi2Reset: {e:#}", c.name)
                })?;
            }
        }
        for (i, c) in self.components.iter_mut().enumerate() {
            bind_component(c, i, &self.system, settings)?;
        }
        self.settings = settings.to_vec();
        self.eval.clear();
        self.stopped = None;
        Ok(())
    }
}

/// A value as a message quotes it.
fn shown(v: &ParamValue) -> String {
    match v {
        ParamValue::Real(x) => format!("{x}"),
        ParamValue::Integer(i) => format!("{i}"),
        ParamValue::Boolean(b) => format!("{b}"),
        ParamValue::String(t) | ParamValue::Enumeration(t) => {
            format!("\"{}\"", crate::quote::clip(t))
        }
    }
}

/// Component `i`'s bindings of the system file, then its settings among `settings` (a
/// reset's): at a reset, and again after fmi2SetupExperiment.
pub(super) fn bind_component(
    c: &mut Component,
    i: usize,
    system: &System,
    settings: &[Setting],
) -> Result<()> {
    for b in &system.components[i].bindings {
        bind(&mut c.instance, &c.fmu, &c.name, b)
            .map_err(|e| anyhow!("{}: {e}", system.desc.at(b.line)))?;
    }
    for s in settings.iter().filter(|s| s.component == i) {
        bind(&mut c.instance, &c.fmu, &c.name, &s.binding)?;
    }
    Ok(())
}
