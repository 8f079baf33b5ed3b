"""Model exchange FMUs (FMI 1.0, 2.0 and 3.0) stepped like co-simulation FMUs.

A model exchange FMU gives its equations, not a solver; :class:`ModelExchange`
integrates it between communication points, so the engine calls it as it calls a
co-simulation :class:`ssp.cosim.slaves.Slave` (same life cycle, same getters and
setters, ``do_step(t, h)``). The loop is fmpy's ``simulate_fmu`` for model exchange:

* initialisation: FMI 2.0 and 3.0 leave initialisation mode, run the event iteration
  (fmi2NewDiscreteStates / fmi3UpdateDiscreteStates until no further update is asked)
  and enter continuous-time mode; FMI 1.0 calls fmiSetTime(t0) and fmiInitialize.
* ``do_step(t, h)``: integrate from ``t``, stopping at every time event the FMU
  announces (its next event time) and at every state event (an event indicator changes
  sign), until ``t + h``. After each integrator step the FMU is told the step is
  complete if it asks for that (a step event). At every event the FMU runs its event
  iteration (FMI 2.0/3.0 in event mode, FMI 1.0 fmiEventUpdate) and the integrator
  restarts from the states after it.
* an input that changes at a communication point is an event too: the FMU enters event
  mode before the new value is set and runs its event iteration at the start of the
  step, and the integrator restarts (the right-hand side jumps there).

Two integrators (``Settings.solver``): ``"cvode"``, SUNDIALS CVODE (BDF, dense
Newton) as fmpy ships it (:class:`fmpy.sundials.CVodeSolver`; relative tolerance
``Settings.relative_tolerance``, absolute tolerance that times each state's nominal
value, largest step ``Settings.max_step``), which finds a state event's time to the
tolerance; and ``"euler"``, forward Euler with internal steps of at most
``Settings.solver_step`` (the communication step if None), each step of a
communication step the same length, which finds a state event at the end of the
internal step in which an indicator changed sign.
"""
from __future__ import annotations

import math
from ctypes import POINTER, c_double

import numpy as np
from fmpy.fmi1 import FMU1Model
from fmpy.fmi2 import FMU2Model
from fmpy.fmi3 import FMU3Model

from ..description.interface import FmuInterface
from .settings import Settings
from .slaves import Slave

def _close(a: float, b: float) -> bool:
    """The same time, as fmpy's model exchange loop compares times."""
    return math.isclose(a, b)


class _NoInput:
    """The input object fmpy's CVodeSolver calls in its root function: the master sets
    inputs itself, at communication points."""

    def apply(self, *args, **kwargs) -> None:
        pass


