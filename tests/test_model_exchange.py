"""Model exchange FMUs integrated by the master (ssp.cosim.modelexchange): the
Reference FMUs (FMI 1.0, 2.0 and 3.0) against fmpy's ``simulate_fmu`` for model
exchange, forward Euler against the analytic answer, events at their times, and a
model exchange FMU fed by a co-simulation FMU against a loop written on fmpy's classes.

Tolerances. Against ``simulate_fmu`` the master runs the same integrator (fmpy's
CVodeSolver, or forward Euler with one step per communication step, as fmpy's Euler)
with the same settings (relative tolerance, largest step (stop - start) / 50 as fmpy
sets it) and stops it at the same times (the communication points, time events, state
events), so the two agree far inside the tolerance CVODE is asked for; the tests allow
that tolerance, ``RTOL * (|x| + 1)`` at each communication point (the absolute
tolerance is RTOL times the states' nominal values, 1 in these FMUs). An integrator
that missed an event, or was not restarted after one, is off by far more (BouncingBall:
the ball falls through the floor; Stair: the counter stops)."""
import math
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.sundials import CVodeSolver

from ssp.cosim import Settings, Simulation
from ssp.cosim.modelexchange import ModelExchange
from ssp.cosim.slaves import Slave
from ssp.description import load_system
from ssp.errors import SettingsError, SimulationError, UserError
from typed_systems import write_system

pytestmark = pytest.mark.integration

REFERENCE = next((up / "shared" / "thirdparty" / "reference-fmus"
                  for up in Path(__file__).resolve().parents[1:]
                  if (up / "shared" / "thirdparty" / "reference-fmus").is_dir()), None)
if REFERENCE is None:
    pytest.skip("no Reference FMUs in ../shared/thirdparty", allow_module_level=True)

RTOL = 1e-6
# FMU: (stop, communication step); Stair asks to end the simulation at t = 9 s
RUNS = {"BouncingBall": (3.0, 0.01), "VanDerPol": (20.0, 0.1), "Dahlquist": (10.0, 0.1),
        "Stair": (8.5, 0.1)}
# the FMI 1.0 FMUs offer model exchange only; those of FMI 2.0 and 3.0 offer both
FOLDERS = {"1.0": "fmi1me", "2.0": "fmi2", "3.0": "fmi3"}


def assert_close(actual, desired, **tolerances) -> None:
    """np.testing.assert_allclose; a value near the floor (BouncingBall's height) may
    underflow in its ``rtol * |desired|``, which is no error here."""
    with np.errstate(under="ignore"):
        np.testing.assert_allclose(actual, desired, **tolerances)


def fmu_path(version: str, name: str) -> Path:
    return REFERENCE / FOLDERS[version] / f"{name}.fmu"


def system_of(folder: Path, components: dict[str, Path], connections=(),
              implementation: dict[str, str] | None = None, stop=1.0, step=0.1):
    """The loaded system of ``components`` (name: FMU), each with the ssd:Component
    implementation attribute ``implementation`` gives it."""
    fmus = {name: path for name, path in components.items()}
    ssd = write_system(folder, fmus, {name: name for name in components},
                       list(connections), stop=stop, step=step)
    # no connectors, no connections: the schema wants the element left out
    text = ssd.read_text().replace("<ssd:Connectors></ssd:Connectors>", "").replace(
        "<ssd:Connections></ssd:Connections>", "")
    for name, value in (implementation or {}).items():
        text = text.replace(f'<ssd:Component name="{name}" ',
                            f'<ssd:Component name="{name}" implementation="{value}" ')
    ssd.write_text(text)
    return load_system(ssd)


def run(system, **settings):
    with Simulation(system, Settings(**settings)) as sim:
        recorder = sim.run()
        adapters = {name: unit.adapter for name, unit in sim.units.items()}
    return recorder, adapters


