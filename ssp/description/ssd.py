"""Read SSP 1.0 files (.ssd, .ssv, .ssp) into the plain data model of
:mod:`ssp.description.model`.

This is the project's one SSD reader. Every file is

1. checked for a DOCTYPE or ENTITY declaration, which is refused before any parser sees
   the text (no entity expansion, no external resources);
2. parsed with the standard library (``xml.etree.ElementTree``);
3. validated against the SSP 1.0 schemas that fmpy ships (``fmpy/ssp/schema``) with
   ``fmpy.ssp.ssd.validate_tree``; an inline ``ssv:ParameterSet`` is validated against
   the SSV schema on its own, because the SSD schema checks it laxly.

Every problem is a :class:`ssp.errors.UserError` whose one-line message names the file.

Component sources are resolved first relative to the folder of the .ssd (inside an .ssp
archive that is where ``resources/`` lives) and then, by file name, in the fallback
folders given by the caller (the command line passes the folder of built FMUs), so the
loose ``ssp/riser/riser.ssd`` runs straight from the repository.
"""
from __future__ import annotations

import atexit
import math
import shutil
import sys
import tempfile
import zipfile
from pathlib import Path, PurePosixPath
from urllib.parse import unquote, urlparse
from xml.etree import ElementTree as ET
from xml.parsers import expat

from fmpy.ssp.ssd import validate_tree
from lxml import etree

from ..errors import UserError
from .model import (Component, Connection, Connector, DefaultExperiment,
                    LinearTransformation, MappingTransformation, Parameter, ParameterSet,
                    System, Unit)
from .units import BASE_NAMES

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
}
OSP_ANNOTATION = "com.opensimulationplatform"
SSD_SCHEMA = "SystemStructureDescription.xsd"
SSV_SCHEMA = "SystemStructureParameterValues.xsd"
SSM_SCHEMA = "SystemStructureParameterMapping.xsd"
MAPPING_TYPE = "application/x-ssp-parameter-mapping"
FMU_TYPE = "application/x-fmu-sharedlibrary"


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


# -- safe parsing -------------------------------------------------------------------

MAX_XML_DEPTH = 64  # elements inside elements; an SSD nests about ten deep
MAX_ARCHIVE_BYTES = 1 << 30  # total uncompressed size of an .ssp or FMU archive (1 GiB)


class _RefusedError(Exception):
    """A construct the first pass over an XML file refuses."""


def _reject_declarations(data: bytes, origin: str) -> None:
    """Refuse DOCTYPE and ENTITY declarations, and nesting deeper than MAX_XML_DEPTH,
    before the tree is built. The pass uses expat, the parser ElementTree uses, with
    the same encoding handling, so the ban holds for every encoding the parser accepts
    (UTF-16 with or without a byte-order mark, Latin-1, ...). Without a DOCTYPE no
    entity can be declared, so no entity can be expanded (no amplification)."""
    upper = data.upper()  # a declaration where expat would stop at malformed text
    for word in (b"<!DOCTYPE", b"<!ENTITY"):
        if word in upper:
            raise UserError(f"{origin}: XML {word[2:].decode()} declarations are not "
                            f"allowed (entity expansion is refused)")
    parser = expat.ParserCreate()
    depth = [0]

    def declaration(*_):
        raise _RefusedError("XML DOCTYPE declarations are not allowed (entity expansion is "
                       "refused)")

    def entity(*_):
        raise _RefusedError("XML ENTITY declarations are not allowed (entity expansion is "
                       "refused)")

    def start(*_):
        depth[0] += 1
        if depth[0] > MAX_XML_DEPTH:
            raise _RefusedError(f"XML elements nest deeper than {MAX_XML_DEPTH} levels "
                           f"(the limit for SSP files)")

    def end(*_):
        depth[0] -= 1

    parser.StartDoctypeDeclHandler = declaration
    parser.EntityDeclHandler = entity
    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(data, True)
    except _RefusedError as refused:
        raise UserError(f"{origin}: {refused}") from None
    except (expat.ExpatError, ValueError, LookupError):
        pass  # malformed: the parse proper reports it with its position


