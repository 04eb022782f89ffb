"""A closed loop of model-exchange FMUs integrated by SciPy: an importer the project did
not write, driving FMPy's FMU2Model through the FMI 2.0 model-exchange state machine.

The system comes from an SSD (systems/<name>/SystemStructure.ssd): its components, its
connections and its parameter bindings, nothing else. The one FMU with continuous states
(the robot) is integrated with `scipy.integrate.solve_ivp` (Radau, with the Jacobian from
fmi2GetDirectionalDerivative) between events:

- time events: the earliest nextEventTime of the FMUs (the controllers' sample instants,
  the reference's stop), events within a nanosecond merged into one;
- state events: the robot's event indicators as `solve_ivp(events=...)`, terminal.

At an event every FMU is set to the event time; the FMUs concerned (those whose time event
it is, the robot at its state event, and every FMU fed by a discrete output of one of
them) enter Event Mode; the connections are propagated and fmi2NewDiscreteStates called
until no FMU asks for more; then they enter Continuous-Time Mode, which is where a sampled
controller commits its sample. Between events the robot's inputs are constant: the
controllers hold their outputs.

Run as a script to print the final posture and the timings:

    .venv/bin/python tests/python/me_loop_scipy.py [pi_loop|neural_loop] [--stop 10]
"""

import ctypes
import math
import os
import shutil
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Model
from scipy.integrate import solve_ivp

REPO_ROOT = Path(__file__).resolve().parents[2]
_TARGET = Path(os.environ.get("CARGO_TARGET_DIR", REPO_ROOT / "target"))
FMU_DIR = (_TARGET if _TARGET.is_absolute() else REPO_ROOT / _TARGET) / "fmu"
SYSTEMS = REPO_ROOT / "systems"

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
}

# The solver's tolerances. The currents' fast mode (23 us) reaches the path only through
# its integral, so their absolute tolerance is looser: over the first second 1e-4 A
# instead of 1e-6 A changes the path by less than 1e-13 m, and so does rtol 1e-6 instead
# of 1e-8, while each tightening costs steps after every jump of the motor voltages.
RTOL = 1e-8
ATOL = {"A": 1e-6}  # by the state's unit
ATOL_DEFAULT = 1e-10


def event_tolerance(t):
    """Time events this close are one event (the clock tolerance of the FMUs)."""
    return 1e-9 * max(1.0, abs(t))


def shared_parameter_file(ssd, source):
    """A binding's `source=` of a shipped SSD in the repository: the archive's
    resources/parameters/ is systems/parameters/; anything else is beside the SSD."""
    if source.startswith("resources/parameters/"):
        return SYSTEMS / "parameters" / source[len("resources/parameters/"):]
    return Path(ssd).parent / source


class System:
    """What an SSD says: components (instance -> FMU model name), connections
    (source, output, destination, input) and parameter values (instance -> {name: value})."""

    def __init__(self, ssd):
        root = ET.parse(ssd).getroot()
        system = root.find("ssd:System", NS)
        self.name = system.get("name")
        self.components, self.parameters, self.booleans, self.integers = {}, {}, {}, {}
        for comp in system.find("ssd:Elements", NS).findall("ssd:Component", NS):
            name = comp.get("name")
            self.components[name] = Path(comp.get("source")).stem
            values, booleans, integers = {}, {}, {}
            for binding in comp.findall("ssd:ParameterBindings/ssd:ParameterBinding", NS):
                sets = [binding]
                if binding.get("source"):
                    sets.append(ET.parse(shared_parameter_file(ssd, binding.get("source"))).getroot())
                for p in (p for s in sets for p in s.iterfind(".//ssv:Parameter", NS)):
                    real = p.find("ssv:Real", NS)
                    if real is not None:
                        values[p.get("name")] = float(real.get("value"))
                    elif (b := p.find("ssv:Boolean", NS)) is not None:
                        booleans[p.get("name")] = b.get("value") in ("true", "1")
                    elif (i := p.find("ssv:Integer", NS)) is not None:
                        integers[p.get("name")] = int(i.get("value"))
                    else:
                        raise NotImplementedError(f"{name}.{p.get('name')}: not a Real, Boolean or Integer")
            self.parameters[name] = values
            self.booleans[name], self.integers[name] = booleans, integers
        self.connections = [
            tuple(c.get(a + b) for a in ("start", "end") for b in ("Element", "Connector"))
            for c in system.find("ssd:Connections", NS).findall("ssd:Connection", NS)
        ]


