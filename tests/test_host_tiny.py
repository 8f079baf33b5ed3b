"""The C host and the exit fix, on two tiny numpy FMUs built here.

``Lag`` is a first-order lag ``x' = (k u - x) / tau`` stepped exactly with numpy;
``LagFixed`` is the same slave with ``fmus/pythonfmu_compat.py`` packed and its exit fix
armed.  Without the fix, two instances of a numpy FMU in a non-Python host abort at
process exit (``free(): corrupted unsorted chunks``); see fmus/host/README.md.
"""
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from fmus.host import run_host, unpack_fmu, write_input_table
from fmus.hostenv import host_environment

pytestmark = pytest.mark.integration

COMPAT = Path(__file__).resolve().parents[1] / "fmus" / "pythonfmu_compat.py"

SLAVE = '''
import math
{numpy_import}
{fix_import}
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class {name}(Fmi2Slave):
    """First-order lag x' = (k u - x) / tau, stepped exactly."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        {fix_call}
        self.k = 2.0
        self.tau = 0.5
        self.u = 0.0
        self.x = 0.0
        self.fail_at = -1.0
        self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Real("tau", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("x", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if 0.0 <= self.fail_at <= current_time:
            raise RuntimeError("asked to fail")
        a = {exp}
        self.x = float(a * self.x + (1.0 - a) * self.k * self.u)
        return True
'''


def _build(folder: Path, name: str, fixed: bool, numpy: bool = True) -> Path:
    from pythonfmu.builder import FmuBuilder

    src = folder / "src" / name
    src.mkdir(parents=True)
    script = src / f"{name.lower()}.py"
    script.write_text(textwrap.dedent(SLAVE).format(
        name=name,
        numpy_import="import numpy as np" if numpy else "",
        exp=("np.exp(-np.array([step_size]) / self.tau)[0]" if numpy
             else "math.exp(-step_size / self.tau)"),
        fix_import="from pythonfmu_compat import arm_exit_fix" if fixed else "",
        fix_call="arm_exit_fix()" if fixed else "pass"))
    project = []
    if fixed:
        shutil.copy2(COMPAT, src / COMPAT.name)
        project.append(src / COMPAT.name)
    sys.path.insert(0, str(src))
    try:
        fmu = FmuBuilder.build_FMU(script, dest=folder / f"{name}.fmu", project_files=project)
    finally:
        sys.path.remove(str(src))
        sys.modules.pop(script.stem, None)
    return Path(fmu)


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    """name -> (fmu file, unpacked folder): Lag, LagFixed and PyLag, PyLagFixed (no numpy)."""
    folder = tmp_path_factory.mktemp("tiny")
    out = {}
    for name, fixed, numpy in [("Lag", False, True), ("LagFixed", True, True),
                               ("PyLag", False, False), ("PyLagFixed", True, False)]:
        fmu = _build(folder, name, fixed, numpy)
        out[name] = (fmu, unpack_fmu(fmu, folder / name))
    return out


def _fmpy_lag(fmu: Path, times, u, step, parameters=None):
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(fmu),
                      modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ref")
    slave.instantiate()
    slave.setupExperiment(startTime=0.0)
    for name, value in (parameters or {}).items():
        slave.setReal([vr[name]], [value])
    slave.setReal([vr["u"]], [u[0]])
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    x = [slave.getReal([vr["x"]])[0]]
    for i, t in enumerate(times[:-1]):
        slave.setReal([vr["u"]], [u[i]])
        slave.doStep(t, step)
        x.append(slave.getReal([vr["x"]])[0])
    slave.terminate()
    slave.freeInstance()
    return np.array(x)


