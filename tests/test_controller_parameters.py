"""The controller's parameter table and its validation."""
import math

import numpy as np
import pytest

from controller import (DEFAULTS, MONITOR_NAMES, MONITOR_UNITS, PARAMETER_TABLE, ParameterError,
                        make_controller, pd_gains, resolve)


def test_table_is_plain_data_with_unique_names():
    names = [row[0] for row in PARAMETER_TABLE]
    assert len(names) == len(set(names))
    for name, default, unit, description in PARAMETER_TABLE:
        assert isinstance(name, str) and isinstance(default, float)
        assert isinstance(unit, str) and description
        assert math.isfinite(default)
    assert len(MONITOR_NAMES) == len(set(MONITOR_NAMES)) == len(MONITOR_UNITS)


def test_paper_values_are_the_defaults():
    paper = {
        "k_d": 1.6e7, "k_e": 1.6e7, "k_f": 1e6, "z_d": 0.04, "z_e": 0.04, "z_f": 0.05,
        "epsilon_d": 1e-3, "c_pi": 4.9e-4, "Delta_e": 1e-3, "gamma_d": 1.28e-4,
        "gamma_f": 1.2e-3, "gamma_sigma_f": 1.0, "iota_e": 50.0, "iota_f": 100.0, "P_d": 20.0,
        "slope_min_d": 0.8, "slope_max_e": 1.2, "gap_right_min_f": 2.16e5,
        "gap_right_max_d": 3.96e5, "gap_left_min_e": -2.4e5, "gap_left_max_f": -1.92e5,
        "slope_init_d": 1.0, "gap_right_init_e": 3e5, "gap_left_init_f": -2e5,
        "q_hat_init_d": 1.0, "r_decay": 0.1, "riser_length": 1000.0, "vessel_mass": 9.6e6,
        "differentiate": 0.0,
    }
    for name, value in paper.items():
        assert DEFAULTS[name] == value, name
    assert resolve() == DEFAULTS


def test_pd_defaults_follow_the_documented_derivation():
    # omega_n = 0.5 rad/s, zeta = 0.7, eta = 0.5, riser spring T/L (d, e) and EA/L (f)
    kp_t, kd_t = pd_gains(0.5, 0.7, 9.6e6, 2.75e8 / 1000.0, 0.5)
    kp_a, kd_a = pd_gains(0.5, 0.7, 9.6e6, 3.92e8 / 1000.0, 0.5)
    assert (DEFAULTS["Kp_d"], DEFAULTS["Kp_e"], DEFAULTS["Kp_f"]) == pytest.approx(
        (kp_t, kp_t, kp_a), rel=1e-12)
    assert (DEFAULTS["Kd_d"], DEFAULTS["Kd_e"], DEFAULTS["Kd_f"]) == pytest.approx(
        (kd_t, kd_t, kd_a), rel=1e-12)
    # closed-loop poles of m x'' + eta (Kd x' + Kp x) + k_r x = 0
    poles = np.roots([9.6e6, 0.5 * kd_t, 0.5 * kp_t + 2.75e5])
    assert np.abs(poles) == pytest.approx([0.5, 0.5], rel=1e-12)
    assert -poles.real / np.abs(poles) == pytest.approx([0.7, 0.7], rel=1e-12)
    with pytest.raises(ValueError, match="open-loop"):
        pd_gains(0.1, 0.7, 9.6e6, 2.75e5, 0.5)


@pytest.mark.parametrize("name, value, reason", [
    ("iota_d", 0.0, "must be positive"),
    ("iota_f", -1.0, "must be positive"),
    ("P_e", 0.0, "must be positive"),
    ("k_f", -1.6e7, "must be positive"),
    ("gamma_d", 0.0, "must be positive"),
    ("Delta_e", -1e-3, "must be positive"),
    ("c_pi", 0.0, "must be positive"),
    ("Kp_d", 0.0, "must be positive"),
    ("Kd_f", -1.0, "must be positive"),
    ("vessel_mass", 0.0, "must be positive"),
    ("slope_min_d", 0.0, "must be positive"),
    ("z_e", math.nan, "must be finite"),
    ("gap_left_min_d", -math.inf, "must be finite"),
    ("r_decay", -0.1, "must be non-negative"),
    ("differentiate", 0.5, "must be 0 or 1"),
])
def test_bad_values_name_the_parameter(name, value, reason):
    with pytest.raises(ParameterError) as info:
        make_controller("afftc", {name: value})
    err = info.value
    assert isinstance(err, ValueError)
    assert err.name == name
    assert err.value == value or (math.isnan(value) and math.isnan(err.value))
    assert str(err) == f"parameter '{name}' = {value!r}: {reason}"


def test_message_format_for_iota():
    with pytest.raises(ParameterError, match=r"^parameter 'iota_d' = 0\.0: must be positive$"):
        make_controller("afftc", {"iota_d": 0.0})


@pytest.mark.parametrize("params, name", [
    ({"slope_min_e": 1.2}, "slope_min_e"),                        # min == max
    ({"slope_min_d": 1.3}, "slope_min_d"),                        # min > max
    ({"gap_right_min_f": 4e5}, "gap_right_min_f"),
    ({"gap_left_max_d": -2.5e5}, "gap_left_min_d"),
    ({"slope_init_e": 1.5}, "slope_init_e"),                      # initial estimate outside
    ({"gap_left_init_f": 0.0}, "gap_left_init_f"),
])
def test_bad_box_is_refused(params, name):
    with pytest.raises(ParameterError) as info:
        make_controller("afftc", params)
    assert info.value.name == name


def test_unknown_parameter_and_variant():
    with pytest.raises(ParameterError) as info:
        make_controller("afftc", {"iota_x": 1.0})
    assert info.value.name == "iota_x" and "unknown" in str(info.value)
    with pytest.raises(ParameterError) as info:
        make_controller("afftc_fast", {})
    assert info.value.name == "variant"
    with pytest.raises(ParameterError, match="must be a number"):
        make_controller("pd", {"Kp_d": "big"})


def test_every_variant_validates_every_parameter():
    for variant in ("pd", "none", "afftc_nonsmooth"):
        with pytest.raises(ParameterError):
            make_controller(variant, {"iota_e": 0.0})
