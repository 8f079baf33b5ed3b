"""Small contracts of the cores that the physics tests do not reach: the errors' fields
and text, the tip load without the applied force, and the PD baseline's bookkeeping."""
import numpy as np
import pytest

import controller.parameters
import plant.parameters
import plant.reference as plant_reference
from controller.backlash_inverse import g_left, g_right
from controller.interface import Measurements
from controller.fuzzy import CENTRES, fuzzy_basis
from controller.pd import PdController, ZeroController, pd_gains
from plant import DivergenceError, RiserModel, RiserParameters


@pytest.mark.parametrize("error_type, text", [
    (plant.parameters.ParameterError, "parameter 'EA' = -1.0: must be positive"),
    (controller.parameters.ParameterError, "parameter 'EA' = -1.0: must be positive"),
])
def test_parameter_errors_carry_name_value_and_reason(error_type, text):
    e = error_type("EA", -1.0, "must be positive")
    assert (e.name, e.value, e.reason) == ("EA", -1.0, "must be positive")
    assert str(e) == text and isinstance(e, ValueError)


def test_divergence_error_says_when_and_why():
    e = DivergenceError(12.345678, "tip velocity")
    assert e.time == 12.345678
    assert str(e) == "riser state became non-finite at t = 12.3457 s (tip velocity)"
    assert str(DivergenceError(1.0)) == "riser state became non-finite at t = 1 s"


def test_the_tip_load_leaves_out_the_applied_force():
    """Without Gamma and Theta the tip load is zero whatever force is applied."""
    model = RiserModel(RiserParameters(vessel_disturbance=0.0, model_uncertainty=0.0,
                                       current_load=0.0))
    model.step((3e5, -2e5, 1e4), 0.06)
    assert model.tip_load().tolist() == [0.0, 0.0, 0.0]


def test_pd_gains_place_the_poles_and_refuse_a_frequency_too_low():
    kp, kd = pd_gains(omega_n=2.0, zeta=0.5, mass=4.0, riser_stiffness=12.0, effectiveness=0.5)
    assert (kp, kd) == (8.0, 16.0)           # eta Kp = m w^2 - k_r, eta Kd = 2 zeta w m
    kp, _ = pd_gains(omega_n=1.0, zeta=0.5, mass=1.0, riser_stiffness=0.5, effectiveness=1.0)
    assert kp == 0.5                          # small but positive: accepted
    for omega in (1.0, 2.0):                  # below, and exactly at, sqrt(k_r / m) = 2
        with pytest.raises(ValueError) as error:
            pd_gains(omega_n=omega, zeta=0.5, mass=4.0, riser_stiffness=16.0, effectiveness=1.0)
        assert str(error.value) == (f"omega_n = {omega} is below the open-loop frequency "
                                    "sqrt(k_r/m) = 2 rad/s")


@pytest.mark.parametrize("make", [lambda: PdController(1.0, 1.0, 0.1, 1000.0, False),
                                  lambda: ZeroController(0.1, 1000.0, False)])
def test_a_baseline_reports_zero_monitors_before_its_first_step(make):
    ctrl = make()
    assert ctrl.monitors().tolist() == [0.0] * len(ctrl.monitors())
    assert ctrl.command.shape == ctrl.pi_rate.shape == ctrl.s.shape == (3,)
    ctrl.reset(5.0)
    assert ctrl.monitors().tolist() == [0.0] * len(ctrl.monitors())


def _meas(pos, vel, slope, slope_rate=(0.0, 0.0, 0.0)):
    return np.concatenate([pos, vel, slope, slope_rate]).astype(float)


@pytest.mark.parametrize("differentiate", [False, True])
def test_pd_steps_by_hand(differentiate):
    """command = -(Kp tip + Kd tip_vel), pi_rate its backward difference, s = tip_vel +
    c_pi L tip_slope; with ``differentiate`` the velocity is the difference of the tips
    (0 on the first step)."""
    kp, kd, c_pi, length = np.array([2.0, 3.0, 4.0]), np.array([1.0, 0.5, 0.25]), 0.1, 1000.0
    ctrl = PdController(kp, kd, c_pi, length, differentiate)
    tips = [np.array([1.0, 2.0, 3.0]), np.array([1.5, 1.0, 3.0])]
    vels = [np.array([0.5, -1.0, 2.0]), np.array([1.0, 0.0, -2.0])]
    slope = np.array([0.01, -0.02, 0.0])
    commands = []
    for k, t in enumerate((1.0, 1.25)):
        ctrl.step(t, 0.25, _meas(tips[k], vels[k], slope))
        vel = vels[k] if not differentiate else (
            np.zeros(3) if k == 0 else (tips[1] - tips[0]) / 0.25)
        commands.append(-(kp * tips[k] + kd * vel))
        np.testing.assert_array_equal(ctrl.command, commands[-1])
        np.testing.assert_array_equal(ctrl.s, vel + c_pi * length * slope)
    np.testing.assert_array_equal(ctrl.pi_rate, (commands[1] - commands[0]) / 0.25)
    np.testing.assert_array_equal(ctrl.monitors()[:9],
                                  np.concatenate([ctrl.command, ctrl.pi_rate, ctrl.s]))


