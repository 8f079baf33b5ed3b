"""The part of our slaves that is the same in FMI 2.0 and FMI 3.0 (no FMI import).

:class:`Variable` is one row of a slave's variable table; :class:`TableCore` keeps
inputs and outputs in one flat numpy array, checks parameters, inputs and outputs, and
turns a core's error into one FMI log line with status error (the call then fails). A
non-finite input or output fails the step, so a NaN never travels on; initialisation
runs with floating-point errors raising (a step does not: that would cost 5 us a call).
``slavekit.py`` (pythonfmu, FMI 2.0) and ``slavekit3.py`` (pythonfmu3, FMI 3.0) add the
registration of the variables and the model description; this module is packed flat
into every FMU beside them.
"""
from __future__ import annotations

import math
import uuid
from dataclasses import dataclass
from typing import ClassVar, Sequence

import numpy as np


@dataclass(frozen=True)
class Variable:
    """One row of a slave's variable table.

    ``causality`` is ``"parameter"``, ``"input"`` or ``"output"``.  Parameters are
    ``tunable`` when a core can take a new value between two steps; the rest are fixed
    and read once, when initialisation mode ends.
    """

    name: str
    causality: str
    start: float = 0.0
    unit: str = ""
    description: str = ""
    integer: bool = False
    tunable: bool = False


def _all_finite(x: np.ndarray, zeros: np.ndarray) -> bool:
    """True when every entry of x is finite; ``zeros`` is np.zeros(len(x)).

    x . zeros is 0 exactly when every entry is finite and NaN otherwise (0 inf is NaN),
    in one call, about half the cost of isfinite().all() on these short vectors; the
    entries are checked one by one only when it is not 0 or raises (0 inf under
    np.seterr(invalid="raise"))."""
    try:
        if x.dot(zeros) == 0.0:
            return True
    except FloatingPointError:
        pass
    return bool(np.isfinite(x).all())


class SlaveError(Exception):
    """An error a slave reports to the importer as one log line."""


