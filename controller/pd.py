"""Two baselines: a plain boundary PD on the tip, and no control at all.

PD: command_j = -(Kp_j tip_j + Kd_j tip_vel_j). The default gains place the closed-loop
vessel poles (riser as a spring T/L or EA/L, actuator effectiveness eta) at a chosen natural
frequency and damping; :func:`pd_gains` is that derivation, written out in
controller/README.md.
"""
from __future__ import annotations

import numpy as np

from .interface import BackwardDifference, Measurements, MONITOR_NAMES


def pd_gains(omega_n: float, zeta: float, mass: float, riser_stiffness: float,
             effectiveness: float) -> tuple[float, float]:
    """(Kp, Kd) giving m x'' + eta (Kd x' + Kp x) + k_r x = 0 the poles s^2 + 2 zeta omega_n s
    + omega_n^2: eta Kp = m omega_n^2 - k_r, eta Kd = 2 zeta omega_n m."""
    kp = (mass * omega_n**2 - riser_stiffness) / effectiveness
    kd = 2.0 * zeta * omega_n * mass / effectiveness
    if kp <= 0.0:
        raise ValueError(f"omega_n = {omega_n} is below the open-loop frequency "
                         f"sqrt(k_r/m) = {np.sqrt(riser_stiffness / mass):.4g} rad/s")
    return kp, kd


class _Baseline:
    """Shared bookkeeping: the command is the desired output pi; no adaptive states."""

    def __init__(self, c_pi: float, length: float, differentiate: bool):
        self.c_pi, self.length = c_pi, length
        self.sensors = Measurements(differentiate)
        self.pi_rate_of = BackwardDifference()
        self.reset(0.0)

    def reset(self, t0: float) -> None:
        self.sensors.reset()
        self.pi_rate_of.reset()
        self.command = np.zeros(3)
        self.pi_rate = np.zeros(3)
        self.s = np.zeros(3)

    def _law(self, pos, vel):
        raise NotImplementedError

    def step(self, t: float, h: float, meas: np.ndarray) -> None:
        pos, vel, slope, _ = self.sensors.update(t, meas)
        self.command = self._law(pos, vel)
        self.pi_rate = self.pi_rate_of(t, self.command)
        self.s = vel + self.c_pi * self.length * slope

    def monitors(self) -> np.ndarray:
        out = np.zeros(len(MONITOR_NAMES))
        out[0:3], out[3:6], out[6:9] = self.command, self.pi_rate, self.s
        return out


class PdController(_Baseline):
    """command_j = -(Kp_j tip_j + Kd_j tip_vel_j)."""

    def __init__(self, kp, kd, c_pi: float, length: float, differentiate: bool):
        self.kp, self.kd = np.asarray(kp, dtype=float), np.asarray(kd, dtype=float)
        super().__init__(c_pi, length, differentiate)

    def _law(self, pos, vel):
        return -(self.kp * pos + self.kd * vel)


class ZeroController(_Baseline):
    """The ``none`` variant: command identically zero."""

    def _law(self, pos, vel):
        return np.zeros(3)
