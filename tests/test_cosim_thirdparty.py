"""Systems and FMUs nobody here wrote (libcosim's test data, ../shared/thirdparty), and
FMI 1.0 + FMI 2.0 systems of every type libcosim connects, against libcosimpy (Jacobi):
the same numbers to 1e-9.

libcosim applies LinearTransformation but no mapping transformation and no unit
conversion; those are tested against a reference loop in test_cosim_typed.py."""
import numpy as np
import pytest

from ssp.cosim import Settings, Simulation
from ssp.description import load_system
from typed_systems import THIRDPARTY, copy_thirdparty, write_system

pytest.importorskip("libcosimpy")
pytestmark = pytest.mark.integration
if not THIRDPARTY.is_dir():
    pytest.skip(f"no third-party test data at {THIRDPARTY}", allow_module_level=True)

LINEAR = '<ssc:LinearTransformation factor="{f}" offset="{o}"/>'


def run_libcosim(ssd, n_steps, step, reals, others=()):
    """libcosim's samples 0..n_steps of the Real and Integer ``reals`` ((component,
    variable)), and the last values of the Boolean/String ``others``."""
    # optional: libcosimpy comes with the test extra only
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(ssd), step_size=int(round(step * 1e9)))
    series = CosimObserver.create_time_series(buffer_size=n_steps + 10)
    last = CosimObserver.create_last_value()
    execution.add_observer(series)
    execution.add_observer(last)
    index = {}
    for slave in execution.slave_infos():
        for var in execution.slave_variables(slave.index):
            index[(slave.name.decode(), var.name.decode())] = (slave.index, var.reference,
                                                                var.type)
    kinds = {0: CosimVariableType.REAL, 1: CosimVariableType.INTEGER}
    for key in reals:
        s, vr, kind = index[key]
        series.start_time_series(s, vr, kinds[kind])
    execution.step(n_steps)
    out = {}
    for key in reals:
        s, vr, kind = index[key]
        fetch = (series.time_series_real_samples if kind == 0
                 else series.time_series_integer_samples)
        _, steps0, first = fetch(s, vr, from_step=0, sample_count=3)
        _, steps, rest = fetch(s, vr, from_step=1, sample_count=n_steps + 5)
        assert steps0[0] == 0 and steps[0] == 1 and steps[-1] == n_steps
        out[key] = np.array([first[0], *rest], dtype=float)
    for key in others:
        s, vr, kind = index[key]
        getter = {3: last.last_boolean_values, 2: last.last_string_values}[kind]
        value = getter(s, [vr])[0]
        out[key] = value.decode() if isinstance(value, bytes) else value
    return out


def _compare(ssd, stop, step, inputs, outputs, others=()):
    """Our Jacobi run against libcosim's: outputs row k with sample k, inputs (held
    over the step from t_k) with sample k + 1, as ssp.riser.crosscheck aligns them."""
    system = load_system(ssd)
    with Simulation(system, Settings(algorithm="jacobi", stop=stop, step=step)) as sim:
        rec = sim.run()
        ours_last = {k: sim.read(*k) for k in others}
    n = sim.n_steps
    theirs = run_libcosim(ssd, n, step, list(inputs) + list(outputs), others)
    for key in outputs:
        np.testing.assert_allclose(rec.column(".".join(key)), theirs[key], rtol=0,
                                   atol=1e-9, err_msg=str(key))
    for key in inputs:
        np.testing.assert_allclose(rec.column(".".join(key))[:n], theirs[key][1:], rtol=0,
                                   atol=1e-9, err_msg=str(key))
    for key in others:
        assert ours_last[key] == theirs[key], key
    return rec, theirs


def _one_binding(folder):
    """The third-party linear_transformation system with only its first parameter
    binding: libcosim applies no other (see below)."""
    ssd = folder / "ssp" / "linear_transformation" / "SystemStructure.ssd"
    text = ssd.read_text()
    second = '<ssd:ParameterBinding source="initial_values2.ssv"/>'
    assert second in text
    ssd.write_text(text.replace(second, ""))
    return ssd


