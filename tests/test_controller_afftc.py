"""AFFTC law (eqs. (24)-(27)), adaptive laws (eqs. (28)-(39)) and projection (eq. (40)),
step by step."""
import math

import numpy as np
import pytest

from controller import DEFAULTS, MONITOR_NAMES, make_controller
from controller.afftc import project_box

H = 0.06
DIRS = ("d", "e", "f")


def meas_vector(pos, vel, slope, slope_rate):
    return np.concatenate([pos, vel, slope, slope_rate]).astype(float)


def hand_eps_sq(a):
    """eps^T eps of eq. (56) with memberships of eq. (55), written out."""
    strengths = []
    for c in (-1.0, 0.0, 1.0, 2.0, 3.0):
        product = 1.0
        for ai in a:
            product *= math.exp(-(ai - c) ** 2)
        strengths.append(product)
    total = sum(strengths)
    return sum((x / total) ** 2 for x in strengths)


STATE = {"lambda_hat": [2.0, 0.5, 1.5], "sigma_hat": [0.3, -0.2, 0.1],
         "q_hat": [0.9, 1.2, 1.05],
         "theta_hat": [[1.1, 2.5e5, -2.1e5], [0.95, 3.0e5, -2.0e5], [1.0, 3.5e5, -2.3e5]]}
POS = [1.5, -0.7, 0.3]
VEL = [0.12, -0.05, 0.02]
SLOPE = [1.4e-3, -8e-4, 3e-4]
SLOPE_RATE = [1.1e-4, -5e-5, 2e-5]


def controller_in_state():
    c = make_controller("afftc", {})
    for key, value in STATE.items():
        c.state[key] = np.array(value, dtype=float)
    return c


def hand_step(j, t, pi_rate=0.0):
    """One control evaluation and one forward-Euler step of eqs. (24)-(39), direction j,
    as scalar arithmetic with the paper's gains."""
    v = DEFAULTS
    dj = DIRS[j]
    k, z, eps_decay = v[f"k_{dj}"], v[f"z_{dj}"], v[f"epsilon_{dj}"]
    delta, gamma, gamma_s = v[f"Delta_{dj}"], v[f"gamma_{dj}"], v[f"gamma_sigma_{dj}"]
    iota, p = v[f"iota_{dj}"], v[f"P_{dj}"]
    c_pi, length, mass = 4.9e-4, 1000.0, 9.6e6
    lam, sig, q = STATE["lambda_hat"][j], STATE["sigma_hat"][j], STATE["q_hat"][j]
    th1, th2, th3 = STATE["theta_hat"][j]

    s = VEL[j] + c_pi * length * SLOPE[j]
    a = [SLOPE[0], SLOPE[1], SLOPE[2], VEL[j], SLOPE_RATE[j]]
    ee = hand_eps_sq(a)
    r = math.exp(-0.1 * t)
    y = (s * sig**2 / math.sqrt(s**2 * sig**2 + r**2)
         + lam * s / (4 * iota * ee)
         + mass * c_pi * length * SLOPE_RATE[j]
         + 2 * k * VEL[j])                                            # eq. (25)
    pi = -q * y                                                       # eq. (24)
    gr = math.exp(p * pi_rate) / (math.exp(p * pi_rate) + math.exp(-p * pi_rate))
    gl = 1 - gr
    w = (pi + th2 * gr + th3 * gl) / th1                              # eq. (12)
    new = {
        "lambda_hat": lam + H * (z * s**2 / (4 * iota * ee) - eps_decay * lam),   # eq. (28)
        "theta_hat": [th1 + H * (delta * s * w - th1),                           # eq. (31)
                      th2 + H * (delta * s * (-gr) - th2),
                      th3 + H * (delta * s * (-gl) - th3)],
        "sigma_hat": sig + H * (gamma_s * s - gamma_s * sig),                    # eq. (34)
        "q_hat": q + H * (gamma * s * y - q),                                    # eq. (37)
    }
    return pi, w, s, new


