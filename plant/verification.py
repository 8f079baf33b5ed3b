"""The plant against analytic answers: ``python -m plant.verification`` prints the figures.

The free system (no Gamma, Theta, Phi, no force) at small amplitude is a string (or an
axial bar) with a tip mass: x tan x = rho L / m gives the fundamental, period
2 pi L / (c x) with c = sqrt(T / rho) transverse and sqrt(EA / rho) axial. A constant tip
force F gives the static offsets F L / T and F L / EA.
The tests in tests/test_plant_riser.py assert on the same quantities.
"""
from __future__ import annotations

import argparse
import math

import numpy as np
from scipy.optimize import brentq

from .parameters import RiserParameters
from .riser import RiserModel

#: the load switches that make the system free (conservative)
FREE = dict(vessel_disturbance=0.0, model_uncertainty=0.0, current_load=0.0)


def tip_mass_root(p: RiserParameters | None = None) -> float:
    """Root x = kL of x tan x = rho L / m (string or bar with a tip mass)."""
    p = p or RiserParameters()
    return brentq(lambda x: x * math.tan(x) - p.rho * p.L / p.m, 1e-9, 1.5)


def analytic_periods(p: RiserParameters | None = None) -> tuple[float, float]:
    """Fundamental periods (transverse, axial) of the free riser with its vessel, s."""
    p = p or RiserParameters()
    x = tip_mass_root(p)
    return (2 * math.pi * p.L / (math.sqrt(p.T / p.rho) * x),
            2 * math.pi * p.L / (math.sqrt(p.EA / p.rho) * x))


def run(model: RiserModel, t_end: float, h: float, force=(0.0, 0.0, 0.0)):
    """Times, tip deflections (K+1, 3) and energies from the model's current state."""
    n = int(round(t_end / h))
    force = np.asarray(force, dtype=float)
    times = model.t + np.arange(n + 1) * h
    tips = np.empty((n + 1, 3))
    energy = np.empty(n + 1)
    tips[0], energy[0] = model.tip(), model.energy()
    for k in range(1, n + 1):
        model.step(force, h)
        tips[k], energy[k] = model.tip(), model.energy()
    return times, tips, energy


def crossing_period(t: np.ndarray, x: np.ndarray, min_crossings: int = 6) -> float:
    """Period from linearly interpolated zero crossings (both directions), least squares
    over at least ``min_crossings`` of them."""
    idx = np.flatnonzero(np.sign(x[:-1]) * np.sign(x[1:]) < 0)
    if len(idx) < max(3, min_crossings):
        raise ValueError("too few zero crossings to measure a period")
    tc = t[idx] - x[idx] * (t[idx + 1] - t[idx]) / (x[idx + 1] - x[idx])
    return 2.0 * np.polyfit(np.arange(len(tc)), tc, 1)[0]


def free_run(n_segments: int, t_end: float = 160.0, h: float = 0.06, offset: float = 0.01,
             **overrides):
    """The free system from the paper's initial shape scaled to ``offset``."""
    params = RiserParameters(n_segments=n_segments, initial_tip_offset=offset,
                             **{**FREE, **overrides})
    return params, run(RiserModel(params), t_end, h)


def period_errors(params: RiserParameters, result) -> tuple[float, float]:
    """Relative errors of the measured transverse (d) and axial (f) tip periods."""
    t, tips, _ = result
    t_d, t_f = analytic_periods(params)
    return (abs(crossing_period(t, tips[:, 0]) - t_d) / t_d,
            abs(crossing_period(t, tips[:, 2]) - t_f) / t_f)


def energy_drift(result, t_end: float = 120.0) -> float:
    """max |E(t) - E(0)| / E(0) over the first ``t_end`` seconds."""
    t, _, energy = result
    window = t <= t[0] + t_end + 1e-9
    return float(np.abs(energy[window] - energy[0]).max() / energy[0])


def static_offsets(force, n_segments: int = 20, periods: int = 4, h: float = 0.06,
                   **overrides):
    """Tip offsets under a constant tip force, averaged from rest over whole periods,
    and the linear theory F L / T (transverse) and F L / EA (axial)."""
    params = RiserParameters(n_segments=n_segments, initial_tip_offset=0.0,
                             **{**FREE, **overrides})
    t_d, t_f = analytic_periods(params)
    t, tips, _ = run(RiserModel(params), periods * max(t_d, t_f) + 1.0, h, force)
    mean = np.empty(3)
    for j, period in enumerate((t_d, t_d, t_f)):
        window = t <= periods * period
        mean[j] = np.trapezoid(tips[window, j], t[window]) / t[window][-1]
    force = np.asarray(force, dtype=float)
    theory = force * params.L / np.array([params.T, params.T, params.EA])
    return mean, theory


def report(grids=(10, 20, 40, 80), **overrides) -> list[str]:
    """The verification table as text lines."""
    params = RiserParameters(**overrides)
    t_d, t_f = analytic_periods(params)
    lines = [f"analytic periods: transverse {t_d:.4f} s, axial {t_f:.4f} s "
             f"(x = kL = {tip_mass_root(params):.6f})",
             "| segments | period error d | period error f | energy drift, 120 s |",
             "|---|---|---|---|"]
    for n in grids:
        p, result = free_run(n, **overrides)
        err_d, err_f = period_errors(p, result)
        lines.append(f"| {n} | {err_d:.2e} | {err_f:.2e} | {energy_drift(result):.2e} |")
    force = (2e5, -1e5, 3e5)
    mean, theory = static_offsets(force, **overrides)
    lines.append(f"static tip offsets under F = {force} N: time average "
                 f"{np.array2string(mean, precision=4)} m, linear theory "
                 f"{np.array2string(theory, precision=4)} m")
    return lines


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m plant.verification",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--grids", default="10,20,40,80",
                        help="comma-separated segment counts (default: %(default)s)")
    parser.add_argument("--integrator", type=int, choices=(0, 1), default=0,
                        help="0: explicit velocity Verlet (default), 1: IMEX")
    args = parser.parse_args(argv)
    grids = [int(g) for g in args.grids.split(",")]
    print("\n".join(report(grids, integrator=args.integrator)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