class Unit:
    """One FMU instance in model exchange, with its states' and derivatives' references."""

    def __init__(self, name, unzipdir, md):
        self.name = name
        self.md = md
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.discrete = {v.name for v in md.modelVariables if v.variability == "discrete"}
        # fmi2CompletedIntegratorStep is never called: a step of solve_ivp is not seen
        assert not md.modelExchange.needsCompletedIntegratorStep, name
        self.fmu = FMU2Model(
            guid=md.guid,
            unzipDirectory=unzipdir,
            modelIdentifier=md.modelExchange.modelIdentifier,
            instanceName=name,
        )
        self.states = [d.variable.derivative.valueReference for d in md.derivatives]
        self.state_units = [d.variable.derivative.unit for d in md.derivatives]
        self.derivatives = [d.variable.valueReference for d in md.derivatives]
        self.nx, self.nz = len(self.states), md.numberOfEventIndicators
        self.x, self.dx, self.z = np.zeros(self.nx), np.zeros(self.nx), np.zeros(self.nz)
        self._px = self.x.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._pdx = self.dx.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self._pz = self.z.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self.next_event = None  # nextEventTime while nextEventTimeDefined

    def set_states(self, t, y):
        self.fmu.setTime(t)
        self.x[:] = y
        self.fmu.setContinuousStates(self._px, self.nx)

    def derivatives_at(self, t, y):
        self.set_states(t, y)
        self.fmu.getDerivatives(self._pdx, self.nx)
        return self.dx.copy()

    def indicators_at(self, t, y):
        self.set_states(t, y)
        self.fmu.getEventIndicators(self._pz, self.nz)
        return self.z.copy()

    def jacobian_at(self, t, y):
        """d(der x)/dx, one column per state from fmi2GetDirectionalDerivative."""
        self.set_states(t, y)
        der = self.derivatives
        return np.array([self.fmu.getDirectionalDerivative(der, [s], [1.0]) for s in self.states]).T

    def continuous_states(self):
        self.fmu.getContinuousStates(self._px, self.nx)
        return self.x.copy()


