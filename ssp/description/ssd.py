"""Read SSP 1.0 and 2.0 files (.ssd, .ssv, .ssm, .ssp) into the plain data model of
:mod:`ssp.description.model`.

This is the project's one SSD reader. Every file is parsed once, with lxml:

1. its bytes are checked for a DOCTYPE or ENTITY declaration, which is refused before
   the parser sees them;
2. it is parsed by a hardened lxml parser (no entity substitution, no DTD loading, no
   network); a DOCTYPE the byte check cannot see (UTF-16) is refused from the parsed
   document, and so is nesting deeper than MAX_XML_DEPTH;
3. that tree is validated against the schemas of its ``version``: ``1.x`` against
   the SSP 1.0 schemas that fmpy ships (``fmpy/ssp/schema``), ``2.0`` against the SSP
   2.0 schemas shipped beside this module (``schema/2.0``), each read once per
   process; any other version is refused by name. An inline ``ssv:ParameterSet`` or
   ``ssm:ParameterMapping`` is validated on its own, against the schemas of its own
   version, because the SSD schema checks it laxly. SSP 2.0 keeps the SSP 1.0
   namespaces; what it adds that the master does not implement is refused by name
   (:func:`_refuse_ssp2_parts`);
4. the data model is read from that same tree.

Every problem is a :class:`ssp.errors.UserError` whose one-line message names the file;
a file inside an .ssp archive as ``archive.ssp!entry`` (:mod:`ssp.description.archives`).

Component sources are resolved first relative to the folder of the .ssd (inside an .ssp
archive that is where ``resources/`` lives) and then, by file name, in the fallback
folders given by the caller (the command line passes the folder of built FMUs), so the
loose ``ssp/riser/riser.ssd`` runs straight from the repository.
"""
from __future__ import annotations

import atexit
import codecs
import functools
import logging
import re
import shutil
import tempfile
import threading
import zipfile
from dataclasses import replace
from pathlib import Path, PurePosixPath
from urllib.parse import unquote, urlparse

import fmpy
from lxml import etree

from ..errors import UserError, one_line
from ..inputs import check_regular, check_uri, read_bytes
from .archives import in_message, register, shown
from .model import (Component, Connection, Connector, DefaultExperiment,
                    LinearTransformation, MappingTransformation, Parameter, ParameterSet,
                    System, Unit)
from .types import RANGES
from .systems import Level, flatten, is_flat, split_name
from .units import BASE_NAMES, checked_unit
from .values import convert, number

NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "osp": "http://opensimulationplatform.com/SSP/OSPAnnotations",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
}
OSP_ANNOTATION = "com.opensimulationplatform"
OMS_ANNOTATION = "org.openmodelica"  # OMSimulator's annotations
SSD_SCHEMA = "SystemStructureDescription.xsd"
SSV_SCHEMA = "SystemStructureParameterValues.xsd"
SSM_SCHEMA = "SystemStructureParameterMapping.xsd"
MAPPING_TYPE = "application/x-ssp-parameter-mapping"
FMU_TYPE = "application/x-fmu-sharedlibrary"
LOG = logging.getLogger(__name__)  # notes on what the reader skips
Element = etree._Element  # an element of a parsed file (for annotations)


def _q(prefix: str, tag: str) -> str:
    return f"{{{NS[prefix]}}}{tag}"


# -- safe parsing -------------------------------------------------------------------

MAX_XML_DEPTH = 64  # elements inside elements; an SSD nests about ten deep
MAX_FILE_BYTES = 64 << 20  # an .ssd, .ssv or .ssm file (64 MiB; the riser's are kilobytes)
MAX_ARCHIVE_BYTES = 1 << 30  # total uncompressed size of an .ssp or FMU archive (1 GiB)
_REFUSED = "declarations are not allowed (entity expansion is refused)"
_TOO_DEEP = (f"XML elements nest deeper than {MAX_XML_DEPTH} levels (the limit for SSP "
             f"files)")

# libxml2's reasons for the faults an SSP file most often has, in the words this reader
# has always used for them (the error's own text for any other)
REASONS = {
    etree.ErrorTypes.ERR_TAG_NAME_MISMATCH: "mismatched tag",
    etree.ErrorTypes.ERR_TAG_NOT_FINISHED: "no element found",
    etree.ErrorTypes.ERR_DOCUMENT_EMPTY: "no element found",
    etree.ErrorTypes.ERR_DOCUMENT_END: "junk after document element",
    etree.ErrorTypes.ERR_ATTRIBUTE_REDEFINED: "duplicate attribute",
    etree.ErrorTypes.ERR_UNDECLARED_ENTITY: "undefined entity",
    etree.ErrorTypes.NS_ERR_UNDEFINED_NAMESPACE: "unbound prefix",
    etree.ErrorTypes.ERR_GT_REQUIRED: "unclosed token",
    etree.ErrorTypes.ERR_INVALID_CHAR: "not well-formed (invalid token)",
    etree.ErrorTypes.ERR_INVALID_ENCODING: "not well-formed (invalid token)",
}
_AT = re.compile(r",? line \d+, column \d+$")  # the position libxml2 appends to a message


