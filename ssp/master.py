"""The fixed-step co-simulation master: a System in, recorded signals out.

Layers (after libcosim): ``ssp.ssd`` reads the description into ``ssp.model``; this module
runs it with one of two algorithms; ``ssp.observers`` records and writes the results.

Stepping counts integer steps: t_k = t0 + k h, never an accumulated float, evaluated in
exact rational arithmetic on the decimal values of t0 and h and then rounded once
(so t_9 = 0.54, not 9 * 0.06 = 0.5399999999999999; libcosim's integer nanoseconds give
the same doubles). Each doStep gets the step t_{k+1} - t_k of those doubles, as libcosim
does, so an FMU that adds up its steps lands on the communication points. The run ends
at the last communication point not after the stop time.

Algorithms
    ``jacobi`` (libcosim's fixed-step algorithm): every FMU steps from t_k with inputs
    taken from the outputs at t_k.
    ``gauss-seidel`` (default): FMUs step one after the other in dependency order, each
    with the newest outputs of those before it. The order is a topological order of the
    connection graph; a feedback loop is opened at the component that reads the most
    signals from the loop (ties: the order of the .ssd). For the riser loop that is the
    controller, which reads all twelve tip signals: it sees one consistent snapshot of
    the plant at t_k, like a sampled-data controller, and the actuator and plant then
    follow with the fresh command and force: controller -> actuator -> plant.

Initialisation (FMI 2.0): instantiate, setupExperiment, enterInitializationMode, set
parameters (FMU defaults stand; then the .ssd/.ssv bindings in order; then --param),
exchange the connected values read in initialisation mode (as libcosim does), leave
initialisation mode, and exchange the outputs at t0 before the first step. In
Gauss-Seidel mode the FMUs leave initialisation mode in a topological order that opens a
loop at the component reading the fewest loop signals (ties: .ssd order; for the riser:
plant -> controller -> actuator), each with inputs set from the outputs at t0 of those
before it, so the recorded row at t0 is consistent. Jacobi mode leaves
initialisation mode like libcosim, with the values read in initialisation mode.

Scenario changes (``ssp.scenario``, ``Settings.scenario``): set before the step that
starts at their communication point t_k, so row k still holds the outputs computed
without them and the step [t_k, t_k + h] is the first to use them.

Recording: row k holds every output at t_k (plus each connected input, equal to the
output it is connected to at t_k). An FMU that fails ends the run: the rows up to the
last completed step are kept and a :class:`SimulationError` names the component and
the time. Failing means any status above fmi2Warning from any FMI call, or a
non-finite output (never recorded, never passed on); an fmi2Warning is reported once
per component on stderr and the run goes on. A failure during initialisation is the
FMU refusing its parameters or being unusable: bad input (exit status 2), no rows.

Each FMU is unzipped into its own ``riser_cosim_*`` temporary folder, removed when the
simulation closes, whatever happened.
"""
from __future__ import annotations

import ctypes
import math
import re
import shutil
import sys
import tempfile
import zipfile
from collections import deque
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import SimulationError, UserError
from .interface import (FmuInterface, check_connections, read_interfaces,
                        resolve_parameters)
from .model import System

ALGORITHMS = ("gauss-seidel", "jacobi")
STATUS_NAMES = {1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal",
                5: "fmi2Pending"}
_ABANDONED: list = []  # loggers of instances left alive after a fatal error


@dataclass
class Settings:
    """How to run a system; None takes the value from the system's DefaultExperiment."""

    start: float | None = None
    stop: float | None = None
    step: float | None = None
    algorithm: str = "gauss-seidel"
    params: list[tuple[str, str, str]] = field(default_factory=list)  # (comp, name, text)
    progress: bool | None = None  # None: a bar on a terminal for runs over 1000 steps
    scenario: object | None = None  # an ssp.scenario.Scenario: changes during the run


def experiment_times(system: System, settings: Settings) -> tuple[float, float, float, int]:
    """(t0, stop, h, number of steps), checked."""
    exp = system.experiment
    t0 = settings.start if settings.start is not None else exp.start_time
    stop = settings.stop if settings.stop is not None else exp.stop_time
    h = settings.step if settings.step is not None else exp.step_size
    if h is None:
        raise UserError(f"{system.origin}: no step size (no OSP FixedStepAlgorithm "
                        f"annotation); give --step")
    if stop is None:
        raise UserError(f"{system.origin}: no stop time in DefaultExperiment; give --stop")
    for label, value in (("start", t0), ("stop", stop), ("step", h)):
        if not math.isfinite(value):
            raise UserError(f"{label} time {value!r} is not a finite number")
    if not h > 0:
        raise UserError(f"step {h!r} must be > 0")
    if not stop > t0:
        raise UserError(f"stop {stop!r} must be > start {t0!r}")
    n = int(math.floor((stop - t0) / h + 1e-9))
    if n < 1:
        raise UserError(f"step {h!r} is longer than the run from {t0!r} to {stop!r}")
    return t0, stop, h, n


