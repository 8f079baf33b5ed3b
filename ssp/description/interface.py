"""What the FMUs of a system offer, from their model descriptions, and the checks on it.

The master knows an FMU only through its modelDescription.xml, read with fmpy's
``read_model_description`` (FMI 1.0, 2.0 and 3.0, co-simulation or model exchange:
co-simulation where the FMU offers both, unless the component asks for model
exchange). This module checks a :class:`ssp.description.model.System` against those
descriptions: every connection joins an output to an input of a compatible type
(:mod:`ssp.description.types`), with its units convertible
(:mod:`ssp.description.units`) and its transformation valid
(:mod:`ssp.description.transforms`). :func:`connection_links` resolves each
connection into the value references and the function the master applies. What to
set, and the checks on each value, are in :mod:`ssp.description.plans`.

FMI 3.0 arrays: a connector ``a`` names the whole array (connected to an array of the
same shape), ``a[i]`` or ``a[i,j]`` one element (1-based, row-major, as FMI 3.0 numbers
them), which connects like a scalar.
"""
from __future__ import annotations

import math
import re
import zipfile
from dataclasses import field
from pathlib import Path

from fmpy import read_model_description

from ..errors import UserError, one_line
from ..records import record
from . import transforms
from .archives import shown
from .model import Component, Connection, System, Unit
from .types import BINARY, ENUMERATION, FLOAT, SSC_TYPE, family
from .units import conversion, resolve, unit_from_fmpy
from .values import start_value

VERSIONS = ("1.0", "2.0", "3.0")
CO_SIMULATION, MODEL_EXCHANGE = "CoSimulation", "ModelExchange"


@record(frozen=True)
class Variable:
    name: str
    vr: int
    kind: str          # "Real", "Integer", ... (FMI 1.0/2.0), "Float64", "Int8", ... (3.0)
    causality: str
    variability: str
    start: object
    unit: str | None = None
    shape: tuple[int, ...] = ()  # FMI 3.0 arrays; () for a scalar
    items: dict[str, int] | None = field(default=None, compare=False)  # enumerations

    @property
    def size(self) -> int:
        return math.prod(self.shape) if self.shape else 1


@record(frozen=True)
class Endpoint:
    """One end of a connection resolved in its FMU: ``var`` and the elements
    ``first .. first + count - 1`` of it (0-based, flat; 0, 1 for a scalar)."""

    component: str
    var: Variable
    first: int
    count: int


@record(frozen=True)
class Link:
    """A connection resolved: its two ends and ``function`` (source value -> target
    value; None when the value passes unchanged)."""

    connection: Connection
    source: Endpoint
    target: Endpoint
    function: object = None


@record(frozen=True)
class FmuInterface:
    """The variables of one FMU, by name, in model-description order."""

    path: Path
    identifier: str
    guid: str
    variables: dict[str, Variable]
    description: object  # fmpy's ModelDescription
    fmi_version: str = "2.0"
    units: dict[str, Unit] = field(default_factory=dict)
    # how the master runs it: CO_SIMULATION, or MODEL_EXCHANGE (``identifier`` is that
    # interface's model identifier)
    implementation: str = "CoSimulation"

    @property
    def model_exchange(self) -> bool:
        return self.implementation == MODEL_EXCHANGE

    def outputs(self) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == "output"]

    def parameters(self) -> list[Variable]:
        return [v for v in self.variables.values() if v.causality == "parameter"]


class MissingFmuError(UserError):
    """The FMU file of a component does not exist; ``path`` is the file looked for.

    The message names the component, the file and the source as the system gives it;
    what to do about it is for the application that knows where such a file comes from.
    """

    def __init__(self, component: str, path: Path, source: str):
        super().__init__(f"component '{component}': FMU not found: {shown(path)} "
                         f"(source '{source}')")
        self.component, self.path, self.source = component, Path(path), source

    def __reduce__(self):
        return type(self), (self.component, self.path, self.source)