def _parser() -> etree.XMLParser:
    """A hardened parser: no entity substitution, no DTD loading, no network, no
    libxml2 size limits lifted; comments and processing instructions are dropped, so
    an element's children are elements only."""
    return etree.XMLParser(resolve_entities=False, load_dtd=False, no_network=True,
                           dtd_validation=False, huge_tree=False, remove_comments=True,
                           remove_pis=True)


def _refuse_declarations(data: bytes, origin: str) -> None:
    """Refuse DOCTYPE and ENTITY declarations in the bytes, before the parser sees them:
    every encoding that writes ASCII as ASCII (UTF-8, Latin-1, ...), in any letter case,
    also where the parser would stop at malformed text first."""
    upper = data.upper()
    for word in (b"<!DOCTYPE", b"<!ENTITY"):
        if word in upper:
            raise UserError(f"{origin}: XML {word[2:].decode()} {_REFUSED}")



def _depth(root: Element) -> int:
    """How many elements deep the tree under ``root`` nests (``root`` alone: 1)."""
    deepest, stack = 0, [(root, 1)]
    while stack:
        element, level = stack.pop()
        deepest = max(deepest, level)
        stack.extend((child, level + 1) for child in element)
    return deepest


def _malformed(error: etree.XMLSyntaxError, origin: str) -> UserError:
    """The one-line message of a parse error: the place and the reason."""
    code = error.code
    if code == etree.ErrorTypes.ERR_UNSUPPORTED_ENCODING:
        name = _AT.sub("", error.msg).rpartition(": ")[2]
        try:
            codecs.lookup(name)
        except LookupError:  # no such encoding at all
            return UserError(f"{origin}: malformed XML: unknown encoding: {name}")
        # a name Python reads (u8) but libxml2 does not: libxml2's own words
        return UserError(f"{origin}: malformed XML: {one_line(error)}")
    if code == etree.ErrorTypes.ERR_RESOURCE_LIMIT and "depth" in error.msg:
        return UserError(f"{origin}: {_TOO_DEEP}")  # libxml2 stops at 256 levels
    line, column = error.position
    reason = REASONS.get(code) or _AT.sub("", one_line(error.msg)) or "syntax error"
    return UserError(f"{origin}: malformed XML at line {line}, column {column}: {reason}")



def parse_xml(data: bytes, origin: str) -> Element:
    """Parse ``data`` once, safely, with lxml: the root element of its tree, the tree
    the schema validation and the data model then read. ``origin`` names it in errors.

    DOCTYPE and ENTITY declarations are refused (in the bytes before the parse, and, for
    encodings such as UTF-16, from the parsed document's DOCTYPE, its entities never
    substituted), and so is nesting deeper than MAX_XML_DEPTH."""
    _refuse_declarations(data, origin)
    try:
        root = etree.fromstring(data, _parser())
    except etree.XMLSyntaxError as error:
        raise _malformed(error, origin) from None
    except ValueError as error:  # text lxml refuses before parsing it
        raise UserError(f"{origin}: malformed XML: {_short(error)}") from None
    if root.getroottree().docinfo.doctype:
        raise UserError(f"{origin}: XML DOCTYPE {_REFUSED}")
    if _depth(root) > MAX_XML_DEPTH:
        raise UserError(f"{origin}: {_TOO_DEEP}")
    return root


def _short(error: BaseException) -> str:
    return one_line(error) or type(error).__name__


SCHEMAS = Path(fmpy.__file__).resolve().parent / "ssp" / "schema"  # fmpy's SSP 1.0 schemas
SCHEMAS_2 = Path(__file__).resolve().parent / "schema" / "2.0"  # the SSP 2.0 schemas
SCHEMA_FOLDERS = {"1.0": SCHEMAS, "2.0": SCHEMAS_2}
_VERSION_1 = re.compile(r"1[.][0-9]+(-.*)?")  # the versions the SSP 1.0 schemas accept
_SCHEMA_LOCK = threading.Lock()  # an lxml schema validates one tree at a time


def ssp_version(element: Element, origin: str) -> str:
    """The SSP version whose schemas ``element`` (an ssd:SystemStructureDescription,
    ssv:ParameterSet or ssm:ParameterMapping) is read with: "1.0" for ``1.x`` (and for
    no version at all, which the 1.0 schema then names), "2.0" for ``2.0``; any other
    version is refused by name."""
    text = element.get("version")
    if text is None or _VERSION_1.fullmatch(text):
        return "1.0"
    if text == "2.0":
        return "2.0"
    tag = element.tag.rpartition("}")[2]
    raise UserError(f"{origin}: SSP version {text!r} (the version of {tag}) is not "
                    f"supported; this reader reads SSP 1.0 and 2.0 files")