class ModelExchange(Slave):
    """One model exchange FMU instance with its integrator (see the module text)."""

    def __init__(self, fmu: FmuInterface, unzipdir: str, name: str, settings: Settings):
        self.version = fmu.fmi_version
        self.name = name
        self.t0 = 0.0
        self.initialized = False
        self.settings = settings
        md = fmu.description
        self.nx = int(md.numberOfContinuousStates or 0)
        self.nz = int(md.numberOfEventIndicators or 0)
        self.needs_completed_step = bool(md.modelExchange.needsCompletedIntegratorStep)
        cls = {"1.0": FMU1Model, "2.0": FMU2Model, "3.0": FMU3Model}[self.version]
        self.raw = cls(guid=fmu.guid, unzipDirectory=unzipdir,
                       modelIdentifier=fmu.identifier, instanceName=name)
        self.integrator = None
        self.log = None  # the run's ssp.cosim.fmilog.FmiLog, once instantiated
        self.next_event: float | None = None  # the FMU's next time event
        self.continuous = False  # in continuous-time mode (FMI 2.0/3.0), integrating
        self.pending = False  # an input changed: an event at the start of the next step
        self._last_set: dict[tuple, list] = {}

    # -- life cycle ---------------------------------------------------------------

    def instantiate(self, log) -> None:
        self.log = log
        super().instantiate(log)

    def exit_initialization(self) -> None:
        raw = self.raw
        if self.version == "1.0":
            raw.setTime(self.t0)
            converged, _, _, terminate, defined, next_time = raw.initialize()
            self._next(defined, next_time)
            if not (converged or terminate):
                terminate = self._event_update()
        else:
            raw.exitInitializationMode()
            terminate = self._event_update()
        if terminate:
            raise RuntimeError("the FMU asked to end the simulation in its initial "
                               "event iteration")
        self._enter_continuous()
        self.initialized = True
        self.integrator = self._make_integrator()

    def free(self) -> None:
        raw = self.raw
        free = {"1.0": "fmi1FreeModelInstance", "2.0": "fmi2FreeInstance",
                "3.0": "fmi3FreeInstance"}[self.version]
        getattr(raw, free)(raw.component)
        self.integrator = None

    # -- the step -----------------------------------------------------------------

    def do_step(self, t: float, h: float) -> float | None:
        """Integrate from ``t`` to ``t + h`` through every event; None, or the time the
        FMU reached when it asks to end the simulation (as a co-simulation slave's
        ``do_step``). A failure of the integrator joins the FMU's log messages,
        so the master's error gives it."""
        try:
            return self._integrate(t, h)
        except RuntimeError as error:
            if self.log is not None:
                self.log.add(self.name, 3, f"{self.settings.solver}: {error}")
            raise

    def _integrate(self, t: float, h: float) -> float | None:
        end = t + h
        if self.pending and self._event(t):
            return t
        time = t
        while not (time >= end or _close(time, end)):
            target = end
            time_event = False
            if self.next_event is not None and (self.next_event < end
                                                or _close(self.next_event, end)):
                if self.next_event < time or _close(self.next_event, time):
                    raise RuntimeError(f"the FMU's next time event t = {self.next_event!r} "
                                       f"s is not after the current time {time!r} s")
                target = self.next_event if not _close(self.next_event, end) else end
                time_event = True
            state_event, _, time = self.integrator.step(time, target)
            if _close(time, target):
                time = target
            self.raw.setTime(time)
            step_event, terminate = self._completed_step()
            if terminate:
                return time
            time_event = time_event and time == target
            if (time_event or state_event or step_event) and self._event(time):
                return time
        return None

    def _completed_step(self) -> tuple[bool, bool]:
        """(step event, terminate) of fmiCompletedIntegratorStep, if the FMU asks for it."""
        if not self.needs_completed_step:
            return False, False
        if self.version == "1.0":
            return bool(self.raw.completedIntegratorStep()), False
        event, terminate = self.raw.completedIntegratorStep()
        return bool(event), bool(terminate)

    def _event(self, time: float) -> bool:
        """An event at ``time``: the FMU's event iteration, then the integrator restarts;
        True when the FMU asks to end the simulation."""
        self._enter_event_mode()
        if self._event_update():
            return True
        self._enter_continuous()
        self.pending = False
        self.integrator.reset(time)
        return False

    def _enter_event_mode(self) -> None:
        if self.version != "1.0" and self.continuous:
            self.raw.enterEventMode()
        self.continuous = False

    def _enter_continuous(self) -> None:
        if self.version != "1.0":
            self.raw.enterContinuousTimeMode()
        self.continuous = True

    def _event_update(self) -> bool:
        """The event iteration until the FMU asks for no further update; True when it
        asks to end the simulation. Keeps its next time event."""
        raw = self.raw
        while True:
            if self.version == "1.0":
                converged, _, _, terminate, defined, next_time = raw.eventUpdate()
                again = not converged
            else:
                update = raw.newDiscreteStates if self.version == "2.0" else (
                    raw.updateDiscreteStates)
                again, terminate, _, _, defined, next_time = update()
            if terminate:
                return True
            if not again:
                self._next(defined, next_time)
                return False

    def _next(self, defined: bool, next_time: float) -> None:
        self.next_event = float(next_time) if defined else None

    # -- values -------------------------------------------------------------------

    def set(self, kind: str, vrs: list[int], values: list) -> None:
        """Set values; once integrating, a value that differs from the one set before
        is an event (:meth:`do_step` runs it at the start of the step)."""
        if self.continuous or self.pending:
            key = (kind, tuple(vrs))
            if self._last_set.get(key) == list(values):
                return
            self._enter_event_mode()
            self.pending = True
        super().set(kind, vrs, values)
        self._last_set[(kind, tuple(vrs))] = list(values)

    # -- the integrator -----------------------------------------------------------

    def _make_integrator(self):
        raw = self.raw
        settings = self.settings
        get_dx = raw.getContinuousStateDerivatives if self.version == "3.0" else (
            raw.getDerivatives)
        calls = dict(nx=self.nx, nz=self.nz, get_x=raw.getContinuousStates,
                     set_x=raw.setContinuousStates, get_dx=get_dx,
                     get_z=raw.getEventIndicators)
        if settings.solver == "euler":
            return ForwardEuler(set_time=raw.setTime, step=settings.solver_step, **calls)
        from fmpy.sundials import CVodeSolver  # loads the SUNDIALS libraries

        nominals = raw.getNominalContinuousStates if self.version == "1.0" else (
            raw.getNominalsOfContinuousStates)
        max_step = settings.max_step if settings.max_step is not None else math.inf
        return CVodeSolver(get_nominals=nominals, set_time=raw.setTime, input=_NoInput(),
                           startTime=self.t0, maxStep=max_step,
                           relativeTolerance=settings.relative_tolerance, **calls)


class ForwardEuler:
    """Forward Euler with internal steps of at most ``step`` seconds (None: one step to
    the target); the same interface as fmpy's CVodeSolver: ``step(t, target)`` returns
    (state event, roots, time reached), ``reset(t)`` after an event."""

    def __init__(self, nx, nz, get_x, set_x, get_dx, get_z, set_time, step):
        self.get_x, self.set_x, self.get_dx, self.get_z = get_x, set_x, get_dx, get_z
        self.set_time = set_time
        self.h = step
        self.x, self.dx = np.zeros(nx), np.zeros(nx)
        self.z, self.z_before = np.zeros(nz), np.zeros(nz)
        self._px = self.x.ctypes.data_as(POINTER(c_double))
        self._pdx = self.dx.ctypes.data_as(POINTER(c_double))
        self._pz = self.z.ctypes.data_as(POINTER(c_double))
        self._read_indicators()

    def _read_indicators(self) -> None:
        if self.z.size:
            self.get_z(self._pz, self.z.size)

    def step(self, t: float, target: float):
        """One internal step from ``t`` towards ``target`` (the remaining time in equal
        steps of at most ``self.h``); the state event is found at its end."""
        remaining = target - t
        n = 1 if self.h is None else max(1, math.ceil(remaining / self.h - 1e-9))
        t_next = target if n == 1 else t + remaining / n
        if self.x.size:
            self.get_x(self._px, self.x.size)
            self.get_dx(self._pdx, self.x.size)
            self.x += (t_next - t) * self.dx
        self.set_time(t_next)
        if self.x.size:
            self.set_x(self._px, self.x.size)
        self.z_before[:] = self.z
        self._read_indicators()
        roots = np.where((self.z_before < 0) & (self.z >= 0), -1,
                         np.where((self.z_before > 0) & (self.z <= 0), 1, 0))
        return bool(roots.any()), roots, t_next

    def reset(self, t: float) -> None:
        self._read_indicators()
