"""The AFFTC fast path equals the readable reference of controller/reference.py."""
import numpy as np
import pytest

from controller import make_controller
from controller.reference import afftc_step


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_afftc_steps_equal_the_reference(seed):
    rng = np.random.default_rng(seed)
    ctl = make_controller("afftc", {"P_d": 1e-4, "P_e": 3e-5, "P_f": 20.0})
    _steps_equal_the_reference(ctl, rng, velocity_scale=0.3)


def test_afftc_steps_equal_the_reference_from_a_grown_state():
    """From adaptive states grown large (lambda_hat, sigma_hat) and theta_hat on its bounds,
    with fast tip motion: the terms that stay below 1e-12 of the command from rest
    (lambda_hat s / (4 iota eps^2), delta s nu with nu = (w, -G_r, -G_l)) show."""
    rng = np.random.default_rng(7)
    ctl = make_controller("afftc", {})
    g = ctl.gains
    ctl.state["lambda_hat"] = np.array([1e12, 3e11, 5e11])
    ctl.state["sigma_hat"] = np.array([2e6, 1e6, 5e5])
    ctl.state["theta_hat"] = np.array([g.theta_max[0], g.theta_min[1],
                                       [g.theta_min[2, 0], g.theta_max[2, 1], g.theta_min[2, 2]]])
    _steps_equal_the_reference(ctl, rng, velocity_scale=10.0)


def _steps_equal_the_reference(ctl, rng, velocity_scale, h=0.06):
    """40 steps of ``ctl`` from random measurements equal the readable reference's."""
    g = ctl.gains
    state = {key: value.copy() for key, value in ctl.state.items()}
    pi_prev = t_prev = None
    for k in range(40):
        t = k * h
        meas = np.concatenate([rng.normal(0, 2, 3), rng.normal(0, velocity_scale, 3),
                               rng.normal(0, 0.01, 3), rng.normal(0, 0.002, 3)])
        ctl.step(t, h, meas)
        w, pi, state = afftc_step(g, state, t, h, meas[3:6], meas[6:9], meas[9:12],
                                  pi_prev, t_prev)
        pi_prev, t_prev = pi, t
        np.testing.assert_allclose(ctl.pi, pi, rtol=1e-12, atol=0)
        np.testing.assert_allclose(ctl.command, w, rtol=1e-12, atol=0)
        for key, value in state.items():
            np.testing.assert_allclose(ctl.state[key], value, rtol=1e-12, atol=1e-300)
