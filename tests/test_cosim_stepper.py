"""The compiled step loop (ssp.cosim.stepper) against the Python loop: bit-identical rows
and files on the riser (pythonfmu and native editions, both algorithms, a scenario) and
on the test systems; the same errors, rows and notes for a failing FMU, a non-finite
output, an FMU ending the run early, warnings; manipulators acting mid-run; observers
that implement only step_complete; signals; and where the Python loop stays."""
import ctypes
import logging
import signal

import numpy as np
import pytest

from ssp.cosim import Algorithm, GaussSeidel, Observer, Settings, Simulation, read_csv
from ssp.cosim import stepper
from ssp.cosim.manipulators import Manipulator
from ssp.cosim.master import run_to_csv
from ssp.cosim.scenario import read_scenario
from ssp.cosim.units import RealUnit
from ssp.description import Override
from ssp.description.ssd import load_system
from ssp.errors import Interrupted, SimulationError
from ssp.riser import HERE
from systems import write_loop_ssd, write_ssd

ALGORITHMS = ["gauss-seidel", "jacobi"]
NATIVE = {"plant": "riser_plant", "actuator": "actuator", "controller": "afftc"}


@pytest.fixture
def calls(monkeypatch):
    """The (k, pos, k_end) of every call of the C loop, kept in the returned list."""
    made = []
    run = stepper.Stepper.run

    def spy(self, k, pos, k_end):
        made.append((k, pos, k_end))
        return run(self, k, pos, k_end)

    monkeypatch.setattr(stepper.Stepper, "run", spy)
    return made


@pytest.fixture
def loop(tmp_path, test_fmus):
    return load_system(write_loop_ssd(tmp_path, test_fmus))


def outcome(system, settings, compiled: bool, observers=(), manipulators=()):
    """What a run leaves: rows (as bytes), times, names, ended_early, and the error."""
    settings.compiled_loop = compiled
    error = None
    with Simulation(system, settings) as sim:
        for observer in observers:
            sim.add_observer(observer)
        for manipulator in manipulators:
            sim.add_manipulator(manipulator)
        try:
            sim.run()
        except SimulationError as failure:
            error = (str(failure), failure.component, failure.time, failure.last_good_time)
        result = sim.result
    return {"rows": result.rows, "data": result.table().tobytes(),
            "time": result.time.tobytes(), "names": result.names,
            "ended_early": result.ended_early, "error": error}


def both(system, make_settings, calls, **kwargs):
    """The outcomes of the Python loop and of the compiled one, which must have run."""
    python = outcome(system, make_settings(), False, **kwargs)
    assert calls == []
    compiled = outcome(system, make_settings(), True, **kwargs)
    assert calls, "the compiled loop did not run"
    return python, compiled


# -- bit-identical results -------------------------------------------------------------

@pytest.mark.integration
@pytest.mark.parametrize("edition", ["pythonfmu", "native"])
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_the_riser_with_a_scenario_is_bit_identical(riser_folder, native_fmus, calls,
                                                    edition, algorithm):
    system = load_system(riser_folder("stepper"))
    if edition == "native":
        for component, fmu in NATIVE.items():
            system = system.with_source(component, native_fmus[fmu])
    scenario = read_scenario(HERE / "scenarios" / "combined.json")
    python, compiled = both(system, lambda: Settings(stop=130.0, algorithm=algorithm,
                                                     scenario=scenario), calls)
    assert python == compiled
    assert python["rows"] == 2167 and python["error"] is None
    # a segment starts at each scenario change (the first steps from 50, 80 and 120 s)
    assert {834, 1334, 2000} <= {k for k, pos, _ in calls if pos == 0}


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("interval", [None, 0.3])
def test_the_test_systems_are_bit_identical_and_so_are_their_files(
        tmp_path, test_fmus, calls, algorithm, interval):
    """A loop of three (an integrator, a gain and a settling lag) over 1001 steps, every
    row or every third (and the last)."""
    system = load_system(write_ssd(
        tmp_path, test_fmus,
        [("i", "integrator", {"x0": 1.0}), ("g", "gain", {"k": -0.7}),
         ("s", "settle", {"T": 0.4, "c": 0.25})],
        [("i", "y", "g", "u"), ("g", "y", "s", "u"), ("s", "y", "i", "u")],
        stop=100.1, step=0.1))
    files = []
    for compiled in (False, True):
        settings = Settings(algorithm=algorithm, interval=interval, compiled_loop=compiled)
        out = tmp_path / f"{compiled}.csv"
        run_to_csv(Simulation(system, settings), out)
        files.append(out.read_bytes())
    assert files[0] == files[1]
    assert calls
    calls.clear()
    python, compiled = both(system, lambda: Settings(algorithm=algorithm, interval=interval),
                            calls)
    assert python == compiled
    assert python["rows"] == (1002 if interval is None else 335)
    names, data = read_csv(tmp_path / "True.csv")
    assert len(data) == python["rows"] and np.all(np.diff(data[:, 0]) > 0)