@functools.lru_cache(maxsize=None)
def _schema(version: str, name: str) -> etree.XMLSchema:
    """One of the SSP schemas of ``version``, read once per process."""
    return etree.XMLSchema(etree.parse(str(SCHEMA_FOLDERS[version] / name)))


def _validate(element: Element, schema: str, origin: str) -> str:
    """Validate ``element`` (the root of a parsed file, or an element inside one, with
    the lines of that file) against the SSP schema ``schema`` of its version; the first
    problem becomes the message, with a count of the others. Returns the version."""
    version = ssp_version(element, origin)
    with _SCHEMA_LOCK:
        checker = _schema(version, schema)
        if checker.validate(element):
            return version
        lines = [f"{entry.level_name} (line {entry.line}, column {entry.column}): "
                 f"{entry.message}" for entry in checker.error_log]
    first = lines[0]
    for prefix in ("ssd", "ssv", "ssc", "ssm"):
        first = first.replace("{%s}" % NS[prefix], f"{prefix}:")
    more = f" (and {len(lines) - 1} more)" if len(lines) > 1 else ""
    which = "SSP schema" if version == "1.0" else f"SSP {version} schema"
    raise UserError(f"{origin}: not valid against the {which} {schema}: {first}{more}")


def _read_bytes(path: Path, what: str) -> bytes:
    try:
        return read_bytes(path, what, MAX_FILE_BYTES)
    except UserError as error:  # a file of an archive named as its entry
        raise UserError(in_message(str(error), path)) from None


# -- parameter sets -----------------------------------------------------------------

def _xs_boolean(text: str) -> bool:
    """An xs:boolean the schema has already accepted: true or 1, false or 0, with the
    white space around it collapsed as the schema does."""
    return text.strip() in ("true", "1")


# the typed value elements of an .ssv (SSP 2.0 adds Float64, Float32 and Int8 .. UInt64),
# each read as the SSP 1.0 type of its family (which the variable's type is checked
# against); its own type's range applies to the value
SSV_KINDS = {"Real": "Real", "Float64": "Real", "Float32": "Real", "Integer": "Integer",
             **{t: "Integer" for t in RANGES if t not in ("Integer", "Enumeration")},
             "Boolean": "Boolean", "String": "String"}


def _number(kind: str, text: str | None, name: str, origin: str):
    """The value of an ssv value element of type ``kind``, read by the one parser
    (:mod:`ssp.description.values`): a Real must be finite, an Int8 .. UInt64 within
    its range."""
    if kind not in SSV_KINDS:
        raise UserError(f"{origin}: parameter '{name}': type {kind} is not supported "
                        f"(Real, Integer, Boolean, String, Enumeration; of SSP 2.0 also "
                        f"Float64, Float32, Int8 .. UInt64)")
    if text is None:
        raise UserError(f"{origin}: parameter '{name}': {text!r} is not a valid "
                        f"{kind} value")
    return convert(text, kind, f"{origin}: parameter '{name}'")


def _parameter_set(element: Element, origin: str, source: str | None) -> ParameterSet:
    units = _read_units(element.findall("ssv:Units/ssc:Unit", NS), origin)
    params, undefined = [], {}
    for p in element.findall("ssv:Parameters/ssv:Parameter", NS):
        name = p.get("name")
        where = f"{origin}: parameter '{name}'"
        value_element = next(iter(p), None)
        if value_element is None:
            raise UserError(f"{origin}: parameter '{name}' has no value")
        kind = value_element.tag.rpartition("}")[2]
        if p.find("ssc:Dimension", NS) is not None:
            raise UserError(f"{where}: array parameters (ssc:Dimension, SSP 2.0) are not "
                            f"supported")
        if value_element.find("ssv:Value", NS) is not None:
            raise UserError(f"{where}: array values (ssv:{kind}/ssv:Value, SSP 2.0) are "
                            f"not supported")
        if kind == "Enumeration":
            # an ssv:Enumeration value is the item name; set by name is not known to
            # FMI: refuse rather than guess the item's value
            raise UserError(f"{origin}: parameter '{name}': Enumeration parameter values "
                            f"(item names) are not supported; give the item's value as "
                            f"an ssv:Integer")
        value = _number(kind, value_element.get("value"), name, origin)
        _annotations(p, origin)
        # the unit of a Real, Float64 or Float32 value: the value is converted into
        # its variable's unit when it is set
        unit_name = value_element.get("unit")
        unit = units.get(unit_name) if unit_name else None
        if unit_name and unit is None:
            undefined.setdefault(unit_name, []).append(name)
        params.append(Parameter(name, SSV_KINDS[kind], value, unit))
    if undefined:
        # the standard says a value's unit must be defined in the set's ssv:Units; one
        # that is not converts nothing
        count = sum(len(names) for names in undefined.values())
        _note(f"{origin}: unit{'' if len(undefined) == 1 else 's'} {_listed(list(undefined))} "
              f"of {count} parameter value{'' if count == 1 else 's'} (parameter "
              f"{_listed(sum(undefined.values(), []), 1)}) "
              f"{'is' if len(undefined) == 1 else 'are'} not defined in the parameter "
              f"set's ssv:Units; those values are set as given, without unit conversion")
    _annotations(element, origin)
    return ParameterSet(element.get("name", ""), tuple(params), origin, source)