def me_system(tmp_path, version, name, stop, step):
    implementation = {} if version == "1.0" else {"m": "ModelExchange"}
    return system_of(tmp_path, {"m": fmu_path(version, name)},
                     implementation=implementation, stop=stop, step=step)


def fmpy_result(path: Path, stop: float, step: float, solver="CVode"):
    return simulate_fmu(str(path), fmi_type="ModelExchange", stop_time=stop,
                        output_interval=step, step_size=step, solver=solver,
                        relative_tolerance=RTOL, record_events=False)


@pytest.mark.parametrize("version", ["1.0", "2.0", "3.0"])
@pytest.mark.parametrize("name", list(RUNS))
def test_a_reference_fmu_as_model_exchange_agrees_with_fmpy(tmp_path, version, name):
    stop, step = RUNS[name]
    system = me_system(tmp_path, version, name, stop, step)
    ours, adapters = run(system, relative_tolerance=RTOL, max_step=stop / 50)
    assert isinstance(adapters["m"], ModelExchange)
    theirs = fmpy_result(fmu_path(version, name), stop, step)
    assert_close(ours.time, theirs["time"], rtol=0, atol=1e-12)
    for column in (n for n in theirs.dtype.names if n != "time"):
        reference = np.asarray(theirs[column], dtype=float)
        assert_close(ours.column(f"m.{column}"), reference, rtol=RTOL,
                                   atol=RTOL, err_msg=column)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
@pytest.mark.parametrize("name", ["BouncingBall", "VanDerPol"])
def test_forward_euler_agrees_with_fmpys_euler(tmp_path, version, name):
    """One Euler step per communication step, state events at the step's end, as
    fmpy's Euler: the same arithmetic, so the same numbers to round-off."""
    stop, step = RUNS[name]
    system = me_system(tmp_path, version, name, stop, step)
    ours, _ = run(system, solver="euler")
    theirs = fmpy_result(fmu_path(version, name), stop, step, solver="Euler")
    for column in (n for n in theirs.dtype.names if n != "time"):
        assert_close(ours.column(f"m.{column}"), theirs[column], rtol=1e-12,
                                   atol=1e-12, err_msg=column)


def test_forward_euler_on_dahlquist_is_first_order(tmp_path):
    """x' = -k x, x(0) = 1 (k = 1): Euler with internal step dt gives (1 - k dt)^n at
    t = n dt, and its error against exp(-k t) halves with dt (global error O(dt),
    about t k^2 dt / 2 exp(-k t))."""
    system = me_system(tmp_path, "2.0", "Dahlquist", 5.0, 0.1)
    errors = []
    for dt in (0.01, 0.005):
        recorder, _ = run(system, solver="euler", solver_step=dt)
        t, x = recorder.time, recorder.column("m.x")
        n = np.rint(t / dt)
        assert_close(x, (1 - dt) ** n, rtol=1e-11, atol=0)
        error = np.abs(x - np.exp(-t))
        predicted = t * dt / 2 * np.exp(-t)
        assert_close(error[1:], predicted[1:], rtol=0.05)
        errors.append(error.max())
    assert errors[0] / errors[1] == pytest.approx(2, rel=0.02)


def test_an_internal_step_longer_than_the_communication_step_is_the_communication_step(
        tmp_path):
    system = me_system(tmp_path, "2.0", "Dahlquist", 1.0, 0.1)
    recorder, _ = run(system, solver="euler", solver_step=0.5)
    assert_close(recorder.column("m.x"), 0.9 ** np.arange(11), rtol=1e-12)


def bouncing_ball(t: np.ndarray, h0=1.0, g=9.81, e=0.7) -> np.ndarray:
    """The height of a ball dropped from h0 at rest, bouncing with restitution e."""
    h = np.empty_like(t)
    start, v0, height = 0.0, 0.0, h0
    for i, ti in enumerate(t):
        while True:
            # the next impact: height + v0 s - g s^2 / 2 = 0
            s = (v0 + math.sqrt(v0 * v0 + 2 * g * height)) / g
            if ti <= start + s:
                break
            start, v0, height = start + s, e * (g * s - v0), 0.0
        s = ti - start
        h[i] = height + v0 * s - g * s * s / 2
    return h