def communication_points(t0: float, h: float, n: int) -> np.ndarray:
    """t_k = t0 + k h for k = 0..n, each rounded once from the exact decimal value."""
    from fractions import Fraction

    f0, fh = Fraction(repr(float(t0))), Fraction(repr(float(h)))
    return np.array([float(f0 + k * fh) for k in range(n + 1)])


def _loop_order(system: System, opener) -> list[str]:
    """Topological order of the components; where every remaining component waits on
    another (a loop), ``opener`` (max or min) picks by the number of signals it waits
    for; ties go to the one listed first in the .ssd."""
    remaining = system.component_names()
    order: list[str] = []
    while remaining:
        def waiting(name):
            return sum(1 for c in system.connections
                       if c.end_element == name and c.start_element in remaining
                       and c.start_element != name)
        ready = [n for n in remaining if not waiting(n)]
        pick = ready[0] if ready else opener(remaining, key=waiting)
        order.append(pick)
        remaining.remove(pick)
    return order


def gauss_seidel_order(system: System) -> list[str]:
    """Stepping order: a loop opens at the component reading the most loop signals."""
    return _loop_order(system, max)


def exit_order_for(system: System) -> list[str]:
    """Order of leaving initialisation mode: a loop opens at the component reading the
    fewest loop signals (ties: .ssd order), so list a component whose outputs at t0 are
    its state alone (the plant) first."""
    return _loop_order(system, min)


class _Log:
    """Collects the FMUs' log messages per instance, for error reports."""

    def __init__(self):
        from fmpy.fmi2 import (fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE,
                               fmi2CallbackFunctions, fmi2CallbackLoggerTYPE)
        from fmpy import calloc, free

        self.messages: dict[str, deque] = {}
        self.callbacks = fmi2CallbackFunctions()
        self._logger = fmi2CallbackLoggerTYPE(self._log)
        self.callbacks.logger = self._logger
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        try:
            from fmpy.logging import addLoggerProxy
            addLoggerProxy(ctypes.byref(self.callbacks))
        except Exception:  # without the proxy messages arrive unformatted; still usable
            pass

    def _log(self, env, instance, status, category, message):
        name = instance.decode("utf-8", "replace") if instance else "?"
        text = message.decode("utf-8", "replace") if message else ""
        self.messages.setdefault(name, deque(maxlen=20)).append((int(status), text))

    def last_error(self, instance: str) -> str | None:
        """The FMU's own last error message; pythonfmu's wrapper text as a fallback."""
        return self._last(instance, 3)

    def last_warning(self, instance: str) -> str | None:
        """The FMU's last message of status warning, if any."""
        return self._last(instance, 1, 1)

    def _last(self, instance: str, lowest: int, highest: int = 4) -> str | None:
        found = [" ".join(text.split()) for status, text in self.messages.get(instance, ())
                 if lowest <= status <= highest]
        own = [e for e in found if not e.startswith("Fatal py exception")]
        if own:
            return _without_place(instance, own[-1])
        if found:
            return re.sub(r"^Fatal py exception encountered: \[\w+\] PyObject_CallMethod ",
                          "", found[-1])
        return None


def _without_place(instance: str, message: str) -> str:
    """``message`` without a leading "instance: function at t = 1.2 s: " (our slaves
    say where; the master's message says it already)."""
    return re.sub(rf"^{re.escape(instance)}: [\w ()]+ at t = [^:]* s: ", "", message) or message


