"""Typed value exchange: connections of every FMI type, with transformations and unit
conversions, between FMUs of FMI 1.0, 2.0 and 3.0.

The fast path (:class:`ssp.cosim.units.RealUnit`) moves Real values between FMI 2.0
FMUs straight through ctypes; it runs every system whose connections and outputs are
all FMI 2.0 Real scalars passed unchanged (the riser). Every other system runs on
:class:`TypedUnit`: both implement :class:`ssp.cosim.units.Unit`, the methods an
algorithm drives.

Values travel as Python values of their type (float, exact int, bool, str), so an
Int64 or UInt64 is never rounded on a connection. Each connection applies its function
(:func:`ssp.description.interface.connection_links`: unit conversion, then the
transformation) and the value is then made the target's type: an integer outside the
target type's range, or a value a mapping has no entry for, stops the run naming the
connection.

Each unit pushes its outputs, converted, to the inputs they feed as soon as it has read
them; a unit's inputs are then set from what was pushed to it. In both algorithms this
is the value the fast path would pass (Jacobi: outputs at t_k; Gauss-Seidel: the newest).
FMI 1.0 has no initialisation mode: its outputs are read in the initialisation
exchange as libcosim reads them (before fmiInitializeSlave); an FMI 1.0 FMU that
refuses that is read only after fmiInitializeSlave, and the inputs it feeds keep their
start values until then.

Recording: the signal vector ``y`` holds every numeric output element (Boolean as 0/1,
integers as doubles: exact up to 2**53), then one column per connected numeric input
element, holding its source's value after the connection's function: row k holds the
value computed from the outputs at t_k, as the fast path records an input. String
and FMI 3.0 Binary values are exchanged but not recorded (the CSV is numeric); read
them with ``Simulation.read``. An FMI 3.0 array ``a`` of shape (2, 3) records as
``a[1,1]`` ... ``a[2,3]``.

An FMI 3.0 array input connected element by element (``u[1]`` only) is set whole, as
FMI 3.0 sets arrays: its other elements keep the values the FMU holds when its inputs
are first set (its start values, or the values its parameter bindings gave it).
"""
from __future__ import annotations

import itertools

import numpy as np

from ..description.interface import FmuInterface, Link, Variable
from ..description.transforms import UnmappedValueError
from ..description.types import (BINARY, BOOLEAN, FLOAT, INTEGER, STRING, exchanged, family,
                                 in_range, numeric)
from ..errors import InitializationError, SimulationError
from ..records import record
from .slaves import status_of
from .units import EndHandler, StatusHandler

__all__ = ["Column", "TypedUnit", "element_names", "fits_fast_path", "lay_out",
           "status_of"]


@record(frozen=True)
class Column:
    """One recorded output element (the master names a non-finite one by ``name``)."""

    name: str


def element_names(var: Variable) -> list[str]:
    """The names of the elements of ``var``: its name for a scalar, ``a[i,j]`` (1-based)
    for an array."""
    if not var.shape:
        return [var.name]
    return [f"{var.name}[{','.join(str(i + 1) for i in index)}]"
            for index in itertools.product(*(range(n) for n in var.shape))]


def _start_values(var: Variable) -> list:
    fam = family(var.kind)
    zero = {FLOAT: 0.0, INTEGER: 0, BOOLEAN: False, STRING: "", BINARY: b""}.get(fam, 0)
    start = var.start
    if start is None or var.shape:
        return [zero] * var.size
    try:
        if fam == FLOAT:
            return [float(start)]
        if fam == BOOLEAN:
            return [str(start).lower() in ("true", "1")]
        if fam == STRING:
            return [str(start)]
        if fam == BINARY:
            return [bytes.fromhex(str(start))]
        return [int(start)]
    except (TypeError, ValueError):
        return [zero]


def fits_fast_path(interfaces: dict[str, FmuInterface], links: list[Link]) -> bool:
    """True when every FMU is FMI 2.0 with only Real scalar outputs and every connection
    passes a Real scalar unchanged: the master's ctypes Real path runs it."""
    for fmu in interfaces.values():
        if fmu.fmi_version != "2.0":
            return False
        if any(v.kind != "Real" or v.shape for v in fmu.outputs()):
            return False
    return all(lk.function is None and lk.source.var.kind == "Real"
               and lk.target.var.kind == "Real" and not lk.target.var.shape
               for lk in links)