def test_host_matches_fmpy_with_an_input_table(host, tiny, tmp_path):
    fmu, folder = tiny["LagFixed"]
    step, n = 0.05, 60
    times = np.arange(n + 1) * step
    u = np.sin(1.3 * times) + 0.25
    table = write_input_table(tmp_path / "u.csv", times, {"u": u})
    run = run_host(host, folder, stop=n * step, step=step, input_table=table,
                   parameters=["k=3", "tau=0.7"], csv=tmp_path / "out.csv")
    assert run.returncode == 0, run.stderr
    assert run.names == ["time", "x"]
    np.testing.assert_array_equal(run.column("time"), times)
    expected = _fmpy_lag(fmu, times, u, step, {"k": 3.0, "tau": 0.7})
    assert np.max(np.abs(run.column("x") - expected)) <= 1e-12
    assert np.ptp(expected) > 0.5  # the input moved the state


def test_instances_take_their_own_parameters(host, tiny, tmp_path):
    _, folder = tiny["LagFixed"]
    run = run_host(host, folder, stop=1.0, step=0.1, instances=3, inputs=["u=1"],
                   parameters=["k=1", "2:k=5", "3:tau=2"], csv=tmp_path / "out.csv")
    assert run.returncode == 0, run.stderr
    x1, x2, x3 = (run.column(f"instance{k}.x") for k in (1, 2, 3))
    t = run.column("time")
    np.testing.assert_allclose(x1, 1 - np.exp(-t / 0.5), rtol=0, atol=1e-14)
    np.testing.assert_allclose(x2, 5 * (1 - np.exp(-t / 0.5)), rtol=0, atol=1e-13)
    np.testing.assert_allclose(x3, 1 - np.exp(-t / 2), rtol=0, atol=1e-14)


@pytest.mark.parametrize("instances", [1, 2])
def test_an_fmu_error_stops_the_host_with_a_message(host, tiny, tmp_path, instances):
    _, folder = tiny["LagFixed"]
    for _ in range(3):  # exit status 1, never a crash in the shutdown after the error
        run = run_host(host, folder, stop=1.0, step=0.1, instances=instances,
                       parameters=["fail_at=0.3"], csv=tmp_path / "out.csv")
        assert run.returncode == 1, run.stderr
        assert "fmi2DoStep returned" in run.stderr
        assert "asked to fail" in run.stderr  # the FMU's own log line reaches the user
        assert run.values.shape[0] == 4  # rows up to t = 0.3 were written


@pytest.mark.parametrize("args, message", [
    (["-p", "nope=1"], "no Real, Integer or Boolean variable 'nope'"),
    (["-p", "3:k=1"], "out of range 1..1"),
    (["-o", "k=1"], "no Real, Integer or Boolean variable"),
    (["-p", "k=abc"], "not a number"),
])
def test_bad_arguments_are_reported(host, tiny, args, message):
    _, folder = tiny["LagFixed"]
    proc = subprocess.run([str(host), "-t", "0.1", *args, str(folder)], capture_output=True,
                          text=True, env=host_environment(dict(os.environ)))
    assert proc.returncode == 1 and message in proc.stderr


def test_usage_errors_exit_2(host):
    proc = subprocess.run([str(host), "-t"], capture_output=True, text=True)
    assert proc.returncode == 2 and "usage:" in proc.stderr


def test_without_libpython_preloaded_the_binary_does_not_load(host, tiny, tmp_path):
    _, folder = tiny["LagFixed"]
    env = {k: v for k, v in os.environ.items() if k not in ("LD_PRELOAD",)}
    run = run_host(host, folder, stop=0.1, step=0.1, env=env, csv=tmp_path / "out.csv")
    assert run.returncode == 1
    assert "undefined symbol: _Py_NoneStruct" in run.stderr


# -- the exit abort ------------------------------------------------------------------

@pytest.mark.parametrize("instances", [1, 2, 3])
def test_fixed_numpy_fmu_exits_cleanly(host, tiny, tmp_path, instances):
    _, folder = tiny["LagFixed"]
    for attempt in range(3):
        run = run_host(host, folder, stop=0.5, step=0.1, instances=instances,
                       inputs=["u=1"], csv=tmp_path / "out.csv")
        assert run.returncode == 0, f"attempt {attempt}: {run.stderr}"
        assert run.values.shape == (6, 1 + instances)