def test_one_euler_step_of_every_law_matches_hand_values():
    c = controller_in_state()
    t = 3.0
    c.step(t, H, meas_vector(POS, VEL, SLOPE, SLOPE_RATE))
    for j in range(3):
        pi, w, s, new = hand_step(j, t)
        assert c.pi[j] == pytest.approx(pi, rel=1e-12)
        assert c.command[j] == pytest.approx(w, rel=1e-12)
        assert c.s[j] == pytest.approx(s, rel=1e-12)
        for key in ("lambda_hat", "sigma_hat", "q_hat"):
            assert c.state[key][j] == pytest.approx(new[key], rel=1e-12), key
        expected_theta = np.clip(new["theta_hat"], [0.8, 2.16e5, -2.4e5],
                                 [1.2, 3.96e5, -1.92e5])
        np.testing.assert_allclose(c.state["theta_hat"][j], expected_theta, rtol=1e-12)
    # the hand step moved every estimate (so the comparison is not vacuous)
    assert not np.allclose(c.state["q_hat"], STATE["q_hat"])


def test_second_step_uses_the_backward_difference_of_pi():
    c = make_controller("afftc", {})
    m1 = meas_vector(POS, VEL, SLOPE, SLOPE_RATE)
    c.step(0.0, H, m1)
    pi1 = c.pi.copy()
    np.testing.assert_array_equal(c.pi_rate, 0.0)                  # first step
    theta = c.state["theta_hat"].copy()                             # estimates used at t = H
    c.step(H, H, m1 * 1.01)
    np.testing.assert_allclose(c.pi_rate, (c.pi - pi1) / H, rtol=1e-12)
    for j in range(3):
        g = 0.5 * (1.0 + math.tanh(20.0 * c.pi_rate[j]))           # eq. (10)
        w = (c.pi[j] + theta[j, 1] * g + theta[j, 2] * (1.0 - g)) / theta[j, 0]   # eq. (12)
        assert c.command[j] == pytest.approx(w, rel=1e-12)


def test_differentiate_option_uses_backward_differences():
    c = make_controller("afftc", {"differentiate": 1.0})
    m1 = meas_vector(POS, VEL, SLOPE, SLOPE_RATE)
    c.step(0.0, H, m1)
    np.testing.assert_array_equal(c.s, 0.0 + 0.49 * np.array(SLOPE))   # velocity 0 first
    pos2, slope2 = np.array(POS) + 0.003, np.array(SLOPE) * 1.5
    c.step(H, H, meas_vector(pos2, [9.0] * 3, slope2, [9.0] * 3))      # plant rates ignored
    vel = (pos2 - POS) / H
    np.testing.assert_allclose(c.s, vel + 0.49 * slope2, rtol=1e-12)