@pytest.mark.parametrize("version", ["1.0", "2.0", "3.0"])
def test_the_bounces_of_bouncingball_are_at_their_times(tmp_path, version):
    """Two bounces in 1.5 s, the first at sqrt(2 h0 / g) = 0.4515 s: the heights at
    the communication points are the analytic ones (the state events found to the
    tolerance), and the ball never goes below the floor."""
    system = me_system(tmp_path, version, "BouncingBall", 1.5, 0.01)
    recorder, _ = run(system, relative_tolerance=1e-9)
    t, h = recorder.time, recorder.column("m.h")
    assert_close(h, bouncing_ball(t), rtol=0, atol=1e-6)
    assert h.min() > -1e-6
    v = recorder.column("m.v")
    # the first communication point after each impact: v > 0 there, not before
    after = t[1:][(v[1:] > 0) & (v[:-1] <= 0)]
    first = math.sqrt(2 / 9.81)
    impacts = np.array([first, first * (1 + 2 * 0.7), first * (1 + 2 * 0.7 + 2 * 0.49)])
    impacts = impacts[impacts < 1.5]
    assert len(impacts) == 2
    assert_close(after, np.ceil(impacts / 0.01) * 0.01, rtol=0, atol=1e-9)


@pytest.mark.parametrize("version", ["1.0", "2.0", "3.0"])
@pytest.mark.parametrize("solver", ["cvode", "euler"])
def test_stairs_time_events_land_between_communication_points(tmp_path, version, solver):
    """Stair counts 1, 2, ... at each whole second (time events); with a step of 0.3 s
    they fall inside steps: each is taken at its time, and the counter at t_k is
    floor(t_k) + 1."""
    system = me_system(tmp_path, version, "Stair", 8.4, 0.3)
    recorder, _ = run(system, solver=solver)
    t = recorder.time
    np.testing.assert_array_equal(recorder.column("m.counter"),
                                  np.floor(t + 1e-9) + 1)


@pytest.mark.parametrize("version", ["2.0", "3.0"])
def test_an_fmu_that_asks_to_end_the_simulation_ends_the_run(tmp_path, version):
    """Stair asks to end at t = 9 s: the run stops there as a normal end, with the row of
    t = 9 s (as with co-simulation); fmpy's model exchange run ends there too, its last
    row at 8.9 s, and the rows before agree."""
    path = fmu_path(version, "Stair")
    system = me_system(tmp_path, version, "Stair", 10.0, 0.1)
    with Simulation(system, Settings(relative_tolerance=RTOL)) as sim:
        recorder = sim.run()
    theirs = fmpy_result(path, 10.0, 0.1)
    assert sim.ended_early is not None and sim.ended_early[0] == "m"
    assert sim.ended_early[1] == pytest.approx(9.0, abs=1e-9)
    assert recorder.time[-1] == pytest.approx(9.0, abs=1e-9)
    assert theirs["time"][-1] == pytest.approx(8.9, abs=1e-9)
    n = len(theirs)
    assert recorder.time[:n] == pytest.approx(theirs["time"], abs=1e-9)
    assert list(recorder.column("m.counter")[:n]) == list(theirs["counter"])
    assert recorder.column("m.counter")[-1] == 10  # the step to 9 s counted, as with CS


# -- which interface runs ---------------------------------------------------------------

@pytest.mark.parametrize("implementation, kind", [
    (None, Slave), ("CoSimulation", Slave), ("ModelExchange", ModelExchange)])
