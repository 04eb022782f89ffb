//! The packed Real path against the general path, as a property; the layout of saved states.

use super::*;
use crate::fmi2::model::VarType;
use crate::fmu_models::posture_navigator::PostureNavigator;
use proptest::prelude::*;
use std::sync::{Arc, Mutex};

#[derive(Clone, Default)]
struct Messages(Arc<Mutex<Vec<String>>>);
impl LogSink for Messages {
    fn log(&self, status: Status, category: &str, message: &str) {
        let line = format!("{status:?} {category} {message}");
        self.0.lock().unwrap().push(line);
    }
}

fn instance(log: &Messages, stepping: bool) -> Instance<PostureNavigator> {
    let guid = description::guid::<PostureNavigator>();
    let mut inst = Instance::new("n", &guid, None, false, Box::new(log.clone())).unwrap();
    if stepping {
        assert_eq!(inst.setup_experiment(None, 0.0, None), Status::Ok);
        assert_eq!(inst.enter_initialization_mode(), Status::Ok);
        assert_eq!(inst.exit_initialization_mode(), Status::Ok);
    }
    inst
}

/// Value references to try: every declared one and some that do not exist.
fn references() -> Vec<u32> {
    let mut vrs: Vec<u32> = PostureNavigator::variables().iter().map(|v| v.vr).collect();
    vrs.extend([9999, 65535]);
    vrs
}

fn value() -> impl Strategy<Value = f64> {
    prop_oneof![
        -5.0..5.0f64,
        Just(f64::NAN),
        Just(f64::INFINITY),
        Just(-1e9),
        Just(0.0),
    ]
}

proptest! {
    /// The packed fast path of fmi2SetReal/fmi2GetReal answers every call exactly as
    /// the general path does: the same status, messages and resulting state.
    #[test]
    fn packed_real_path_agrees_with_the_general_path(
        stepping in any::<bool>(),
        calls in prop::collection::vec(
            prop::collection::vec((0..40usize, value()), 1..4), 1..6),
    ) {
        let vrs = references();
        let (fast_log, general_log) = (Messages::default(), Messages::default());
        let mut fast = instance(&fast_log, stepping);
        let mut general = instance(&general_log, stepping);
        for call in calls {
            let refs: Vec<u32> = call.iter().map(|(i, _)| vrs[i % vrs.len()]).collect();
            let values: Vec<f64> = call.iter().map(|(_, v)| *v).collect();
            let a = fast.set_real(&refs, &values);
            let b = general.set("fmi2SetReal", &refs, |k| Value::Real(values[k]));
            prop_assert_eq!(a, b);
            let mut out_fast = vec![0.0; refs.len()];
            let a = fast.get_real(&refs, &mut out_fast);
            let mut out_general = vec![0.0; refs.len()];
            let b = general.get("fmi2GetReal", VarType::Real, &refs, |k, access, m| {
                if let Access::Real(f) = access {
                    out_general[k] = *f(m);
                }
            });
            prop_assert_eq!(a, b);
            if a == Status::Ok {
                let same = out_fast.iter().zip(&out_general).all(|(x, y)| x.to_bits() == y.to_bits());
                prop_assert!(same, "{:?} != {:?}", out_fast, out_general);
            }
            prop_assert_eq!(fast.state(), general.state());
        }
        prop_assert_eq!(&*fast_log.0.lock().unwrap(), &*general_log.0.lock().unwrap());
        let (a, b) = (fast.save_state(), general.save_state());
        prop_assert_eq!(
            fast.serialize_state(&a).unwrap(),
            general.serialize_state(&b).unwrap()
        );
    }
}

/// The tag sits at the start of every saved state, so reading it never reaches past a
/// smaller state of another FMU; and each model has its own tag.
#[test]
fn saved_states_start_with_a_tag_of_their_own_model() {
    use crate::fmu_models::{diffdrive_robot::DiffDriveRobot, wheel_drive::WheelDrive};
    assert_eq!(std::mem::offset_of!(SavedState<DiffDriveRobot>, tag), 0);
    assert_eq!(std::mem::offset_of!(SavedState<WheelDrive>, tag), 0);
    assert_ne!(
        saved_state_tag::<DiffDriveRobot>(),
        saved_state_tag::<WheelDrive>()
    );
    assert_ne!(
        saved_state_tag::<PostureNavigator>(),
        saved_state_tag::<WheelDrive>()
    );
}

/// Bytes with a valid checksum but edited values are refused, not trusted: a parameter
/// outside its declared range, a clock that is not finite.
#[test]
fn deserialized_states_are_checked_before_use() {
    let log = Messages::default();
    let mut inst = instance(&log, true);
    assert_eq!(inst.do_step(0.0, 0.01), Status::Ok);
    let good = inst.save_state();
    let bytes = inst.serialize_state(&good).unwrap();
    assert!(inst.deserialize_state(&bytes).is_ok());

    let mut edited = good.clone();
    edited.model.params.v_max = -1.0;
    let bytes = inst.serialize_state(&edited).unwrap();
    assert_eq!(inst.deserialize_state(&bytes).err(), Some(Status::Error));
    assert!(
        log.0
            .lock()
            .unwrap()
            .iter()
            .any(|m| m.contains("'v_max' = -1 is outside"))
    );

    let mut inst = instance(&log, true);
    let mut edited = inst.save_state();
    edited.clock.time = f64::NAN;
    let bytes = inst.serialize_state(&edited).unwrap();
    assert_eq!(inst.deserialize_state(&bytes).err(), Some(Status::Error));
    assert!(log.0.lock().unwrap().iter().any(|m| m.contains("clock")));
}
