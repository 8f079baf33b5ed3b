"""What the FMUs of a system offer, from their model descriptions, and the checks on it.

The master knows an FMU only through its modelDescription.xml, read with fmpy's
``read_model_description``. This module checks a :class:`ssp.model.System` against
those descriptions: every connection joins an output to an input of type Real, every
parameter name of a binding or ``--param`` exists, every value fits its type.
"""
from __future__ import annotations

import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

from .errors import UserError
from .model import Component, Parameter, System

SETTABLE = {"parameter", "input"}


@dataclass(frozen=True)
class Variable:
    name: str
    vr: int
    kind: str          # "Real", "Integer", "Boolean", "String", "Enumeration"
    causality: str
    variability: str
    start: object


@dataclass(frozen=True)
class FmuInterface:
    """The variables of one FMU, by name, in model-description order."""

    path: Path
    identifier: str
    guid: str
    variables: dict[str, Variable]
    description: object  # fmpy's ModelDescription

    def outputs(self) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == "output"]

    def parameters(self) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == "parameter"]


def read_interface(component: Component) -> FmuInterface:
    """Read the model description of a component's FMU; errors name the component."""
    from fmpy import read_model_description

    path = Path(component.source)
    label = f"component '{component.name}'"
    if not path.is_file():
        raise UserError(f"{label}: FMU not found: {path} (source '{component.source_text}'); "
                        f"run 'riser-cosim build' or fix the source")
    try:
        md = read_model_description(str(path), validate=False)
    except zipfile.BadZipFile:
        raise UserError(f"{label}: {path} is not an FMU (not a zip archive)") from None
    except Exception as error:  # fmpy reports a bad description in several ways
        message = " ".join(str(error).split()) or type(error).__name__
        raise UserError(f"{label}: {path}: unreadable model description: {message}") from None
    if md.coSimulation is None:
        raise UserError(f"{label}: {path} does not support FMI 2.0 co-simulation")
    if not str(md.fmiVersion).startswith("2."):
        raise UserError(f"{label}: {path} is FMI {md.fmiVersion}; FMI 2.0 is required")
    variables = {v.name: Variable(v.name, v.valueReference, v.type, v.causality,
                                  v.variability, v.start) for v in md.modelVariables}
    return FmuInterface(path, md.coSimulation.modelIdentifier, md.guid, variables, md)


def read_interfaces(system: System) -> dict[str, FmuInterface]:
    return {c.name: read_interface(c) for c in system.components}


def check_connections(system: System, interfaces: dict[str, FmuInterface]) -> None:
    """Every connection joins a Real output to a Real input of the FMUs."""
    for c in system.connections:
        for comp, name, causality in ((c.start_element, c.start_connector, "output"),
                                      (c.end_element, c.end_connector, "input")):
            fmu = interfaces[comp]
            var = fmu.variables.get(name)
            if var is None:
                raise UserError(f"component '{comp}': FMU {fmu.path.name} has no variable "
                                f"'{name}' (connector of the connection {c})")
            if var.causality != causality:
                raise UserError(f"component '{comp}': '{name}' is an {var.causality} of "
                                f"{fmu.path.name}, the connection {c} needs an {causality}")
            if var.kind != "Real":
                raise UserError(f"component '{comp}': '{name}' is {var.kind}; only Real "
                                f"connections are supported ({c})")
    inputs = [(c.end_element, c.end_connector) for c in system.connections]
    for key in inputs:
        if inputs.count(key) > 1:
            raise UserError(f"input '{key[0]}.{key[1]}' is connected more than once")


def check_swap_offers(system: System, name: str, interface: FmuInterface) -> None:
    """A swapped-in FMU must offer every connector the system connects to ``name``."""
    needed = []
    for c in system.connections:
        if c.start_element == name:
            needed.append((c.start_connector, "output"))
        if c.end_element == name:
            needed.append((c.end_connector, "input"))
    for connector, causality in needed:
        var = interface.variables.get(connector)
        if var is None or var.causality != causality:
            have = "has no such variable" if var is None else f"has it as {var.causality}"
            raise UserError(f"--swap {name}={interface.path}: the FMU lacks the {causality} "
                            f"'{connector}' that the system connects ({have})")


