"""The engine on the tiny loop: a scenario changing a tunable parameter mid-run (and
check_scenario), the CSV round trip, the FMU log's messages and the Ctrl-C flag."""
import signal

import numpy as np
import pytest

from ssp.cosim import Settings, Simulation, simulate
from ssp.cosim.fmilog import _without_place
from ssp.cosim.master import _Interrupts, check_scenario
from ssp.cosim.observers import read_csv
from ssp.cosim.scenario import parse_scenario
from ssp.description.ssd import load_system
from systems import write_loop_ssd

K, X0 = -0.5, 1.0


@pytest.fixture
def loop(tmp_path, test_fmus):
    return load_system(write_loop_ssd(tmp_path, test_fmus))


def _gain_scenario(end=1.5):
    return parse_scenario({"defaults": {"model": "gain", "action": "override"},
                           "events": [{"time": 1.0, "variable": "k", "value": -2.0}],
                           "end": end}, "s.json")


def test_a_scenario_changes_the_gain_from_its_point_and_reverts_at_the_end(loop):
    """Jacobi: y_{k+1} = k_k x_k with k = -2 for the steps from t = 1.0 s to 1.5 s."""
    rec = simulate(loop, Settings(algorithm="jacobi", scenario=_gain_scenario()))
    h = np.diff(rec.time)
    gains = [K] * 10 + [-2.0] * 5 + [K] * 5
    x, y = [X0], [0.0]
    for k in range(20):
        x, y = x + [x[-1] + h[k] * y[-1]], y + [gains[k] * x[-1]]
    assert np.array_equal(rec.column("integrator.y"), x)
    assert np.array_equal(rec.column("gain.y"), y)


def test_check_scenario_gives_the_schedule_without_running(loop):
    events = check_scenario(_gain_scenario(), loop, Settings())
    assert list(events) == [10, 15]
    assert [(c, v.name, value) for c, v, value in events[10]] == [("gain", "k", -2.0)]
    assert [(c, v.name, value) for c, v, value in events[15]] == [("gain", "k", K)]
    assert list(check_scenario(_gain_scenario(end=None), loop, Settings(stop=1.2))) == [10]


def test_the_csv_reads_back_exactly(loop, tmp_path):
    with Simulation(loop, Settings(step=0.3)) as sim:
        rec = sim.run()
    out = rec.write_csv(tmp_path / "out.csv")
    names, data = read_csv(out)
    assert names == rec.names and "gain.y" in rec and "gain.nothing" not in rec
    assert np.array_equal(data[:, 0], rec.time)
    assert np.array_equal(data[:, 1:], rec.table())


def test_read_csv_of_one_row_is_two_dimensional(tmp_path):
    path = tmp_path / "one.csv"
    path.write_text("time,a.y,b.y\n0.0,1.5,-2.0\n")
    names, data = read_csv(path)
    assert names == ["a.y", "b.y"] and data.tolist() == [[0.0, 1.5, -2.0]]


@pytest.mark.parametrize("message, expected", [
    ("plant: doStep at t = 1.2 s: tip force not finite", "tip force not finite"),
    ("plant: exitInitializationMode (parameters) at t = 0 s: bad EA", "bad EA"),
    ("plant: bad EA", "plant: bad EA"),                   # says no place: kept whole
    ("other: doStep at t = 1.2 s: x", "other: doStep at t = 1.2 s: x"),  # not this one
    ("plant: doStep at t = 1.2 s: ", "plant: doStep at t = 1.2 s: "),   # nothing left
])
def test_the_fmus_place_prefix_is_dropped(message, expected):
    assert _without_place("plant", message) == expected


def test_a_ctrl_c_is_noted_and_raised_and_the_handler_restored():
    before = signal.getsignal(signal.SIGINT)
    with _Interrupts() as interrupts:
        assert signal.getsignal(signal.SIGINT) == interrupts._handle
        with pytest.raises(KeyboardInterrupt):
            interrupts._handle(signal.SIGINT, None)
        assert interrupts.seen
    assert signal.getsignal(signal.SIGINT) is before
