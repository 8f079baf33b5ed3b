"""Parameter plans: which value each FMU variable gets at initialisation, checked.

The values come from the parameter sets bound in the .ssd/.ssv (in order, later ones
win) and then from :class:`Override` s (values a caller sets by name: a front end's
options, a variant's parameters, a sweep case). Every name must exist and every value
must fit its variable's type before any FMU is instantiated, by the one set of
rules of :mod:`ssp.description.values`.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

from ..errors import UserError
from .interface import FmuInterface, Variable, _unit_of, lookup
from .model import System
from .units import value_in_unit
from .values import coerce

SETTABLE = {"parameter", "input"}
ORIGIN = "parameter override"  # an Override's origin in messages when none is given
__all__ = ["Override", "coerce", "resolve_parameters", "settable", "unclaimed_parameters",
           "without_parameters"]


@dataclass(frozen=True)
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
        if not (eq and dot and comp.strip() and var.strip()):
            raise UserError(f"{where or ORIGIN} {text!r}: expected component.name=value")
        return cls(comp.strip(), var.strip(), value.strip(), where)

    @property
    def origin(self) -> str:
        return self.where or f"{ORIGIN} {self.component}.{self.name}={self.text}"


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
    for item in overrides:
        _, var = lookup(interfaces, item.component, item.name, item.origin)
        settable(var, item.origin)
        plan[item.component].append((var, coerce(item.text, var, item.origin)))
    return plan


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
