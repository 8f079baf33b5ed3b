"""Communication points in exact decimal arithmetic: the one home of the time arithmetic.

The master counts integer steps, t_k = t0 + k h, and never accumulates a float: each
t_k is evaluated exactly on the decimal values of t0 and h (the shortest decimal text
of each double, as a user writes it) and rounded to a double once. So with h = 0.1,
t_3 = 0.3, where 3 * 0.1 = 0.30000000000000004 and 0.1 + 0.1 + 0.1 is the same; libcosim's
integer nanoseconds give the same doubles. A time is mapped to its step index the same
way: the first k with k h >= time, so 0.3 s at h = 0.1 s is step 3, although
0.3 / 0.1 = 2.9999999999999996 in doubles.
"""
from __future__ import annotations

import math
from fractions import Fraction

import numpy as np

from ..errors import UserError


def decimal(x: float) -> Fraction:
    """The exact value of the shortest decimal text of the double ``x``."""
    return Fraction(repr(float(x)))


def communication_points(t0: float, h: float, n: int) -> np.ndarray:
    """t_k = t0 + k h for k = 0..n, each rounded once from the exact decimal value.

    With a common denominator d, t_k = (a + k b) / d in integers. Where every numerator
    and d are below 2**53 they are exact doubles, and IEEE division rounds their quotient
    once, correctly: the same double as the exact rational rounded, computed for all k
    at once. Larger numbers take the exact rational arithmetic point by point."""
    f0, fh = decimal(t0), decimal(h)
    d = f0.denominator * fh.denominator // math.gcd(f0.denominator, fh.denominator)
    a, b = f0.numerator * (d // f0.denominator), fh.numerator * (d // fh.denominator)
    exact = 2**53
    if d < exact and max(abs(a), abs(a + n * b)) < exact:
        return (a + np.arange(n + 1, dtype=np.int64) * b).astype(np.float64) / float(d)
    return np.array([float(f0 + k * fh) for k in range(n + 1)])


STEP_TOLERANCE = 1e-6  # how much (relative) a communication step may be rounded by
NEAR_END = 64  # steps at the end of largest |t| whose rounding a refusal reports


def rounded_steps(t0: float, h: float, n: int) -> tuple[float, float, float, float] | None:
    """None when every step between the points t0 + k h (k = 0..n) is ``h`` within
    STEP_TOLERANCE in double precision; else (t, spacing, shortest, longest): at the
    time t of largest magnitude the doubles are ``spacing`` apart and the steps there
    are rounded to between ``shortest`` and ``longest`` (0 where t + h == t).

    Each point is rounded once (:func:`communication_points`), by at most half the
    spacing of the doubles at the largest |t|, so a step is off by at most that
    spacing. Where the spacing is not small against h, the grid is still exact when
    t0 and h are whole multiples of it (1e15 + k: every point a double)."""
    f0, fh = decimal(t0), decimal(h)
    far = max((0, n), key=lambda k: abs(f0 + k * fh))
    spacing = math.ulp(float(abs(f0 + far * fh)))
    if spacing <= STEP_TOLERANCE * h:
        return None
    unit = Fraction(spacing)
    if (f0 / unit).denominator == 1 and (fh / unit).denominator == 1:
        return None
    ks = range(max(0, far - NEAR_END), far) if far else range(0, min(n, NEAR_END))
    steps = [float(f0 + (k + 1) * fh) - float(f0 + k * fh) for k in ks]
    if all(abs(step - h) <= STEP_TOLERANCE * h for step in steps):
        return None
    return float(f0 + far * fh), spacing, min(steps), max(steps)


def steps_before(time: float, h: float) -> Fraction:
    """``time`` / ``h`` in exact decimal arithmetic (not rounded)."""
    return decimal(time) / decimal(h)


def step_index(time: float, h: float, n_steps: int, where: str) -> int:
    """The first k with k h >= ``time`` (``time`` >= 0 in seconds from the start t0,
    checked by the caller; the point is t0 + k h) if k < n_steps; else a UserError
    naming ``where``."""
    k = math.ceil(steps_before(time, h))
    if k >= n_steps:
        fh = decimal(h)
        raise UserError(f"{where}: t = {time:g} s lies outside the run (the last step "
                        f"starts at {float(fh * (n_steps - 1)):g} s, the run ends at "
                        f"{float(n_steps * fh):g} s)")
    return k