def parse_xml(data: bytes, origin: str) -> ET.Element:
    """Parse ``data`` safely with the standard library; ``origin`` names it in errors."""
    _reject_declarations(data, origin)
    try:
        return ET.fromstring(data)
    except ET.ParseError as error:
        line, column = error.position
        reason = str(error).split(":")[0]
        raise UserError(f"{origin}: malformed XML at line {line}, column {column + 1}: "
                        f"{reason}") from None
    except (ValueError, LookupError) as error:  # an encoding the parser cannot read
        raise UserError(f"{origin}: malformed XML: {_short(error)}") from None


def _short(error: BaseException) -> str:
    return " ".join(str(error).split()) or type(error).__name__


def _validate(data: bytes | ET.Element, schema: str, origin: str) -> None:
    """Validate against one of fmpy's SSP schemas; the first problem becomes the message."""
    if isinstance(data, ET.Element):
        data = ET.tostring(data)
    # the text has no DOCTYPE (checked above): nothing to resolve, nothing to fetch
    parser = etree.XMLParser(resolve_entities=False, no_network=True, load_dtd=False)
    try:
        root = etree.fromstring(data, parser)
    except (etree.XMLSyntaxError, ValueError) as error:  # stricter than ElementTree
        raise UserError(f"{origin}: malformed XML: {_short(error)}") from None
    try:
        validate_tree(root, schema)
    except Exception as error:  # fmpy raises a bare Exception with one line per problem
        lines = [ln for ln in str(error).splitlines()[1:] if ln.strip()] or [str(error)]
        first = lines[0]
        for prefix in ("ssd", "ssv", "ssc", "ssm"):
            first = first.replace("{%s}" % NS[prefix], f"{prefix}:")
        more = f" (and {len(lines) - 1} more)" if len(lines) > 1 else ""
        raise UserError(f"{origin}: not valid against the SSP schema {schema}: "
                        f"{first}{more}") from None


def _read_bytes(path: Path, what: str) -> bytes:
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise UserError(f"{path}: {what} not found") from None
    except IsADirectoryError:
        raise UserError(f"{path}: {what} is a folder, not a file") from None
    except OSError as error:
        raise UserError(f"{path}: cannot read {what}: {error.strerror}") from None


# -- parameter sets -----------------------------------------------------------------

def _xs_boolean(text: str) -> bool:
    """An xs:boolean the schema has already accepted: true or 1, false or 0, with the
    white space around it collapsed as the schema does."""
    return text.strip() in ("true", "1")


def _number(kind: str, text: str | None, name: str, origin: str):
    try:
        if kind == "Real":
            return float(text)
        if kind == "Integer":
            return int(text)
        if kind == "Boolean":
            return _xs_boolean(text)
        if kind == "String":
            if text is None:
                raise ValueError(text)
            return text
    except (TypeError, ValueError):
        raise UserError(f"{origin}: parameter '{name}': {text!r} is not a valid "
                        f"{kind} value") from None
    raise UserError(f"{origin}: parameter '{name}': type {kind} is not supported "
                    f"(Real, Integer, Boolean, String, Enumeration)")


