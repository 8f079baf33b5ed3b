"""The native plant model (fmus/csrc/plant_model.c) against the Python plant.

Through the harness (tests/native_harness.py: the model, plant/kernel.c and pyrepr.c in
one shared library, driven as the FMI wrapper drives it). The reference is
``plant.RiserModel`` with the compiled kernel, driven as fmus/plant_slave.py drives it;
every expected message is the Python core's own text, never typed here.

The explicit integrator involves only IEEE operations (numpy's elementwise ones, the
kernel's loops, libm's pow, sin, cos), so its outputs must be bit-identical; IMEX also
runs LAPACK's dpbtrf and dpttrf, which the native model writes out in their order of
operations: equal to the bit with the OpenBLAS here, but a LAPACK with fused
multiply-adds could differ in the last bits, so IMEX is held to 1e-12 (see
``assert_close``).
"""
import math
import types

import numpy as np
import pytest

from fmus.slavetable import SlaveError, TableCore
from native_harness import compile_model
from plant import OUTPUT_NAMES, ParameterError, RiserModel, RiserParameters
from plant.parameters import RANGES

INTEGERS = ("n_segments", "integrator", "kernel")
FIELDS = [name for name in RiserParameters.__dataclass_fields__]
REALS = [name for name in FIELDS if name not in INTEGERS]


@pytest.fixture(scope="module")
def native(tmp_path_factory):
    return compile_model("riser_plant", tmp_path_factory.mktemp("native_plant"))


def python_parameters(**values) -> RiserParameters:
    """The parameters as fmus/plant_slave.py makes them: integers by int()."""
    values = {name: int(v) if name in INTEGERS else float(v) for name, v in values.items()}
    return RiserParameters(**values)


def python_model(**values) -> RiserModel:
    """The Python core as the slave starts it (kernel = 1: the compiled fast path)."""
    params = python_parameters(**values)
    params.validate()
    model = RiserModel(params)
    assert model.kernel_in_use == "compiled"
    model.reset(0.0)
    return model


def force(t: float) -> list[float]:
    """A tip force that is never zero for long and differs per direction (N)."""
    return [2e5 * math.sin(0.3 * t), -1e5 * math.cos(0.2 * t), 5e4 * math.sin(t + 0.5)]


def started(native, **values):
    core = native.core(**values)
    status, message = core.start(0.0)
    assert status == 0, message
    return core


def run_both(native, steps, **values):
    """(Python outputs, native outputs), both (len(steps) + 1, 49), from the start on."""
    model, core = python_model(**values), started(native, **values)
    outputs = native.names("o")
    assert outputs == list(OUTPUT_NAMES)
    py, nat = [model.outputs()], [core.get(outputs).copy()]
    t = 0.0
    for h in steps:
        u = force(t)
        model.step(u, h)
        for j, x in zip("def", u):
            core[f"force_{j}"] = x
        status, message = core.step(t, h)
        assert status == 0, message
        t += h
        py.append(model.outputs())
        nat.append(core.get(outputs).copy())
    core.free()
    return np.array(py), np.array(nat)


def assert_close(py, nat):
    """Every output at every step within 1e-12: relative for the outputs that are
    positive by definition (max_offset_*, energy); for the signed ones, which cross 0,
    1e-12 times that output's peak |value| over the run."""
    positive = np.array([n.startswith("max_offset") or n == "energy" for n in OUTPUT_NAMES])
    peak = np.abs(py).max(axis=0)
    scale = np.where(positive, np.abs(py), np.maximum(np.abs(py), peak))
    excess = np.abs(nat - py) - 1e-12 * scale
    worst = np.unravel_index(np.argmax(excess), excess.shape)
    assert excess.max() <= 0.0, (f"step {worst[0]}, {OUTPUT_NAMES[worst[1]]}: "
                                 f"{nat[worst]!r} != {py[worst]!r}")