class TableCore:
    """The table, the checks and the life cycle of a slave; mixed in before pythonfmu's
    slave class. Subclasses set ``VARIABLES`` and implement :meth:`start_core` (build the
    core from :attr:`parameters`, called when initialisation mode ends) and
    :meth:`step_core` (advance the core with :attr:`inputs`, fill :attr:`outputs`)."""

    VARIABLES: ClassVar[Sequence[Variable]] = ()
    MODEL_DESCRIPTION: ClassVar[str] = ""
    #: the statuses of an error and a warning log message, set by the FMI edition's kit
    ERROR_STATUS: ClassVar[object] = None
    WARNING_STATUS: ClassVar[object] = None

    def _init_table(self) -> tuple[dict[str, int], dict[str, int]]:
        """Set up the table; return the positions of the inputs and of the outputs."""
        self.description = self.MODEL_DESCRIPTION or None
        rows = list(self.VARIABLES)
        # the GUID names the interface: the same table gives the same GUID on every build
        self.guid = uuid.uuid5(uuid.NAMESPACE_URL, "riser-cosim:" + repr(
            (type(self).__name__, self.MODEL_DESCRIPTION, tuple(rows))))
        names = [row.name for row in rows]
        if len(set(names)) != len(names):
            raise ValueError(f"{type(self).__name__}: duplicate variable names")
        self.input_names = [r.name for r in rows if r.causality == "input"]
        self.output_names = [r.name for r in rows if r.causality == "output"]
        # inputs and outputs are views of one array, so that a list of value references
        # is moved with one take/put
        n_in = len(self.input_names)
        self._io = np.zeros(n_in + len(self.output_names))
        self.inputs = self._io[:n_in]
        self.outputs = self._io[n_in:]
        self.inputs[:] = [r.start for r in rows if r.causality == "input"]
        self._zeros_in, self._zeros_out = np.zeros(n_in), np.zeros(len(self.outputs))
        self._zeros_io = np.zeros(len(self._io))
        self.parameters: dict[str, float] = {
            r.name: r.start for r in rows if r.causality == "parameter"
        }
        self.parameters_changed = False
        self.start_time = 0.0
        self._rows = rows
        self._by_name = {r.name: r for r in rows}
        self._get_index: dict[tuple, np.ndarray | None] = {}
        self._set_index: dict[tuple, np.ndarray | None] = {}
        return ({n: i for i, n in enumerate(self.input_names)},
                {n: i for i, n in enumerate(self.output_names)})

    # -- vectorised access ----------------------------------------------------------

    _INDEX_CACHE_SIZE = 64

    def _index(self, vrs, slots: dict, cache: dict):
        key = tuple(vrs)
        index = cache.get(key, False)
        if index is False:
            # a slot is a position, or a tuple of positions for an array variable
            found = [slots.get(vr) for vr in key]
            index = None if any(f is None for f in found) else np.array(
                [p for f in found for p in (f if isinstance(f, tuple) else (f,))],
                dtype=np.intp)
            if len(cache) < self._INDEX_CACHE_SIZE:
                cache[key] = index
        return index

    def _take(self, vrs, fallback):
        """The values of a list of Real/Float64 value references with one take of
        ``_io``; ``fallback(vrs)`` (pythonfmu's own getter) for anything else."""
        index = self._index(vrs, self._get_slot, self._get_index)
        return fallback(vrs) if index is None else self._io.take(index).tolist()

    def _put(self, vrs, values, fallback):
        """Set a list of Real/Float64 inputs with one put into ``_io``;
        ``fallback(vrs, values)`` (pythonfmu's own setter) for anything else."""
        index = self._index(vrs, self._set_slot, self._set_index)
        if index is None or len(values) != len(index):
            return fallback(vrs, values)
        self._io.put(index, values)

    def _set_parameter(self, name: str, value) -> None:
        self.parameters[name] = value
        self.parameters_changed = True

    def before_error_leaves(self) -> None:
        """Called just before an error leaves the slave into pythonfmu's binary."""

    # -- FMI life cycle -----------------------------------------------------------

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        self.start_time = float(start_time)

    def exit_initialization_mode(self):
        with np.errstate(over="raise", divide="raise", invalid="raise", under="ignore"):
            self._guard("exitInitializationMode", self.start_time, self._start)

    def do_step(self, current_time, step_size):
        # the hot path: one frame, one finiteness check of the inputs and outputs together
        # (every core of ours rejects a non-finite input itself, naming it, before it
        # changes its state; the check here names the input first for any other core)
        try:
            if not step_size > 0.0:
                raise SlaveError(f"communication step = {step_size!r}: must be positive")
            if self.parameters_changed:
                self._check_finite_inputs()
                self.check_finite_parameters()
                self.retune_core()
                self.parameters_changed = False
            self.step_core(float(current_time), float(step_size))
            if not _all_finite(self._io, self._zeros_io):
                self._check_finite_inputs()
                self._check_finite_outputs()
            return True
        except Exception as error:
            self._fail("doStep", current_time, error)

    def _start(self):
        self.check_finite_parameters()
        self.start_core()
        self.parameters_changed = False
        self._check_finite_outputs()

    def _check_finite_inputs(self) -> None:
        if not _all_finite(self.inputs, self._zeros_in):
            for name, value in zip(self.input_names, self.inputs.tolist()):
                if not math.isfinite(value):
                    raise SlaveError(f"input '{name}' = {value!r} is not finite")

    def _check_finite_outputs(self) -> None:
        if not _all_finite(self.outputs, self._zeros_out):
            bad = self.output_names[int(np.flatnonzero(~np.isfinite(self.outputs))[0])]
            raise SlaveError(f"output '{bad}' became non-finite")

    def _guard(self, where: str, time: float, action, *args):
        """Run ``action``; turn any error into one log line with status error, then fail."""
        try:
            return action(*args)
        except Exception as error:
            self._fail(where, time, error)

    def _fail(self, where: str, time: float, error: Exception):
        """Log ``error`` as one line with status error and fail the call (raise)."""
        # the importer gets the message, never a traceback
        message = getattr(error, "fmi_message", None) or str(error) or type(error).__name__
        self.log(f"{self.instance_name}: {where} at t = {time:.6g} s: {message}",
                 self.ERROR_STATUS)
        self.before_error_leaves()
        raise SlaveError(message) from None

    def check_finite_parameters(self) -> None:
        for name, value in self.parameters.items():
            if not math.isfinite(value):
                raise SlaveError(f"parameter '{name}' = {value!r}: must be finite")

    # -- what a slave implements --------------------------------------------------

    def start_core(self) -> None:
        raise NotImplementedError

    def step_core(self, current_time: float, step_size: float) -> None:
        raise NotImplementedError

    def note_kernel(self, core) -> None:
        """Log, once per instance, that a core asked for its compiled kernel runs numpy."""
        note = getattr(core, "kernel_note", "")
        if note:
            self.log(f"{self.instance_name}: {note}", self.WARNING_STATUS)

    def retune_core(self) -> None:
        """Apply tunable parameters changed between steps (default: rebuild nothing)."""