def read_interface(component: Component) -> FmuInterface:
    """Read the model description of a component's FMU; errors name the component."""
    path = Path(component.source)
    label = f"component '{component.name}'"
    named = shown(path)  # archive.ssp!resources/x.fmu for an FMU of an .ssp
    try:
        found = path.is_file()
    except (OSError, ValueError):  # a name the system refuses (too long, a NUL byte)
        found = False
    if not found:
        raise MissingFmuError(component.name, path, component.source_text)
    try:
        md = read_model_description(str(path), validate=False)
    except zipfile.BadZipFile:
        raise UserError(f"{label}: {named} is not an FMU (not a zip archive)") from None
    except Exception as error:  # fmpy reports a bad description in several ways
        message = one_line(error) or type(error).__name__
        raise UserError(f"{label}: {named}: unreadable model description: {message}") from None
    version = str(md.fmiVersion)
    version = next((v for v in VERSIONS if version.startswith(v[0] + ".")), version)
    if version not in VERSIONS:
        raise UserError(f"{label}: {named} is FMI {md.fmiVersion}; FMI 1.0, 2.0 or 3.0 "
                        f"is required")
    _refuse_scheduled_execution(md, f"{label}: {named}")
    implementation = _implementation(md, component, version, f"{label}: {named}")
    check_model_description(md, version, f"{label}: {named}")
    variables = {v.name: _variable(v, version) for v in md.modelVariables}
    units = {u.name: unit_from_fmpy(u, f"{label}: {named}")
             for u in (md.unitDefinitions or ())}
    offer = md.coSimulation if implementation == CO_SIMULATION else md.modelExchange
    return FmuInterface(path, offer.modelIdentifier, md.guid, variables, md, version, units,
                        implementation)


def _implementation(md, component: Component, version: str, where: str) -> str:
    """How the master runs the FMU: the component's ``implementation`` if the FMU offers
    it, else co-simulation where offered, else model exchange (integrated by the master,
    :mod:`ssp.cosim.modelexchange`)."""
    offers = {CO_SIMULATION: md.coSimulation is not None,
              MODEL_EXCHANGE: md.modelExchange is not None}
    wanted = component.implementation
    if wanted is not None:
        if not offers.get(wanted):
            words = "co-simulation" if wanted == CO_SIMULATION else "model exchange"
            raise UserError(f"{where} does not support FMI {version} {words} (the "
                            f"component's implementation is {wanted!r})")
        return wanted
    if offers[CO_SIMULATION]:
        return CO_SIMULATION
    if offers[MODEL_EXCHANGE]:
        return MODEL_EXCHANGE
    raise UserError(f"{where} supports neither FMI {version} co-simulation nor model "
                    f"exchange")


def _refuse_scheduled_execution(md, where: str) -> None:
    """Refuse an FMI 3.0 FMU the master cannot drive: one for scheduled execution only,
    or one with clocks (Clock variables need event mode, which the master never
    enters)."""
    if md.coSimulation is None and getattr(md, "scheduledExecution", None) is not None:
        raise UserError(f"{where} is an FMI 3.0 scheduled-execution FMU (no "
                        f"co-simulation); scheduled execution is not supported")
    clocks = [v.name for v in md.modelVariables if v.type == "Clock"]
    if clocks:
        raise UserError(f"{where} has clocks (Clock variable '{clocks[0]}'); FMUs with "
                        f"clocks are not supported")


# the rules of fmpy's validate_model_description that the master enforces, by the words
# of its messages; the others (a unit named but not defined, an input without a start
# value, the one independent variable of FMI 3.0) it leaves to the tool that ran the FMU
ENFORCED = ("is not unique", "is not allowed", 'must have variability != "continuous"',
            "has the same value reference", 'initial="calculated" but provides a start')
MAX_VALUE_REFERENCE = 2**32 - 1  # fmi2ValueReference, fmi3ValueReference: unsigned int


