//! The packed Real table: the hot path of fmi2GetReal and fmi2SetReal, which answers every
//! call exactly as the general dispatch of `values.rs` does (the proptest in `tests.rs`
//! holds them to that) with one indexed load per value reference.

use super::super::model::{Access, Causality, Model, VarType, Variable};
use super::super::types::Status;
use super::Instance;
use super::machine::{GET, SET, State};
use super::values::{SetRule, Value};

/// What fmi2SetReal and fmi2GetReal need of a Real variable, in 32 bytes.
pub(super) struct RealSlot<M> {
    access: fn(&mut M) -> &mut f64,
    rule: SetRule,
    parameter: bool,
    /// The declared range, infinite where none is declared.
    min: f64,
    max: f64,
}

impl<M> Clone for RealSlot<M> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<M> Copy for RealSlot<M> {}

impl<M> RealSlot<M> {
    pub(super) fn of(var: &Variable<M>) -> Option<Self> {
        match var.access {
            Access::Real(access) => Some(RealSlot {
                access,
                rule: SetRule::of(var),
                parameter: var.causality == Causality::Parameter,
                min: var.min.unwrap_or(f64::NEG_INFINITY),
                max: var.max.unwrap_or(f64::INFINITY),
            }),
            _ => None,
        }
    }
    /// Whether `value` may be stored in `state`; a refusal is explained by `check_settable`.
    fn accepts(&self, value: f64, state: State) -> bool {
        self.rule.allows(state) && value.is_finite() && value >= self.min && value <= self.max
    }
}

impl<M: Model> Instance<M> {
    /// fmi2SetReal: [`Self::set`] through the packed Real table.
    pub fn set_real(&mut self, vrs: &[u32], values: &[f64]) -> Status {
        const F: &str = "fmi2SetReal";
        if let Err(s) = self.allowed(F, SET) {
            return s;
        }
        let state = self.core.state;
        let mut touched_parameter = false;
        for (&vr, &v) in vrs.iter().zip(values) {
            match self.reals.get(vr as usize) {
                Some(Some(slot)) if slot.accepts(v, state) => touched_parameter |= slot.parameter,
                _ => return self.refuse(F, vr, Value::Real(v)),
            }
        }
        let before = self.snapshot_if_stepping(touched_parameter);
        for (&vr, &v) in vrs.iter().zip(values) {
            if let Some(slot) = self.reals[vr as usize] {
                *(slot.access)(&mut self.core.model) = v;
            }
        }
        self.finish_set(F, touched_parameter, before)
    }

    /// fmi2GetReal: [`Self::get`] through the packed Real table.
    pub fn get_real(&mut self, vrs: &[u32], out: &mut [f64]) -> Status {
        const F: &str = "fmi2GetReal";
        if let Err(s) = self.allowed(F, GET) {
            return s;
        }
        if let Some(&vr) = vrs
            .iter()
            .find(|&&vr| !matches!(self.reals.get(vr as usize), Some(Some(_))))
        {
            return self.unreadable(F, vr, VarType::Real);
        }
        self.refresh_outputs();
        for (o, &vr) in out.iter_mut().zip(vrs) {
            if let Some(slot) = self.reals[vr as usize] {
                *o = *(slot.access)(&mut self.core.model);
            }
        }
        // A model that overflowed (parameters far out of any sensible range) must say so,
        // not hand on inf or NaN as a value. Until Initialization Mode is left the
        // parameters may be inconsistent (leaving it checks them); in the Error state the
        // values are for inspection only.
        if self.core.state.checks_finite_values()
            && let Some(k) = out.iter().position(|v| !v.is_finite())
        {
            let name = self
                .lookup(vrs[k], VarType::Real)
                .map(|v| v.name.to_string());
            return self.error(&format!(
                "{F}: {} = {} is not a finite number: the model overflowed (check the \
                 parameters' magnitudes)",
                name.unwrap_or_else(|e| e),
                out[k]
            ));
        }
        Status::Ok
    }

    #[cold]
    fn unreadable(&mut self, function: &str, vr: u32, ty: VarType) -> Status {
        let why = match self.lookup(vr, ty) {
            Err(e) => e,
            Ok(_) => format!("value reference {vr} cannot be read"),
        };
        self.error(&format!("{function}: {why}"))
    }
}
