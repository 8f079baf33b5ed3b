"""Records: dataclasses whose methods are written once instead of once per class.

For every class, Python 3.11's ``dataclasses.dataclass`` writes the source of
``__init__``, ``__repr__`` and ``__eq__`` (a frozen class also ``__setattr__``,
``__delattr__`` and ``__hash__``) and compiles it: 30 ms in all for the 27 classes of the
description and the engine that ``riser-cosim run`` loads, against 3.6 ms as records
(``python -m benchmarks.records``). :func:`record` makes the same dataclass without writing
code: ``dataclasses.dataclass`` with ``init``, ``repr`` and ``eq`` off (it still records
the fields, so ``dataclasses.fields``, ``replace``, ``asdict`` and ``is_dataclass`` work
as before), and the methods of :class:`_Methods`, which read those fields. A class costs
a tenth as much; making an instance costs about 1 us more, which for the 500 or so
instances of a run is 0.5 ms.

The methods behave as the generated ones do: positional and keyword arguments, defaults
and ``default_factory``, the same ``TypeError`` for a missing, repeated or unknown
argument, ``__post_init__``, a ``__repr__`` of the fields with ``repr=True``, ``__eq__``
over the fields with ``compare=True`` for instances of the same class only, and for
``frozen=True`` a ``FrozenInstanceError`` on assignment or deletion and a hash of the
compared fields (a non-frozen record is unhashable, as a dataclass with ``eq``).
``inspect.signature`` of the class gives the fields, as for a dataclass.
"""
from __future__ import annotations

import dataclasses
import inspect
import reprlib

_MISSING = dataclasses.MISSING


def record(cls=None, /, *, frozen: bool = False):
    """``@record`` or ``@record(frozen=True)``: ``cls`` as a dataclass (see above)."""
    def wrap(cls):
        return _make(cls, frozen)
    return wrap if cls is None else wrap(cls)


def _make(cls, frozen: bool):
    documented = vars(cls).get("__doc__") is not None
    cls = dataclasses.dataclass(cls, init=False, repr=False, eq=False)
    fields = dataclasses.fields(cls)
    cls.__record_init__ = tuple((f.name, f.default, f.default_factory)
                                for f in fields if f.init)
    cls.__record_later__ = tuple((f.name, f.default, f.default_factory) for f in fields
                                 if not f.init and (f.default is not _MISSING
                                                    or f.default_factory is not _MISSING))
    cls.__record_required__ = sum(1 for _, default, factory in cls.__record_init__
                                  if default is _MISSING and factory is _MISSING)
    cls.__record_repr__ = tuple(f.name for f in fields if f.repr)
    cls.__record_compare__ = tuple(f.name for f in fields if f.compare)
    cls.__record_hash__ = tuple(f.name for f in fields
                                if (f.compare if f.hash is None else f.hash))
    own = vars(cls)
    for name in ("__init__", "__repr__", "__eq__"):
        if name not in own:
            setattr(cls, name, getattr(_Methods, name))
    if frozen:
        cls.__setattr__ = _Methods.frozen_setattr
        cls.__delattr__ = _Methods.frozen_delattr
        if "__hash__" not in own or own["__hash__"] is None:
            cls.__hash__ = _Methods.frozen_hash
    elif "__hash__" not in own:
        cls.__hash__ = None  # eq without frozen: unhashable, as a dataclass
    cls.__signature__ = inspect.Signature([
        inspect.Parameter(f.name, inspect.Parameter.POSITIONAL_OR_KEYWORD, annotation=f.type,
                          default=(f.default if f.default is not _MISSING else
                                   inspect.Parameter.empty if f.default_factory is _MISSING
                                   else _Factory(f.default_factory)))
        for f in fields if f.init], return_annotation=None)
    if not documented:  # as dataclass documents a class without a docstring
        cls.__doc__ = cls.__name__ + str(cls.__signature__).replace(" -> None", "")
    return cls


class _Factory:
    """How a field's ``default_factory`` shows in the signature (as for a dataclass)."""

    def __init__(self, factory):
        self.factory = factory

    def __repr__(self) -> str:
        return "<factory>"


class _Methods:
    """The methods every record shares."""

    def __init__(self, *args, **kwargs):
        cls = self.__class__
        spec = cls.__record_init__
        if len(args) > len(spec):
            most, least = len(spec) + 1, cls.__record_required__ + 1
            takes = (f"from {least} to {most} positional arguments" if least < most else
                     f"{most} positional argument{'s' * (most > 1)}")
            raise TypeError(f"{cls.__qualname__}.__init__() takes {takes} but "
                            f"{len(args) + 1} were given")
        values = {}
        for (name, _, _), value in zip(spec, args):
            values[name] = value
        if kwargs:
            names = {name for name, _, _ in spec}
            for name, value in kwargs.items():
                if name in values:
                    raise TypeError(f"{cls.__qualname__}.__init__() got multiple values "
                                    f"for argument '{name}'")
                if name not in names:
                    raise TypeError(f"{cls.__qualname__}.__init__() got an unexpected "
                                    f"keyword argument '{name}'")
                values[name] = value
        missing = []
        put = object.__setattr__
        for name, default, factory in spec:
            if name in values:
                put(self, name, values[name])
            elif default is not _MISSING:
                put(self, name, default)
            elif factory is not _MISSING:
                put(self, name, factory())
            else:
                missing.append(name)
        if missing:
            quoted = [f"'{name}'" for name in missing]
            listed = (quoted[0] if len(quoted) == 1 else
                      ", ".join(quoted[:-1]) + (", and " if len(quoted) > 2 else " and ")
                      + quoted[-1])
            raise TypeError(f"{cls.__qualname__}.__init__() missing {len(missing)} "
                            f"required positional argument{'s' * (len(missing) > 1)}: "
                            f"{listed}")
        for name, default, factory in cls.__record_later__:  # init=False, with a default
            put(self, name, default if default is not _MISSING else factory())
        post_init = getattr(self, "__post_init__", None)
        if post_init is not None:
            post_init()

    @reprlib.recursive_repr()
    def __repr__(self) -> str:
        shown = ", ".join(f"{name}={getattr(self, name)!r}"
                          for name in self.__class__.__record_repr__)
        return f"{self.__class__.__qualname__}({shown})"

    def __eq__(self, other):
        if other.__class__ is not self.__class__:
            return NotImplemented
        names = self.__class__.__record_compare__
        return (tuple(getattr(self, n) for n in names)
                == tuple(getattr(other, n) for n in names))

    def frozen_setattr(self, name, value):
        raise dataclasses.FrozenInstanceError(f"cannot assign to field '{name}'")

    def frozen_delattr(self, name):
        raise dataclasses.FrozenInstanceError(f"cannot delete field '{name}'")

    def frozen_hash(self) -> int:
        return hash(tuple(getattr(self, n) for n in self.__class__.__record_hash__))
