"""System connectors and nested systems, resolved into the flat :class:`System` the
engine runs.

:mod:`ssp.description.ssd` reads each ``ssd:System`` into a :class:`Level` (its
connectors, elements, connections and system-level parameter sets); :func:`flatten`
turns the tree into

- components with hierarchical names: ``comp`` in the root system, ``sub.comp`` in
  the nested system ``sub`` (the root system's own name is not a prefix);
- connections between components only: a path through connectors of nested systems
  becomes one connection, its transformations composed;
- :class:`SystemValue` s: the connectors that hold a value of their own (root inputs,
  parameters and inouts; connectors of nested systems nothing outside feeds), with the
  value the bindings give them, and :class:`Feed` s from them to component variables,
  which the engine sets at initialisation;
- :class:`OutputAlias` es: root outputs and calculated parameters, recorded under
  their own names.

Bindings (SSP 1.0, ParameterBinding): a system's parameter sets name variables by
their hierarchical names relative to that system (``comp.var``, ``sub.comp.var``,
``sub.F`` for the connector F of ``sub``, ``F`` for its own connector F). A name that
several elements give (``B.C`` a component and ``B`` a system holding ``C``) applies to
all of them, as the standard asks. Bindings of an outer system apply after those of
inner ones and of components, so the outer ones win, as the standard says.

A connection from a system connector to a component variable sets it after every
binding, as OMSimulator does: the connected value wins over a binding of the same
variable.
"""
from __future__ import annotations

from dataclasses import field, replace

from ..errors import UserError
from ..records import record
from .model import (Component, Connection, Connector, Feed, LinearTransformation,
                    MappingTransformation, OutputAlias, Parameter, ParameterSet,
                    SystemValue, Unit)
from .units import conversion, resolve
from .values import convert

SOURCE_KINDS = {"output", "calculatedParameter", "constant", "local"}  # of an element
SINK_KINDS = {"input", "parameter", "structuralParameter"}  # of an element
VALUE_KINDS = {"input", "parameter", "inout", "structuralParameter"}  # of a system
TYPES = {"Enumeration": "Integer"}  # the type a connector's value is read as, if not its own


@record
class Level:
    """One ``ssd:System`` as read: ``elements`` are Components and Levels in .ssd
    order; ``connections`` name the system's own connectors with an empty element."""

    name: str
    where: str  # "file: system 'name'" for messages
    connectors: tuple[Connector, ...] = ()
    elements: list = field(default_factory=list)
    connections: list[Connection] = field(default_factory=list)
    bindings: list[ParameterSet] = field(default_factory=list)


@record
class Flat:
    components: list[Component]
    connections: list[Connection]
    values: list[SystemValue]
    feeds: list[Feed]
    aliases: list[OutputAlias]
    subsystems: list[str]
    notes: list[str]


def split_name(full: str, owners, where: str) -> tuple[str, str]:
    """``owner.rest`` split after the longest of ``owners`` (component or nested system
    names) that ``full`` starts with; a name without such an owner is ``("", full)``
    (a connector of the root system)."""
    for owner in sorted(owners, key=len, reverse=True):
        if full.startswith(owner + ".") and len(full) > len(owner) + 1:
            return owner, full[len(owner) + 1:]
    return "", full


def is_flat(level: Level) -> bool:
    """True for a system without connectors of its own and without nested systems."""
    return not level.connectors and all(isinstance(e, Component) for e in level.elements)


# -- the tree ------------------------------------------------------------------------

@record
class _Tree:
    """The resolved names of a tree: components and connectors by hierarchical name."""

    components: dict[str, Component] = field(default_factory=dict)  # qualified, .ssd order
    connectors: dict[str, Connector] = field(default_factory=dict)  # "sub.F", "F"
    systems: dict[str, Level] = field(default_factory=dict)  # "sub": its level
    owner: dict[str, str] = field(default_factory=dict)  # connector: system path


