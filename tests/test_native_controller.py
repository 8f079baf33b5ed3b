"""Every native controller variant (fmus/csrc/controller_model.c) against the Python cores
with kernel = 1.

Every output at every step within 1e-12 relative on the paper's closed-loop
measurements and on a rich synthetic signal, for every variant and the switches that
change the law (differentiate, adaptive_integration, r_decay); every parameter error
with the Python's message; independence of two cores, a failed start, a non-finite
measurement.
"""
from __future__ import annotations

import math
import random

import numpy as np
import pytest

from controller import MEASUREMENT_NAMES, PARAMETER_TABLE, make_controller
from controller.parameters import ParameterError
from controller.variants import VARIANTS
from native_harness import Model as NativeModel
from native_harness import Agreement, NativeError, paper_run

H = 0.06
RTOL = 1e-12
AFFTC = [v for v, inverse in VARIANTS.items() if inverse is not None]


@pytest.fixture(scope="module")
def paper_measurements():
    """The controller's inputs in the paper's closed loop (pythonfmu FMUs), (steps, 12)."""
    run = paper_run()
    return np.stack([run[f"controller.{n}"] for n in MEASUREMENT_NAMES], axis=1)


def rich_measurements(steps: int = 2000, seed: int = 3) -> np.ndarray:
    """Sines of many frequencies and a random walk, large enough to drive theta_hat
    onto its box and the nonsmooth inverse through every branch."""
    rng = np.random.default_rng(seed)
    t = np.arange(steps)[:, None] * H
    scale = np.array([4.0] * 3 + [2.0] * 3 + [0.01] * 3 + [0.02] * 3)
    waves = np.sin(t * rng.uniform(0.05, 3.0, 12) + rng.uniform(0, 6, 12))
    walk = np.cumsum(rng.normal(0.0, 0.05, (steps, 12)), axis=0)
    return scale * (waves + walk)


def python_outputs(ctl) -> np.ndarray:
    out = np.empty(30)
    if hasattr(ctl, "write_outputs"):
        ctl.write_outputs(out)
    else:
        out[:3], out[3:] = ctl.command, ctl.monitors()
    return out


def start_both(variant: str, params: dict, t0: float = 0.0):
    ctl = make_controller(variant, params)
    ctl.reset(t0)
    native = NativeModel(variant)
    native.set(params)
    warning = native.start(t0)
    assert warning == ("" if variant not in AFFTC or params.get("kernel", 1.0) == 1.0
                       else "kernel = 0: the native FMU has the compiled C path only; "
                            "running it")
    return ctl, native


def run_both(variant: str, params: dict, meas: np.ndarray, t0: float = 0.0) -> Agreement:
    agreement = Agreement(RTOL)
    ctl, native = start_both(variant, params, t0)
    outputs = native.names("o")
    agreement.check(native.get(outputs), python_outputs(ctl), "start")
    for k, m in enumerate(meas):
        t = t0 + k * H
        ctl.step(t, H, m)
        native.set(dict(zip(MEASUREMENT_NAMES, m)))
        native.step(t, H)
        agreement.check(native.get(outputs), python_outputs(ctl), f"step {k} t = {t}")
    native.free()
    return agreement


SWITCHES = {
    "paper": {},
    "differentiate": {"differentiate": 1.0},
    "exact adaptation": {"adaptive_integration": 1.0},
    "r = 1": {"r_decay": 0.0},
    "other gains": {"k_d": 3e6, "P_e": 1e-3, "gamma_f": 0.02, "iota_d": 5.0,
                    "q_hat_init_e": 1.7, "slope_init_f": 0.9, "Kp_e": 1e5, "Kd_f": 2e6,
                    "c_pi": 1e-3, "vessel_mass": 1e6, "riser_length": 700.0},
}


@pytest.mark.parametrize("switches", SWITCHES)
@pytest.mark.parametrize("variant", VARIANTS)
def test_every_output_agrees_on_the_closed_loop_measurements(variant, switches,
                                                             paper_measurements):
    agreement = run_both(variant, SWITCHES[switches], paper_measurements)
    assert agreement.checked == 30 * (len(paper_measurements) + 1)


