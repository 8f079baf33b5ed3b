"""Backlash inverses (eqs. (10)-(12)) composed with the actuator's play operator (eq. (8)).

Smoothing error, derived. Let theta = [rho, rho B_r, rho B_l] be exact and write
gap = rho (B_r - B_l). On a stretch where pi rises (pi_dot > 0, so w rises), the play
output sits on its rising branch,

    b = rho (w - B_r) = pi + rho B_r G_r + rho B_l G_l - rho B_r = pi - gap * G_l(pi_dot),

and where pi falls, b = rho (w - B_l) = pi + gap * G_r(pi_dot). Hence, away from reversals,

    |b - pi| <= gap * (1 - tanh(P |pi_dot|)) / 2  <=  gap * exp(-2 P |pi_dot|),

which for the paper's P = 20 s/N is below 1e-11 N once |pi_dot| > 1 N/s. The nonsmooth
inverse (G a step in sign(pi_dot)) has no smoothing error: b = pi exactly.
"""
import math

import numpy as np
import pytest

from controller import NoInverse, NonsmoothInverse, SmoothInverse, g_left, g_right

try:
    from actuator import play
except ImportError:  # reference copy of the exact play operator of eq. (8)
    def play(b_prev, w, slope, gap_right, gap_left):
        return np.minimum(np.maximum(b_prev, slope * (w - gap_right)), slope * (w - gap_left))

H = 0.06
P = np.full(3, 20.0)


def true_theta(rho=1.0, right=3e5, left=-2e5):
    return np.tile([rho, right, left], (3, 1)), rho, right / rho, left / rho


def run_through_play(inverse, pi_signal, theta, rho, b_r, b_l):
    """pi(t_k) -> inverse -> play; returns (b - pi, pi_dot) per step, direction d."""
    b, prev = np.zeros(3), None
    errors, rates = [], []
    for pk in pi_signal:
        pi = np.full(3, pk)
        pi_rate = np.zeros(3) if prev is None else (pi - prev) / H
        prev = pi
        w, _, _ = inverse(pi, pi_rate, theta)
        b = play(b, w, rho, b_r, b_l)
        errors.append(b[0] - pi[0])
        rates.append(pi_rate[0])
    return np.array(errors), np.array(rates)


@pytest.mark.parametrize("rho", [1.0, 0.7])
def test_smooth_inverse_on_a_ramp_has_exactly_the_predicted_offset(rho):
    theta, rho, b_r, b_l = true_theta(rho, 3e5 * rho, -2e5 * rho)
    gap = rho * (b_r - b_l)
    c = 0.05                                   # N/s: P c = 1, G_l = (1 - tanh 1)/2 = 0.119
    t = np.arange(200) * H
    errors, _ = run_through_play(SmoothInverse(P), 1e6 + c * t, theta, rho, b_r, b_l)
    predicted = -gap * 0.5 * (1.0 - math.tanh(20.0 * c))
    assert predicted == pytest.approx(-5.96e4 * rho, rel=1e-3)
    # pi_dot is a backward difference of numbers near 1e6 that differ by c h = 3e-3 N:
    # its relative rounding error is ~1e-10 / 3e-3, which limits the agreement to ~1e-7
    np.testing.assert_allclose(errors[2:], predicted, rtol=1e-6)


def test_smooth_inverse_recovers_pi_away_from_reversals():
    theta, rho, b_r, b_l = true_theta()
    gap = rho * (b_r - b_l)
    t = np.arange(10000) * H
    for pi_signal in (1e6 * np.sin(0.5 * t) + 2e5 * np.sin(1.7 * t),   # fast: G saturated
                      1e6 + 20.0 * np.sin(0.05 * t)):                  # slow: |P pi_dot| <= 20
        errors, rates = run_through_play(SmoothInverse(P), pi_signal, theta, rho, b_r, b_l)
        monotone = np.sign(rates[1:]) == np.sign(rates[:-1])
        bound = gap * 0.5 * (1.0 - np.tanh(20.0 * np.abs(rates[1:])))
        excess = np.abs(errors[1:]) - bound - 1e-9 * np.abs(pi_signal).max()
        assert monotone.sum() > 9000
        assert np.all(excess[monotone] <= 0.0)
    # on the fast signal the rate is large almost everywhere: the error is rounding only
    errors, rates = run_through_play(SmoothInverse(P), 1e6 * np.sin(0.5 * t), theta, rho,
                                     b_r, b_l)
    fast = np.abs(rates) > 1.0
    assert np.abs(errors[fast]).max() < 1e-6


