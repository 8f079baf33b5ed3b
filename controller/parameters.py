"""The controller's parameter table and its validation.

Every gain of the AFFTC (paper section IV) appears under a readable per-direction name
``<name>_<j>``, j in d, e, f, with the paper's value as default. The FMU slave registers
its parameters from :data:`PARAMETER_TABLE`; nothing else in the package lists them.
"""
from __future__ import annotations

import math
from typing import Iterable, Mapping

import numpy as np

DIRECTIONS = ("d", "e", "f")


class ParameterError(ValueError):
    """A controller parameter is unknown or has a value the laws cannot use."""

    def __init__(self, name: str, value: object, reason: str):
        self.name = name
        self.value = value
        self.reason = reason
        super().__init__(f"parameter '{name}' = {value!r}: {reason}")


# Per-direction rows: (base name, defaults (d, e, f), unit, description, rule).
# rule: "positive", "finite", "nonnegative" or "flag" (0 or 1).
_PER_DIRECTION = [
    ("k", (1.6e7, 1.6e7, 1.0e6), "N.s/m",
     "velocity gain (paper's s_j) in Upsilon_j, eqs. (25)-(27)", "positive"),
    ("z", (0.04, 0.04, 0.05), "",
     "adaptation gain of Lambda_hat_j, eqs. (28)-(30)", "positive"),
    ("epsilon", (1e-3, 1e-3, 1e-3), "1/s",
     "leakage (decay) of Lambda_hat_j, eqs. (28)-(30)", "positive"),
    ("Delta", (1e-3, 1e-3, 1e-3), "",
     "adaptation gain of theta_hat_j, Delta_j = Delta_j * I, eqs. (31)-(33)", "positive"),
    ("gamma", (1.28e-4, 1.28e-4, 1.2e-3), "",
     "adaptation gain of q_hat_j, eqs. (37)-(39)", "positive"),
    ("gamma_sigma", (1.0, 1.0, 1.0), "1/s",
     "adaptation gain of sigma_hat_j, eqs. (34)-(36)", "positive"),
    ("iota", (50.0, 50.0, 100.0), "",
     "fuzzy-compensation constant iota_j, eqs. (25)-(30)", "positive"),
    ("P", (20.0, 20.0, 20.0), "s/N",
     "sharpness of G_r, G_l in the smooth backlash inverse, eqs. (10)-(12)", "positive"),
    ("slope_min", (0.8,) * 3, "1",
     "projection box: lower bound of rho_hat_j (estimate of the backlash slope), eq. (40)",
     "positive"),
    ("slope_max", (1.2,) * 3, "1",
     "projection box: upper bound of rho_hat_j, eq. (40)", "positive"),
    ("gap_right_min", (2.16e5,) * 3, "N",
     "projection box: lower bound of the estimate of rho_j*B_rj, eq. (40)", "finite"),
    ("gap_right_max", (3.96e5,) * 3, "N",
     "projection box: upper bound of the estimate of rho_j*B_rj, eq. (40)", "finite"),
    ("gap_left_min", (-2.4e5,) * 3, "N",
     "projection box: lower bound of the estimate of rho_j*B_lj, eq. (40)", "finite"),
    ("gap_left_max", (-1.92e5,) * 3, "N",
     "projection box: upper bound of the estimate of rho_j*B_lj, eq. (40)", "finite"),
    ("slope_init", (1.0,) * 3, "1",
     "initial rho_hat_j", "positive"),
    ("gap_right_init", (3e5,) * 3, "N",
     "initial estimate of rho_j*B_rj", "finite"),
    ("gap_left_init", (-2e5,) * 3, "N",
     "initial estimate of rho_j*B_lj", "finite"),
    ("q_hat_init", (1.0,) * 3, "1",
     "initial q_hat_j (estimate of 1/eta_j)", "finite"),
    ("Kp", (4.25e6, 4.25e6, 4.016e6), "N/m",
     "pd variant: position gain (derivation in controller/README.md)", "positive"),
    ("Kd", (1.344e7, 1.344e7, 1.344e7), "N.s/m",
     "pd variant: velocity gain (derivation in controller/README.md)", "positive"),
]