def test_g_right_and_g_left_for_a_small_p_are_not_clamped_early():
    """P = 1e-4: P x = 0.1 at x = 1000 is far from the clamp at |P x| = 40."""
    p = np.array([1e-4, 20.0, 1e-4])
    x = np.array([1e3, 1e3, -3e5])
    np.testing.assert_allclose(g_right(x, p), 0.5 * (1 + np.tanh(p * x)), rtol=1e-15)
    np.testing.assert_allclose(g_left(x, p), 0.5 * (1 - np.tanh(p * x)), rtol=1e-15)
    assert g_right(x, p)[1] == 1.0


def test_the_fuzzy_basis_of_any_number_of_inputs_is_the_normalised_product():
    """eq. (56) with n = 3 inputs: eps_l = prod_i mu_l(a_i) / sum_l prod_i mu_l(a_i)."""
    a = np.array([[0.5, -0.2, 1.0], [2.0, 0.0, -1.5]])
    firing = np.exp(-((a[:, None, :] - CENTRES[None, :, None]) ** 2)).prod(axis=-1)
    np.testing.assert_allclose(fuzzy_basis(a), firing / firing.sum(axis=-1, keepdims=True),
                               rtol=1e-12)


def test_the_reference_current_load_puts_nothing_on_the_clamped_seabed_node():
    p = RiserParameters(n_segments=10, current_load=1.3, drag_relative_velocity=0.5)
    v = np.full((3, 11), 0.2)
    load = plant_reference.current_load(p, v, 4.2)
    assert load[:, 0].tolist() == [0.0, 0.0] and np.all(load[:, 1:] != 0.0)


def test_measurements_split_the_vector_and_name_what_is_wrong():
    sensors = Measurements(differentiate=True)
    meas = np.arange(12.0)
    pos, vel, slope, rate = sensors.update(2.0, meas)
    assert [x.tolist() for x in (pos, vel, slope, rate)] == \
        [[0.0, 1.0, 2.0], [0.0, 0.0, 0.0], [6.0, 7.0, 8.0], [0.0, 0.0, 0.0]]
    pos, vel, slope, rate = sensors.update(2.5, meas + 1.0)   # every entry up by 1 in 0.5 s
    assert vel.tolist() == [2.0] * 3 and rate.tolist() == [2.0] * 3
    with pytest.raises(ValueError) as error:
        sensors.update(3.0, np.arange(11.0))
    assert str(error.value) == "measurement vector must have shape (12,), got (11,)"
    bad = meas.copy()
    bad[[1, 4]] = np.nan
    with pytest.raises(ValueError) as error:
        sensors.update(3.0, bad)
    assert str(error.value).startswith("non-finite measurement at t = 3.0: ")
    assert str(error.value).count(", ") == 1


@pytest.mark.parametrize("numerics", ["raise", "ignore"])  # the tests' numerics; an FMU's
def test_the_numpy_path_names_the_internal_step_where_the_state_overflowed(numerics):
    model = RiserModel(RiserParameters(n_segments=10, kernel=0))
    model.step([0.0, 0.0, 0.0], 0.06)
    dt = model.dt_last
    with np.errstate(all=numerics):
        with pytest.raises(DivergenceError) as caught:
            model.step([1e308, 0.0, 0.0], 0.06)
    k = round((caught.value.time - 0.06) / dt)  # the internal step it failed in, from 1
    assert 1 <= k <= round(0.06 / dt) and caught.value.time == 0.06 + k * dt
    assert str(caught.value).startswith(f"riser state became non-finite at t = "
                                        f"{caught.value.time:.6g} s (")
    assert "overflow" in str(caught.value) or "invalid value" in str(caught.value)


@pytest.mark.parametrize("state, message", [
    ({"q": np.zeros((3, 4))}, "state q: shape (3, 4), expected (3, 11)"),
    ({"v": np.full((3, 11), np.nan)}, "state v: must be finite"),
    ({"q": np.ones((3, 11))}, "state q: the seabed node (column 0) must be 0"),
    ({"t": float("inf")}, "state t = inf: must be finite"),
])
def test_a_bad_state_is_refused_by_name_and_changes_nothing(state, message):
    model = RiserModel(RiserParameters(n_segments=10, kernel=0))
    before = model._ws.x.copy()
    with pytest.raises(ValueError) as caught:
        model.set_state(**state)
    assert str(caught.value) == message
    assert np.array_equal(model._ws.x, before) and model.t == 0.0


