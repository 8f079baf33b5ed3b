"""Random mutations of the riser system's files for the fuzz test (tests/test_cli_fuzz.py).

:func:`mutate` changes a text at random in one of the ways a hand-edited or damaged
file goes wrong: a byte flipped, deleted or inserted, a span cut out or repeated, a
number replaced by an extreme one, a quote or bracket removed, an element or key
renamed, a truncation, or a hostile construct (a DOCTYPE, a deep nesting, a huge
number) put in. It is deterministic for a given ``random.Random``.
"""
from __future__ import annotations

import random
import re

SCENARIO = """{
  "description": "a floating fault in direction d from 0.06 s, for the fuzz test",
  "defaults": {"model": "actuator", "action": "override"},
  "events": [
    {"time": 0.0, "variable": "fault_amplitude_d", "value": 0.0},
    {"time": 0.06, "variable": "fault_amplitude_d", "value": 1e5}
  ],
  "end": 0.12
}
"""
EXTREMES = ["0", "-0", "-1", "1e400", "-1e400", "nan", "inf", "1e-320", "4294967316",
            "-2147483649", "9" * 30, "1e308", "0x10", "", " ", "true", "1,5", "3.4.5"]
INSERTS = ['<!DOCTYPE x [<!ENTITY e "e">]>', "<x>" * 80, "[" * 80, '"', "'", "<", ">",
           "&", "&amp;", "\x00", "\ufeff", "é", "\n", ",", "{", "}", "]", ":", "null",
           '"time": -1', '"value": "x"', "1" * 400]
NUMBER = re.compile(rb"-?\d+(\.\d+)?([eE][-+]?\d+)?")
NAME = re.compile(rb'(name|source|startElement|endConnector|model|variable|kind|value)'
                  rb'(="|": ")([^"]*)"')


def mutate(data: bytes, rng: random.Random) -> bytes:
    """``data`` with one to three random mutations."""
    for _ in range(rng.choice((1, 1, 2, 3))):
        data = _one(data, rng)
    return data


def _one(data: bytes, rng: random.Random) -> bytes:
    if not data:
        return rng.choice(INSERTS).encode()
    n = len(data)
    i = rng.randrange(n)
    kind = rng.randrange(10)
    if kind == 0:  # flip a byte
        return data[:i] + bytes([rng.randrange(256)]) + data[i + 1:]
    if kind == 1:  # delete a span
        return data[:i] + data[i + rng.randint(1, 40):]
    if kind == 2:  # repeat a span
        j = min(n, i + rng.randint(1, 200))
        return data[:j] + data[i:j] + data[j:]
    if kind == 3:  # insert something hostile or a stray character
        return data[:i] + rng.choice(INSERTS).encode() + data[i:]
    if kind == 4:  # truncate
        return data[:i]
    if kind in (5, 6):  # a number made extreme
        numbers = list(NUMBER.finditer(data))
        if numbers:
            m = rng.choice(numbers)
            return data[:m.start()] + rng.choice(EXTREMES).encode() + data[m.end():]
    if kind in (7, 8):  # a name or value changed
        names = list(NAME.finditer(data))
        if names:
            m = rng.choice(names)
            new = rng.choice([b"", b"x", m.group(3)[::-1], m.group(3) + b",\"\n",
                              b"plant", b"../../etc/passwd", b"k" * 300,
                              rng.choice(EXTREMES).encode()])
            return data[:m.start(3)] + new + data[m.end(3):]
    # swap two lines
    lines = data.split(b"\n")
    if len(lines) > 2:
        a, b = rng.randrange(len(lines)), rng.randrange(len(lines))
        lines[a], lines[b] = lines[b], lines[a]
    return b"\n".join(lines)
