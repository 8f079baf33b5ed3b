"""The plain data model of a system, independent of how it was described.

``ssp.description.ssd`` reads SSP files into these classes; the engine
(``ssp.cosim``) runs them.
Nothing here knows XML or FMI.
"""
from __future__ import annotations

from dataclasses import field, replace
from pathlib import Path

from ..records import record


@record(frozen=True)
class Parameter:
    """One value of a parameter set: ``kind`` is "Real", "Integer", "Boolean" or
    "String"; ``unit`` the unit a Real value is given in (ssv:Real unit), converted
    into the unit of the variable it sets (None: set as given)."""

    name: str
    kind: str
    value: float | int | bool | str
    unit: "Unit | None" = None


@record(frozen=True)
class ParameterSet:
    """A named list of values; ``origin`` names where it came from (in messages),
    ``source`` is the .ssv file it was read from (None for an inline set)."""

    name: str
    parameters: tuple[Parameter, ...]
    origin: str
    source: str | None = None


@record(frozen=True)
class Connector:
    """``type`` is the ssc type element (Real, Integer, Boolean, String, Enumeration;
    None when the connector gives none), ``unit`` the ssc:Real unit attribute."""

    name: str
    kind: str  # "input", "output", "parameter", ...
    type: str | None = None
    unit: str | None = None
    enumeration: str | None = None


@record(frozen=True)
class Unit:
    """An SSP or FMI unit: value in SI base units = factor * value + offset, with the
    exponents of kg, m, s, A, K, mol, cd, rad (None: named but not defined)."""

    name: str
    exponents: tuple[int, ...] | None = (0,) * 8
    factor: float = 1.0
    offset: float = 0.0


@record(frozen=True)
class LinearTransformation:
    """target = factor * source + offset (ssc:LinearTransformation)."""

    factor: float = 1.0
    offset: float = 0.0


@record(frozen=True)
class MappingTransformation:
    """ssc:Boolean/Integer/EnumerationMappingTransformation: ``kind`` is "Boolean",
    "Integer" or "Enumeration"; ``entries`` the (source, target) pairs in file order."""

    kind: str
    entries: tuple[tuple, ...]

    def table(self) -> dict:
        return dict(self.entries)


@record(frozen=True)
class Component:
    """One FMU instance: ``source`` is the resolved FMU path, ``bindings`` its parameter sets
    in the order they apply (later ones win); ``implementation`` is the ssd:Component
    attribute ("CoSimulation", "ModelExchange"; None when absent or "any": the FMU's
    co-simulation if it has one, else its model exchange)."""

    name: str
    source: Path
    source_text: str
    connectors: tuple[Connector, ...] = ()
    bindings: tuple[ParameterSet, ...] = ()
    implementation: str | None = None


@record(frozen=True)
class Connection:
    start_element: str
    start_connector: str
    end_element: str
    end_connector: str
    transformation: LinearTransformation | MappingTransformation | None = None
    suppress_unit_conversion: bool = False

    def __str__(self) -> str:
        return (f"{self.start_element}.{self.start_connector} -> "
                f"{self.end_element}.{self.end_connector}")


@record(frozen=True)
class SystemValue:
    """A system connector that holds a value of its own (:mod:`ssp.description.systems`):
    an input, parameter or inout connector of the root system, or of a nested system
    when nothing is connected to it from outside. ``name`` is its hierarchical name
    (``Input_cref`` on the root, ``sub.F`` on the nested system ``sub``); ``value`` the
    one the system-level bindings give it (None: none; SSP 1.0 connectors have no start
    value), ``origin`` where that value came from."""

    name: str
    kind: str
    type: str | None
    value: float | int | bool | None = None
    origin: str = ""
    unit: str | None = None


@record(frozen=True)
class Feed:
    """A connection from a system connector (``source``, a :class:`SystemValue` name)
    to a component variable: the engine sets the variable to the connector's value,
    transformed, at initialisation, after every binding and override."""

    source: str
    component: str
    variable: str
    transformation: LinearTransformation | MappingTransformation | None = None
    path: str = ""  # the connections it was resolved from, for messages
    suppress_unit_conversion: bool = False


@record(frozen=True)
class OutputAlias:
    """An output or calculatedParameter connector of the root system, recorded under
    its own name: the value of ``component.variable`` (or, with ``component`` "", of
    the :class:`SystemValue` named ``variable``)."""

    name: str
    component: str
    variable: str


@record(frozen=True)
class DefaultExperiment:
    start_time: float = 0.0
    stop_time: float | None = None
    step_size: float | None = None  # from the OSP FixedStepAlgorithm annotation


@record(frozen=True)
class System:
    """A system as the master needs it. ``origin`` is the file it was read from."""

    name: str
    components: tuple[Component, ...]
    connections: tuple[Connection, ...]
    experiment: DefaultExperiment = field(default_factory=DefaultExperiment)
    origin: str = ""
    units: dict[str, Unit] = field(default_factory=dict)  # ssd:Units, by name
    enumerations: dict[str, dict[str, int]] = field(default_factory=dict)  # name: {item: value}
    # system connectors, resolved (ssp.description.systems): their values, what they
    # feed, and the root outputs recorded under their names
    values: tuple[SystemValue, ...] = ()
    feeds: tuple[Feed, ...] = ()
    aliases: tuple[OutputAlias, ...] = ()
    subsystems: tuple[str, ...] = ()  # hierarchical names of the nested systems

    def owners(self) -> list[str]:
        """The names a qualified variable name can start with: every component and
        every nested system, longest first."""
        return sorted({*self.component_names(), *self.subsystems}, key=len, reverse=True)

    def component(self, name: str) -> Component:
        for c in self.components:
            if c.name == name:
                return c
        raise KeyError(name)

    def component_names(self) -> list[str]:
        return [c.name for c in self.components]

    def with_source(self, name: str, source: Path) -> "System":
        """The same system with component ``name`` pointing at another FMU."""
        comps = tuple(replace(c, source=Path(source), source_text=str(source))
                      if c.name == name else c for c in self.components)
        return replace(self, components=comps)

    def with_bindings(self, bindings: dict[str, tuple[ParameterSet, ...]]) -> "System":
        comps = tuple(replace(c, bindings=bindings.get(c.name, c.bindings))
                      for c in self.components)
        return replace(self, components=comps)