def test_linear_transformation_system_equals_libcosim(tmp_path):
    folder = copy_thirdparty(".", tmp_path / "libcosim-testdata")
    ssd = _one_binding(folder)
    rec, theirs = _compare(ssd, 1.0, 0.1, inputs=[("identity2", "realIn")],
                           outputs=[("identity1", "realOut"), ("identity2", "realOut")])
    assert theirs[("identity2", "realIn")][-1] == pytest.approx(1.3 * 2 + 50)
    assert rec.column("identity2.realIn")[-1] == pytest.approx(52.6)


def test_linear_transformation_system_later_binding_wins(tmp_path):
    """Unchanged, the system binds two .ssv files setting realIn to 2, then 4. SSP 1.0
    (ParameterBinding): a later binding takes priority; libcosim applies only the first.
    We follow the standard: 1.3 * 4 + 50, where libcosim gives 1.3 * 2 + 50."""
    folder = copy_thirdparty(".", tmp_path / "libcosim-testdata")
    ssd = folder / "ssp" / "linear_transformation" / "SystemStructure.ssd"
    with Simulation(load_system(ssd), Settings(algorithm="jacobi", stop=0.3, step=0.1)) as sim:
        rec = sim.run()
    np.testing.assert_allclose(rec.column("identity2.realIn"), 1.3 * 4 + 50, rtol=1e-15)
    theirs = run_libcosim(ssd, 3, 0.1, [("identity2", "realIn")])
    np.testing.assert_allclose(theirs[("identity2", "realIn")], 1.3 * 2 + 50, rtol=1e-15)


def _k_binding(k):
    return ('<ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" '
            f'name="p"><ssv:Parameters><ssv:Parameter name="k"><ssv:Real value="{k!r}"/>'
            '</ssv:Parameter></ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>'
            '</ssd:ParameterBinding>')


def test_fmi1_fmi2_every_type_and_reference_fmu_equal_libcosim(typed_fmus, tmp_path):
    """Dahlquist (a Reference FMU) and identity (FMI 1.0), from elsewhere, with our
    FMI 2.0 ``typed``: Real, Integer, Boolean and String connections, and a
    LinearTransformation on each Real one."""
    fmus = dict(typed_fmus, dahlquist=copy_thirdparty("fmi2/Dahlquist.fmu",
                                                      tmp_path / "Dahlquist.fmu"))
    conns = [
        ("dq", "x", "id", "realIn", LINEAR.format(f=-0.5, o=3.0)),
        ("id", "realOut", "t2", "ri", LINEAR.format(f=1.5, o=-0.25)),
        ("t2", "io", "id", "integerIn"), ("id", "integerOut", "t2", "ii"),
        ("t2", "bo", "id", "booleanIn"), ("id", "booleanOut", "t2", "bi"),
        ("t2", "so", "id", "stringIn"), ("id", "stringOut", "t2", "si"),
    ]
    ssd = write_system(tmp_path / "sys", fmus, {"dq": "dahlquist", "id": "identity",
                                                "t2": "typed"}, conns,
                       bindings={"dq": _k_binding(0.7), "t2": _k_binding(-2.0)})
    rec, theirs = _compare(
        ssd, 2.0, 0.05,
        inputs=[("id", "realIn"), ("t2", "ri"), ("id", "integerIn"), ("t2", "ii")],
        outputs=[("dq", "x"), ("id", "realOut"), ("t2", "ro"), ("t2", "io"),
                 ("id", "integerOut")],
        others=[("t2", "so"), ("id", "stringOut"), ("t2", "bo"), ("id", "booleanOut")])
    x = rec.column("dq.x")
    assert x[-1] < x[0] * np.exp(-0.7 * 1.5)  # Dahlquist decays with k = 0.7
    assert rec.column("t2.io")[-1] > 10  # the integer went round the loop
    assert len(theirs[("t2", "so")]) > 5  # and the string
