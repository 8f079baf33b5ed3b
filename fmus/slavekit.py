"""What every slave of ours shares: a variable table, checked parameters, loud errors.

A slave declares one table of :class:`Variable` rows and wraps a core; this module
registers the rows with pythonfmu, keeps inputs and outputs in flat numpy arrays,
completes the model description (units, output dependencies, InitialUnknowns) and
turns a core's error into one FMI log line with status error. The call then fails;
pythonfmu's binary reports every error that leaves a slave as fmi2Fatal. A non-finite
input or output fails the step, so a NaN never travels on; initialisation runs with
floating-point errors raising (a step does not: that would cost 5 us a call).

The module is packed flat into every FMU (``resources/slavekit.py``), next to the
slave script, with ``pythonfmu_compat.py``, the only other module of the project it
imports (the workarounds for pythonfmu 0.7.0's binary).
"""
from __future__ import annotations

import math
import uuid
from dataclasses import dataclass
from typing import ClassVar, Sequence
from xml.etree.ElementTree import Element, SubElement

import numpy as np
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

try:  # packed flat beside this module inside an FMU
    from pythonfmu_compat import arm_exit_fix, keep_class_namespace, keep_on_error
except ImportError:  # imported as fmus.slavekit from the source tree
    from fmus.pythonfmu_compat import arm_exit_fix, keep_class_namespace, keep_on_error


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


class TableSlave(Fmi2Slave):
    """A pythonfmu slave built from a class-level table of variables.

    Subclasses set ``VARIABLES`` and implement :meth:`start_core` (build the core from
    :attr:`parameters`, called when initialisation mode ends) and :meth:`step_core`
    (advance the core with :attr:`inputs`, fill :attr:`outputs`).  ``__init__`` stays
    cheap: pythonfmu instantiates the class at build time to write the description.
    """

    VARIABLES: ClassVar[Sequence[Variable]] = ()
    MODEL_DESCRIPTION: ClassVar[str] = ""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        keep_class_namespace(cls)  # pythonfmu 0.7.0: see fmus/pythonfmu_compat.py

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        arm_exit_fix()  # a clean exit in non-Python hosts: see fmus/pythonfmu_compat.py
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
        # inputs and outputs are views of one array, so that get_real/set_real move a
        # whole list of value references with one take/put (see get_real)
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
        input_index = {n: i for i, n in enumerate(self.input_names)}
        output_index = {n: i for i, n in enumerate(self.output_names)}
        for row in rows:
            self.register_variable(self._make_variable(row, input_index, output_index))
        # value reference -> position in self._io of every Real input/output (get_real)
        # and of every Real input (set_real); others go through pythonfmu's loops
        self._get_slot: dict[int, int] = {}
        self._set_slot: dict[int, int] = {}
        for vr, var in self.vars.items():
            row = self._by_name[var.name]
            if row.integer or row.causality not in ("input", "output"):
                continue
            if row.causality == "input":
                self._get_slot[vr] = self._set_slot[vr] = input_index[row.name]
            else:
                self._get_slot[vr] = n_in + output_index[row.name]
        self._get_index: dict[tuple, np.ndarray | None] = {}
        self._set_index: dict[tuple, np.ndarray | None] = {}

    # -- registration -------------------------------------------------------------

    def _make_variable(self, row: Variable, input_index, output_index):
        kind = Integer if row.integer else Real
        if row.causality == "input":
            i = input_index[row.name]
            getter = lambda: self.inputs[i]  # noqa: E731
            return kind(row.name, causality=Fmi2Causality.input,
                        variability=Fmi2Variability.continuous, description=row.description,
                        getter=getter, setter=lambda v: self.inputs.__setitem__(i, v))
        if row.causality == "output":
            i = output_index[row.name]
            return kind(row.name, causality=Fmi2Causality.output,
                        variability=Fmi2Variability.continuous, description=row.description,
                        getter=lambda: self.outputs[i])
        if row.causality == "parameter":
            variability = Fmi2Variability.tunable if row.tunable else Fmi2Variability.fixed
            return kind(row.name, causality=Fmi2Causality.parameter, variability=variability,
                        description=row.description,
                        getter=lambda: self.parameters[row.name],
                        setter=lambda v: self._set_parameter(row.name, v))
        raise ValueError(f"{row.name}: unknown causality {row.causality!r}")

    # -- vectorised access ----------------------------------------------------------
    # pythonfmu's get_real/set_real loop over the value references with an isinstance
    # check and a getter call per variable. A list of Real inputs/outputs is moved here
    # with one take/put of self._io; its index array is cached per list of references
    # (an importer asks for the same lists every step). Anything else (parameters,
    # Integer variables, unknown references, setting an output) takes pythonfmu's path,
    # with its checks and errors.

    _INDEX_CACHE_SIZE = 64

    def _index(self, vrs, slots: dict, cache: dict):
        key = tuple(vrs)
        index = cache.get(key, False)
        if index is False:
            found = [slots.get(vr, -1) for vr in key]
            index = None if -1 in found else np.array(found, dtype=np.intp)
            if len(cache) < self._INDEX_CACHE_SIZE:
                cache[key] = index
        return index

    def get_real(self, vrs):
        index = self._index(vrs, self._get_slot, self._get_index)
        if index is None:
            return super().get_real(vrs)
        return self._io.take(index).tolist()

    def set_real(self, vrs, values):
        index = self._index(vrs, self._set_slot, self._set_index)
        if index is None or len(values) != len(index):
            return super().set_real(vrs, values)
        self._io.put(index, values)

    def _set_parameter(self, name: str, value) -> None:
        self.parameters[name] = value
        self.parameters_changed = True

    # -- model description --------------------------------------------------------

    def to_xml(self, model_options=dict()) -> Element:  # noqa: B006 (pythonfmu's signature)
        """pythonfmu's description, completed with units and the full ModelStructure.

        Outputs are computed in doStep only, so at a communication point they depend
        on no input directly (``dependencies=""``); every output is an initial unknown.
        """
        root = super().to_xml(model_options)
        units = sorted({r.unit for r in self._rows if r.unit and not r.integer})
        if units:
            definitions = Element("UnitDefinitions")
            for unit in units:
                SubElement(definitions, "Unit", {"name": unit})
            position = list(root).index(root.find("CoSimulation")) + 1
            root.insert(position, definitions)
        by_name = {r.name: r for r in self._rows}
        for variable in root.find("ModelVariables"):
            row = by_name[variable.get("name")]
            if row.unit and not row.integer:
                variable.find("Real").set("unit", row.unit)
        structure = root.find("ModelStructure")
        outputs = structure.find("Outputs")
        if outputs is not None:
            for unknown in outputs:
                unknown.set("dependencies", "")
            initial = SubElement(structure, "InitialUnknowns")
            for unknown in outputs:
                SubElement(initial, "Unknown", {"index": unknown.get("index")})
        return root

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
                 Fmi2Status.error)
        keep_on_error(self)  # pythonfmu 0.7.0: see fmus/pythonfmu_compat.py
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
            self.log(f"{self.instance_name}: {note}", Fmi2Status.warning)

    def retune_core(self) -> None:
        """Apply tunable parameters changed between steps (default: rebuild nothing)."""
