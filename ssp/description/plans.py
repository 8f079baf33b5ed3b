"""Parameter plans: which value each FMU variable gets at initialisation, checked.

The values come from the parameter sets bound in the .ssd/.ssv (in order, later ones
win) and then from :class:`Override` s (values a caller sets by name: a front end's
options, a variant's parameters, a sweep case). Every name must exist and every value
must fit its variable's type before any FMU is instantiated, by the one set of
rules of :mod:`ssp.description.values`.
"""
from __future__ import annotations

import logging
from dataclasses import replace

from ..errors import UserError
from ..records import record
from .interface import FmuInterface, Variable, _unit_of, lookup
from .model import LinearTransformation, System
from .systems import split_name
from .units import conversion, resolve, value_in_unit
from .values import coerce, convert

SETTABLE = {"parameter", "input"}
LOG = logging.getLogger(__name__)
ORIGIN = "parameter override"  # an Override's origin in messages when none is given
__all__ = ["Override", "coerce", "connector_values", "resolve_parameters", "settable",
           "unclaimed_parameters", "without_parameters"]


@record(frozen=True)
class Override:
    """One value set after the bindings: ``component.name = text``; ``where`` says where
    it came from in error messages (default ``parameter override component.name=text``)."""

    component: str
    name: str
    text: str
    where: str = ""

    @classmethod
    def parse(cls, text: str, where: str = "") -> "Override":
        """``component.name=value`` (UserError if malformed)."""
        name, eq, value = text.partition("=")
        comp, dot, var = name.partition(".")
        if eq and not dot and comp.strip():  # a connector of the root system
            return cls("", comp.strip(), value.strip(), where)
        if not (eq and dot and comp.strip() and var.strip()):
            raise UserError(f"{where or ORIGIN} {text!r}: expected component.name=value")
        return cls(comp.strip(), var.strip(), value.strip(), where)

    @property
    def qualified(self) -> str:
        """``component.name`` (``name`` alone for a connector of the root system)."""
        return f"{self.component}.{self.name}" if self.component else self.name

    @property
    def origin(self) -> str:
        return self.where or f"{ORIGIN} {self.qualified}={self.text}"

    def split(self, system: System) -> "Override":
        """The override with its name split after the longest component or nested
        system name it starts with (``sub.comp.k``: component ``sub.comp``, name ``k``);
        the same override in a system without nested systems."""
        if not system.subsystems and self.component in system.component_names():
            return self
        owner, name = split_name(self.qualified, system.owners(), self.origin)
        if not owner:
            return self  # no such component: reported as it is named
        return replace(self, component=owner, name=name, where=self.origin)


def connector_values(system: System, overrides: list[Override]) -> dict[str, object]:
    """{system connector: value} of the connectors that hold one (bindings, then the
    overrides that name them, ``Input_cref`` or ``sub.F``); None where none is given."""
    values = {v.name: v.value for v in system.values}
    kinds = {v.name: v for v in system.values}
    for item in overrides:
        item = item.split(system)
        full = f"{item.component}.{item.name}" if item.component else item.name
        if item.component in system.component_names():
            continue
        if full not in kinds:
            if not item.component:
                names = ", ".join(kinds) or "none"
                raise UserError(f"{item.origin}: '{item.name}' is not a connector of the "
                                f"root system that takes a value (connectors: {names}); "
                                f"name a component variable as component.name")
            if item.component in system.subsystems:
                names = ", ".join(v.name for v in system.values
                                  if v.name.startswith(item.component + ".")) or "none"
                raise UserError(f"{item.origin}: nested system '{item.component}' has no "
                                f"connector '{item.name}' that takes a value (connectors "
                                f"that do: {names})")
            continue  # reported by resolve_parameters as an unknown component
        connector = kinds[full]
        kind = {"Enumeration": "Integer", None: "Real"}.get(connector.type, connector.type)
        values[full] = convert(item.text, kind, f"{item.origin} (system connector "
                                                 f"'{full}')")
    return values


def settable(var: Variable, where: str) -> None:
    if var.causality not in SETTABLE or var.variability == "constant":
        article = "an" if var.causality[:1] in ("o", "i") else "a"  # output, independent
        raise UserError(f"{where}: '{var.name}' is {article} {var.causality} "
                        f"({var.variability}); only parameters and inputs can be set")


