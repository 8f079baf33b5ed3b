"""ActuatorParameters: defaults, FMI names, validation."""
import numpy as np
import pytest

from actuator import PARAMETER_TABLE, ActuatorParameters, ParameterError
from actuator.parameters import DIRECTIONS, fields


def test_defaults_are_the_papers_scenario():
    p = ActuatorParameters()
    assert np.array_equal(p.slope, [1, 1, 1])
    assert np.array_equal(p.gap_right, [3e5] * 3)
    assert np.array_equal(p.gap_left, [-2e5] * 3)
    assert np.array_equal(p.effectiveness, [0.5] * 3)
    assert np.array_equal(p.fault_amplitude, [100] * 3)
    assert np.array_equal(p.fault_frequency, [1] * 3)
    assert np.array_equal(p.fault_start, [0] * 3)
    for off in ("lag_time_constant", "force_limit", "stuck"):
        assert np.array_equal(getattr(p, off), [0, 0, 0])


def test_table_covers_every_field_and_direction_with_its_default():
    names = [row[0] for row in PARAMETER_TABLE]
    assert names == [f"{f}_{j}" for f in fields() for j in DIRECTIONS]
    assert len(set(names)) == len(names) == 36
    flat = ActuatorParameters().to_flat()
    assert list(flat) == names
    for name, default, unit, description in PARAMETER_TABLE:
        assert flat[name] == default
        assert isinstance(unit, str) and unit
        assert description
    units = {name: unit for name, _, unit, _ in PARAMETER_TABLE}
    assert units["slope_d"] == "1" and units["gap_right_e"] == "N"
    assert units["fault_frequency_f"] == "rad/s" and units["stuck_start_d"] == "s"


def test_from_flat_sets_one_direction_only():
    p = ActuatorParameters.from_flat({"effectiveness_e": 0.25, "gap_right_f": 1.0})
    assert np.array_equal(p.effectiveness, [0.5, 0.25, 0.5])
    assert np.array_equal(p.gap_right, [3e5, 3e5, 1.0])
    assert ActuatorParameters.from_flat(p.to_flat()) == p
    assert p.updated({"effectiveness_e": 0.5}) == ActuatorParameters(gap_right=(3e5, 3e5, 1.0))


def test_scalars_broadcast_and_arrays_are_read_only():
    p = ActuatorParameters(slope=2, gap_right=(1, 2, 3))
    assert p.slope.shape == (3,) and p.slope.dtype == float
    with pytest.raises(ValueError):
        p.gap_right[0] = 5.0
    with pytest.raises(AttributeError):
        p.slope = np.ones(3)


def test_zero_gaps_are_allowed():
    ActuatorParameters(gap_right=0.0, gap_left=0.0)


BAD = [
    ("slope", 0.0, "must be positive"),
    ("slope", -1.0, "must be positive"),
    ("gap_right", -1.0, ">= 0"),
    ("gap_left", 1.0, "<= 0"),
    ("effectiveness", 0.0, "(0, 1]"),
    ("effectiveness", 1.5, "(0, 1]"),
    ("effectiveness", -0.2, "(0, 1]"),
    ("lag_time_constant", -0.1, ">= 0"),
    ("force_limit", -5.0, ">= 0"),
    ("stuck", 0.5, "0 (off) or 1 (on)"),
] + [(f, v, "must be finite") for f in fields() for v in (np.nan, np.inf, -np.inf)]


@pytest.mark.parametrize("field,value,reason", BAD)
@pytest.mark.parametrize("j", DIRECTIONS)
def test_bad_value_is_named(field, value, reason, j):
    name = f"{field}_{j}"
    with pytest.raises(ParameterError) as info:
        ActuatorParameters.from_flat({name: value})
    err = info.value
    assert isinstance(err, ValueError)
    assert err.name == name
    assert err.value == value or (np.isnan(value) and np.isnan(err.value))
    assert str(err).startswith(f"parameter '{name}' = ")
    assert reason in str(err)


def test_message_format():
    with pytest.raises(ParameterError, match=r"^parameter 'slope_e' = 0\.0: must be positive$"):
        ActuatorParameters(slope=(1.0, 0.0, 1.0))


def test_unknown_or_non_numeric_names_are_refused():
    with pytest.raises(ParameterError) as info:
        ActuatorParameters.from_flat({"slope_x": 1.0})
    assert info.value.name == "slope_x"
    with pytest.raises(ParameterError) as info:
        ActuatorParameters.from_flat({"gap_left_d": "wide"})
    assert info.value.name == "gap_left_d"


def test_wrong_shape_is_refused():
    with pytest.raises(ParameterError) as info:
        ActuatorParameters(slope=(1.0, 2.0))
    assert info.value.name == "slope"
