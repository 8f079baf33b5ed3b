"""The signal vector of a run and the units that read and write it.

One vector ``y`` holds every output of every FMU; each unit writes its outputs into
its columns and reads its connected inputs from it by index. A system of FMI 2.0
co-simulation FMUs with Real connections only (the riser) runs on
:class:`ssp.cosim.units.RealUnit`; any other (a model exchange FMU among them) on the
typed exchange of :mod:`ssp.cosim.exchange`.

The recorded columns (:class:`ssp.cosim.observers.Signals`), per component in .ssd
order: its connected inputs, then its outputs, each ``component.variable``;
``Settings.record`` (fnmatch patterns) keeps those it names, and every pattern must
name at least one.
"""
from __future__ import annotations

import fnmatch
from dataclasses import field

import numpy as np

from ..description.model import System
from ..description.types import numeric
from ..errors import SettingsError, UserError
from . import exchange
from ..records import record
from .observers import matches
from .units import RealUnit


@record
class Layout:
    """``columns``: (component, output) per output in .ssd then description order;
    ``column_index``: the place of each in ``y``; ``connected_inputs``: (component,
    input, place in y) per connected input; ``units``: {component: unit}."""

    columns: list
    column_index: list
    y: np.ndarray
    connected_inputs: list
    units: dict

    system_columns: list = field(default_factory=list)  # (name, place in y)

    def recorded(self, system: System, patterns) -> tuple[list[str], list[int]]:
        """(names, places in y) of the recorded columns."""
        order = []
        for comp in system.component_names():
            order += [(f"{c}.{name}", src) for c, name, src in self.connected_inputs
                      if c == comp]
            order += [(f"{c}.{name}", i) for (c, name), i in zip(self.columns,
                                                                 self.column_index)
                      if c == comp]
        order += self.system_columns
        if patterns:
            order = [(name, i) for name, i in order if matches(name, patterns)]
        return [name for name, _ in order], [i for _, i in order]


def lay_out(system: System, interfaces: dict, links: list, patterns,
            values: dict | None = None) -> Layout:
    """The layout of ``system``'s signals; the Real path reads only the outputs that
    ``patterns`` (``Settings.record``) keep at the recorded points."""
    extra = len(system.values)
    model_exchange = any(fmu.model_exchange for fmu in interfaces.values())
    if model_exchange or not exchange.fits_fast_path(interfaces, links):
        columns, y, connected_inputs, units = exchange.lay_out(system, interfaces, links,
                                                               extra)
        layout = Layout(columns, list(range(len(columns))), y, connected_inputs, units)
    else:
        needed = {(a.component, a.variable) for a in system.aliases
                  if not patterns or matches(a.name, patterns)}
        layout = _real_layout(system, interfaces, patterns, needed, extra)
    if system.values or system.aliases:
        layout.system_columns = _system_columns(system, layout, values or {})
    _check_patterns(layout, patterns, system.origin,
                    _unrecordable(system, interfaces, links))
    return layout


def _unrecordable(system: System, interfaces: dict, links: list) -> dict[str, str]:
    """{component.variable: type} of the outputs and connected inputs whose values are
    exchanged but not recorded (String, FMI 3.0 Binary: the results are numeric)."""
    found = {f"{comp.name}.{v.name}": v.kind for comp in system.components
             for v in interfaces[comp.name].outputs() if not numeric(v.kind)}
    found.update({f"{lk.target.component}.{lk.target.var.name}": lk.target.var.kind
                  for lk in links if not numeric(lk.target.var.kind)})
    return found


def _system_columns(system: System, layout: Layout, values: dict) -> list:
    """The columns of the system's connectors: each connector that holds a value (in
    the trailing places of y, set here: they never change during a run), then the
    root outputs, each in the place of the variable that feeds it."""
    first = len(layout.y) - len(system.values)
    places = {}
    for i, item in enumerate(system.values):
        value = values.get(item.name, item.value)
        layout.y[first + i] = float(value) if isinstance(value, (int, float)) else 0.0
        places[item.name] = first + i
    outputs = dict(zip(layout.columns, layout.column_index))
    columns = list(places.items())
    for alias in system.aliases:
        if alias.component == "":
            columns.append((alias.name, places[alias.variable]))
            continue
        place = outputs.get((alias.component, alias.variable))
        if place is None:
            raise UserError(f"{system.origin}: system output '{alias.name}': "
                            f"'{alias.component}.{alias.variable}' is not an output of "
                            f"component '{alias.component}'")
        columns.append((alias.name, place))
    return columns


def _real_layout(system: System, interfaces: dict, patterns, needed=frozenset(),
                 extra: int = 0) -> Layout:
    def records(name: str) -> bool:
        return not patterns or matches(name, patterns)

    index: dict[tuple[str, str], int] = {}  # (component, output) -> place in y
    laid_out = {}
    for comp in system.components:
        outs = interfaces[comp.name].outputs()
        linked = {c.start_connector for c in system.connections
                  if c.start_element == comp.name}
        recorded = {v.name for v in outs if records(f"{comp.name}.{v.name}")
                    or (comp.name, v.name) in needed}
        ordered = ([v for v in outs if v.name in linked]
                   + [v for v in outs if v.name not in linked and v.name in recorded]
                   + [v for v in outs if v.name not in linked | recorded])
        start = len(index)
        index.update({(comp.name, v.name): start + i for i, v in enumerate(ordered)})
        n_link = len(linked)
        laid_out[comp.name] = (slice(start, len(index)), ordered, n_link,
                               n_link + len(recorded - linked))
    # the columns in .ssd then description order, each with its place in y
    columns = [(comp.name, v.name) for comp in system.components
               for v in interfaces[comp.name].outputs()]
    column_index = [index[col] for col in columns]
    y = np.zeros(len(index) + extra)
    connected_inputs: list[tuple[str, str, int]] = []  # (comp, input, source column)
    units: dict[str, RealUnit] = {}
    for comp in system.components:
        fmu = interfaces[comp.name]
        conns = [c for c in system.connections if c.end_element == comp.name]
        vrs = [fmu.variables[c.end_connector].vr for c in conns]
        src = [index[(c.start_element, c.start_connector)] for c in conns]
        connected_inputs += [(comp.name, c.end_connector, s) for c, s in zip(conns, src)]
        slots, ordered, n_link, n_record = laid_out[comp.name]
        units[comp.name] = RealUnit(comp.name, fmu, slots, vrs, src, y, ordered,
                                    n_link, n_record)
    return Layout(columns, column_index, y, connected_inputs, units)


def _check_patterns(layout: Layout, patterns, origin, unrecordable=None) -> None:
    """Every ``Settings.record`` pattern names at least one column (before any FMU is
    loaded); one that names only variables of a type never recorded says so."""
    names = [f"{c}.{n}" for c, n in layout.columns] + [
        f"{c}.{n}" for c, n, _ in layout.connected_inputs] + [
        name for name, _ in layout.system_columns]
    for pattern in patterns:
        if not any(fnmatch.fnmatchcase(name, pattern) for name in names):
            named = [name for name in unrecordable or ()
                     if fnmatch.fnmatchcase(name, pattern)]
            if named:
                raise SettingsError(
                    "record", "{record} {pattern!r}: {variable} is {kind}; {kind} values "
                    "are exchanged between the FMUs but not recorded (the results are "
                    "numeric)", pattern=pattern, variable=named[0],
                    kind=unrecordable[named[0]])
            raise SettingsError("record", "{record} {pattern!r}: no output or connected "
                                "input of {origin} matches it", pattern=pattern,
                                origin=origin)