def _parameter_set(element: ET.Element, origin: str, source: str | None) -> ParameterSet:
    params = []
    for p in element.findall("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        value_element = next(iter(p), None)
        if value_element is None:
            raise UserError(f"{origin}: parameter '{name}' has no value")
        kind = value_element.tag.rpartition("}")[2]
        if value_element.get("unit"):
            raise UserError(f"{origin}: parameter '{name}': the unit attribute of a "
                            f"parameter value is not supported (give the value in the "
                            f"variable's own unit)")
        if kind == "Enumeration":
            # an ssv:Enumeration value is the item name; set by name is not known to
            # FMI: refuse rather than guess the item's value
            raise UserError(f"{origin}: parameter '{name}': Enumeration parameter values "
                            f"(item names) are not supported; give the item's value as "
                            f"an ssv:Integer")
        params.append(Parameter(name, kind, _number(kind, value_element.get("value"),
                                                    name, origin)))
    _annotations(element, origin)
    if element.find("ssv:Units", NS) is not None:
        raise UserError(f"{origin}: ssv:Units in a parameter set are not supported")
    return ParameterSet(element.get("name", ""), tuple(params), origin, source)


def read_ssv(path: Path | str) -> ParameterSet:
    """Read and validate one .ssv file."""
    path = Path(path)
    data = _read_bytes(path, "parameter set")
    root = parse_xml(data, str(path))
    if root.tag != _q("ssv", "ParameterSet"):
        raise UserError(f"{path}: not an SSP parameter set (root element "
                        f"{root.tag.rpartition('}')[2]!r}, expected ssv:ParameterSet)")
    _validate(data, SSV_SCHEMA, str(path))
    return _parameter_set(root, str(path), str(path))


def _bindings(parent: ET.Element, base: Path, origin: str) -> list[ParameterSet]:
    sets = []
    for i, binding in enumerate(parent.findall("ssd:ParameterBindings/ssd:ParameterBinding",
                                               NS)):
        kind = binding.get("type", "application/x-ssp-parameter-set")
        where = f"{origin}: ParameterBinding {i + 1} of '{parent.get('name')}'"
        if kind != "application/x-ssp-parameter-set":
            raise UserError(f"{where}: type {kind!r} is not supported")
        mapping = binding.find("ssd:ParameterMapping", NS)
        if binding.get("prefix"):
            raise UserError(f"{where}: the prefix attribute is not supported")
        source = binding.get("source")
        if source:
            if binding.get("sourceBase", "SSD") != "SSD":
                raise UserError(f"{where}: sourceBase='component' is not supported")
            pset = read_ssv(_local_path(source, base, where))
        else:
            inline = binding.find("ssd:ParameterValues/ssv:ParameterSet", NS)
            if inline is None:
                raise UserError(f"{where}: neither a source nor an inline ssv:ParameterSet")
            label = f"{origin} (inline parameter set '{inline.get('name', '')}')"
            _validate(inline, SSV_SCHEMA, label)
            pset = _parameter_set(inline, label, None)
        if mapping is not None:
            pset = _mapped(pset, _parameter_mapping(mapping, base, where))
        _annotations(binding, where)
        sets.append(pset)
    return sets


def _transformation(parent: ET.Element, origin: str):
    """The ssc transformation element under ``parent`` as a model object, or None."""
    for tag in ("LinearTransformation", "BooleanMappingTransformation",
                "IntegerMappingTransformation", "EnumerationMappingTransformation"):
        element = parent.find(f"ssc:{tag}", NS)
        if element is None:
            continue
        if tag == "LinearTransformation":
            return LinearTransformation(float(element.get("factor", "1")),
                                        float(element.get("offset", "0")))
        kind = tag[: -len("MappingTransformation")]
        convert = {"Boolean": _xs_boolean, "Integer": int,
                   "Enumeration": str}[kind]
        entries = []
        for entry in element.findall("ssc:MapEntry", NS):
            pair = (convert(entry.get("source")), convert(entry.get("target")))
            if any(pair[0] == e[0] for e in entries):
                raise UserError(f"{origin}: {tag} maps source value "
                                f"{entry.get('source')!r} twice")
            entries.append(pair)
        return MappingTransformation(kind, tuple(entries))
    return None


def _parameter_mapping(element: ET.Element, base: Path, where: str):
    """{source name: (target name, transformation)} of an ssd:ParameterMapping (inline
    or an .ssm file)."""
    kind = element.get("type", MAPPING_TYPE)
    if kind != MAPPING_TYPE:
        raise UserError(f"{where}: ParameterMapping type {kind!r} is not supported")
    source = element.get("source")
    if source:
        if element.get("sourceBase", "SSD") != "SSD":
            raise UserError(f"{where}: ParameterMapping sourceBase='component' is not "
                            f"supported")
        path = _local_path(source, base, where)
        data = _read_bytes(path, "parameter mapping")
        root = parse_xml(data, str(path))
        if root.tag != _q("ssm", "ParameterMapping"):
            raise UserError(f"{path}: not an SSP parameter mapping (root element "
                            f"{root.tag.rpartition('}')[2]!r}, expected ssm:ParameterMapping)")
        _validate(data, SSM_SCHEMA, str(path))
        label = str(path)
    else:
        root = element.find("ssm:ParameterMapping", NS)
        if root is None:
            raise UserError(f"{where}: ParameterMapping has neither a source nor an inline "
                            f"ssm:ParameterMapping")
        label = f"{where} (inline parameter mapping)"
        _validate(root, SSM_SCHEMA, label)
    _annotations(root, label)
    entries = {}
    for entry in root.findall("ssm:MappingEntry", NS):
        name = entry.get("source")
        if name in entries:
            raise UserError(f"{label}: parameter '{name}' is mapped twice")
        # suppressUnitConversion is read as given: parameter values are never
        # unit-converted (units of parameters are refused)
        _annotations(entry, label)
        entries[name] = (entry.get("target"), _transformation(entry, label), label)
    return entries


def _mapped(pset: ParameterSet, entries: dict) -> ParameterSet:
    """``pset`` with the names and values its mapping gives (unmapped names as they are)."""
    present = {p.name for p in pset.parameters}
    for name, (_, _, label) in entries.items():
        if name not in present:
            raise UserError(f"{label}: mapping entry source '{name}' is not a parameter "
                            f"of {pset.origin}")
    params = []
    for p in pset.parameters:
        if p.name not in entries:
            params.append(p)
            continue
        target, transformation, label = entries[p.name]
        value, kind = p.value, p.kind
        where = f"{label}: mapping of '{p.name}' to '{target}'"
        if isinstance(transformation, LinearTransformation):
            if kind != "Real":
                raise UserError(f"{where}: LinearTransformation needs a Real value, "
                                f"not {kind}")
            value = transformation.factor * value + transformation.offset
        elif isinstance(transformation, MappingTransformation):
            if transformation.kind == "Enumeration":
                raise UserError(f"{where}: EnumerationMappingTransformation of parameter "
                                f"values is not supported (Enumeration values are refused)")
            if transformation.kind != kind:
                raise UserError(f"{where}: {transformation.kind}MappingTransformation "
                                f"needs a {transformation.kind} value, not {kind}")
            table = transformation.table()
            if value not in table:
                raise UserError(f"{where}: no mapping entry for the value {value!r}")
            value = table[value]
        params.append(Parameter(target, kind, value))
    return ParameterSet(pset.name, tuple(params), pset.origin, pset.source)


# -- sources ------------------------------------------------------------------------

def _local_path(uri: str, base: Path, where: str) -> Path:
    parsed = urlparse(uri)
    if parsed.scheme == "file":
        if parsed.netloc not in ("", "localhost"):  # a file on another host
            raise UserError(f"{where}: source {uri!r}: only local files are supported")
        return Path(unquote(parsed.path))
    if parsed.scheme and len(parsed.scheme) > 1:
        raise UserError(f"{where}: source {uri!r}: only local files are supported")
    path = Path(unquote(uri))
    return path if path.is_absolute() else base / path


def _is_file(path: Path) -> bool:
    """Path.is_file, False also for a name the system refuses (too long, a NUL byte)."""
    try:
        return path.is_file()
    except (OSError, ValueError):
        return False


def resolve_source(uri: str, base: Path, fallbacks: tuple[Path, ...], where: str) -> Path:
    """The FMU a component source names: relative to the .ssd, then by name in fallbacks.

    When none exists, the path relative to the .ssd is returned (the caller reports it
    missing, or builds it).
    """
    primary = _local_path(uri, base, where)
    if _is_file(primary):
        return primary
    for folder in fallbacks:
        candidate = Path(folder) / primary.name
        if _is_file(candidate):
            return candidate
    return primary


# -- systems ------------------------------------------------------------------------

def _note(text: str) -> None:
    """A note on stderr about something the standard lets a tool skip."""
    print(f"riser-cosim: note: {text}", file=sys.stderr)


def _annotations(parent: ET.Element, origin: str, known: str | None = None) -> list:
    """The ssc:Annotation elements under ``parent`` of the type ``known``; every other
    annotation is skipped with a note (SSP 1.0 lets a tool ignore annotations it does
    not know)."""
    kept = []
    for group in (parent.find("ssd:Annotations", NS), parent.find("ssc:Annotations", NS),
                  parent.find("ssv:Annotations", NS), parent.find("ssm:Annotations", NS)):
        for annotation in group if group is not None else ():
            kind = annotation.get("type")
            if known is not None and kind == known:
                kept.append(annotation)
            elif kind == OSP_ANNOTATION:
                # known to us, so not skipped: libcosim would act on it (a step size
                # hint, another algorithm), the master does not
                raise UserError(f"{origin}: the OSP annotation on "
                                f"{parent.tag.rpartition('}')[2]} '{parent.get('name', '')}' "
                                f"is not supported (only osp:FixedStepAlgorithm on "
                                f"DefaultExperiment)")
            else:
                _note(f"{origin}: annotation of type '{kind}' on "
                      f"{parent.tag.rpartition('}')[2]} '{parent.get('name', '')}' is not "
                      f"known and is skipped")
    return kept


def _experiment(root: ET.Element, origin: str) -> DefaultExperiment:
    element = root.find("ssd:DefaultExperiment", NS)
    if element is None:
        return DefaultExperiment()
    start = float(element.get("startTime", "0"))
    stop = element.get("stopTime")
    step = None
    for annotation in _annotations(element, origin, OSP_ANNOTATION):
        for child in annotation:
            if child.tag != _q("osp", "Algorithm"):
                raise UserError(f"{origin}: OSP annotation element "
                                f"{child.tag.rpartition('}')[2]!r} on DefaultExperiment is "
                                f"not supported (only osp:Algorithm)")
        fixed = annotation.find("osp:Algorithm/osp:FixedStepAlgorithm", NS)
        if fixed is None:
            raise UserError(f"{origin}: only the osp:FixedStepAlgorithm is supported")
        for name in fixed.attrib:
            if name != "baseStepSize":
                raise UserError(f"{origin}: osp:FixedStepAlgorithm attribute {name!r} is "
                                f"not supported (only baseStepSize)")
        if fixed is not None and fixed.get("baseStepSize") is not None:
            try:
                step = float(fixed.get("baseStepSize"))
            except ValueError:
                raise UserError(f"{origin}: FixedStepAlgorithm baseStepSize="
                                f"{fixed.get('baseStepSize')!r} is not a number") from None
    return DefaultExperiment(start, float(stop) if stop is not None else None, step)


def read_ssd(path: Path | str, fallbacks: tuple[Path, ...] = ()) -> System:
    """Read and validate one .ssd file (and the .ssv files it binds)."""
    path = Path(path)
    origin = str(path)
    data = _read_bytes(path, "system description")
    root = parse_xml(data, origin)
    if root.tag != _q("ssd", "SystemStructureDescription"):
        raise UserError(f"{origin}: not an SSP system description (root element "
                        f"{root.tag.rpartition('}')[2]!r}, expected "
                        f"ssd:SystemStructureDescription)")
    _validate(data, SSD_SCHEMA, origin)
    base = path.resolve().parent
    system = root.find("ssd:System", NS)
    _refuse_system_parts(system, origin)
    _annotations(root, origin)
    _annotations(system, origin)
    components = _components(system, base, tuple(fallbacks), origin)
    components = _with_system_bindings(components, _bindings(system, base, origin))
    names = [c.name for c in components]
    return System(name=system.get("name", root.get("name", "")),
                  components=tuple(components),
                  connections=tuple(_connections(system, names, origin)),
                  experiment=_experiment(root, origin), origin=origin,
                  units=_units(root, origin), enumerations=_enumerations(root, origin))


def _refuse_system_parts(system: ET.Element, origin: str) -> None:
    """Refuse, by name, the parts of an ssd:System the master does not implement."""
    name = system.get("name", "")
    if system.find("ssd:Connectors", NS) is not None:
        raise UserError(f"{origin}: system '{name}': system-level connectors "
                        f"(ssd:System/ssd:Connectors) are not supported")
    if system.find("ssd:SignalDictionaries", NS) is not None:
        raise UserError(f"{origin}: system '{name}': signal dictionaries "
                        f"(ssd:SignalDictionaries) are not supported")


def _units(root: ET.Element, origin: str) -> dict[str, Unit]:
    units = {}
    for u in root.findall("ssd:Units/ssc:Unit", NS):
        base = u.find("ssc:BaseUnit", NS)
        attrs = base.attrib if base is not None else {}
        try:
            unit = Unit(u.get("name"), tuple(int(attrs.get(n, "0")) for n in BASE_NAMES),
                        float(attrs.get("factor", "1")), float(attrs.get("offset", "0")))
        except ValueError:
            raise UserError(f"{origin}: unit '{u.get('name')}': malformed BaseUnit") from None
        if not (math.isfinite(unit.factor) and unit.factor != 0.0
                and math.isfinite(unit.offset)):
            raise UserError(f"{origin}: unit '{unit.name}': BaseUnit factor {unit.factor!r} "
                            f"and offset {unit.offset!r} must be finite, the factor not 0")
        if unit.name in units:
            raise UserError(f"{origin}: unit '{unit.name}' is defined twice")
        _annotations(u, origin)
        units[unit.name] = unit
    return units


def _enumerations(root: ET.Element, origin: str) -> dict[str, dict[str, int]]:
    enums = {}
    for e in root.findall("ssd:Enumerations/ssc:Enumeration", NS):
        enums[e.get("name")] = {i.get("name"): int(i.get("value"))
                                for i in e.findall("ssc:Item", NS)}
        _annotations(e, origin)
    return enums


def _connector(c: ET.Element, where: str) -> Connector:
    kinds = [child for child in c if child.tag.startswith("{%s}" % NS["ssc"])
             and child.tag != _q("ssc", "Annotations")]
    type_name = kinds[0].tag.rpartition("}")[2] if kinds else None
    if type_name == "Binary":
        raise UserError(f"{where}: connector '{c.get('name')}' is of type Binary; Binary "
                        f"connectors are not supported")
    unit = kinds[0].get("unit") if type_name == "Real" else None
    enumeration = kinds[0].get("name") if type_name == "Enumeration" else None
    _annotations(c, where)
    return Connector(c.get("name"), c.get("kind"), type_name, unit, enumeration)


def _components(system: ET.Element, base: Path, fallbacks: tuple[Path, ...],
                origin: str) -> list[Component]:
    """The FMU components of ``system``, in .ssd order; anything else is refused."""
    components = []
    elements = system.find("ssd:Elements", NS)
    for element in elements if elements is not None else ():
        tag = element.tag.rpartition("}")[2]
        name = element.get("name")
        if tag == "System":
            raise UserError(f"{origin}: element '{name}' is a nested system; nested "
                            f"systems are not supported")
        if tag != "Component":
            raise UserError(f"{origin}: element '{name}' is a {tag}; only FMU components "
                            f"are supported")
        kind = element.get("type", FMU_TYPE)
        if kind != FMU_TYPE:
            raise UserError(f"{origin}: component '{name}' has type {kind!r}; only FMUs "
                            f"({FMU_TYPE}) are supported")
        if element.get("implementation", "CoSimulation") not in ("CoSimulation", "any"):
            raise UserError(f"{origin}: component '{name}': only co-simulation is supported")
        where = f"{origin}: component '{name}'"
        source = element.get("source")
        connectors = tuple(_connector(c, where)
                           for c in element.findall("ssd:Connectors/ssd:Connector", NS))
        _annotations(element, where)
        components.append(Component(
            name=name, source=resolve_source(source, base, fallbacks, where),
            source_text=source, connectors=connectors,
            bindings=tuple(_bindings(element, base, origin))))
    names = [c.name for c in components]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        raise UserError(f"{origin}: component name '{duplicates[0]}' is used twice")
    return components


def _with_system_bindings(components: list[Component], system_sets: list[ParameterSet]
                          ) -> list[Component]:
    """System-level bindings use hierarchical names (component.variable) and win over
    component-level ones (SSP 1.0, ParameterBinding): each component gets the part of
    every set that names it, after its own bindings."""
    if not system_sets:
        return components
    names = [c.name for c in components]
    extra: dict[str, list[ParameterSet]] = {n: [] for n in names}
    for pset in system_sets:
        for p in pset.parameters:
            comp, dot, var = p.name.partition(".")
            if not dot or comp not in extra:
                raise UserError(f"{pset.origin}: system-level parameter '{p.name}' does "
                                f"not name a component (component.variable); components: "
                                f"{', '.join(names)}")
        for comp in names:
            picked = tuple(Parameter(p.name.partition(".")[2], p.kind, p.value)
                           for p in pset.parameters if p.name.partition(".")[0] == comp)
            if picked:
                extra[comp].append(ParameterSet(pset.name, picked, pset.origin, pset.source))
    return [Component(c.name, c.source, c.source_text, c.connectors,
                      c.bindings + tuple(extra[c.name])) for c in components]


def _connections(system: ET.Element, names: list[str], origin: str) -> list[Connection]:
    connections = []
    for c in system.findall("ssd:Connections/ssd:Connection", NS):
        connection = Connection(c.get("startElement", ""), c.get("startConnector"),
                                c.get("endElement", ""), c.get("endConnector"),
                                _transformation(c, origin),
                                _xs_boolean(c.get("suppressUnitConversion", "false")))
        _annotations(c, f"{origin}: connection {connection}")
        for element in (connection.start_element, connection.end_element):
            if element == "":
                raise UserError(f"{origin}: connection {connection}: connections to the "
                                f"system's own connectors are not supported")
            if element not in names:
                raise UserError(f"{origin}: connection {connection}: unknown component "
                                f"'{element}' (components: {', '.join(names)})")
        connections.append(connection)
    return connections


# -- archives -----------------------------------------------------------------------

def check_archive_size(archive: zipfile.ZipFile, origin: str) -> None:
    """Refuse an archive whose members add up to more than MAX_ARCHIVE_BYTES once
    extracted, read from its central directory before anything is extracted."""
    total = sum(info.file_size for info in archive.infolist())
    if total > MAX_ARCHIVE_BYTES:
        raise UserError(f"{origin}: the archive would unpack to {total} bytes, more than "
                        f"the limit of {MAX_ARCHIVE_BYTES} bytes")


def _safe_members(archive: zipfile.ZipFile, origin: str) -> None:
    check_archive_size(archive, origin)
    for info in archive.infolist():
        name = info.filename
        pure = PurePosixPath(name.replace("\\", "/"))
        mode = (info.external_attr >> 16) & 0o170000
        if (pure.is_absolute() or ".." in pure.parts or (pure.parts and ":" in pure.parts[0])
                or mode == 0o120000):
            raise UserError(f"{origin}: archive member '{name}' escapes the extraction "
                            f"folder; refusing to extract")


_EXTRACTED: list[str] = []


@atexit.register
def _cleanup() -> None:
    for folder in _EXTRACTED:
        shutil.rmtree(folder, ignore_errors=True)


def extract_ssp(path: Path | str) -> Path:
    """Extract an .ssp archive into a private temporary folder; return the .ssd path."""
    path = Path(path)
    origin = str(path)
    if not path.is_file():
        raise UserError(f"{origin}: system archive not found")
    try:
        archive = zipfile.ZipFile(path)
    except (zipfile.BadZipFile, zipfile.LargeZipFile, OSError, EOFError, ValueError):
        raise UserError(f"{origin}: not a zip archive (an .ssp is a zip file)") from None
    with archive:
        _safe_members(archive, origin)
        if "SystemStructure.ssd" not in archive.namelist():
            raise UserError(f"{origin}: the archive has no SystemStructure.ssd at its root")
        folder = tempfile.mkdtemp(prefix="riser_ssp_")
        _EXTRACTED.append(folder)
        try:
            archive.extractall(folder)
        except (zipfile.BadZipFile, OSError, EOFError, ValueError, NotImplementedError,
                RuntimeError) as error:  # a corrupt member, an encrypted one
            shutil.rmtree(folder, ignore_errors=True)
            raise UserError(f"{origin}: cannot extract the archive: {_short(error)}") from None
    return Path(folder) / "SystemStructure.ssd"


def ssd_path(system: Path | str) -> Path:
    """The .ssd file a SYSTEM argument names: an .ssd, an .ssp archive or a folder."""
    path = Path(system)
    if path.suffix.lower() == ".ssp":
        return extract_ssp(path)
    if path.is_dir():
        candidate = path / "SystemStructure.ssd"
        if candidate.is_file():
            return candidate
        found = sorted(path.glob("*.ssd"))
        if len(found) == 1:
            return found[0]
        raise UserError(f"{path}: folder holds no single system description (.ssd)")
    if not path.exists():
        raise UserError(f"{path}: system description not found")
    if path.suffix.lower() != ".ssd":
        raise UserError(f"{path}: not a system description (expected .ssd, .ssp or a folder)")
    return path


def load_system(system: Path | str, fallbacks: tuple[Path, ...] = ()) -> System:
    """Read a SYSTEM argument (.ssd, .ssp or folder) into a :class:`System`."""
    return read_ssd(ssd_path(system), fallbacks)

