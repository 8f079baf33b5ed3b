"""A shipped scenario file runs unchanged in libcosim (its scenario manager) and gives
the same signals as our master in Jacobi mode (libcosim's algorithm)."""
import numpy as np
import pytest

from ssp.riser.crosscheck import run_libcosim
from ssp.cosim import Settings, Simulation
from ssp.cosim.scenario import read_scenario
from ssp.riser import shipped_scenarios
from ssp.description.ssd import load_system

pytest.importorskip("libcosimpy")
pytestmark = pytest.mark.integration

STOP = 54.0  # past the fault at 50 s (applied at 50.04 s) of fault_d_50s.json


def test_fault_scenario_agrees_with_libcosim(riser_folder):
    ssd = riser_folder("riser_lc_scenario")
    path = shipped_scenarios()["fault_d_50s"]
    system = load_system(ssd)
    settings = Settings(algorithm="jacobi", stop=STOP, scenario=read_scenario(path))
    with Simulation(system, settings) as sim:
        ours = sim.run()
    with Simulation(system, Settings(algorithm="jacobi", stop=STOP)) as sim:
        plain = sim.run()
    outputs = sorted({(c.start_element, c.start_connector) for c in system.connections})
    theirs = run_libcosim(ssd, sim.n_steps, outputs, scenario=path)
    for comp, var in outputs:
        mine, ref = ours.column(f"{comp}.{var}"), theirs[(comp, var)]
        scale = float(np.max(np.abs(ref))) or 1.0
        error = float(np.max(np.abs(mine - ref))) / scale
        assert error < 1e-9, f"{comp}.{var}: {error:.3g}"
    # and the scenario made a difference there: healthy actuator, then the fault from 50.04 s
    force = ours.column("actuator.force_d")
    assert not np.array_equal(force, plain.column("actuator.force_d"))
    k = 834  # 50.04 s, the first communication point at or after 50 s
    np.testing.assert_array_equal(force[: k + 1], ours.column("actuator.backlash_d")[: k + 1])
    assert np.max(np.abs(force[k + 1:] - ours.column("actuator.backlash_d")[k + 1:])) > 1e4
