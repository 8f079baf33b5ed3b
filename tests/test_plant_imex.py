"""The IMEX integrator of the riser plant: its linear part, its step, its stability, and
its agreement with the explicit integrator (the physics tests of test_plant_riser.py run
with both)."""
import math

import numpy as np
import pytest
from scipy import sparse

from plant import EXPLICIT, IMEX, RiserModel, RiserParameters
from test_plant_riser import FREE, analytic_periods, crossing_period, run


def dense_stiffness(model: RiserModel) -> np.ndarray:
    """The (3(N+1))^2 block-diagonal K from the bands of ``linear_stiffness``."""
    transverse, axial = model.linear_stiffness()
    m = model.n_segments + 1
    t = sparse.diags([transverse[0], transverse[1, :m - 1], transverse[2, :m - 2],
                      transverse[1, :m - 1], transverse[2, :m - 2]], [0, 1, 2, -1, -2])
    a = sparse.diags([axial[0], axial[1, :m - 1], axial[1, :m - 1]], [0, 1, -1])
    return sparse.block_diag([t, t, a]).toarray()


@pytest.mark.parametrize("n, ei", [(6, 1.22e5), (20, 1.22e5), (8, 1e12)])
def test_linear_stiffness_is_the_small_amplitude_force(n, ei):
    """-K q is the conservative force in the limit of small deflections (the nonlinear
    terms are O(slope) relative); a stiff riser checks the bending bands."""
    model = RiserModel(RiserParameters(n_segments=n, EI=ei, integrator=IMEX, **FREE))
    q = 1e-7 * np.random.default_rng(n).standard_normal(model.q.shape)
    q[:, 0] = 0.0
    model.set_state(q=q)
    force = model.conservative_force()
    linear = -(dense_stiffness(model) @ q.ravel()).reshape(q.shape)
    np.testing.assert_allclose(linear, force, rtol=0, atol=1e-6 * np.abs(force).max())
    # K is symmetric positive semi-definite, node 0 (pinned) decoupled
    k = dense_stiffness(model)
    np.testing.assert_array_equal(k, k.T)
    assert np.linalg.eigvalsh(k).min() > -1e-9 * np.abs(k).max()
    assert not k[[0, n + 1, 2 * (n + 1)]].any()


@pytest.mark.parametrize("amplitude", [0.1, 8.0])
def test_remainder_plus_linear_force_is_the_conservative_force(amplitude):
    """The split is exact: -K q plus the explicit remainder is -dV/dq at any amplitude."""
    model = RiserModel(RiserParameters(n_segments=12, integrator=IMEX, **FREE))
    q = amplitude * np.random.default_rng(3).standard_normal(model.q.shape)
    q[:, 0] = 0.0
    model.set_state(q=q)
    force = model.conservative_force()
    remainder = model._remainder().copy()
    remainder[:2] /= model._dz          # d, e rows are kept times dz
    remainder[:, 0] = 0.0
    linear = -(dense_stiffness(model) @ q.ravel()).reshape(q.shape)
    np.testing.assert_allclose(linear + remainder, force, rtol=0,
                               atol=1e-13 * np.abs(force).max())


@pytest.mark.parametrize("n", [20, 80])
def test_both_integrators_agree_on_the_analytic_periods(n):
    """Within 0.5 % of x tan x = rho L / m and of each other."""
    t_d, t_f = analytic_periods()
    periods = {}
    for integrator in (EXPLICIT, IMEX):
        model = RiserModel(RiserParameters(n_segments=n, initial_tip_offset=0.01,
                                           integrator=integrator, **FREE))
        t, tips, _ = run(model, 160.0, 0.06)
        periods[integrator] = np.array([crossing_period(t, tips[:, 0]),
                                        crossing_period(t, tips[:, 2])])
        np.testing.assert_allclose(periods[integrator], [t_d, t_f], rtol=5e-3)
    np.testing.assert_allclose(periods[IMEX], periods[EXPLICIT], rtol=5e-3)


def test_imex_conserves_the_energy_of_the_linear_system():
    """The implicit midpoint rule conserves v.M v/2 + q.K q/2 exactly; at 0.01 m the
    discrete energy is that up to O(slope^2) ~ 1e-10."""
    model = RiserModel(RiserParameters(initial_tip_offset=0.01, integrator=IMEX, **FREE))
    _, _, energy = run(model, 120.0, 0.06)
    assert np.abs(energy - energy[0]).max() / energy[0] < 1e-8


def test_imex_is_stable_far_above_the_explicit_limit():
    """80 segments: the explicit limit is 0.0065 s; IMEX steps 0.5 s (77 times that)
    for 200 s and stays bounded with its energy."""
    params = RiserParameters(n_segments=80, initial_tip_offset=0.01, integrator=IMEX,
                             implicit_step=0.5, **FREE)
    model = RiserModel(params)
    explicit = RiserModel(RiserParameters(n_segments=80, **FREE))
    _, tips, energy = run(model, 200.0, 0.5)
    assert model.dt_last == 0.5 and explicit.dt_internal < 0.5 / 50
    assert np.isfinite(tips).all()
    assert np.abs(energy - energy[0]).max() / energy[0] < 1e-6
    assert np.abs(tips).max() < 0.0101


@pytest.mark.parametrize("n", [100, 500])
def test_imex_step_is_set_by_accuracy_and_the_remainder(n):
    """Paper scenario: the step is implicit_step until the explicit remainder's limit,
    about 1/sqrt(strain + slope) ~ 9 times the wave-speed limit, takes over."""
    params = RiserParameters(n_segments=n, integrator=IMEX)
    model = RiserModel(params)
    explicit = RiserModel(RiserParameters(n_segments=n))
    model.step(np.zeros(3), 0.06)
    limit = params.stability_safety * model._remainder_limit()
    assert model.dt_last <= min(params.implicit_step, limit) * (1 + 1e-9)
    assert model.dt_last > 0.6 * min(params.implicit_step, limit)
    assert model.dt_last > 5 * explicit.dt_internal


def test_imex_paper_scenario_follows_the_explicit_one():
    """60 s of the paper scenario (20 segments): the tips agree to 1e-3 m of 4 m."""
    tips = {}
    for integrator in (EXPLICIT, IMEX):
        model = RiserModel(RiserParameters(integrator=integrator))
        _, tips[integrator], _ = run(model, 60.0, 0.06)
    assert np.abs(tips[IMEX] - tips[EXPLICIT]).max() < 1e-3


def test_imex_fine_grid_paper_scenario_is_stable():
    """400 segments, 30 s of the paper scenario: finite, the swing where it should be."""
    model = RiserModel(RiserParameters(n_segments=400, integrator=IMEX))
    t, tips, _ = run(model, 30.0, 0.06)
    assert np.isfinite(tips).all()
    assert 3.0 < np.abs(tips[:, 0]).max() < 5.0
    assert math.isfinite(model.energy())