class TypedUnit:
    """One FMU instance on the typed path (a :class:`ssp.cosim.units.Unit`)."""

    def __init__(self, name: str, fmu: FmuInterface, y: np.ndarray, columns: slice,
                 out_cols: dict[str, list[int]], links: list[Link]):
        self.name = name
        self.interface = fmu
        self.adapter = None
        self.slave = None
        self.unzipdir = None
        self.status = 0
        self.y = y
        self.columns = columns
        self.out_view = y[columns]
        self.outputs = [Column(n) for v in fmu.outputs() if numeric(v.kind)
                        for n in element_names(v)]
        self.n_out = len(self.outputs)
        self.out_zeros = np.zeros(self.n_out)
        self.outgoing: list[tuple[Link, TypedUnit, list | None]] = []  # filled by lay_out
        outputs = [v for v in fmu.outputs() if exchanged(v.kind)]
        self.values = {v.name: _start_values(v) for v in outputs}
        self._out_groups = _groups(outputs)
        self._out_cols = out_cols
        self._connected = bool(links)  # links whose target is this unit
        targets = {lk.target.var.name: lk.target.var for lk in links}
        self.inputs = {name: _start_values(var) for name, var in targets.items()}
        self._in_groups = _groups(targets.values())
        # array inputs connected in part: {name: the elements no connection sets}, taken
        # from the FMU before its inputs are first set
        connected: dict[str, set[int]] = {}
        for lk in links:
            connected.setdefault(lk.target.var.name, set()).update(
                range(lk.target.first, lk.target.first + lk.target.count))
        self._unset = {name: [i for i in range(var.size) if i not in connected[name]]
                       for name, var in targets.items() if len(connected[name]) < var.size}
        self.on_status = None
        self.on_end = None
        self.missed_init = False  # an FMI 1.0 FMU that could not be read in initialisation

    # -- the Unit interface (ssp.cosim.units.Unit) -----------------------------------

    def bind_calls(self, on_status: StatusHandler, on_end: EndHandler | None = None) -> None:
        self.on_status = on_status
        self.on_end = on_end

    def read_outputs(self, t: float | None = None) -> None:
        """Read every output and push it, converted, to the inputs it feeds. An FMI 1.0
        FMU that refuses to be read before fmiInitializeSlave is skipped until then."""
        for kind, (vrs, n, members) in self._out_groups.items():
            try:
                values = self.adapter.get(kind, vrs, n)
            except Exception:
                if self.adapter.readable_in_init:
                    raise
                self.missed_init = True  # FMI 1.0, unreadable before fmiInitializeSlave
                return
            at = 0
            for var in members:
                self.values[var.name] = values[at: at + var.size]
                at += var.size
        y = self.y
        for name, cols in self._out_cols.items():
            for col, value in zip(cols, self.values[name]):
                y[col] = float(value)
        lenient = not self.adapter.initialized
        for link, unit, cols in self.outgoing:
            source, target = link.source, link.target
            values = self.values[source.var.name][source.first: source.first + source.count]
            try:
                values = [unit._converted(link, v, t) for v in values]
            except SimulationError:
                if lenient:  # a value read in initialisation mode, before the FMU's own
                    continue  # start-up: the input keeps what it had
                raise
            unit.inputs[target.var.name][target.first: target.first + target.count] = values
            if cols is not None:
                for col, value in zip(cols, values):
                    y[col] = float(value)

    def write_inputs(self) -> None:
        """Set every connected input to what its sources pushed."""
        if not self._connected:
            return
        if self._unset:
            self._keep_unset()
        for kind, (vrs, _, members) in self._in_groups.items():
            flat = [v for var in members for v in self.inputs[var.name]]
            self.adapter.set(kind, vrs, flat)

    def _keep_unset(self) -> None:
        """Take the elements of partly connected array inputs that no connection sets
        from the FMU (once, before the inputs are first set), so setting the whole array
        leaves them as they were."""
        for name, unset in self._unset.items():
            var = self.interface.variables[name]
            held = self.adapter.get(var.kind, [var.vr], var.size)
            values = self.inputs[name]
            for i in unset:
                values[i] = held[i]
        self._unset = {}

    def set_inputs(self, t: float) -> None:
        try:
            self.write_inputs()
        except Exception as error:
            self.on_status(self, "setInputs", status_of(error), t)

    def do_step(self, t: float, h: float) -> None:
        try:
            reached = self.adapter.do_step(t, h)
        except Exception as error:
            self.on_status(self, "doStep", status_of(error), t)
            return
        if reached is None:
            return
        if self.on_end is None:
            raise SimulationError(
                f"component '{self.name}' ({self.interface.path.name}) asked to end the "
                f"simulation in the step from t = {t:.6g} s", self.name, t, t)
        self.on_end(self, t, reached)

    def get_outputs(self, t: float, recorded: bool = True) -> None:
        try:
            self.read_outputs(t)
        except SimulationError:
            raise
        except Exception as error:
            self.on_status(self, "getOutputs", status_of(error), t)

    # -- values -------------------------------------------------------------------

    def _converted(self, link: Link, value, t):
        target = link.target.var
        # at initialisation (t None) a value the input cannot take is bad input
        failure = SimulationError if t is not None else InitializationError
        if link.function is not None:
            try:
                value = link.function(value)
            except UnmappedValueError as error:
                raise failure(
                    f"connection {link.connection}: {error} at t = {_t(t)}",
                    self.name, t or 0.0, t) from None
        fam = family(target.kind)
        if fam == FLOAT:
            return float(value)
        if fam == BOOLEAN:
            return bool(value)
        if fam == STRING:
            return str(value)
        if fam == BINARY:
            return bytes(value)
        value = int(value)
        if not in_range(target.kind, value):
            raise failure(
                f"connection {link.connection}: the value {value} is outside the range "
                f"of the input's type {target.kind} at t = {_t(t)}", self.name,
                t or 0.0, t)
        return value


