"""Gauss-Seidel stepping order on a system listed out of order, and the exchange in
initialisation mode with an FMU whose outputs depend on its inputs there (``settle``),
against libcosim."""
import numpy as np
import pytest

from ssp.cosim import Settings, simulate
from ssp.cosim.algorithms import exit_order_for, gauss_seidel_order
from ssp.description.ssd import load_system
from systems import write_ssd

K1, K2, X0 = 2.0, -0.5, 1.0


@pytest.fixture
def ring(tmp_path, test_fmus):
    """integrator -> g1 -> g2 -> integrator, listed g2, g1, integrator: every component
    reads one loop signal, so the loop opens at g2 (listed first) and Gauss-Seidel steps
    g2, integrator, g1, which is not the .ssd order."""
    components = [("g2", "gain", {"k": K2}), ("g1", "gain", {"k": K1}),
                  ("integrator", "integrator", {"x0": X0})]
    connections = [("integrator", "y", "g1", "u"), ("g1", "y", "g2", "u"),
                   ("g2", "y", "integrator", "u")]
    return load_system(write_ssd(tmp_path, test_fmus, components, connections))


def test_gauss_seidel_steps_in_dependency_order_not_in_ssd_order(ring):
    assert ring.component_names() == ["g2", "g1", "integrator"]
    assert gauss_seidel_order(ring) == ["g2", "integrator", "g1"]
    assert exit_order_for(ring) == ["g2", "integrator", "g1"]
    rec = simulate(ring, Settings())
    h = np.diff(rec.time)
    # t0: g2 leaves initialisation first with g1.y = 0 read there, then the integrator
    # (x0), then g1 with the integrator's fresh output
    x, y1, y2 = [X0], [K1 * X0], [0.0]
    for k in range(len(h)):
        a = K2 * y1[-1]                 # g2 from g1 at t_k
        x.append(x[-1] + h[k] * a)      # the integrator from g2's fresh output
        y1.append(K1 * x[-1])           # g1 from the integrator's fresh output
        y2.append(a)
    assert np.array_equal(rec.column("integrator.y"), x)
    assert np.array_equal(rec.column("g1.y"), y1)
    assert np.array_equal(rec.column("g2.y"), y2)


C = {"s1": 1.0, "s2": 2.0, "s3": 4.0}
STEADY = {"s1": 1.0, "s2": 3.0, "s3": 7.0}  # y = u + c along s1 -> s2 -> s3


def write_chain(folder, test_fmus, **kwargs):
    """s1 -> s2 -> s3 of ``settle`` FMUs, listed s3, s2, s1, so that the exchange in
    initialisation mode needs more than one pass to reach s3."""
    components = [(name, "settle", {"c": C[name], "T": 0.5}) for name in ("s3", "s2", "s1")]
    connections = [("s1", "y", "s2", "u"), ("s2", "y", "s3", "u")]
    return write_ssd(folder, test_fmus, components, connections, **kwargs)


@pytest.mark.parametrize("algorithm", ["jacobi", "gauss-seidel"])
def test_outputs_defined_in_initialisation_start_in_steady_state(tmp_path, test_fmus,
                                                                 algorithm):
    rec = simulate(load_system(write_chain(tmp_path, test_fmus)),
                   Settings(algorithm=algorithm))
    assert rec.rows == 21
    for name, value in STEADY.items():
        np.testing.assert_array_equal(rec.column(f"{name}.y"), value)


@pytest.mark.integration
def test_initialisation_exchange_and_time_points_agree_with_libcosim(tmp_path, test_fmus):
    """Jacobi against libcosim, exactly, on every output: the steady values need the
    exchange in initialisation mode, and ``clock`` (the time of each doStep) from
    t0 = 0.1 s at h = 0.1 s holds the doubles nearest to t0 + k h (0.3, not
    0.1 + 0.2 = 0.30000000000000004), as libcosim's integer nanoseconds give."""
    crosscheck = pytest.importorskip("ssp.riser.crosscheck")
    pytest.importorskip("libcosimpy")
    ssd = write_chain(tmp_path, test_fmus, start=0.1, stop=2.1, step=0.1)
    rec = simulate(load_system(ssd), Settings(algorithm="jacobi"))
    n = rec.rows - 1
    assert n == 20
    names = [(c, v) for c in ("s1", "s2", "s3") for v in ("y", "clock")]
    theirs = crosscheck.run_libcosim(ssd, n, names)
    for comp, var in names:
        np.testing.assert_array_equal(rec.column(f"{comp}.{var}"), theirs[(comp, var)],
                                      err_msg=f"{comp}.{var}")
    for name, value in STEADY.items():
        np.testing.assert_array_equal(theirs[(name, "y")], value)
    clock = rec.column("s1.clock")
    exact = [(1 + k) / 10 for k in range(n)]  # the correctly rounded (1 + k) / 10
    assert clock[0] == 0.0 and list(clock[1:]) == exact
    assert clock[3] == 0.3 and 0.1 + 0.1 + 0.1 != 0.3  # a float sum would miss it