def check_model_description(md, version: str, where: str) -> None:
    """Refuse a model description the master would misread: two variables of one name,
    a value reference that is not an unsigned int, or is not unique (FMI 3.0; in FMI
    1.0/2.0 variables of one type and value reference are aliases, of which one at most
    gives a start value), a causality and variability that do not go together, a
    start value its type cannot hold. The message names ``where`` (the component and
    its FMU) and the variable."""
    from fmpy.validation import validate_model_description
    names: set[str] = set()
    for v in md.modelVariables:  # the rule the master depends on most, in fmpy's words
        if v.name in names:
            raise UserError(f'{where}: invalid model description: The variable name '
                            f'"{v.name}" (line {v.sourceline}) is not unique.')
        names.add(v.name)
    try:
        problems = validate_model_description(md)
    except (KeyError, AttributeError, TypeError):  # fmpy trips on a display unit of a
        problems = []                              # unit it does not define
    for problem in problems:
        if any(rule in problem for rule in ENFORCED):
            raise UserError(f"{where}: invalid model description: {problem}")
    for v in md.modelVariables:
        if not (isinstance(v.valueReference, int)
                and 0 <= v.valueReference <= MAX_VALUE_REFERENCE):
            raise UserError(f"{where}: invalid model description: variable '{v.name}' has "
                            f"the value reference {v.valueReference!r} (an unsigned 32-bit "
                            f"integer is required)")
        if (v.start is not None and not v.shape and family(v.type) is not None
                and family(v.type) != BINARY):
            declared = v.declaredType
            items = ({i.name: int(i.value) for i in getattr(declared, "items", ())}
                     if v.type == "Enumeration" and declared is not None else None)
            try:
                start_value(v.start, v.type, f"variable '{v.name}': start value", items)
            except UserError as error:
                raise UserError(f"{where}: invalid model description: {error}") from None
    if version != "3.0":
        _check_aliases(md, where)


def _check_aliases(md, where: str) -> None:
    """FMI 1.0/2.0: variables of one type and value reference are aliases of one value;
    of those not constant, at most one gives a start value (FMI 2.0, 2.2.7), else the
    value the FMU starts from is not known."""
    started: dict[tuple[str, int], str] = {}
    for v in md.modelVariables:
        if v.variability == "constant" or v.start is None:
            continue
        key = (v.type, v.valueReference)
        if key in started:
            raise UserError(f"{where}: invalid model description: variables "
                            f"'{started[key]}' and '{v.name}' share the {v.type} value "
                            f"reference {v.valueReference}, and both give a start value")
        started[key] = v.name


def _variable(v, version: str) -> Variable:
    causality, variability = v.causality, v.variability
    if version == "1.0" and variability == "parameter":
        # FMI 1.0 has no parameter causality: a parameter is variability="parameter"
        causality, variability = "parameter", "fixed"
    declared = v.declaredType
    unit = v.unit or (declared.unit if declared is not None else None)
    items = None
    if v.type == "Enumeration" and declared is not None:
        items = {i.name: int(i.value) for i in getattr(declared, "items", ())}
    shape = tuple(int(n) for n in v.shape) if v.shape else ()
    return Variable(v.name, v.valueReference, v.type, causality, variability, v.start,
                    unit, shape, items)


def read_interfaces(system: System) -> dict[str, FmuInterface]:
    return {c.name: read_interface(c) for c in system.components}


_ELEMENT = re.compile(r"^(?P<name>.+)\[(?P<index>\s*\d+\s*(,\s*\d+\s*)*)\]$")


def endpoint(fmu: FmuInterface, component: str, name: str, where: str) -> Endpoint:
    """The variable (or array element) a connector names."""
    var = fmu.variables.get(name)
    if var is not None:
        return Endpoint(component, var, 0, var.size)
    found = _ELEMENT.match(name)
    if found:
        var = fmu.variables.get(found.group("name"))
        if var is not None and var.shape:
            index = [int(i) for i in found.group("index").split(",")]
            if len(index) != len(var.shape) or not all(1 <= i <= n for i, n
                                                       in zip(index, var.shape)):
                raise UserError(f"{where}: '{name}' is outside the array "
                                f"'{var.name}' of shape {list(var.shape)} (indices are "
                                f"1-based)")
            flat = 0
            for i, n in zip(index, var.shape):
                flat = flat * n + (i - 1)
            return Endpoint(component, var, flat, 1)
    raise UserError(f"{where}: component '{component}': FMU {fmu.path.name} has no variable "
                    f"'{name}'")


def _declared(system: System, component: str, connector: str):
    for comp in system.components:
        if comp.name == component:
            for c in comp.connectors:
                if c.name == connector:
                    return c
    return None