def test_an_fmu_offering_both_runs_co_simulation_unless_asked(tmp_path, implementation,
                                                              kind):
    path = fmu_path("2.0", "VanDerPol")
    chosen = {"m": implementation} if implementation else {}
    system = system_of(tmp_path, {"m": path}, implementation=chosen, stop=2.0, step=0.1)
    recorder, adapters = run(system, relative_tolerance=RTOL, max_step=0.04)
    assert type(adapters["m"]) is kind
    me = fmpy_result(path, 2.0, 0.1)
    cs = simulate_fmu(str(path), fmi_type="CoSimulation", stop_time=2.0,
                      output_interval=0.1)
    expected = me if kind is ModelExchange else cs
    other = cs if kind is ModelExchange else me
    x0 = recorder.column("m.x0")
    assert_close(x0, expected["x0"], rtol=RTOL, atol=RTOL)
    assert np.abs(x0 - other["x0"]).max() > 100 * RTOL  # the two interfaces differ


def test_model_exchange_asked_of_an_fmu_without_it_is_refused(tmp_path):
    path = REFERENCE / "fmi1cs" / "Dahlquist.fmu"
    with pytest.raises(UserError, match=r"Dahlquist.fmu does not support FMI 1.0 model "
                                        r"exchange \(the component's implementation is "
                                        r"'ModelExchange'\)"):
        system = system_of(tmp_path, {"m": path}, implementation={"m": "ModelExchange"})
        Simulation(system, Settings())


@pytest.mark.parametrize("settings, message", [
    ({"solver": "rk4"}, "unknown solver 'rk4' (choose cvode, euler)"),
    ({"relative_tolerance": 0.0}, "relative_tolerance 0.0 must be a number between 0 and 1"),
    ({"relative_tolerance": 1.5}, "relative_tolerance 1.5 must be a number between 0 and 1"),
    ({"max_step": -1.0}, "max_step -1.0 must be a positive number of seconds"),
    ({"solver_step": math.inf}, "solver_step inf must be a positive number of seconds"),
])
def test_bad_solver_settings_are_refused_before_any_fmu_is_loaded(tmp_path, settings,
                                                                  message):
    system = me_system(tmp_path, "2.0", "Dahlquist", 1.0, 0.1)
    with pytest.raises(SettingsError) as info:
        Simulation(system, Settings(**settings))
    assert str(info.value) == message


def test_isolation_refuses_a_model_exchange_fmu(tmp_path):
    system = me_system(tmp_path, "2.0", "Dahlquist", 1.0, 0.1)
    with pytest.raises(SettingsError, match="is a model exchange FMU; isolate runs "
                                            "co-simulation FMUs only"):
        run(system, isolate=True)


# -- a model exchange FMU in a system -----------------------------------------------------

