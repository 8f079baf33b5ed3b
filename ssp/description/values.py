"""One way to read a value: a text or a number, checked against the FMI type it is for.

Every parameter value goes through :func:`coerce`, whatever its source: a parameter
override, :class:`ssp.description.plans.Override` (a front end's option, a sweep case,
a tuning candidate), an ``ssv`` value (typed: ``given`` is its element,
Real, Integer, Boolean or String), an ``.ssm`` mapping's result, or a scenario's JSON
value. The rules are the same for each:

- a Real or Float variable takes a finite number (text or int or float), never a
  boolean (Python ``True``, an ssv:Boolean) and never an ssv:String;
- an integer variable (Int8 .. UInt64; FMI 1.0/2.0 Integer is Int32) takes a whole
  number within the range of its type, never a boolean; an Enumeration takes an
  item's value or (as text) its name;
- a Boolean takes true/false/1/0 (text, any letter case), a Python bool or the ints 0
  and 1, never a Real (ssv:Real, a float) nor an ssv:Integer;
- a String takes text.

:func:`number` reads the finite double that a factor, an offset, a unit factor or a
step is (the .ssd, the .ssv, the FMU's model description).
"""
from __future__ import annotations

import math
import re

from ..errors import UserError
from .types import (BINARY, BOOLEAN, ENUMERATION, FLOAT, INTEGER, RANGES, STRING, family,
                    in_range)

# the family of each typed value element of an .ssv (ssv:Real, ssv:Integer, ...)
GIVEN = {"Real": FLOAT, "Integer": INTEGER, "Boolean": BOOLEAN, "String": STRING}
# which typed values a variable of each family takes (Real and Integer are both numbers)
TAKES = {FLOAT: {FLOAT, INTEGER}, INTEGER: {FLOAT, INTEGER},
         ENUMERATION: {FLOAT, INTEGER}, BOOLEAN: {BOOLEAN}, STRING: {STRING}}

_WHOLE = re.compile(r"[+-]?[0-9]+")
_DECIMAL = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")
_NOT_FINITE = re.compile(r"[+-]?(inf|infinity|nan)", re.IGNORECASE)


def coerce(value: object, var, where: str, given: str | None = None):
    """``value`` as the FMU variable ``var`` needs it, or a UserError naming ``where``.
    ``given`` is the type its source declares (an ssv value element), None for text
    or a JSON value."""
    if var.shape:
        raise UserError(f"{where}: '{var.name}' is an array; setting arrays is not "
                        f"supported")
    return convert(value, var.kind, where, given, var.items)


def convert(value: object, kind: str, where: str, given: str | None = None,
            items: dict[str, int] | None = None):
    """``value`` as a value of the FMI type ``kind`` (see the module's rules)."""
    fam = family(kind)
    if fam is None or fam == BINARY:  # Binary values are exchanged, never given as text
        raise UserError(f"{where}: variables of type {kind} cannot be set")
    if given is not None and GIVEN.get(given) not in TAKES[fam]:
        raise UserError(f"{where}: an ssv:{given} value ({_shown(value)}) cannot set a "
                        f"{kind} variable")
    if fam == STRING:
        return str(value)
    if fam == BOOLEAN:
        return _boolean(value, where)
    if isinstance(value, bool):
        kind_word = "an integer" if fam in (INTEGER, ENUMERATION) else "a number"
        raise UserError(f"{where}: {value!r} is a boolean, not {kind_word} ({kind})")
    if fam == FLOAT:
        return _real(value, where)
    if fam == ENUMERATION and isinstance(value, str) and items and value.strip() in items:
        value = items[value.strip()]
    result = _integer(value, where)
    if not in_range(kind, result):
        low, high = RANGES[kind]
        bits = (high - low).bit_length()
        raise UserError(f"{where}: {value!r} is outside the {bits}-bit {kind} range "
                        f"({low} to {high})")
    return result


def start_value(value: object, kind: str, where: str, items: dict[str, int] | None = None):
    """A start value of a model description as a value of its type ``kind``: as
    :func:`convert` reads it, but a Real may be infinite (FMI allows INF as a start and
    as a bound), never NaN."""
    if family(kind) == FLOAT and isinstance(value, str) and not isinstance(value, bool):
        text = value.strip()
        if _NOT_FINITE.fullmatch(text) and "nan" not in text.lower():
            return float(text)
    return convert(value, kind, where, items=items)


def number(text: object, where: str) -> float:
    """The finite double ``text`` (a factor, offset, unit factor or step) is, or a
    UserError: ``where`` names the file and the attribute (``x.ssd: LinearTransformation
    factor``), the message says ``x.ssd: LinearTransformation factor='NaN' is not a
    finite number``."""
    if isinstance(text, bool):
        raise UserError(f"{where}={text!r} is not a number")
    return _real(text, where, "=")


def _shown(value: object) -> str:
    return repr(value) if not isinstance(value, bool) else str(value).lower()


def _real(value: object, where: str, sep: str = ": ") -> float:
    shown = value
    if isinstance(value, str):
        text = value.strip()
        if not (_DECIMAL.fullmatch(text) or _NOT_FINITE.fullmatch(text)):
            raise UserError(f"{where}{sep}{value!r} is not a number")
        value = float(text)
    elif not isinstance(value, (int, float)):
        raise UserError(f"{where}{sep}{value!r} is not a number")
    try:
        value = float(value)
    except OverflowError:
        raise UserError(f"{where}{sep}{value!r} is too large for a Real (a double)") from None
    if not math.isfinite(value):
        shown = shown if sep == "=" else value  # an attribute as written, a value as read
        raise UserError(f"{where}{sep}{shown!r} is not a finite number")
    return value


def _integer(value: object, where: str) -> int:
    shown = value
    if isinstance(value, str):
        text = value.strip()
        if _WHOLE.fullmatch(text):
            return int(text)  # not through a double: every Int64 and UInt64
        if not _DECIMAL.fullmatch(text):
            raise UserError(f"{where}: {shown!r} is not an integer")
        value = float(text)
    if isinstance(value, float):
        if not (math.isfinite(value) and value == int(value)):
            raise UserError(f"{where}: {shown!r} is not an integer")
        return int(value)
    if isinstance(value, int):
        return int(value)
    raise UserError(f"{where}: {shown!r} is not an integer")


def _boolean(value: object, where: str) -> bool:
    if isinstance(value, bool):
        return value
    if isinstance(value, str):
        lowered = value.strip().lower()
        if lowered in ("1", "true"):
            return True
        if lowered in ("0", "false"):
            return False
    elif isinstance(value, int) and value in (0, 1):
        return bool(value)
    raise UserError(f"{where}: {value!r} is not a boolean (true/false/1/0)")
