"""Scenarios on the riser system: each change acts from its communication point on and
not before, in both algorithms; the command line takes --scenario; bad entries stop the
run before anything is loaded."""
import json

import numpy as np
import pytest

from ssp.cli import main
from ssp.errors import UserError
from ssp.cosim import Settings, Simulation
from ssp.cosim.observers import read_csv
from ssp.cosim import check_scenario
from ssp.cosim.scenario import parse_scenario, read_scenario
from ssp.riser import shipped_scenarios
from ssp.description.ssd import load_system

pytestmark = pytest.mark.integration

H = 0.06
T_EVENT = 3.0            # a communication point: step 50
K = 50
STOP = 4.8               # 80 steps
HEALTHY = [{"time": 0.0, "variable": f"{v}_{j}", "value": x}
           for v, x in (("effectiveness", 1.0), ("fault_amplitude", 0.0)) for j in "def"]


@pytest.fixture(scope="module")
def riser(riser_folder):
    return riser_folder("riser_scenario")


@pytest.fixture(scope="module")
def system(riser):
    return load_system(riser)


def _scenario(extra=(), **top):
    data = {"defaults": {"model": "actuator", "action": "override"},
            "events": HEALTHY + list(extra), **top}
    return parse_scenario(data, "test.json")


def _run(system, scenario, algorithm="gauss-seidel", stop=STOP):
    with Simulation(system, Settings(stop=stop, algorithm=algorithm, scenario=scenario)) as sim:
        return sim.run()


@pytest.fixture(scope="module", params=["gauss-seidel", "jacobi"])
def healthy(request, system):
    return request.param, _run(system, _scenario(), request.param)


def _first_difference(a, b) -> int:
    rows = np.flatnonzero(np.any(a.table() != b.table(), axis=1))
    return int(rows[0]) if rows.size else -1


def test_fault_acts_from_its_time_and_not_before(system, healthy):
    algorithm, base = healthy
    rec = _run(system, _scenario([{"time": T_EVENT, "variable": "fault_amplitude_d",
                                   "value": 1e5}]), algorithm)
    assert rec.time[K] == T_EVENT
    # every signal identical up to and including the row at t = 3 s (the outputs there
    # belong to the step before), the force different from the step that starts there
    assert _first_difference(rec, base) == K + 1
    force, force0 = rec.column("actuator.force_d"), base.column("actuator.force_d")
    t = rec.time
    np.testing.assert_array_equal(force[: K + 1], force0[: K + 1])
    # the floating fault of eq. (16): u = eta b + A sin(t), added from t = 3.06 s on
    np.testing.assert_allclose(force[K + 1] - force0[K + 1], 1e5 * np.sin(t[K + 1]), rtol=1e-9)
    for j in "ef":  # only direction d is faulted: e and f change through the plant only
        assert rec.column(f"actuator.force_{j}")[K + 1] == base.column(f"actuator.force_{j}")[K + 1]


def test_effectiveness_drops_exactly_at_its_time(system, healthy):
    algorithm, base = healthy
    drop = [{"time": T_EVENT, "variable": f"effectiveness_{j}", "value": 0.3} for j in "def"]
    rec = _run(system, _scenario(drop), algorithm)
    assert _first_difference(rec, base) == K + 1
    for j in "def":
        b, u = rec.column(f"actuator.backlash_{j}"), rec.column(f"actuator.force_{j}")
        np.testing.assert_array_equal(u[: K + 1], b[: K + 1])           # eta = 1 before
        np.testing.assert_allclose(u[K + 1:], 0.3 * b[K + 1:], rtol=1e-12)  # 0.3 after


def test_stuck_actuator_holds_its_force_from_its_time(system, healthy):
    algorithm, base = healthy
    rec = _run(system, _scenario([{"time": T_EVENT, "variable": "stuck_d", "value": 1.0}]),
               algorithm)
    force, force0 = rec.column("actuator.force_d"), base.column("actuator.force_d")
    np.testing.assert_array_equal(force[: K + 1], force0[: K + 1])
    assert np.all(force[K:] == force0[K]) and force0[K + 1] != force0[K]
    assert _first_difference(rec, base) == K + 1


