"""Transformations of values on connections and in parameter mappings (SSP 1.0,
``ssc:GTransformationChoice``), checked at load time and turned into functions.

- ``LinearTransformation``: target = factor * source + offset, after any unit
  conversion (SSP 1.0: the source is first converted to the target's unit). Valid for
  a continuous (Real/Float) target, as the standard says and as libcosim applies it.
- ``BooleanMappingTransformation``: a table true/false -> true/false. Both source values
  must have an entry (checked at load time).
- ``IntegerMappingTransformation``: a table int -> int, for Integer and Enumeration
  connectors (by value). Where the source is an enumeration every item must have an
  entry (load time); for a plain Integer source the possible values are not known
  before the run, and a value without an entry stops the run naming the connection.
- ``EnumerationMappingTransformation``: a table of item names, between Enumeration
  connectors: every item of the source's enumeration must have an entry and every
  target must be an item of the target's enumeration (load time).
"""
from __future__ import annotations

from ..errors import UserError
from .model import LinearTransformation, MappingTransformation
from .types import BOOLEAN, ENUMERATION, FLOAT, INTEGER

# the families each transformation may stand between
VALID = {
    "Linear": {FLOAT},
    "Boolean": {BOOLEAN},
    "Integer": {INTEGER, ENUMERATION},
    "Enumeration": {ENUMERATION},
}


def name_of(transformation) -> str:
    if isinstance(transformation, LinearTransformation):
        return "LinearTransformation"
    return f"{transformation.kind}MappingTransformation"


def check(transformation, source_family: str, target_family: str,
          source_items: dict[str, int] | None, target_items: dict[str, int] | None,
          where: str) -> None:
    """Refuse a transformation on connectors it is not valid for, or a mapping that
    leaves a possible source value without an entry."""
    key = "Linear" if isinstance(transformation, LinearTransformation) else transformation.kind
    fams = VALID[key]
    if source_family not in fams or target_family not in fams:
        raise UserError(f"{where}: {name_of(transformation)} is not valid between "
                        f"{source_family} and {target_family} connectors")
    if isinstance(transformation, LinearTransformation):
        return
    table = transformation.table()
    if key == "Boolean":
        for value in (False, True):
            if value not in table:
                raise UserError(f"{where}: BooleanMappingTransformation has no entry for "
                                f"source value {str(value).lower()}")
    elif key == "Integer" and source_items:
        for item, value in source_items.items():
            if value not in table:
                raise UserError(f"{where}: IntegerMappingTransformation has no entry for "
                                f"source value {value} ('{item}')")
    elif key == "Enumeration":
        if source_items is None or target_items is None:
            raise UserError(f"{where}: EnumerationMappingTransformation needs the "
                            f"enumeration items of both connectors")
        for item in source_items:
            if item not in table:
                raise UserError(f"{where}: EnumerationMappingTransformation has no entry "
                                f"for source item '{item}'")
        for source, target in transformation.entries:
            if source not in source_items:
                raise UserError(f"{where}: EnumerationMappingTransformation source "
                                f"'{source}' is not an item of the source enumeration")
            if target not in target_items:
                raise UserError(f"{where}: EnumerationMappingTransformation target "
                                f"'{target}' is not an item of the target enumeration "
                                f"({', '.join(target_items)})")


class UnmappedValueError(Exception):
    """An integer value reached a mapping without an entry for it (at run time)."""

    def __init__(self, value):
        super().__init__(f"no mapping entry for source value {value!r}")
        self.value = value


def function(transformation, unit: tuple[float, float] | None,
             source_items: dict[str, int] | None = None,
             target_items: dict[str, int] | None = None):
    """The function source value -> target value of a connection: the unit
    conversion ``unit`` ((a, b): a x + b) first, then ``transformation``. None when the
    value passes unchanged."""
    steps = []
    if unit is not None:
        a, b = unit
        steps.append(lambda x: a * x + b)
    if isinstance(transformation, LinearTransformation):
        factor, offset = transformation.factor, transformation.offset
        steps.append(lambda x: factor * x + offset)
    elif isinstance(transformation, MappingTransformation):
        table = transformation.table()
        if transformation.kind == "Enumeration":
            # by name: value -> source item -> target item -> value
            table = {source_items[s]: target_items[t] for s, t in table.items()}

        def mapped(x, table=table):
            try:
                return table[x]
            except KeyError:
                raise UnmappedValueError(x) from None
        steps.append(mapped)
    if not steps:
        return None
    if len(steps) == 1:
        return steps[0]
    first, second = steps

    def both(x):
        return second(first(x))
    return both
