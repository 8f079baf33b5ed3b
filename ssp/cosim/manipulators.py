"""Manipulators: what changes a run's variables as it goes (after libcosim's
``cosim::manipulator``).

A :class:`Manipulator` is added to an execution (``Simulation.add_manipulator``). It
is given the :class:`Components` (libcosim's ``manipulable``) once, after the
initialisation, and is then called at the start of each step it acts at, before the
step: ``step_commencing(step, time)`` with the step's index k and its start time t_k.
Which steps those are it says once, in :meth:`Manipulator.steps` (None: every step),
so a run that changes nothing pays nothing per step.

A change set at t_k is applied before the step that starts at t_k: the row recorded at
t_k still holds the outputs computed without it, and [t_k, t_k + h] is the first step
that uses it (libcosim's ``step_commencing``). :class:`Changes` sets values at given
steps; the scenario of ``Settings.scenario`` runs as one.
"""
from __future__ import annotations

from typing import Iterable


class Components:
    """What a manipulator may do to the FMUs of a run: set and read a variable of a
    component by name. A failed call ends the run with a
    :class:`ssp.errors.SimulationError` naming the component, the variable, the value
    and the time, with the rows up to ``time`` kept."""

    def __init__(self, execution):
        self._execution = execution

    def set(self, component: str, variable: str, value, time: float,
            what: str = "setting") -> None:
        """Set ``component.variable`` to ``value`` before the step from ``time``;
        ``what`` names the change in an error (``"scenario change"``)."""
        self._execution.set_variable(component, variable, value, time, what)

    def read(self, component: str, variable: str):
        """The value of ``component.variable``, read through the FMU."""
        return self._execution.read(component, variable)


class Manipulator:
    """Callbacks of a run that may change its variables; each does nothing unless a
    subclass says otherwise."""

    def steps(self, n_steps: int) -> Iterable[int] | None:
        """The step indices (0 .. n_steps - 1) before which :meth:`step_commencing` is
        called; None: before every step."""
        return None

    def simulation_initialized(self, components: Components) -> None:
        """The FMUs are initialised; ``components`` is the way to change them."""

    def step_commencing(self, step: int, time: float) -> None:
        """The step ``step`` from ``time`` is about to run."""


class Changes(Manipulator):
    """Values set before given steps: ``{step: [(component, variable, value), ...]}``
    (the names as the FMUs' model descriptions spell them); ``what`` names a change in
    an error."""

    def __init__(self, changes: dict[int, list], what: str = "setting"):
        self.changes = changes
        self.what = what
        self.components: Components | None = None

    def steps(self, n_steps: int) -> Iterable[int]:
        return [k for k in self.changes if 0 <= k < n_steps]

    def simulation_initialized(self, components: Components) -> None:
        self.components = components

    def step_commencing(self, step: int, time: float) -> None:
        for component, variable, value in self.changes.get(step, ()):
            self.components.set(component, variable, value, time, self.what)


def scenario_changes(events: dict[int, tuple]) -> Changes:
    """The manipulator of a checked scenario schedule
    (:func:`ssp.cosim.scenario.schedule`: {step: ((component, variable, value), ...)})."""
    return Changes({k: [(name, var.name, value) for name, var, value in due]
                    for k, due in events.items()}, what="scenario change")
