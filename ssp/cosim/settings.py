"""How to run a system: times, algorithm, parameter overrides and a scenario."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..description.model import System
from ..description.plans import Override
from ..errors import UserError
from .scenario import Scenario
from .timeline import steps_before

ALGORITHMS = ("gauss-seidel", "jacobi")
MAX_STEPS = 10_000_000  # communication steps of one run (the time points are built first)


@dataclass
class Settings:
    """How to run a system; None takes the value from the system's DefaultExperiment."""

    start: float | None = None
    stop: float | None = None
    step: float | None = None
    algorithm: str = "gauss-seidel"
    params: list[Override] = field(default_factory=list)  # set after the bindings, in order
    progress: bool | None = None  # None: a bar on a terminal for runs over 1000 steps
    scenario: Scenario | None = None  # time-stamped changes during the run
    isolate: bool = False  # each FMU in a worker process of its own (ssp.cosim.isolation)
    timeout: float | None = None  # seconds any one FMI call may take (with isolate)
    workdir: str | None = None  # where FMUs are unzipped (None: the system's temp folder)
    record: tuple[str, ...] = ()  # fnmatch patterns of the columns to record (empty: all)
    interval: float | None = None  # record every this many seconds (a multiple of the step)


def check_isolation(settings: Settings) -> None:
    """``timeout`` needs ``isolate`` and is a positive finite number of seconds."""
    if settings.timeout is None:
        return
    if not settings.isolate:
        raise UserError("--timeout needs --isolate (a call that hangs can only be "
                        "stopped in a worker process)")
    if not (math.isfinite(settings.timeout) and settings.timeout > 0):
        raise UserError(f"--timeout {settings.timeout!r} must be a positive number of "
                        f"seconds")


def experiment_times(system: System, settings: Settings) -> tuple[float, float, float, int]:
    """(t0, stop, h, number of steps), checked. The run ends at the last communication
    point not after the stop time."""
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
    ratio = (stop - t0) / h
    if not ratio <= MAX_STEPS:  # also an overflow to inf
        raise UserError(f"the run from {t0!r} to {stop!r} s with step {h!r} s would take "
                        f"more than {MAX_STEPS} communication steps (the limit)")
    n = int(math.floor(ratio + 1e-9))
    if n < 1:
        raise UserError(f"step {h!r} is longer than the run from {t0!r} to {stop!r}")
    return t0, stop, h, n


def recorded_steps(settings: Settings, h: float, n_steps: int) -> np.ndarray:
    """The step indices k whose communication points are recorded: every one, or with
    ``interval`` every m-th (m = interval / h, a whole number in exact decimal
    arithmetic), and always the last one, so a run ends with its final state."""
    if settings.interval is None:
        return np.arange(n_steps + 1)
    interval = settings.interval
    if not (math.isfinite(interval) and interval > 0):
        raise UserError(f"--interval {interval!r} must be a positive number of seconds")
    ratio = steps_before(interval, h)
    if ratio.denominator != 1:
        raise UserError(f"--interval {interval!r} is not a whole multiple of the "
                        f"communication step {h!r}")
    every = np.arange(0, n_steps + 1, int(ratio))
    return every if every[-1] == n_steps else np.append(every, n_steps)
