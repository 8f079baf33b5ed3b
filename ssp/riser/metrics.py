"""Metrics of one run, as pure functions of time series (no FMI, no files).

Every function takes the time vector ``t`` (s) and one signal; :func:`run_metrics`
collects the table row of one variant from a mapping of ``component.variable`` columns.
"""
from __future__ import annotations

import math
from typing import Mapping

import numpy as np

from .signals import DIRECTIONS, RISER, RiserSignals

BAND = 0.5       # m, the settling band
WINDOW = 20.0    # s, the final window of "max |tip| over the last 20 s"


def max_abs_last(t: np.ndarray, x: np.ndarray, window: float = WINDOW) -> float:
    """max |x| over the last ``window`` seconds of the run (all of a shorter run)."""
    t, x = np.asarray(t), np.asarray(x)
    return float(np.max(np.abs(x[t >= t[-1] - window - 1e-9])))


def final_window(t: np.ndarray, window: float = WINDOW) -> float:
    """The length of the final window :func:`max_abs_last` looks at: ``window``, or the
    whole run if that is shorter."""
    t = np.asarray(t)
    return float(min(window, t[-1] - t[0]))


def settling_time(t: np.ndarray, x: np.ndarray, band: float = BAND) -> float:
    """The first time after which |x| stays within ``band`` to the end; inf ("never")
    if it does not settle within the run: outside the band at the last sample, or
    inside only at the last sample (one sample in the band says nothing of staying
    there). A NaN sample is outside."""
    t, x = np.asarray(t), np.asarray(x)
    outside = np.flatnonzero(~(np.abs(x) <= band))
    if outside.size == 0:
        return float(t[0])
    last = outside[-1]
    if last >= len(t) - 2:
        return math.inf
    return float(t[last + 1])


def peak(x: np.ndarray) -> float:
    return float(np.max(np.abs(x)))


def rms(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=float)
    return float(np.sqrt(np.mean(x * x)))


def chattering_index(t: np.ndarray, u: np.ndarray) -> float:
    """Total variation of ``u`` per second: sum |u_{k+1} - u_k| / (t_end - t_start), N/s.

    A force that follows a smooth command of amplitude A and period T scores about
    4 A / T; switching between two levels every step scores (jump) / h.
    """
    t, u = np.asarray(t), np.asarray(u, dtype=float)
    return float(np.sum(np.abs(np.diff(u))) / (t[-1] - t[0]))


def run_metrics(t: np.ndarray, columns: Mapping[str, np.ndarray],
                names: RiserSignals = RISER) -> dict[str, float]:
    """One table row: per direction j, max |tip_j| over the last 20 s, settling time into
    0.5 m, peak and RMS force, chattering index of the force and of the command (the
    actuator input, NaN if not recorded); and the final energy."""
    row: dict[str, float] = {}
    for j in DIRECTIONS:
        tip = columns[names.tip(j)]
        row[f"max_tip_last20_{j}"] = max_abs_last(t, tip)
        row[f"settling_{j}"] = settling_time(t, tip)
    for j in DIRECTIONS:
        force = columns[names.force(j)]
        row[f"peak_force_{j}"] = peak(force)
        row[f"rms_force_{j}"] = rms(force)
        row[f"chattering_{j}"] = chattering_index(t, force)
    for j in DIRECTIONS:
        command = columns.get(names.actuator_command(j))
        row[f"command_chattering_{j}"] = (chattering_index(t, command) if command is not None
                                          else math.nan)
    row["final_energy"] = float(np.asarray(columns[names.energy])[-1])
    return row


METRIC_COLUMNS = (
    [f"max_tip_last20_{j}" for j in DIRECTIONS] + [f"settling_{j}" for j in DIRECTIONS]
    + [f"{m}_{j}" for m in ("peak_force", "rms_force", "chattering", "command_chattering")
       for j in DIRECTIONS]
    + ["final_energy"])