def test_unfixed_numpy_fmu_aborts_at_exit_with_several_instances(host, tiny, tmp_path):
    """The control: the same slave without the fix dies after doing all its work.

    Whether glibc notices the write into freed memory depends on the heap, so a few
    instance counts are tried; the valgrind test below checks the cause itself.
    """
    _, folder = tiny["Lag"]
    runs = []
    for instances in (2, 3, 6):
        run = run_host(host, folder, stop=0.5, step=0.1, instances=instances, inputs=["u=1"],
                       csv=tmp_path / "out.csv")
        assert run.values.shape == (6, 1 + instances)  # every row was written before the end
        runs.append(run)
        if run.returncode != 0:
            break
    else:
        pytest.skip("the unfixed FMU happened to exit cleanly here: the control is inconclusive")
    assert run.returncode in (-6, 134), run.stderr  # SIGABRT
    assert "free()" in run.stderr or "corrupted" in run.stderr


VALGRIND_MARK = "finalizePythonInterpreter"


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed")
@pytest.mark.parametrize("name, armed", [("PyLag", False), ("PyLagFixed", True)])
def test_valgrind_sees_the_use_after_free_only_without_the_fix(host, tiny, tmp_path, name, armed):
    """pythonfmu's ELF destructor touches the shared_ptr its static destructor freed.

    No numpy here: the fault is pythonfmu's and happens with any slave, numpy only
    makes glibc notice it.  Valgrind reports it deterministically.
    """
    _, folder = tiny[name]
    log = tmp_path / "valgrind.txt"
    env = host_environment(dict(os.environ))
    env["PYTHONMALLOC"] = "malloc"
    proc = subprocess.run(["valgrind", f"--log-file={log}", str(host), "-t", "0.1", "-h", "0.1",
                           "-c", str(tmp_path / "out.csv"), str(folder)],
                          env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    report = log.read_text()
    hits = [i for i, line in enumerate(report.splitlines()) if VALGRIND_MARK in line]
    if armed:
        assert not hits, report[-3000:]
    else:
        lines = report.splitlines()
        assert hits, "valgrind saw no access from finalizePythonInterpreter"
        context = "\n".join(lines[max(0, hits[0] - 2):hits[0] + 12])
        assert "Invalid read" in context and "free'd" in context and "_dl_fini" in context, context


def test_host_side_workaround_for_unfixed_fmus(host, tiny, tmp_path):
    """-F: the host itself finalises the interpreter after freeing the instances."""
    _, folder = tiny["Lag"]
    for _ in range(3):
        run = run_host(host, folder, stop=0.5, step=0.1, instances=2, inputs=["u=1"],
                       options=["-F"], csv=tmp_path / "out.csv")
        assert run.returncode == 0, run.stderr


def test_fix_is_armed_and_harmless_in_a_python_host(tiny):
    fmu, _ = tiny["LagFixed"]
    code = textwrap.dedent(f"""
        import sys
        from fmpy import extract, read_model_description
        from fmpy.fmi2 import FMU2Slave
        md = read_model_description({str(fmu)!r})
        folder = extract({str(fmu)!r})
        slaves = [FMU2Slave(guid=md.guid, unzipDirectory=folder, instanceName=f"i{{k}}",
                            modelIdentifier=md.coSimulation.modelIdentifier) for k in range(2)]
        for s in slaves:
            s.instantiate(); s.setupExperiment(startTime=0)
            s.enterInitializationMode(); s.exitInitializationMode()
            s.doStep(0.0, 0.1)
        armed = sys.modules["pythonfmu_compat"].armed()
        assert any(p.endswith("/binaries/linux64/LagFixed.so") for p in armed), armed
        for s in slaves:
            s.terminate(); s.freeInstance()
        print("ok")
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "ok"


def test_arming_outside_an_fmu_does_nothing():
    code = ("from fmus import pythonfmu_compat as compat; "
            "print(compat.arm_exit_fix(), sorted(compat.armed()))")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert proc.stdout.strip() == "[] []"
