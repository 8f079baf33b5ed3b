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
loose ``ssp/riser.ssd`` runs straight from the repository.
"""
from __future__ import annotations

import atexit
import shutil
import tempfile
import zipfile
from pathlib import Path, PurePosixPath
from urllib.parse import unquote, urlparse
from xml.etree import ElementTree as ET
from xml.parsers import expat

from fmpy.ssp.ssd import validate_tree
from lxml import etree

from ..errors import UserError
from .model import (Component, Connection, Connector, DefaultExperiment, Parameter,
                    ParameterSet, System)

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
}
OSP_ANNOTATION = "com.opensimulationplatform"
SSD_SCHEMA = "SystemStructureDescription.xsd"
SSV_SCHEMA = "SystemStructureParameterValues.xsd"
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
        first = lines[0].replace("{%s}" % NS["ssd"], "ssd:").replace(
            "{%s}" % NS["ssv"], "ssv:").replace("{%s}" % NS["ssc"], "ssc:")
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

def _number(kind: str, text: str | None, name: str, origin: str):
    try:
        if kind == "Real":
            return float(text)
        if kind == "Integer":
            return int(text)
        if kind == "Boolean":
            if text in ("true", "1"):
                return True
            if text in ("false", "0"):
                return False
            raise ValueError(text)
    except (TypeError, ValueError):
        raise UserError(f"{origin}: parameter '{name}': {text!r} is not a valid "
                        f"{kind} value") from None
    raise UserError(f"{origin}: parameter '{name}': type {kind} is not supported "
                    f"(Real, Integer, Boolean)")


def _parameter_set(element: ET.Element, origin: str, source: str | None) -> ParameterSet:
    params = []
    for p in element.findall("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        value_element = next(iter(p), None)
        if value_element is None:
            raise UserError(f"{origin}: parameter '{name}' has no value")
        kind = value_element.tag.rpartition("}")[2]
        params.append(Parameter(name, kind, _number(kind, value_element.get("value"),
                                                    name, origin)))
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
        if binding.find("ssd:ParameterMapping", NS) is not None:
            raise UserError(f"{where}: ParameterMapping is not supported")
        if binding.get("prefix"):
            raise UserError(f"{where}: the prefix attribute is not supported")
        source = binding.get("source")
        if source:
            if binding.get("sourceBase", "SSD") != "SSD":
                raise UserError(f"{where}: sourceBase='component' is not supported")
            sets.append(read_ssv(_local_path(source, base, where)))
            continue
        inline = binding.find("ssd:ParameterValues/ssv:ParameterSet", NS)
        if inline is None:
            raise UserError(f"{where}: neither a source nor an inline ssv:ParameterSet")
        label = f"{origin} (inline parameter set '{inline.get('name', '')}')"
        _validate(inline, SSV_SCHEMA, label)
        sets.append(_parameter_set(inline, label, None))
    return sets


# -- sources ------------------------------------------------------------------------

def _local_path(uri: str, base: Path, where: str) -> Path:
    parsed = urlparse(uri)
    if parsed.scheme == "file":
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

def _experiment(root: ET.Element, origin: str) -> DefaultExperiment:
    element = root.find("ssd:DefaultExperiment", NS)
    if element is None:
        return DefaultExperiment()
    start = float(element.get("startTime", "0"))
    stop = element.get("stopTime")
    step = None
    for annotation in element.findall("ssd:Annotations/ssc:Annotation", NS):
        if annotation.get("type") != OSP_ANNOTATION:
            continue
        fixed = annotation.find("osp:Algorithm/osp:FixedStepAlgorithm", NS)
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
    components = _components(system, base, tuple(fallbacks), origin)
    components = _with_system_bindings(components, _bindings(system, base, origin))
    names = [c.name for c in components]
    return System(name=system.get("name", root.get("name", "")),
                  components=tuple(components),
                  connections=tuple(_connections(system, names, origin)),
                  experiment=_experiment(root, origin), origin=origin)


def _components(system: ET.Element, base: Path, fallbacks: tuple[Path, ...],
                origin: str) -> list[Component]:
    """The FMU components of ``system``, in .ssd order; anything else is refused."""
    components = []
    elements = system.find("ssd:Elements", NS)
    for element in elements if elements is not None else ():
        tag = element.tag.rpartition("}")[2]
        name = element.get("name")
        if tag != "Component":
            raise UserError(f"{origin}: element '{name}' is a {tag}; only FMU components "
                            f"are supported (no nested systems)")
        kind = element.get("type", FMU_TYPE)
        if kind != FMU_TYPE:
            raise UserError(f"{origin}: component '{name}' has type {kind!r}; only FMUs "
                            f"({FMU_TYPE}) are supported")
        if element.get("implementation", "CoSimulation") not in ("CoSimulation", "any"):
            raise UserError(f"{origin}: component '{name}': only co-simulation is supported")
        where = f"{origin}: component '{name}'"
        source = element.get("source")
        connectors = tuple(Connector(c.get("name"), c.get("kind"))
                           for c in element.findall("ssd:Connectors/ssd:Connector", NS))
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
                                c.get("endElement", ""), c.get("endConnector"))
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

