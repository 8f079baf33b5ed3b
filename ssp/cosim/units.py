"""Units of the exchange: one FMU instance each, as the execution and its algorithms
step it.

:class:`Unit` is the interface both kinds of unit implement with the same signatures:
:class:`RealUnit` (here), the fast path that moves Real values between FMI 2.0 FMUs
straight through ctypes, and :class:`ssp.cosim.exchange.TypedUnit`, which exchanges
values of every type between FMUs of FMI 1.0, 2.0 and 3.0. An algorithm
(:mod:`ssp.cosim.algorithms`) calls only these methods, so it runs either kind.

A unit's outputs land in its columns of the execution's shared signal vector ``y``
(``out_view`` is its slice); its inputs are taken from ``y`` (Real path) or from what
its sources pushed to it (typed path).
"""
from __future__ import annotations

import ctypes
from typing import Callable, Protocol, runtime_checkable

import numpy as np
from fmpy.fmi2 import fmi2ValueReference

from ..description.interface import FmuInterface

# on_status(unit, function, status, t): a status other than OK from an FMI call
StatusHandler = Callable[["Unit", str, int, float], None]
# on_end(unit, t, reached): the FMU asked to end the simulation in the step from t,
# having reached the time ``reached``
EndHandler = Callable[["Unit", float, float], None]
DISCARD = 2  # fmi2Discard


@runtime_checkable
class Unit(Protocol):
    """One FMU instance in the exchange: the calls of an algorithm, and what the
    execution keeps of the instance."""

    name: str  # the component
    interface: FmuInterface  # its FMU's model description, as the engine reads it
    adapter: object  # its ssp.cosim.slaves.Slave once instantiated, else None
    slave: object  # the adapter's fmpy slave (or isolation proxy), else None
    unzipdir: str | None  # the folder its FMU is unzipped into
    status: int  # the worst FMI status seen (3 error, 4 fatal)
    outputs: list  # one entry with a ``name`` per element of out_view
    out_view: np.ndarray  # its outputs in the signal vector
    out_zeros: np.ndarray  # zeros of that length (the finiteness check)

    def bind_calls(self, on_status: StatusHandler, on_end: EndHandler | None = None) -> None:
        """Before the first step: take the step's calls; ``on_status`` handles a status
        other than OK of a step's call (it raises, or returns for a warning);
        ``on_end`` takes the FMU's request to end the simulation (the step's other
        calls still run; without ``on_end`` the request is an error)."""

    def read_outputs(self, t: float | None = None) -> None:
        """Read every output (initialisation: ``t`` None, or the start time); a failure
        raises."""

    def write_inputs(self) -> None:
        """Set every connected input (initialisation); a failure raises."""

    def set_inputs(self, t: float) -> None:
        """Set the connected inputs before the step from ``t``."""

    def do_step(self, t: float, h: float) -> None:
        """The step from ``t`` to ``t + h``."""

    def get_outputs(self, t: float, recorded: bool = True) -> None:
        """Read the outputs after the step from ``t``: the connected ones, and at a
        recorded point the recorded ones too."""


class StatusError(Exception):
    """An FMI call of the step loop returned a status above fmi2Warning; ``step`` is
    the index of the step it happened in (set by the execution)."""

    def __init__(self, unit: Unit, function: str, status: int):
        super().__init__(f"{function} returned status {status}")
        self.unit = unit
        self.function = function
        self.status = int(status)
        self.step = 0


class RealUnit:
    """One FMI 2.0 instance with its precomputed value-reference and value buffers, and
    the three calls of a step straight through ctypes (fmpy's FMU2Slave methods add a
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

    def bind_calls(self, on_status: StatusHandler, on_end: EndHandler | None = None) -> None:
        """Take the step's three functions from the instantiated slave's library (at
        the start of a run); ``on_status`` handles a status other than OK, ``on_end``
        the FMU's request to end the simulation (fmi2Discard with fmi2Terminated)."""
        slave = self.slave
        self.component = slave.component
        self._set_real = slave.dll.fmi2SetReal
        self._do_step = slave.dll.fmi2DoStep
        self._get_real = slave.dll.fmi2GetReal
        self.on_status = on_status
        self.on_end = on_end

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
            self.step_status(status, t, h)

    def step_status(self, status: int, t: float, h: float) -> None:
        """A status other than fmi2OK from fmi2DoStep(t, h) (here, or in the compiled
        loop, :mod:`ssp.cosim.stepper`): an fmi2Discard with fmi2Terminated is the
        FMU's request to end the simulation, anything else goes to ``on_status``."""
        if status == DISCARD and self.on_end is not None:
            reached = self.adapter.ending(t + h)
            if reached is not None:
                self.on_end(self, t, reached)
                return
        self.on_status(self, "fmi2DoStep", status, t)

    def get_outputs(self, t: float, recorded: bool = True) -> None:
        """fmi2GetReal into the unit's columns of the signal vector: of the connected
        outputs, and at a recorded point of the recorded ones too."""
        n = self.n_record if recorded else self.n_link
        status = self._get_real(self.component, self.out_vr, n, self.out_ptr)
        if status:
            self.on_status(self, "fmi2GetReal", status, t)

    def read_outputs(self, t: float | None = None) -> None:
        """fmi2GetReal of every output (initialisation; fmpy raises on failure)."""
        self.slave.fmi2GetReal(self.slave.component, self.out_vr, self.n_out, self.out_ptr)

    def write_inputs(self) -> None:
        """fmi2SetReal of the connected inputs (initialisation; fmpy raises on failure)."""
        if self.n_in:
            np.take(self.y, self.in_src, out=self.u)
            self.slave.fmi2SetReal(self.slave.component, self.in_vr, self.n_in, self.in_ptr)
