"""The paper system with the native editions against the pythonfmu editions.

Each native FMU runs the same C kernel as its pythonfmu edition with kernel = 1, around
a set-up written in C instead of numpy; the whole closed loop agrees output by output,
step by step, to 1e-12 relative to each signal's largest magnitude.
"""
import numpy as np
import pytest

import ssp
from ssp.cosim.scenario import read_scenario
from ssp.riser import HERE

pytestmark = pytest.mark.integration

TOLERANCE = 1e-12


def _run(riser_folder, fmus, stop, swaps=None, params=(), scenario=None):
    system = ssp.load_system(riser_folder("native_system"))
    for component, fmu in (swaps or {}).items():
        system = system.with_source(component, fmus[fmu])
    settings = ssp.Settings(stop=stop, params=[ssp.Override.parse(p) for p in params],
                            scenario=scenario)
    return ssp.simulate(system, settings)


def _disagreement(a, b) -> tuple[float, str]:
    worst, where = 0.0, ""
    assert a.names == b.names
    for name in a.names:
        x, y = a.column(name), b.column(name)
        scale = max(float(np.max(np.abs(x))), 1e-300)
        d = float(np.max(np.abs(x - y))) / scale
        if d > worst:
            worst, where = d, name
    return worst, where


NATIVE = {"plant": "riser_plant", "actuator": "actuator", "controller": "afftc"}


@pytest.mark.parametrize("params", [
    (),
    ("plant.integrator=1",),
    ("actuator.stuck_d=1", "actuator.stuck_start_d=20", "actuator.lag_time_constant_e=0.5",
     "actuator.force_limit_f=2e5"),
], ids=["paper", "imex", "faults"])
def test_native_closed_loop_equals_the_pythonfmu_one(riser_folder, built_fmus, native_fmus,
                                                     params):
    reference = _run(riser_folder, built_fmus, 60.0, params=params)
    native = _run(riser_folder, native_fmus, 60.0, NATIVE, params)
    assert native.rows == reference.rows == 1001
    worst, where = _disagreement(reference, native)
    assert worst <= TOLERANCE, f"{where}: {worst:.3g} relative"


def test_native_closed_loop_follows_a_scenario_like_the_pythonfmu_one(
        riser_folder, built_fmus, native_fmus):
    """The actuator retuned mid-run: a fault at 50 s, effectiveness 0.3 at 80 s, stuck
    at 120 s (scenarios/combined.json), through the native edition's fmi2SetReal of
    tunable parameters between steps."""
    scenario = read_scenario(HERE / "scenarios" / "combined.json")
    reference = _run(riser_folder, built_fmus, 130.0, scenario=scenario)
    native = _run(riser_folder, native_fmus, 130.0, NATIVE, scenario=scenario)
    worst, where = _disagreement(reference, native)
    assert worst <= TOLERANCE, f"{where}: {worst:.3g} relative"
    stuck = native.column("actuator.force_d")[native.time >= 121.0]
    assert np.all(stuck == stuck[0])


@pytest.mark.parametrize("variant", ["afftc_nonsmooth", "afftc_no_inverse", "pd", "none"])
def test_every_native_controller_variant_equals_its_pythonfmu_edition(
        riser_folder, built_fmus, native_fmus, variant):
    reference = _run(riser_folder, built_fmus, 30.0, {"controller": variant})
    native = _run(riser_folder, native_fmus, 30.0, {**NATIVE, "controller": variant})
    worst, where = _disagreement(reference, native)
    assert worst <= TOLERANCE, f"{where}: {worst:.3g} relative"