class Loop:
    """The system of `ssd` built from the FMUs in `fmu_dir`, instantiated in model exchange."""

    def __init__(self, ssd, fmu_dir=FMU_DIR):
        self.system = System(ssd)
        self.unzipped, self.units = {}, {}
        for name, model in self.system.components.items():
            if model not in self.unzipped:
                path = Path(fmu_dir) / f"{model}.fmu"
                if not path.is_file():
                    raise FileNotFoundError(f"{path}: run `cargo run --release -- package` first")
                self.unzipped[model] = (extract(path), read_model_description(path))
            self.units[name] = Unit(name, *self.unzipped[model])
        plants = [u for u in self.units.values() if u.nx > 0]
        assert len(plants) == 1, "one FMU with continuous states"
        self.plant = plants[0]
        # The connections, as value references.
        self.links = [
            (self.units[a], self.units[a].vr[out], self.units[b], self.units[b].vr[inp])
            for a, out, b, inp in self.system.connections
        ]
        # Who is fed by a discrete output of whom: their inputs jump at the source's events.
        self.fed = {name: set() for name in self.units}
        for a, out, b, _ in self.system.connections:
            if out in self.units[a].discrete:
                self.fed[a].add(b)
        self.instantiated = []
        self.counts = {"time events": 0, "state events": 0, "rhs": 0, "jac": 0}

    def close(self):
        for unit in self.instantiated:
            try:
                unit.fmu.terminate()
            except Exception:
                pass  # already in error: freeInstance only
            unit.fmu.freeInstance()
        self.instantiated = []
        for unzipdir, _ in self.unzipped.values():
            shutil.rmtree(unzipdir, ignore_errors=True)

    def propagate(self):
        """Every connection until no value changes (one pass per level of the feedthrough
        chain, plus one that sees nothing change)."""
        for _ in range(len(self.units) + 1):
            changed = False
            for src, out, dst, inp in self.links:
                (value,) = src.fmu.getReal([out])
                if dst.fmu.getReal([inp]) != [value]:
                    dst.fmu.setReal([inp], [value])
                    changed = True
            if not changed:
                return
        raise RuntimeError("the connections do not settle: an algebraic loop")

    def event_iteration(self, names):
        """fmi2NewDiscreteStates on the FMUs `names` (in Event Mode) with the connections
        propagated between, until none asks for more; then Continuous-Time Mode."""
        units = [self.units[n] for n in names]
        for _ in range(100):
            self.propagate()
            again = False
            for u in units:
                needed, terminate, _, values_changed, defined, next_time = u.fmu.newDiscreteStates()
                assert not terminate, f"{u.name} asks to terminate"
                assert not values_changed or u is self.plant, f"{u.name}: states changed"
                u.next_event = next_time if defined else None
                again |= needed
            if not again:
                break
        else:
            raise RuntimeError("the event iteration does not converge")
        for u in units:
            u.fmu.enterContinuousTimeMode()
        self.propagate()

    def concerned(self, first):
        """`first` and, transitively, every FMU fed by a discrete output of one of them."""
        names, todo = set(first), list(first)
        while todo:
            for b in self.fed[todo.pop()]:
                if b not in names:
                    names.add(b)
                    todo.append(b)
        return [n for n in self.units if n in names]  # in the SSD's order

    def run(self, stop_time, record, rtol=RTOL, atol=None, parameters=None):
        """Integrates from 0 to `stop_time`, with `parameters` ({instance: {name: value}})
        over the SSD's bindings. Returns {"time", "event", *record}: one row at t = 0 after
        initialization and one after every event (its time, and 1 for a time event, 2 for a
        state event), the values read once the event is over; a last one at the stop time
        (0) unless an event is there."""
        if atol is None:
            atol = np.array([ATOL.get(u, ATOL_DEFAULT) for u in self.plant.state_units])
        for name, unit in self.units.items():
            unit.fmu.instantiate(visible=False, loggingOn=False)
            self.instantiated.append(unit)
            values = {**self.system.parameters.get(name, {}), **(parameters or {}).get(name, {})}
            if values:
                unit.fmu.setReal([unit.vr[n] for n in values], list(values.values()))
            for setter, typed in ((unit.fmu.setBoolean, self.system.booleans),
                                  (unit.fmu.setInteger, self.system.integers)):
                if typed.get(name):
                    setter([unit.vr[n] for n in typed[name]], list(typed[name].values()))
        for unit in self.units.values():
            unit.fmu.setupExperiment(tolerance=rtol, startTime=0.0, stopTime=stop_time)
            unit.fmu.enterInitializationMode()
        self.propagate()
        for unit in self.units.values():
            unit.fmu.exitInitializationMode()
        self.event_iteration(list(self.units))  # Event Mode after initialization

        reads = [(self.units[full.split(".", 1)[0]], full.split(".", 1)[1]) for full in record]
        rows = []

        def sample(t, kind):
            rows.append([t, kind] + [u.fmu.getReal([u.vr[v]])[0] for u, v in reads])

        sample(0.0, 0)
        plant = self.plant
        x = plant.continuous_states()
        t = 0.0
        last_crossing = None  # (indicator, direction) of the state event just handled

        def rhs(t, y):
            self.counts["rhs"] += 1
            return plant.derivatives_at(t, y)

        def jac(t, y):
            self.counts["jac"] += 1
            return plant.jacobian_at(t, y)

        while True:
            nexts = [u.next_event for u in self.units.values() if u.next_event is not None]
            t_next = min([stop_time] + nexts)
            events = self._state_events(t, x, last_crossing)
            sol = solve_ivp(rhs, (t, t_next), x, method="Radau", jac=jac, rtol=rtol, atol=atol,
                            events=[e for e, _ in events] or None)
            if sol.status < 0:
                raise RuntimeError(f"solve_ivp at t = {t}: {sol.message}")
            crossed = [(k, j) for k, (te, (_, j)) in enumerate(zip(sol.t_events or [], events))
                       if len(te)]
            if sol.status == 1:
                k, j = crossed[0]
                t, x = float(sol.t_events[k][0]), sol.y_events[k][0].copy()
                # The direction it crossed in: the one it was restricted to, else away
                # from its sign at the start of the segment.
                g = events[k][0]
                last_crossing = (j, g.direction or -math.copysign(1.0, g.start))
                first = [plant.name]
                self.counts["state events"] += 1
                kind = 2
            else:
                t, x = t_next, sol.y[:, -1].copy()
                last_crossing = None
                tol = event_tolerance(t)
                first = [n for n, u in self.units.items()
                         if u.next_event is not None and u.next_event <= t + tol]
                if not first:  # the stop time, no event there
                    plant.set_states(t, x)
                    sample(t, 0)
                    break
                self.counts["time events"] += 1
                kind = 1
            for unit in self.units.values():
                unit.fmu.setTime(t)
            plant.set_states(t, x)
            names = self.concerned(first)
            for n in names:
                self.units[n].fmu.enterEventMode()
            self.event_iteration(names)
            x = plant.continuous_states()
            sample(t, kind)
            if t >= stop_time - event_tolerance(stop_time):
                break
        names = ["time", "event", *record]
        data = np.array(rows)
        return {n: data[:, i] for i, n in enumerate(names)}

    def _state_events(self, t, x, last_crossing):
        """The robot's event indicators as terminal solve_ivp events. One exactly zero here
        is left out (an input-only indicator at its bound: it cannot move before the next
        event, and SciPy would see 0 -> 0 as a crossing); the one just crossed counts only
        when it crosses back."""
        plant = self.plant
        z0 = plant.indicators_at(t, x)
        cache = {}

        def indicators(s, y):
            key = (s, y.tobytes())
            if key not in cache:
                cache.clear()
                cache[key] = plant.indicators_at(s, y)
            return cache[key]

        events = []
        for j in range(plant.nz):
            if z0[j] == 0.0 and (last_crossing is None or last_crossing[0] != j):
                continue

            def g(s, y, j=j):
                return indicators(s, y)[j]

            g.terminal = True
            g.start = z0[j]
            g.direction = -last_crossing[1] if last_crossing and last_crossing[0] == j else 0.0
            events.append((g, j))
        return events


def run_system(name, stop_time=10.0, record=("robot.x", "robot.y", "robot.phi"), fmu_dir=FMU_DIR,
               timings=None, **options):
    """The loop of systems/<name>/SystemStructure.ssd from 0 to `stop_time` (see
    `Loop.run` for the options). If `timings` is a dict it receives the seconds of the run
    and the counts of events and of right-hand side and Jacobian evaluations."""
    started = time.perf_counter()
    loop = Loop(SYSTEMS / name / "SystemStructure.ssd", fmu_dir)
    try:
        result = loop.run(stop_time, list(record), **options)
    finally:
        loop.close()
    if timings is not None:
        timings.update(loop.counts, seconds=time.perf_counter() - started)
    return result


def main():
    import argparse

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("system", nargs="?", default="pi_loop")
    parser.add_argument("--stop", default=10.0, type=float)
    args = parser.parse_args()
    timings = {}
    r = run_system(args.system, args.stop, timings=timings)
    print(f"t = {r['time'][-1]:g} s: x = {r['robot.x'][-1]:.9f} m, y = {r['robot.y'][-1]:.9f} m, "
          f"phi = {r['robot.phi'][-1]:.9f} rad")
    print(timings)


if __name__ == "__main__":
    main()
