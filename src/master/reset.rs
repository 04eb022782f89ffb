//! Running one loaded system many times: each run starts from `fmi2Reset` (the FMU binaries
//! stay loaded and the instances stay allocated), the system file's bindings are set again,
//! then the run's own parameter values ([`Setting`]).

use super::build::{bind_value, check_value, instantiate};
use super::*;
use crate::importer::description::{Causality, Variability};

/// A value for one variable of one component, checked against its FMU's description by
/// [`Simulation::setting`]: set after the system file's bindings at each [`Simulation::reset`].
#[derive(Clone, Debug, PartialEq)]
pub struct Setting {
    component: usize,
    variable: String,
    pub name: String,
    pub value: ParamValue,
}

impl Simulation {
    /// Checks a value for the variable `full` (`component.variable`) without calling any FMU:
    /// the variable must be a parameter or an input that no connection drives, not a
    /// constant, and the value of its type and in its declared range. An Integer value
    /// is taken for a Real variable, and an integral Real for an Integer one.
    pub fn setting(&self, full: &str, value: ParamValue) -> Result<Setting> {
        let (u, var_name) = split_name(&self.components, full).ok_or_else(|| {
            anyhow!(
                "'{full}': no component of that name (the system has {})",
                self.components
                    .iter()
                    .map(|c| c.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        })?;
        let c = &self.components[u];
        let md = &c.fmu.description;
        let var = md.variable(var_name).ok_or_else(|| {
            anyhow!(
                "'{full}': component '{}' has no variable '{var_name}'",
                c.name
            )
        })?;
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
            && self
                .connected_inputs
                .binary_search_by(|i| i.as_str().cmp(full))
                .is_ok()
        {
            bail!("'{full}' is an input driven by a connection: its value comes from there");
        }
        let value = match (value, var.type_label()) {
            (ParamValue::Integer(i), "Real") => ParamValue::Real(f64::from(i)),
            (ParamValue::Real(x), "Integer" | "Enumeration")
                if x.fract() == 0.0 && x.abs() <= f64::from(i32::MAX) =>
            {
                ParamValue::Integer(x as i32)
            }
            (v, _) => v,
        };
        check_value(&c.fmu, &c.name, var_name, &value).map_err(|e| anyhow!("'{full}': {e}"))?;
        Ok(Setting {
            component: u,
            variable: var_name.to_string(),
            name: full.to_string(),
            value,
        })
    }

    /// Returns every component to its state right after loading, then sets `settings`:
    /// `fmi2Reset`, the system file's bindings again, the settings. A component whose
    /// fmi2Reset fails is instantiated anew from its loaded binary.
    pub fn reset(&mut self, settings: &[Setting]) -> Result<()> {
        interrupt::check()?;
        // States saved by --loops iterate belong to the instances being reset or replaced.
        self.free_loop_states();
        for (u, c) in self.components.iter_mut().enumerate() {
            if c.instance.reset().is_err() {
                c.instance = instantiate(&c.fmu, &c.name).map_err(|e| {
                    anyhow!("component '{}': after a failed fmi2Reset: {e:#}", c.name)
                })?;
            }
            for (name, value, line) in &self.desc.components[u].parameters {
                bind_value(&mut c.instance, &c.fmu, &c.name, name, value)
                    .map_err(|e| anyhow!("{}:{line}: {e}", self.desc.file.display()))?;
            }
        }
        for s in settings {
            let c = &mut self.components[s.component];
            bind_value(&mut c.instance, &c.fmu, &c.name, &s.variable, &s.value)?;
        }
        // Nothing of the previous run may decide what the next one sends or reads.
        for action in &mut self.plan {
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
        self.stopped = None;
        Ok(())
    }
}

/// The component and the variable of a `component.variable` name: the longest component
/// name before a dot (components of nested systems have dotted names, and so may
/// variables).
pub(super) fn split_name<'a>(components: &[Component], full: &'a str) -> Option<(usize, &'a str)> {
    components
        .iter()
        .enumerate()
        .filter(|(_, k)| {
            full.len() > k.name.len() + 1
                && full.starts_with(&k.name)
                && full.as_bytes()[k.name.len()] == b'.'
        })
        .max_by_key(|(_, k)| k.name.len())
        .map(|(u, k)| (u, &full[k.name.len() + 1..]))
}
