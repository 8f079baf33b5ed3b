"""What the FMUs of a system offer, from their model descriptions, and the checks on it.

The master knows an FMU only through its modelDescription.xml, read with fmpy's
``read_model_description``. This module checks a :class:`ssp.description.model.System` against
those descriptions: every connection joins an output to an input of type Real, and a
swapped-in FMU offers every connector the system connects. What to set, and the checks
on each value, are in :mod:`ssp.description.plans`.
"""
from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

from fmpy import read_model_description

from ..errors import UserError
from .model import Component, System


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
    path = Path(component.source)
    label = f"component '{component.name}'"
    try:
        found = path.is_file()
    except (OSError, ValueError):  # a name the system refuses (too long, a NUL byte)
        found = False
    if not found:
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