# -- failures, endings, warnings -------------------------------------------------------

@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_a_failing_fmu_gives_the_same_error_and_rows(loop, test_fmus, calls, algorithm):
    system = loop.with_source("integrator", test_fmus["failing"])
    python, compiled = both(system, lambda: Settings(algorithm=algorithm), calls)
    assert python == compiled
    message, component, time, last_good = compiled["error"]
    assert (component, time, last_good, compiled["rows"]) == ("integrator", 1.0, 1.0, 11)
    assert message.startswith("component 'integrator' (failing.fmu) failed in the step "
                              "from t = 1 s")


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_a_non_finite_output_gives_the_same_error_and_rows(loop, test_fmus, calls, algorithm):
    system = loop.with_source("integrator", test_fmus["crashy"])
    python, compiled = both(system, lambda: Settings(
        algorithm=algorithm, params=[Override.parse("integrator.mode=5")]), calls)
    assert python == compiled
    assert compiled["error"] == ("component 'integrator' (crashy.fmu) returned the "
                                 "non-finite output 'y' = nan at t = 1.1 s", "integrator",
                                 1.1, 1.0)
    assert compiled["rows"] == 11


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("interval", [None, 0.3])
def test_an_fmu_ending_the_run_early_ends_it_alike(loop, test_fmus, calls, caplog, algorithm,
                                                   interval):
    """flaky's mode 1 from 1.25 s: doStep from 1.3 s returns False, the run ends there."""
    caplog.set_level(logging.INFO, logger="ssp.cosim.execution")
    system = loop.with_source("integrator", test_fmus["flaky"])

    def settings():
        return Settings(algorithm=algorithm, interval=interval,
                        params=[Override.parse("integrator.mode=1"),
                                Override.parse("integrator.at=1.25")])
    python = outcome(system, settings(), False)
    notes = [r.getMessage() for r in caplog.records]
    caplog.clear()
    compiled = outcome(system, settings(), True)
    assert calls
    assert python == compiled
    assert [r.getMessage() for r in caplog.records] == notes and len(notes) == 1
    assert compiled["ended_early"] == ("integrator", 1.3)
    # the step from 1.3 s ended at its start: the last row is the last recorded up to it
    assert np.frombuffer(compiled["time"])[-1] == (1.3 if interval is None else 1.2)
    assert compiled["error"] is None


def _wrapped_calls(monkeypatch, component: str | None, statuses: dict, log=None):
    """Make the step calls of ``component`` (None: of every one) C callbacks around its
    FMU's own, which return ``statuses[(function, n)]`` at their n-th call (counting
    from 1) in place of the FMU's status: the same functions for the Python loop and
    the C one. With ``log`` (a list), each call appends what it was given."""
    bind = RealUnit.bind_calls
    keep = []

    def bind_calls(self, on_status, on_end=None):
        bind(self, on_status, on_end)
        if component is not None and self.name != component:
            return
        counts = {"set": 0, "step": 0, "get": 0}
        name = self.name

        def wrap(kind, prototype, real):
            def call(*args):
                counts[kind] += 1
                status = real(*args)
                if log is not None:
                    log.append(_given(name, kind, args))
                return statuses.get((kind, counts[kind]), status)
            made = prototype(call)
            keep.append(made)
            return made

        c = ctypes
        real_io = c.CFUNCTYPE(c.c_int, c.c_void_p, c.POINTER(c.c_uint), c.c_size_t,
                              c.POINTER(c.c_double))
        step = c.CFUNCTYPE(c.c_int, c.c_void_p, c.c_double, c.c_double, c.c_int)
        self._set_real = wrap("set", real_io, self._set_real)
        self._do_step = wrap("step", step, self._do_step)
        self._get_real = wrap("get", real_io, self._get_real)

    monkeypatch.setattr(RealUnit, "bind_calls", bind_calls)
    return keep


def _given(name, kind, args):
    """What a step call was given: (component, function, its arguments as values)."""
    if kind == "step":
        return (name, kind, args[1], args[2], args[3])
    n = args[2]
    values = args[3][:n] if kind == "set" else None  # what an fmi2GetReal returns varies
    return (name, kind, n, args[1][:n], values)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
