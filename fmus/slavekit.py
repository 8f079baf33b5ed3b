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

import sys
from xml.etree.ElementTree import Element, SubElement

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status

try:  # packed flat beside this module inside an FMU
    from pythonfmu_compat import arm_exit_fix, keep_class_namespace, keep_on_error, reused_class
    from slavetable import SlaveError, TableCore, Variable
except ImportError:  # imported as fmus.slavekit from the source tree
    from fmus.pythonfmu_compat import (arm_exit_fix, keep_class_namespace, keep_on_error,
                                       reused_class)
    from fmus.slavetable import SlaveError, TableCore, Variable

__all__ = ["SlaveError", "TableSlave", "Variable"]


class _SlaveClass(type(Fmi2Slave)):
    """The metaclass of the slaves: a class statement that pythonfmu's binary runs again
    at each instantiation gives the class the module has (pythonfmu 0.7.0: see
    ``reused_class`` in fmus/pythonfmu_compat.py)."""

    def __new__(mcls, name, bases, namespace, **kwargs):
        existing = reused_class(name, namespace, sys._getframe(1), mcls)
        if existing is not None:
            return existing
        return super().__new__(mcls, name, bases, namespace, **kwargs)


class TableSlave(TableCore, Fmi2Slave, metaclass=_SlaveClass):
    """A pythonfmu (FMI 2.0) slave built from a class-level table of variables.

    Subclasses set ``VARIABLES`` and implement ``start_core`` and ``step_core``
    (:class:`slavetable.TableCore`). ``__init__`` stays cheap: pythonfmu instantiates the
    class at build time to write the description.
    """

    ERROR_STATUS = Fmi2Status.error
    WARNING_STATUS = Fmi2Status.warning

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        keep_class_namespace(cls)  # pythonfmu 0.7.0: see fmus/pythonfmu_compat.py

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        arm_exit_fix()  # a clean exit in non-Python hosts: see fmus/pythonfmu_compat.py
        input_index, output_index = self._init_table()
        for row in self._rows:
            self.register_variable(self._make_variable(row, input_index, output_index))
        # value reference -> position in self._io of every Real input/output (get_real)
        # and of every Real input (set_real); others go through pythonfmu's loops
        self._get_slot: dict[int, int] = {}
        self._set_slot: dict[int, int] = {}
        n_in = len(self.input_names)
        for vr, var in self.vars.items():
            row = self._by_name[var.name]
            if row.integer or row.causality not in ("input", "output"):
                continue
            if row.causality == "input":
                self._get_slot[vr] = self._set_slot[vr] = input_index[row.name]
            else:
                self._get_slot[vr] = n_in + output_index[row.name]

    def before_error_leaves(self):
        keep_on_error(self)  # pythonfmu 0.7.0: see fmus/pythonfmu_compat.py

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
    # with one take/put of self._io (TableCore._index). Anything else (parameters,
    # Integer variables, unknown references, setting an output) takes pythonfmu's path,
    # with its checks and errors.

    def get_real(self, vrs):
        return self._take(vrs, super().get_real)

    def set_real(self, vrs, values):
        return self._put(vrs, values, super().set_real)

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
