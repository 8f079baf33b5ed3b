"""Actuator parameters: one frozen object, per-direction arrays in the order d, e, f.

Every per-direction parameter has one FMI name per direction, ``<field>_<j>`` with
j in {d, e, f} (``slope_d``, ``gap_right_e``, ...). ``PARAMETER_TABLE`` lists them all with
default, unit and description, so an FMU slave can register its variables from it.
Defaults are the paper's scenario (Sec. V): slope 1, gaps 3e5 / -2e5, eta = 0.5 and a
floating fault 100 sin t, both from t = 0; the beyond-paper faults are off.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

DIRECTIONS: tuple[str, ...] = ("d", "e", "f")


class ParameterError(ValueError):
    """A parameter value or name is not acceptable; ``name`` is its FMI name."""

    def __init__(self, name: str, value: object, reason: str) -> None:
        self.name = name
        self.value = value
        self.reason = reason
        super().__init__(f"parameter {name!r} = {value!r}: {reason}")


@dataclass(frozen=True)
class _Spec:
    """One per-direction parameter: its default, unit, meaning and admissible range."""

    field: str
    default: float
    unit: str
    description: str
    reason: str = ""  # what a valid value must satisfy, in words
    ok: Callable[[np.ndarray], np.ndarray] | None = None  # elementwise check, finite input


_SPECS: tuple[_Spec, ...] = (
    _Spec("slope", 1.0, "1", "backlash slope rho_b, eq. (8)",
          "must be positive", lambda v: v > 0),
    _Spec("gap_right", 3e5, "N", "right gap B_r in command units, eq. (8)",
          "must be >= 0", lambda v: v >= 0),
    _Spec("gap_left", -2e5, "N", "left gap B_l in command units, eq. (8)",
          "must be <= 0", lambda v: v <= 0),
    _Spec("effectiveness", 0.5, "1", "effectiveness eta from effectiveness_start, eq. (16)",
          "must be in (0, 1]", lambda v: (v > 0) & (v <= 1)),
    _Spec("effectiveness_start", 0.0, "s", "time from which eta acts (eta = 1 before)"),
    _Spec("fault_amplitude", 100.0, "N", "floating fault amplitude A, A sin(omega t), eq. (16)"),
    _Spec("fault_frequency", 1.0, "rad/s", "floating fault angular frequency omega"),
    _Spec("fault_start", 0.0, "s", "time from which the floating fault acts (0 before)"),
    _Spec("lag_time_constant", 0.0, "s", "hydraulic motor first-order lag (0 = ideal)",
          "must be >= 0 (0 = ideal)", lambda v: v >= 0),
    _Spec("force_limit", 0.0, "N", "force saturation |u| <= limit (0 = no limit)",
          "must be >= 0 (0 = no limit)", lambda v: v >= 0),
    _Spec("stuck", 0.0, "1", "stuck fault switch (0 = off, 1 = on)",
          "must be 0 (off) or 1 (on)", lambda v: (v == 0) | (v == 1)),
    _Spec("stuck_start", 0.0, "s", "time from which the output is frozen if stuck = 1"),
)

_SPEC_BY_FIELD: dict[str, _Spec] = {s.field: s for s in _SPECS}

#: (fmi_name, default, unit, description) for every per-direction parameter.
PARAMETER_TABLE: list[tuple[str, float, str, str]] = [
    (f"{s.field}_{j}", s.default, s.unit, f"{s.description}, direction {j}")
    for s in _SPECS
    for j in DIRECTIONS
]


def _split_name(name: str) -> tuple[str, int]:
    """'gap_right_e' -> ('gap_right', 1); KeyError for a name not in the table."""
    field, _, j = name.rpartition("_")
    if field not in _SPEC_BY_FIELD or j not in DIRECTIONS:
        raise KeyError(name)
    return field, DIRECTIONS.index(j)


def _as_direction_array(field: str, value: object) -> np.ndarray:
    """A scalar or three values -> a read-only float array of shape (3,)."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(field, value, "must be a number or 3 numbers (d, e, f)") from None
    if arr.ndim == 0:
        arr = np.full(len(DIRECTIONS), float(arr))
    if arr.shape != (len(DIRECTIONS),):
        raise ParameterError(field, value, "must be a number or 3 numbers (d, e, f)")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, eq=False)
