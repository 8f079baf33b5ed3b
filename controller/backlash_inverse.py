"""Backlash inverses: the paper's smooth inverse (eqs. (10)-(12)), a nonsmooth one, and none.

Each inverse maps the desired actuator output pi_j (after backlash, before faults) and its
rate pi_dot_j to the command w_j, given the estimate theta_hat_j = [rho_hat, (rho B_r)^,
(rho B_l)^]. It also returns the G_r, G_l it used: they enter the regressor
nu_j = [w_j, -G_r, -G_l] of the adaptive law, eqs. (31)-(33).
"""
from __future__ import annotations

import numpy as np

# tanh(40) == 1.0 in double precision, so clamping P*x here changes nothing but keeps the
# product finite for any finite x (no overflow, no e^{Px} is ever formed).
_ARG_LIMIT = 40.0


def _tanh_px(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    limit = _ARG_LIMIT / np.asarray(p, dtype=float)
    return np.tanh(p * np.clip(x, -limit, limit))


def g_right(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """G_r(x) = e^{Px}/(e^{Px} + e^{-Px}) = (1 + tanh(Px))/2, eq. (10) (exponent P*pi_dot)."""
    return 0.5 * (1.0 + _tanh_px(x, p))


def g_left(x: np.ndarray, p: np.ndarray) -> np.ndarray:
    """G_l(x) = e^{-Px}/(e^{Px} + e^{-Px}) = 1 - G_r(x) = (1 - tanh(Px))/2, eq. (11)."""
    return 0.5 * (1.0 - _tanh_px(x, p))


def inverse_command(pi: np.ndarray, theta: np.ndarray, gr: np.ndarray,
                    gl: np.ndarray) -> np.ndarray:
    """w = (pi + theta2*G_r + theta3*G_l) / theta1, eq. (12); theta has shape (3, 3)."""
    return (pi + theta[:, 1] * gr + theta[:, 2] * gl) / theta[:, 0]


class SmoothInverse:
    """The paper's smooth backlash inverse, eqs. (10)-(12)."""

    name = "smooth"

    def __init__(self, p: np.ndarray):
        self.p = np.asarray(p, dtype=float)
        self._limit = _ARG_LIMIT / self.p

    def reset(self) -> None:
        pass

    def __call__(self, pi, pi_rate, theta):
        # g_right and g_left of one tanh (the same values as calling both)
        th = np.tanh(self.p * np.minimum(np.maximum(pi_rate, -self._limit), self._limit))
        gr, gl = 0.5 * (1.0 + th), 0.5 * (1.0 - th)
        return inverse_command(pi, theta, gr, gl), gr, gl


class NonsmoothInverse:
    """eq. (12) with G_r replaced by the step 1[pi_dot > 0] (G_l = 1 - G_r).

    When pi_dot = 0 the previous G_r is held (the inverse of eq. (8)'s "otherwise" branch).
    Before any motion G_r = 1/2, the same value the smooth inverse takes at pi_dot = 0: the
    command then sits mid-gap, where the backlash output does not move.
    """

    name = "nonsmooth"

    def __init__(self):
        self.gr = np.full(3, 0.5)

    def reset(self) -> None:
        self.gr = np.full(3, 0.5)

    def __call__(self, pi, pi_rate, theta):
        pi_rate = np.asarray(pi_rate, dtype=float)
        self.gr = np.where(pi_rate > 0.0, 1.0, np.where(pi_rate < 0.0, 0.0, self.gr))
        gr = self.gr.copy()
        gl = 1.0 - gr
        return inverse_command(pi, theta, gr, gl), gr, gl


class NoInverse:
    """No compensation, w = pi. G_r, G_l are the smooth ones, for the (unused) theta law."""

    name = "none"

    def __init__(self, p: np.ndarray):
        self.p = np.asarray(p, dtype=float)

    def reset(self) -> None:
        pass

    def __call__(self, pi, pi_rate, theta):
        return np.array(pi, dtype=float), g_right(pi_rate, self.p), g_left(pi_rate, self.p)
