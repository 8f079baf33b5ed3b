"""The fixed-step co-simulation master: a System in, recorded signals out.

Layers (after libcosim): :mod:`ssp.description` reads the description into a plain data
model; this module runs it with one of two algorithms; :mod:`ssp.cosim.observers` records
and writes the results.

Stepping counts integer steps: t_k = t0 + k h, never an accumulated float
(:mod:`ssp.cosim.timeline`). Each doStep gets the step t_{k+1} - t_k of those doubles, as
libcosim does, so an FMU that adds up its steps lands on the communication points. The
run ends at the last communication point not after the stop time.

Algorithms
    ``jacobi`` (libcosim's fixed-step algorithm): every FMU steps from t_k with inputs
    taken from the outputs at t_k.
    ``gauss-seidel`` (default): FMUs step one after the other in dependency order, each
    with the newest outputs of those before it. The order is a topological order of the
    connection graph; a feedback loop is opened at the component that reads the most
    signals from the loop (ties: the order of the .ssd). In a plant-actuator-controller
    loop that is the controller, which reads every measurement: it sees one consistent
    snapshot of the plant at t_k, like a sampled-data controller, and the actuator and
    plant then follow with the fresh command and force.

FMUs of FMI 1.0 and 3.0, connections of other types than Real, transformations and
unit conversions run on the typed exchange of :mod:`ssp.cosim.exchange`, through the
slaves of :mod:`ssp.cosim.slaves`; a system of FMI 2.0 Real connections only (the
riser) keeps the ctypes Real path below.

Initialisation (FMI 2.0; FMI 1.0 and 3.0 as :mod:`ssp.cosim.slaves` maps them):
instantiate, setupExperiment, enterInitializationMode, set parameters (FMU defaults
stand; then the .ssd/.ssv bindings in order; then --param), exchange the connected
values read in initialisation mode (as libcosim does), leave initialisation mode, and
exchange the outputs at t0 before the first step. In Gauss-Seidel mode the FMUs leave
initialisation mode in a topological order that opens a loop at the component reading
the fewest loop signals (ties: .ssd order; a plant, whose outputs at t0 are its state
alone, comes first), each with inputs set from the outputs at t0 of those before it, so
the recorded row at t0 is consistent. Jacobi mode leaves initialisation mode like
libcosim, with the values read in initialisation mode.

Scenario changes (:mod:`ssp.cosim.scenario`, ``Settings.scenario``): set before the step that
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
import fnmatch
import functools
import os
import shutil
import signal
import sys
import tempfile
import threading
import zipfile
from pathlib import Path

import numpy as np
from fmpy import extract
from fmpy.fmi2 import fmi2ValueReference
from tqdm import tqdm

from ..description.interface import FmuInterface, connection_links, read_interfaces
from ..description.model import System
from ..description.plans import resolve_parameters
from ..description.ssd import check_archive_size
from ..errors import Interrupted, SimulationError, UserError
from . import exchange
from .fmilog import FmiLog
from .isolation import IsolatedSlave
from .observers import CsvStream, Recorder, matches
from .scenario import Scenario, schedule
from .settings import ALGORITHMS, Settings, check_isolation, experiment_times, recorded_steps
from .slaves import make_slave
from .timeline import communication_points

STATUS_NAMES = {1: "fmi2Warning", 2: "fmi2Discard", 3: "fmi2Error", 4: "fmi2Fatal",
                5: "fmi2Pending"}
_ABANDONED: list = []  # loggers of instances left alive after a fatal error
_WHERE = {"fmi2DoStep": "in the step", "fmi2SetReal": "in fmi2SetReal before the step",
          "fmi2GetReal": "in fmi2GetReal after the step",
          # the typed exchange (ssp.cosim.exchange), any FMI version
          "doStep": "in the step", "setInputs": "in setting its inputs before the step",
          "getOutputs": "in getting its outputs after the step"}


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
    fewest loop signals (ties: .ssd order), so a component whose outputs at t0 are its
    state alone (a plant) comes first."""
    return _loop_order(system, min)