class ActuatorParameters:
    """Per-direction actuator parameters; each field is a float array of shape (3,), d, e, f.

    Build from scalars (applied to all directions) or three values; ``from_flat`` builds
    from FMI names. The object validates itself on construction (``validate``).
    """

    slope: np.ndarray = _SPEC_BY_FIELD["slope"].default
    gap_right: np.ndarray = _SPEC_BY_FIELD["gap_right"].default
    gap_left: np.ndarray = _SPEC_BY_FIELD["gap_left"].default
    effectiveness: np.ndarray = _SPEC_BY_FIELD["effectiveness"].default
    effectiveness_start: np.ndarray = _SPEC_BY_FIELD["effectiveness_start"].default
    fault_amplitude: np.ndarray = _SPEC_BY_FIELD["fault_amplitude"].default
    fault_frequency: np.ndarray = _SPEC_BY_FIELD["fault_frequency"].default
    fault_start: np.ndarray = _SPEC_BY_FIELD["fault_start"].default
    lag_time_constant: np.ndarray = _SPEC_BY_FIELD["lag_time_constant"].default
    force_limit: np.ndarray = _SPEC_BY_FIELD["force_limit"].default
    stuck: np.ndarray = _SPEC_BY_FIELD["stuck"].default
    stuck_start: np.ndarray = _SPEC_BY_FIELD["stuck_start"].default

    def __post_init__(self) -> None:
        for spec in _SPECS:
            object.__setattr__(self, spec.field,
                               _as_direction_array(spec.field, getattr(self, spec.field)))
        self.validate()

    def validate(self) -> None:
        """Raise ParameterError naming the first bad parameter (FMI name, e.g. 'slope_e')."""
        for spec in _SPECS:
            values = getattr(self, spec.field)
            finite = np.isfinite(values)
            good = finite.copy()
            if spec.ok is not None:
                good[finite] = spec.ok(values[finite])
            for k in np.flatnonzero(~good):
                reason = "must be finite" if not finite[k] else spec.reason
                raise ParameterError(f"{spec.field}_{DIRECTIONS[k]}", float(values[k]), reason)

    @classmethod
    def from_flat(cls, values: Mapping[str, float]) -> "ActuatorParameters":
        """Build from FMI names (``slope_d``, ...); names not given take their defaults."""
        arrays = {s.field: np.full(len(DIRECTIONS), s.default) for s in _SPECS}
        for name, value in values.items():
            try:
                field, k = _split_name(name)
            except KeyError:
                raise ParameterError(name, value, "unknown actuator parameter") from None
            try:
                arrays[field][k] = float(value)
            except (TypeError, ValueError):
                raise ParameterError(name, value, "must be a number") from None
        return cls(**arrays)

    def to_flat(self) -> dict[str, float]:
        """All parameters by FMI name, in PARAMETER_TABLE order."""
        return {
            f"{s.field}_{j}": float(getattr(self, s.field)[k])
            for s in _SPECS
            for k, j in enumerate(DIRECTIONS)
        }

    def updated(self, values: Mapping[str, float]) -> "ActuatorParameters":
        """A copy with some parameters changed, given by FMI name."""
        return type(self).from_flat({**self.to_flat(), **values})

    def replace(self, **fields: object) -> "ActuatorParameters":
        """A copy with whole fields replaced (scalars or 3 values)."""
        return dataclasses.replace(self, **fields)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ActuatorParameters):
            return NotImplemented
        return all(np.array_equal(getattr(self, s.field), getattr(other, s.field))
                   for s in _SPECS)

    __hash__ = None  # type: ignore[assignment]  # holds arrays


def fields() -> tuple[str, ...]:
    """Field names of ActuatorParameters, in table order."""
    return tuple(s.field for s in _SPECS)