@pytest.mark.parametrize("switches", ["paper", "differentiate", "exact adaptation"])
@pytest.mark.parametrize("variant", VARIANTS)
def test_every_output_agrees_on_a_rich_signal(variant, switches):
    params = {**SWITCHES[switches], "Delta_d": 0.5, "Delta_e": 5.0, "gamma_sigma_f": 30.0}
    run_both(variant, params, rich_measurements(), t0=12.5)


def test_the_rich_signal_reaches_the_box_and_every_branch():
    """The rich signal is rich: theta_hat sits on faces of its box, pi_rate changes sign."""
    ctl = make_controller("afftc_nonsmooth", {"Delta_d": 0.5, "Delta_e": 5.0})
    ctl.reset(0.0)
    on_face, signs = 0, set()
    for k, m in enumerate(rich_measurements()):
        ctl.step(k * H, H, m)
        g = ctl.gains
        on_face += int(np.sum((ctl.state["theta_hat"] == g.theta_min)
                              | (ctl.state["theta_hat"] == g.theta_max)))
        signs |= set(np.sign(ctl.pi_rate).tolist())
    assert on_face > 100 and signs == {-1.0, 0.0, 1.0}


@pytest.mark.parametrize("variant", AFFTC)
def test_the_compiled_law_is_bit_identical(variant, paper_measurements):
    """AFFTC with kernel = 1 and forward Euler: the same kernel on the same context."""
    agreement = run_both(variant, {}, paper_measurements)
    assert agreement.identical == agreement.checked


@pytest.mark.parametrize("variant", ["pd", "none"])
def test_the_baselines_are_bit_identical(variant, paper_measurements):
    agreement = run_both(variant, {"differentiate": 1.0}, paper_measurements)
    assert agreement.identical == agreement.checked


def test_kernel_0_runs_the_compiled_path_with_a_warning(paper_measurements):
    """The Python's kernel = 0 is its numpy reference; the native edition runs C."""
    run_both("afftc", {"kernel": 0.0}, paper_measurements[:600])


# -- parameter errors -------------------------------------------------------------

_RULE_BREAKERS = {
    "positive": (0.0, -0.0, -1.0, -5e-324),
    "nonnegative": (-0.1, -5e-324),
    "flag": (0.5, 2.0, -1.0),
    "finite": (),
}


def bad_values():
    """Every parameter with values that break its rule, and the non-finite ones."""
    from controller.parameters import _RULES

    return [(name, v) for name, *_ in PARAMETER_TABLE
            for v in _RULE_BREAKERS[_RULES[name]] + (math.nan, math.inf, -math.inf)]


#: the box cases of tests/test_controller_parameters.py, and more
BOXES = [
    {"slope_min_e": 1.2}, {"slope_min_d": 1.3}, {"gap_right_min_f": 4e5},
    {"gap_left_max_d": -2.5e5}, {"slope_init_e": 1.5}, {"gap_left_init_f": 0.0},
    {"slope_init_d": 0.8}, {"slope_init_d": 1.2}, {"slope_init_d": 0.7999999999999999},
    {"gap_right_max_e": 2.16e5}, {"gap_left_min_f": -1.92e5, "gap_left_max_f": -1.92e5},
    {"q_hat_init_d": -3.0}, {"gap_right_init_e": 1e6, "slope_min_e": 2.0},
]


def python_start_error(variant: str, params: dict) -> str | None:
    """The error of the slave's start (make_controller, reset under the errstate of
    exitInitializationMode), or None."""
    try:
        with np.errstate(over="raise", divide="raise", invalid="raise", under="ignore"):
            make_controller(variant, params).reset(0.0)
    except (ParameterError, FloatingPointError) as error:
        return str(error)
    return None


def native_start_error(variant: str, params: dict) -> str | None:
    native = NativeModel(variant)
    native.set(params)
    try:
        native.start(0.0)
    except NativeError as error:
        return error.message
    finally:
        native.free()                           # after a failed start too
    return None


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_bad_value_has_the_python_message(variant):
    for name, value in bad_values():
        expected = python_start_error(variant, {name: value})
        assert expected is not None
        assert native_start_error(variant, {name: value}) == expected


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("params", BOXES)
def test_every_bad_box_has_the_python_message(variant, params):
    assert native_start_error(variant, params) == python_start_error(variant, params)