def reference_loop(paths: dict[str, Path], stop: float, step: float):
    """VanDerPol's x0 and x1 and Dahlquist's x (co-simulation) feeding u of StateSpace
    (model exchange, CVode), Jacobi, written on fmpy's classes: rows of (u, y) at each
    communication point. A changed input is an event of StateSpace: event mode, the
    new value, the event iteration, and CVode restarts from there."""
    from fmpy import extract

    md = {name: read_model_description(str(p)) for name, p in paths.items()}
    vr = {name: {v.name: v.valueReference for v in m.modelVariables}
          for name, m in md.items()}
    vdp, dq = (FMU3Slave(guid=md[n].guid, unzipDirectory=extract(str(paths[n])),
                         modelIdentifier=i, instanceName=n)
               for n, i in (("vdp", "VanDerPol"), ("dq", "Dahlquist")))
    ss = FMU3Model(guid=md["ss"].guid, unzipDirectory=extract(str(paths["ss"])),
                   modelIdentifier="StateSpace", instanceName="ss")
    sources = ((vdp, vr["vdp"]["x0"]), (vdp, vr["vdp"]["x1"]), (dq, vr["dq"]["x"]))

    def outputs():
        return [fmu.getFloat64([ref])[0] for fmu, ref in sources]

    for fmu in (vdp, dq, ss):
        fmu.instantiate()
        fmu.enterInitializationMode(startTime=0.0)
    u = outputs()
    ss.setFloat64([vr["ss"]["u"]], u)
    for fmu in (vdp, dq, ss):
        fmu.exitInitializationMode()
    while ss.updateDiscreteStates()[0]:
        pass
    ss.enterContinuousTimeMode()

    class NoInput:
        def apply(self, *args, **kwargs):
            pass
    solver = CVodeSolver(nx=3, nz=0, get_x=ss.getContinuousStates,
                         set_x=ss.setContinuousStates,
                         get_dx=ss.getContinuousStateDerivatives,
                         get_z=ss.getEventIndicators,
                         get_nominals=ss.getNominalsOfContinuousStates,
                         set_time=ss.setTime, input=NoInput(), startTime=0.0,
                         relativeTolerance=RTOL)
    rows = [u + ss.getFloat64([vr["ss"]["y"]], 3)]
    for k in range(round(stop / step)):
        t, t_next = k * step, (k + 1) * step
        new = outputs()
        if new != u:
            u = new
            ss.enterEventMode()
            ss.setFloat64([vr["ss"]["u"]], u)
            while ss.updateDiscreteStates()[0]:
                pass
            ss.enterContinuousTimeMode()
            solver.reset(t)
        solver.step(t, t_next)
        ss.setTime(t_next)
        for fmu in (vdp, dq):
            fmu.doStep(t, step)
        rows.append(outputs() + ss.getFloat64([vr["ss"]["y"]], 3))
    for fmu in (vdp, dq, ss):
        fmu.terminate()
        fmu.freeInstance()
    return np.array(rows)


def test_a_model_exchange_fmu_fed_by_co_simulation_fmus_agrees_with_a_reference_loop(
        tmp_path):
    paths = {"vdp": fmu_path("3.0", "VanDerPol"), "dq": fmu_path("3.0", "Dahlquist"),
             "ss": fmu_path("3.0", "StateSpace")}
    system = system_of(tmp_path, paths, [("vdp", "x0", "ss", "u[1]"),
                                         ("vdp", "x1", "ss", "u[2]"),
                                         ("dq", "x", "ss", "u[3]")],
                       {"ss": "ModelExchange"}, stop=2.0, step=0.05)
    recorder, adapters = run(system, algorithm="jacobi", relative_tolerance=RTOL)
    assert [type(adapters[n]) for n in paths] == [Slave, Slave, ModelExchange]
    expected = reference_loop(paths, 2.0, 0.05)
    for i, source in enumerate(("vdp.x0", "vdp.x1", "dq.x")):
        assert_close(recorder.column(source), expected[:, i], rtol=0,
                                   atol=1e-12, err_msg=source)
    for i in range(3):
        name = f"ss.y[{i + 1}]"
        assert_close(recorder.column(name), expected[:, 3 + i], rtol=RTOL,
                                   atol=RTOL, err_msg=name)


def test_an_integrator_failure_ends_the_run_with_the_integrators_message(tmp_path):
    """CVODE takes at most 500 internal steps per communication step (fmpy's
    setting): a largest step of 1e-6 s cannot cross a step of 0.1 s."""
    system = me_system(tmp_path, "2.0", "Dahlquist", 1.0, 0.1)
    with Simulation(system, Settings(max_step=1e-6)) as sim:
        with pytest.raises(SimulationError, match=r"component 'm' \(Dahlquist.fmu\) failed "
                                                  r"in the step from t = 0 s: cvode: CVode "
                                                  r"error .*mxstep steps taken"):
            sim.run()


# -- the command line -----------------------------------------------------------------------

def test_the_command_line_runs_a_model_exchange_fmu_with_its_solver_flags(tmp_path, capsys):
    from ssp.cli import main

    system = me_system(tmp_path, "2.0", "Dahlquist", 1.0, 0.1)
    out = tmp_path / "euler.csv"
    assert main(["run", system.origin, "--solver", "euler", "--solver-step", "0.05",
                 "--out", str(out)]) == 0
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert_close(table[:, 1], 0.95 ** (2 * np.arange(11)), rtol=1e-12)
    out = tmp_path / "cvode.csv"
    assert main(["run", system.origin, "--tolerance", "1e-8", "--max-step", "0.02",
                 "--out", str(out)]) == 0
    table = np.loadtxt(out, delimiter=",", skiprows=1)
    assert_close(table[:, 1], np.exp(-table[:, 0]), rtol=1e-6)


