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
from dataclasses import dataclass

import numpy as np

from ..description.model import System
from ..errors import SettingsError
from . import exchange
from .observers import matches
from .units import RealUnit


@dataclass
class Layout:
    """``columns``: (component, output) per output in .ssd then description order;
    ``column_index``: the place of each in ``y``; ``connected_inputs``: (component,
    input, place in y) per connected input; ``units``: {component: unit}."""

    columns: list
    column_index: list
    y: np.ndarray
    connected_inputs: list
    units: dict

    def recorded(self, system: System, patterns) -> tuple[list[str], list[int]]:
        """(names, places in y) of the recorded columns."""
        order = []
        for comp in system.component_names():
            order += [(f"{c}.{name}", src) for c, name, src in self.connected_inputs
                      if c == comp]
            order += [(f"{c}.{name}", i) for (c, name), i in zip(self.columns,
                                                                 self.column_index)
                      if c == comp]
        if patterns:
            order = [(name, i) for name, i in order if matches(name, patterns)]
        return [name for name, _ in order], [i for _, i in order]


def lay_out(system: System, interfaces: dict, links: list, patterns) -> Layout:
    """The layout of ``system``'s signals; the Real path reads only the outputs that
    ``patterns`` (``Settings.record``) keep at the recorded points."""
    model_exchange = any(fmu.model_exchange for fmu in interfaces.values())
    if model_exchange or not exchange.fits_fast_path(interfaces, links):
        columns, y, connected_inputs, units = exchange.lay_out(system, interfaces, links)
        layout = Layout(columns, list(range(len(columns))), y, connected_inputs, units)
    else:
        layout = _real_layout(system, interfaces, patterns)
    _check_patterns(layout, patterns, system.origin)
    return layout


def _real_layout(system: System, interfaces: dict, patterns) -> Layout:
    def records(name: str) -> bool:
        return not patterns or matches(name, patterns)

    index: dict[tuple[str, str], int] = {}  # (component, output) -> place in y
    laid_out = {}
    for comp in system.components:
        outs = interfaces[comp.name].outputs()
        linked = {c.start_connector for c in system.connections
                  if c.start_element == comp.name}
        recorded = {v.name for v in outs if records(f"{comp.name}.{v.name}")}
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
    y = np.zeros(len(index))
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


def _check_patterns(layout: Layout, patterns, origin) -> None:
    """Every ``Settings.record`` pattern names at least one column (before any FMU is
    loaded)."""
    names = [f"{c}.{n}" for c, n in layout.columns] + [
        f"{c}.{n}" for c, n, _ in layout.connected_inputs]
    for pattern in patterns:
        if not any(fnmatch.fnmatchcase(name, pattern) for name in names):
            raise SettingsError("record", "{record} {pattern!r}: no output or connected "
                                "input of {origin} matches it", pattern=pattern,
                                origin=origin)
