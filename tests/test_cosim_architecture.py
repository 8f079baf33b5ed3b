"""The engine's parts as libcosim shapes them: an algorithm is a class the execution
runs without knowing it, observers see each recorded point through Signals,
manipulators change variables before the steps they ask for, both kinds of unit are
one Protocol, and the engine speaks of Settings fields, never of a command line."""
import inspect
import re
import tokenize
from pathlib import Path

import numpy as np
import pytest

import ssp
from ssp.cosim import (Algorithm, Changes, Manipulator, Observer, Settings, Simulation,
                       Unit, simulate)
from ssp.cosim import exchange
from ssp.cosim.units import RealUnit
from ssp.description.interface import connection_links, read_interfaces
from ssp.description.ssd import load_system
from ssp.errors import SettingsError, UserError
from systems import recorded_bar, write_loop_ssd

K, X0 = -0.5, 1.0  # the loop's gain and the integrator's start value
COSIM = Path(ssp.__file__).parent / "cosim"


@pytest.fixture
def loop(tmp_path, test_fmus):
    return load_system(write_loop_ssd(tmp_path, test_fmus))


class JacobiByHand(Algorithm):
    """A third algorithm, written here: Jacobi's step, counted."""

    name = "jacobi-by-hand"

    def __init__(self):
        super().__init__()
        self.steps = []

    def step(self, t, h, t_next, recorded):
        self.steps.append((t, h, t_next, recorded))
        for unit in self.units:
            unit.set_inputs(t)
        for unit in self.units:
            unit.do_step(t, h)
        for unit in self.units:
            unit.get_outputs(t, recorded)
            self.check_finite(unit, t_next, t)


def test_an_algorithm_of_its_own_runs_without_a_change_to_the_execution(loop):
    jacobi = simulate(loop, Settings(algorithm="jacobi")).table()
    gauss_seidel = simulate(loop, Settings()).table()
    assert not np.array_equal(jacobi, gauss_seidel)
    mine = JacobiByHand()
    with Simulation(loop, Settings(algorithm=mine)) as sim:
        rows = sim.run().table()
    assert sim.algorithm is mine and sim.order == ["integrator", "gain"]
    assert np.array_equal(rows, jacobi)
    assert len(mine.steps) == 20 and mine.steps[0][:3] == (0.0, 0.1, 0.1)
    # a class is made into one algorithm per execution
    assert np.array_equal(simulate(loop, Settings(algorithm=JacobiByHand)).table(), jacobi)


def test_an_unknown_algorithm_names_the_field(loop):
    with pytest.raises(SettingsError) as info:
        Simulation(loop, Settings(algorithm="newton"))
    assert info.value.field == "algorithm"
    assert str(info.value) == "unknown algorithm 'newton' (choose gauss-seidel or jacobi)"


class Watch(Observer):
    """Every callback, with the step, the time and the values of two columns."""

    def __init__(self, names=("integrator.y", "gain.y")):
        self.names = list(names)
        self.seen = []
        self.ended = 0

    def simulation_initialized(self, signals):
        self.signals = signals
        self.places = signals.positions(self.names)
        self.seen.append(("initialized", 0, float(signals.times[0]), self._values()))

    def step_complete(self, step, time):
        self.seen.append(("step", step, time, self._values()))

    def simulation_ended(self):
        self.ended += 1

    def _values(self):
        return self.signals.vector.take(self.places).tolist()


@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_an_observer_sees_every_step_with_its_time_and_values(loop, algorithm):
    watch = Watch()
    with Simulation(loop, Settings(algorithm=algorithm)) as sim:
        assert sim.add_observer(watch) is watch
        rec = sim.run()
    assert [kind for kind, *_ in watch.seen] == ["initialized"] + ["step"] * 20
    assert [step for _, step, _, _ in watch.seen] == list(range(21))
    assert [t for _, _, t, _ in watch.seen] == rec.time.tolist()
    assert [v for *_, v in watch.seen] == np.column_stack(
        [rec.column("integrator.y"), rec.column("gain.y")]).tolist()
    assert watch.ended == 1
    assert watch.signals.names == rec.names
    assert watch.signals.value("gain.y") == rec.column("gain.y")[-1]


def test_an_observer_sees_the_recorded_points_only(loop):
    watch = Watch(["gain.y"])
    with Simulation(loop, Settings(interval=0.5, record=("gain.*",))) as sim:
        sim.add_observer(watch)
        rec = sim.run()
    assert [step for _, step, _, _ in watch.seen] == [0, 5, 10, 15, 20]
    assert [t for _, _, t, _ in watch.seen] == rec.time.tolist() == [0.0, 0.5, 1.0, 1.5, 2.0]
    assert watch.signals.names == rec.names == ["gain.u", "gain.y"]
    with pytest.raises(KeyError, match="no recorded column 'integrator.y'"):
        watch.signals.positions(["integrator.y"])


def test_an_observer_hears_the_end_of_a_failed_run(loop, test_fmus):
    watch = Watch()
    system = loop.with_source("integrator", test_fmus["failing"])
    with pytest.raises(ssp.SimulationError):
        with Simulation(system, Settings()) as sim:
            sim.add_observer(watch)
            sim.run()
    assert watch.ended == 1 and watch.seen[-1][1] == 10  # the last good point, t = 1 s


class SetGain(Manipulator):
    """Sets gain.k before the steps ``at``; notes every call."""

    def __init__(self, at, value):
        self.at, self.value, self.calls = list(at), value, []

    def steps(self, n_steps):
        return self.at

    def simulation_initialized(self, components):
        self.components = components

    def step_commencing(self, step, time):
        self.calls.append((step, time, self.components.read("gain", "k")))
        self.components.set("gain", "k", self.value, time)


