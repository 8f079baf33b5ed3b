"""Closed loop in-process: controller -> actuator -> plant cores, the paper scenario.

Per communication step (h = 0.06 s, 200 s): the controller reads the plant outputs at t,
the actuator steps with the command held, the plant steps with the actuator force held.
"""
import numpy as np
import pytest

import actuator
import plant
from controller import make_controller

H = 0.06
STOP = 200.0
LAST = int(round(20.0 / H))

pytestmark = pytest.mark.slow


def closed_loop(variant, plant_params=None, controller_params=None):
    """(tip history (n, 3), force history (n, 3)) of one run."""
    riser = plant.RiserModel(plant.RiserParameters(**(plant_params or {})))
    act = actuator.Actuator(actuator.ActuatorParameters())
    ctl = make_controller(variant, controller_params or {})
    ctl.reset(0.0)
    n = int(round(STOP / H))
    tips, forces = np.empty((n + 1, 3)), np.empty((n, 3))
    tips[0] = riser.outputs()[:3]
    for k in range(n):
        t = k * H
        ctl.step(t, H, np.asarray(riser.outputs()[:12]))
        act.step(ctl.command, H, t_start=t)
        riser.step(act.force, H)
        forces[k] = act.force
        tips[k + 1] = riser.outputs()[:3]
        assert np.all(np.isfinite(ctl.monitors()))
    return tips, forces


def last_max(tips):
    return np.abs(tips[-LAST:]).max(axis=0)


@pytest.fixture(scope="module")
def default_runs():
    """The plant's default scenario: the paper's disturbances and faults and the current
    load; the uncontrolled tip keeps swinging at about 4 m as in the paper's Fig. 2."""
    return {v: closed_loop(v) for v in
            ("none", "afftc", "afftc_nonsmooth", "afftc_no_inverse", "pd")}


@pytest.fixture(scope="module")
def calm_runs():
    """The same without the distributed current load (Phi = 0)."""
    return {v: closed_loop(v, {"current_load": 0.0}) for v in ("none", "afftc")}


def test_every_variant_stays_finite_and_bounded(default_runs):
    for variant, (tips, forces) in default_runs.items():
        assert np.all(np.isfinite(tips)) and np.all(np.isfinite(forces)), variant
        assert np.abs(tips).max() < 5.0, variant
        if variant != "none":
            first = np.abs(tips[:LAST]).max(axis=0)
            assert np.all(last_max(tips) < first), variant


def test_afftc_reduces_the_offset_below_no_control(default_runs, calm_runs):
    # measured (last 20 s): default scenario none 4.60 / 4.60 / 4.04 m, afftc 0.77 / 0.77 /
    # 0.077 m; Phi = 0: none 4.44 / 4.44 / 4.04 m, afftc 0.65 / 0.65 / 0.058 m
    for runs, transverse in ((default_runs, 0.2), (calm_runs, 0.2)):
        none, afftc = last_max(runs["none"][0]), last_max(runs["afftc"][0])
        assert np.all(afftc[:2] < transverse * none[:2]), (afftc, none)
        assert afftc[2] < 0.05 * none[2], (afftc, none)


def test_afftc_transverse_decay_is_slow_but_monotone(default_runs):
    # the paper's k_d = 1.6e7 N s/m overdamps the vessel against the riser spring T/L:
    # the transverse offset creeps down with a time constant of order 100 s
    d = np.abs(default_runs["afftc"][0][:, 0])
    windows = d[: (len(d) // LAST) * LAST].reshape(-1, LAST).max(axis=1)
    assert np.all(np.diff(windows) < 0.0)


def test_pd_holds_the_tip_near_zero(default_runs):
    # residual bounded by the backlash dead band: eta * 3e5 N / (m omega_n^2) = 0.0625 m
    assert np.all(last_max(default_runs["pd"][0]) < 0.15)


def test_backlash_inverse_matters_axially(default_runs):
    with_inverse = last_max(default_runs["afftc"][0])
    without = last_max(default_runs["afftc_no_inverse"][0])
    assert without[2] > 2.0 * with_inverse[2]


def test_smooth_and_nonsmooth_inverse_perform_alike(default_runs):
    # with P = 20 s/N and rates of pi in kN/s, G_r is a step almost always (see README)
    smooth, nonsmooth = default_runs["afftc"], default_runs["afftc_nonsmooth"]
    np.testing.assert_allclose(last_max(nonsmooth[0]), last_max(smooth[0]), rtol=0.1)
    tv = [np.abs(np.diff(f, axis=0)).sum(axis=0) / STOP for _, f in (smooth, nonsmooth)]
    np.testing.assert_allclose(tv[1], tv[0], rtol=0.1)