def test_nonsmooth_inverse_recovers_pi_exactly():
    theta, rho, b_r, b_l = true_theta()
    t = np.arange(5000) * H
    signal = 1e6 * np.sin(0.5 * t) + 2e5 * np.sin(1.7 * t)
    signal[1000:1100] = signal[1000]                   # a pause: pi_dot = 0, G held
    errors, _ = run_through_play(NonsmoothInverse(), signal, theta, rho, b_r, b_l)
    assert np.abs(errors).max() < 1e-6


def test_no_inverse_leaves_the_backlash_error():
    theta, rho, b_r, b_l = true_theta()
    t = np.arange(5000) * H
    errors, _ = run_through_play(NoInverse(P), 1e6 * np.sin(0.5 * t), theta, rho, b_r, b_l)
    assert np.abs(errors).max() == pytest.approx(3e5, rel=1e-6)   # the right gap, rising


def test_nonsmooth_inverse_holds_its_branch_when_pi_stops():
    inv = NonsmoothInverse()
    theta, *_ = true_theta()
    _, gr, _ = inv(np.zeros(3), np.zeros(3), theta)
    np.testing.assert_array_equal(gr, 0.5)                    # before any motion: mid-gap
    inv(np.zeros(3), np.array([1.0, -1.0, 1.0]), theta)
    w, gr, gl = inv(np.zeros(3), np.zeros(3), theta)
    np.testing.assert_array_equal(gr, [1.0, 0.0, 1.0])
    np.testing.assert_array_equal(w, [3e5, -2e5, 3e5])
    inv.reset()
    _, gr, _ = inv(np.zeros(3), np.zeros(3), theta)
    np.testing.assert_array_equal(gr, 0.5)


@pytest.mark.parametrize("x", [1e300, -1e300, 1.7e308, -1.7e308, 0.0, 1e-320])
def test_g_functions_finite_and_in_unit_interval(x):
    for p in (20.0, 1e10):
        pp = np.full(3, p)
        gr, gl = g_right(np.full(3, x), pp), g_left(np.full(3, x), pp)
        assert np.all(np.isfinite(gr)) and np.all(np.isfinite(gl))
        assert np.all((0.0 <= gr) & (gr <= 1.0)) and np.all((0.0 <= gl) & (gl <= 1.0))
        np.testing.assert_allclose(gr + gl, 1.0, rtol=0, atol=1e-15)
    if abs(x) >= 1e300:
        assert g_right(np.array([x]), np.array([20.0]))[0] == (1.0 if x > 0 else 0.0)


def test_g_functions_match_eqs_10_11():
    for x in (-0.07, -0.01, 0.0, 0.003, 0.05):
        ep, em = math.exp(20.0 * x), math.exp(-20.0 * x)
        assert g_right(np.array([x]), np.array([20.0]))[0] == pytest.approx(ep / (ep + em),
                                                                             rel=1e-14)
        assert g_left(np.array([x]), np.array([20.0]))[0] == pytest.approx(em / (ep + em),
                                                                            rel=1e-13)


def test_smooth_inverse_matches_eq_12():
    theta = np.array([[1.1, 2.5e5, -2.1e5], [0.9, 3.0e5, -2.0e5], [1.0, 2.2e5, -2.3e5]])
    pi, pi_rate = np.array([1e5, -3e5, 0.0]), np.array([0.02, -0.01, 0.0])
    w, gr, gl = SmoothInverse(P)(pi, pi_rate, theta)
    for j in range(3):
        g = 0.5 * (1.0 + math.tanh(20.0 * pi_rate[j]))
        expected = (pi[j] + theta[j, 1] * g + theta[j, 2] * (1.0 - g)) / theta[j, 0]
        assert w[j] == pytest.approx(expected, rel=1e-13)