def check_scenario(scenario: Scenario, system: System, settings: Settings) -> dict[int, tuple]:
    """Check ``scenario`` against ``system`` run with ``settings`` (no FMU is loaded);
    return its schedule."""
    _, _, h, n = experiment_times(system, settings)
    interfaces = read_interfaces(system)
    plan = resolve_parameters(system, interfaces, settings.params)
    return schedule(scenario, interfaces, plan, h, n)


class _StatusError(Exception):
    """An FMI call of the step loop returned a status above fmi2Warning."""

    def __init__(self, unit: "_Unit", function: str, status: int):
        super().__init__(f"{function} returned status {status}")
        self.unit = unit
        self.function = function
        self.status = int(status)


class _Unit:
    """One FMU instance with its precomputed value-reference and value buffers, and the
    three calls of a step straight through ctypes (fmpy's FMU2Slave methods add a
    Python wrapper per call, about 1-2 us)."""

    def __init__(self, name: str, fmu: FmuInterface, columns: slice, inputs_vr, inputs_src,
                 y: np.ndarray, outputs=None, n_link: int | None = None,
                 n_record: int | None = None):
        self.name = name
        self.interface = fmu
        self.adapter = None  # the ssp.cosim.slaves.Slave; ``slave`` is its fmpy FMU2Slave
        self.slave = None
        self.unzipdir = None
        self.status = 0  # worst FMI status seen (3 error, 4 fatal)
        # the outputs in the order of their columns: those connected to an input first
        # (read every step), then those only recorded (read at recorded points), then
        # the rest (read in initialisation only)
        self.outputs = outputs if outputs is not None else fmu.outputs()
        n_out = len(self.outputs)
        self.n_out = n_out
        self.n_link = n_out if n_link is None else n_link
        self.n_record = n_out if n_record is None else n_record
        self.out_vr = (fmi2ValueReference * n_out)(*[v.vr for v in self.outputs])
        self.columns = columns
        # outputs land straight in their columns of the shared signal vector
        self.y = y
        self.out_view = y[columns]
        self.out_zeros = np.zeros(n_out)
        self.out_ptr = self.out_view.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        self.n_in = len(inputs_vr)
        self.in_vr = (fmi2ValueReference * self.n_in)(*inputs_vr)
        self.in_src = np.asarray(inputs_src, dtype=np.intp)
        self.u = np.zeros(self.n_in)
        self.in_ptr = self.u.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def bind_calls(self, on_status) -> None:
        """Take the step's three functions from the instantiated slave's library (at
        the start of a run); ``on_status`` handles a status other than OK."""
        slave = self.slave
        self.component = slave.component
        self._set_real = slave.dll.fmi2SetReal
        self._do_step = slave.dll.fmi2DoStep
        self._get_real = slave.dll.fmi2GetReal
        self.on_status = on_status

    def set_inputs(self, t: float) -> None:
        """fmi2SetReal of the connected inputs from the signal vector."""
        if self.n_in:
            self.y.take(self.in_src, out=self.u)
            status = self._set_real(self.component, self.in_vr, self.n_in, self.in_ptr)
            if status:
                self.on_status(self, "fmi2SetReal", status, t)

    def do_step(self, t: float, h: float) -> None:
        status = self._do_step(self.component, t, h, 1)
        if status:
            self.on_status(self, "fmi2DoStep", status, t)

    def get_outputs(self, t: float, recorded: bool = True) -> None:
        """fmi2GetReal into the unit's columns of the signal vector: of the connected
        outputs, and at a recorded point of the recorded ones too."""
        n = self.n_record if recorded else self.n_link
        status = self._get_real(self.component, self.out_vr, n, self.out_ptr)
        if status:
            self.on_status(self, "fmi2GetReal", status, t)

    def read_outputs(self) -> None:
        """fmi2GetReal of every output (initialisation; fmpy raises on failure)."""
        self.slave.fmi2GetReal(self.slave.component, self.out_vr, self.n_out, self.out_ptr)

    def write_inputs(self) -> None:
        """fmi2SetReal of the connected inputs (initialisation; fmpy raises on failure)."""
        if self.n_in:
            np.take(self.y, self.in_src, out=self.u)
            self.slave.fmi2SetReal(self.slave.component, self.in_vr, self.n_in, self.in_ptr)


