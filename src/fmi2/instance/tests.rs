//! The packed Real path against the general path, as a property; the layout of saved
//! states; the model-exchange state table and every wrong model-exchange call, on the
//! layer's test model.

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

mod model_exchange {
    use super::{Messages, State, Status};
    use crate::fmi2::description;
    use crate::fmi2::instance::{Instance, Interface, Value};
    use crate::fmi2::test_model::{Decay, vr};

    type Me = Decay<true>;

    fn new(log: &Messages) -> Instance<Me> {
        let guid = description::guid::<Me>();
        Instance::new_model_exchange("me", &guid, None, false, Box::new(log.clone())).unwrap()
    }

    /// An instance brought into `state` by legal calls (Fatal set directly: no call of
    /// these models ends in it).
    fn in_state(state: State) -> (Instance<Me>, Messages) {
        let log = Messages::default();
        let mut inst = new(&log);
        let path: &[fn(&mut Instance<Me>) -> Status] = match state {
            State::Instantiated | State::Fatal => &[],
            State::InitializationMode => &[enter_init],
            State::EventMode => &[enter_init, Instance::exit_initialization_mode],
            State::ContinuousTimeMode => &[
                enter_init,
                Instance::exit_initialization_mode,
                Instance::enter_continuous_time_mode,
            ],
            State::Terminated => &[
                enter_init,
                Instance::exit_initialization_mode,
                Instance::terminate,
            ],
            State::Error => &[Instance::enter_event_mode],
            State::StepComplete | State::StepFailed => unreachable!("co-simulation states"),
        };
        for call in path {
            call(&mut inst);
        }
        if state == State::Fatal {
            inst.core.state = State::Fatal;
        }
        assert_eq!(inst.state(), state, "{:?}", log.0.lock().unwrap());
        (inst, log)
    }

    fn enter_init(inst: &mut Instance<Me>) -> Status {
        assert_eq!(inst.setup_experiment(None, 0.0, None), Status::Ok);
        inst.enter_initialization_mode()
    }

    fn last(log: &Messages) -> String {
        log.0.lock().unwrap().last().cloned().unwrap_or_default()
    }

    const STATES: [State; 7] = [
        State::Instantiated,
        State::InitializationMode,
        State::EventMode,
        State::ContinuousTimeMode,
        State::Terminated,
        State::Error,
        State::Fatal,
    ];

    type Call = fn(&mut Instance<Me>) -> Status;

    /// Each call with good arguments and the states of FMI 2.0.4 section 3.2.3 in which
    /// it is legal (columns in the order of `STATES`), written out here rather than taken
    /// from the masks under test.
    fn table() -> Vec<(&'static str, [bool; 7], Call)> {
        let (x, o) = (true, false);
        vec![
            (
                "fmi2EnterEventMode",
                [o, o, x, x, o, o, o],
                Instance::enter_event_mode,
            ),
            ("fmi2NewDiscreteStates", [o, o, x, o, o, o, o], |i| {
                i.new_discrete_states().map_or_else(|s| s, |_| Status::Ok)
            }),
            (
                "fmi2EnterContinuousTimeMode",
                [o, o, x, o, o, o, o],
                Instance::enter_continuous_time_mode,
            ),
            ("fmi2CompletedIntegratorStep", [o, o, o, x, o, o, o], |i| {
                i.completed_integrator_step()
                    .map_or_else(|s| s, |_| Status::Ok)
            }),
            ("fmi2SetTime", [o, o, x, x, o, o, o], |i| i.set_time(0.25)),
            ("fmi2SetContinuousStates", [o, o, o, x, o, o, o], |i| {
                i.set_continuous_states(&[0.75])
            }),
            ("fmi2GetDerivatives", [o, x, x, x, x, x, o], |i| {
                i.get_derivatives(&mut [0.0])
            }),
            ("fmi2GetEventIndicators", [o, x, x, x, x, x, o], |i| {
                i.get_event_indicators(&mut [0.0])
            }),
            ("fmi2GetContinuousStates", [o, x, x, x, x, x, o], |i| {
                i.get_continuous_states(&mut [0.0])
            }),
            (
                "fmi2GetNominalsOfContinuousStates",
                [x, o, x, x, x, x, o],
                |i| i.get_nominals_of_continuous_states(&mut [0.0]),
            ),
            ("fmi2Terminate", [o, o, x, x, o, o, o], Instance::terminate),
            ("fmi2Reset", [x, x, x, x, x, x, o], Instance::reset),
            ("fmi2DoStep", [o, o, o, o, o, o, o], |i| {
                i.do_step(0.0, 0.01)
            }),
            ("fmi2GetReal", [o, x, x, x, x, x, o], |i| {
                i.get_real(&[vr::Y], &mut [0.0])
            }),
            ("fmi2SetReal", [x, x, x, x, o, o, o], |i| {
                i.set_real(&[vr::U], &[0.5])
            }),
            ("fmi2SetFMUstate", [x, x, x, x, x, x, o], |i| {
                let saved = i.save_state();
                i.restore_state(&saved)
            }),
        ]
    }

