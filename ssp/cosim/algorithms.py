"""Co-simulation algorithms: who steps when, and with which inputs (after libcosim's
``cosim::algorithm``).

An :class:`Algorithm` is set up once, before any FMU is loaded (it chooses its
stepping order), finishes the initialisation (how the FMUs leave initialisation mode)
and then takes one communication step at a time. The execution
(:class:`ssp.cosim.execution.Simulation`) owns the FMUs, the clock, the observers and
the manipulators; it calls, in this order:

1. ``setup(execution)``: once, when the execution is made;
2. ``initialize(execution)``: after every FMU is instantiated, has its parameters and
   took part in the exchange in initialisation mode; the algorithm takes them out of
   initialisation mode and reads every unit's outputs at t0;
3. ``step(t, h, t_next, recorded)``: once per communication step, from ``t`` to
   ``t_next`` (``h`` = t_next - t); ``recorded`` says whether ``t_next`` is a recorded
   point, where the units read their recorded outputs too.

A third algorithm is a new subclass, passed as ``Settings(algorithm=MyAlgorithm)``
(a class or an instance) or registered by name in :data:`ALGORITHMS`.

The two built-in algorithms, exactly these classes (not a subclass), step FMI 2.0
co-simulation FMUs in process through the compiled step loop (:mod:`ssp.cosim.stepper`),
which makes the calls of their :meth:`Algorithm.step` in C: a change of ``step`` here
must be made in ``stepper.c`` too (tests/test_cosim_stepper.py compares the calls).

``jacobi`` (libcosim's fixed-step algorithm): every FMU steps from t_k with inputs
taken from the outputs at t_k.

``gauss-seidel`` (the default): FMUs step one after the other in dependency order,
each with the newest outputs of those before it. The order is a topological order of
the connection graph; a feedback loop is opened at the component that reads the most
signals from the loop (ties: the order of the .ssd). In a plant-actuator-controller
loop that is the controller, which reads every measurement: it sees one consistent
snapshot of the plant at t_k, like a sampled-data controller, and the actuator and
plant then follow with the fresh command and force. The FMUs leave initialisation mode
in a topological order that opens a loop at the component reading the fewest loop
signals (ties: .ssd order; a plant, whose outputs at t0 are its state alone, comes
first), each with inputs set from the outputs at t0 of those before it, so the
recorded row at t0 is consistent. Jacobi leaves initialisation mode like libcosim,
with the values read in initialisation mode.
"""
from __future__ import annotations

from ..description.model import System
from ..errors import SettingsError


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


class Algorithm:
    """A fixed-step co-simulation algorithm. Subclasses give ``name`` and :meth:`step`;
    the defaults step the components in .ssd order and leave initialisation mode as
    Jacobi does.

    After :meth:`setup`, ``units`` holds the units (:class:`ssp.cosim.units.Unit`) in
    stepping order and ``check_finite(unit, t_next, t)`` stops the run on a non-finite
    output of ``unit`` after the step from ``t``.
    """

    name = "custom"

    def __init__(self):
        self.units: list = []
        self.check_finite = None

    def order(self, system: System) -> list[str]:
        """The stepping order of the components (default: the .ssd's)."""
        return system.component_names()

    def setup(self, execution) -> None:
        """Once, before any FMU is loaded: take the units in stepping order."""
        self.units = [execution.units[name] for name in self.order(execution.system)]
        self.check_finite = execution.check_finite

    def initialize(self, execution) -> None:
        """Leave initialisation mode: every FMU with the inputs of the exchange in
        initialisation mode (libcosim's way), then the late inputs of FMI 1.0 FMUs,
        then every unit's outputs at t0."""
        for name in execution.units:
            execution.leave_initialization(name)
        execution.exchange_late_inputs()
        for name in execution.units:
            execution.read_outputs(name)

    def step(self, t: float, h: float, t_next: float, recorded: bool) -> None:
        """One communication step from ``t`` to ``t_next`` = t + h."""
        raise NotImplementedError(f"the algorithm {self.name!r} has no step")


class Jacobi(Algorithm):
    """Every unit's inputs from the outputs at t_k, then every step, then the outputs."""

    name = "jacobi"

    def step(self, t: float, h: float, t_next: float, recorded: bool) -> None:
        units = self.units
        for unit in units:
            unit.set_inputs(t)
        for unit in units:
            unit.do_step(t, h)
        for unit in units:
            unit.get_outputs(t, recorded)
        check_finite = self.check_finite
        for unit in units:
            check_finite(unit, t_next, t)


class GaussSeidel(Algorithm):
    """Each unit in turn, in dependency order: inputs from the newest outputs, step,
    outputs."""

    name = "gauss-seidel"

    def order(self, system: System) -> list[str]:
        return gauss_seidel_order(system)

    def initialize(self, execution) -> None:
        """Leave initialisation mode one FMU at a time (:func:`exit_order_for`), each
        with its inputs set from the outputs at t0 of those before it."""
        for name in exit_order_for(execution.system):
            execution.write_inputs(name)
            execution.leave_initialization(name)
            execution.read_outputs(name)

    def step(self, t: float, h: float, t_next: float, recorded: bool) -> None:
        check_finite = self.check_finite
        for unit in self.units:
            unit.set_inputs(t)
            unit.do_step(t, h)
            unit.get_outputs(t, recorded)
            check_finite(unit, t_next, t)


# the algorithms ``Settings.algorithm`` may name
ALGORITHMS: dict[str, type[Algorithm]] = {"gauss-seidel": GaussSeidel, "jacobi": Jacobi}


def make_algorithm(choice) -> Algorithm:
    """The algorithm ``Settings.algorithm`` asks for: a name in :data:`ALGORITHMS`, an
    :class:`Algorithm` subclass, or an instance (used as it is, by one execution)."""
    if isinstance(choice, Algorithm):
        return choice
    if isinstance(choice, type) and issubclass(choice, Algorithm):
        return choice()
    if isinstance(choice, str) and choice in ALGORITHMS:
        return ALGORITHMS[choice]()
    raise SettingsError("algorithm", "unknown {algorithm} {value!r} (choose {names})",
                        value=choice, names=" or ".join(ALGORITHMS))
