"""The execution: a system's FMUs, the clock, an algorithm, observers and
manipulators (after libcosim's ``cosim::execution``).

Layers: :mod:`ssp.description` reads the description into a plain data model;
:mod:`ssp.cosim.layout` lays out the signal vector and the units
(:mod:`ssp.cosim.units`); a :class:`Simulation` owns them, the FMU instances
(:mod:`ssp.cosim.instances`) and the clock, and runs them with an algorithm
(:mod:`ssp.cosim.algorithms`); observers (:mod:`ssp.cosim.observers`) watch each
recorded communication point and manipulators (:mod:`ssp.cosim.manipulators`) change
variables before a step.

Stepping counts integer steps: t_k = t0 + k h, never an accumulated float
(:mod:`ssp.cosim.timeline`). Each doStep gets the step t_{k+1} - t_k of those doubles, as
libcosim does, so an FMU that adds up its steps lands on the communication points. The
run ends at the last communication point not after the stop time.

Initialisation (FMI 2.0; FMI 1.0 and 3.0 as :mod:`ssp.cosim.slaves` maps them):
instantiate, setupExperiment, enterInitializationMode, set parameters (FMU defaults
stand; then the .ssd/.ssv bindings in order; then ``Settings.params``), exchange the
connected values read in initialisation mode (as libcosim does), then the algorithm
takes the FMUs out of initialisation mode and reads the outputs at t0.

The built-in algorithms step FMI 2.0 co-simulation FMUs in process through the
compiled step loop (:mod:`ssp.cosim.stepper`): the same calls with the same arguments
in C, a segment of steps at a time, bit-identical to the Python loop, which runs
everything else (and all of it with ``Settings(compiled_loop=False)``). Observers then
get the rows of a segment at once (:meth:`ssp.cosim.observers.Observer.steps_complete`).

Scenario changes (:mod:`ssp.cosim.scenario`, ``Settings.scenario``) run as a
manipulator: set before the step that starts at their communication point t_k, so row
k still holds the outputs computed without them and the step [t_k, t_k + h] is the
first to use them.

Recording: row k holds every output at t_k (plus each connected input, equal to the
output it is connected to at t_k). An FMU that fails ends the run: the rows up to the
last completed step are kept and a :class:`SimulationError` names the component and
the time. Failing means any status above fmi2Warning from any FMI call, or a
non-finite output (never recorded, never passed on); an fmi2Warning is logged once
per component (logger ``ssp.cosim.execution``, level WARNING) and the run goes on. A
failure during initialisation is the FMU refusing its parameters or being unusable:
bad input (:class:`InitializationError`), no rows.

An FMU that asks to end the simulation (:mod:`ssp.cosim.slaves`: FMI 3.0's
``terminateSimulation``, FMI 2.0's fmi2Discard with fmi2Terminated) ends the run as a
normal stop: the step it asked in is completed by every FMU and recorded (recorded
point or not), and the run ends there; an FMU that reached less than the whole step
ends the run at the step's start instead (its row is the last). One note (logger
``ssp.cosim.execution``, level INFO) names the component and the times;
``Simulation.ended_early`` and the recorder's ``ended_early`` hold (component, time),
None for a run that reached its stop time.
"""
from __future__ import annotations

import functools
import logging

import numpy as np

from ..description.interface import connection_links, read_interfaces
from ..description.model import System
from ..description.plans import connector_values, resolve_parameters
from ..errors import InitializationError, Interrupted, SimulationError
from . import observers
from . import stepper as stepper_module
from .algorithms import make_algorithm
from .instances import Instances
from .interrupts import Interrupts
from .layout import lay_out
from .manipulators import Components, Manipulator, scenario_changes
from .observers import Observer, Progress, Recorder, Signals
from .scenario import schedule
from .settings import Settings, check_isolation, experiment_times, recorded_steps
from .timeline import communication_points
from .units import StatusError, Unit

logger = logging.getLogger(__name__)

STATUS_NAMES = {1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal",
                5: "fmi2Pending"}
_WHERE = {"fmi2DoStep": "in the step", "fmi2SetReal": "in fmi2SetReal before the step",
          "fmi2GetReal": "in fmi2GetReal after the step",
          # the typed exchange (ssp.cosim.exchange), any FMI version
          "doStep": "in the step", "setInputs": "in setting its inputs before the step",
          "getOutputs": "in getting its outputs after the step"}