    /// Every call in every state of the model-exchange machine: OK exactly where the table
    /// allows it; elsewhere fmi2Error with "illegal call sequence" naming the call and the
    /// state, the instance then in Error (Fatal stays Fatal).
    #[test]
    fn the_state_table_is_enforced() {
        for (name, legal, call) in table() {
            for (k, &state) in STATES.iter().enumerate() {
                let (mut inst, log) = in_state(state);
                let status = call(&mut inst);
                if legal[k] {
                    assert_eq!(status, Status::Ok, "{name} in {state:?}: {}", last(&log));
                } else {
                    assert_eq!(status, Status::Error, "{name} in {state:?} must be refused");
                    let message = last(&log);
                    assert!(
                        message.contains("illegal call sequence")
                            && message.contains(name)
                            && message.contains(&format!("{state:?}")),
                        "{name} in {state:?}: {message}"
                    );
                    let after = if state == State::Fatal {
                        State::Fatal
                    } else {
                        State::Error
                    };
                    assert_eq!(inst.state(), after, "{name} in {state:?}");
                }
            }
        }
    }

    /// The legal mode changes land where the machine says.
    #[test]
    fn mode_changes_follow_the_machine() {
        let (mut inst, _) = in_state(State::InitializationMode);
        assert_eq!(inst.exit_initialization_mode(), Status::Ok);
        assert_eq!(inst.state(), State::EventMode);
        assert_eq!(inst.enter_continuous_time_mode(), Status::Ok);
        assert_eq!(inst.state(), State::ContinuousTimeMode);
        assert_eq!(inst.enter_event_mode(), Status::Ok);
        assert_eq!(inst.state(), State::EventMode);
        assert_eq!(inst.enter_event_mode(), Status::Ok);
        assert_eq!(inst.state(), State::EventMode);
        assert_eq!(inst.terminate(), Status::Ok);
        assert_eq!(inst.state(), State::Terminated);
        assert_eq!(inst.reset(), Status::Ok);
        assert_eq!(inst.state(), State::Instantiated);
        assert_eq!(inst.interface(), Interface::ModelExchange);
    }

