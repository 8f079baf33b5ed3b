"""A scenario's end restores a parameter set from two sources to the last of them.

The gain's k is bound by an .ssv file (-0.5), then set again by --param
(Settings.params: -0.25); a scenario sets -2 at 1 s and ends at 1.5 s. At the end k
returns to -0.25, the value it had before the scenario, neither the .ssv's nor the
FMU's start value (2).
"""
import numpy as np
import pytest

from ssp.cosim import Settings, simulate
from ssp.cosim.master import check_scenario
from ssp.cosim.scenario import parse_scenario
from ssp.description.plans import Override
from ssp.description.ssd import load_system
from systems import write_loop_ssd

SSV, PARAM, SCENARIO, X0 = -0.5, -0.25, -2.0, 1.0


@pytest.fixture
def loop(tmp_path, test_fmus):
    (tmp_path / "gain.ssv").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
        ' version="1.0" name="g"><ssv:Parameters>'
        f'<ssv:Parameter name="k"><ssv:Real value="{SSV!r}"/></ssv:Parameter>'
        '</ssv:Parameters></ssv:ParameterSet>\n')
    return load_system(write_loop_ssd(
        tmp_path, test_fmus, k=None, gain_binding='<ssd:ParameterBinding source="gain.ssv"/>'))


def settings(**extra):
    scenario = parse_scenario({"defaults": {"model": "gain", "action": "override"},
                               "events": [{"time": 1.0, "variable": "k", "value": SCENARIO}],
                               "end": 1.5}, "s.json")
    return Settings(params=[Override("gain", "k", repr(PARAM), f"--param gain.k={PARAM!r}")],
                    scenario=scenario, **extra)


def test_the_end_restores_the_param_value_not_the_ssv_one(loop):
    events = check_scenario(settings().scenario, loop, settings())
    assert [(c, v.name, value) for c, v, value in events[15]] == [("gain", "k", PARAM)]


def test_the_run_steps_with_the_param_value_after_the_end(loop):
    """Jacobi: y_{k+1} = k_k x_k, k = -0.25 (--param), -2 from 1.0 s to 1.5 s, -0.25 again."""
    rec = simulate(loop, settings(algorithm="jacobi"))
    h = np.diff(rec.time)
    gains = [PARAM] * 10 + [SCENARIO] * 5 + [PARAM] * 5
    x, y = [X0], [0.0]
    for k in range(20):
        x, y = x + [x[-1] + h[k] * y[-1]], y + [gains[k] * x[-1]]
    assert np.array_equal(rec.column("integrator.y"), x)
    assert np.array_equal(rec.column("gain.y"), y)
