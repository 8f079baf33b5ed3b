"""What every controller variant shares: the measurement layout, the monitors, the protocol.

The FMU slave is one thin wrapper over :class:`Controller`: it copies the twelve plant
outputs in (order :data:`MEASUREMENT_NAMES`), calls ``step``, and copies ``command`` and
``monitors()`` out (order :data:`MONITOR_NAMES`).
"""
from __future__ import annotations

from typing import Protocol

import numpy as np

from .parameters import names_for

#: The flat (12,) measurement vector: the plant's first twelve outputs.
MEASUREMENT_NAMES: list[str] = names_for(["tip", "tip_vel", "tip_slope", "tip_slope_rate"])

#: Controller outputs, N.
COMMAND_NAMES: list[str] = names_for(["command"])

# (base name, unit, description) of each monitor; one value per direction.
MONITOR_TABLE: list[tuple[str, str, str]] = [
    ("pi", "N", "desired actuator output pi_j (eq. (24)); the command itself for pd/none"),
    ("pi_rate", "N/s", "backward difference of pi_j over the last step"),
    ("s", "m/s", "s_j = j_t + c_pi*L*j_z at the tip (rates as used by the law)"),
    ("Lambda_hat", "", "fuzzy-weight bound estimate Lambda_hat_j (eqs. (28)-(30)); 0 for pd/none"),
    ("rho_hat", "1", "backlash slope estimate theta_hat_j[0] (eqs. (31)-(33)); 0 for pd/none"),
    ("gap_right_hat", "N", "estimate of rho_j*B_rj, theta_hat_j[1]; 0 for pd/none"),
    ("gap_left_hat", "N", "estimate of rho_j*B_lj, theta_hat_j[2]; 0 for pd/none"),
    ("sigma_hat", "m/s", "fault/compensation-error bound estimate sigma_hat_j (eqs. (34)-(36)); "
                       "0 for pd/none"),
    ("q_hat", "1", "estimate q_hat_j of 1/eta_j (eqs. (37)-(39)); 0 for pd/none"),
]

#: Flat monitor vector: grouped by quantity, then direction d, e, f.
MONITOR_NAMES: list[str] = names_for([base for base, _, _ in MONITOR_TABLE])

#: name -> unit of every monitor.
MONITOR_UNITS: dict[str, str] = {
    f"{base}_{j}": unit for base, unit, _ in MONITOR_TABLE for j in ("d", "e", "f")
}


class Controller(Protocol):
    """One controller variant. ``command`` is valid after ``step`` (zeros after ``reset``)."""

    command: np.ndarray

    def reset(self, t0: float) -> None:
        """Back to the initial estimates; the next ``step`` is a first step."""

    def step(self, t: float, h: float, meas: np.ndarray) -> None:
        """Compute ``command`` from ``meas`` (time t) and advance the states from t to t + h."""

    def monitors(self) -> np.ndarray:
        """Flat vector in MONITOR_NAMES order."""


class Measurements:
    """Splits the flat measurement vector and supplies the rates the laws use.

    With ``differentiate`` off the rates are the plant's tip_vel and tip_slope_rate; on, they
    are backward differences of the measured tip position and slope over the last step
    (Remark 5), zero on the first step.
    """

    def __init__(self, differentiate: bool):
        self.differentiate = bool(differentiate)
        self.reset()

    def reset(self) -> None:
        self._t_prev: float | None = None
        self._pos_prev = np.zeros(3)
        self._slope_prev = np.zeros(3)

    def update(self, t: float, meas: np.ndarray):
        """(position, velocity, slope, slope_rate), each (3,), at time t."""
        meas = np.asarray(meas, dtype=float)
        if meas.shape != (12,):
            raise ValueError(f"measurement vector must have shape (12,), got {meas.shape}")
        if not np.isfinite(meas).all():
            bad = [MEASUREMENT_NAMES[i] for i in np.flatnonzero(~np.isfinite(meas))]
            raise ValueError(f"non-finite measurement at t = {t!r}: {', '.join(bad)}")
        self._t_prev, t_prev = t, self._t_prev
        if not self.differentiate:
            # one copy, four views of it: the caller may reuse ``meas`` after the call
            own = meas.copy()
            return own[0:3], own[3:6], own[6:9], own[9:12]
        pos, slope = meas[0:3], meas[6:9]
        dt = None if t_prev is None else t - t_prev
        if dt is not None and dt > 0.0:
            vel = (pos - self._pos_prev) / dt
            slope_rate = (slope - self._slope_prev) / dt
        else:
            vel, slope_rate = np.zeros(3), np.zeros(3)
        self._pos_prev, self._slope_prev = pos.copy(), slope.copy()
        return pos.copy(), np.array(vel), slope.copy(), np.array(slope_rate)


class BackwardDifference:
    """x_dot ~ (x(t) - x(t_prev)) / (t - t_prev); zero on the first call."""

    def __init__(self):
        self.reset()

    def reset(self) -> None:
        self._t_prev: float | None = None
        self._x_prev = np.zeros(3)

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        if self._t_prev is not None and t > self._t_prev:
            rate = (x - self._x_prev) / (t - self._t_prev)
        else:
            rate = np.zeros(3)
        self._t_prev, self._x_prev = t, np.array(x, dtype=float)
        return rate