class Simulation:
    """A system ready to instantiate, initialise and step: the execution.

    ``with Simulation(system, settings) as sim: sim.run()``; ``sim.result`` is the
    recorder (:class:`ssp.cosim.observers.Recorder`) after the run. Before the run,
    :meth:`add_observer` and :meth:`add_manipulator` add what watches and what changes
    it. Everything in ``settings`` is checked here, before any FMU is loaded.

    The clock: ``t0``, ``stop``, ``h``, ``n_steps``, ``times`` (the communication points)
    and ``recorded`` (the step indices observers see). The components: ``units``
    ({component: :class:`ssp.cosim.units.Unit`}, .ssd order), ``interfaces`` and
    ``plan`` (the parameter values each gets); ``algorithm`` steps them in ``order``.
    """

    def __init__(self, system: System, settings: Settings | None = None):
        self.system = system
        self.settings = settings or Settings()
        self.algorithm = make_algorithm(self.settings.algorithm)
        check_isolation(self.settings)
        self.t0, self.stop, self.h, self.n_steps = experiment_times(system, self.settings)
        self.interfaces = read_interfaces(system)
        self.links = connection_links(system, self.interfaces)
        self.plan = resolve_parameters(system, self.interfaces, self.settings.params)
        # the values of the system's connectors (recorded as columns of their own)
        self.values = connector_values(system, self.settings.params)
        layout = lay_out(system, self.interfaces, self.links, self.settings.record,
                         self.values)
        self.columns, self.column_index = layout.columns, layout.column_index
        self.y, self.connected_inputs = layout.y, layout.connected_inputs
        self.units: dict[str, Unit] = layout.units
        self._recorded_columns = layout.recorded(system, self.settings.record)
        self.recorded = recorded_steps(self.settings, self.h, self.n_steps)
        self.times = communication_points(self.t0, self.h, self.n_steps)
        self.instances = Instances(self.units, self.interfaces, self.settings)
        self._instantiated = False
        self._initialized = False
        self._warned_units: set[str] = set()
        self._endings: list[tuple[Unit, float, float]] = []  # (unit, t, reached)
        self.ended_early: tuple[str, float] | None = None
        self._observers: list[Observer] = []
        self._manipulators: list[Manipulator] = []
        self.result = None
        # scenario changes by step index, applied before the step (checked here, before
        # any FMU is loaded)
        self.events: dict[int, tuple] = {}
        if self.settings.scenario is not None:
            self.events = schedule(self.settings.scenario, self.interfaces, self.plan,
                                   self.h, self.n_steps)
            self.add_manipulator(scenario_changes(self.events))
        self.algorithm.setup(self)
        self.order = [unit.name for unit in self.algorithm.units]

    # -- what watches and what changes the run ---------------------------------------

    def add_observer(self, observer: Observer) -> Observer:
        """Call ``observer`` back during the run (added before :meth:`run`)."""
        self._observers.append(observer)
        return observer

    def add_manipulator(self, manipulator: Manipulator) -> Manipulator:
        """Let ``manipulator`` change variables before the steps it asks for."""
        self._manipulators.append(manipulator)
        return manipulator

    def signals(self) -> Signals:
        """The recorded columns and their current values, as observers see them."""
        names, index = self._recorded_columns
        return Signals(names, index, self.y, self.times[self.recorded], self.recorded)

    # -- life cycle ---------------------------------------------------------------

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def instantiate(self) -> None:
        """Unzip, load and instantiate every FMU."""
        self._instantiated = True
        self.instances.instantiate(self.t0)

    def close(self) -> None:
        """Terminate and free every instance and remove the unzipped FMUs
        (:meth:`ssp.cosim.instances.Instances.close`)."""
        self.instances.close()

    # -- initialisation -----------------------------------------------------------

    def _init_call(self, name: str, what: str, action, *args, **kwargs) -> None:
        """One call of the initialisation: a failure is bad input."""
        self.instances.call(name, what, self.t0, action, *args, error=InitializationError,
                            **kwargs)

    def initialize(self) -> None:
        """Initialise every FMU; afterwards ``self.y`` holds the outputs at t0."""
        if self._initialized:
            raise RuntimeError("the simulation is initialised already")
        self._initialized = True
        if not self._instantiated:
            self.instantiate()
        t0 = self.t0
        for name, unit in self.units.items():
            self._init_call(name, "setupExperiment", unit.adapter.setup_experiment, t0)
            self._init_call(name, "enterInitializationMode", unit.adapter.enter_initialization)
            self._set_parameters(name)
        # the exchange in initialisation mode, with the values the FMUs report there
        for _ in range(len(self.units)):
            for name, unit in self.units.items():
                self._init_call(name, "getReal (initialisation)", unit.read_outputs)
            for name, unit in self.units.items():
                self._init_call(name, "setReal (initialisation)", unit.write_inputs)
        self.algorithm.initialize(self)

    def _set_parameters(self, name: str) -> None:
        slave = self.units[name].adapter
        for var, value in self.plan[name]:
            self.instances.call(name, f"setting '{var.name}' = {value!r}", self.t0,
                                slave.set, var.kind, [var.vr], [value],
                                error=InitializationError,
                                message=f"rejected parameter '{var.name}' = {value!r}")

    # the calls an algorithm makes to finish the initialisation

    def write_inputs(self, name: str) -> None:
        """Set the connected inputs of ``name`` from the current outputs."""
        self._init_call(name, "setReal (initialisation)", self.units[name].write_inputs)

    def leave_initialization(self, name: str) -> None:
        """exitInitializationMode of ``name``."""
        unit = self.units[name]
        rejected = ("rejected its parameters in exitInitializationMode" if self.plan[name]
                    else None)
        self._init_call(name, "exitInitializationMode", unit.adapter.exit_initialization,
                        message=rejected)

    def read_outputs(self, name: str) -> None:
        """Read the outputs at t0 of ``name`` (after it left initialisation mode); a
        non-finite one is an :class:`InitializationError`."""
        unit = self.units[name]
        self._init_call(name, "getReal", unit.read_outputs)
        self.check_finite(unit, self.t0, None, error=InitializationError)

    def exchange_late_inputs(self) -> None:
        """An FMI 1.0 FMU that could not be read before fmiInitializeSlave took no part
        in the exchange in initialisation mode; repeat that exchange at t0 for the
        inputs of such FMUs (FMI 1.0 allows setting inputs before the first step)."""
        late = [u for u in self.units.values() if getattr(u, "missed_init", False)]
        if not late:
            return
        for _ in range(len(self.units)):
            for name, unit in self.units.items():
                self._init_call(name, "get outputs (t0)", unit.read_outputs)
            for unit in late:
                self._init_call(unit.name, "set inputs (t0)", unit.write_inputs)

    def check_finite(self, unit: Unit, t: float, last_good, error=SimulationError) -> None:
        """Stop with an error naming the first non-finite output of ``unit`` at ``t``."""
        if _all_finite(unit.out_view, unit.out_zeros):
            return
        bad = int(np.flatnonzero(~np.isfinite(unit.out_view))[0])
        value = float(unit.out_view[bad])
        raise error(
            f"component '{unit.name}' ({unit.interface.path.name}) returned the non-finite "
            f"output '{unit.outputs[bad].name}' = {value!r} at t = {t:.6g} s",
            unit.name, t, last_good)

    # -- values -------------------------------------------------------------------

    def read(self, component: str, name: str):
        """Read one variable back through the FMU (any type)."""
        return self.instances.read(component, name)

    def set_variable(self, component: str, name: str, value, t: float,
                     what: str = "setting") -> None:
        """Set one variable before the step from ``t`` (a manipulator's change)."""
        self.instances.set(component, name, value, t, what)

    # -- stepping -----------------------------------------------------------------

    def _status(self, unit: Unit, function: str, status: int, t: float) -> None:
        """A status other than fmi2OK from ``function`` in the step from ``t``: a warning
        is logged (once per component) and the run goes on; anything else stops it."""
        if status != 1:
            raise StatusError(unit, function, status)
        self._warned(unit, function, t)

    def _warned(self, unit: Unit, function: str, t: float) -> None:
        """Log an fmi2Warning of ``unit`` once and go on."""
        if unit.name in self._warned_units:
            return
        self._warned_units.add(unit.name)
        log = self.instances.log
        detail = log.last_warning(unit.name) if log else None
        logger.warning("component '%s' (%s) returned fmi2Warning from %s at t = %.6g s%s; "
                       "further warnings of it are not reported", unit.name,
                       unit.interface.path.name, function, t,
                       f": {detail}" if detail else "")

    def _end(self, unit: Unit, t: float, reached: float) -> None:
        """``unit`` asked to end the simulation in the step from ``t``, at ``reached``:
        the step goes on for the others, and the run ends after it."""
        self._endings.append((unit, t, reached))

    def run(self, recorder: Recorder | None = None) -> Recorder:
        """Initialise and run to the stop time, or to the time an FMU asks to end the
        simulation at (``ended_early``); returns the recorder with every row."""
        recorder = recorder if recorder is not None else Recorder()
        recorder.ended_early = None
        self.result = recorder
        if not self._initialized:
            self.initialize()
        watchers = [recorder, *self._observers]
        bar = observers.progress_bar(self.n_steps, self.settings.progress)
        if bar is not None:
            watchers.append(Progress(bar, self.n_steps))
        interrupts = Interrupts()
        times = self.times.tolist()
        try:
            with interrupts:
                self._loop(watchers, times, interrupts)
        except (StatusError, SimulationError) as failure:
            if isinstance(failure, StatusError):  # before anything else: close() needs it
                failure.unit.status = max(failure.unit.status, failure.status)
            if interrupts.seen:  # a signal inside an FMU's Python: it reports a failure
                raise Interrupted(interrupts.seen) from None
            if isinstance(failure, SimulationError):
                raise
            raise self._step_failure(failure, times[failure.step]) from None
        finally:
            for watcher in watchers:
                watcher.simulation_ended()
        return recorder

    def _loop(self, watchers: list[Observer], times: list[float], interrupts) -> None:
        """Tell the observers and manipulators the run starts, then step to the end."""
        signals = self.signals()
        for watcher in watchers:
            watcher.simulation_initialized(signals)
        notify = _one_call([w.step_complete for w in watchers])
        components = Components(self)
        act_at = [False] * self.n_steps
        for manipulator in self._manipulators:
            manipulator.simulation_initialized(components)
            due = manipulator.steps(self.n_steps)
            for k in (range(self.n_steps) if due is None else due):
                act_at[k] = True
        commence = _one_call([m.step_commencing for m in self._manipulators])
        record_at = np.zeros(self.n_steps + 1, dtype=bool)
        record_at[self.recorded] = True
        self._record_at = record_at
        record_at = record_at.tolist()
        for unit in self.units.values():
            unit.bind_calls(self._status, self._end)
        stepper, note = stepper_module.compiled_loop(self, record_at)
        if note:
            _note_once(note)
        if stepper is not None:
            self._compiled(stepper, watchers, notify, commence, act_at, times)
            return
        step = self.algorithm.step
        steps = np.diff(self.times).tolist()
        endings = self._endings
        k = 0
        try:
            for k in range(self.n_steps):
                if act_at[k]:
                    commence(k, times[k])
                recorded = record_at[k + 1]
                step(times[k], steps[k], times[k + 1], recorded)
                if endings:
                    self._stop_early(k, times[k + 1], recorded, notify)
                    return
                if recorded:
                    notify(k + 1, times[k + 1])
        except StatusError as failure:
            failure.step = k
            raise

    def _compiled(self, stepper, watchers, notify, commence, act_at, times) -> None:
        """:meth:`_loop`'s steps in C (:mod:`ssp.cosim.stepper`), a segment at a time.

        A segment runs from a step at which the manipulators act (called first, as in
        the Python loop) to before the next such step, to the end, for SEGMENT_STEPS
        steps or for SEGMENT_SECONDS. After each call of the C the recorded rows it
        completed go to the observers (:meth:`Observer.steps_complete`) before anything
        else happens, so a failure keeps the rows of the Python loop. A call that
        stopped at a status other than fmi2OK goes to the unit's handlers as in the
        Python loop (after a warning, or an FMU's request to end the simulation, the C
        resumes with the next call; with such a request the step is the segment's
        last); one that stopped at a non-finite output goes to :meth:`check_finite`,
        which raises its error."""
        n = self.n_steps
        acts = [k for k in range(n) if act_at[k]] + [n]
        deliver = _deliver(watchers, self.y)
        endings = self._endings
        steps = stepper.steps
        k = 0
        next_act = 0
        try:
            while k < n:
                if act_at[k]:
                    commence(k, times[k])
                while acts[next_act] <= k:
                    next_act += 1
                k_end = min(n, k + stepper_module.SEGMENT_STEPS, acts[next_act])
                pos = 0
                while True:
                    first = k
                    try:
                        stop = stepper.run(k, pos, k_end)
                    except KeyboardInterrupt:  # a signal as the C returned: keep its rows
                        self._hand_over(stepper, first, deliver, False)
                        raise
                    k = stop.k
                    self._hand_over(stepper, first, deliver, stop.done and bool(endings))
                    if stop.done:
                        break
                    self._compiled_stop(stepper, stop, times, steps)
                    pos = stop.pos + 1
                    if endings:
                        k_end = k + 1  # the step goes on for the others, then the run ends
                if endings:
                    self._stop_early(k - 1, times[k], bool(self._record_at[k]), notify)
                    return
        except StatusError as failure:
            failure.step = k
            raise

    def _hand_over(self, stepper, first: int, deliver, ending: bool) -> None:
        """Give the observers the rows of the C's last call (from step ``first``), once;
        with ``ending`` (the call completed the step an FMU asked to end the
        simulation in) without the row of that step, which :meth:`_stop_early` gives."""
        rows, stepper.stop.rows = stepper.stop.rows, 0
        if ending and rows and self._record_at[stepper.stop.k]:
            rows -= 1
        if rows:
            lo = int(np.searchsorted(self.recorded, first + 1))
            points = self.recorded[lo:lo + rows]
            deliver(points, self.times[points], stepper.rows[:rows])

    def _compiled_stop(self, stepper, stop, times, steps) -> None:
        """The call the C stopped at, handled as the Python loop handles it."""
        unit, k = stepper.units[stop.unit], stop.k
        t = times[k]
        if stop.what == stepper_module.SET:
            unit.on_status(unit, "fmi2SetReal", stop.status, t)
        elif stop.what == stepper_module.STEP:
            unit.step_status(stop.status, t, float(steps[k]))
        elif stop.what == stepper_module.GET:
            unit.on_status(unit, "fmi2GetReal", stop.status, t)
        else:
            self.check_finite(unit, times[k + 1], t)

    def _stop_early(self, k: int, t_next: float, recorded: bool, notify) -> None:
        """End the run after step ``k``, which an FMU asked to end the simulation in.

        An FMU that reached the end of the step ends the run there, with the row of
        ``t_next`` (recorded point or not). One that reached less (FMI 2.0's
        fmi2LastSuccessfulTime before ``t_next``; a pythonfmu FMU whose do_step
        returned False reports the start of the step) ends it at the step's start,
        whose row is the last: the values after the step are not those of one time.
        One note per FMU that asked."""
        t = float(self.times[k])
        slack = 1e-9 * max(1.0, abs(t_next))
        ends = [(unit, t_from, reached, t_next if reached >= t_next - slack else t)
                for unit, t_from, reached in self._endings]
        end = min(e for *_, e in ends)
        if end == t_next:
            if not recorded:  # outputs only read at recorded points: read them now
                for unit in self.units.values():
                    unit.get_outputs(t, True)
            notify(k + 1, t_next)
        first = next(unit for unit, *_, e in ends if e == end)
        self.ended_early = (first.name, float(end))
        self.result.ended_early = self.ended_early
        for unit, t_from, reached, _ in ends:
            logger.info("component '%s' (%s) asked to end the simulation in the step from "
                        "t = %.6g s (reached t = %.6g s); the run ends at t = %.6g s",
                        unit.name, unit.interface.path.name, t_from, reached, end)

    def _step_failure(self, failure: StatusError, t: float) -> SimulationError:
        """The error of a failed FMI call in the step from ``t``, with the FMU's message."""
        unit = failure.unit
        name = STATUS_NAMES.get(failure.status, f"status {failure.status}")
        log = self.instances.log
        detail = log.last_error(unit.name) or f"{failure.function} returned {name}"
        return SimulationError(
            f"component '{unit.name}' ({unit.interface.path.name}) failed "
            f"{_WHERE[failure.function]} from t = {t:.6g} s: {detail}", unit.name, t, t)


