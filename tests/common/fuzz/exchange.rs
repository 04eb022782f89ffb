//! The fuzzer's model-exchange calls (FMI 2.0.4 section 3.2.3): the state vector, the
//! event indicators and nominals read with arrays of the declared length, one off or NULL;
//! states and time set; Event Mode, the event iteration, Continuous-Time Mode and
//! completed integrator steps; directional derivatives. A co-simulation sequence makes
//! them too, and each must be refused there.

use std::ptr::{null, null_mut};

use diffdrive::fmi2::types::*;

use super::*;

impl Run<'_> {
    fn draw_shape(&mut self, n: usize) -> Shape {
        match self.rng.below(12) {
            0 => Shape::OneMore,
            1 if n > 0 => Shape::OneLess,
            2 => Shape::Null,
            _ => Shape::Right,
        }
    }

    /// The count a shape passes, and whether the arguments are good: NULL is good only
    /// with n = 0.
    fn shaped(shape: Shape, n: usize) -> (usize, bool) {
        match shape {
            Shape::Right => (n, true),
            Shape::OneMore => (n + 1, false),
            Shape::OneLess => (n - 1, false),
            Shape::Null => (n, n == 0),
        }
    }

    /// fmi2GetContinuousStates, GetDerivatives, GetEventIndicators or
    /// GetNominalsOfContinuousStates, with an array of the declared length, one off, or
    /// NULL.
    pub(super) fn me_get_array(&mut self) {
        let (nx, ni) = (self.ports.nx(), self.ports.ni);
        type Get = unsafe extern "C" fn(fmi2Component, *mut fmi2Real, usize) -> fmi2Status;
        let (function, n, get, reads_model): (&'static str, usize, Get, bool) =
            match self.rng.below(4) {
                0 => (
                    "fmi2GetContinuousStates",
                    nx,
                    self.me_api().fmi2GetContinuousStates,
                    false,
                ),
                1 => (
                    "fmi2GetDerivatives",
                    nx,
                    self.me_api().fmi2GetDerivatives,
                    true,
                ),
                2 => (
                    "fmi2GetEventIndicators",
                    ni,
                    self.me_api().fmi2GetEventIndicators,
                    true,
                ),
                _ => (
                    "fmi2GetNominalsOfContinuousStates",
                    nx,
                    self.me_api().fmi2GetNominalsOfContinuousStates,
                    false,
                ),
            };
        let shape = self.draw_shape(n);
        let (count, good) = Self::shaped(shape, n);
        let mut buffer = vec![0.0; count + 1];
        let ptr = if shape == Shape::Null {
            null_mut()
        } else {
            buffer.as_mut_ptr()
        };
        let expect = if !self.legal(function) || !good {
            Expect::Error
        } else if reads_model {
            self.reading()
        } else {
            Expect::NotError
        };
        // SAFETY: a live component; `ptr` is NULL or holds count + 1 writable Reals.
        let answer = self.raw(function, |_, _, c| unsafe { get(c, ptr, count) });
        self.judge(function, expect, answer);
    }

    /// The continuous states now, when they can be read; zeros otherwise.
    fn current_states(&mut self) -> Vec<f64> {
        let nx = self.ports.nx();
        let mut x = vec![0.0; nx];
        if self.legal("fmi2GetContinuousStates") {
            let get = self.me_api().fmi2GetContinuousStates;
            // SAFETY: a live component; x holds nx writable Reals.
            let answer = self.raw("fmi2GetContinuousStates", |_, _, c| unsafe {
                get(c, x.as_mut_ptr(), nx)
            });
            if answer.is_err() {
                x.fill(0.0);
                // A refused read leaves the FMU in Error: keep the oracle with it.
                self.set_state(Error);
            }
        }
        x
    }

    pub(super) fn me_set_states(&mut self) {
        const F: &str = "fmi2SetContinuousStates";
        let nx = self.ports.nx();
        let mut x = self.current_states();
        let class = match self.rng.below(10) {
            0 if nx > 0 => {
                x[self.rng.below(nx)] = *self.rng.pick(&[f64::NAN, f64::INFINITY]);
                Value::Bad
            }
            1 if nx > 0 => {
                x[self.rng.below(nx)] = 1e300;
                Value::Maybe
            }
            _ => {
                for v in &mut x {
                    *v = *v * (1.0 + 0.05 * (self.rng.below(5) as f64 - 2.0))
                        + 1e-3 * (self.rng.below(3) as f64 - 1.0);
                }
                Value::Good
            }
        };
        let shape = self.draw_shape(nx);
        let (count, good) = Self::shaped(shape, nx);
        x.resize(count + 1, 0.0);
        let ptr = if shape == Shape::Null {
            null()
        } else {
            x.as_ptr()
        };
        let expect = match (self.legal(F), good, class) {
            (false, _, _) | (_, false, _) => Expect::Error,
            (true, true, Value::Bad) => Expect::Refused,
            (true, true, _) => Expect::NotError,
        };
        let set = self.me_api().fmi2SetContinuousStates;
        // SAFETY: a live component; `ptr` is NULL or holds count + 1 Reals.
        let answer = self.raw(F, |_, _, c| unsafe { set(c, ptr, count) });
        if self.judge(F, expect, answer) < Status::Discard && class == Value::Maybe {
            self.known.wild = true;
        }
    }

    pub(super) fn me_set_time(&mut self) {
        const F: &str = "fmi2SetTime";
        let now = self.known.time;
        let next = self.known.next_event;
        let t = match self.rng.below(10) {
            0 => now - 1e-3,
            1 => *self.rng.pick(&[f64::NAN, f64::INFINITY, 1e16]),
            2 | 3 => next.unwrap_or(now + 1e-3),
            _ => now + *self.rng.pick(&[1e-5, 1e-4, 1e-3, 5e-3]),
        };
        let tolerance = 1e-9 * t.abs().max(1.0);
        // Up to the next time event the importer knows of, time moves freely; back in
        // time (a rejected step), past an event not handled or far out, the FMU may
        // refuse.
        let within = self.known.events_known
            && t >= now
            && next.is_none_or(|te| t <= te + tolerance)
            && t.abs() < 1e9;
        let expect = if !self.legal(F) {
            Expect::Error
        } else if !t.is_finite() {
            Expect::Refused
        } else if within {
            self.reading()
        } else {
            Expect::Any
        };
        let set = self.me_api().fmi2SetTime;
        // SAFETY: a live component; the time is a plain value.
        let answer = self.raw(F, |_, _, c| unsafe { set(c, t) });
        if self.judge(F, expect, answer) < Status::Discard {
            self.known.time = t;
            if !within {
                self.known.events_known = false;
            }
        }
    }

    pub(super) fn me_enter_event_mode(&mut self) {
        const F: &str = "fmi2EnterEventMode";
        let expect = self.expect_if_legal(F, Expect::NotError);
        let enter = self.me_api().fmi2EnterEventMode;
        // SAFETY: a live component.
        let answer = self.raw(F, |_, _, c| unsafe { enter(c) });
        if self.judge(F, expect, answer) < Status::Error {
            self.set_state(EventMode);
        }
    }

    pub(super) fn me_new_discrete_states(&mut self) {
        const F: &str = "fmi2NewDiscreteStates";
        let null_info = self.rng.chance(0.05);
        let expect = if !self.legal(F) || null_info {
            Expect::Error
        } else {
            self.reading()
        };
        let mut info = fmi2EventInfo::default();
        let ptr: *mut fmi2EventInfo = if null_info { null_mut() } else { &mut info };
        let update = self.me_api().fmi2NewDiscreteStates;
        // SAFETY: a live component; `ptr` is NULL or a writable fmi2EventInfo.
        let answer = self.raw(F, |_, _, c| unsafe { update(c, ptr) });
        if self.judge(F, expect, answer) < Status::Error {
            self.known.next_event = (info.nextEventTimeDefined != 0).then_some(info.nextEventTime);
            self.known.events_known = true;
        }
    }

    pub(super) fn me_enter_continuous_time_mode(&mut self) {
        const F: &str = "fmi2EnterContinuousTimeMode";
        let expect = self.expect_if_legal(F, self.reading());
        let enter = self.me_api().fmi2EnterContinuousTimeMode;
        // SAFETY: a live component.
        let answer = self.raw(F, |_, _, c| unsafe { enter(c) });
        if self.judge(F, expect, answer) < Status::Error {
            self.set_state(ContinuousTime);
        }
    }

    pub(super) fn me_completed_integrator_step(&mut self) {
        const F: &str = "fmi2CompletedIntegratorStep";
        let null_flag = self.rng.chance(0.05);
        let expect = if !self.legal(F) || null_flag {
            Expect::Error
        } else {
            Expect::NotError
        };
        let (mut enter, mut terminate) = (0, 0);
        let enter_ptr: *mut fmi2Boolean = if null_flag { null_mut() } else { &mut enter };
        let done = self.me_api().fmi2CompletedIntegratorStep;
        // SAFETY: a live component; `enter_ptr` is NULL or writable, `terminate` writable.
        let answer = self.raw(F, |_, _, c| unsafe {
            done(c, fmi2True, enter_ptr, &mut terminate)
        });
        self.judge(F, expect, answer);
    }

    /// fmi2GetDirectionalDerivative of derivatives and outputs by states and inputs;
    /// sometimes a reference that is neither, or a NaN seed.
    pub(super) fn directional_derivative(&mut self) {
        const F: &str = "fmi2GetDirectionalDerivative";
        let pick_some = |rng: &mut Rng, from: &[u32]| -> Vec<u32> {
            if from.is_empty() {
                return Vec::new();
            }
            (0..1 + rng.below(from.len().min(3)))
                .map(|_| *rng.pick(from))
                .collect()
        };
        let unknowns_from: Vec<u32> =
            [&self.ports.derivatives[..], &self.ports.outputs[..]].concat();
        let knowns_from: Vec<u32> = [&self.ports.states[..], &self.ports.inputs[..]].concat();
        let mut unknowns = pick_some(&mut self.rng, &unknowns_from);
        let mut knowns = pick_some(&mut self.rng, &knowns_from);
        let mut seed: Vec<f64> = knowns.iter().map(|_| 1.0).collect();
        let mut bad = false;
        match self.rng.below(10) {
            0 => {
                unknowns.push(999_999);
                bad = true;
            }
            1 => {
                // A derivative (a local) or no variable at all is no known.
                let not_known = self.ports.derivatives.first().copied().unwrap_or(999_999);
                knowns.push(*self.rng.pick(&[not_known, 999_999]));
                seed.push(1.0);
                bad = true;
            }
            2 if !seed.is_empty() => {
                seed[0] = f64::NAN;
                bad = true;
            }
            _ => {}
        }
        let provided = self.iface == Interface::Me && self.ports.me_jacobian;
        let expect = if !self.legal(F) || !provided || bad || unknowns.is_empty() {
            // Without a Jacobian (co-simulation, the controllers) every call is an
            // error; with one, an empty request is no call at all.
            if provided && self.legal(F) && !bad {
                Expect::NotError
            } else {
                Expect::Error
            }
        } else {
            self.reading()
        };
        let mut out = vec![0.0; unknowns.len()];
        let answer = self
            .inst
            .get_directional_derivative(&unknowns, &knowns, &seed, &mut out);
        self.judge(F, expect, answer);
    }
}
