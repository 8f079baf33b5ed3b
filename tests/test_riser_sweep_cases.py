"""Sweep axes, cases and the results table, without running a co-simulation."""
import csv
import math

import pytest

from ssp.errors import UserError
from ssp.riser.metrics import METRIC_COLUMNS
from ssp.riser.sweep import (grid_cases, markdown_table, parse_grid, parse_range, sample_cases,
                       write_results)


def test_grid_is_every_combination_last_axis_fastest():
    grids = [parse_grid("actuator.effectiveness_d=0.3,0.6,1"),
             parse_grid(" actuator.gap_right_d = 1e5, 3e5 ")]
    cases = grid_cases(grids)
    assert [c.number for c in cases] == list(range(1, 7))
    assert [c.params for c in cases[:3]] == [
        (("actuator", "effectiveness_d", "0.3"), ("actuator", "gap_right_d", "1e5")),
        (("actuator", "effectiveness_d", "0.3"), ("actuator", "gap_right_d", "3e5")),
        (("actuator", "effectiveness_d", "0.6"), ("actuator", "gap_right_d", "1e5"))]
    assert cases[-1].label == "actuator.effectiveness_d=1, actuator.gap_right_d=3e5"


def test_samples_are_reproducible_and_inside_the_ranges():
    ranges = [parse_range("actuator.effectiveness_d=0.2:1")]
    grids = [parse_grid("actuator.stuck_e=0,1")]
    a = sample_cases(grids, ranges, 20, seed=7)
    assert a == sample_cases(grids, ranges, 20, seed=7)
    assert a != sample_cases(grids, ranges, 20, seed=8)
    values = [float(c.params[0][2]) for c in a]
    assert all(0.2 <= v < 1 for v in values) and len(set(values)) == 20
    assert {c.params[1][2] for c in a} == {"0", "1"}


@pytest.mark.parametrize("text, message", [
    ("actuator.effectiveness_d", "expected component.name=v1,v2"),
    ("effectiveness_d=0.5", "expected component.name=v1,v2"),
    ("actuator.=0.5", "expected component.name=v1,v2"),
    ("actuator.effectiveness_d=", "expected component.name=v1,v2"),
    ("actuator.effectiveness_d=0.5,,1", "empty value in '0.5,,1'"),
    ("actuator.effectiveness_d=0.5,0.5", "a value is listed twice"),
])
def test_malformed_grid(text, message):
    with pytest.raises(UserError, match=message):
        parse_grid(text)


@pytest.mark.parametrize("text, message", [
    ("actuator.effectiveness_d=0.2", "expected component.name=low:high"),
    ("actuator.effectiveness_d=a:1", "'a' is not a number"),
    ("actuator.effectiveness_d=0:inf", "'inf' is not a finite number"),
    ("actuator.effectiveness_d=1:1", "low 1 must be below high 1"),
])
def test_malformed_range(text, message):
    with pytest.raises(UserError, match=message):
        parse_range(text)


def test_axes_once_and_samples_need_axes():
    with pytest.raises(UserError, match="given by two"):
        grid_cases([parse_grid("a.b=1,2"), parse_grid("a.b=3")])
    with pytest.raises(UserError, match="at least one --grid"):
        grid_cases([])
    with pytest.raises(UserError, match="--samples needs at least one --range"):
        sample_cases([], [], 3, 0)


def _rows():
    ok = {name: float(i) for i, name in enumerate(METRIC_COLUMNS)}
    ok["settling_d"] = math.inf
    return [{"case": 1, "status": "ok", "error": "", **ok, "seconds": 1.5},
            {"case": 2, "status": "error", "seconds": 0.1,
             "error": "component 'actuator' failed: 'effectiveness_d' = 0.0, must be | in (0, 1]"}]


def test_results_table(tmp_path):
    grids = [parse_grid("actuator.effectiveness_d=0.5,0")]
    cases = grid_cases(grids)
    paths = write_results(_rows(), cases, grids, tmp_path, plots=False, command="riser-cosim x")
    with open(paths["csv"], newline="") as f:
        table = list(csv.DictReader(f))
    assert list(table[0])[:5] == ["case", "actuator.effectiveness_d", "status", "error",
                                  METRIC_COLUMNS[0]]
    assert table[0]["settling_d"] == "inf" and table[0]["actuator.effectiveness_d"] == "0.5"
    assert table[1]["status"] == "error" and "must be | in (0, 1]" in table[1]["error"]
    assert table[1]["peak_force_d"] == ""
    text = paths["markdown"].read_text()
    assert "| 1 | 0.5 | " in text and "never" in text
    assert "must be \\| in (0, 1]" in text          # the error cell keeps the table intact
    assert "2 cases, 1 ran to the end, 1 failed." in text and "`riser-cosim x`" in text
    assert markdown_table(_rows(), cases, grids).count("\n|") == 3


def test_plot(tmp_path):
    pytest.importorskip("matplotlib")
    grids = [parse_grid("actuator.effectiveness_d=0.5,0"), parse_grid("actuator.gap_right_d=1")]
    paths = write_results(_rows(), grid_cases(grids), grids, tmp_path)
    assert paths["plot"].stat().st_size > 1000