class Simulation:
    """A system instantiated and ready to initialise and step.

    ``with Simulation(system, settings) as sim: sim.run()``; ``sim.result`` is the
    recorder (:class:`ssp.cosim.observers.Recorder`) after the run.
    """

    def __init__(self, system: System, settings: Settings | None = None):
        self.system = system
        self.settings = settings or Settings()
        if self.settings.algorithm not in ALGORITHMS:
            raise UserError(f"unknown algorithm {self.settings.algorithm!r} "
                            f"(choose {' or '.join(ALGORITHMS)})")
        check_isolation(self.settings)
        self.t0, self.stop, self.h, self.n_steps = experiment_times(system, self.settings)
        self.interfaces = read_interfaces(system)
        self.links = connection_links(system, self.interfaces)
        self.plan = resolve_parameters(system, self.interfaces, self.settings.params)
        self.order = (gauss_seidel_order(system) if self.settings.algorithm == "gauss-seidel"
                      else system.component_names())
        self._lay_out_signals()
        self._check_record_patterns()
        self.recorded = recorded_steps(self.settings, self.h, self.n_steps)
        self._log = None
        self._initialized = False
        self._warned_units: set[str] = set()
        self.result = None
        self.times = communication_points(self.t0, self.h, self.n_steps)
        # scenario changes by step index, applied before the step (checked here, before
        # any FMU is loaded); empty without a scenario: one dict lookup per step
        self.events: dict[int, tuple] = {}
        if self.settings.scenario is not None:
            self.events = schedule(self.settings.scenario, self.interfaces, self.plan,
                                   self.h, self.n_steps)

    def _lay_out_signals(self) -> None:
        """One signal vector ``y``: every output of every FMU, in .ssd then description
        order; each unit reads its connected inputs from it by index. A system the
        Real path cannot run goes to the typed exchange (:mod:`ssp.cosim.exchange`)."""
        system = self.system
        if not exchange.fits_fast_path(self.interfaces, self.links):
            self.columns, self.y, self.connected_inputs, self.units = exchange.lay_out(
                system, self.interfaces, self.links)
            self.column_index = list(range(len(self.columns)))
            return
        index: dict[tuple[str, str], int] = {}  # (component, output) -> place in y
        laid_out = {}
        for comp in system.components:
            outs = self.interfaces[comp.name].outputs()
            linked = {c.start_connector for c in system.connections
                      if c.start_element == comp.name}
            recorded = {v.name for v in outs if self._records(f"{comp.name}.{v.name}")}
            ordered = ([v for v in outs if v.name in linked]
                       + [v for v in outs if v.name not in linked and v.name in recorded]
                       + [v for v in outs if v.name not in linked | recorded])
            start = len(index)
            index.update({(comp.name, v.name): start + i for i, v in enumerate(ordered)})
            n_link = len(linked)
            laid_out[comp.name] = (slice(start, len(index)), ordered, n_link,
                                   n_link + len(recorded - linked))
        # the columns in .ssd then description order, each with its place in y
        self.columns = [(comp.name, v.name) for comp in system.components
                        for v in self.interfaces[comp.name].outputs()]
        self.column_index = [index[col] for col in self.columns]
        self.y = np.zeros(len(index))
        self.connected_inputs: list[tuple[str, str, int]] = []  # (comp, input, source column)
        self.units: dict[str, _Unit] = {}
        for comp in system.components:
            fmu = self.interfaces[comp.name]
            conns = [c for c in system.connections if c.end_element == comp.name]
            vrs = [fmu.variables[c.end_connector].vr for c in conns]
            src = [index[(c.start_element, c.start_connector)] for c in conns]
            self.connected_inputs += [(comp.name, c.end_connector, s) for c, s in zip(conns, src)]
            columns, ordered, n_link, n_record = laid_out[comp.name]
            self.units[comp.name] = _Unit(comp.name, fmu, columns, vrs, src, self.y, ordered,
                                          n_link, n_record)

    def _records(self, name: str) -> bool:
        return not self.settings.record or matches(name, self.settings.record)

    def _check_record_patterns(self) -> None:
        """Every ``Settings.record`` pattern names at least one column (before any FMU is
        loaded)."""
        names = [f"{c}.{n}" for c, n in self.columns] + [
            f"{c}.{n}" for c, n, _ in self.connected_inputs]
        for pattern in self.settings.record:
            if not any(fnmatch.fnmatchcase(name, pattern) for name in names):
                raise UserError(f"--record {pattern!r}: no output or connected input of "
                                f"{self.system.origin} matches it")

    # -- life cycle ---------------------------------------------------------------

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False

    def instantiate(self) -> None:
        self._log = FmiLog()
        for name, unit in self.units.items():
            fmu = unit.interface
            where = f"component '{name}' ({fmu.path})"
            raw_class = self._isolated(fmu, name)  # refuses before anything is unzipped
            unit.unzipdir = self._work_folder()
            try:
                with zipfile.ZipFile(fmu.path) as archive:  # its size, before extracting
                    check_archive_size(archive, where)
                extract(str(fmu.path), unzipdir=unit.unzipdir)
            except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError, ValueError,
                    NotImplementedError, RuntimeError) as error:
                raise UserError(f"{where}: corrupt FMU archive: {_one_line(error)}") from None
            cwd = os.getcwd()
            try:
                slave = make_slave(fmu, unit.unzipdir, name, raw_class)
            except Exception as error:  # no binary for this platform, a broken library
                os.chdir(cwd)  # fmpy changes into the binary's folder and stays there
                raise UserError(f"{where}: cannot load the FMU's binary: "
                                f"{_one_line(error)}") from None
            try:
                self._call(name, "instantiate", self.t0, slave.instantiate, self._log, code=2)
            except BaseException:
                _release(slave.raw)
                raise
            unit.adapter = slave
            unit.slave = slave.raw

    def _work_folder(self) -> str:
        """A new folder to unzip one FMU into, in ``Settings.workdir`` (else the system's
        temporary folder); a UserError naming the folder when it cannot be made."""
        parent = self.settings.workdir
        try:
            return tempfile.mkdtemp(prefix="riser_cosim_", dir=parent)
        except OSError as error:
            raise UserError(f"cannot make a folder to unzip the FMUs into in "
                            f"{parent or tempfile.gettempdir()}: "
                            f"{error.strerror or _one_line(error)}") from None

    def _isolated(self, fmu: FmuInterface, name: str):
        """With ``Settings.isolate``: the class of an FMI 2.0 FMU's slave, a proxy of
        fmpy's FMU2Slave whose FMU runs in a worker process of its own
        (:mod:`ssp.cosim.isolation`); None runs it in this process."""
        if not self.settings.isolate:
            return None
        if fmu.fmi_version != "2.0":
            raise UserError(f"component '{name}' ({fmu.path.name}) is FMI {fmu.fmi_version}; "
                            f"--isolate runs FMI 2.0 FMUs only")
        return functools.partial(IsolatedSlave, log=self._log, timeout=self.settings.timeout)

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
            slave = unit.adapter
            if slave is not None and not fatal:
                # free the instance but keep the library loaded (pythonfmu binaries
                # cannot be unloaded cleanly)
                calls = [] if unit.status >= 3 else [slave.terminate]
                calls.append(slave.free)
                for action in calls:
                    try:
                        action()
                    except Exception:
                        pass
            _release(unit.slave)
            unit.adapter = None
            unit.slave = None
            if unit.unzipdir:
                shutil.rmtree(unit.unzipdir, ignore_errors=True)
                unit.unzipdir = None

    def _call(self, name: str, what: str, t: float, action, *args, last_good=None, code=1,
              message=None, **kwargs):
        """Run one FMI call of ``name``, ``action(*args, **kwargs)``; a failure is a
        SimulationError naming the component, the call (``what``) and the time, or
        ``message`` if given."""
        try:
            return action(*args, **kwargs)
        except UserError:
            raise
        except Exception as error:  # fmpy's FMICallException, or its own Exception
            self.units[name].status = max(self.units[name].status,
                                          exchange.status_of(error))
            detail = (self._log.last_error(name) if self._log else None) or _one_line(error)
            head = message or f"failed in {what} at t = {t:.6g} s"
            raise SimulationError(
                f"component '{name}' ({self.interfaces[name].path.name}) {head}: {detail}",
                name, t, last_good, code=code) from None

    # -- initialisation -----------------------------------------------------------

    def _read_outputs(self, unit: _Unit) -> None:
        unit.read_outputs()

    def _write_inputs(self, unit: _Unit) -> None:
        unit.write_inputs()

    def _apply_events(self, k: int) -> None:
        """Set the scenario's changes due at t_k (before the step from t_k)."""
        t = self.times[k]
        for name, var, value in self.events[k]:
            slave = self.units[name].adapter
            self._call(name, f"scenario change '{var.name}' = {value!r}", t,
                       slave.set, var.kind, [var.vr], [value], last_good=t)

    def _set_parameters(self, name: str) -> None:
        slave = self.units[name].adapter
        for var, value in self.plan[name]:
            self._call(name, f"setting '{var.name}' = {value!r}", self.t0,
                       slave.set, var.kind, [var.vr], [value], code=2,
                       message=f"rejected parameter '{var.name}' = {value!r}")

    def _init_call(self, name: str, what: str, action, *args, **kwargs) -> None:
        """One call of the initialisation: a failure is bad input (exit status 2)."""
        self._call(name, what, self.t0, action, *args, code=2, **kwargs)

    def _leave_initialization(self, name: str) -> None:
        unit = self.units[name]
        rejected = ("rejected its parameters in exitInitializationMode" if self.plan[name]
                    else None)
        self._call(name, "exitInitializationMode", self.t0,
                   unit.adapter.exit_initialization, code=2, message=rejected)

    def initialize(self) -> None:
        """FMI 2.0 initialisation; afterwards ``self.y`` holds the outputs at t0."""
        if self._initialized:
            raise RuntimeError("the simulation is initialised already")
        self._initialized = True
        if self._log is None:
            self.instantiate()
        t0 = self.t0
        for name, unit in self.units.items():
            self._init_call(name, "setupExperiment", unit.adapter.setup_experiment, t0)
            self._init_call(name, "enterInitializationMode", unit.adapter.enter_initialization)
            self._set_parameters(name)
        # the exchange in initialisation mode, with the values the FMUs report there
        for _ in range(len(self.units)):
            for name, unit in self.units.items():
                self._init_call(name, "getReal (initialisation)", self._read_outputs, unit)
            for name, unit in self.units.items():
                self._init_call(name, "setReal (initialisation)", self._write_inputs, unit)
        if self.settings.algorithm == "gauss-seidel":
            exit_order = exit_order_for(self.system)
            for name in exit_order:
                unit = self.units[name]
                self._init_call(name, "setReal (initialisation)", self._write_inputs, unit)
                self._leave_initialization(name)
                self._init_call(name, "getReal", self._read_outputs, unit)
                self._check_finite(unit, t0, None, code=2)
        else:
            for name in self.units:
                self._leave_initialization(name)
            self._fmi1_exchange()
            for name, unit in self.units.items():
                self._init_call(name, "getReal", self._read_outputs, unit)
                self._check_finite(unit, t0, None, code=2)

    def _fmi1_exchange(self) -> None:
        """Jacobi only: an FMI 1.0 FMU that could not be read before fmiInitializeSlave
        took no part in the exchange in initialisation mode; repeat that exchange at t0
        for the inputs of such FMUs (FMI 1.0 allows setting inputs before the first
        step)."""
        late = [u for u in self.units.values() if getattr(u, "missed_init", False)]
        if not late:
            return
        for _ in range(len(self.units)):
            for name, unit in self.units.items():
                self._init_call(name, "get outputs (t0)", self._read_outputs, unit)
            for unit in late:
                self._init_call(unit.name, "set inputs (t0)", self._write_inputs, unit)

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
            raise _StatusError(unit, function, status)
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
        values = unit.adapter.get(var.kind, [var.vr], var.size)
        return values if var.shape else values[0]

    # -- stepping -----------------------------------------------------------------

    def run(self, recorder: Recorder | None = None) -> Recorder:
        """Initialise and run to the stop time; returns the recorder with every row."""
        recorder = recorder or Recorder(self)
        self.result = recorder
        if not self._initialized:
            self.initialize()
        recorder.record(0, self.y)
        record_at = np.zeros(self.n_steps + 1, dtype=bool)
        record_at[self.recorded] = True
        record_at = record_at.tolist()
        units = [self.units[n] for n in self.order]
        for unit in units:
            unit.bind_calls(self._status)
        step = self._jacobi_step if self.settings.algorithm == "jacobi" else self._gauss_seidel_step
        times = self.times.tolist()
        steps = np.diff(self.times).tolist()
        events = self.events
        bar = _progress(self.n_steps, self.settings.progress)
        chunk = max(1, self.n_steps // 100)
        interrupts = _Interrupts()
        k = 0
        try:
            with interrupts:
                for k in range(self.n_steps):
                    if k in events:
                        self._apply_events(k)
                    recorded = record_at[k + 1]
                    step(units, times[k], steps[k], times[k + 1], recorded)
                    if recorded:
                        recorder.record(k + 1, self.y)
                    if bar is not None and (k + 1) % chunk == 0:
                        bar.update(chunk)
        except (_StatusError, SimulationError) as failure:
            if isinstance(failure, _StatusError):  # before anything else: close() needs it
                failure.unit.status = max(failure.unit.status, failure.status)
            if interrupts.seen:  # a signal inside an FMU's Python: it reports a failure
                raise Interrupted(interrupts.seen) from None
            if isinstance(failure, SimulationError):
                raise
            raise self._step_failure(failure, times[k]) from None
        finally:
            if bar is not None:
                bar.close()
        return recorder

    def _gauss_seidel_step(self, units: list[_Unit], t: float, h: float, t_next: float,
                           recorded: bool) -> None:
        """Each unit in turn: inputs from the newest outputs, step, outputs."""
        for unit in units:
            unit.set_inputs(t)
            unit.do_step(t, h)
            unit.get_outputs(t, recorded)
            self._check_finite(unit, t_next, t)

    def _jacobi_step(self, units: list[_Unit], t: float, h: float, t_next: float,
                     recorded: bool) -> None:
        """Every unit's inputs from the outputs at t, then every step, then the outputs."""
        for unit in units:
            unit.set_inputs(t)
        for unit in units:
            unit.do_step(t, h)
        for unit in units:
            unit.get_outputs(t, recorded)
        for unit in units:
            self._check_finite(unit, t_next, t)

    def _step_failure(self, failure: _StatusError, t: float) -> SimulationError:
        """The error of a failed FMI call in the step from ``t``, with the FMU's message."""
        unit = failure.unit
        name = STATUS_NAMES.get(failure.status, f"status {failure.status}")
        detail = self._log.last_error(unit.name) or f"{failure.function} returned {name}"
        return SimulationError(
            f"component '{unit.name}' ({unit.interface.path.name}) failed "
            f"{_WHERE[failure.function]} from t = {t:.6g} s: {detail}", unit.name, t, t)


class _Interrupts:
    """Notes SIGINT (Ctrl-C), SIGTERM and SIGHUP during the run and turns each into
    :class:`ssp.errors.Interrupted` (a KeyboardInterrupt). It is raised wherever Python
    code runs, also inside the Python of an FMU, which then merely reports a failed
    call; ``seen`` (the signal number, 0 for none) tells the two apart. Only in the main
    thread, and only in place of Python's default handlers (or of another _Interrupts,
    such as the command line's)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

    def __init__(self):
        self.seen = 0
        self._previous: dict = {}

    def __enter__(self):
        if threading.current_thread() is not threading.main_thread():
            return self
        for number in self.SIGNALS:
            current = signal.getsignal(number)
            if (current in (signal.default_int_handler, signal.SIG_DFL)
                    or isinstance(getattr(current, "__self__", None), _Interrupts)):
                self._previous[number] = signal.signal(number, self._handle)
        return self

    def _handle(self, signum, frame):
        self.seen = signum
        raise Interrupted(signum)

    def __exit__(self, *exc) -> None:
        for number, previous in self._previous.items():
            signal.signal(number, previous)
        self._previous = {}


def catch_signals() -> _Interrupts:
    """A context in which SIGINT, SIGTERM and SIGHUP raise :class:`Interrupted`, so
    every ``finally`` runs (temporary folders go, partial results are kept)."""
    return _Interrupts()


def _release(slave) -> None:
    """End the worker process of an isolated FMU (nothing for an in-process one)."""
    close_process = getattr(slave, "close_process", None) if slave is not None else None
    if close_process is not None:
        close_process()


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


def _progress(n_steps: int, wanted: bool | None):
    if wanted is None:
        wanted = n_steps > 1000 and sys.stderr.isatty()
    if not wanted:
        return None
    return tqdm(total=n_steps, unit="step", desc="co-simulation", leave=False, file=sys.stderr)


def simulate(system: System, settings: Settings | None = None) -> Recorder:
    """Run ``system``; return the recorder (rows up to the stop time)."""
    with Simulation(system, settings) as sim:
        return sim.run()


def check_initialization(system: System, settings: Settings) -> None:
    """Instantiate every FMU, apply the parameters and go through initialisation, so
    a value an FMU rejects is reported before anything runs; then free them."""
    with Simulation(system, settings) as sim:
        sim.initialize()


def run_to_csv(sim: Simulation, out: Path | None) -> Recorder:
    """Run ``sim`` (a Simulation, not yet started) and write its CSV to ``out`` as the
    run goes (:class:`ssp.cosim.observers.CsvStream`: ``out.partial``, renamed to
    ``out`` at the end). A run that fails or is interrupted (SIGINT, SIGTERM, SIGHUP)
    keeps the rows up to the last good step and says so in its error; the exit status
    of an interrupted run is 128 + the signal number. Returns the recorder."""
    with sim:
        recorder = Recorder(sim)
        if out is not None:
            recorder.stream = CsvStream(out, recorder.names)
        try:
            sim.run(recorder)
        except KeyboardInterrupt as stop:
            signum = getattr(stop, "signum", signal.SIGINT)
            name = signal.Signals(signum).name
            if _keep(recorder):
                raise UserError(f"interrupted by {name}; results up to t = "
                                f"{recorder.time[-1]:.6g} s written to {out}",
                                code=128 + signum) from None
            raise Interrupted(signum) from None
        except SimulationError as error:
            if _keep(recorder):
                t_last = recorder.time[-1]
                raise SimulationError(f"{error}; results up to t = {t_last:.6g} s written "
                                      f"to {out}", error.component, error.time, t_last,
                                      code=error.code) from None
            raise
        else:
            if recorder.stream is not None:
                recorder.stream.finish()
        finally:
            if recorder.stream is not None and recorder.stream.partial.exists():
                recorder.stream.discard()  # nothing worth keeping
    recorder.stream = None
    return recorder


def _keep(recorder: Recorder) -> bool:
    """Rename the streamed rows to their target if there are any; True if so."""
    stream = recorder.stream
    if stream is None or recorder.rows == 0:
        return False
    stream.finish()
    return True
