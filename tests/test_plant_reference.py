"""Each fast path of plant/riser.py equals its readable reference in plant/reference.py."""
import numpy as np
import pytest
from scipy import sparse

from plant import EXPLICIT, IMEX, RiserModel, RiserParameters
from plant import reference as ref

RTOL = 1e-12


def random_state(model, amplitude, seed):
    rng = np.random.default_rng(seed)
    q = amplitude * rng.standard_normal(model.q.shape)
    v = amplitude * rng.standard_normal(model.q.shape)
    q[:, 0] = v[:, 0] = 0.0
    return q, v


def assert_close(fast, reference, scale):
    """Equal to RTOL relative to ``scale``, the size of the terms that are summed."""
    np.testing.assert_allclose(fast, reference, rtol=0, atol=RTOL * scale)


@pytest.mark.parametrize("n, amplitude, ei", [(20, 0.1, 1.22e5), (6, 8.0, 1.22e5),
                                              (8, 1.0, 1e12)])
def test_conservative_force_is_the_reference(n, amplitude, ei):
    p = RiserParameters(n_segments=n, EI=ei)
    model = RiserModel(p)
    q, _ = random_state(model, amplitude, n)
    model.set_state(q=q)
    expected = ref.conservative_force(p, q)
    # the nodal force is a difference of segment forces: compare at their size
    scale = (p.T + p.EA) * np.abs(q).max() / (p.L / n) + ei * np.abs(q).max() / (p.L / n)**3
    assert_close(model.conservative_force(), expected, scale)


@pytest.mark.parametrize("amplitude", [0.1, 8.0])
def test_remainder_is_the_reference(amplitude):
    p = RiserParameters(n_segments=12, integrator=IMEX)
    model = RiserModel(p)
    q, _ = random_state(model, amplitude, 5)
    model.set_state(q=q)
    fast = model._remainder().copy()
    fast[:2] /= p.L / 12                # d, e rows are kept times dz
    fast[:, 0] = 0.0
    expected = ref.remainder_force(p, q)
    assert_close(fast, expected, np.abs(expected).max())


@pytest.mark.parametrize("integrator", [EXPLICIT, IMEX])
@pytest.mark.parametrize("seed", [0, 1])
def test_tip_loads_are_the_reference(integrator, seed):
    p = RiserParameters(n_segments=10, model_uncertainty=0.3, vessel_disturbance=1.7,
                        integrator=integrator)
    model = RiserModel(p)
    q, v = random_state(model, 2.0, seed)
    model.set_state(q=q, v=v, t=3.7)
    gamma, theta = ref.tip_loads(p, q, v, 3.7)
    assert_close(model.tip_load(), gamma + theta, np.abs(gamma).max() + p.T * 2.0)


@pytest.mark.parametrize("relative", [0.0, 1.0, 0.4])
def test_current_load_is_the_reference(relative):
    p = RiserParameters(n_segments=10, drag_relative_velocity=relative, current_load=1.3,
                        current_heading=0.7)
    model = RiserModel(p)
    _, v = random_state(model, 0.5, 2)
    model._drag(4.2, v[:2].ravel() if relative else None)
    expected = ref.current_load(p, v if relative else np.zeros_like(v), 4.2)
    inv_mass = np.zeros(11)
    inv_mass[1:] = 1.0 / ref.lumped_masses(p)[1:]
    assert_close(model._ws.w, expected * inv_mass * model._half_dt,
                 np.abs(expected * inv_mass).max() * model._half_dt)


def test_linear_flow_is_the_reference():
    p = RiserParameters(n_segments=8, integrator=IMEX)
    model = RiserModel(p)
    q, v = random_state(model, 1.0, 4)
    model.set_state(q=q, v=v)
    transverse, axial = model.linear_stiffness()
    m = 9
    t = sparse.diags([transverse[0], transverse[1, :m - 1], transverse[2, :m - 2],
                      transverse[1, :m - 1], transverse[2, :m - 2]], [0, 1, 2, -1, -2])
    a = sparse.diags([axial[0], axial[1, :m - 1], axial[1, :m - 1]], [0, 1, -1])
    k = sparse.block_diag([t, t, a]).toarray()
    dt = 2.0 * model._half_dt
    q_new, v_new = ref.linear_flow(p, q, v, dt, k)
    model._linear_flow()
    assert_close(model.q, q_new, np.abs(q).max())
    assert_close(model.v, v_new, np.abs(v).max() + np.abs(q).max() / dt)


@pytest.mark.parametrize("relative", [0.0, 1.0])
def test_one_explicit_step_is_the_reference_verlet_step(relative):
    """One internal step with every load on: Gamma, Theta, the current and a tip force."""
    p = RiserParameters(n_segments=10, drag_relative_velocity=relative, current_load=2.0)
    model = RiserModel(p)
    q, v = random_state(model, 1.0, 7)
    u = [3e5, -2e5, 1e5]
    model.set_state(q=q, v=v, t=1.3)
    dt = model.dt_internal
    model.step(u, dt)
    q_new, v_new = ref.verlet_step(p, q, v, 1.3, u, dt)
    assert_close(model.q, q_new, np.abs(q).max())
    assert_close(model.v, v_new, np.abs(v).max())