@pytest.mark.parametrize("variant", VARIANTS)
@pytest.mark.parametrize("params", [
    {"iota_e": 1e308}, {"k_f": 1e308}, {"P_d": 1e-308}, {"P_f": 1e-308, "kernel": 0.0},
    {"P_e": 1e-308, "adaptive_integration": 1.0}, {"c_pi": 1e300, "riser_length": 1e300},
])
def test_overflow_at_the_start_has_the_python_message(variant, params):
    assert native_start_error(variant, params) == python_start_error(variant, params)


def test_the_first_bad_parameter_is_named_as_the_python_names_it():
    rng = random.Random(5)
    candidates = bad_values() + [(k, v) for box in BOXES for k, v in box.items()]
    refused = 0
    for _ in range(300):
        params = dict(rng.sample(candidates, rng.randint(1, 6)))
        variant = rng.choice(list(VARIANTS))
        expected = python_start_error(variant, params)
        refused += expected is not None
        assert native_start_error(variant, params) == expected, (variant, params)
    assert refused > 250


def test_no_controller_parameter_is_tunable():
    """So model_retune has nothing to apply."""
    native = NativeModel("afftc")
    assert {r.variability for r in native.rows if r.causality == "p"} == {"f"}


# -- inputs, life cycle --------------------------------------------------------------


@pytest.mark.parametrize("variant, params", [
    ("afftc", {}), ("afftc_nonsmooth", {"differentiate": 1.0}),
    ("afftc_no_inverse", {"adaptive_integration": 1.0}), ("pd", {"differentiate": 1.0}),
    ("none", {})])
@pytest.mark.parametrize("bad", [(4, math.nan), (0, math.inf), (11, -math.inf)])
def test_a_non_finite_measurement_is_refused_and_leaves_the_state(variant, params, bad,
                                                                  paper_measurements):
    ctl, native = start_both(variant, params)
    outputs = native.names("o")
    for k, m in enumerate(paper_measurements[:100]):
        if k == 50:
            wrong = m.copy()
            wrong[bad[0]] = bad[1]
            wrong[(bad[0] + 5) % 12] = math.nan     # the numpy path names both
            with pytest.raises(ValueError) as info:
                ctl.step(k * H, H, wrong)
            native.set(dict(zip(MEASUREMENT_NAMES, wrong)))
            with pytest.raises(NativeError) as error:
                native.step(k * H, H)
            assert error.value.message == str(info.value)
            np.testing.assert_array_equal(native.get(outputs), python_outputs(ctl))
        ctl.step(k * H, H, m)
        native.set(dict(zip(MEASUREMENT_NAMES, m)))
        native.step(k * H, H)
        np.testing.assert_allclose(native.get(outputs), python_outputs(ctl), rtol=RTOL,
                                   atol=0.0)


def test_two_cores_in_one_process_are_independent(paper_measurements):
    ctl1, native1 = start_both("afftc", {"differentiate": 1.0})
    ctl2, native2 = start_both("afftc", {"k_d": 1e6, "adaptive_integration": 1.0})
    outputs = native1.names("o")
    for k, m in enumerate(paper_measurements[:800]):
        for ctl, native, sign in ((ctl1, native1, 1.0), (ctl2, native2, -1.0)):
            ctl.step(k * H, H, sign * m)
            native.set(dict(zip(MEASUREMENT_NAMES, sign * m)))
            native.step(k * H, H)
        for ctl, native in ((ctl1, native1), (ctl2, native2)):
            np.testing.assert_allclose(native.get(outputs), python_outputs(ctl),
                                       rtol=RTOL, atol=0.0)


def test_retune_changes_nothing_and_free_is_safe():
    native = NativeModel("afftc")
    with pytest.raises(NativeError, match="before the controller started"):
        native.retune()
    native["iota_d"] = -1.0
    with pytest.raises(NativeError):
        native.start(0.0)
    with pytest.raises(NativeError, match="before the controller started"):
        native.step(0.0, H)
    native.free()
    native.free()
    native.lib.model_free(None)
    native = NativeModel("afftc")
    native.start(0.0)
    before = native.values.copy()
    assert native.retune() == ""
    np.testing.assert_array_equal(native.values, before)