def read_ssv(path: Path | str) -> ParameterSet:
    """Read and validate one .ssv file."""
    path = Path(path)
    origin = shown(path)
    data = _read_bytes(path, "parameter set")
    root = parse_xml(data, origin)
    if root.tag != _q("ssv", "ParameterSet"):
        raise UserError(f"{origin}: not an SSP parameter set (root element "
                        f"{root.tag.rpartition('}')[2]!r}, expected ssv:ParameterSet)")
    if _validate(root, SSV_SCHEMA, origin) == "2.0":
        _skip_information(root, origin)
    return _parameter_set(root, origin, str(path))


def _bindings(parent: Element, base: Path, origin: str) -> list[ParameterSet]:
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


def _transformation(parent: Element, origin: str):
    """The ssc transformation element under ``parent`` as a model object, or None; its
    factor and offset finite numbers, its map entries values of their type."""
    for tag in ("LinearTransformation", "BooleanMappingTransformation",
                "IntegerMappingTransformation", "EnumerationMappingTransformation"):
        element = parent.find(f"ssc:{tag}", NS)
        if element is None:
            continue
        if tag == "LinearTransformation":
            return LinearTransformation(
                *(number(element.get(name, default), f"{origin}: {tag} {name}")
                  for name, default in (("factor", "1"), ("offset", "0"))))
        kind = tag[: -len("MappingTransformation")]
        entries = []
        value_kind = {"Enumeration": "String"}.get(kind, kind)  # items map by name
        for entry in element.findall("ssc:MapEntry", NS):
            pair = tuple(convert(entry.get(end), value_kind,
                                 f"{origin}: {tag} MapEntry {end}")
                         for end in ("source", "target"))
            if any(pair[0] == e[0] for e in entries):
                raise UserError(f"{origin}: {tag} maps source value "
                                f"{entry.get('source')!r} twice")
            entries.append(pair)
        return MappingTransformation(kind, tuple(entries))
    return None


def _parameter_mapping(element: Element, base: Path, where: str):
    """{source name: [(target name, transformation, label, suppressUnitConversion)]}
    of an ssd:ParameterMapping (inline or an .ssm file), the targets of each source in
    file order: SSP lets one parameter be mapped onto several names, never several
    parameters onto one name. An entry with an empty source (which the schema allows)
    names no parameter of the set: it maps nothing, and its target keeps the value it
    has (noted)."""
    kind = element.get("type", MAPPING_TYPE)
    if kind != MAPPING_TYPE:
        raise UserError(f"{where}: ParameterMapping type {kind!r} is not supported")
    source = element.get("source")
    if source:
        if element.get("sourceBase", "SSD") != "SSD":
            raise UserError(f"{where}: ParameterMapping sourceBase='component' is not "
                            f"supported")
        path = _local_path(source, base, where)
        label = shown(path)
        data = _read_bytes(path, "parameter mapping")
        root = parse_xml(data, label)
        if root.tag != _q("ssm", "ParameterMapping"):
            raise UserError(f"{label}: not an SSP parameter mapping (root element "
                            f"{root.tag.rpartition('}')[2]!r}, expected ssm:ParameterMapping)")
        if _validate(root, SSM_SCHEMA, label) == "2.0":
            _skip_information(root, label)
    else:
        root = element.find("ssm:ParameterMapping", NS)
        if root is None:
            raise UserError(f"{where}: ParameterMapping has neither a source nor an inline "
                            f"ssm:ParameterMapping")
        label = f"{where} (inline parameter mapping)"
        _validate(root, SSM_SCHEMA, label)
    _annotations(root, label)
    entries: dict[str, list] = {}
    targets: dict[str, str] = {}  # target: the source mapped onto it
    empty = []
    for entry in root.findall("ssm:MappingEntry", NS):
        name, target = entry.get("source"), entry.get("target")
        _annotations(entry, label)
        if name == "":
            empty.append(target)
            continue
        if target in targets:
            raise UserError(f"{label}: '{target}' is the target of two mapping entries "
                            f"(sources '{targets[target]}' and '{name}'); a name takes one "
                            f"parameter")
        targets[target] = name
        entries.setdefault(name, []).append(
            (target, _transformation(entry, label), label,
             _xs_boolean(entry.get("suppressUnitConversion", "false"))))
    if len(empty) == 1:
        _note(f"{label}: 1 mapping entry with an empty source maps no parameter (target "
              f"'{empty[0]}' keeps its value)")
    elif empty:
        _note(f"{label}: {len(empty)} mapping entries with an empty source map no "
              f"parameter (targets {_listed(empty)} keep their values)")
    return entries


def _listed(names: list[str], most: int = 3) -> str:
    shown_names = ", ".join(f"'{n}'" for n in names[:most])
    return shown_names + (f" and {len(names) - most} more" if len(names) > most else "")