def test_end_inside_the_run_restores_the_bound_values(system, healthy):
    algorithm, base = healthy
    fault = [{"time": T_EVENT, "variable": "fault_amplitude_d", "value": 1e5}]
    # without the healthy entries the .ssv values (paper: A = 100 N) return at the end
    scenario = parse_scenario({"defaults": {"model": "actuator", "action": "override"},
                               "events": fault, "end": 3.6}, "end.json")
    with Simulation(system, Settings(stop=STOP, algorithm=algorithm, scenario=scenario)) as sim:
        sim.run()
        assert sim.read("actuator", "fault_amplitude_d") == 100.0


def test_shipped_scenarios_fit_the_paper_run(system):
    for name, path in shipped_scenarios().items():
        events = check_scenario(read_scenario(path), system, Settings())
        assert 0 in events, name
    combined = check_scenario(read_scenario(shipped_scenarios()["combined"]), system, Settings())
    assert sorted(combined) == [0, 834, 1334, 2000]   # 0, 50.04, 80.04 and 120 s at h = 0.06 s


def test_run_and_compare_take_a_scenario(tmp_path, riser, built_fmus, capsys):
    scenario = tmp_path / "fault.json"
    scenario.write_text(json.dumps({"defaults": {"model": "actuator", "action": "override"},
                                    "events": HEALTHY + [{"time": 0.6, "variable": "stuck_e",
                                                          "value": 1.0}]}))
    with_s, without = tmp_path / "with.csv", tmp_path / "without.csv"
    assert main(["run", str(riser), "--stop", "1.2", "--scenario", str(scenario),
                 "--out", str(with_s)]) == 0, capsys.readouterr().err
    assert main(["run", str(riser), "--stop", "1.2", "--out", str(without)]) == 0
    names, a = read_csv(with_s)
    _, b = read_csv(without)
    e = names.index("actuator.force_e") + 1
    assert np.all(a[10:, e] == a[10, e]) and not np.all(b[10:, e] == b[10, e])
    out = tmp_path / "compare"
    argv = ["compare", str(riser), "--stop", "1.2", "--scenario", str(scenario), "--no-plots",
            "--swap", f"controller={built_fmus['afftc']}",
            "--swap", f"controller={built_fmus['pd']}",
            "--out", str(out)]
    assert main(argv) == 0, capsys.readouterr().err
    for variant in ("afftc", "pd"):
        names, data = read_csv(out / f"{variant}.csv")
        e = names.index("actuator.force_e") + 1
        assert np.all(data[10:, e] == data[10, e])


@pytest.mark.parametrize("entry, message", [
    ({"time": 0.6, "variable": "stuck_x", "value": 1}, "has no variable 'stuck_x'"),
    ({"time": 0.6, "model": "plant", "variable": "EA", "value": 1e9},
     "'EA' is a fixed parameter of riser_plant.fmu"),
    ({"time": 0.6, "model": "controller", "variable": "k_d", "value": 1e6},
     "'k_d' is a fixed parameter of afftc.fmu"),
    ({"time": 0.6, "model": "vessel", "variable": "stuck_d", "value": 1},
     "unknown component 'vessel'"),
    ({"time": 0.6, "variable": "stuck_d", "value": "on"}, "value 'on' is not a number"),
])
def test_bad_entries_are_one_line_errors_before_anything_runs(tmp_path, riser, capsys, entry,
                                                               message):
    scenario = tmp_path / "bad.json"
    scenario.write_text(json.dumps({"defaults": {"model": "actuator", "action": "override"},
                                    "events": [entry]}))
    out = tmp_path / "out.csv"
    assert main(["run", str(riser), "--stop", "1.2", "--scenario", str(scenario),
                 "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("riser-cosim: error: ") and err.count("\n") == 1, err
    assert message in err and str(scenario) in err
    assert not out.exists()


def test_schedule_errors_come_before_instantiation(system, monkeypatch):
    import ssp.cosim.master

    def no_instantiation(self):
        raise AssertionError("instantiated")
    monkeypatch.setattr(ssp.cosim.master.Simulation, "instantiate", no_instantiation)
    scenario = _scenario([{"time": 60.0, "variable": "stuk_d", "value": 1.0}])
    with pytest.raises(UserError, match="has no variable 'stuk_d'"):
        Simulation(system, Settings(stop=STOP, scenario=scenario))
