//! In-process tests of the FMUs: an FMU's variable table and step driven through the
//! export layer's safe `Instance`, with no binary, no C ABI and no packaging.

use std::path::PathBuf;
use std::sync::{Arc, Mutex};

use crate::fmi2::description;
use crate::fmi2::instance::{Instance, LogSink, Value};
use crate::fmi2::model::Model;
use crate::fmi2::types::Status;

/// The messages an instance logged.
#[derive(Clone, Default)]
pub struct Messages(Arc<Mutex<Vec<String>>>);

impl LogSink for Messages {
    fn log(&self, status: Status, category: &str, message: &str) {
        let line = format!("{status:?} {category} {message}");
        self.0.lock().unwrap().push(line);
    }
}

/// One instance of `M` in this process, addressed by variable name.
pub struct InProcess<M: Model> {
    pub inst: Instance<M>,
    pub log: Messages,
}

impl<M: Model> InProcess<M> {
    /// Instantiated with the FMU crate's resources (`fmu/<crate>/resources`) when the
    /// model needs them, logging on.
    pub fn new(crate_name: &str) -> Self {
        let resources = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
            .join("fmu")
            .join(crate_name)
            .join("resources");
        let log = Messages::default();
        let inst = Instance::new(
            "in-process",
            &description::guid::<M>(),
            resources.is_dir().then_some(resources),
            true,
            Box::new(log.clone()),
        )
        .unwrap_or_else(|e| panic!("instantiate: {e}"));
        InProcess { inst, log }
    }

    /// In Initialization Mode at t = 0, with these real parameters set first.
    pub fn initializing(crate_name: &str, params: &[(&str, f64)]) -> Self {
        let mut fmu = Self::new(crate_name);
        fmu.set(params);
        assert_eq!(fmu.inst.setup_experiment(None, 0.0, None), Status::Ok);
        assert_eq!(fmu.inst.enter_initialization_mode(), Status::Ok);
        fmu
    }

    /// Through Initialization Mode at t = 0, with these real parameters set first.
    pub fn initialized(crate_name: &str, params: &[(&str, f64)]) -> Self {
        let mut fmu = Self::initializing(crate_name, params);
        assert_eq!(
            fmu.inst.exit_initialization_mode(),
            Status::Ok,
            "{:?}",
            fmu.messages()
        );
        fmu
    }

    pub fn vr(name: &str) -> u32 {
        M::variables()
            .iter()
            .find(|v| v.name == name)
            .unwrap_or_else(|| panic!("no variable '{name}'"))
            .vr
    }

    pub fn set(&mut self, values: &[(&str, f64)]) {
        let vrs: Vec<u32> = values.iter().map(|(n, _)| Self::vr(n)).collect();
        let vals: Vec<f64> = values.iter().map(|(_, v)| *v).collect();
        assert_eq!(
            self.inst.set_real(&vrs, &vals),
            Status::Ok,
            "{:?}",
            self.messages()
        );
    }

    pub fn set_boolean(&mut self, name: &str, value: bool) {
        let status = self.inst.set("fmi2SetBoolean", &[Self::vr(name)], |_| {
            Value::Boolean(value)
        });
        assert_eq!(status, Status::Ok, "{:?}", self.messages());
    }

    pub fn get(&mut self, name: &str) -> f64 {
        let mut out = [0.0];
        assert_eq!(self.inst.get_real(&[Self::vr(name)], &mut out), Status::Ok);
        out[0]
    }

    pub fn step(&mut self, t: f64, h: f64) {
        assert_eq!(self.inst.do_step(t, h), Status::Ok, "{:?}", self.messages());
    }

    pub fn messages(&self) -> Vec<String> {
        self.log.0.lock().unwrap().clone()
    }
}

/// The model-exchange rows of `M`'s table, read through their fields as the export layer
/// reads them: the states and their derivatives, in state-vector order (`count` of them).
pub fn states_and_derivatives<M: Model>(model: &mut M, count: usize) -> (Vec<f64>, Vec<f64>) {
    use crate::fmi2::model::{Access, Variable};
    let vars = M::variables();
    let read = |model: &mut M, vr: u32| match vars.iter().find(|v| v.vr == vr) {
        Some(Variable {
            access: Access::Real(f),
            ..
        }) => *f(model),
        _ => panic!("no Real variable {vr}"),
    };
    model.calculate();
    let rows: Vec<_> = vars
        .iter()
        .filter_map(|v| v.derivative.map(|d| (d.of, v.vr)))
        .collect();
    assert_eq!(rows.len(), count);
    let states = rows.iter().map(|&(s, _)| read(model, s)).collect();
    let derivatives = rows.iter().map(|&(_, d)| read(model, d)).collect();
    (states, derivatives)
}