RUNS = {
    "paper": ([0.03] * 3333, {}),
    "fine grid": ([0.03] * 300, dict(n_segments=200)),
    "relative drag": ([0.03] * 1000, dict(drag_relative_velocity=1.0)),
    "half relative drag": ([0.03] * 1000, dict(drag_relative_velocity=0.5)),
    "varying steps": (list(np.random.default_rng(1).uniform(0.005, 0.1, 800)), {}),
    "loads off": ([0.06] * 500, dict(vessel_disturbance=0.0, model_uncertainty=0.0,
                                     current_load=0.0)),
}
IMEX_RUNS = {
    "imex paper": ([0.03] * 3333, dict(integrator=1)),
    "imex 0.06": ([0.06] * 1000, dict(integrator=1)),
    "imex fine grid": ([0.03] * 300, dict(integrator=1, n_segments=200)),
    "imex relative drag": ([0.03] * 1000, dict(integrator=1, drag_relative_velocity=1.0)),
    # more than 8 internal steps: the factorisation cache is emptied and refilled
    "imex varying steps": (list(np.random.default_rng(2).uniform(0.005, 0.2, 800)),
                           dict(integrator=1)),
}


@pytest.mark.parametrize("label", RUNS)
def test_explicit_runs_are_bit_identical(native, label):
    steps, values = RUNS[label]
    py, nat = run_both(native, steps, **values)
    assert_close(py, nat)
    np.testing.assert_array_equal(nat, py)


@pytest.mark.parametrize("label", IMEX_RUNS)
def test_imex_runs_agree(native, label):
    steps, values = IMEX_RUNS[label]
    py, nat = run_both(native, steps, **values)
    assert_close(py, nat)


def test_random_plants_agree(native):
    """Grids down to 2 segments, either integrator, every load switch, any heading."""
    rng = np.random.default_rng(5)
    for _ in range(25):
        values = dict(
            n_segments=int(rng.integers(2, 60)), integrator=int(rng.integers(0, 2)),
            L=float(rng.uniform(50, 3000)), EI=float(10 ** rng.uniform(3, 8)),
            T=float(10 ** rng.uniform(6, 9)), current_heading=float(rng.uniform(-3, 3)),
            drag_relative_velocity=float(rng.choice([0, 0.3, 1])),
            vessel_disturbance=float(rng.choice([0, 1, 2.5])),
            model_uncertainty=float(rng.choice([0, 0.1, -0.2])),
            current_load=float(rng.choice([0, 1])),
            implicit_step=float(rng.uniform(0.005, 0.05)),
            initial_tip_offset=float(rng.uniform(-5, 5)))
        py, nat = run_both(native, list(rng.uniform(0.01, 0.1, 100)), **values)
        assert_close(py, nat)
        if values["integrator"] == 0:
            np.testing.assert_array_equal(nat, py)


def test_start_time_and_outputs_at_start(native):
    """The outputs at the start time (energy included) and a run from t0 = 12.5 s: the
    core's time, which Gamma and the current read, starts at t0."""
    model = python_model()
    model.reset(12.5)
    core = native.core()
    assert core.start(12.5) == (0, "")
    outputs = native.names("o")
    np.testing.assert_array_equal(core.get(outputs), model.outputs())
    t = 12.5
    for _ in range(100):
        model.step([1e5, 2e5, -3e5], 0.06)
        core["force_d"], core["force_e"], core["force_f"] = 1e5, 2e5, -3e5
        assert core.step(t, 0.06) == (0, "")
        t += 0.06
    np.testing.assert_array_equal(core.get(outputs), model.outputs())


# ---------------------------------------------------------------------- parameters

def python_message(**values) -> str:
    """What the Python slave says at initialisation: its finiteness check of every
    parameter (TableCore), then validate() and RiserModel's internal-step check."""
    defaults = {name: f.default for name, f in RiserParameters.__dataclass_fields__.items()}
    slave = types.SimpleNamespace(parameters={**defaults, **values})
    try:
        TableCore.check_finite_parameters(slave)
        params = python_parameters(**slave.parameters)
        params.validate()
        RiserModel(params)
    except (SlaveError, ParameterError) as error:
        return str(error)
    return ""


