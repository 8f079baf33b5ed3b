"""The FMI 3.0 edition of ``slavekit``: the same variable tables, as pythonfmu3 slaves.

Packed into the FMI 3.0 FMUs under the name ``slavekit.py``, so the slave modules
(``plant_slave.py``, ...) are the same files in both editions. The table core
(:mod:`slavetable`) is shared; this module registers the rows with pythonfmu3 and
writes the FMI 3.0 model description. Rows named ``name[k]`` (k = 0, 1, ...) become
one array variable ``name`` with a dimension of their count, as FMI 3.0 allows
(the plant's ``station_d[11]``, ...); every other row is a scalar of the same name,
unit and start as in FMI 2.0. Integer rows are ``Int32``, the others ``Float64``.
"""
from __future__ import annotations

import re
from xml.etree.ElementTree import Element, SubElement

from pythonfmu3 import Dimension, Fmi3Causality, Fmi3Slave, Fmi3Variability, Float64, Int32
from pythonfmu3.enums import Fmi3Status

try:  # packed flat beside this module inside an FMU
    from slavetable import SlaveError, TableCore, Variable
except ImportError:  # imported as fmus.slavekit3 from the source tree
    from fmus.slavetable import SlaveError, TableCore, Variable

__all__ = ["SlaveError", "TableSlave", "Variable", "ports"]

_ELEMENT = re.compile(r"^(.+)\[(\d+)\]$")


def ports(rows):
    """Group the rows into FMI 3.0 variables: [(name, [rows])], in table order.

    Consecutive rows ``name[0]``, ``name[1]``, ... of one causality form one array.
    """
    grouped: list[tuple[str, list]] = []
    for row in rows:
        match = _ELEMENT.match(row.name)
        if match and grouped and grouped[-1][0] == match.group(1) and \
                grouped[-1][1][0].causality == row.causality and \
                int(match.group(2)) == len(grouped[-1][1]):
            grouped[-1][1].append(row)
        elif match and int(match.group(2)) == 0:
            grouped.append((match.group(1), [row]))
        else:
            grouped.append((row.name, [row]))
    return grouped


class TableSlave(TableCore, Fmi3Slave):
    """A pythonfmu3 (FMI 3.0) slave built from a class-level table of variables."""

    ERROR_STATUS = Fmi3Status.error
    WARNING_STATUS = Fmi3Status.warning

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        input_index, output_index = self._init_table()
        n_in = len(self.input_names)
        self._get_slot: dict[int, int | tuple] = {}
        self._set_slot: dict[int, int | tuple] = {}
        self._now = self.start_time
        # FMI 3.0 asks for exactly one independent variable
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous,
                                       description="simulation time", unit="s",
                                       getter=lambda: self._now))
        self._ports = ports(self._rows)
        for name, rows in self._ports:
            variable = self._make_variable(name, rows)
            self.register_variable(variable)
            first = rows[0]
            if first.integer or first.causality not in ("input", "output"):
                continue
            if first.causality == "input":
                slots = tuple(input_index[r.name] for r in rows)
            else:
                slots = tuple(n_in + output_index[r.name] for r in rows)
            slot = slots if len(rows) > 1 else slots[0]
            self._get_slot[variable.value_reference] = slot
            if first.causality == "input":
                self._set_slot[variable.value_reference] = slot

    def _make_variable(self, name, rows):
        row = rows[0]
        description = name if row.description == row.name else row.description
        kind = Int32 if row.integer else Float64
        extra = {} if row.integer else {"unit": row.unit or None}
        array = len(rows) > 1
        if array:
            extra["dimensions"] = [Dimension(start=str(len(rows)))]
        if row.causality == "output":
            if array:
                first = self.output_names.index(row.name)
                getter = lambda: self.outputs[first:first + len(rows)].tolist()  # noqa: E731
            else:
                i = self.output_names.index(row.name)
                getter = lambda: float(self.outputs[i])  # noqa: E731
            # an output is never set: the explicit setter keeps pythonfmu3 from making
            # one (its array setter calls numpy.reshape(newshape=), gone in numpy 2.4)
            return kind(name, causality=Fmi3Causality.output,
                        variability=Fmi3Variability.continuous, description=description,
                        getter=getter, setter=self._refuse_output, **extra)
        if array:
            raise ValueError(f"{name}: only outputs may be arrays")
        if row.causality == "input":
            i = self.input_names.index(row.name)
            return kind(name, causality=Fmi3Causality.input, start=row.start,
                        variability=Fmi3Variability.continuous, description=description,
                        getter=lambda: float(self.inputs[i]),
                        setter=lambda v: self.inputs.__setitem__(i, v), **extra)
        if row.causality == "parameter":
            variability = Fmi3Variability.tunable if row.tunable else Fmi3Variability.fixed
            return kind(name, causality=Fmi3Causality.parameter, variability=variability,
                        start=row.start, description=description,
                        getter=lambda: self.parameters[row.name],
                        setter=lambda v: self._set_parameter(row.name, v), **extra)
        raise ValueError(f"{row.name}: unknown causality {row.causality!r}")

    def setup_experiment(self, start_time, stop_time=None, tolerance=None):
        super().setup_experiment(start_time, stop_time, tolerance)
        self._now = self.start_time

    def do_step(self, current_time, step_size):
        done = super().do_step(current_time, step_size)
        self._now = current_time + step_size
        return done

    @staticmethod
    def _refuse_output(value):
        raise SlaveError("an output cannot be set")

    # -- vectorised access (TableCore._index) -----------------------------------------

    def get_float64(self, vrs):
        return self._take(vrs, super().get_float64)

    def set_float64(self, vrs, values):
        return self._put(vrs, values, super().set_float64)

    # -- model description --------------------------------------------------------

    def to_xml(self, model_options=dict()) -> Element:  # noqa: B006 (pythonfmu3's signature)
        """pythonfmu3's description with units (``s`` for time too) and output dependencies.

        Outputs are computed in doStep only, so at a communication point they depend
        on no input directly (``dependencies=""``); every output is an initial unknown.
        """
        root = super().to_xml(model_options)
        units = sorted({r.unit for r in self._rows if r.unit and not r.integer} | {"s"})
        if units:
            definitions = Element("UnitDefinitions")
            for unit in units:
                SubElement(definitions, "Unit", {"name": unit})
            position = list(root).index(root.find("CoSimulation")) + 1
            root.insert(position, definitions)
        structure = root.find("ModelStructure")
        for unknown in list(structure):
            if unknown.tag in ("Output", "InitialUnknown"):
                unknown.set("dependencies", "")
        return root