def _mapped(pset: ParameterSet, entries: dict) -> ParameterSet:
    """``pset`` with the names and values its mapping gives: each mapped parameter
    under every name it is mapped onto, in the set's order. A parameter no entry maps
    is not applied (SSP, ParameterMapping), with a note."""
    present = {p.name for p in pset.parameters}
    for name, targets in entries.items():
        if name not in present:
            raise UserError(f"{targets[0][2]}: mapping entry source '{name}' is not a "
                            f"parameter of {pset.origin}")
    params, unmapped = [], []
    for p in pset.parameters:
        if p.name not in entries:
            unmapped.append(p.name)
            continue
        for target, transformation, label, suppress in entries[p.name]:
            params.append(_mapped_one(p, target, transformation, suppress,
                                      f"{label}: mapping of '{p.name}' to '{target}'"))
    if unmapped:
        _note(f"{pset.origin}: {len(unmapped)} parameter{'' if len(unmapped) == 1 else 's'} "
              f"no mapping entry maps {'is' if len(unmapped) == 1 else 'are'} not applied "
              f"({_listed(unmapped)})")
    return ParameterSet(pset.name, tuple(params), pset.origin, pset.source)


def _mapped_one(p: Parameter, target: str, transformation, suppress: bool,
                where: str) -> Parameter:
    """The parameter ``p`` mapped onto ``target``: its value transformed; its unit kept
    (to convert it into the target's unit when it is set), or dropped when the entry
    suppresses unit conversion."""
    value, kind = p.value, p.kind
    unit = None if suppress else p.unit
    if isinstance(transformation, LinearTransformation):
        if kind != "Real":
            raise UserError(f"{where}: LinearTransformation needs a Real value, "
                            f"not {kind}")
        if unit is not None:
            # SSP: the transformation applies after the conversion into the target's
            # unit, which the variable's FMU gives only when the value is set
            raise UserError(f"{where}: a LinearTransformation of a value with a unit "
                            f"('{unit.name}') is not supported; give "
                            f"suppressUnitConversion=\"true\" or the value without unit")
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
    return Parameter(target, kind, value, unit)


# -- sources ------------------------------------------------------------------------

def _local_path(uri: str, base: Path, where: str) -> Path:
    check_uri(uri, where)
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
    """A note (a log record at INFO) about something the standard lets a tool skip."""
    LOG.info("%s", text)


def _annotations(parent: Element, origin: str, known: str | None = None) -> list:
    """The ssc:Annotation elements under ``parent`` of the type ``known``; every other
    annotation is skipped with a note (SSP lets a tool ignore annotations it does not
    know), except OSP's, refused (libcosim would act on them), and OMSimulator's on the
    SystemStructureDescription, its System and DefaultExperiment, which
    :func:`_experiment` reads."""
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
            elif kind == OMS_ANNOTATION and _experiment_place(parent):
                continue  # read by _experiment
            else:
                _note(f"{origin}: annotation of type '{kind}' on "
                      f"{parent.tag.rpartition('}')[2]} '{parent.get('name', '')}' is not "
                      f"known and is skipped")
    return kept


def _experiment_place(element: Element) -> bool:
    """True for the SystemStructureDescription, its System and its DefaultExperiment:
    the elements whose OMSimulator annotations :func:`_experiment` reads."""
    above = element.getparent()
    if element.tag == _q("ssd", "SystemStructureDescription"):
        return above is None
    return (element.tag in (_q("ssd", "System"), _q("ssd", "DefaultExperiment"))
            and above is not None and above.getparent() is None
            and above.tag == _q("ssd", "SystemStructureDescription"))


def _local(element: Element) -> str:
    return element.tag.rpartition("}")[2]


def _oms_step(root: Element, origin: str) -> tuple[float, str] | None:
    """The step size OMSimulator's annotations (type ``org.openmodelica``) give its
    fixed-step master (``oms:FixedStepMaster stepSize``) and where, or None. What they
    set that the master does not act on is refused by name (another master or solver);
    the result-file settings and the tolerances (of model-exchange solvers, which the
    master does not run) are skipped with a note."""
    places = [root, root.find("ssd:System", NS), root.find("ssd:DefaultExperiment", NS)]
    found = None
    for parent in places:
        if parent is None:
            continue
        label = f"{_local(parent)} '{parent.get('name', '')}'"
        where = f"{origin}: OMSimulator annotation on {label}"
        for group in (parent.find("ssd:Annotations", NS), parent.find("ssc:Annotations", NS)):
            for annotation in group if group is not None else ():
                if annotation.get("type") != OMS_ANNOTATION:
                    continue
                for top in annotation:
                    if _local(top) != "Annotations":
                        raise UserError(f"{where}: oms:{_local(top)} is not supported "
                                        f"(only oms:Annotations/oms:SimulationInformation)")
                    for info in top:
                        if _local(info) != "SimulationInformation":
                            raise UserError(f"{where}: oms:{_local(info)} is not supported "
                                            f"(only oms:SimulationInformation)")
                        if info.attrib:
                            _note(f"{where}: oms:SimulationInformation "
                                  f"{', '.join(sorted(info.attrib))} (result-file settings) "
                                  f"skipped: the master records every step")
                        for master in info:
                            step = _oms_master(master, where)
                            if step is not None:
                                found = (step, label)
    return found