BAD = [
    # validate(): every rule, in field order
    *((name, math.nan) for name in FIELDS), ("L", math.inf), ("EA", -math.inf),
    *((name, value) for name in ("L", "rho", "T", "EA", "EI", "m", "water_density",
                                 "outer_diameter", "current_period", "implicit_step")
      for value in (0.0, -1.0, -0.0)),
    ("n_segments", 1), ("n_segments", 0), ("n_segments", -3), ("n_segments", 10_001),
    ("n_segments", 10**9), ("integrator", 2), ("integrator", -1), ("kernel", 2),
    ("kernel", -1),
    ("m", 1e-320), ("rho", 1e-320), ("EI", 5e-324), ("water_density", 1e-310),
    ("current_speed_surface", -1e-320), ("initial_tip_offset", 4e-320),
    ("vessel_disturbance", 5e-324), ("current_heading", -2e-310),
    ("EI", 1e308), ("EI", 1e20), ("EA", 1e300), ("T", 1e300), ("L", 1e-300), ("L", 1e6),
    ("L", 0.5), ("rho", 1e-5), ("rho", 1e7), ("m", 0.5), ("m", 1e13),
    ("water_density", 1e6), ("water_density", 1e-4), ("outer_diameter", 1e4),
    ("outer_diameter", 1e-4), ("drag_coefficient", -0.1), ("drag_relative_velocity", 2.0),
    ("drag_relative_velocity", -0.5), ("stability_safety", 0.0),
    ("stability_safety", 1.5), ("stability_safety", -1.0),
]
# RiserModel._check_internal_step: each parameter it can name
INTERNAL_STEP = [
    dict(EI=1e13, n_segments=10_000),
    dict(T=1e12, rho=1e-3, n_segments=10_000),
    dict(EA=1e13, rho=1e-3, L=1.0, n_segments=1000),
    dict(integrator=1, implicit_step=1e-9),
    dict(drag_relative_velocity=1.0, drag_coefficient=1e6, water_density=1e5),
    dict(integrator=1, model_uncertainty=1e15),
    dict(T=1e12, EA=1e12, rho=1e-3, n_segments=10_000),    # a tie: the first, EA
]


@pytest.mark.parametrize("name, value", BAD)
def test_a_bad_parameter_gets_the_python_message(native, name, value):
    expected = python_message(**{name: value})
    assert expected.startswith(f"parameter '{name}' = ")
    core = native.core(**{name: value})
    assert core.start(0.0) == (1, expected)
    core.free()                                     # after a failed start


@pytest.mark.parametrize("values", INTERNAL_STEP, ids=lambda v: ",".join(v))
def test_an_internal_step_too_small_gets_the_python_message(native, values):
    expected = python_message(**values)
    assert "below the plant's least" in expected
    core = native.core(**values)
    assert core.start(0.0) == (1, expected)


def test_the_first_bad_parameter_is_named(native):
    values = dict(EI=-1.0, n_segments=1, stability_safety=2.0)
    core = native.core(**values)
    assert core.start(0.0) == (1, python_message(**values))
    assert "'EI'" in core.start(0.0)[1]


@pytest.mark.parametrize("name", sorted(RANGES))
def test_the_ends_of_each_range_start_and_agree(native, name):
    """Valid, so both start; some of these plants diverge under the tip force (L = 1 m):
    then both say so at the same time."""
    from plant import DivergenceError

    low, high, _ = RANGES[name]
    outputs = native.names("o")
    for value in (low or 1e-300, high):
        model, core = python_model(**{name: value}), started(native, **{name: value})
        np.testing.assert_array_equal(core.get(outputs), model.outputs())
        for k in range(3):
            for j, x in zip("def", force(0.03 * k)):
                core[f"force_{j}"] = x
            try:
                model.step(force(0.03 * k), 0.03)
            except DivergenceError as error:
                assert core.step(0.03 * k, 0.03) == (1, str(error))
                break
            assert core.step(0.03 * k, 0.03) == (0, "")
            np.testing.assert_array_equal(core.get(outputs), model.outputs())