_SCALAR = [
    ("c_pi", 4.9e-4, "1/s",
     "gain c_pi (paper's pi) in s_j = j_t + c_pi*L*j_z, eqs. (25)-(39)", "positive"),
    ("r_decay", 0.1, "1/s",
     "decay rate of r(t) = exp(-r_decay*t) in eqs. (25)-(27); 0 keeps r = 1", "nonnegative"),
    ("riser_length", 1000.0, "m", "riser length L used by the laws", "positive"),
    ("vessel_mass", 9.6e6, "kg", "vessel mass m used in eqs. (25)-(27)", "positive"),
    ("differentiate", 0.0, "1",
     "Remark 5: 1 = backward-difference tip position and slope for the rates, "
     "0 = use the plant's tip_vel and tip_slope_rate", "flag"),
    ("kernel", 1.0, "1",
     "fast path of the AFFTC variants: 1 = compiled C kernel (numpy if none can be "
     "loaded, and for adaptive_integration = 1), 0 = numpy reference", "flag"),
    ("adaptive_integration", 0.0, "1",
     "how the adaptive laws, eqs. (28)-(39), advance over a step: 0 = forward Euler, "
     "1 = exact solution of each linear law with its inputs held over the step", "flag"),
]

#: (fmi_name, default, unit, description), one row per FMI parameter.
PARAMETER_TABLE: list[tuple[str, float, str, str]] = [
    (f"{base}_{j}", float(defaults[i]), unit, f"{desc}, direction {j}")
    for base, defaults, unit, desc, _ in _PER_DIRECTION
    for i, j in enumerate(DIRECTIONS)
] + [(name, float(default), unit, desc) for name, default, unit, desc, _ in _SCALAR]

_RULES: dict[str, str] = {
    **{f"{base}_{j}": rule for base, _, _, _, rule in _PER_DIRECTION for j in DIRECTIONS},
    **{name: rule for name, _, _, _, rule in _SCALAR},
}

DEFAULTS: dict[str, float] = {name: default for name, default, _, _ in PARAMETER_TABLE}

# (lower, upper, initial) triples that define the projection box of eq. (40).
_BOX = [("slope_min", "slope_max", "slope_init"),
        ("gap_right_min", "gap_right_max", "gap_right_init"),
        ("gap_left_min", "gap_left_max", "gap_left_init")]


def _check_value(name: str, value: float) -> None:
    rule = _RULES[name]
    if not math.isfinite(value):
        raise ParameterError(name, value, "must be finite")
    if rule == "positive" and not value > 0.0:
        raise ParameterError(name, value, "must be positive")
    if rule == "nonnegative" and not value >= 0.0:
        raise ParameterError(name, value, "must be non-negative")
    if rule == "flag" and value not in (0.0, 1.0):
        raise ParameterError(name, value, "must be 0 or 1")


def resolve(params: Mapping[str, float] | None = None) -> dict[str, float]:
    """Defaults overridden by ``params``, every value checked; raises ParameterError."""
    values = dict(DEFAULTS)
    for name, value in (params or {}).items():
        if name not in DEFAULTS:
            raise ParameterError(name, value, "unknown controller parameter")
        try:
            values[name] = float(value)
        except (TypeError, ValueError):
            raise ParameterError(name, value, "must be a number") from None
    for name, value in values.items():
        _check_value(name, value)
    for j in DIRECTIONS:
        for lo, hi, init in _BOX:
            vlo, vhi, vinit = values[f"{lo}_{j}"], values[f"{hi}_{j}"], values[f"{init}_{j}"]
            if not vlo < vhi:
                raise ParameterError(f"{lo}_{j}", vlo,
                                     f"must be below {hi}_{j} = {vhi!r}")
            if not vlo <= vinit <= vhi:
                raise ParameterError(f"{init}_{j}", vinit,
                                     f"must lie in [{lo}_{j}, {hi}_{j}] = [{vlo!r}, {vhi!r}]")
    return values


def per_direction(values: Mapping[str, float], base: str) -> np.ndarray:
    """The (3,) array [values[base_d], values[base_e], values[base_f]]."""
    return np.array([values[f"{base}_{j}"] for j in DIRECTIONS], dtype=float)


def names_for(bases: Iterable[str]) -> list[str]:
    """Per-direction names ``<base>_<j>`` for each base, grouped by base."""
    return [f"{base}_{j}" for base in bases for j in DIRECTIONS]