def test_projection_keeps_theta_in_its_box_under_adversarial_inputs():
    # big adaptation gains and huge, sign-switching measurements push theta outward
    c = make_controller("afftc", {"Delta_d": 1e3, "Delta_e": 1e3, "Delta_f": 1e3})
    lo, hi = c.gains.theta_min, c.gains.theta_max
    rng = np.random.default_rng(7)
    hits_lo = hits_hi = 0
    for k in range(10_000):
        sign = 1.0 if (k // 500) % 2 == 0 else -1.0
        meas = meas_vector(rng.normal(0, 5, 3), sign * rng.uniform(1, 50, 3),
                           sign * rng.uniform(0, 0.1, 3), rng.normal(0, 0.1, 3))
        c.step(k * H, H, meas)
        th = c.state["theta_hat"]
        assert np.all(th >= lo) and np.all(th <= hi), (k, th)
        assert np.all(th[:, 0] >= 0.8)                      # rho_hat never near 0
        assert np.all(np.isfinite(c.command))
        hits_lo += np.count_nonzero(th == lo)
        hits_hi += np.count_nonzero(th == hi)
    assert hits_lo > 0 and hits_hi > 0                      # both kinds of face were reached


def test_projection_stops_only_outward_components():
    lo, hi = np.array([[0.8, 1.0, -3.0]]), np.array([[1.2, 2.0, -1.0]])
    theta = np.array([[1.2, 1.0, -2.0]])              # on the upper face, lower face, inside
    rate = np.array([[5.0, 5.0, 5.0]])
    np.testing.assert_array_equal(project_box(theta, rate, lo, hi), [[0.0, 5.0, 5.0]])
    np.testing.assert_array_equal(project_box(theta, -rate, lo, hi), [[-5.0, 0.0, -5.0]])
    np.testing.assert_array_equal(project_box(np.array([[1.0, 1.5, -2.0]]), -rate, lo, hi),
                                  [[-5.0, -5.0, -5.0]])


def test_estimate_that_would_overshoot_stops_at_the_face():
    c = make_controller("afftc", {})
    c.state["theta_hat"][:, 0] = 0.801                      # -theta pulls rho_hat below 0.8
    c.step(0.0, 10.0, np.zeros(12))                         # a long step overshoots the face
    np.testing.assert_array_equal(c.state["theta_hat"][:, 0], 0.8)


def test_reset_restores_the_initial_estimates():
    c = make_controller("afftc", {})
    first = None
    for _ in range(2):
        c.reset(0.0)
        np.testing.assert_array_equal(c.command, 0.0)
        for k in range(5):
            c.step(k * H, H, meas_vector(POS, VEL, SLOPE, SLOPE_RATE))
        if first is None:
            first = c.monitors().copy()
    np.testing.assert_array_equal(c.monitors(), first)


def test_initial_estimates_as_settled():
    c = make_controller("afftc", {})
    np.testing.assert_array_equal(c.state["lambda_hat"], 0.0)
    np.testing.assert_array_equal(c.state["sigma_hat"], 0.0)
    np.testing.assert_array_equal(c.state["q_hat"], 1.0)
    np.testing.assert_array_equal(c.state["theta_hat"], [[1.0, 3e5, -2e5]] * 3)


def test_long_run_time_does_not_underflow_r():
    c = make_controller("afftc", {})
    c.step(1e6, H, np.zeros(12))                           # r = e^{-1e5}: floored, no 0/0
    assert np.all(np.isfinite(c.monitors()))


@pytest.mark.parametrize("variant", ["afftc", "afftc_nonsmooth", "afftc_no_inverse", "pd",
                                     "none"])
def test_every_variant_has_the_same_interface(variant):
    c = make_controller(variant, {})
    c.reset(0.0)
    np.testing.assert_array_equal(c.command, 0.0)
    c.step(0.0, H, meas_vector(POS, VEL, SLOPE, SLOPE_RATE))
    c.step(H, H, meas_vector(POS, VEL, SLOPE, SLOPE_RATE))
    assert c.command.shape == (3,)
    mon = c.monitors()
    assert mon.shape == (len(MONITOR_NAMES),) and np.all(np.isfinite(mon))
    np.testing.assert_array_equal(mon[:3], c.pi if variant.startswith("afftc") else c.command)
    with pytest.raises(ValueError, match="tip_vel_e"):
        bad = meas_vector(POS, VEL, SLOPE, SLOPE_RATE)
        bad[4] = np.nan
        c.step(2 * H, H, bad)


def test_pd_and_none_laws():
    pd = make_controller("pd", {"Kp_d": 2.0, "Kd_d": 3.0})
    pd.step(0.0, H, meas_vector(POS, VEL, SLOPE, SLOPE_RATE))
    assert pd.command[0] == pytest.approx(-(2.0 * POS[0] + 3.0 * VEL[0]), rel=1e-15)
    assert pd.command[1] == pytest.approx(-(4.25e6 * POS[1] + 1.344e7 * VEL[1]), rel=1e-15)
    none = make_controller("none", {})
    none.step(0.0, H, meas_vector(POS, VEL, SLOPE, SLOPE_RATE))
    np.testing.assert_array_equal(none.command, 0.0)
