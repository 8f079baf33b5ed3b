"""The compiled plant kernel (plant/kernel.c) against the numpy reference path.

From the same state, one communication step of the compiled path equals the numpy one to
1e-12 relative (the largest state or output entry as the scale): the two differ only where
numpy's BLAS forms EA eps = coef_f . dl, the output map and the energy sums in another order,
and where the IMEX solves are written out instead of LAPACK's dpbtrs/dpttrs. Over a run
the difference grows like rounding does, and is bounded here at 1e-9 relative after 30 s.
"""
import numpy as np
import pytest

import ckernel
from plant import IMEX, DivergenceError, RiserModel, RiserParameters
from plant.riser import KERNEL_SOURCE

pytestmark = pytest.mark.skipif(ckernel.load(KERNEL_SOURCE)[0] is None,
                                reason="no C compiler and no compiled plant kernel")

CASES = [
    {},
    {"integrator": IMEX},
    {"drag_relative_velocity": 1.0},
    {"integrator": IMEX, "drag_relative_velocity": 0.5, "current_load": 2.0},
    {"vessel_disturbance": 0.0, "model_uncertainty": 0.0, "current_load": 0.0},
]


def pair(n, **extra):
    models = [RiserModel(RiserParameters(n_segments=n, kernel=k, **extra)) for k in (0, 1)]
    assert [m.kernel_in_use for m in models] == ["numpy", "compiled"]
    return models


def relative(a, b):
    return float(np.abs(a - b).max() / np.abs(a).max())


@pytest.mark.parametrize("extra", CASES)
@pytest.mark.parametrize("n", [2, 20, 37])
def test_one_step_from_the_same_state(n, extra):
    numpy_model, compiled = pair(n, **extra)
    rng = np.random.default_rng(n)
    q = numpy_model.q.copy()
    q[:, 1:] += rng.normal(scale=0.5, size=(3, n))
    v = rng.normal(scale=0.2, size=q.shape)
    v[:, 0] = 0.0
    for model in (numpy_model, compiled):
        model.set_state(q=q, v=v, t=12.3)
    force = [2e5, -1e5, 3e4]
    for model in (numpy_model, compiled):
        model.step(force, 0.06)
    assert compiled.t == numpy_model.t
    assert compiled.dt_last == numpy_model.dt_last
    assert relative(numpy_model._ws.x, compiled._ws.x) <= 1e-12
    assert relative(numpy_model.outputs(), compiled.outputs()) <= 1e-12
    assert compiled.energy() == pytest.approx(numpy_model.energy(), rel=1e-12)


@pytest.mark.parametrize("extra", CASES[:2])
def test_a_run_stays_within_rounding(extra):
    numpy_model, compiled = pair(20, **extra)
    rng = np.random.default_rng(7)
    for _ in range(500):
        force = rng.normal(scale=1e5, size=3)
        for model in (numpy_model, compiled):
            model.step(force, 0.06)
    assert relative(numpy_model._ws.x, compiled._ws.x) <= 1e-9
    assert relative(numpy_model.outputs(), compiled.outputs()) <= 1e-9


def test_divergence_is_reported_with_its_time():
    model = RiserModel(RiserParameters(n_segments=10))
    assert model.kernel_in_use == "compiled"
    model.step([0.0, 0.0, 0.0], 0.06)
    with pytest.raises(DivergenceError, match="non-finite") as caught:
        model.step([1e308, 0.0, 0.0], 0.06)
    assert 0.06 < caught.value.time <= 0.12


def test_kernel_parameter_is_checked():
    with pytest.raises(ValueError, match="kernel"):
        RiserParameters(kernel=2).validate()