def _one_call(calls: list):
    """One callable that makes every call of ``calls`` with its arguments: the call
    itself when there is one (no loop per step), a no-op when there are none."""
    if len(calls) == 1:
        return calls[0]
    if not calls:
        return _nothing

    def every(*args):
        for call in calls:
            call(*args)
    return every


def _nothing(*args) -> None:
    pass


def _deliver(watchers: list[Observer], y: np.ndarray):
    """The call that hands a block of recorded rows to every observer
    (:meth:`Observer.steps_complete`); ``y`` holds the values after the block again
    afterwards (the default of steps_complete sets it to each row in turn)."""
    def deliver(steps: np.ndarray, times: np.ndarray, rows: np.ndarray) -> None:
        after = y.copy()
        try:
            for watcher in watchers:
                watcher.steps_complete(steps, times, rows, y)
        finally:
            y[:] = after
    return deliver


@functools.lru_cache(maxsize=None)
def _note_once(note: str) -> None:
    """Log why the compiled step loop is not used, once per process."""
    logger.warning(note)


def _all_finite(x: np.ndarray, zeros: np.ndarray) -> bool:
    """True when every entry of ``x`` is finite (``zeros``: np.zeros(len(x))): x . zeros
    is 0 exactly then, and NaN otherwise (or raises under np.seterr(invalid="raise"));
    one call, cheaper than isfinite().all() on short vectors."""
    try:
        if x.dot(zeros) == 0.0:
            return True
    except FloatingPointError:
        pass
    return bool(np.isfinite(x).all())