def _walk(level: Level, prefix: str, tree: _Tree, origin: str) -> None:
    names = [e.name for e in level.elements]
    duplicates = sorted({n for n in names if names.count(n) > 1})
    if duplicates:
        kind = "component" if not prefix else "element"
        raise UserError(f"{origin}: {kind} name '{duplicates[0]}' is used twice"
                        + (f" in system '{level.name}'" if prefix else ""))
    connector_names = [c.name for c in level.connectors]
    for name in connector_names:
        if connector_names.count(name) > 1:
            raise UserError(f"{level.where}: connector '{name}' is declared twice")
    for c in level.connectors:
        tree.connectors[prefix + c.name] = c
        tree.owner[prefix + c.name] = prefix[:-1]
    for element in level.elements:
        if isinstance(element, Component):
            name = prefix + element.name
            tree.components[name] = element
        else:
            tree.systems[prefix + element.name] = element
            _walk(element, prefix + element.name + ".", tree, origin)


# -- bindings ------------------------------------------------------------------------

def _bind(level: Level, prefix: str, tree: _Tree, extra: dict[str, list[ParameterSet]],
          values: dict[str, tuple[Parameter, str]]) -> None:
    """The parameter sets of ``level`` and of the levels inside it, innermost first:
    each component's part of a set goes to ``extra``; connector values to ``values``
    (later ones win)."""
    for element in level.elements:
        if isinstance(element, Level):
            _bind(element, prefix + element.name + ".", tree, extra, values)
    inner_components = [q for q in tree.components if q.startswith(prefix)]
    inner_connectors = [q for q in tree.connectors if q.startswith(prefix)]
    for pset in level.bindings:
        picked: dict[str, list[Parameter]] = {}
        for p in pset.parameters:
            full = prefix + p.name
            found = False
            if full in inner_connectors:
                values[full] = (p, pset.origin)
                found = True
            for q in inner_components:
                if full.startswith(q + ".") and len(full) > len(q) + 1:
                    picked.setdefault(q, []).append(
                        Parameter(full[len(q) + 1:], p.kind, p.value))
                    found = True
            if not found:
                if not prefix and not tree.connectors and not tree.systems:
                    names = ", ".join(tree.components)
                    raise UserError(f"{pset.origin}: system-level parameter '{p.name}' "
                                    f"does not name a component (component.variable); "
                                    f"components: {names}")
                raise UserError(f"{pset.origin}: system-level parameter '{p.name}' of "
                                f"system '{level.name}' names no component variable and no "
                                f"system connector (names relative to the system: "
                                f"component.variable, subsystem.connector, connector)")
        for q in inner_components:
            if q in picked:
                extra.setdefault(q, []).append(
                    ParameterSet(pset.name, tuple(picked[q]), pset.origin, pset.source))


# -- connections ---------------------------------------------------------------------

@record
class _Edge:
    src: tuple  # ("var", component, variable) or ("conn", hierarchical connector name)
    dst: tuple
    connection: Connection
    where: str  # "file: system 'x': connection a.y -> .u"


def _node(level: Level, prefix: str, element: str, connector: str, tree: _Tree,
          where: str) -> tuple:
    if element == "":
        name = prefix + connector
        if name not in tree.connectors or tree.owner[name] != prefix[:-1]:
            raise UserError(f"{where}: system '{level.name}' has no connector "
                            f"'{connector}'")
        return ("conn", name)
    names = [e.name for e in level.elements]
    if element not in names:  # an element of this system, not one inside a nested one
        raise UserError(f"{where}: unknown component '{element}' (components: "
                        f"{', '.join(names)})")
    full = prefix + element
    if full in tree.components:
        return ("var", full, connector)
    if full in tree.systems:
        name = full + "." + connector
        if name not in tree.connectors:
            raise UserError(f"{where}: nested system '{element}' has no connector "
                            f"'{connector}'")
        return ("conn", name)
    raise UserError(f"{where}: unknown component '{element}' (components: "
                    f"{', '.join(names)})")


