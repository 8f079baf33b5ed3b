"""Backlash of the hydraulic motor gearbox (paper Remark 3), as a discrete play operator."""
from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def play(b_prev: ArrayLike, w: ArrayLike, slope: ArrayLike, gap_right: ArrayLike,
         gap_left: ArrayLike) -> np.ndarray:
    """Backlash output b for command w, given the previous output b_prev.

    eq. (8): b follows slope (w - gap_right) while w rises, slope (w - gap_left) while w
    falls, and stays put while w moves inside the gap. Sampled, this is the exact play
    operator b = min(max(b_prev, slope (w - B_r)), slope (w - B_l)), which needs no
    derivative of w and is exact for any sampling of a monotone stretch of w.
    Elementwise, so it is vectorised over the directions d, e, f (and broadcasts).
    Requires slope > 0 and gap_left <= gap_right.
    """
    slope = np.asarray(slope, dtype=float)
    w = np.asarray(w, dtype=float)
    rising = slope * (w - gap_right)   # eq. (8), right (upward) branch
    falling = slope * (w - gap_left)   # eq. (8), left (downward) branch
    return np.minimum(np.maximum(b_prev, rising), falling)