def resolve_parameters(system: System, interfaces: dict[str, FmuInterface],
                       overrides: list[Override]):
    """The values to set per component, in application order (bindings, then overrides).

    A parameter set bound to several components gives each the names it has; a name
    that none of them has is an error (a typo never passes silently). ``overrides`` come
    last, in order. Returns {component: [(Variable, value)]}.
    """
    plan: dict[str, list[tuple[Variable, object]]] = {c.name: [] for c in system.components}
    claimed: dict[tuple[str, str], bool] = {}
    for comp in system.components:
        fmu = interfaces[comp.name]
        for pset in comp.bindings:
            for p in pset.parameters:
                key = (pset.origin, p.name)
                claimed.setdefault(key, False)
                var = fmu.variables.get(p.name)
                if var is None:
                    continue
                claimed[key] = True
                where = f"{pset.origin}: parameter '{p.name}' (component '{comp.name}')"
                settable(var, where)
                value = p.value
                if p.unit is not None and not var.shape:  # given in a unit: the variable's
                    value = value_in_unit(value, p.unit, _unit_of(
                        system, interfaces, comp.name, p.name, var, where), where)
                plan[comp.name].append((var, coerce(value, var, where, p.kind)))
    for (origin, name), found in claimed.items():
        if not found:
            users = [c.name for c in system.components
                     if any(s.origin == origin for s in c.bindings)]
            raise UserError(f"{origin}: parameter '{name}' is not a variable of "
                            f"{' or '.join(repr(u) for u in users)}")
    values = connector_values(system, overrides)
    fed = {(f.component, f.variable): f for f in system.feeds
           if values.get(f.source) is not None}
    for item in overrides:
        item = item.split(system)
        if item.qualified in values:
            continue  # a system connector's value
        _, var = lookup(interfaces, item.component, item.name, item.origin)
        settable(var, item.origin)
        plan[item.component].append((var, coerce(item.text, var, item.origin)))
        feed = fed.get((item.component, item.name))
        if feed is not None:
            LOG.warning("%s: not applied: the connection %s feeds %s.%s (a connected "
                        "value wins)", item.origin, feed.path, item.component, item.name)
    for feed in system.feeds:  # the connected value wins over bindings and overrides
        value = values.get(feed.source)
        where = f"{system.origin}: connection {feed.path}"
        _, var = lookup(interfaces, feed.component, feed.variable, where)
        settable(var, where)
        if value is None:
            continue  # the connector has no value: the variable keeps its own
        value = _unit_converted(system, interfaces, feed, var, value, where)
        plan[feed.component].append((var, coerce(fed_value(value, feed, where), var,
                                                 where)))
    return plan


def _unit_converted(system: System, interfaces: dict[str, FmuInterface], feed, var,
                    value, where: str):
    """A Real connector's value in the unit of the variable it feeds (as a connection
    converts: the target's unit is its .ssd connector's, else the FMU's)."""
    source = next(v for v in system.values if v.name == feed.source)
    if (feed.suppress_unit_conversion or not source.unit or isinstance(value, bool)
            or not isinstance(value, (int, float))):
        return value
    have = resolve(source.unit, system.units, f"{where}: connector '{feed.source}'")
    declared = next((c for c in system.component(feed.component).connectors
                     if c.name == feed.variable), None)
    if declared is not None and declared.unit:
        want = resolve(declared.unit, system.units, f"{where}: connector "
                       f"'{feed.component}.{feed.variable}'")
    else:
        want = interfaces[feed.component].units.get(var.unit) if var.unit else None
    if want is None and var.unit and var.unit != have.name:
        raise UserError(f"{where}: unit '{var.unit}' has no definition (neither in "
                        f"ssd:Units nor in the FMU's UnitDefinitions); cannot convert "
                        f"'{have.name}' to '{var.unit}'")
    factors = conversion(have, want, where)
    return value if factors is None else factors[0] * value + factors[1]


def fed_value(value, feed, where: str):
    """``value`` after the transformation of ``feed``."""
    t = feed.transformation
    if t is None:
        return value
    if isinstance(t, LinearTransformation):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise UserError(f"{where}: LinearTransformation needs a Real value, not "
                            f"{value!r}")
        return t.factor * value + t.offset
    table = t.table()
    if value not in table:
        raise UserError(f"{where}: {t.kind}MappingTransformation has no entry for the "
                        f"value {value!r}")
    return table[value]


def unclaimed_parameters(system: System, interfaces: dict[str, FmuInterface]
                         ) -> dict[str, list[str]]:
    """{parameter-set origin: [names no component bound to it has]}, in file order."""
    found: dict[str, dict[str, bool]] = {}
    for comp in system.components:
        fmu = interfaces[comp.name]
        for pset in comp.bindings:
            names = found.setdefault(pset.origin, {})
            for p in pset.parameters:
                names[p.name] = names.get(p.name, False) or p.name in fmu.variables
    return {origin: [n for n, ok in names.items() if not ok]
            for origin, names in found.items() if not all(names.values())}


def without_parameters(system: System, origin: str, names) -> System:
    """The system with ``names`` removed from every parameter set from ``origin``."""
    drop = set(names)

    def trimmed(pset):
        if pset.origin != origin:
            return pset
        return replace(pset, parameters=tuple(p for p in pset.parameters
                                              if p.name not in drop))
    return system.with_bindings({c.name: tuple(trimmed(b) for b in c.bindings)
                                 for c in system.components})
