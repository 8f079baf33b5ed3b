"""What may change mid-run reaches the compiled plant step: the step size and a state set
between two steps (the plant's parameters are fixed: see tests/test_actuator_midrun.py for
the list of tunable ones). kernel = 1 beside kernel = 0 at every following step, within
tests/test_plant_kernel.py's bound for a run (1e-9 relative)."""
import numpy as np
import pytest

import ckernel
from plant import IMEX, DivergenceError, RiserModel, RiserParameters
from plant.riser import KERNEL_SOURCE

pytestmark = pytest.mark.skipif(ckernel.load(KERNEL_SOURCE)[0] is None,
                                reason="no C compiler and no compiled plant kernel")

# the default current heads at 45 degrees, so that its d and e parts are equal: a heading
# of its own tells them apart
CASES = [{}, {"integrator": IMEX}, {"drag_relative_velocity": 1.0},
         {"current_heading": 0.3, "drag_relative_velocity": 0.5}]


def pair(**extra):
    models = [RiserModel(RiserParameters(n_segments=12, kernel=k, **extra)) for k in (0, 1)]
    assert [m.kernel_in_use for m in models] == ["numpy", "compiled"]
    return models


def assert_close(models):
    a, b = (m.outputs() for m in models)
    assert models[1].t == models[0].t
    assert models[1].dt_last == models[0].dt_last
    assert float(np.abs(a - b).max() / np.abs(a).max()) <= 1e-9


@pytest.mark.parametrize("extra", CASES)
def test_a_new_step_size_mid_run_reaches_the_compiled_step(extra):
    models = pair(**extra)
    rng = np.random.default_rng(31)
    # 0.06 in the last bits otherwise, as a master's t_{k+1} - t_k comes: the same
    # internal step up to rounding is the previous one (dt_last equal to the bit)
    for h in [0.06] * 5 + [0.02] * 5 + [0.06, 0.1, 0.03, 0.5] * 3 \
            + [0.06, 0.06000000000000001, 0.059999999999999994, 0.06]:
        force = rng.normal(scale=1e5, size=3)
        for m in models:
            m.step(force, h)
        assert_close(models)


@pytest.mark.parametrize("extra", CASES)
def test_a_state_set_mid_run_reaches_the_compiled_step(extra):
    models = pair(**extra)
    rng = np.random.default_rng(37)
    for k in range(20):
        if k == 10:
            q = models[0].q.copy()
            q[:, 1:] += rng.normal(scale=0.5, size=q[:, 1:].shape)
            v = rng.normal(scale=0.2, size=q.shape)
            v[:, 0] = 0.0
            t = models[0].t + 1.0
            for m in models:
                m.set_state(q=q, v=v, t=t)
        force = rng.normal(scale=1e5, size=3)
        for m in models:
            m.step(force, 0.06)
        assert_close(models)


@pytest.mark.parametrize("j", [0, 1, 2])
@pytest.mark.parametrize("extra", CASES)
def test_a_divergence_after_a_change_of_step_is_reported_in_both_paths(extra, j):
    """A force too large for the state, in one direction: both paths stop with a
    DivergenceError at the same time, whichever integrator."""
    models = pair(**extra)
    for m in models:
        m.step([1e5, 0.0, 0.0], 0.06)
    force = [0.0, 0.0, 0.0]
    force[j] = 1e308
    times = []
    for m in models:
        with pytest.raises(DivergenceError) as caught:
            m.step(force, 0.05)
        times.append(caught.value.time)
    assert times[1] == times[0]


@pytest.mark.parametrize("h", [0.0, -0.06])
def test_a_step_size_not_positive_is_refused_by_both_paths(h):
    models = pair()
    for m in models:
        m.step([1e5, 0.0, 0.0], 0.06)
    for m in models:
        with pytest.raises(ValueError, match="'step'"):
            m.step([1e5, 0.0, 0.0], h)
    assert_close(models)
    assert models[1].t == 0.06


@pytest.mark.parametrize("extra", CASES[:2])
def test_a_force_changed_in_one_direction_reaches_the_compiled_step(extra):
    """Forces that change in one direction only, to the value another direction holds:
    the compiled step must see that the force changed."""
    models = pair(**extra)
    forces = [[1e5, 2e5, 3e5], [1e5, 2e5, 1e5], [1e5, 1e5, 1e5], [3e5, 1e5, 1e5],
              [3e5, 3e5, 1e5], [3e5, 3e5, 3e5], [1e5, 3e5, 3e5]]
    for force in forces:
        for m in models:
            m.step(force, 0.06)
        assert_close(models)


@pytest.mark.parametrize("integrator", [0, IMEX])
def test_a_large_deflection_takes_the_same_internal_step_in_both_paths(integrator):
    """At a 400 m tip offset the nonlinear remainder's step limit (IMEX's) falls below the
    explicit integrator's stability limit: each path must apply it to IMEX only."""
    models = pair(initial_tip_offset=400.0, integrator=integrator)
    for _ in range(5):
        for m in models:
            m.step([1e5, -1e5, 1e5], 0.06)
        assert_close(models)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
@pytest.mark.parametrize("j", [0, 1, 2])
def test_a_non_finite_force_mid_run_is_named_by_both_paths(j, bad):
    models = pair()
    for m in models:
        m.step([1e5, 0.0, 0.0], 0.06)
    force = [1e5, 0.0, 0.0]
    force[j] = bad
    for m in models:
        with pytest.raises(ValueError, match=f"force_{'def'[j]}"):
            m.step(force, 0.06)
    assert_close(models)
