"""What the records of a run cost against the dataclasses they replace, in one process.

For each record class that ``riser-cosim run`` loads (the description's and the engine's
classes made by :func:`ssp.records.record`), the same class body (its fields with their
defaults and factories, its docstring) is made ``--repeat`` times as a record and as
``dataclasses.dataclass`` with the same ``frozen``; then one instance of every class of
``ssp.description.model`` is made with the same arguments both ways. Printed: the
milliseconds of making all the classes once (medians), the microseconds per instance,
and the ratios records / dataclasses.

    python -m benchmarks.records [--repeat 20]
"""
from __future__ import annotations

import argparse
import dataclasses
import statistics
import time

from ssp.cosim import exchange, layout, scenario, settings
from ssp.description import interface, model, plans, systems
from ssp.records import record

MODULES = (model, interface, systems, plans, scenario, settings, exchange, layout)


def run_classes() -> list[type]:
    """The record classes of the modules a run loads."""
    return [c for m in MODULES for c in vars(m).values()
            if isinstance(c, type) and c.__module__ == m.__name__
            and hasattr(c, "__record_init__")]


def body(cls: type) -> tuple[dict, bool]:
    """A fresh class body with ``cls``'s fields, and whether ``cls`` is frozen."""
    namespace = {"__annotations__": {}, "__doc__": cls.__doc__, "__module__": cls.__module__,
                 "__qualname__": cls.__qualname__}
    for f in dataclasses.fields(cls):
        namespace["__annotations__"][f.name] = f.type
        if f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING:
            namespace[f.name] = dataclasses.field(
                default=f.default, default_factory=f.default_factory, init=f.init,
                repr=f.repr, compare=f.compare, hash=f.hash)
    return namespace, cls.__setattr__ is not object.__setattr__


def make_all(classes, as_record: bool) -> float:
    """Seconds to make every class of ``classes`` once, one way."""
    bodies = [(c.__name__, *body(c)) for c in classes]
    started = time.perf_counter()
    for name, namespace, frozen in bodies:
        made = type(name, (), dict(namespace))
        record(made, frozen=frozen) if as_record else dataclasses.dataclass(made, frozen=frozen)
    return time.perf_counter() - started


def per_instance(cls: type, n: int = 20000) -> float:
    """Microseconds to make one instance of ``cls`` with one positional argument."""
    started = time.perf_counter()
    for _ in range(n):
        cls("x")
    return (time.perf_counter() - started) / n * 1e6


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeat", type=int, default=20, help="repeats of each way")
    args = parser.parse_args(argv)
    classes = run_classes()
    times = {way: [] for way in ("dataclass", "record")}
    for _ in range(args.repeat):  # the two ways taken in turn
        times["dataclass"].append(make_all(classes, False))
        times["record"].append(make_all(classes, True))
    ms = {way: statistics.median(v) * 1e3 for way, v in times.items()}
    print(f"making the {len(classes)} record classes a run loads, median of {args.repeat}:")
    print(f"  as dataclasses {ms['dataclass']:7.2f} ms")
    print(f"  as records     {ms['record']:7.2f} ms   records / dataclasses "
          f"{ms['record'] / ms['dataclass']:.3f}")
    namespace, _ = body(model.DefaultExperiment)
    twins = (record(type("E", (), dict(namespace)), frozen=True),
             dataclasses.dataclass(type("E", (), dict(namespace)), frozen=True))
    made = [statistics.median(per_instance(c) for _ in range(5)) for c in twins]
    print(f"one instance of DefaultExperiment (frozen, 3 fields), one argument: "
          f"record {made[0]:.2f} us, dataclass {made[1]:.2f} us, "
          f"record / dataclass {made[0] / made[1]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
