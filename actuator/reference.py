"""Readable reference of the actuator fast path (``hydraulic.Actuator.step``).

The actuator skips the stages no direction uses and caches the lag's decay factor; this
function is one step of the whole chain written out per direction, for reading and for
tests/test_actuator_reference.py, which checks that the two agree exactly.
"""
from __future__ import annotations

import math

from .parameters import ActuatorParameters


def actuator_step(p: ActuatorParameters, b, x, frozen, latched, w, t: float, h: float):
    """One step over [t, t + h] with the command w held: (force, b, x, frozen, latched),
    each a list over d, e, f, at t + h.

    b       <- min(max(b, rho (w - B_r)), rho (w - B_l))           eq. (8)
    target   = eta(t+h) b + u_fault(t+h)                            eq. (16)
    x       <- target + (x - target) exp(-h / T_lag)   (T_lag = 0: x = target)
    y        = clip(x, -limit, limit)                  (limit = 0: no limit)
    force    = y, or the value frozen at the first point where the stuck fault is active
    """
    out = {key: [] for key in ("force", "b", "x", "frozen", "latched")}
    t_new = t + h
    for j in range(3):
        bj = min(max(b[j], p.slope[j] * (w[j] - p.gap_right[j])),
                 p.slope[j] * (w[j] - p.gap_left[j]))               # eq. (8)
        eta = p.effectiveness[j] if t_new >= p.effectiveness_start[j] else 1.0
        fault = (p.fault_amplitude[j] * math.sin(p.fault_frequency[j] * t_new)
                 if t_new >= p.fault_start[j] else 0.0)
        target = eta * bj + fault                                   # eq. (16)
        lag = p.lag_time_constant[j]
        xj = target + (x[j] - target) * math.exp(-h / lag) if lag > 0 else target
        limit = p.force_limit[j]
        y = min(max(xj, -limit), limit) if limit > 0 else xj
        active = p.stuck[j] == 1 and t_new >= p.stuck_start[j]
        frozen_j = y if active and not latched[j] else frozen[j]
        out["force"].append(frozen_j if active else y)
        out["b"].append(bj)
        out["x"].append(xj)
        out["frozen"].append(frozen_j)
        out["latched"].append(active)
    return tuple(out[key] for key in ("force", "b", "x", "frozen", "latched"))