def test_integer_parameters_are_truncated_as_the_slave_truncates(native):
    """The wrapper stores integers as doubles; 20.7 is 20, as int() makes it."""
    py, nat = run_both(native, [0.06] * 10, n_segments=20.7, integrator=1.9)
    np.testing.assert_array_equal(nat, py)


def test_the_numpy_kernel_is_a_warning_and_the_c_kernel_runs(native):
    core = native.core(kernel=0)
    status, message = core.start(0.0)
    assert status < 0 and "kernel = 0" in message and "\n" not in message
    model = python_model()
    outputs = native.names("o")
    for k in range(50):
        model.step(force(0.06 * k), 0.06)
        for j, x in zip("def", force(0.06 * k)):
            core[f"force_{j}"] = x
        assert core.step(0.06 * k, 0.06) == (0, "")
    np.testing.assert_array_equal(core.get(outputs), model.outputs())


def test_retune_changes_nothing(native):
    core = started(native)
    before = core.values.copy()
    assert core.retune() == (0, "")
    np.testing.assert_array_equal(core.values, before)


# ---------------------------------------------------------------------- life cycle

def python_step_error(force_value, h) -> str:
    with pytest.raises(ValueError) as caught:
        python_model().step(force_value, h)
    return str(caught.value)


@pytest.mark.parametrize("j", range(3))
@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_a_non_finite_force_leaves_the_state_as_it_was(native, j, bad):
    model, core = python_model(), started(native)
    outputs = native.names("o")
    t = 0.0
    for k in range(30):
        if k == 10:
            saved = core.values.copy()
            core[f"force_{'def'[j]}"] = bad
            expected = python_step_error([bad if i == j else 0.0 for i in range(3)], 0.06)
            assert core.step(t, 0.06) == (1, expected)
            np.testing.assert_array_equal(core.get(outputs), saved[[native.slots[n]
                                                                    for n in outputs]])
        u = force(t)
        for i, x in zip("def", u):
            core[f"force_{i}"] = x
        model.step(u, 0.06)
        assert core.step(t, 0.06) == (0, "")
        t += 0.06
    np.testing.assert_array_equal(core.get(outputs), model.outputs())


@pytest.mark.parametrize("h", [math.inf, math.nan, 0.0, -0.06])
def test_a_bad_step_gets_the_python_message(native, h):
    core = started(native)
    assert core.step(0.0, h) == (1, python_step_error([0.0, 0.0, 0.0], h))


@pytest.mark.parametrize("h", [0.06, 0.05])   # the cached internal step, and a new one
def test_divergence_gets_the_python_message_and_time(native, h):
    from plant import DivergenceError

    model, core = python_model(n_segments=10), started(native, n_segments=10)
    model.step([0.0, 0.0, 0.0], 0.06)
    assert core.step(0.0, 0.06) == (0, "")
    with pytest.raises(DivergenceError) as caught:
        model.step([1e308, 0.0, 0.0], h)
    core["force_d"] = 1e308
    assert core.step(0.06, h) == (1, str(caught.value))


def test_two_cores_are_independent(native):
    """Two cores of one library, different grids and integrators, stepped in turn, each
    equal to its own Python model; freeing one leaves the other running."""
    specs = [dict(), dict(n_segments=33, integrator=1, drag_relative_velocity=1.0)]
    models = [python_model(**v) for v in specs]
    cores = [started(native, **v) for v in specs]
    outputs = native.names("o")
    t = 0.0
    for k in range(300):
        for i, (model, core) in enumerate(zip(models, cores)):
            if core is None:
                continue
            u = [x * (1 + i) for x in force(t)]
            model.step(u, 0.06)
            for j, x in zip("def", u):
                core[f"force_{j}"] = x
            assert core.step(t, 0.06) == (0, "")
            assert_close(model.outputs()[None], core.get(outputs)[None])
        t += 0.06
        if k == 150:
            cores[0].free()
            cores[0] = None
    np.testing.assert_array_equal(cores[1].get(outputs) != 0, models[1].outputs() != 0)