def _role(node: tuple, inside: bool, tree: _Tree) -> str | None:
    """"source" or "sink" of a connector as the connection sees it (None: either)."""
    if node[0] == "var":
        component = tree.components[node[1]]
        kind = next((c.kind for c in component.connectors if c.name == node[2]), None)
        return ("source" if kind in SOURCE_KINDS else "sink" if kind in SINK_KINDS
                else None)
    kind = tree.connectors[node[1]].kind
    if inside:  # the system's own connector, seen from inside
        return ("source" if kind in ("input", "parameter", "structuralParameter")
                else "sink" if kind in ("output", "calculatedParameter") else None)
    return ("source" if kind in SOURCE_KINDS else "sink" if kind in SINK_KINDS else None)


def _edges(level: Level, prefix: str, tree: _Tree, origin: str) -> list[_Edge]:
    edges = []
    for c in level.connections:
        where = f"{level.where}: connection {c}"
        start = _node(level, prefix, c.start_element, c.start_connector, tree, where)
        end = _node(level, prefix, c.end_element, c.end_connector, tree, where)
        if start[0] == end[0] == "var":
            edges.append(_Edge(start, end, c, where))
            continue
        roles = (_role(start, c.start_element == "", tree),
                 _role(end, c.end_element == "", tree))
        if roles[0] == "sink" and roles[1] != "sink" or roles[1] == "source" and \
                roles[0] != "source":
            start, end = end, start  # start and end do not give the direction (SSP)
        elif roles[0] == roles[1] and roles[0] is not None:
            raise UserError(f"{where}: connects two {roles[0]}s ({start[-1]} and "
                            f"{end[-1]}); one end must feed the other")
        edges.append(_Edge(start, end, c, where))
    for element in level.elements:
        if isinstance(element, Level):
            edges += _edges(element, prefix + element.name + ".", tree, origin)
    return edges


def _compose(path: list[_Edge], tree: _Tree, units: dict[str, Unit]):
    """(transformation, suppress) of the edges of ``path`` (source first) as one."""
    transforms = [e.connection.transformation for e in path
                  if e.connection.transformation is not None]
    suppress = any(e.connection.suppress_unit_conversion for e in path)
    if not transforms:
        inner = [e.dst[1] for e in path[:-1]]
        for name in inner:  # a unit on the way must convert to the others
            unit = tree.connectors[name].unit
            for other in inner:
                _convertible(unit, tree.connectors[other].unit, units,
                             f"{path[0].where}: connector '{name}'")
        return None, suppress
    if len(path) == 1:
        return transforms[0], suppress
    for e in path[:-1]:
        unit = tree.connectors[e.dst[1]].unit
        if unit:
            raise UserError(f"{e.where}: cannot compose the transformations of the path "
                            f"{_path_text(path)} with the unit '{unit}' of connector "
                            f"'{e.dst[1]}'")
    if any(isinstance(t, MappingTransformation) for t in transforms):
        if len(transforms) > 1:
            raise UserError(f"{path[0].where}: cannot compose a mapping transformation with "
                            f"other transformations on the path {_path_text(path)}")
        return transforms[0], suppress
    factor, offset = 1.0, 0.0
    for t in transforms:  # source first: t(x) after the ones before
        factor, offset = t.factor * factor, t.factor * offset + t.offset
    return LinearTransformation(factor, offset), suppress


def _convertible(a: str | None, b: str | None, units: dict[str, Unit], where: str):
    """Refuse two declared units that do not convert to each other."""
    if a and b:
        conversion(resolve(a, units, where), resolve(b, units, where), where)


def _path_text(path: list[_Edge]) -> str:
    return " ; ".join(str(e.connection) for e in path)