    /// States, derivatives, indicators and nominals come from the table's rows and the
    /// model's equations; the time event from the discrete update.
    #[test]
    fn the_continuous_side_answers_from_the_table() {
        let (mut inst, _) = in_state(State::EventMode);
        assert_eq!(
            (inst.number_of_states(), inst.number_of_event_indicators()),
            (1, 1)
        );
        let update = inst.new_discrete_states().unwrap();
        assert_eq!(update.next_event_time, Some(1.0));
        assert!(!update.discrete_states_need_update);
        assert_eq!(inst.core.model.events, 1);
        let mut x = [0.0];
        assert_eq!(inst.get_continuous_states(&mut x), Status::Ok);
        assert_eq!(x, [1.0], "the start value of x");
        assert_eq!(inst.enter_continuous_time_mode(), Status::Ok);
        assert_eq!(inst.set_real(&[vr::U], &[0.5]), Status::Ok);
        assert_eq!(inst.set_time(0.3), Status::Ok);
        assert_eq!(inst.set_continuous_states(&[0.75]), Status::Ok);
        assert_eq!(inst.core.model.states_changed, 1);
        let (mut dx, mut z, mut nominal, mut y) = ([0.0], [0.0], [0.0], [0.0]);
        assert_eq!(inst.get_derivatives(&mut dx), Status::Ok);
        assert_eq!(dx, [-2.0 * 0.75 + 0.5]);
        assert_eq!(inst.get_event_indicators(&mut z), Status::Ok);
        assert_eq!(z, [0.75 - 0.5]);
        assert_eq!(inst.set_continuous_states(&[0.25]), Status::Ok);
        assert_eq!(inst.get_event_indicators(&mut z), Status::Ok);
        assert!(
            z[0] < 0.0,
            "the indicator changes sign with the state: {z:?}"
        );
        assert_eq!(
            inst.get_nominals_of_continuous_states(&mut nominal),
            Status::Ok
        );
        assert_eq!(nominal, [2.0]);
        assert_eq!(inst.get_real(&[vr::Y], &mut y), Status::Ok);
        assert_eq!(y, [0.25], "outputs see the states set");
        assert_eq!(inst.last_successful_time(), 0.3);
    }

    /// A wrong length of every array is an error naming the call and both numbers.
    #[test]
    fn wrong_array_lengths_are_errors() {
        type Wrong = fn(&mut Instance<Me>) -> Status;
        let calls: [(&str, &str, Wrong); 5] = [
            ("fmi2SetContinuousStates", "nx = 2", |i| {
                i.set_continuous_states(&[0.1, 0.2])
            }),
            ("fmi2GetDerivatives", "nx = 0", |i| {
                i.get_derivatives(&mut [])
            }),
            ("fmi2GetEventIndicators", "ni = 3", |i| {
                i.get_event_indicators(&mut [0.0; 3])
            }),
            ("fmi2GetContinuousStates", "nx = 2", |i| {
                i.get_continuous_states(&mut [0.0; 2])
            }),
            ("fmi2GetNominalsOfContinuousStates", "nx = 4", |i| {
                i.get_nominals_of_continuous_states(&mut [0.0; 4])
            }),
        ];
        for (name, count, call) in calls {
            let (mut inst, log) = in_state(State::ContinuousTimeMode);
            assert_eq!(call(&mut inst), Status::Error, "{name}");
            let message = last(&log);
            assert!(
                message.contains(name) && message.contains(count) && message.contains("has 1"),
                "{name}: {message}"
            );
            assert_eq!(inst.state(), State::Error);
        }
    }

    /// A NaN or infinite state, or time, is refused and nothing is stored.
    #[test]
    fn non_finite_states_and_times_are_errors() {
        for bad in [f64::NAN, f64::INFINITY] {
            let (mut inst, log) = in_state(State::ContinuousTimeMode);
            assert_eq!(inst.set_continuous_states(&[bad]), Status::Error);
            let message = last(&log);
            assert!(message.contains("x[0] ('x')"), "{message}");
            assert_eq!(inst.core.model.x, 1.0, "no state stored");
            assert_eq!(inst.core.model.states_changed, 0);

            let (mut inst, log) = in_state(State::EventMode);
            assert_eq!(inst.set_time(bad), Status::Error);
            assert!(last(&log).contains("fmi2SetTime: time"), "{}", last(&log));
        }
        // A state that became non-finite in the model is reported, not handed on.
        let (mut inst, log) = in_state(State::ContinuousTimeMode);
        inst.core.model.x = f64::NAN;
        assert_eq!(inst.get_continuous_states(&mut [0.0]), Status::Error);
        assert!(last(&log).contains("'x' = NaN"), "{}", last(&log));
    }