def lookup(interfaces: dict[str, FmuInterface], component: str, name: str, where: str
           ) -> tuple[FmuInterface, Variable]:
    """The FMU of ``component`` and its variable ``name``; else a UserError at ``where``."""
    if component not in interfaces:
        raise UserError(f"{where}: unknown component '{component}' "
                        f"(components: {', '.join(interfaces)})")
    fmu = interfaces[component]
    var = fmu.variables.get(name)
    if var is None:
        raise UserError(f"{where}: component '{component}' ({fmu.path.name}) has no "
                        f"variable '{name}'")
    return fmu, var


def coerce(value: object, var: Variable, where: str):
    """``value`` as the FMU variable ``var`` needs it, or a UserError naming ``where``."""
    if var.kind == "Real":
        if isinstance(value, str):
            try:
                value = float(value)
            except ValueError:
                raise UserError(f"{where}: {value!r} is not a number") from None
        value = float(value)
        if not math.isfinite(value):
            raise UserError(f"{where}: {value!r} is not a finite number")
        return value
    if var.kind in ("Integer", "Enumeration"):
        text = value
        if isinstance(value, str):
            try:
                value = float(value) if any(ch in value for ch in ".eE") else int(value)
            except ValueError:
                raise UserError(f"{where}: {value!r} is not an integer") from None
        if isinstance(value, float):
            if not (math.isfinite(value) and value == int(value)):
                raise UserError(f"{where}: {text!r} is not an integer")
            value = int(value)
        return int(value)
    if var.kind == "Boolean":
        if isinstance(value, str):
            lowered = value.strip().lower()
            if lowered in ("1", "true"):
                return True
            if lowered in ("0", "false"):
                return False
            raise UserError(f"{where}: {value!r} is not a boolean (true/false/1/0)")
        return bool(value)
    raise UserError(f"{where}: variables of type {var.kind} cannot be set")


def settable(var: Variable, where: str) -> None:
    if var.causality not in SETTABLE or var.variability == "constant":
        raise UserError(f"{where}: '{var.name}' is an {var.causality} "
                        f"({var.variability}); only parameters and inputs can be set")


def resolve_parameters(system: System, interfaces: dict[str, FmuInterface],
                       overrides: list[tuple[str, str, str]]):
    """The values to set per component, in application order (bindings, then overrides).

    A parameter set bound to several components gives each the names it has; a name
    that none of them has is an error (a typo never passes silently). ``overrides`` are
    (component, name, text) from ``--param``, or (component, name, text, where) with
    ``where`` naming the option in errors. Returns {component: [(Variable, value)]}.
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
                plan[comp.name].append((var, coerce(_value(p), var, where)))
    for (origin, name), found in claimed.items():
        if not found:
            users = [c.name for c in system.components
                     if any(s.origin == origin for s in c.bindings)]
            raise UserError(f"{origin}: parameter '{name}' is not a variable of "
                            f"{' or '.join(repr(u) for u in users)}")
    for item in overrides:
        comp, name, text = item[:3]
        where = item[3] if len(item) > 3 else f"--param {comp}.{name}={text}"
        _, var = lookup(interfaces, comp, name, where)
        settable(var, where)
        plan[comp].append((var, coerce(text, var, where)))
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
    from dataclasses import replace

    drop = set(names)

    def trimmed(pset):
        if pset.origin != origin:
            return pset
        return replace(pset, parameters=tuple(p for p in pset.parameters
                                              if p.name not in drop))
    return system.with_bindings({c.name: tuple(trimmed(b) for b in c.bindings)
                                 for c in system.components})


def _value(p: Parameter):
    return p.value