def _oms_master(master: Element, where: str) -> float | None:
    """The stepSize of an oms:FixedStepMaster; any other master or solver refused."""
    if _local(master) != "FixedStepMaster":
        raise UserError(f"{where}: oms:{_local(master)} is not supported (only "
                        f"oms:FixedStepMaster, whose stepSize the master uses)")
    others = sorted(set(master.attrib) - {"description", "stepSize"})
    if others:
        _note(f"{where}: oms:FixedStepMaster {', '.join(others)} skipped (the tolerance "
              f"of model exchange FMUs' integrator is a setting of the run: "
              f"relative_tolerance)")
    if master.get("stepSize") is None:
        return None
    return number(master.get("stepSize"), f"{where}: oms:FixedStepMaster stepSize")


def _experiment(root: Element, origin: str) -> DefaultExperiment:
    """ssd:DefaultExperiment: its start and stop time, and the step size of
    osp:FixedStepAlgorithm (OSP's annotation) or, where that gives none, of
    OMSimulator's oms:FixedStepMaster (with a note)."""
    element = root.find("ssd:DefaultExperiment", NS)
    oms = _oms_step(root, origin)
    start, stop, step = 0.0, None, None
    if element is not None:
        start = number(element.get("startTime", "0"),
                       f"{origin}: DefaultExperiment startTime")
        stop = element.get("stopTime")
        step = _osp_step(element, origin)
        if stop is not None:
            stop = number(stop, f"{origin}: DefaultExperiment stopTime")
    if step is None and oms is not None:
        step, label = oms
        _note(f"{origin}: step size {step!r} s from OMSimulator's oms:FixedStepMaster "
              f"(org.openmodelica annotation on {label}): ssd:DefaultExperiment gives none")
    return DefaultExperiment(start, stop, step)


def _osp_step(element: Element, origin: str) -> float | None:
    """The baseStepSize of osp:FixedStepAlgorithm on DefaultExperiment, or None."""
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
        if fixed.get("baseStepSize") is not None:
            step = number(fixed.get("baseStepSize"),
                          f"{origin}: FixedStepAlgorithm baseStepSize")
    return step


def read_ssd(path: Path | str, fallbacks: tuple[Path, ...] = ()) -> System:
    """Read and validate one .ssd file (and the .ssv files it binds); system connectors
    and nested systems are resolved into the flat system (:mod:`.systems`)."""
    path = Path(path)
    origin = shown(path)
    data = _read_bytes(path, "system description")
    root = parse_xml(data, origin)
    if root.tag != _q("ssd", "SystemStructureDescription"):
        raise UserError(f"{origin}: not an SSP system description (root element "
                        f"{root.tag.rpartition('}')[2]!r}, expected "
                        f"ssd:SystemStructureDescription)")
    if _validate(root, SSD_SCHEMA, origin) == "2.0":
        _refuse_ssp2_parts(root, origin)
    base = path.resolve().parent
    system = root.find("ssd:System", NS)
    _annotations(root, origin)
    level = _level(system, base, tuple(fallbacks), origin, "")
    units = _units(root, origin)
    common = dict(name=system.get("name", root.get("name", "")),
                  experiment=_experiment(root, origin), origin=origin, units=units,
                  enumerations=_enumerations(root, origin))
    if is_flat(level):  # no system connectors, no nested systems
        components = _with_system_bindings(level.elements, level.bindings)
        names = [c.name for c in components]
        return System(components=tuple(components),
                      connections=tuple(_connections(system, names, origin)), **common)
    flat = flatten(level, origin, units)
    for text in flat.notes:
        _note(text)
    return System(components=tuple(flat.components), connections=tuple(flat.connections),
                  values=tuple(flat.values), feeds=tuple(flat.feeds),
                  aliases=tuple(flat.aliases), subsystems=tuple(flat.subsystems), **common)


def _level(system: Element, base: Path, fallbacks: tuple[Path, ...], origin: str,
           path: str) -> Level:
    """One ssd:System: the root (``path`` "") or the nested system ``path``, with the
    systems in it."""
    where = f"{origin}: system '{path or system.get('name', '')}'"
    prefix = f"{path}." if path else ""
    _refuse_system_parts(system, origin, path or None)
    _annotations(system, origin)
    connectors = tuple(_connector(c, where)
                       for c in system.findall("ssd:Connectors/ssd:Connector", NS))
    elements = []
    for item in _components(system, base, fallbacks, origin, prefix):
        if isinstance(item, Component):
            elements.append(item)
        else:
            elements.append(_level(item, base, fallbacks, origin,
                                   prefix + item.get("name")))
    flat = not path and not connectors and all(isinstance(e, Component) for e in elements)
    return Level(system.get("name", ""), where, connectors, elements,
                 [] if flat else _system_connections(system, where),
                 _bindings(system, base, origin))