    /// Parameters in model exchange: a tunable one changes in Event Mode, not in
    /// Continuous-Time Mode; a fixed one not after initialization.
    #[test]
    fn parameters_change_only_where_the_table_allows() {
        let (mut inst, _) = in_state(State::EventMode);
        assert_eq!(inst.set_real(&[vr::LEVEL], &[0.9]), Status::Ok);
        assert_eq!(inst.core.model.level, 0.9);
        let (mut inst, log) = in_state(State::ContinuousTimeMode);
        assert_eq!(inst.set_real(&[vr::LEVEL], &[0.9]), Status::Error);
        assert!(last(&log).contains("only in Event Mode"), "{}", last(&log));
        assert_eq!(inst.core.model.level, 0.5);
        let (mut inst, log) = in_state(State::EventMode);
        assert_eq!(inst.set_real(&[vr::A], &[3.0]), Status::Error);
        assert!(last(&log).contains("cannot change after initialization"));
        // The general path answers as the packed one.
        let (mut inst, _) = in_state(State::ContinuousTimeMode);
        let status = inst.set("fmi2SetReal", &[vr::LEVEL], |_| Value::Real(0.9));
        assert_eq!(status, Status::Error);
    }

    /// An instance runs the interface it was made for: a model without model exchange is
    /// refused it, a co-simulation instance refuses the model-exchange calls, and a saved
    /// state of one interface does not go into an instance of the other.
    #[test]
    fn each_instance_keeps_its_interface() {
        let log = Messages::default();
        let guid = description::guid::<Decay<false>>();
        let refused = Instance::<Decay<false>>::new_model_exchange(
            "cs",
            &guid,
            None,
            false,
            Box::new(log.clone()),
        );
        let e = refused.err().unwrap();
        assert!(e.contains("supports only fmi2CoSimulation"), "{e}");

        let guid = description::guid::<Me>();
        let mut cs = Instance::<Me>::new("cs", &guid, None, false, Box::new(log.clone())).unwrap();
        enter_init(&mut cs);
        assert_eq!(cs.exit_initialization_mode(), Status::Ok);
        assert_eq!(cs.state(), State::StepComplete);
        let cs_state = cs.save_state();
        assert_eq!(cs.enter_event_mode(), Status::Error);

        let (mut me, me_log) = in_state(State::ContinuousTimeMode);
        assert_eq!(me.restore_state(&cs_state), Status::Error);
        assert!(last(&me_log).contains("StepComplete"), "{}", last(&me_log));
        let (mut me, _) = in_state(State::EventMode);
        let bytes = me.serialize_state(&cs_state).unwrap();
        assert_eq!(me.deserialize_state(&bytes).err(), Some(Status::Error));
    }

    /// FMU states work in model exchange as in co-simulation: the continuous state and
    /// the mode come back, also through bytes.
    #[test]
    fn fmu_states_round_trip_in_model_exchange() {
        let (mut inst, _) = in_state(State::ContinuousTimeMode);
        assert_eq!(inst.set_continuous_states(&[0.6]), Status::Ok);
        let saved = inst.save_state();
        let bytes = inst.serialize_state(&saved).unwrap();
        assert_eq!(inst.set_continuous_states(&[0.1]), Status::Ok);
        assert_eq!(inst.enter_event_mode(), Status::Ok);
        assert_eq!(inst.restore_state(&saved), Status::Ok);
        assert_eq!(inst.state(), State::ContinuousTimeMode);
        let mut x = [0.0];
        assert_eq!(inst.get_continuous_states(&mut x), Status::Ok);
        assert_eq!(x, [0.6]);
        assert_eq!(inst.set_continuous_states(&[0.1]), Status::Ok);
        let read = inst.deserialize_state(&bytes).ok().unwrap();
        assert_eq!(inst.restore_state(&read), Status::Ok);
        assert_eq!(inst.get_continuous_states(&mut x), Status::Ok);
        assert_eq!(x, [0.6]);
    }
}
