"""The master on tiny FMUs (a gain, an integrator): algorithms, time, parameters, failure."""
import logging
from pathlib import Path

import numpy as np
import pytest

from ssp.errors import SimulationError, UserError
from ssp.cosim import Settings, Simulation, communication_points, simulate
from ssp.cosim.algorithms import exit_order_for, gauss_seidel_order
from ssp.description.ssd import load_system, read_ssd
from ssp.riser import DEFAULT_SSD
from ssp.description import Override
from ssp.cli import exit_status
from systems import write_loop_ssd

K, X0 = -0.5, 1.0


@pytest.fixture
def loop(tmp_path, test_fmus):
    return load_system(write_loop_ssd(tmp_path, test_fmus))


def test_jacobi_is_the_parallel_recurrence(loop):
    rec = simulate(loop, Settings(algorithm="jacobi"))
    h = np.diff(rec.time)  # the steps t_{k+1} - t_k, as libcosim passes them
    x, y = [X0], [0.0]  # y(t0) = k u with u read in initialisation mode (0, like libcosim)
    for k in range(20):
        x, y = x + [x[-1] + h[k] * y[-1]], y + [K * x[-1]]
    assert np.array_equal(rec.column("integrator.y"), x)
    assert np.array_equal(rec.column("gain.y"), y)
    # an input column is the output it is connected to, at the same time
    assert np.array_equal(rec.column("gain.u"), rec.column("integrator.y"))


def test_gauss_seidel_uses_the_fresh_output(loop):
    assert gauss_seidel_order(loop) == ["integrator", "gain"]
    rec = simulate(loop, Settings())
    h = np.diff(rec.time)
    x, y = [X0], [K * X0]  # integrator leaves initialisation first: y(t0) = k x(t0)
    for k in range(20):
        x.append(x[-1] + h[k] * y[-1])
        y.append(K * x[-1])
    assert np.array_equal(rec.column("integrator.y"), x)
    assert np.array_equal(rec.column("gain.y"), y)


def test_riser_orders():
    system = read_ssd(DEFAULT_SSD)
    assert gauss_seidel_order(system) == ["controller", "actuator", "plant"]
    assert exit_order_for(system) == ["plant", "controller", "actuator"]


def test_time_is_counted_in_integer_steps(loop):
    rec = simulate(loop, Settings(stop=1.0, step=0.06))
    assert rec.rows == 17  # 0, 0.06, ..., 0.96: the last point not after the stop
    assert rec.time[9] == 0.54 and rec.time[-1] == 0.96
    t = communication_points(0.0, 0.1, 3000)
    assert t[3000] == 300.0 and np.all(np.diff(t) > 0)


def test_parameters_apply_in_order_and_read_back(loop):
    # FMU default k = 2, the inline binding says -0.5, --param says -0.25
    with Simulation(loop, Settings()) as sim:
        sim.initialize()
        assert sim.read("gain", "k") == K
        assert sim.read("gain", "n") == 3 and sim.read("gain", "on") is True
    params = [Override("gain", "k", "-0.25"), Override("gain", "n", "7"),
              Override("gain", "on", "false"), Override("integrator", "x0", "2.5")]
    with Simulation(loop, Settings(params=params)) as sim:
        sim.initialize()
        assert sim.read("gain", "k") == -0.25
        assert sim.read("gain", "n") == 7 and sim.read("gain", "on") is False
        assert sim.read("integrator", "x0") == 2.5
        rec = sim.run()
    assert rec.column("integrator.y")[0] == 2.5
    assert np.all(rec.column("gain.y") == 0.0)  # switched off


def test_ssv_file_binding_reaches_the_fmu(tmp_path, test_fmus):
    (tmp_path / "gain.ssv").write_text(
        '<?xml version="1.0" encoding="UTF-8"?>\n'
        '<ssv:ParameterSet xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"'
        ' version="1.0" name="g"><ssv:Parameters>'
        '<ssv:Parameter name="k"><ssv:Real value="-3.75"/></ssv:Parameter>'
        '<ssv:Parameter name="n"><ssv:Integer value="11"/></ssv:Parameter>'
        '</ssv:Parameters></ssv:ParameterSet>\n')
    system = load_system(write_loop_ssd(
        tmp_path, test_fmus, k=None,
        gain_binding='<ssd:ParameterBinding source="gain.ssv"/>'))
    with Simulation(system) as sim:
        sim.initialize()
        assert sim.read("gain", "k") == -3.75 and sim.read("gain", "n") == 11


def test_bad_parameters_are_named(loop):
    cases = [
        ([("gain", "kk", "1")], "has no variable 'kk'"),
        ([("gain", "k", "fast")], "'fast' is not a number"),
        ([("gain", "n", "2.5")], "'2.5' is not an integer"),
        ([("gain", "on", "maybe")], "not a boolean"),
        ([("nobody", "k", "1")], "unknown component 'nobody'"),
        ([("gain", "y", "1")], "only parameters and inputs can be set"),
    ]
    for params, message in cases:
        with pytest.raises(UserError, match=message):
            Simulation(loop, Settings(params=[Override(*p) for p in params]))


@pytest.mark.parametrize("settings, message", [
    (Settings(step=0.0), "step 0.0 must be > 0"),
    (Settings(step=-1.0), "must be > 0"),
    (Settings(stop=0.0), "stop 0.0 must be > start"),
    (Settings(start=5.0, stop=1.0), "must be > start"),
    (Settings(algorithm="newton"), "unknown algorithm"),
])
def test_bad_times(loop, settings, message):
    with pytest.raises(UserError, match=message):
        Simulation(loop, settings)