def _t(t) -> str:
    return "initialisation" if t is None else f"{t:.6g} s"


def _groups(variables) -> dict[str, tuple[list[int], int, list[Variable]]]:
    """{kind: (value references, number of values, variables)} in the given order."""
    groups: dict[str, tuple[list[int], int, list[Variable]]] = {}
    for var in variables:
        vrs, n, members = groups.get(var.kind, ([], 0, []))
        groups[var.kind] = (vrs + [var.vr], n + var.size, members + [var])
    return groups


def lay_out(system, interfaces: dict[str, FmuInterface], links: list[Link],
            extra: int = 0):
    """The typed path's signal vector and units: (columns, y, connected_inputs, units),
    in the master's conventions (columns: (component, output element) per numeric
    output element, .ssd order; connected_inputs: (component, input element, column))."""
    columns: list[tuple[str, str]] = []
    out_cols: dict[str, dict[str, list[int]]] = {}
    slices = {}
    for comp in system.components:
        start = len(columns)
        out_cols[comp.name] = {}
        for var in interfaces[comp.name].outputs():
            if not numeric(var.kind):
                continue
            names = element_names(var)
            out_cols[comp.name][var.name] = list(range(len(columns), len(columns) + len(names)))
            columns += [(comp.name, n) for n in names]
        slices[comp.name] = slice(start, len(columns))
    connected_inputs = []
    in_cols: list[list[int] | None] = []
    next_col = len(columns)
    for link in links:
        target = link.target
        if not numeric(target.var.kind):
            in_cols.append(None)
            continue
        names = element_names(target.var)[target.first: target.first + target.count]
        cols = list(range(next_col, next_col + len(names)))
        next_col += len(names)
        in_cols.append(cols)
        connected_inputs += [(target.component, n, col) for n, col in zip(names, cols)]
    y = np.zeros(next_col + extra)  # ``extra`` trailing places: the system's values
    units: dict[str, TypedUnit] = {}
    for comp in system.components:
        mine = [lk for lk in links if lk.target.component == comp.name]
        units[comp.name] = TypedUnit(comp.name, interfaces[comp.name], y, slices[comp.name],
                                     out_cols[comp.name], mine)
    for link, cols in zip(links, in_cols):
        units[link.source.component].outgoing.append(
            (link, units[link.target.component], cols))
    return columns, y, connected_inputs, units
