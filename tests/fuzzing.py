"""Random mutations of the riser system's files for the fuzz test (tests/test_cli_fuzz.py).

:func:`mutate` changes a text at random in one of the ways a hand-edited or damaged
file goes wrong: a byte flipped, deleted or inserted, a span cut out or repeated, a
number replaced by an extreme one, a quote or bracket removed, an element or key
renamed, a truncation, or a hostile construct (a DOCTYPE, a deep nesting, a huge
number) put in. It is deterministic for a given ``random.Random``.

For the property tests (tests/test_properties_*.py), Hypothesis strategies that change
a valid document structurally (:func:`mutated_xml`, :func:`mutated_json`,
:func:`mutated_csv`), the two settings profiles (:data:`FAST`, :data:`SLOW`,
:data:`TIERS`) and :func:`run_cli`, the command line in this process with a time limit.
"""
from __future__ import annotations

import collections
import contextlib
import copy
import dataclasses
import fnmatch
import hashlib
import io
import json
import os
import random
import re
import signal
import sys
from pathlib import Path

import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from lxml import etree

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


# -- Hypothesis: structural mutations of valid documents (tests/test_properties_*.py) ----

# Each property test runs under one of two settings profiles: FAST, a few dozen examples,
# derandomized (the same examples on every machine) and without an example database, for
# the fast suite; SLOW, many more, under the ``slow`` marker, new ones on every run by hand
# and the same ones under CI (CI set), so a landing is judged reproducibly.
# RISER_COSIM_EXAMPLES=N sets the example count of both, to dig deeper by hand;
# RISER_COSIM_SLOW_EXAMPLES=N that of SLOW alone (.ci/run bounds it for time).
_EXAMPLES = os.environ.get("RISER_COSIM_EXAMPLES")
_SLOW_EXAMPLES = os.environ.get("RISER_COSIM_SLOW_EXAMPLES")
FAST = settings(max_examples=int(_EXAMPLES or 30), derandomize=True, database=None,
                deadline=None, suppress_health_check=list(HealthCheck), print_blob=False)
SLOW = settings(FAST, max_examples=int(_SLOW_EXAMPLES or _EXAMPLES or 200),
                derandomize=os.environ.get("CI", "") not in ("", "0", "false"))
TIERS = pytest.mark.parametrize("tier", [pytest.param(FAST, id="fast"),
                                         pytest.param(SLOW, id="slow", marks=pytest.mark.slow)])

# values a hand-edited attribute, cell or JSON value goes wrong with
ODD_TEXT = ["", " ", "nan", "NaN", "-nan", "inf", "-inf", "Infinity", "1e400", "-1e400",
            "1e308", "-1e308", "1e-320", "-0", "0", "-1", "-1e9", "4294967296",
            "-2147483649", "9" * 40, "0x10", "1,5", "3.4.5", "1e", "true", "false", "True",
            "null", "x", "é", "Ωmega", "\u202e", "日本", "💥", "a b", "../x", "/", ".", "\\",
            "k" * 300, "plant", "controller", "actuator", "resources/none.fmu"]
# characters an XML attribute can hold (no control characters, no lone surrogates)
_XML_CHARACTERS = st.characters(blacklist_categories=("Cs", "Cc"))
odd_text = st.one_of(st.sampled_from(ODD_TEXT), st.text(_XML_CHARACTERS, max_size=12),
                     st.floats().map(repr), st.integers(-2**80, 2**80).map(str))


ODD_NUMBERS = ["NaN", "INF", "-INF", "nan", "inf", "1e400", "-1e400", "1e308", "-1e308",
               "1e-320", "-1", "-0", "0", "1", "0.5", "-1e9", "4294967296", "-2147483649",
               "9" * 40]


def _odd_like(root, name: str, value: str):
    """An odd value in place of ``value`` of attribute ``name``: mostly one the schema
    takes (another number for a number, another element's name for a name), so that the
    checks past the schema are reached; else anything (:data:`odd_text`)."""
    try:
        float(value)
        alike = st.sampled_from(ODD_NUMBERS) | st.floats().map(repr)
    except ValueError:
        names = sorted({e.get(name) for e in _elements(root) if e.get(name) is not None})
        alike = st.sampled_from(names) | st.text(_XML_CHARACTERS, min_size=1, max_size=12)
    return st.one_of(alike, alike, odd_text)


def _elements(root):
    return [e for e in root.iter() if isinstance(e.tag, str)]