@pytest.mark.parametrize("interval", [None, 0.3])
def test_the_fmus_get_the_same_calls_with_the_same_arguments(tmp_path, test_fmus, monkeypatch,
                                                             calls, algorithm, interval):
    """Every fmi2SetReal, fmi2DoStep and fmi2GetReal of the run, in order: value
    references, counts, input values, t, h and noSetFMUStatePriorToCurrentPoint. The
    settle lag has an output only recorded (clock), read at recorded points only."""
    system = load_system(write_ssd(
        tmp_path, test_fmus, [("i", "integrator", {"x0": 1.0}), ("s", "settle", {"T": 0.4})],
        [("i", "y", "s", "u"), ("s", "y", "i", "u")], stop=3.0, step=0.1))
    logs = []
    for compiled in (False, True):
        log = []
        with monkeypatch.context() as patch:
            _wrapped_calls(patch, None, {}, log)
            outcome(system, Settings(algorithm=algorithm, interval=interval), compiled)
        logs.append(log)
    assert calls and logs[0] == logs[1]
    assert len(logs[0]) == 30 * 2 * 3
    gets = [n for name, kind, n, *_ in logs[0] if (name, kind) == ("s", "get")]
    assert gets == ([2] * 30 if interval is None else [1, 1, 2] * 10)


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_warnings_are_noted_once_and_the_run_goes_on_alike(loop, monkeypatch, calls, caplog,
                                                           algorithm):
    """fmi2Warning from each of the three calls of the gain; the C resumes after each."""
    caplog.set_level(logging.INFO, logger="ssp")
    _wrapped_calls(monkeypatch, "gain", {("set", 3): 1, ("step", 5): 1, ("get", 9): 1,
                                         ("step", 12): 1})
    python = outcome(loop, Settings(algorithm=algorithm), False)
    notes = [r.getMessage() for r in caplog.records]
    caplog.clear()
    compiled = outcome(loop, Settings(algorithm=algorithm), True)
    assert python == compiled and compiled["rows"] == 21
    assert [r.getMessage() for r in caplog.records] == notes
    assert len(notes) == 1 and "fmi2Warning from fmi2SetReal at t = 0.2 s" in notes[0]
    assert sum(1 for _, pos, _ in calls if pos) == 4  # a resumed call per warning


@pytest.mark.parametrize("function, where", [("set", "in fmi2SetReal before the step"),
                                             ("get", "in fmi2GetReal after the step"),
                                             ("step", "in the step")])
@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_an_error_status_of_each_call_gives_the_same_error(loop, monkeypatch, calls, algorithm,
                                                           function, where):
    _wrapped_calls(monkeypatch, "gain", {(function, 7): 3})
    python, compiled = both(loop, lambda: Settings(algorithm=algorithm), calls)
    assert python == compiled
    message, component, time, last_good = compiled["error"]
    assert (component, time, compiled["rows"]) == ("gain", 0.6, 7)
    assert message == (f"component 'gain' (gain.fmu) failed {where} from t = 0.6 s: "
                       f"fmi2{dict(set='SetReal', get='GetReal', step='DoStep')[function]} "
                       "returned fmi2Error")


# -- manipulators and observers --------------------------------------------------------

class Retune(Manipulator):
    """Sets the gain's k at steps 5 and 13 and reads the integrator each time."""

    def __init__(self):
        self.seen = []

    def steps(self, n_steps):
        return [5, 13]

    def simulation_initialized(self, components):
        self.components = components

    def step_commencing(self, step, time):
        self.seen.append((step, time, self.components.read("integrator", "y")))
        self.components.set("gain", "k", -1.0 - step / 10, time)


class Watcher(Observer):
    """Only step_complete: keeps what it sees, the signal vector included."""

    def simulation_initialized(self, signals):
        self.signals = signals
        self.seen = []

    def step_complete(self, step, time):
        self.seen.append((step, time, self.signals.vector.copy().tobytes(),
                          self.signals.value("integrator.y")))


@pytest.mark.parametrize("algorithm", ALGORITHMS)
def test_a_manipulator_acts_before_its_steps_alike(loop, calls, algorithm):
    python_retune, compiled_retune = Retune(), Retune()
    python = outcome(loop, Settings(algorithm=algorithm), False,
                     manipulators=[python_retune])
    compiled = outcome(loop, Settings(algorithm=algorithm), True,
                       manipulators=[compiled_retune])
    assert python == compiled
    assert python_retune.seen == compiled_retune.seen and len(python_retune.seen) == 2
    assert calls == [(0, 0, 5), (5, 0, 13), (13, 0, 20)]


@pytest.mark.parametrize("interval", [None, 0.3])
def test_an_observer_with_only_step_complete_sees_what_it_sees_in_the_python_loop(
        loop, calls, interval):
    seen = []
    for compiled in (False, True):
        watcher = Watcher()
        result = outcome(loop, Settings(stop=30.0, interval=interval), compiled,
                         observers=[watcher], manipulators=[Retune()])
        seen.append((watcher.seen, result))
    assert seen[0] == seen[1]
    assert len(seen[0][0]) == (300 if interval is None else 100)
    assert len(calls) > 2  # several blocks, each split into calls of step_complete