@pytest.mark.parametrize("amplitude", [0.0, 0.01, 4.0, 40.0])
def test_imex_step_limit_is_the_numpy_one(amplitude):
    """The compiled step picks the IMEX internal step itself (plant_remainder_limit): it
    is RiserModel._remainder_limit to the last bit, at rest (no limit) and far from it."""
    import ctypes

    model = RiserModel(RiserParameters(n_segments=30, integrator=IMEX,
                                       initial_tip_offset=amplitude))
    lib = model._native.lib
    lib.plant_remainder_limit.restype = ctypes.c_double
    lib.plant_remainder_limit.argtypes = [ctypes.c_void_p]
    for _ in range(5):
        assert lib.plant_remainder_limit(model._native.address) == model._remainder_limit()
        model.step([1e5, -2e5, 3e5], 0.06)


def test_compiled_step_checks_its_inputs():
    model = RiserModel(RiserParameters(n_segments=10))
    with pytest.raises(ValueError, match="force_e"):
        model.step([0.0, float("nan"), 0.0], 0.06)
    with pytest.raises(ValueError, match="shape"):
        model.step([0.0, 0.0], 0.06)
    with pytest.raises(ValueError, match="'step'"):
        model.step([0.0, 0.0, 0.0], float("inf"))
    assert model.t == 0.0
    model.step(["1e5", 0, np.float64(2.0)], 0.06)         # converted as numpy converts them
    twin = RiserModel(RiserParameters(n_segments=10))
    twin.step([1e5, 0.0, 2.0], 0.06)
    assert model.t == twin.t == 0.06
    np.testing.assert_array_equal(model.outputs(), twin.outputs())


def test_divergence_after_a_change_of_step_is_reported_with_its_time():
    model = RiserModel(RiserParameters(n_segments=10))
    model.step([0.0, 0.0, 0.0], 0.06)
    with pytest.raises(DivergenceError, match="non-finite") as caught:
        model.step([1e308, 0.0, 0.0], 0.05)  # a new step size: a new internal step
    dt = model.dt_last
    k = round((caught.value.time - 0.06) / dt)
    assert 1 <= k <= round(0.05 / dt) and caught.value.time == 0.06 + k * dt
    assert model.t == caught.value.time


@pytest.mark.parametrize("kernel", [0, 1])
def test_a_force_of_the_wrong_length_is_named(kernel):
    model = RiserModel(RiserParameters(n_segments=10, kernel=kernel))
    with pytest.raises(ValueError) as error:
        model.step([0.0, 0.0], 0.06)
    assert str(error.value).startswith("force: expected 3 values (force_d, force_e, "
                                       "force_f), ")


@pytest.mark.parametrize("uncertainty", [-1.0, -0.1, 1.0])
def test_model_uncertainty_of_any_sign_and_size(uncertainty):
    """Theta at the tip with its factor negative, -1 and 1 (any finite value is valid)."""
    numpy_model, compiled = pair(20, model_uncertainty=uncertainty)
    for force in ([2e5, -1e5, 3e4], [1e5, 1e5, -2e5]):
        for model in (numpy_model, compiled):
            model.step(force, 0.06)
        assert relative(numpy_model._ws.x, compiled._ws.x) <= 1e-12


def test_the_held_force_is_swapped_one_component_at_a_time():
    """plant_hold compares the new force with the held one component by component: each
    step changes one component, to values equal to another component or to 1."""
    numpy_model, compiled = pair(12)
    forces = [(1.0, 1.0, 3e5), (1.0, 2e5, 3e5), (1.0, 2e5, 2e5), (1.0, 2e5, 5e5),
              (1.0, 1.0, 5e5), (4e5, 1.0, 5e5), (4e5, 1.0, 1.0), (4e5, 3e5, 1.0),
              (4e5, 3e5, 4e5), (4e5, 3e5, 6e5), (3e5, 3e5, 6e5)]
    for force in forces:
        for model in (numpy_model, compiled):
            model.step(list(force), 0.06)
        assert relative(numpy_model._ws.x, compiled._ws.x) <= 1e-12