def _edit_xml(draw, root) -> None:
    """One structural edit of the tree ``root`` (in place)."""
    elements = _elements(root)
    element = elements[draw(st.integers(0, len(elements) - 1))]
    parent = element.getparent()
    kind = draw(st.sampled_from(["drop", "duplicate", "move", "set", "set", "set",
                                 "remove", "add", "rename", "text"]))
    if kind in ("drop", "duplicate", "move") and parent is None:
        kind = "set"
    if kind == "drop":
        parent.remove(element)
    elif kind == "duplicate":
        element.addnext(copy.deepcopy(element))
    elif kind == "move":  # under another element (possibly its own descendant's place)
        others = [e for e in elements if e is not element and element not in e.iterancestors()
                  and e is not parent]
        if others:
            parent.remove(element)
            others[draw(st.integers(0, len(others) - 1))].append(element)
    elif kind in ("set", "remove") and element.attrib:
        name = draw(st.sampled_from(sorted(element.attrib)))
        if kind == "set":
            element.set(name, draw(_odd_like(root, name, element.get(name))))
        else:
            del element.attrib[name]
    elif kind == "add" or kind in ("set", "remove"):
        name = draw(st.sampled_from(["name", "value", "source", "kind", "factor", "time",
                                     "startTime", "stopTime", "version", "unit", "x"]))
        element.set(name, draw(odd_text))
    elif kind == "rename":
        namespace = etree.QName(element).namespace
        local = draw(st.sampled_from(sorted({etree.QName(e).localname for e in elements}
                                            | {"Real", "Integer", "Boolean", "String",
                                               "Parameter", "Component", "x"})))
        element.tag = etree.QName(namespace, local) if namespace else local
    else:
        element.text = draw(odd_text)


@st.composite
def mutated_xml(draw, text: str) -> bytes:
    """``text``, an XML document, with one to three structural edits: an element dropped,
    duplicated, moved or renamed, an attribute set to an odd value, removed or added, a
    text put in; now and then the bytes mutated instead (:func:`mutate`)."""
    if draw(st.integers(0, 9)) == 0:
        return mutate(text.encode(), draw(st.randoms(use_true_random=False)))
    root = etree.fromstring(text.encode())
    for _ in range(draw(st.sampled_from([1, 1, 2, 3]))):
        _edit_xml(draw, root)
    return etree.tostring(root.getroottree(), xml_declaration=True, encoding="UTF-8")


json_values = st.recursive(
    st.none() | st.booleans() | st.floats() | st.integers(-2**70, 2**70)
    | st.sampled_from(ODD_TEXT) | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner,
                                                                 max_size=3),
    max_leaves=6)


def _paths(value, path=()):
    """Every place in a JSON value: the path of keys and indices that leads to it."""
    yield path
    items = value.items() if isinstance(value, dict) else (
        enumerate(value) if isinstance(value, list) else ())
    for key, item in items:
        yield from _paths(item, (*path, key))


def _edit_json(draw, document):
    """``document`` with one edit at a place drawn from it (a new value)."""
    document = copy.deepcopy(document)
    path = draw(st.sampled_from(list(_paths(document))))
    if not path:
        return draw(json_values | st.builds(lambda v: [v], st.just(document)))
    parent = document
    for key in path[:-1]:
        parent = parent[key]
    key = path[-1]
    kind = draw(st.sampled_from(["drop", "duplicate", "replace", "wrap", "rename"]))
    if kind == "drop":
        del parent[key]
    elif kind == "duplicate" and isinstance(parent, list):
        parent.insert(key, copy.deepcopy(parent[key]))
    elif kind == "wrap":
        parent[key] = draw(st.sampled_from([[parent[key]], {"value": parent[key]}]))
    elif kind == "rename" and isinstance(parent, dict):
        parent[draw(st.sampled_from(ODD_TEXT) | st.text(max_size=8))] = parent.pop(key)
    else:
        parent[key] = draw(json_values)
    return document


@st.composite
def mutated_json(draw, text: str) -> bytes:
    """``text``, a JSON document, with one to three edits at places in it: a key or an
    item dropped, duplicated, renamed or wrapped, a value replaced by one of another type
    or an odd one (NaN, huge, negative, empty, unicode); now and then a JSON value of any
    shape, or the bytes mutated (:func:`mutate`)."""
    pick = draw(st.integers(0, 9))
    if pick == 0:
        return mutate(text.encode(), draw(st.randoms(use_true_random=False)))
    if pick == 1:
        return json.dumps(draw(json_values)).encode()
    document = json.loads(text)
    for _ in range(draw(st.integers(1, 3))):
        document = _edit_json(draw, document)
    return json.dumps(document, indent=1, ensure_ascii=draw(st.booleans())).encode()