def test_a_block_observer_gets_the_rows_in_order(loop, calls):
    class Blocks(Observer):
        def simulation_initialized(self, signals):
            self.place = signals.positions(["integrator.y"])[0]
            self.blocks = []

        def steps_complete(self, steps, times, rows, vector):
            self.blocks.append((steps.tolist(), times.tolist(), rows[:, self.place].tolist()))

    blocks = Blocks()
    result = outcome(loop, Settings(stop=30.0), True, observers=[blocks])
    steps = [k for b in blocks.blocks for k in b[0]]
    values = [v for b in blocks.blocks for v in b[2]]
    recorded = np.frombuffer(result["data"]).reshape(result["rows"], -1)
    assert steps == list(range(1, 301))
    assert values == recorded[1:, result["names"].index("integrator.y")].tolist()
    assert [b[0][0] for b in blocks.blocks] == [k + 1 for k, _, _ in calls]


# -- signals and segments -------------------------------------------------------------

def test_segments_are_bounded_in_steps_and_in_time(loop, calls, monkeypatch):
    python = outcome(loop, Settings(stop=100.0), False)
    compiled = outcome(loop, Settings(stop=100.0), True)
    assert python == compiled
    assert all(end - k <= stepper.SEGMENT_STEPS for k, _, end in calls)
    assert [k for k, _, _ in calls] == list(range(0, 1000, stepper.SEGMENT_STEPS))
    calls.clear()
    monkeypatch.setattr(stepper, "SEGMENT_SECONDS", 1e-9)  # every call returns after a step
    assert outcome(loop, Settings(stop=100.0), True) == python
    assert [k for k, _, _ in calls] == list(range(1000))


def test_a_signal_as_the_c_returns_keeps_the_rows_of_its_call(loop, monkeypatch):
    run = stepper.Stepper.run

    def interrupted(self, k, pos, k_end):
        stop = run(self, k, pos, k_end)
        if stop.k >= 300:
            raise Interrupted(signal.SIGINT)
        return stop

    monkeypatch.setattr(stepper.Stepper, "run", interrupted)
    with Simulation(loop, Settings(stop=100.0)) as sim:
        with pytest.raises(Interrupted):
            sim.run()
        assert sim.result.rows == 2 * stepper.SEGMENT_STEPS + 1  # steps 0 .. 512
        assert sim.result.time[-1] == pytest.approx(51.2)


def test_a_signal_inside_an_fmus_python_interrupts_alike(loop, test_fmus, calls):
    """flaky's mode 4 sends its process SIGINT from its doStep at 1 s."""
    system = loop.with_source("integrator", test_fmus["flaky"])
    rows = []
    for compiled in (False, True):
        settings = Settings(params=[Override.parse("integrator.mode=4")],
                            compiled_loop=compiled)
        with Simulation(system, settings) as sim:
            with pytest.raises(Interrupted) as info:
                sim.run()
            rows.append((sim.result.rows, info.value.signum))
    assert rows[0] == rows[1] == (11, signal.SIGINT)
    assert calls


# -- where the Python loop stays ------------------------------------------------------

class Custom(GaussSeidel):
    """A user's subclass: it may step differently, so it keeps the Python loop."""


class Plain(Algorithm):
    def step(self, t, h, t_next, recorded):
        for unit in self.units:
            unit.set_inputs(t)
            unit.do_step(t, h)
            unit.get_outputs(t, recorded)
            self.check_finite(unit, t_next, t)


@pytest.mark.parametrize("settings", [
    Settings(algorithm=Custom), Settings(algorithm=Plain), Settings(compiled_loop=False),
    Settings(isolate=True)], ids=["subclass", "user algorithm", "off", "isolated"])
def test_the_python_loop_stays_where_the_compiled_one_does_not_apply(loop, calls, settings):
    result = outcome(loop, settings, settings.compiled_loop)
    assert calls == []
    assert result["rows"] == 21 and result["error"] is None


def test_without_a_compiler_the_python_loop_runs_and_says_so_once(loop, calls, monkeypatch,
                                                                  caplog):
    monkeypatch.setattr(stepper, "_library", lambda: (None, "no C compiler found"))
    from ssp.cosim import execution
    execution._note_once.cache_clear()
    reference = outcome(loop, Settings(), False)
    assert outcome(loop, Settings(), True) == reference
    assert outcome(loop, Settings(), True) == reference
    execution._note_once.cache_clear()
    assert calls == []
    notes = [r.getMessage() for r in caplog.records if r.name == "ssp.cosim.execution"]
    assert notes == ["compiled step loop unavailable (no C compiler found); stepping in Python"]
