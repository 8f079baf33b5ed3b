"""ssp.records: a record behaves as the dataclass of the same fields, without the code
that ``dataclasses.dataclass`` writes and compiles for every class."""
import copy
import dataclasses
import inspect
import pickle
from dataclasses import field

import pytest

from ssp.records import record


@record(frozen=True)
class FrozenRecord:
    a: int
    b: str = "x"
    c: list = field(default_factory=list)
    d: int = field(default=0, compare=False, repr=False)


@dataclasses.dataclass(frozen=True)
class FrozenDataclass:
    a: int
    b: str = "x"
    c: list = field(default_factory=list)
    d: int = field(default=0, compare=False, repr=False)


@record
class MutableRecord:
    a: int
    b: str = "x"
    c: list = field(default_factory=list)
    d: int = field(default=0, compare=False, repr=False)


@dataclasses.dataclass
class MutableDataclass:
    a: int
    b: str = "x"
    c: list = field(default_factory=list)
    d: int = field(default=0, compare=False, repr=False)


def _twins(frozen: bool):
    """The same class twice: as a record and as a dataclass."""
    return (FrozenRecord, FrozenDataclass) if frozen else (MutableRecord, MutableDataclass)


CALLS = [((), {}), ((1,), {}), ((1, "y"), {}), ((1, "y", [2], 3), {}),
         ((1, "y", [2], 3, 4), {}), ((), {"a": 1}), ((1,), {"a": 2}),
         ((1,), {"e": 2}), ((), {"b": "y"}), ((), {"d": 1, "c": []}),
         ((), {"a": 1, "d": 5})]


def _outcome(cls, args, kwargs):
    try:
        made = cls(*args, **kwargs)
    except TypeError as error:
        return "TypeError", str(error).replace(cls.__qualname__, "Twin")
    return "made", repr(made).replace(cls.__qualname__, "Twin"), dataclasses.asdict(made)


@pytest.mark.parametrize("frozen", [True, False])
@pytest.mark.parametrize("args, kwargs", CALLS)
def test_a_record_is_made_or_refused_as_the_dataclass_is(frozen, args, kwargs):
    made, stdlib = _twins(frozen)
    assert _outcome(made, args, kwargs) == _outcome(stdlib, args, kwargs)


@pytest.mark.parametrize("frozen", [True, False])
def test_a_record_compares_hashes_and_copies_as_the_dataclass(frozen):
    made, stdlib = _twins(frozen)
    for cls in (made, stdlib):
        one, same, other = cls(1, "y", (), d=1), cls(1, "y", (), d=2), cls(2, c=())
        assert one == same and one != other  # d is not compared
        assert one != (1, "y", [], 1) and (one == cls) is False
        if frozen:
            assert hash(one) == hash(same) and {one: 1}[same] == 1
        else:
            with pytest.raises(TypeError, match="unhashable"):
                hash(one)
        assert pickle.loads(pickle.dumps(one)) == one
        assert copy.deepcopy(one) == one and copy.copy(one) == one
        assert dataclasses.replace(one, b="z") == cls(1, "z", ())
        assert dataclasses.is_dataclass(one)
        assert [f.name for f in dataclasses.fields(cls)] == ["a", "b", "c", "d"]
    assert str(inspect.signature(made)) == str(inspect.signature(stdlib))
    assert made.__doc__.replace(made.__name__, "T") == stdlib.__doc__.replace(stdlib.__name__, "T")


def test_a_record_is_not_equal_to_another_class_with_the_same_fields():
    assert FrozenRecord(1) != MutableRecord(1) and FrozenRecord(1) != FrozenDataclass(1)


def test_a_frozen_record_refuses_assignment_and_deletion_as_the_dataclass():
    made, stdlib = _twins(True)
    outcomes = []
    for cls in (made, stdlib):
        one = cls(1)
        with pytest.raises(dataclasses.FrozenInstanceError) as assigned:
            one.a = 2
        with pytest.raises(dataclasses.FrozenInstanceError) as deleted:
            del one.a
        outcomes.append((str(assigned.value), str(deleted.value), one.a))
    assert outcomes[0] == outcomes[1]


def test_a_mutable_record_takes_assignments():
    made, _ = _twins(False)
    one = made(1)
    one.a = 2
    one.c.append(3)
    assert (one.a, one.c, made(1).c) == (2, [3], [])  # a new list for each instance


def test_post_init_runs_after_the_fields_are_set():
    @record(frozen=True)
    class Checked:
        low: float
        high: float = 1.0

        def __post_init__(self):
            if self.low > self.high:
                raise ValueError(f"{self.low} > {self.high}")

    assert Checked(0.5).high == 1.0
    with pytest.raises(ValueError, match="2 > 1.0"):
        Checked(2)


def test_methods_of_the_class_itself_are_kept():
    @record(frozen=True)
    class Shown:
        name: str

        def __repr__(self):
            return f"<{self.name}>"

    assert repr(Shown("x")) == "<x>" and Shown("x") == Shown("x")


def test_a_record_that_holds_itself_has_a_finite_repr():
    @record
    class Node:
        children: list = field(default_factory=list)

    node = Node()
    node.children.append(node)
    assert repr(node) == f"{Node.__qualname__}(children=[...])"


def test_the_records_of_a_run_are_records():
    """The description's and the engine's classes a run loads are made by record."""
    from ssp.cosim import exchange, layout, scenario, settings
    from ssp.description import interface, model, plans, systems

    for module in (model, interface, systems, plans, scenario, settings, exchange, layout):
        classes = [c for c in vars(module).values()
                   if isinstance(c, type) and c.__module__ == module.__name__
                   and dataclasses.is_dataclass(c)]
        assert classes, module.__name__
        for cls in classes:
            assert hasattr(cls, "__record_init__"), cls


def test_the_api_reference_shows_a_records_fields_as_its_signature():
    """The docs' griffe extension (docs/griffe_records.py) reads ``record`` as
    ``dataclasses.dataclass``: the API page shows Settings(start=..., ...)."""
    griffe = pytest.importorskip("griffe")
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("griffe_records",
                                                  root / "docs" / "griffe_records.py")
    extension = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(extension)
    package = griffe.load("ssp", search_paths=[str(root)],
                          extensions=griffe.load_extensions(extension.RecordsAsDataclasses()))
    init = package["cosim.settings.Settings"].members["__init__"]
    names = [p.name for p in init.parameters][1:]
    assert names == [f.name for f in dataclasses.fields(__import__("ssp").Settings)]


def test_the_records_benchmark_compares_like_with_like(capsys):
    """benchmarks.records makes each run class again from its fields: the copies have
    the same fields, defaults and signature as the classes, both ways."""
    from benchmarks import records as bench

    classes = bench.run_classes()
    assert len(classes) > 20
    for cls in classes:
        namespace, frozen = bench.body(cls)
        for made in (record(type(cls.__name__, (), dict(namespace)), frozen=frozen),
                     dataclasses.dataclass(type(cls.__name__, (), dict(namespace)),
                                           frozen=frozen)):
            assert ([(f.name, f.default, f.default_factory, f.compare)
                     for f in dataclasses.fields(made)]
                    == [(f.name, f.default, f.default_factory, f.compare)
                        for f in dataclasses.fields(cls)]), cls
            assert (made.__hash__ is None) is (cls.__hash__ is None), cls
    assert bench.main(["--repeat", "1"]) == 0
    assert "records / dataclasses" in capsys.readouterr().out