def _refuse_ssp2_parts(root: Element, origin: str) -> None:
    """Refuse, by name, what SSP 2.0 adds to an .ssd that the master does not implement:
    array connectors (ssc:Dimension), connections of array elements (startIndices,
    endIndices); ssc:MetaData and ssc:Signature, which carry no value the run uses, are
    skipped with a note. (Clock and Binary connectors and the ScheduledExecution
    implementation are refused where connectors and components are read.)"""
    for dimension in root.iter(_q("ssc", "Dimension")):
        connector = next((a for a in dimension.iterancestors(_q("ssd", "Connector"))), None)
        if connector is not None:
            raise UserError(f"{origin}: connector '{connector.get('name')}': array "
                            f"connectors (ssc:Dimension, SSP 2.0) are not supported")
    for c in root.iter(_q("ssd", "Connection")):
        for name in ("startIndices", "endIndices"):
            if c.get(name) is not None:
                raise UserError(f"{origin}: connection {c.get('startElement', '')}."
                                f"{c.get('startConnector')} -> {c.get('endElement', '')}."
                                f"{c.get('endConnector')}: {name} (connections of array "
                                f"elements, SSP 2.0) are not supported")
    _skip_information(root, origin)


def _skip_information(root: Element, origin: str) -> None:
    """Note the SSP 2.0 ssc:MetaData and ssc:Signature elements of a file: skipped (they
    describe the file and its parts; no value of the run comes from them)."""
    for tag in ("MetaData", "Signature"):
        count = sum(1 for _ in root.iter(_q("ssc", tag)))
        if count:
            _note(f"{origin}: {count} ssc:{tag} element{'' if count == 1 else 's'} "
                  f"skipped (information the run does not use)")


def _system_connections(system: Element, where: str) -> list[Connection]:
    """The connections of a system with connectors or nested systems, as written (the
    names are checked when the tree is resolved)."""
    return [_connection(c, where)
            for c in system.findall("ssd:Connections/ssd:Connection", NS)]


def _connection(c: Element, where: str) -> Connection:
    """One ssd:Connection as written (``where`` starts its messages)."""
    connection = Connection(c.get("startElement", ""), c.get("startConnector"),
                            c.get("endElement", ""), c.get("endConnector"),
                            _transformation(c, where),
                            _xs_boolean(c.get("suppressUnitConversion", "false")))
    _annotations(c, f"{where}: connection {connection}")
    return connection


def _refuse_system_parts(system: Element, origin: str, path: str | None = None) -> None:
    """Refuse, by name, the parts of an ssd:System the master does not implement."""
    name = path if path is not None else system.get("name", "")
    if system.find("ssd:SignalDictionaries", NS) is not None:
        raise UserError(f"{origin}: system '{name}': signal dictionaries "
                        f"(ssd:SignalDictionaries) are not supported")


def _units(root: Element, origin: str) -> dict[str, Unit]:
    return _read_units(root.findall("ssd:Units/ssc:Unit", NS), origin)


def _read_units(elements: list, origin: str) -> dict[str, Unit]:
    """The ssc:Unit elements of an ssd:Units or ssv:Units, by name."""
    units = {}
    for u in elements:
        base = u.find("ssc:BaseUnit", NS)
        attrs = base.attrib if base is not None else {}
        try:
            unit = Unit(u.get("name"), tuple(int(attrs.get(n, "0")) for n in BASE_NAMES),
                        float(attrs.get("factor", "1")), float(attrs.get("offset", "0")))
        except ValueError:
            raise UserError(f"{origin}: unit '{u.get('name')}': malformed BaseUnit") from None
        checked_unit(unit, origin)
        if unit.name in units:
            raise UserError(f"{origin}: unit '{unit.name}' is defined twice")
        _annotations(u, origin)
        units[unit.name] = unit
    return units


def _enumerations(root: Element, origin: str) -> dict[str, dict[str, int]]:
    enums = {}
    for e in root.findall("ssd:Enumerations/ssc:Enumeration", NS):
        enums[e.get("name")] = {i.get("name"): int(i.get("value"))
                                for i in e.findall("ssc:Item", NS)}
        _annotations(e, origin)
    return enums


# SSP 2.0's connector types, declared as the SSP 1.0 type of their family (the variable's
# own type is the FMU's)
SSC_FAMILY_TYPES = {"Float64": "Real", "Float32": "Real",
                    **{t: "Integer" for t in RANGES if t not in ("Integer", "Enumeration")}}


