"""The tip loads Gamma and Theta (paper eqs. (4)-(6), Assumption 2, section IV) against hand
values, the d/e mirror symmetry, and the growth rate of the uncontrolled swing that
Gamma's velocity term (a negative damping) sets."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from plant import RiserModel, RiserParameters

P0 = RiserParameters()          # T = 2.75e8 N, EA = 3.92e8 N, EI = 1.22e5 N m^2, dz = 50 m
T_HAND = 2.0


def hand_state(model):
    """Deflections zero but at the last three nodes N-2, N-1, N (values in m), so that
    the tip segment's slopes (d_z = 0.04, e_z = 0.02, f_z = 0.001) differ from those of
    segment N-1 (0.02, -0.01, 0.004), and d_zzz = -(3 - 2*1 + 0)/50^3 = -8e-6 1/m^2,
    e_zzz = -(0.5 - 2*(-0.5) + 0)/50^3 = -1.2e-5 1/m^2."""
    q = np.zeros(model.q.shape)
    q[:, -3:] = [[0.0, 1.0, 3.0], [0.0, -0.5, 0.5], [0.0, 0.2, 0.25]]
    v = np.zeros(model.q.shape)
    v[:, -1] = [0.3, -0.2, 0.1]
    model.set_state(q=q, v=v, t=T_HAND)
    return q, v


def test_theta_matches_hand_values():
    model = RiserModel(RiserParameters(vessel_disturbance=0.0, current_load=0.0))
    hand_state(model)
    # Theta_d = 0.1 (T d_z + EA d_z f_z + EA d_z e_z^2 - EI d_zzz), Theta_e with d, e swapped,
    # Theta_f = 0.1 EA (f_z + d_z^2 + e_z^2)
    theta_d = 0.1 * (2.75e8 * 0.04 + 3.92e8 * 0.04 * 0.001 + 3.92e8 * 0.04 * 0.02**2
                     - 1.22e5 * -8e-6)
    theta_e = 0.1 * (2.75e8 * 0.02 + 3.92e8 * 0.02 * 0.001 + 3.92e8 * 0.02 * 0.04**2
                     - 1.22e5 * -1.2e-5)
    theta_f = 0.1 * 3.92e8 * (0.001 + 0.04**2 + 0.02**2)
    assert theta_d == pytest.approx(1102195.2976, rel=1e-12)
    np.testing.assert_allclose(model.tip_load(), [theta_d, theta_e, theta_f], rtol=1e-12)


def test_gamma_matches_hand_values():
    model = RiserModel(RiserParameters(model_uncertainty=0.0, current_load=0.0))
    hand_state(model)
    s = math.sin(0.5 * T_HAND)
    # Gamma_j = (j + j_t + sin 0.5t) gain_j at the tip, gains 1e4, 1e4, 1e3
    expected = [1e4 * (3.0 + 0.3 + s), 1e4 * (0.5 - 0.2 + s), 1e3 * (0.25 + 0.1 + s)]
    np.testing.assert_allclose(model.tip_load(), expected, rtol=1e-12)


def mirrored(x):
    return x[[1, 0, 2]]


def test_mirrored_state_gives_mirrored_loads():
    model = RiserModel(RiserParameters(current_load=0.0))
    q, v = hand_state(model)
    loads = model.tip_load()
    model.set_state(q=mirrored(q), v=mirrored(v), t=T_HAND)
    np.testing.assert_allclose(model.tip_load(), mirrored(loads), rtol=1e-14)


def test_mirrored_state_gives_mirrored_trajectories():
    """Gamma and Theta on (the current's heading would break the symmetry): a state
    mirrored between d and e stays mirrored over 30 s (to rounding)."""
    p = RiserParameters(current_load=0.0)
    a, b = RiserModel(p), RiserModel(p)
    q = np.zeros(a.q.shape)
    q[0], q[1], q[2] = 4.0 * a.z / p.L, -1.5 * (a.z / p.L)**2, 0.5 * a.z / p.L
    a.set_state(q=q)
    b.set_state(q=mirrored(q))
    swing = np.zeros(3)
    for _ in range(500):
        a.step([1e4, -3e4, 0.0], 0.06)
        b.step([-3e4, 1e4, 0.0], 0.06)
        swing = np.maximum(swing, np.abs(a.tip_vel()))
    assert (swing > 0.05).all()                       # every direction moves
    np.testing.assert_allclose(b.q, mirrored(a.q), rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.v, mirrored(a.v), rtol=0, atol=1e-9)


def test_uncontrolled_swing_grows_at_the_rate_of_gammas_negative_damping():
    """Only Gamma (no Theta, Phi or control), the tip swinging 4 m in d.

    Modal argument: Gamma_d = k d + c d_t + F sin(0.5 t) at the tip, k = c = 1e4, F = 1e4.
    The fundamental of the string with its vessel and the tip spring -k has the shape
    sin(kappa z), x = kappa L the root of T (x/L) cos x = (m T x^2 / (rho L^2) + k) sin x,
    omega = (x/L) sqrt(T/rho). Projected on it the tip force c d_t gives
    mu a'' - c phi_L^2 a' + mu omega^2 a = 0, phi_L = sin x,
    mu = rho (L/2 - L sin(2x)/(4x)) + m sin^2 x (modal mass), so the amplitude grows as
    exp(sigma t), sigma = c sin^2 x / (2 mu), 1 % below c / (2 m) because of the riser's
    mass. The forced part (amplitude |F / (T kf cot(kf L) - k - m w^2 - i c w)|, w = 0.5,
    about 5 mm, the string's exact tip stiffness at w) is removed before the amplitude
    sqrt(d^2 + (d_t/omega)^2) is fitted.

    Tolerance 1 %, from the terms the argument neglects: the amplitude estimate wobbles at
    2 omega by about sigma/omega = 3e-3 in log, which a fit over 200 s (5.4 periods)
    leaves at a few 1e-3 of sigma; the coupling of the other modes by the tip damper is
    of order c / (m * 5 rad/s) = 2e-4; the geometric nonlinearity of a 4e-3 slope and the
    20-segment grid act at 1e-5.
    """
    p = RiserParameters(model_uncertainty=0.0, current_load=0.0)
    model = RiserModel(p)
    q = np.zeros(model.q.shape)
    q[0] = 4.0 * model.z / p.L
    model.set_state(q=q)
    c = k = force = 1e4
    x = brentq(lambda x: p.T * x / p.L * math.cos(x)
               - (p.m * p.T * x**2 / (p.rho * p.L**2) + k) * math.sin(x), 1e-6, 1.0)
    omega = x / p.L * math.sqrt(p.T / p.rho)
    mu = p.rho * (p.L / 2 - p.L * math.sin(2 * x) / (4 * x)) + p.m * math.sin(x)**2
    sigma = c * math.sin(x)**2 / (2 * mu)
    assert sigma == pytest.approx(c / (2 * p.m), rel=0.02)
    w = 0.5
    kf = w / math.sqrt(p.T / p.rho)
    gain = force / (p.T * kf / math.tan(kf * p.L) - k - p.m * w**2 - 1j * c * w)

    h, n = 0.06, 3334
    t = np.arange(n + 1) * h
    tip = np.empty(n + 1)
    vel = np.empty(n + 1)
    tip[0], vel[0] = model.tip()[0], model.tip_vel()[0]
    for i in range(1, n + 1):
        model.step([0.0, 0.0, 0.0], h)
        tip[i], vel[i] = model.tip()[0], model.tip_vel()[0]
    forced = gain * np.exp(1j * w * t)
    amplitude = np.hypot(tip - forced.imag, (vel - (1j * w * forced).imag) / omega)
    rate = np.polyfit(t, np.log(amplitude), 1)[0]
    assert rate == pytest.approx(sigma, rel=0.01)