def test_failure_mid_run_keeps_the_good_rows(loop, test_fmus):
    system = loop.with_source("integrator", test_fmus["failing"])
    with Simulation(system, Settings(stop=2.0)) as sim:
        with pytest.raises(SimulationError) as info:
            sim.run()
        rows = sim.result.rows
    message = str(info.value)
    assert "component 'integrator'" in message and "failing.fmu" in message
    assert "t = 1 s" in message and "deliberate failure" in message
    assert rows == 11 and sim.result.time[-1] == 1.0  # t = 0 .. 1.0, the last good point


def test_recorded_columns(loop):
    rec = simulate(loop, Settings(stop=0.3))
    assert rec.names == ["integrator.u", "integrator.y", "gain.u", "gain.y"]
    assert rec.table().shape == (4, 4)


class _Statuses:
    """A stand-in for a unit's library: ``function`` returns ``status`` from step
    ``after`` on (every other call goes to the FMU)."""

    def __init__(self, dll, function, status, after=0):
        self._dll, self._function, self._status, self._after = dll, function, status, after
        self.calls = 0

    def __getattr__(self, name):
        real = getattr(self._dll, name)
        if name != self._function:
            return real

        def call(*args):
            result = real(*args)
            self.calls += 1
            return self._status if self.calls > self._after else result
        return call


def _run_with_status(loop, component, function, status, algorithm="gauss-seidel", after=0):
    sim = Simulation(loop, Settings(stop=1.0, algorithm=algorithm))
    with sim:
        sim.instantiate()
        slave = sim.units[component].slave
        slave.dll = _Statuses(slave.dll, function, status, after)
        try:
            return sim.run(), None, sim
        except SimulationError as error:
            return None, error, sim


@pytest.mark.parametrize("function", ["fmi2DoStep", "fmi2GetReal", "fmi2SetReal"])
@pytest.mark.parametrize("status, name", [(2, "fmi2Discard"), (3, "fmi2Error"),
                                          (4, "fmi2Fatal")])
@pytest.mark.parametrize("algorithm", ["gauss-seidel", "jacobi"])
def test_any_failed_call_in_the_step_loop_stops_the_run(loop, function, status, name,
                                                        algorithm):
    rec, error, sim = _run_with_status(loop, "gain", function, status, algorithm, after=3)
    assert rec is None
    message = str(error)
    assert "component 'gain' (gain.fmu)" in message and f"{function} returned {name}" in message
    assert "t = 0.3 s" in message and error.time == pytest.approx(0.3)
    assert sim.result.rows == 4  # t = 0 .. 0.3


def test_a_warning_is_reported_once_and_the_run_goes_on(loop, caplog):
    caplog.set_level(logging.INFO, logger="ssp")
    rec, error, _ = _run_with_status(loop, "integrator", "fmi2DoStep", 1)
    assert error is None and rec.rows == 11
    assert [(r.name, r.levelno) for r in caplog.records] == [("ssp.cosim.execution",
                                                              logging.WARNING)]
    assert caplog.records[0].getMessage().startswith(
        "component 'integrator' (integrator.fmu) returned fmi2Warning from fmi2DoStep at "
        "t = 0 s")


def test_a_non_finite_output_is_never_recorded(loop, test_fmus):
    system = loop.with_source("integrator", test_fmus["flaky"])
    for algorithm in ("gauss-seidel", "jacobi"):
        with Simulation(system, Settings(stop=2.0, algorithm=algorithm,
                                         params=[Override("integrator", "mode", "2")])) as sim:
            with pytest.raises(SimulationError) as info:
                sim.run()
            assert sim.result.rows == 11
            assert np.isfinite(sim.result.table()).all()
        assert "output 'y' = nan at t = 1.1 s" in str(info.value)
        assert exit_status(info.value) == 1 and info.value.last_good_time == 1.0


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_unzipped_fmus_go_to_private_folders_and_are_removed(loop, test_fmus):
    system = loop.with_source("integrator", test_fmus["flaky"])
    with Simulation(system, Settings(params=[Override("integrator", "mode", "3")])) as sim:
        sim.instantiate()
        folders = [Path(u.unzipdir) for u in sim.units.values()]
        assert all(f.name.startswith("riser_cosim_") and f.is_dir() for f in folders)
        with pytest.raises(SimulationError):
            sim.run()
        assert sim.units["integrator"].status == 4  # fatal: the instance is left alone
    assert not any(f.exists() for f in folders)


def test_a_rejected_parameter_is_bad_input(loop, test_fmus):
    system = loop.with_source("integrator", test_fmus["flaky"])
    with pytest.raises(SimulationError) as info:
        simulate(system, Settings(params=[Override("integrator", "x0", "-1")]))
    assert exit_status(info.value) == 2 and info.value.last_good_time is None
    assert str(info.value).startswith("component 'integrator' (flaky.fmu) rejected its "
                                      "parameters in exitInitializationMode: ")


def test_a_work_folder_that_does_not_exist_is_named(loop, tmp_path):
    missing = tmp_path / "no" / "such"
    with pytest.raises(UserError) as info:
        simulate(loop, Settings(workdir=str(missing)))
    assert str(info.value) == (f"cannot make a folder to unzip the FMUs into in {missing}: "
                               "No such file or directory")
    assert exit_status(info.value) == 2