def test_a_state_given_as_integers_is_taken_as_floats():
    model = RiserModel(RiserParameters(n_segments=10, kernel=0))
    q = np.zeros((3, 11), dtype=int)
    q[0, 10] = 2
    model.set_state(q=q, t=3)
    assert model.tip()[0] == 2.0 and model.t == 3.0 and isinstance(model.t, float)


def test_measured_rates_pass_through_without_differentiation_and_name_bad_entries():
    from controller.interface import MEASUREMENT_NAMES
    sensors = Measurements(differentiate=False)
    meas = np.arange(12.0)
    parts = sensors.update(0.0, meas)
    meas[:] = -1.0  # the caller reuses its vector: the parts are the controller's own
    assert [x.tolist() for x in parts] == [[0.0, 1.0, 2.0], [3.0, 4.0, 5.0],
                                           [6.0, 7.0, 8.0], [9.0, 10.0, 11.0]]
    bad = np.arange(12.0)
    bad[[1, 4]] = np.inf
    with pytest.raises(ValueError) as error:
        sensors.update(3.0, bad)
    assert str(error.value) == (f"non-finite measurement at t = 3.0: {MEASUREMENT_NAMES[1]}, "
                                f"{MEASUREMENT_NAMES[4]}")


def test_differentiated_rates_are_zero_over_no_time():
    sensors = Measurements(differentiate=True)
    sensors.update(1.0, np.arange(12.0))
    _, vel, _, rate = sensors.update(1.0, np.arange(12.0) + 5.0)  # the same t again
    assert vel.tolist() == [0.0] * 3 and rate.tolist() == [0.0] * 3
    _, vel, _, rate = sensors.update(1.5, np.arange(12.0) + 6.0)  # from the last update
    assert vel.tolist() == [2.0] * 3 and rate.tolist() == [2.0] * 3


def test_a_backward_difference_over_no_time_is_zero():
    from controller.interface import BackwardDifference
    rate_of = BackwardDifference()
    assert rate_of(1.0, np.array([1.0, 2.0, 3.0])).tolist() == [0.0] * 3  # the first call
    assert rate_of(1.0, np.array([5.0, 5.0, 5.0])).tolist() == [0.0] * 3  # the same t
    assert rate_of(1.5, np.array([6.0, 6.0, 6.0])).tolist() == [2.0] * 3


@pytest.mark.parametrize("field, value, reason", [
    ("n_segments", 2.5, "must be an integer"),
    ("n_segments", True, "must be an integer"),
    ("n_segments", 1, "must be an integer from 2 to {max}"),
    ("n_segments", "{max+1}", "must be an integer from 2 to {max}"),
    ("kernel", True, "must be 0 (numpy) or 1 (compiled)"),
    ("kernel", 2, "must be 0 (numpy) or 1 (compiled)"),
    ("kernel", 1.0, "must be 0 (numpy) or 1 (compiled)"),
    ("integrator", 2, "must be 0 (explicit) or 1 (IMEX)"),
    ("integrator", False, "must be 0 (explicit) or 1 (IMEX)"),
    ("EA", "7e8", "must be a real number"),
    ("EA", True, "must be a real number"),
    ("EI", float("inf"), "must be finite"),
    ("T", 0.0, "must be positive"),
    ("drag_coefficient", -0.1, "must be >= 0"),
    ("drag_relative_velocity", 1.5, "must be in [0, 1]"),
    ("drag_relative_velocity", -0.5, "must be in [0, 1]"),
    ("stability_safety", 0.0, "must be in (0, 1]"),
    ("stability_safety", 1.01, "must be in (0, 1]"),
])
def test_each_refused_plant_parameter_is_named_with_its_value_and_reason(field, value,
                                                                         reason):
    top = plant.parameters.MAX_SEGMENTS
    value = top + 1 if value == "{max+1}" else value
    reason = reason.format(max=top)
    with pytest.raises(plant.parameters.ParameterError) as error:
        RiserParameters(**{field: value}).validate()
    assert (error.value.name, error.value.value, error.value.reason) == (field, value, reason)
    assert str(error.value) == f"parameter {field!r} = {value!r}: {reason}"


def test_the_edges_of_the_plant_parameter_ranges_are_accepted():
    top = plant.parameters.MAX_SEGMENTS
    for values in ({"n_segments": 2}, {"n_segments": top}, {"stability_safety": 1.0},
                   {"drag_relative_velocity": 0.0}, {"drag_relative_velocity": 1.0},
                   {"drag_coefficient": 0.0}, {"kernel": 0, "integrator": 1}):
        RiserParameters(**values).validate()
    # the fields after the integer ones are checked too
    with pytest.raises(plant.parameters.ParameterError, match="'water_density' = -1.0"):
        RiserParameters(n_segments=10, water_density=-1.0).validate()
    with pytest.raises(plant.parameters.ParameterError, match="'implicit_step' = -1.0"):
        RiserParameters(integrator=1, implicit_step=-1.0).validate()