def test_free_is_safe_in_every_state(native):
    native.lib.model_free(None)
    native.core().free()                                   # never started
    failed = native.core(L=-1.0)
    assert failed.start(0.0)[0] == 1
    assert failed.step(0.0, 0.06) == (1, "the plant was not started")
    failed.free()
    twice = started(native, integrator=1)
    assert twice.start(0.0) == (0, "")                    # a second start builds afresh
    twice.free()
    twice.free()


def test_the_model_needs_only_libm(native):
    """Every symbol the library needs is in libc or libm (the build's ldd check is the
    final word; here: no Python, numpy, BLAS or LAPACK symbol)."""
    import ctypes.util
    import shutil
    import subprocess

    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("no nm")
    listing = subprocess.run([nm, "-D", "--undefined-only", str(native.path)],
                             capture_output=True, text=True, check=True).stdout
    needed = [line.split()[1].split("@")[0] for line in listing.splitlines()
              if line.split()[0] == "U"]
    libraries = [ctypes.CDLL(ctypes.util.find_library(name)) for name in ("c", "m")]
    missing = [s for s in needed if not any(hasattr(lib, s) for lib in libraries)]
    assert needed and not missing, missing


# ---------------------------------------------------------------------- the FMU

@pytest.fixture(scope="module")
def plant_editions(tmp_path_factory):
    """(pythonfmu edition, native edition) of riser_plant.fmu, built into one folder."""
    from fmus import nativebuild
    from fmus.build import build_one

    folder = tmp_path_factory.mktemp("plant_editions")
    return build_one("riser_plant", folder), nativebuild.build_one("riser_plant", folder)


def fmu_run(fmu, unzip, steps, **parameters):
    """Outputs of a run in fmpy, (len(steps) + 1, 49), and the error lines logged."""
    from fmi_helpers import Slave

    slave = Slave(fmu, unzip, name="plant")
    try:
        slave.initialize(0.0, **parameters)
    except Exception:                                     # fmpy raises on fmi2Error
        return None, slave.errors()
    rows = [slave.get(*OUTPUT_NAMES)]
    t = 0.0
    for h in steps:
        slave.set(**{f"force_{j}": x for j, x in zip("def", force(t))})
        slave.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        t += h
        rows.append(slave.get(*OUTPUT_NAMES))
    slave.close()
    return np.array(rows), slave.errors()


@pytest.mark.integration
@pytest.mark.parametrize("parameters", [{}, dict(integrator=1),
                                        dict(drag_relative_velocity=1.0, n_segments=40)],
                         ids=["paper", "imex", "relative drag"])
def test_the_native_fmu_runs_as_the_pythonfmu_one(plant_editions, tmp_path, parameters):
    """The paper run (3,333 steps of 0.03 s) in fmpy, each edition of riser_plant.fmu with
    the same force input: every output at every step."""
    reference, native_fmu = plant_editions
    steps = [0.03] * 3333
    py, errors_py = fmu_run(reference, tmp_path / "py", steps, **parameters)
    nat, errors_nat = fmu_run(native_fmu, tmp_path / "native", steps, **parameters)
    assert errors_py == errors_nat == []
    assert_close(py, nat)
    if parameters.get("integrator", 0) == 0:
        np.testing.assert_array_equal(nat, py)


@pytest.mark.integration
@pytest.mark.parametrize("parameters", [dict(L=-1.0), dict(n_segments=1),
                                        dict(integrator=1, implicit_step=1e-9)])
def test_the_native_fmu_logs_the_pythonfmu_error(plant_editions, tmp_path, parameters):
    reference, native_fmu = plant_editions
    _, errors_py = fmu_run(reference, tmp_path / "py", [], **parameters)
    _, errors_nat = fmu_run(native_fmu, tmp_path / "native", [], **parameters)
    # pythonfmu's binary adds a line of its own ("Fatal py exception ..."), the slave's first
    assert errors_py[0].startswith("plant: exitInitializationMode at t = 0 s: parameter ")
    assert errors_nat == errors_py[:1]