def _connector(c: Element, where: str) -> Connector:
    kinds = [child for child in c if child.tag.startswith("{%s}" % NS["ssc"])
             and child.tag != _q("ssc", "Annotations")]
    type_name = kinds[0].tag.rpartition("}")[2] if kinds else None
    if type_name == "Clock":
        raise UserError(f"{where}: connector '{c.get('name')}' is of type Clock; "
                        f"Clock connectors are not supported")
    type_name = SSC_FAMILY_TYPES.get(type_name, type_name)  # SSP 2.0's Float64, Int8, ...
    unit = kinds[0].get("unit") if type_name == "Real" else None
    enumeration = kinds[0].get("name") if type_name == "Enumeration" else None
    _annotations(c, where)
    return Connector(c.get("name"), c.get("kind"), type_name, unit, enumeration)


def _components(system: Element, base: Path, fallbacks: tuple[Path, ...],
                origin: str, prefix: str = "") -> list:
    """The FMU components of ``system`` and its nested ssd:System elements (as they
    are), in .ssd order; anything else is refused."""
    components = []
    elements = system.find("ssd:Elements", NS)
    for element in elements if elements is not None else ():
        tag = element.tag.rpartition("}")[2]
        name = element.get("name")
        if tag == "System":
            components.append(element)
            continue
        if tag != "Component":
            raise UserError(f"{origin}: element '{name}' is a {tag}; only FMU components "
                            f"are supported")
        kind = element.get("type", FMU_TYPE)
        if kind != FMU_TYPE:
            raise UserError(f"{origin}: component '{name}' has type {kind!r}; only FMUs "
                            f"({FMU_TYPE}) are supported")
        implementation = _implementation(element, f"{origin}: component '{prefix}{name}'")
        where = f"{origin}: component '{prefix}{name}'"
        source = element.get("source")
        connectors = tuple(_connector(c, where)
                           for c in element.findall("ssd:Connectors/ssd:Connector", NS))
        _annotations(element, where)
        components.append(Component(
            name=name, source=resolve_source(source, base, fallbacks, where),
            source_text=source, connectors=connectors,
            bindings=tuple(_bindings(element, base, origin)),
            implementation=implementation))
    names = [c.get("name") if isinstance(c, Element) else c.name for c in components]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        inside = f" in system '{prefix[:-1]}'" if prefix else ""
        raise UserError(f"{origin}: element name '{duplicates[0]}' is used twice{inside}"
                        if len(names) != len([c for c in components
                                              if isinstance(c, Component)])
                        else f"{origin}: component name '{duplicates[0]}' is used "
                             f"twice{inside}")
    return components


IMPLEMENTATIONS = ("any", "CoSimulation", "ModelExchange")


def _implementation(element: Element, where: str) -> str | None:
    """The implementation attribute of an ssd:Component: "CoSimulation" or
    "ModelExchange", None for "any" or no attribute (the FMU's offer decides)."""
    value = element.get("implementation", "any")
    if value not in IMPLEMENTATIONS:
        raise UserError(f"{where}: implementation {value!r} is not supported (choose "
                        f"{', '.join(IMPLEMENTATIONS)})")
    return None if value == "any" else value


def _with_system_bindings(components: list[Component], system_sets: list[ParameterSet]
                          ) -> list[Component]:
    """System-level bindings use hierarchical names (component.variable, split after
    the longest component name) and win over component-level ones (SSP 1.0,
    ParameterBinding): each component gets the part of every set that names it, after
    its own bindings."""
    if not system_sets:
        return components
    names = [c.name for c in components]
    extra: dict[str, list[ParameterSet]] = {n: [] for n in names}
    for pset in system_sets:
        split = [split_name(p.name, names, pset.origin) for p in pset.parameters]
        for p, (comp, _) in zip(pset.parameters, split):
            if not comp:
                raise UserError(f"{pset.origin}: system-level parameter '{p.name}' does "
                                f"not name a component (component.variable); components: "
                                f"{', '.join(names)}")
        for comp in names:
            picked = tuple(replace(p, name=var)
                           for p, (owner, var) in zip(pset.parameters, split) if owner == comp)
            if picked:
                extra[comp].append(ParameterSet(pset.name, picked, pset.origin, pset.source))
    return [replace(c, bindings=c.bindings + tuple(extra[c.name])) for c in components]


def _connections(system: Element, names: list[str], origin: str) -> list[Connection]:
    connections = []
    for c in system.findall("ssd:Connections/ssd:Connection", NS):
        connection = _connection(c, origin)
        for element, name in ((connection.start_element, connection.start_connector),
                              (connection.end_element, connection.end_connector)):
            if element == "":  # this system declares no connectors
                raise UserError(f"{origin}: connection {connection}: system "
                                f"'{system.get('name', '')}' has no connector '{name}'")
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
    """Extract an .ssp archive into a private temporary folder; return the .ssd path.
    Messages about its files name them ``archive.ssp!entry`` (the archive as given)."""
    path = Path(path)
    origin = str(path)
    if not path.exists():
        raise UserError(f"{origin}: system archive not found")
    check_regular(path, "system archive", MAX_ARCHIVE_BYTES)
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
        register(folder, origin)  # messages name its files archive.ssp!entry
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