def _largest_omega2(model):
    """The largest eigenvalues of M^-1 K of the linear stiffness, (transverse, axial)."""
    import scipy.linalg
    found = []
    for bands in model.linear_stiffness():
        m = bands.shape[1]
        k = np.zeros((m, m))
        for off in range(bands.shape[0]):
            idx = np.arange(m - off)
            k[idx, idx + off] = k[idx + off, idx] = bands[off, :m - off]
        found.append(scipy.linalg.eigh(k[1:, 1:], np.diag(model._mass[1:]),
                                       eigvals_only=True).max())
    return found


@pytest.mark.parametrize("extra", [{}, {"EA": 1.0}, {"EA": 1.0, "EI": "T dz^2 / 4"}],
                         ids=["axial", "tension", "tension-and-bending"])
def test_the_explicit_step_limit_is_two_over_the_largest_frequency(extra):
    """The Gershgorin bound of the explicit limit against the eigenvalues of the linear
    stiffness: within 0.5 % of 2 / omega_max for 50 segments, never above it."""
    p = RiserParameters(n_segments=50, current_load=0.0, kernel=0)
    if extra.get("EI") == "T dz^2 / 4":  # the bending term as large as the tension term
        extra = {**extra, "EI": p.T * (p.L / 50) ** 2 / 4}
    model = RiserModel(RiserParameters(n_segments=50, current_load=0.0, kernel=0, **extra))
    exact = 2.0 / np.sqrt(max(_largest_omega2(model)))
    assert 0.995 * exact <= model._stability_limit() <= exact


@pytest.mark.parametrize("params, name, value, reason", [
    ({"no_such_gain": 1.0}, "no_such_gain", 1.0, "unknown controller parameter"),
    ({"c_pi": "fast"}, "c_pi", "fast", "must be a number"),
    ({"r_decay": -0.1}, "r_decay", -0.1, "must be non-negative"),
    ({"slope_min_e": 2.0, "slope_max_e": 2.0}, "slope_min_e", 2.0,
     "must be below slope_max_e = 2.0"),
    ({"gap_left_init_f": 1.0}, "gap_left_init_f", 1.0, None),  # above its maximum
])
def test_each_refused_controller_parameter_is_named(params, name, value, reason):
    from controller.parameters import ParameterError, resolve
    with pytest.raises(ParameterError) as error:
        resolve(params)
    if reason is None:  # the initial value outside its box
        values = resolve()
        reason = (f"must lie in [gap_left_min_f, gap_left_max_f] = "
                  f"[{values['gap_left_min_f']!r}, {values['gap_left_max_f']!r}]")
    assert (error.value.name, error.value.value, error.value.reason) == (name, value, reason)


def test_an_initial_estimate_may_sit_on_either_end_of_its_box():
    from controller.parameters import resolve
    for end in ("min", "max"):
        values = resolve({"slope_init_d": resolve()[f"slope_{end}_d"], "r_decay": 0.0})
        assert values["slope_init_d"] == values[f"slope_{end}_d"]


def test_a_variant_is_made_as_named_with_the_measurements_it_asks_for():
    from controller.afftc import AfftcController
    from controller.backlash_inverse import NoInverse, NonsmoothInverse, SmoothInverse
    from controller.parameters import ParameterError
    from controller.variants import VARIANTS, make_controller
    for name, kind in (("afftc", SmoothInverse), ("afftc_nonsmooth", NonsmoothInverse),
                       ("afftc_no_inverse", NoInverse)):
        made = make_controller(name)
        assert type(made) is AfftcController and type(made.inverse) is kind
    for name, kind in (("pd", PdController), ("none", ZeroController)):
        for flag in (0.0, 1.0):
            made = make_controller(name, {"differentiate": flag})
            assert type(made) is kind and made.sensors.differentiate is bool(flag)
    with pytest.raises(ParameterError) as error:
        make_controller("lqr")
    assert (error.value.name, error.value.value) == ("variant", "lqr")
    assert error.value.reason == f"must be one of {', '.join(VARIANTS)}"


def test_an_afftc_controller_starts_smooth_in_numpy_at_t0_zero():
    from controller.afftc import AfftcController, AfftcGains
    from controller.backlash_inverse import SmoothInverse
    from controller.parameters import resolve
    gains = AfftcGains.from_values(resolve())
    made = AfftcController(gains)
    assert type(made.inverse) is SmoothInverse and made.kernel_in_use == "numpy"
    assert made.kernel_note == ""
    with pytest.raises(ValueError) as error:
        AfftcController(gains, inverse="exact")
    assert str(error.value) == "unknown backlash inverse 'exact'"
