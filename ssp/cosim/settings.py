"""How to run a system: times, algorithm, parameter overrides and a scenario."""
from __future__ import annotations

import math
from dataclasses import field
from typing import TYPE_CHECKING

import numpy as np

from ..description.model import System
from ..description.plans import Override
from ..errors import SettingsError
from ..records import record
from .scenario import Scenario
from .timeline import rounded_steps, steps_before

if TYPE_CHECKING:
    from .algorithms import Algorithm

# internal steps of the fixed-step integrator in one communication step, at most
MAX_SOLVER_STEPS = 1_000_000
MAX_STEPS = 10_000_000  # communication steps of one run (the time points are built first)


@record
class Settings:
    """How to run a system; None takes the value from the system's DefaultExperiment."""

    start: float | None = None
    stop: float | None = None
    step: float | None = None
    # a name in ssp.cosim.algorithms.ALGORITHMS, or an Algorithm subclass or instance
    algorithm: str | type[Algorithm] | Algorithm = "gauss-seidel"
    params: list[Override] = field(default_factory=list)  # set after the bindings, in order
    progress: bool | None = None  # None: a bar on a terminal for runs over 1000 steps
    scenario: Scenario | None = None  # time-stamped changes during the run
    isolate: bool = False  # each FMU in a worker process of its own (ssp.cosim.isolation)
    timeout: float | None = None  # seconds any one FMI call may take (with isolate)
    workdir: str | None = None  # where FMUs are unzipped (None: the system's temp folder)
    # with workdir (a batch's work folder): unzip each FMU once per process and reuse
    # the folder in the process's later runs (ssp.cosim.instances); it goes with workdir
    reuse_unzipped: bool = False
    record: tuple[str, ...] = ()  # fnmatch patterns of the columns to record (empty: all)
    interval: float | None = None  # record every this many seconds (a multiple of the step)
    # model exchange FMUs (ssp.cosim.modelexchange): the integrator between communication
    # points, "cvode" (variable step, error-controlled) or "euler" (forward Euler)
    solver: str = "cvode"
    relative_tolerance: float = 1e-5  # cvode's; absolute: this times each state's nominal
    max_step: float | None = None  # cvode's longest internal step, s (None: no limit)
    solver_step: float | None = None  # euler's internal step, s (None: the communication step)
    # the built-in algorithms' steps in C when every FMU is FMI 2.0 co-simulation in
    # process (ssp.cosim.stepper; bit-identical results); False: the Python loop
    compiled_loop: bool = True


def check_isolation(settings: Settings) -> None:
    """``timeout`` needs ``isolate`` and is a positive finite number of seconds."""
    if settings.timeout is None:
        return
    if not settings.isolate:
        raise SettingsError("timeout", "{timeout} needs {isolate} (a call that hangs can "
                            "only be stopped in a worker process)")
    if not (math.isfinite(settings.timeout) and settings.timeout > 0):
        raise SettingsError("timeout", "{timeout} {value!r} must be a positive number of "
                            "seconds", value=settings.timeout)


SOLVERS = ("cvode", "euler")


def check_solver(settings: Settings) -> None:
    """The integrator of model exchange FMUs: a known solver, a relative tolerance in
    (0, 1), steps that are positive finite numbers of seconds."""
    if settings.solver not in SOLVERS:
        raise SettingsError("solver", "unknown {solver} {value!r} (choose {names})",
                            value=settings.solver, names=", ".join(SOLVERS))
    tolerance = settings.relative_tolerance
    if not (isinstance(tolerance, (int, float)) and 0 < tolerance < 1):
        raise SettingsError("relative_tolerance", "{relative_tolerance} {value!r} must be "
                            "a number between 0 and 1", value=tolerance)
    for label in ("max_step", "solver_step"):
        value = getattr(settings, label)
        if value is not None and not (isinstance(value, (int, float))
                                      and math.isfinite(value) and value > 0):
            raise SettingsError(label, "{%s} {value!r} must be a positive number of "
                                "seconds" % label, value=value)


def experiment_times(system: System, settings: Settings) -> tuple[float, float, float, int]:
    """(t0, stop, h, number of steps), checked. The run ends at the last communication
    point not after the stop time."""
    exp = system.experiment
    t0 = settings.start if settings.start is not None else exp.start_time
    stop = settings.stop if settings.stop is not None else exp.stop_time
    h = settings.step if settings.step is not None else exp.step_size
    if h is None:
        raise SettingsError("step", "{origin}: no step size (no OSP FixedStepAlgorithm "
                            "or OMSimulator FixedStepMaster annotation); give {step}",
                            origin=system.origin)
    if stop is None:
        raise SettingsError("stop", "{origin}: no stop time in DefaultExperiment; give "
                            "{stop}", origin=system.origin)
    for label, value in (("start", t0), ("stop", stop), ("step", h)):
        if not math.isfinite(value):
            raise SettingsError(label, "{name} time {value!r} is not a finite number",
                                name=label, value=value)
    if not h > 0:
        raise SettingsError("step", "step {value!r} must be > 0", value=h)
    if not stop > t0:
        raise SettingsError("stop", "stop {value!r} must be > start {t0!r}", value=stop,
                            t0=t0)
    ratio = (stop - t0) / h
    if not ratio <= MAX_STEPS:  # also an overflow to inf
        raise SettingsError("step", "the run from {t0!r} to {end!r} s with step {h!r} s "
                            "would take more than {limit} communication steps (the limit)",
                            t0=t0, end=stop, h=h, limit=MAX_STEPS)
    n = int(math.floor(ratio + 1e-9))
    if settings.solver == "euler" and settings.solver_step is not None and not (
            h / settings.solver_step <= MAX_SOLVER_STEPS):
        raise SettingsError("solver_step", "{solver_step} {value!r} s would take more "
                            "than {limit} Euler steps in each communication step of {h!r} "
                            "s (the limit)", value=settings.solver_step,
                            limit=MAX_SOLVER_STEPS, h=h)
    if n < 1:
        raise SettingsError("step", "step {h!r} is longer than the run from {t0!r} to "
                            "{end!r}", h=h, t0=t0, end=stop)
    rounded = rounded_steps(t0, h, n)
    if rounded is not None:
        t, spacing, shortest, longest = rounded
        raise SettingsError("step", "{step} {h!r} s cannot be kept in double precision at "
                            "t = {t!r} s, where doubles are {spacing!r} s apart: the steps "
                            "between communication points would be {shortest!r} to "
                            "{longest!r} s; give a longer {step} or a {start} nearer 0",
                            h=h, t=t, spacing=spacing, shortest=shortest, longest=longest)
    return t0, stop, h, n


def recorded_steps(settings: Settings, h: float, n_steps: int) -> np.ndarray:
    """The step indices k whose communication points are recorded: every one, or with
    ``interval`` every m-th (m = interval / h, a whole number in exact decimal
    arithmetic), and always the last one, so a run ends with its final state."""
    if settings.interval is None:
        return np.arange(n_steps + 1)
    interval = settings.interval
    if not (math.isfinite(interval) and interval > 0):
        raise SettingsError("interval", "{interval} {value!r} must be a positive number "
                            "of seconds", value=interval)
    ratio = steps_before(interval, h)
    if ratio.denominator != 1:
        raise SettingsError("interval", "{interval} {value!r} is not a whole multiple of "
                            "the communication step {h!r}", value=interval, h=h)
    every = np.arange(0, n_steps + 1, int(ratio))
    return every if every[-1] == n_steps else np.append(every, n_steps)