def flatten(root: Level, origin: str, units: dict[str, Unit]) -> Flat:
    """The flat system of the tree ``root`` (see the module's text)."""
    tree = _Tree()
    _walk(root, "", tree, origin)
    extra: dict[str, list[ParameterSet]] = {}
    bound: dict[str, tuple[Parameter, str]] = {}
    _bind(root, "", tree, extra, bound)
    components = [replace(c, name=q, bindings=c.bindings + tuple(extra.get(q, ())))
                  for q, c in tree.components.items()]
    edges = _edges(root, "", tree, origin)
    inbound: dict[tuple, _Edge] = {}
    for e in edges:
        if e.dst[0] == "conn":
            if e.dst in inbound:
                raise UserError(f"{e.where}: connector '{e.dst[1]}' is fed by more than one "
                                f"connection ({inbound[e.dst].connection} and "
                                f"{e.connection})")
            inbound[e.dst] = e
    notes: list[str] = []

    def back(edge: _Edge) -> list[_Edge]:
        """The path that ends with ``edge``, from its source (a component variable or a
        connector nothing feeds), source first."""
        path, seen = [edge], {edge.dst}
        while path[0].src[0] == "conn" and path[0].src in inbound:
            if path[0].src in seen:
                raise UserError(f"{edge.where}: the connectors on its path form a loop")
            seen.add(path[0].src)
            path.insert(0, inbound[path[0].src])
        return path

    connections, feeds, used = [], [], set()
    for e in edges:
        if e.dst[0] != "var":
            continue
        if e.src[0] == "var":
            c = e.connection
            same = ((c.start_element, c.start_connector, c.end_element, c.end_connector)
                    == (*e.src[1:], *e.dst[1:]))
            connections.append(c if same else _direct(e.src, e.dst, c.transformation,
                                                      c.suppress_unit_conversion))
            continue
        path = back(e)
        transformation, suppress = _compose(path, tree, units)
        source = path[0].src
        if source[0] == "var":
            connections.append(_direct(source, e.dst, transformation, suppress))
        else:
            used.add(source[1])
            feeds.append(Feed(source[1], e.dst[1], e.dst[2], transformation,
                              _path_text(path), suppress))
    values = []
    for name, connector in tree.connectors.items():
        if ("conn", name) in inbound:
            if name in bound:
                notes.append(f"{bound[name][1]}: the value of connector '{name}' is not "
                             f"used: a connection feeds it")
            continue
        on_root = tree.owner[name] == ""
        if connector.kind not in VALUE_KINDS and on_root:
            continue  # a root output nothing feeds
        if connector.kind not in VALUE_KINDS and name not in bound:
            continue
        value, where = None, ""
        if name in bound:
            p, where = bound[name]
            kind = TYPES.get(connector.type or p.kind, connector.type or p.kind)
            value = convert(p.value, kind, f"{where}: parameter '{p.name}' (system "
                            f"connector '{name}')", p.kind)
        values.append(SystemValue(name, connector.kind, connector.type, value, where,
                                  connector.unit))
    aliases = []
    for c in root.connectors:
        if c.kind in VALUE_KINDS and ("conn", c.name) not in inbound:
            continue
        edge = inbound.get(("conn", c.name))
        if edge is None:
            notes.append(f"{root.where}: output connector '{c.name}' is not connected "
                         f"and is not recorded")
            continue
        path = back(edge)
        transformation, _ = _compose(path, tree, units)
        if transformation is not None:
            raise UserError(f"{edge.where}: a transformation on the way to the system "
                            f"output '{c.name}' is not supported (it is recorded as the "
                            f"value of the variable that feeds it)")
        source = path[0].src
        if source[0] == "var":
            aliases.append(OutputAlias(c.name, source[1], source[2]))
        else:
            aliases.append(OutputAlias(c.name, "", source[1]))
    return Flat(components, connections, values, feeds, aliases, list(tree.systems), notes)


def _direct(src: tuple, dst: tuple, transformation, suppress: bool) -> Connection:
    return Connection(src[1], src[2], dst[1], dst[2], transformation, suppress)
