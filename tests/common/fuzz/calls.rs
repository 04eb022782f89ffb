//! The fuzzer's calls on an instance of either interface: every answer judged against the
//! oracle (`Run::judge`), the values set and read, the calls both interfaces make, FMU
//! states saved, restored and handed to the other interface, and the generator that draws
//! each next call from the state the oracle is in.

use diffdrive::fmi2::types::*;
use diffdrive::importer::{Api, CallError, ExchangeApi};

use super::*;

impl Run<'_> {
    fn state(&self) -> State {
        self.known.state
    }

    pub(super) fn set_state(&mut self, state: State) {
        self.known.state = state;
    }

    /// Counts the answer against the expectation; returns its status. An fmi2Error moves
    /// the oracle to Error unless `aside` (a call on another instance).
    fn judge_on(
        &mut self,
        function: &str,
        expect: Expect,
        answer: Result<Status, CallError>,
        aside: bool,
    ) -> Status {
        self.tally.calls += 1;
        self.tally.by_state[self.state() as usize] += 1;
        let status = match &answer {
            Ok(s) => *s,
            Err(e) => e.status,
        };
        let mut bad = match expect {
            Expect::Error if status != Status::Error => {
                self.tally.ok_where_error += 1;
                true
            }
            Expect::NotError if status >= Status::Error => {
                self.tally.error_where_ok += 1;
                true
            }
            Expect::Refused if status < Status::Discard => {
                self.tally.ok_where_error += 1;
                true
            }
            Expect::Any | Expect::Refused if status == Status::Fatal => {
                self.tally.error_where_ok += 1;
                true
            }
            _ => false,
        };
        // An error says why, through the logger, whatever the logging settings.
        if let Err(e) = &answer
            && e.status >= Status::Error
            && e.messages.is_empty()
        {
            self.tally.errors_without_message += 1;
            bad = true;
        }
        if bad {
            self.log.push(format!(
                "{:?} {function} in {:?} (t = {}): {status:?}, expected {expect:?}; {}",
                self.iface,
                self.state(),
                self.known.time,
                answer.err().map(|e| e.to_string()).unwrap_or_default()
            ));
        }
        if status == Status::Error && !aside {
            self.set_state(Error);
        }
        status
    }

    pub(super) fn judge(
        &mut self,
        function: &str,
        expect: Expect,
        answer: Result<Status, CallError>,
    ) -> Status {
        self.judge_on(function, expect, answer, false)
    }

    /// Whether a call is allowed in the current state; if not it must answer fmi2Error.
    pub(super) fn legal(&self, function: &str) -> bool {
        allowed(function, self.state())
    }

    pub(super) fn expect_if_legal(&self, function: &str, good: Expect) -> Expect {
        if self.legal(function) {
            good
        } else {
            Expect::Error
        }
    }

    /// What a legal value-reading call may answer: after a far-off state, an overflow
    /// is an error the FMU must be free to report.
    pub(super) fn reading(&self) -> Expect {
        if self.known.wild {
            Expect::Any
        } else {
            Expect::NotError
        }
    }

    pub(super) fn me_api(&self) -> &ExchangeApi {
        self.fmu
            .api
            .exchange
            .as_ref()
            .expect("every FMU of the project exports model exchange")
    }

    /// A raw call on the live component, answered as the typed calls answer.
    pub(super) fn raw(
        &mut self,
        function: &'static str,
        call: impl FnOnce(&Api, &ExchangeApi, fmi2Component) -> fmi2Status,
    ) -> Result<Status, CallError> {
        let me = self.me_api();
        let (api, c) = self.inst.raw();
        let status = call(api, me, c);
        self.inst.checked(function, status)
    }

    fn value_for(&mut self, v: &ScalarVariable) -> (f64, Value) {
        let start: f64 = v
            .start
            .as_deref()
            .and_then(|s| s.parse().ok())
            .unwrap_or(0.0);
        match self.rng.below(10) {
            0 => (f64::NAN, Value::Bad),
            1 => (
                *self.rng.pick(&[f64::INFINITY, f64::NEG_INFINITY]),
                Value::Bad,
            ),
            2 => (*self.rng.pick(&[1e300, -1e300, -start - 1.0]), Value::Maybe),
            _ => (
                start * (1.0 + 0.05 * (self.rng.below(5) as f64 - 2.0)),
                Value::Good,
            ),
        }
    }

    fn set_reals(&mut self) {
        let n = 1 + self.rng.below(3);
        let mut vrs = Vec::new();
        let mut values = Vec::new();
        let mut worst = Value::Good;
        for _ in 0..n {
            let v = self.rng.pick(&self.ports.reals).clone();
            let (value, class) = self.value_for(&v);
            if class > worst {
                worst = class;
            }
            vrs.push(v.value_reference);
            values.push(value);
        }
        if self.rng.chance(0.05) {
            vrs.push(999_999);
            values.push(1.0);
        }
        let any_unsettable = vrs.iter().any(|vr| {
            self.ports
                .reals
                .iter()
                .find(|v| v.value_reference == *vr)
                .is_none_or(|v| !settable(v, self.state()))
        });
        // Not settable here, or an unknown reference: an error, unless a bad value before
        // it was refused first (fmi2Discard). A value that is not finite is refused.
        let expect = match (self.legal("fmi2SetReal"), any_unsettable, worst) {
            (false, _, _) | (true, true, Value::Good) => Expect::Error,
            (true, true, _) | (true, false, Value::Bad) => Expect::Refused,
            (true, false, Value::Maybe) => Expect::Any,
            (true, false, Value::Good) => Expect::NotError,
        };
        let answer = self.inst.set_real(&vrs, &values);
        self.judge("fmi2SetReal", expect, answer);
    }

    fn get_reals(&mut self) {
        let mut vrs: Vec<u32> = (0..1 + self.rng.below(4))
            .map(|_| self.rng.pick(&self.ports.reals).value_reference)
            .collect();
        let unknown = self.rng.chance(0.05);
        if unknown {
            vrs.push(999_999);
        }
        let expect = if unknown {
            Expect::Error
        } else {
            self.expect_if_legal("fmi2GetReal", self.reading())
        };
        let answer = self.inst.get_real(&vrs).map(|_| Status::Ok);
        self.judge("fmi2GetReal", expect, answer);
    }

    fn get_other(&mut self) {
        let Some(v) =
            (!self.ports.others.is_empty()).then(|| self.rng.pick(&self.ports.others).clone())
        else {
            return;
        };
        let vr = [v.value_reference];
        let (function, answer) = match v.type_name.as_str() {
            "Integer" | "Enumeration" => (
                "fmi2GetInteger",
                self.inst.get_integer(&vr).map(|_| Status::Ok),
            ),
            "Boolean" => (
                "fmi2GetBoolean",
                self.inst.get_boolean(&vr).map(|_| Status::Ok),
            ),
            _ => (
                "fmi2GetString",
                self.inst.get_string(&vr).map(|_| Status::Ok),
            ),
        };
        let expect = self.expect_if_legal(function, self.reading());
        self.judge(function, expect, answer);
    }

    fn setup(&mut self) {
        // 1e16 s: beyond the times at which a 2 ms sample grid can be told apart in f64, so
        // the controllers must refuse it rather than hang.
        let start = *self.rng.pick(&[0.0, 0.0, 0.0, 1.5, -2.0, 1e16, f64::NAN]);
        let stop = *self
            .rng
            .pick(&[None, None, Some(start + 10.0), Some(start - 1.0)]);
        let good = start.is_finite() && stop.is_none_or(|s| s > start);
        let expect = if !self.legal("fmi2SetupExperiment") {
            Expect::Error
        } else if good {
            Expect::NotError
        } else {
            Expect::Any
        };
        let answer = self.inst.setup_experiment(start, stop);
        if self.judge("fmi2SetupExperiment", expect, answer) < Status::Error {
            (self.start, self.known.time, self.stop) = (start, start, stop);
        }
    }

    fn do_step(&mut self) {
        let h = *self
            .rng
            .pick(&[1e-3, 1e-3, 2e-3, 5e-3, 1e-2, 0.0, -1e-3, 1e20, f64::NAN]);
        let time = self.known.time;
        let tc = if self.rng.chance(0.9) {
            time
        } else {
            time + 0.5
        };
        let good = tc == time && h > 0.0 && self.stop.is_none_or(|s| tc + h <= s + 1e-9);
        // A step to a time too large for a controller's sample grid may be refused.
        let huge = (tc + h).abs() > 1e9;
        let expect = if !self.legal("fmi2DoStep") || !good {
            Expect::Error
        } else if huge {
            Expect::Any
        } else {
            Expect::NotError
        };
        let answer = match &mut self.inst {
            Inst::Cs(slave) => slave.do_step(tc, h),
            // SAFETY: a live component; the arguments are plain values.
            Inst::Me(_) => self.raw("fmi2DoStep", |api, _, c| unsafe {
                (api.cosimulation.as_ref().unwrap().fmi2DoStep)(c, tc, h, fmi2True)
            }),
        };
        match self.judge("fmi2DoStep", expect, answer) {
            Status::Ok | Status::Warning if self.state() == StepComplete => {
                self.known.time = tc + h
            }
            Status::Discard if self.state() == StepComplete => self.set_state(StepFailed),
            _ => {}
        }
    }

    fn simple(&mut self, function: &str) {
        let expect = self.expect_if_legal(function, Expect::NotError);
        let answer = match function {
            "fmi2EnterInitializationMode" => self.inst.enter_initialization_mode(),
            "fmi2Terminate" => self.inst.terminate(),
            "fmi2Reset" => self.inst.reset(),
            other => unreachable!("{other}"),
        };
        if self.judge(function, expect, answer) < Status::Error {
            match function {
                "fmi2EnterInitializationMode" => self.set_state(Initialization),
                "fmi2Terminate" => self.set_state(Terminated),
                _ => {
                    (self.start, self.stop) = (0.0, None);
                    self.known = Known::new();
                }
            }
        }
    }

    fn exit_initialization(&mut self) {
        // The FMU checks its parameters here and may refuse them.
        let expect = self.expect_if_legal("fmi2ExitInitializationMode", Expect::Any);
        let answer = self.inst.exit_initialization_mode();
        if self.judge("fmi2ExitInitializationMode", expect, answer) < Status::Error {
            self.set_state(match self.iface {
                Interface::Cs => StepComplete,
                Interface::Me => EventMode,
            });
            self.known.time = self.start;
        }
    }

    fn debug_logging(&mut self) {
        const CHOICES: [&[&str]; 4] = [
            &[],
            &["logAll"],
            &["logEvents", "logFmiCalls"],
            &["noSuchCategory"],
        ];
        let categories = *self.rng.pick(&CHOICES);
        let good = !categories.contains(&"noSuchCategory");
        let expect = if !self.legal("fmi2SetDebugLogging") || !good {
            Expect::Error
        } else {
            Expect::NotError
        };
        let on = self.rng.chance(0.5);
        let answer = self.inst.set_debug_logging(on, categories);
        self.judge("fmi2SetDebugLogging", expect, answer);
    }

    fn outputs(&mut self) -> Option<(Vec<f64>, Vec<f64>)> {
        if matches!(self.state(), Instantiated) || self.known.wild {
            return None;
        }
        let outputs = self.inst.get_real(&self.ports.outputs).ok()?;
        let states = if self.iface == Interface::Me && self.legal("fmi2GetContinuousStates") {
            let mut x = vec![0.0; self.ports.nx()];
            match &mut self.inst {
                Inst::Me(me) => me.get_continuous_states(&mut x).ok()?,
                Inst::Cs(_) => unreachable!(),
            };
            x
        } else {
            Vec::new()
        };
        Some((outputs, states))
    }

    /// Goes on from a saved point: steps in co-simulation, mode changes, time and states
    /// in model exchange (the oracle follows each call).
    fn run_on(&mut self) {
        for _ in 0..self.rng.below(4) {
            match self.iface {
                Interface::Cs if self.state() == StepComplete => {
                    let t = self.known.time;
                    if let Inst::Cs(slave) = &mut self.inst
                        && slave.do_step(t, 1e-3).is_ok()
                    {
                        self.known.time += 1e-3;
                    }
                }
                Interface::Me => match self.rng.below(4) {
                    0 => self.me_enter_event_mode(),
                    1 => self.me_enter_continuous_time_mode(),
                    2 => self.me_set_time(),
                    _ => self.me_set_states(),
                },
                _ => {}
            }
        }
    }

    /// Saves the FMU state, runs on, restores it (directly or through its bytes) and
    /// checks that the outputs and continuous states are those of the saved point; the
    /// bytes also go to a fresh instance of the other interface, which must refuse a
    /// state of this interface's own modes.
    fn state_roundtrip(&mut self) {
        let expect = self.expect_if_legal("fmi2GetFMUstate", Expect::NotError);
        let saved_values = self.outputs();
        let answer = self.inst.get_state(None);
        let status = match &answer {
            Ok(_) => Status::Ok,
            Err(e) => e.status,
        };
        self.judge(
            "fmi2GetFMUstate",
            expect,
            answer.as_ref().map(|_| Status::Ok).map_err(Clone::clone),
        );
        let Ok(saved) = answer else { return };
        if status >= Status::Error {
            return;
        }
        let known = self.known;
        let via_bytes = self.rng.chance(0.5);
        let bytes = if via_bytes {
            match self.inst.serialize_state(&saved) {
                Ok(b) => Some(b),
                Err(e) => {
                    self.judge("fmi2SerializeFMUstate", Expect::NotError, Err(e));
                    None
                }
            }
        } else {
            None
        };
        if let Some(b) = &bytes
            && self.rng.chance(0.3)
        {
            self.restore_in_other_interface(b, known.state);
        }
        self.run_on();
        let restore = match &bytes {
            Some(b) => self.inst.deserialize_state(b).and_then(|s| {
                let r = self.inst.set_state(&s);
                let _ = self.inst.free_state(s);
                r
            }),
            None => self.inst.set_state(&saved),
        };
        // Legal in every state short of Fatal, Error included (a call on the way may
        // have failed): a restore that succeeds brings back the saved state.
        let restored = self.judge("fmi2SetFMUstate", Expect::NotError, restore);
        let _ = self.inst.free_state(saved);
        if restored >= Status::Error {
            return;
        }
        self.known = known;
        let restored = self.outputs();
        if saved_values.is_some() && restored != saved_values {
            self.tally.restore_mismatches += 1;
            self.log.push(format!(
                "{:?} {}: outputs and states after restoring the state of t = {} differ: \
                 {saved_values:?} -> {restored:?}",
                self.iface, self.fmu.description.model_name, known.time
            ));
        }
    }

    fn restore_in_other_interface(&mut self, bytes: &[u8], saved_in: State) {
        let other = match self.iface {
            Interface::Cs => self
                .fmu
                .instantiate_model_exchange("other", false)
                .map(Inst::Me),
            Interface::Me => self.fmu.instantiate("other", false).map(Inst::Cs),
        };
        let mut other = other.unwrap_or_else(|e| panic!("{e}"));
        let other_iface = match self.iface {
            Interface::Cs => Interface::Me,
            Interface::Me => Interface::Cs,
        };
        let expect = if saved_in.belongs_to(other_iface) {
            Expect::NotError
        } else {
            Expect::Error
        };
        let answer = other.deserialize_state(bytes).and_then(|s| {
            let r = other.set_state(&s);
            let _ = other.free_state(s);
            r
        });
        self.judge_on("fmi2SetFMUstate (other interface)", expect, answer, true);
    }

    pub(super) fn step(&mut self) {
        // Mostly calls the state allows, so sequences get deep; sometimes anything. Model
        // exchange has more states to go through, so it keeps to them more often.
        use Call::*;
        let keep = match self.iface {
            Interface::Cs => 0.75,
            Interface::Me => 0.85,
        };
        let wanted = if self.rng.chance(keep) {
            Some(self.state())
        } else {
            None
        };
        let call = match (self.iface, wanted) {
            (Interface::Cs, Some(Instantiated)) => *self.rng.pick(&[
                Setup, Setup, SetReals, SetReals, EnterInit, Roundtrip, Logging,
            ]),
            (Interface::Me, Some(Instantiated)) => *self.rng.pick(&[
                Setup, EnterInit, EnterInit, SetReals, Roundtrip, Logging, MeArray,
            ]),
            (Interface::Cs, Some(Initialization)) => *self.rng.pick(&[
                SetReals, SetReals, GetReals, GetReals, GetOther, ExitInit, Roundtrip,
            ]),
            (Interface::Me, Some(Initialization)) => *self.rng.pick(&[
                SetReals, GetReals, GetOther, ExitInit, ExitInit, ExitInit, Roundtrip, MeArray,
                Jacobian,
            ]),
            (_, Some(StepComplete)) => *self.rng.pick(&[
                DoStep, DoStep, DoStep, DoStep, SetReals, GetReals, GetReals, GetOther, Roundtrip,
                Roundtrip, Terminate, Logging,
            ]),
            (_, Some(EventMode)) => *self.rng.pick(&[
                NewDiscreteStates,
                NewDiscreteStates,
                EnterContinuousTime,
                EnterContinuousTime,
                SetReals,
                GetReals,
                SetTime,
                EnterEvent,
                Roundtrip,
                Terminate,
                Jacobian,
                MeArray,
            ]),
            (_, Some(ContinuousTime)) => *self.rng.pick(&[
                SetTime,
                SetTime,
                SetStates,
                SetStates,
                MeArray,
                MeArray,
                MeArray,
                CompletedStep,
                CompletedStep,
                EnterEvent,
                EnterEvent,
                GetReals,
                SetReals,
                Jacobian,
                Roundtrip,
                Terminate,
            ]),
            (Interface::Cs, Some(StepFailed | Terminated | Error)) => *self
                .rng
                .pick(&[GetReals, GetOther, Reset, Reset, Terminate]),
            (Interface::Me, Some(_)) => *self.rng.pick(&[
                Reset, Reset, Reset, GetReals, GetOther, Terminate, MeArray, Jacobian, Roundtrip,
            ]),
            // Anything: for co-simulation the model-exchange calls half as often (each is
            // illegal there).
            (Interface::Cs, None) if self.rng.chance(0.5) => *self.rng.pick(&Call::EVERY[..11]),
            (_, None) => *self.rng.pick(&Call::EVERY),
        };
        match call {
            Setup => self.setup(),
            EnterInit => self.simple("fmi2EnterInitializationMode"),
            ExitInit => self.exit_initialization(),
            SetReals => self.set_reals(),
            GetReals => self.get_reals(),
            GetOther => self.get_other(),
            DoStep => self.do_step(),
            Terminate => self.simple("fmi2Terminate"),
            Reset => self.simple("fmi2Reset"),
            Roundtrip => self.state_roundtrip(),
            Logging => self.debug_logging(),
            EnterEvent => self.me_enter_event_mode(),
            NewDiscreteStates => self.me_new_discrete_states(),
            EnterContinuousTime => self.me_enter_continuous_time_mode(),
            CompletedStep => self.me_completed_integrator_step(),
            SetTime => self.me_set_time(),
            SetStates => self.me_set_states(),
            MeArray => self.me_get_array(),
            Jacobian => self.directional_derivative(),
        }
    }
}
