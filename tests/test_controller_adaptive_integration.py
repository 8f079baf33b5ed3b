"""The exact integration of the adaptive laws (``adaptive_integration = 1``) against
forward Euler with many small steps, both over one communication step with the
measurements held."""
import numpy as np
import pytest

from controller import make_controller

# a mid-run state of the paper scenario: 1 m off, moving back, slope and rates small
MEAS = np.array([1.0, 1.0, 0.1, -0.02, -0.02, -0.004, 1e-3, 1e-3, 1e-4,
                 -2e-5, -2e-5, -4e-6])


def _state_after(params, h, substeps):
    ctl = make_controller("afftc", params)
    ctl.reset(0.0)
    ctl.state["theta_hat"][:] = [1.0, 3e5, -2e5]
    for k in range(substeps):
        # the law's inputs are held: rates from the same measurements, estimates evolve;
        # the π̇ difference is taken from the first substep only, so reset it each time
        ctl.pi_rate_of.reset()
        ctl.step(k * h / substeps, h / substeps, MEAS)
    return ctl.state


@pytest.mark.parametrize("h", [0.06, 0.5])
def test_exact_step_equals_the_limit_of_small_euler_steps(h):
    exact = _state_after({"adaptive_integration": 1.0}, h, 1)
    fine = _state_after({"adaptive_integration": 0.0}, h, 20000)
    coarse = _state_after({"adaptive_integration": 0.0}, h, 1)
    # (theta's source Delta s nu holds the command w, which itself moves with theta, so
    # small Euler steps solve another equation: theta has its closed form below)
    for key in ("lambda_hat", "sigma_hat", "q_hat"):
        scale = np.maximum(np.abs(fine[key]), 1e-30)
        err_exact = np.max(np.abs(exact[key] - fine[key]) / scale)
        err_coarse = np.max(np.abs(coarse[key] - fine[key]) / scale)
        assert err_exact < 1e-3 * max(err_coarse, 1e-12) + 1e-9, (key, err_exact, err_coarse)


def test_exact_step_has_the_closed_form_of_the_q_law():
    h = 0.06
    ctl = make_controller("afftc", {"adaptive_integration": 1.0})
    ctl.reset(0.0)
    q0 = ctl.state["q_hat"].copy()
    ctl.step(0.0, h, MEAS)
    y = -ctl.pi / q0                                   # eq. (24): pi = -q_hat Y
    gamma = np.array([1.28e-4, 1.28e-4, 1.2e-3])
    source = gamma * ctl.s * y                         # eq. (37): dq/dt = gamma s Y - q
    expected = q0 * np.exp(-h) + source * (1.0 - np.exp(-h))
    assert ctl.state["q_hat"] == pytest.approx(expected, rel=1e-12)


def test_exact_theta_step_is_the_clipped_closed_form():
    h = 0.5
    ctl = make_controller("afftc", {"adaptive_integration": 1.0})
    ctl.reset(0.0)
    ctl.step(0.0, h, MEAS)            # pi_dot = 0 on the first step: G_r = G_l = 1/2
    theta0 = np.array([1.0, 3e5, -2e5])
    nu = np.column_stack([ctl.command, -0.5 * np.ones(3), -0.5 * np.ones(3)])
    source = 1e-3 * ctl.s[:, None] * nu                # eq. (31): Delta s nu - theta
    free = source + (theta0 - source) * np.exp(-h)
    expected = np.clip(free, [0.8, 2.16e5, -2.4e5], [1.2, 3.96e5, -1.92e5])
    assert ctl.state["theta_hat"] == pytest.approx(expected, rel=1e-12)


def test_theta_stays_in_its_box_and_stops_at_the_face():
    ctl = make_controller("afftc", {"adaptive_integration": 1.0})
    ctl.reset(0.0)
    for k in range(200):
        ctl.step(k * 0.06, 0.06, MEAS)
    theta = ctl.state["theta_hat"]
    lo = np.array([0.8, 2.16e5, -2.4e5])
    hi = np.array([1.2, 3.96e5, -1.92e5])
    assert np.all(theta >= lo) and np.all(theta <= hi)
    # the unit leakage drives every component toward 0, onto the face nearest 0
    assert theta[0] == pytest.approx([0.8, 2.16e5, -1.92e5])


def test_default_is_forward_euler():
    a = make_controller("afftc", {})
    b = make_controller("afftc", {"adaptive_integration": 0.0})
    for c in (a, b):
        c.reset(0.0)
        c.step(0.0, 0.06, MEAS)
    for key in a.state:
        assert np.array_equal(a.state[key], b.state[key])
    q_euler = 1.0 + 0.06 * (np.array([1.28e-4, 1.28e-4, 1.2e-3]) * a.s * (-a.pi) - 1.0)
    assert a.state["q_hat"] == pytest.approx(q_euler, rel=1e-12)


def test_exact_integration_runs_the_numpy_path_even_with_the_kernel_asked_for():
    # the compiled step advances the laws by forward Euler only
    exact_fast = make_controller("afftc", {"adaptive_integration": 1.0, "kernel": 1.0})
    exact_numpy = make_controller("afftc", {"adaptive_integration": 1.0, "kernel": 0.0})
    assert exact_fast.kernel_in_use == "numpy"
    for ctl in (exact_fast, exact_numpy):
        ctl.reset(0.0)
        for k in range(5):
            ctl.step(k * 0.06, 0.06, MEAS)
    for key in ("lambda_hat", "theta_hat", "sigma_hat", "q_hat"):
        np.testing.assert_array_equal(exact_fast.state[key], exact_numpy.state[key])