@pytest.mark.parametrize("flags, message", [
    (["--tolerance", "2"], "--tolerance 2.0 must be a number between 0 and 1"),
    (["--max-step", "0"], "--max-step 0.0 must be a positive number of seconds"),
    (["--solver-step", "-1"], "--solver-step -1.0 must be a positive number of seconds"),
    (["--solver", "rk4"], "argument --solver: invalid choice: 'rk4'"),
])
def test_the_command_line_names_a_bad_solver_flag(tmp_path, capsys, flags, message):
    from ssp.cli import main

    system = me_system(tmp_path, "2.0", "Dahlquist", 1.0, 0.1)
    assert main(["run", system.origin, *flags, "--out", str(tmp_path / "x.csv")]) != 0
    assert message in capsys.readouterr().err


def test_the_command_lines_help_documents_the_solver_flags(capsys):
    from ssp.cli import main

    assert main(["run", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    for flag in ("--solver {cvode,euler}", "--tolerance RTOL", "--max-step SECONDS",
                 "--solver-step SECONDS", 'implementation="ModelExchange"'):
        assert flag in text, flag


def test_an_euler_step_that_would_never_end_is_refused_before_the_run(tmp_path):
    """More than a million internal Euler steps in one communication step is refused
    before anything is instantiated, naming the setting."""
    system = me_system(tmp_path, "2.0", "BouncingBall", 1.0, 0.01)
    with pytest.raises(SettingsError, match=r"solver_step 1e-300 s would take more than "
                                            r"1000000 Euler steps in each communication "
                                            r"step of 0.01 s"):
        Simulation(system, Settings(solver="euler", solver_step=1e-300))
    with Simulation(system, Settings(solver="euler", solver_step=1e-8, stop=0.01)):
        pass  # a million steps exactly: allowed


def test_an_fmu_without_a_binary_for_this_platform_names_what_it_has(tmp_path):
    """The message names the FMU's own entries, never the folder it was unzipped into."""
    import zipfile
    source = fmu_path("2.0", "Dahlquist")
    stripped = tmp_path / "Dahlquist.fmu"
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(stripped, "w") as zout:
        for info in zin.infolist():
            if not info.filename.startswith("binaries/linux64/"):
                zout.writestr(info, zin.read(info))
    system = system_of(tmp_path / "s", {"m": stripped})
    (tmp_path / "work").mkdir()
    with pytest.raises(UserError) as info:
        with Simulation(system, Settings(workdir=str(tmp_path / "work"))) as sim:
            sim.run()
    message = str(info.value)
    assert "cannot load the FMU's binary: Cannot find shared library " \
           "binaries/linux64/Dahlquist.so" in message, message
    assert str(tmp_path / "work") not in message
    assert message.endswith("(its binaries: none)"), message


def test_an_fmu_with_other_platforms_binaries_names_them(tmp_path):
    """Only this platform's binaries are unzipped: the others are named from the archive."""
    import zipfile
    source = fmu_path("2.0", "Dahlquist")
    moved = tmp_path / "Dahlquist.fmu"
    with zipfile.ZipFile(source) as zin, zipfile.ZipFile(moved, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename.startswith("binaries/linux64/"):
                info.filename = info.filename.replace("linux64", "darwin64", 1)
            zout.writestr(info, data)
    system = system_of(tmp_path / "s", {"m": moved})
    with pytest.raises(UserError) as info:
        with Simulation(system, Settings()) as sim:
            sim.run()
    assert str(info.value).endswith("(its binaries: darwin64)"), str(info.value)
