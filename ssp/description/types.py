"""The variable types of FMI 1.0, 2.0 and 3.0, grouped into the families that may be
connected to each other.

A connection joins two variables of one family: a Real (FMI 1.0/2.0), Float32 or
Float64 to any of these; an Integer or any FMI 3.0 Int/UInt to any of these (a value
out of the target's range stops the run); Boolean to Boolean; String to String;
Enumeration to Enumeration; FMI 3.0 Binary to Binary (exchanged, never recorded).
Nothing here knows XML or an FMU.
"""
from __future__ import annotations

FLOAT = "float"
INTEGER = "integer"
BOOLEAN = "boolean"
STRING = "string"
ENUMERATION = "enumeration"
BINARY = "binary"

FAMILY = {
    "Real": FLOAT, "Float32": FLOAT, "Float64": FLOAT,
    "Integer": INTEGER, "Int8": INTEGER, "UInt8": INTEGER, "Int16": INTEGER,
    "UInt16": INTEGER, "Int32": INTEGER, "UInt32": INTEGER, "Int64": INTEGER,
    "UInt64": INTEGER,
    "Boolean": BOOLEAN, "String": STRING, "Enumeration": ENUMERATION, "Binary": BINARY,
}

# the ssc connector type element each family is declared with in an .ssd
SSC_TYPE = {FLOAT: "Real", INTEGER: "Integer", BOOLEAN: "Boolean", STRING: "String",
            ENUMERATION: "Enumeration", BINARY: "Binary"}

RANGES = {
    "Int8": (-2**7, 2**7 - 1), "UInt8": (0, 2**8 - 1),
    "Int16": (-2**15, 2**15 - 1), "UInt16": (0, 2**16 - 1),
    "Int32": (-2**31, 2**31 - 1), "UInt32": (0, 2**32 - 1),
    "Int64": (-2**63, 2**63 - 1), "UInt64": (0, 2**64 - 1),
    "Integer": (-2**31, 2**31 - 1), "Enumeration": (-2**31, 2**31 - 1),
}


def family(kind: str) -> str | None:
    """The family of an FMI type name (None for one that cannot be connected: Clock)."""
    return FAMILY.get(kind)


def exchanged(kind: str) -> bool:
    """True for types whose values the master reads and sets (every family)."""
    return kind in FAMILY


def numeric(kind: str) -> bool:
    """True for types whose values the master records as numbers."""
    return FAMILY.get(kind) in (FLOAT, INTEGER, BOOLEAN, ENUMERATION)


def in_range(kind: str, value: int) -> bool:
    low, high = RANGES.get(kind, (None, None))
    return low is None or low <= value <= high