def connection_links(system: System, interfaces: dict[str, FmuInterface]) -> list[Link]:
    """Every connection checked and resolved, in .ssd order (UserError naming the
    connection and connector otherwise)."""
    links = []
    for c in system.connections:
        ends = []
        for comp, name, causality in ((c.start_element, c.start_connector, "output"),
                                      (c.end_element, c.end_connector, "input")):
            fmu = interfaces[comp]
            where = f"connection {c}"
            end = endpoint(fmu, comp, name, where)
            var = end.var
            if var.causality != causality:
                raise UserError(f"component '{comp}': '{name}' is an {var.causality} of "
                                f"{fmu.path.name}, the connection {c} needs an {causality}")
            if family(var.kind) is None:
                raise UserError(f"component '{comp}': '{name}' is {var.kind}; {var.kind} "
                                f"connections are not supported ({c})")
            declared = _declared(system, comp, name)
            if (declared is not None and declared.type is not None
                    and SSC_TYPE[family(var.kind)] != declared.type):
                raise UserError(f"component '{comp}': connector '{name}' is declared "
                                f"{declared.type} in {system.origin or 'the .ssd'} but is "
                                f"{var.kind} in {fmu.path.name} ({c})")
            ends.append(end)
        source, target = ends
        fs, ft = family(source.var.kind), family(target.var.kind)
        if fs != ft:
            raise UserError(f"connection {c}: the output '{c.start_element}."
                            f"{c.start_connector}' is {source.var.kind}, the input "
                            f"'{c.end_element}.{c.end_connector}' is {target.var.kind}: "
                            f"incompatible types")
        if source.count != target.count or (
                source.count > 1 and source.var.shape != target.var.shape):
            raise UserError(f"connection {c}: shapes differ ({_shape(source)} and "
                            f"{_shape(target)}); connect arrays of one shape, or elements")
        links.append(Link(c, source, target, _function(system, interfaces, c, source,
                                                       target, fs)))
    inputs = [(lk.target.component, lk.target.var.name, i) for lk in links
              for i in range(lk.target.first, lk.target.first + lk.target.count)]
    for key in inputs:
        if inputs.count(key) > 1:
            raise UserError(f"input '{key[0]}.{key[1]}' is connected more than once")
    return links


def _shape(end: Endpoint) -> str:
    return "scalar" if end.count == 1 else str(list(end.var.shape))


def _unit_of(system: System, interfaces, comp: str, connector: str, var: Variable,
             where: str) -> Unit | None:
    declared = _declared(system, comp, connector)
    if declared is not None and declared.unit:
        return resolve(declared.unit, system.units, f"{where}: connector "
                       f"'{comp}.{connector}' (ssd:Units of {system.origin or 'the .ssd'})")
    if var.unit:
        # a unit the FMU names without defining it: exponents None (unknown)
        return interfaces[comp].units.get(var.unit) or Unit(var.unit, exponents=None)
    return None


def _items(system: System, comp: str, connector: str, var: Variable):
    declared = _declared(system, comp, connector)
    if declared is not None and declared.enumeration in system.enumerations:
        return system.enumerations[declared.enumeration]
    return var.items


def _function(system, interfaces, c: Connection, source: Endpoint, target: Endpoint,
              fam: str):
    where = f"connection {c}"
    unit = None
    if fam == FLOAT and not c.suppress_unit_conversion:
        su = _unit_of(system, interfaces, c.start_element, c.start_connector, source.var,
                      where)
        tu = _unit_of(system, interfaces, c.end_element, c.end_connector, target.var, where)
        if (su is not None and tu is not None and su.name != tu.name
                and (su.exponents is None or tu.exponents is None)):
            missing = su if su.exponents is None else tu
            raise UserError(f"{where}: unit '{missing.name}' has no definition (neither "
                            f"in ssd:Units nor in the FMU's UnitDefinitions); cannot "
                            f"convert '{su.name}' to '{tu.name}'")
        unit = conversion(su, tu, where)
    if c.transformation is None:
        if fam == ENUMERATION:
            _same_enumeration(system, c, source, target)
        return transforms.function(None, unit)
    s_items = _items(system, c.start_element, c.start_connector, source.var)
    t_items = _items(system, c.end_element, c.end_connector, target.var)
    transforms.check(c.transformation, fam, family(target.var.kind), s_items, t_items, where)
    return transforms.function(c.transformation, unit, s_items, t_items)


def _same_enumeration(system, c, source, target) -> None:
    s = _items(system, c.start_element, c.start_connector, source.var)
    t = _items(system, c.end_element, c.end_connector, target.var)
    if s is not None and t is not None and s != t:
        raise UserError(f"connection {c}: the enumerations of the two connectors differ; "
                        f"give an EnumerationMappingTransformation")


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