@st.composite
def mutated_csv(draw, text: str) -> bytes:
    """``text``, a result CSV, with one to three edits: a row or a column dropped or
    repeated, a cell or a column name set to an odd value, a row cut short, a stray
    delimiter; now and then the bytes mutated (:func:`mutate`)."""
    if draw(st.integers(0, 9)) == 0:
        return mutate(text.encode(), draw(st.randoms(use_true_random=False)))
    rows = [line.split(",") for line in text.splitlines()]
    for _ in range(draw(st.integers(1, 3))):
        if not rows:
            break
        i = draw(st.integers(0, len(rows) - 1))
        j = draw(st.integers(0, max(len(r) for r in rows) - 1))
        kind = draw(st.sampled_from(["drop row", "repeat row", "drop column",
                                     "repeat column", "cell", "cut row", "delimiter"]))
        if kind == "drop row":
            del rows[i]
        elif kind == "repeat row":
            rows.insert(i, list(rows[i]))
        elif kind == "drop column":
            rows = [r[:j] + r[j + 1:] for r in rows]
        elif kind == "repeat column":
            rows = [r[:j + 1] + r[j:] for r in rows]
        elif kind == "cell" and j < len(rows[i]):
            rows[i][j] = draw(odd_text.filter(lambda s: "\n" not in s and "\r" not in s))
        elif kind == "cut row":
            rows[i] = rows[i][:j]
        else:
            rows[i].insert(j, "")
    return "".join(",".join(r) + "\n" for r in rows).encode("utf-8")


# -- running the command line in this process --------------------------------------------

# (command, exit status) -> how many runs: what the generated inputs reached
TALLY: collections.Counter = collections.Counter()


class Hang(BaseException):
    """A command that went on past its time limit (not an Exception: the command line's
    catch-all must not take it for an error of the command)."""


def hashes(folder: Path) -> dict[str, str]:
    """relative path -> sha256 of every file under ``folder``."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(Path(folder).rglob("*")) if p.is_file()}


@dataclasses.dataclass
class Outcome:
    status: int
    out: str
    err: str

    def check(self, where: str, allowed=(0, 2)) -> None:
        """The promise to the user: exit 0, or one ``riser-cosim: error:`` line and exit
        2 (or 1: a run that an FMU failed mid-way); never a traceback, never an
        "unexpected" error."""
        where = f"{where}: status {self.status}: {self.err!r}"
        assert self.status in allowed, where
        assert "Traceback" not in self.err and ": unexpected " not in self.err, where
        errors = [ln for ln in self.err.splitlines() if ln.startswith("riser-cosim: error:")]
        assert len(errors) == (0 if self.status == 0 else 1), where
        # a line of ours, or a progress bar's (--progress: tqdm redraws it with \r)
        assert all(ln.startswith(("riser-cosim: ", "co-simulation: ", "sweep: "))
                   or ln.strip() == "" for ln in re.split(r"[\r\n]", self.err)), where


def run_cli(argv: list[str], limit: float = 60.0) -> Outcome:
    """``ssp.cli.main(argv)`` in this process, its output captured; :class:`Hang` if it
    takes longer than ``limit`` seconds."""
    from ssp.cli import main

    def alarm(signum, frame):
        raise Hang(f"{argv} went on for more than {limit} s")
    out, err = io.StringIO(), io.StringIO()
    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, limit)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            status = main(argv)
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)
    TALLY[(argv[0] if argv else "", status)] += 1
    if os.environ.get("RISER_COSIM_TALLY"):
        print(f"{argv[:1]} {status} {err.getvalue().strip()[:150]}", file=sys.__stderr__)
    return Outcome(status, out.getvalue(), err.getvalue())


def leftovers(folder: Path, before: dict[str, str], outputs=()) -> list[str]:
    """Files under ``folder`` that were not in ``before`` and are not ``outputs`` (names
    relative to it, glob patterns), or that a writer left half-done."""
    return [name for name in hashes(folder) if name not in before
            and not any(fnmatch.fnmatch(name, pattern) for pattern in outputs)
            or name.endswith((".partial", ".tmp"))]