@pytest.mark.parametrize("extra", CASES[:2])
@pytest.mark.parametrize("direction", [0, 1, 2, "interior"])
@pytest.mark.parametrize("h", [0.06, 0.5])
def test_divergence_time_is_the_numpy_one(extra, direction, h):
    """A force too large for the state to stay finite, in each direction, or an interior
    node's velocity that overflows: the compiled step reports the same internal step as
    the numpy one (with several internal steps in the communication step, the fused
    explicit steps check each of them)."""
    times = []
    for model in pair(10, **extra):
        force = [0.0, 0.0, 0.0]
        model.step(force, h)
        if direction == "interior":        # a velocity that overflows the strains
            v = np.zeros_like(model.q)
            v[0, 5] = 1e200
            model.set_state(q=model.q, v=v, t=model.t)
        else:
            force[direction] = 1e308
        with pytest.raises(DivergenceError) as caught:
            for _ in range(20):
                model.step(force, h)
        times.append((caught.value.time, model.t))
    assert times[1] == times[0]


def _remainder_limits(model):
    import ctypes

    lib = model._native.lib
    lib.plant_remainder_limit.restype = ctypes.c_double
    lib.plant_remainder_limit.argtypes = [ctypes.c_void_p]
    return lib.plant_remainder_limit(model._native.address), model._remainder_limit()


@pytest.mark.parametrize("shape", ["compressed", "tiny", "first segment", "stretched"])
def test_imex_step_limit_is_the_numpy_one_in_other_states(shape):
    """plant_remainder_limit against RiserModel._remainder_limit where the largest
    compression (a negative EA eps) dominates, where the remainder's curvature is below 1
    (a displacement of 1e-12 m), where the first segment holds the largest strain, and
    where the largest stretch does."""
    model = RiserModel(RiserParameters(n_segments=30, integrator=IMEX,
                                       initial_tip_offset=0.0))
    q = np.zeros_like(model.q)
    if shape == "compressed":
        q[2, 1:] = -np.linspace(0.0, 3.0, 30) ** 2 * 0.01
        q[2, 15] += 0.02
    elif shape == "tiny":
        q[0, 5] = 1e-12
    elif shape == "first segment":
        q[0, 1] = 2.0
        q[2, 1] = 0.5
    else:
        q[2, 1:] = np.linspace(0.0, 3.0, 30) ** 2 * 0.01
        q[2, 15] -= 0.02
    model.set_state(q=q, v=np.zeros_like(q), t=0.0)
    compiled, reference = _remainder_limits(model)
    assert compiled == reference


def test_a_step_equal_to_the_last_one_is_done_in_one_call():
    """plant_step advances at once (returns 0) when the internal step is the cached one,
    and asks the caller to rescale (-1) only when it changed."""
    import ctypes

    model = RiserModel(RiserParameters(n_segments=10))
    model.step([1e5, 0.0, 0.0], 0.06)
    step = model._native.lib.plant_step
    assert step.restype is ctypes.c_long
    assert step(model._native.address, 0.06, model.t, 1e5, 0.0, 0.0) == 0
    assert step(model._native.address, 0.05, model.t, 1e5, 0.0, 0.0) == -1


def test_a_step_a_little_longer_takes_a_new_internal_step():
    """An internal step that differs from the cached one by 1e-10 relative is not snapped
    to it (the snap is for differences of rounding, 1e-12 relative)."""
    numpy_model, compiled = pair(12)
    for h in [0.06, 0.06 * (1.0 + 1e-10), 0.06]:
        for model in (numpy_model, compiled):
            model.step([1e5, -1e5, 2e5], h)
        assert compiled.dt_last == numpy_model.dt_last
        assert relative(numpy_model._ws.x, compiled._ws.x) <= 1e-12


@pytest.mark.parametrize("extra", CASES[:2])
def test_the_energy_at_rest_is_zero(extra):
    """At rest (no offset, no loads, no force) the energy output is 0 in both."""
    models = pair(12, initial_tip_offset=0.0, vessel_disturbance=0.0, current_load=0.0,
                  **extra)
    for model in models:
        model.step([0.0, 0.0, 0.0], 0.06)
    assert [float(model.outputs()[15]) for model in models] == [0.0, 0.0]