class _Unit:
    """One FMU instance with its precomputed value-reference and value buffers."""

    def __init__(self, name: str, fmu: FmuInterface, columns: slice, inputs_vr, inputs_src,
                 y: np.ndarray):
        from fmpy.fmi2 import fmi2ValueReference

        self.name = name
        self.interface = fmu
        self.slave = None
        self.unzipdir = None
        self.status = 0  # worst FMI status seen (3 error, 4 fatal)
        self.outputs = fmu.outputs()
        n_out = len(self.outputs)
        self.n_out = n_out
        self.out_vr = (fmi2ValueReference * n_out)(*[v.vr for v in self.outputs])
        self.columns = columns
        # outputs land straight in their columns of the shared signal vector
        self.out_view = y[columns]
        self.out_zeros = np.zeros(n_out)
        self.out_ptr = self.out_view.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self.n_in = len(inputs_vr)
        self.in_vr = (fmi2ValueReference * self.n_in)(*inputs_vr)
        self.in_src = np.asarray(inputs_src, dtype=np.intp)
        self.u = np.zeros(self.n_in)
        self.in_ptr = self.u.ctypes.data_as(ctypes.POINTER(ctypes.c_double))


class Simulation:
    """A system instantiated and ready to initialise and step.

    ``with Simulation(system, settings) as sim: sim.run()``; ``sim.result`` is the
    recorder (``ssp.observers.Recorder``) after the run.
    """

    def __init__(self, system: System, settings: Settings | None = None):
        self.system = system
        self.settings = settings or Settings()
        if self.settings.algorithm not in ALGORITHMS:
            raise UserError(f"unknown algorithm {self.settings.algorithm!r} "
                            f"(choose {' or '.join(ALGORITHMS)})")
        self.t0, self.stop, self.h, self.n_steps = experiment_times(system, self.settings)
        self.interfaces = read_interfaces(system)
        check_connections(system, self.interfaces)
        self.plan = resolve_parameters(system, self.interfaces, self.settings.params)
        self.order = (gauss_seidel_order(system) if self.settings.algorithm == "gauss-seidel"
                      else system.component_names())
        # one signal vector: every output of every FMU, in .ssd then description order
        self.columns: list[tuple[str, str]] = []
        slices = {}
        for comp in system.components:
            outs = self.interfaces[comp.name].outputs()
            slices[comp.name] = slice(len(self.columns), len(self.columns) + len(outs))
            self.columns += [(comp.name, v.name) for v in outs]
        self.y = np.zeros(len(self.columns))
        index = {col: i for i, col in enumerate(self.columns)}
        self.connected_inputs: list[tuple[str, str, int]] = []  # (comp, input, source column)
        self.units: dict[str, _Unit] = {}
        for comp in system.components:
            fmu = self.interfaces[comp.name]
            conns = [c for c in system.connections if c.end_element == comp.name]
            vrs = [fmu.variables[c.end_connector].vr for c in conns]
            src = [index[(c.start_element, c.start_connector)] for c in conns]
            self.connected_inputs += [(comp.name, c.end_connector, s) for c, s in zip(conns, src)]
            self.units[comp.name] = _Unit(comp.name, fmu, slices[comp.name], vrs, src, self.y)
        self._log = None
        self._initialized = False
        self._warned_units: set[str] = set()
        self.result = None
        self.times = communication_points(self.t0, self.h, self.n_steps)
        # scenario changes by step index, applied before the step (checked here, before
        # any FMU is loaded); empty without a scenario: one dict lookup per step
        self.events: dict[int, tuple] = {}
        if self.settings.scenario is not None:
            from .scenario import schedule
            self.events = schedule(self.settings.scenario, self.interfaces, self.plan,
                                   self.t0, self.h, self.n_steps)

    # -- life cycle ---------------------------------------------------------------

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def instantiate(self) -> None:
        from fmpy import extract
        from fmpy.fmi2 import FMU2Slave

        self._log = _Log()
        for name, unit in self.units.items():
            fmu = unit.interface
            where = f"component '{name}' ({fmu.path})"
            unit.unzipdir = tempfile.mkdtemp(prefix="riser_cosim_")
            try:
                extract(str(fmu.path), unzipdir=unit.unzipdir)
            except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError) as error:
                raise UserError(f"{where}: corrupt FMU archive: {_one_line(error)}") from None
            try:
                slave = FMU2Slave(guid=fmu.guid, unzipDirectory=unit.unzipdir,
                                  modelIdentifier=fmu.identifier, instanceName=name)
            except Exception as error:  # no binary for this platform, a broken library
                raise UserError(f"{where}: cannot load the FMU's binary: "
                                f"{_one_line(error)}") from None
            self._call(name, "instantiate", self.t0,
                       lambda: slave.instantiate(callbacks=self._log.callbacks, loggingOn=True),
                       code=2)
            unit.slave = slave
        _arm_exit_fix()

    def close(self) -> None:
        """Terminate and free every instance, as far as FMI 2.0 allows: after an error
        only fmi2FreeInstance, after a fatal error no call at all (the instances are
        left to the process exit). The unzipped FMUs are removed in every case (a
        loaded shared library stays mapped; a fatally failed instance is never called
        again)."""
        fatal = any(u.status >= 4 for u in self.units.values())
        if fatal and self._log is not None:
            _ABANDONED.append(self._log)  # the instances may still call the logger
        for unit in self.units.values():
            slave = unit.slave
            if slave is not None and not fatal:
                # free the instance but keep the library loaded (pythonfmu binaries
                # cannot be unloaded cleanly)
                actions = [] if unit.status >= 3 else [slave.terminate]
                actions.append(lambda: slave.fmi2FreeInstance(slave.component))
                for action in actions:
                    try:
                        action()
                    except Exception:
                        pass
            unit.slave = None
            if unit.unzipdir:
                shutil.rmtree(unit.unzipdir, ignore_errors=True)
                unit.unzipdir = None

    def _call(self, name: str, what: str, t: float, action, last_good=None, code=1,
              message=None):
        """Run one FMI call of ``name``; a failure is a SimulationError naming the
        component, the call (``what``) and the time, or ``message`` if given."""
        try:
            return action()
        except UserError:
            raise
        except Exception as error:  # fmpy's FMICallException, or its own Exception
            self.units[name].status = max(self.units[name].status, _status_of(error))
            detail = (self._log.last_error(name) if self._log else None) or _one_line(error)
            head = message or f"failed in {what} at t = {t:.6g} s"
            raise SimulationError(
                f"component '{name}' ({self.interfaces[name].path.name}) {head}: {detail}",
                name, t, last_good, code=code) from None

    # -- initialisation -----------------------------------------------------------

    def _read_outputs(self, unit: _Unit) -> None:
        unit.slave.fmi2GetReal(unit.slave.component, unit.out_vr, unit.n_out, unit.out_ptr)

    def _write_inputs(self, unit: _Unit) -> None:
        if unit.n_in:
            np.take(self.y, unit.in_src, out=unit.u)
            unit.slave.fmi2SetReal(unit.slave.component, unit.in_vr, unit.n_in, unit.in_ptr)

    def _apply_events(self, k: int) -> None:
        """Set the scenario's changes due at t_k (before the step from t_k)."""
        t = self.times[k]
        for name, var, value in self.events[k]:
            slave = self.units[name].slave
            setter = {"Real": slave.setReal, "Integer": slave.setInteger,
                      "Enumeration": slave.setInteger, "Boolean": slave.setBoolean}[var.kind]
            self._call(name, f"scenario change '{var.name}' = {value!r}", t,
                       lambda: setter([var.vr], [value]), last_good=t)

    def _set_parameters(self, name: str) -> None:
        slave = self.units[name].slave
        for var, value in self.plan[name]:
            setter = {"Real": slave.setReal, "Integer": slave.setInteger,
                      "Enumeration": slave.setInteger, "Boolean": slave.setBoolean}[var.kind]
            self._call(name, f"setting '{var.name}' = {value!r}", self.t0,
                       lambda: setter([var.vr], [value]), code=2,
                       message=f"rejected parameter '{var.name}' = {value!r}")

    def _init_call(self, name: str, what: str, action) -> None:
        """One call of the initialisation: a failure is bad input (exit status 2)."""
        self._call(name, what, self.t0, action, code=2)

    def _leave_initialization(self, name: str) -> None:
        unit = self.units[name]
        rejected = ("rejected its parameters in exitInitializationMode" if self.plan[name]
                    else None)
        self._call(name, "exitInitializationMode", self.t0,
                   unit.slave.exitInitializationMode, code=2, message=rejected)

    def initialize(self) -> None:
        """FMI 2.0 initialisation; afterwards ``self.y`` holds the outputs at t0."""
        if self._initialized:
            raise RuntimeError("the simulation is initialised already")
        self._initialized = True
        if self._log is None:
            self.instantiate()
        t0 = self.t0
        for name, unit in self.units.items():
            self._init_call(name, "setupExperiment",
                            lambda: unit.slave.setupExperiment(startTime=t0))
            self._init_call(name, "enterInitializationMode", unit.slave.enterInitializationMode)
            self._set_parameters(name)
        # the exchange in initialisation mode, with the values the FMUs report there
        for _ in range(len(self.units)):
            for name, unit in self.units.items():
                self._init_call(name, "getReal (initialisation)",
                                lambda: self._read_outputs(unit))
            for name, unit in self.units.items():
                self._init_call(name, "setReal (initialisation)",
                                lambda: self._write_inputs(unit))
        if self.settings.algorithm == "gauss-seidel":
            exit_order = exit_order_for(self.system)
            for name in exit_order:
                unit = self.units[name]
                self._init_call(name, "setReal (initialisation)",
                                lambda: self._write_inputs(unit))
                self._leave_initialization(name)
                self._init_call(name, "getReal", lambda: self._read_outputs(unit))
                self._check_finite(unit, t0, None, code=2)
        else:
            for name in self.units:
                self._leave_initialization(name)
            for name, unit in self.units.items():
                self._init_call(name, "getReal", lambda: self._read_outputs(unit))
                self._check_finite(unit, t0, None, code=2)

    def _check_finite(self, unit: _Unit, t: float, last_good, code: int = 1) -> None:
        """Stop with an error naming the first non-finite output of ``unit`` at ``t``."""
        if _all_finite(unit.out_view, unit.out_zeros):
            return
        bad = int(np.flatnonzero(~np.isfinite(unit.out_view))[0])
        value = float(unit.out_view[bad])
        raise SimulationError(
            f"component '{unit.name}' ({unit.interface.path.name}) returned the non-finite "
            f"output '{unit.outputs[bad].name}' = {value!r} at t = {t:.6g} s",
            unit.name, t, last_good, code=code)

    def _status(self, unit: _Unit, function: str, status: int, t: float) -> None:
        """A status other than fmi2OK from ``function`` in the step from ``t``: a warning
        is reported (once per component) and the run goes on; anything else stops it."""
        if status != 1:
            raise _Failed(function, status)
        self._warned(unit, function, t)

    def _warned(self, unit: _Unit, function: str, t: float) -> None:
        """Report an fmi2Warning of ``unit`` once (on stderr) and go on."""
        if unit.name in self._warned_units:
            return
        self._warned_units.add(unit.name)
        detail = self._log.last_warning(unit.name) if self._log else None
        print(f"riser-cosim: warning: component '{unit.name}' ({unit.interface.path.name}) "
              f"returned fmi2Warning from {function} at t = {t:.6g} s"
              f"{': ' + detail if detail else ''}; further warnings of it are not reported",
              file=sys.stderr)

    def read(self, component: str, name: str):
        """Read one variable back through the FMU (any type)."""
        unit = self.units[component]
        var = self.interfaces[component].variables.get(name)
        if var is None:
            raise UserError(f"component '{component}' has no variable '{name}'")
        getter = {"Real": unit.slave.getReal, "Integer": unit.slave.getInteger,
                  "Enumeration": unit.slave.getInteger,
                  "Boolean": unit.slave.getBoolean}[var.kind]
        value = getter([var.vr])[0]
        return bool(value) if var.kind == "Boolean" else value

    # -- stepping -----------------------------------------------------------------

    def run(self, recorder=None):
        """Initialise and run to the stop time; returns the recorder with every row."""
        from .observers import Recorder

        recorder = recorder or Recorder(self)
        self.result = recorder
        if not self._initialized:
            self.initialize()
        recorder.record(0, self.y)
        units = [self.units[n] for n in self.order]
        jacobi = self.settings.algorithm == "jacobi"
        times = self.times.tolist()
        steps = np.diff(self.times).tolist()
        bar = _progress(self.n_steps, self.settings.progress)
        chunk = max(1, self.n_steps // 100)
        k = 0
        unit = units[0]
        # The FMI functions straight through ctypes (fmpy's FMU2Slave methods add a
        # Python wrapper per call, ~1-2 us, 5-9 % of a riser step). Any status but OK
        # goes to _status: above fmi2Warning it stops the run, a warning is reported.
        y = self.y
        calls = [(u, u.slave.component, u.slave.dll.fmi2SetReal, u.slave.dll.fmi2DoStep,
                  u.slave.dll.fmi2GetReal) for u in units]
        check = self._check_finite
        interrupts = _Interrupts()
        try:
            interrupts.__enter__()
            events = self.events
            for k in range(self.n_steps):
                t, h = times[k], steps[k]
                if k in events:
                    self._apply_events(k)
                if jacobi:
                    for unit, c, set_real, do_step, get_real in calls:
                        if unit.n_in:
                            y.take(unit.in_src, out=unit.u)
                            status = set_real(c, unit.in_vr, unit.n_in, unit.in_ptr)
                            if status:
                                self._status(unit, "fmi2SetReal", status, t)
                    for unit, c, set_real, do_step, get_real in calls:
                        status = do_step(c, t, h, 1)
                        if status:
                            self._status(unit, "fmi2DoStep", status, t)
                    for unit, c, set_real, do_step, get_real in calls:
                        status = get_real(c, unit.out_vr, unit.n_out, unit.out_ptr)
                        if status:
                            self._status(unit, "fmi2GetReal", status, t)
                    for unit, c, set_real, do_step, get_real in calls:
                        check(unit, times[k + 1], t)
                else:
                    for unit, c, set_real, do_step, get_real in calls:
                        if unit.n_in:
                            y.take(unit.in_src, out=unit.u)
                            status = set_real(c, unit.in_vr, unit.n_in, unit.in_ptr)
                            if status:
                                self._status(unit, "fmi2SetReal", status, t)
                        status = do_step(c, t, h, 1)
                        if status:
                            self._status(unit, "fmi2DoStep", status, t)
                        status = get_real(c, unit.out_vr, unit.n_out, unit.out_ptr)
                        if status:
                            self._status(unit, "fmi2GetReal", status, t)
                        check(unit, times[k + 1], t)
                recorder.record(k + 1, y)
                if bar is not None and (k + 1) % chunk == 0:
                    bar.update(chunk)
        except (_Failed, SimulationError) as failure:
            if isinstance(failure, _Failed):  # before anything else: close() needs it
                unit.status = max(unit.status, failure.status)
            if interrupts.seen:  # Ctrl-C inside an FMU's Python: it reports a failure
                raise KeyboardInterrupt from None
            if isinstance(failure, SimulationError):
                raise
            name = STATUS_NAMES.get(failure.status, f"status {failure.status}")
            detail = self._log.last_error(unit.name) or f"{failure.function} returned {name}"
            where = {"fmi2DoStep": "in the step",
                     "fmi2SetReal": "in fmi2SetReal before the step",
                     "fmi2GetReal": "in fmi2GetReal after the step"}[failure.function]
            raise SimulationError(
                f"component '{unit.name}' ({unit.interface.path.name}) failed {where} "
                f"from t = {times[k]:.6g} s: {detail}", unit.name, times[k],
                times[k]) from None
        finally:
            interrupts.__exit__()
            if bar is not None:
                bar.close()
        return recorder


class _Interrupts:
    """Notes a Ctrl-C (SIGINT) during the run. It raises KeyboardInterrupt wherever
    Python code runs, also inside the Python of an FMU, which then merely reports a
    failed call; ``seen`` tells the two apart. Only in the main thread, and only in
    place of Python's default handler."""

    def __init__(self):
        self.seen = False
        self._previous = None

    def __enter__(self):
        import signal
        import threading

        if (threading.current_thread() is threading.main_thread()
                and signal.getsignal(signal.SIGINT) is signal.default_int_handler):
            self._previous = signal.signal(signal.SIGINT, self._handle)
        return self

    def _handle(self, signum, frame):
        self.seen = True
        raise KeyboardInterrupt

    def __exit__(self, *exc) -> None:
        if self._previous is not None:
            import signal

            signal.signal(signal.SIGINT, self._previous)
            self._previous = None


class _Failed(Exception):
    """An FMI call of the step loop returned a status above fmi2Warning."""

    def __init__(self, function: str, status: int):
        super().__init__(f"{function} returned status {status}")
        self.function = function
        self.status = int(status)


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


def _one_line(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__


def _arm_exit_fix() -> None:
    """pythonfmu 0.7.0 binaries clear their interpreter state twice at process exit
    (an abort after all work is done); ``fmus.hostfix`` puts the clean-up in order
    for every such library loaded. Without that module nothing is done."""
    try:
        from fmus.hostfix import arm_exit_fix
    except ImportError:
        return
    try:
        arm_exit_fix()
    except Exception:
        pass


def _status_of(error: Exception) -> int:
    """The FMI status of a failed call (fmpy puts it in the message only)."""
    found = re.search(r"with status (\d)", str(error))
    return int(found.group(1)) if found else 3


def _progress(n_steps: int, wanted: bool | None):
    if wanted is None:
        wanted = n_steps > 1000 and sys.stderr.isatty()
    if not wanted:
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None
    return tqdm(total=n_steps, unit="step", desc="co-simulation", leave=False, file=sys.stderr)


def simulate(system: System, settings: Settings | None = None):
    """Run ``system``; return the recorder (rows up to the stop time)."""
    with Simulation(system, settings) as sim:
        return sim.run()