def _jacobi_loop(gains, h):
    """The loop under Jacobi: x_{k+1} = x_k + h y_k, y_{k+1} = k_k x_k."""
    x, y = [X0], [0.0]
    for k, gain in enumerate(gains):
        x, y = x + [x[-1] + h[k] * y[-1]], y + [gain * x[-1]]
    return x, y


def test_a_manipulator_changes_a_variable_before_the_steps_it_asks_for(loop):
    change = SetGain([10], -2.0)
    with Simulation(loop, Settings(algorithm="jacobi")) as sim:
        assert sim.add_manipulator(change) is change
        rec = sim.run()
    assert change.calls == [(10, 1.0, K)]
    x, y = _jacobi_loop([K] * 10 + [-2.0] * 10, np.diff(rec.time))
    assert np.array_equal(rec.column("integrator.y"), x)
    assert np.array_equal(rec.column("gain.y"), y)


def test_a_manipulator_without_steps_is_called_before_every_step(loop):
    class Every(Manipulator):
        def __init__(self):
            self.calls = []

        def step_commencing(self, step, time):
            self.calls.append(step)
    every = Every()
    with Simulation(loop, Settings()) as sim:
        sim.add_manipulator(every)
        sim.run()
    assert every.calls == list(range(20))


def test_changes_set_values_by_name_and_name_a_bad_one(loop):
    changes = Changes({5: [("gain", "k", -2.0)], 15: [("gain", "k", K)]})
    with Simulation(loop, Settings(algorithm="jacobi")) as sim:
        sim.add_manipulator(changes)
        rec = sim.run()
    x, y = _jacobi_loop([K] * 5 + [-2.0] * 10 + [K] * 5, np.diff(rec.time))
    assert np.array_equal(rec.column("gain.y"), y)
    with pytest.raises(UserError, match="component 'gain' has no variable 'kk'"):
        with Simulation(loop, Settings()) as sim:
            sim.add_manipulator(Changes({3: [("gain", "kk", 1.0)]}))
            sim.run()


def test_both_kinds_of_unit_are_one_protocol(loop, tmp_path):
    real = Simulation(loop, Settings()).units["integrator"]
    interfaces = read_interfaces(loop)
    typed = exchange.lay_out(loop, interfaces, connection_links(loop, interfaces))[3]
    typed = typed["integrator"]
    assert type(real) is RealUnit and type(typed) is exchange.TypedUnit
    assert isinstance(real, Unit) and isinstance(typed, Unit)
    methods = [name for name, _ in inspect.getmembers(Unit, inspect.isfunction)
               if not name.startswith("_")]
    assert sorted(methods) == ["bind_calls", "do_step", "get_outputs", "read_outputs",
                               "set_inputs", "write_inputs"]
    for name in methods:
        protocol = inspect.signature(getattr(Unit, name))
        assert inspect.signature(getattr(RealUnit, name)) == protocol, name
        assert inspect.signature(getattr(exchange.TypedUnit, name)) == protocol, name


def test_a_record_pattern_that_matches_nothing_names_the_field_from_python(loop):
    with pytest.raises(SettingsError) as info:
        ssp.simulate(loop, ssp.Settings(record=["nope"]))
    assert info.value.field == "record"
    assert str(info.value) == (f"record 'nope': no output or connected input of "
                               f"{loop.origin} matches it")
    assert info.value.phrased({"record": "--record"}).startswith("--record 'nope': ")


def _texts(path: Path):
    """(line, kind, text) of the strings and names of a module (comments left out)."""
    with tokenize.open(path) as f:
        for token in tokenize.generate_tokens(f.readline):
            if token.type in (tokenize.STRING, tokenize.NAME, tokenize.OP):
                yield token.start[0], token.type, token.string


@pytest.mark.parametrize("path", sorted([*COSIM.glob("*.py"), *COSIM.parent.joinpath(
    "description").glob("*.py")]), ids=lambda p: f"{p.parent.name}/{p.name}")
def test_the_engine_speaks_of_settings_fields_and_writes_nothing_itself(path):
    tokens = list(_texts(path))
    flags = [(line, text) for line, kind, text in tokens
             if kind == tokenize.STRING and re.search(r"--[a-z]|riser-cosim", text)]
    assert flags == []
    code = [text for _, kind, text in tokens if kind != tokenize.STRING]
    writes = [i for i, text in enumerate(code)
              if (text == "print" and code[i + 1:i + 2] == ["("])
              or (text == "sys" and code[i + 1:i + 3] == [".", "stderr"])]
    assert writes == []


def test_the_progress_bar_moves_by_the_recorded_points(loop, monkeypatch):
    """With an interval the bar hears the recorded points only and moves by the steps
    between them: 20 steps in 4 moves of 5."""
    calls = recorded_bar(monkeypatch)
    simulate(loop, Settings(interval=0.5, progress=True))
    assert calls == [(20, True), 5, 5, 5, 5, "closed"]


def test_the_command_line_prints_the_engines_log_records(loop, monkeypatch, capsys):
    """A warning and a note of the engine, as the command line shows them; the handler
    is gone after the command."""
    import logging

    from ssp import cli

    def logs(args):
        logging.getLogger("ssp.cosim.execution").warning("component 'a' (a.fmu) %s", "slow")
        logging.getLogger("ssp.cosim.execution").info("a note\n  on two lines")
        return 0
    monkeypatch.setitem(cli.COMMANDS, "validate", logs)
    handlers = list(logging.getLogger("ssp").handlers)
    assert cli.main(["validate", str(loop.origin)]) == 0
    assert capsys.readouterr().err.splitlines() == [
        "riser-cosim: warning: component 'a' (a.fmu) slow",
        "riser-cosim: note: a note on two lines"]
    assert logging.getLogger("ssp").handlers == handlers
