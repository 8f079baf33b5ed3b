"""Unit conversion on connections and of parameter values (SSP ssc:Units, FMI unit
definitions).

A unit is its SI base-unit exponents (kg, m, s, A, K, mol, cd, rad) with a factor and an
offset: value in base units = factor * value + offset (FMI 2.0 and SSP 1.0 alike). Two
units convert into each other when their exponents are equal; a value x in the source
unit becomes ((f_s x + o_s) - o_t) / f_t in the target unit, which is the affine map
``a x + b`` returned by :func:`conversion`.

Which unit a connector has: the ``unit`` of its ssc:Real in the .ssd (defined in the
.ssd's ssd:Units), else the unit of the FMU variable (defined in the FMU's
UnitDefinitions). When either side declares no unit, nothing is converted (the value
passes as it is), as the SSP leaves it to the tool; the same name on both sides
converts nothing either. A unit named but defined nowhere, or two units with different
base units, is a load-time error.

A parameter value given with a unit (``ssv:Real unit``, defined in the set's ssv:Units)
is converted by the same rule into the unit of the variable it sets
(:func:`value_in_unit`): the unit its connector declares in the .ssd, else the FMU
variable's.
"""
from __future__ import annotations

import math

from ..errors import UserError
from .model import Unit

BASE_NAMES = ("kg", "m", "s", "A", "K", "mol", "cd", "rad")


def unit_from_fmpy(unit, where: str = "UnitDefinitions") -> Unit:
    """A :class:`Unit` from fmpy's model-description unit (with or without a baseUnit),
    checked as :func:`checked_unit` does; ``where`` names the FMU in errors."""
    base = getattr(unit, "baseUnit", None)
    if base is None:
        return Unit(unit.name)
    exps = tuple(int(getattr(base, n, 0) or 0) for n in BASE_NAMES)
    factor, offset = getattr(base, "factor", None), getattr(base, "offset", None)
    return checked_unit(Unit(unit.name, exps, 1.0 if factor is None else float(factor),
                             0.0 if offset is None else float(offset)), where)


def checked_unit(unit: Unit, where: str) -> Unit:
    """``unit``, if its factor and offset are finite and the factor is not 0 (else no
    value converts to a number); a UserError naming ``where`` and the unit otherwise."""
    if not (math.isfinite(unit.factor) and unit.factor != 0.0
            and math.isfinite(unit.offset)):
        raise UserError(f"{where}: unit '{unit.name}': BaseUnit factor {unit.factor!r} "
                        f"and offset {unit.offset!r} must be finite, the factor not 0")
    return unit


def conversion(source: Unit | None, target: Unit | None, where: str
               ) -> tuple[float, float] | None:
    """(a, b) with target value = a * source value + b; None when nothing converts
    (a side without unit, or the same unit by name); UserError when not convertible."""
    if source is None or target is None or source.name == target.name:
        return None
    if source.exponents != target.exponents:
        raise UserError(f"{where}: unit '{source.name}' ({_dims(source)}) cannot be converted "
                        f"to '{target.name}' ({_dims(target)})")
    a = source.factor / target.factor
    b = (source.offset - target.offset) / target.factor
    if a == 1.0 and b == 0.0:
        return None
    return a, b


def _dims(unit: Unit) -> str:
    parts = [f"{n}^{e}" if e != 1 else n for n, e in zip(BASE_NAMES, unit.exponents) if e]
    return " ".join(parts) or "dimensionless"


def resolve(name: str | None, defined: dict[str, Unit], where: str) -> Unit | None:
    """The unit ``name`` from the definitions ``defined``; UserError if not defined."""
    if name is None or name == "":
        return None
    unit = defined.get(name)
    if unit is None:
        raise UserError(f"{where}: unit '{name}' is not defined (no unit definition "
                        f"of that name)")
    return unit


def value_in_unit(value: float, unit: Unit, target: Unit | None, where: str) -> float:
    """A parameter value given in ``unit`` as a value in ``target``, the unit of the
    variable it sets (None: the variable has none, the value is set as given); a
    UserError naming both units when they do not convert."""
    if target is None or target.name == unit.name:
        return value
    if target.exponents is None:
        raise UserError(f"{where}: unit '{target.name}' of the variable has no definition "
                        f"(neither in ssd:Units nor in the FMU's UnitDefinitions); cannot "
                        f"convert the value from '{unit.name}'")
    affine = conversion(unit, target, where)
    if affine is None:
        return value
    a, b = affine
    return a * value + b
