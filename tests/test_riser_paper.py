"""The paper's claims (section IV, Figs. 2-3) on the full 200 s scenario, as far as they hold.

Each run takes a few seconds; the module is marked slow. The numbers these tests pin
down are in the README (the compare table and the chattering finding).
"""
import functools

import numpy as np
import pytest

from ssp.riser import metrics
from ssp.riser import DEFAULT_SSD
from ssp.cosim import Settings, simulate
from ssp.description.ssd import load_system, read_ssv
from ssp.description import Override

pytestmark = [pytest.mark.slow, pytest.mark.integration]

SMALL_P = {"1e-4": "0.0001", "1e-6": "0.000001"}


@pytest.fixture(scope="module")
def run(riser_folder):
    ssd = riser_folder("paper")

    @functools.lru_cache(maxsize=None)
    def run_variant(variant, ssv="paper.ssv", p=None):
        system = load_system(ssd).with_source("controller", ssd.parent / "resources" /
                                              f"{variant}.fmu")
        pset = read_ssv(DEFAULT_SSD.parent / ssv)
        system = system.with_bindings({c.name: (pset,) for c in system.components})
        params = [Override("controller", f"P_{j}", p) for j in "def"] if p else []
        rec = simulate(system, Settings(params=params))
        columns = {n: rec.column(n) for n in rec.names}
        return rec.time, columns, metrics.run_metrics(rec.time, columns)
    return run_variant


def window_maxima(t, x, width=20.0):
    return np.array([np.max(np.abs(x[(t >= a) & (t < a + width)]))
                     for a in np.arange(0.0, t[-1] - 1e-9, width)])


def test_without_control_the_tip_keeps_swinging_at_4_m(run):
    # the paper's Fig. 2 (no current load given in the paper): about 4 m, slowly growing
    t, cols, m = run("none", "paper_no_current.ssv")
    for j in "def":
        assert 3.8 < m[f"max_tip_last20_{j}"] < 5.0
        w = window_maxima(t, cols[f"plant.tip_{j}"])
        assert w[-1] >= w[0] - 0.05
    assert m["settling_d"] == np.inf and m["settling_f"] == np.inf
    # the paper scenario adds the project's ocean current: still swinging at about 4 m
    t, cols, m = run("none")
    for j in "def":
        assert 3.5 < m[f"max_tip_last20_{j}"] < 6.0
        assert m[f"settling_{j}"] == np.inf


def test_afftc_converges_axial_first(run):
    t, cols, m = run("afftc")
    for j in "def":
        w = window_maxima(t, cols[f"plant.tip_{j}"])
        assert w[-1] < 0.25 * w[0]  # from 4 m to below 1 m
    for j in "de":
        w = window_maxima(t, cols[f"plant.tip_{j}"])
        assert np.all(np.diff(w) < 0)  # steadily converging
    # the axial offset is inside 0.5 m first; the transverse ones not yet at 200 s
    assert m["settling_f"] < 70.0
    assert m["settling_f"] < m["settling_d"] and m["settling_f"] < m["settling_e"]
    assert m["max_tip_last20_f"] < 0.1
    assert np.all(np.isfinite(cols["plant.energy"]))


def test_chattering_smooth_inverse_at_paper_p_equals_nonsmooth(run):
    """At P = 20 s/N the smooth inverse acts as the nonsmooth one (rates are N/s, so
    the smoothing band of pi_dot is ~0.05 N/s wide): same chattering index within 2 %.
    Only a much smaller P smooths the force: the index falls as P falls and is below
    half the paper-P value at P = 1e-6 (d, e)."""
    _, _, smooth = run("afftc")
    _, _, nonsmooth = run("afftc_nonsmooth")
    _, _, p4 = run("afftc", p=SMALL_P["1e-4"])
    _, _, p6 = run("afftc", p=SMALL_P["1e-6"])
    for j in "def":
        ratio = smooth[f"chattering_{j}"] / nonsmooth[f"chattering_{j}"]
        assert 0.98 < ratio < 1.02, (j, ratio)
        assert p6[f"chattering_{j}"] < p4[f"chattering_{j}"] <= 1.001 * smooth[f"chattering_{j}"]
    for j in "de":
        assert p6[f"chattering_{j}"] < 0.5 * smooth[f"chattering_{j}"]
    assert p4["chattering_f"] < 0.8 * smooth["chattering_f"]
    # the smoother inverse keeps the convergence
    for p in (p4, p6):
        assert p["max_tip_last20_d"] < 1.0 and p["max_tip_last20_f"] < 0.5
