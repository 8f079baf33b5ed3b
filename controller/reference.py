"""Readable reference of the AFFTC fast path (``afftc.AfftcController.step``).

The controller forms gain products once, evaluates the fuzzy basis from the input sums
(fuzzy.py) and G_r, G_l from one tanh; this function writes one step out in the paper's
form, eqs. (10)-(12), eqs. (24)-(40) and eqs. (55)-(56), for reading and for
tests/test_controller_reference.py, which checks that the two agree to 1e-12.
"""
from __future__ import annotations

import math

import numpy as np

from .afftc import AfftcGains
from .fuzzy import CENTRES


def afftc_step(g: AfftcGains, state: dict, t: float, h: float, vel, slope, slope_rate,
               pi_prev, t_prev):
    """One step of the smooth-inverse AFFTC: (command w, pi, new state).

    ``state`` holds lambda_hat, theta_hat (3, 3), sigma_hat, q_hat; ``pi_prev`` and
    ``t_prev`` are pi and t of the previous step (None on the first step: pi_dot = 0).
    """
    vel, slope, slope_rate = (np.asarray(x, dtype=float) for x in (vel, slope, slope_rate))
    new = {}
    for j in range(3):
        s = vel[j] + g.c_pi * g.length * slope[j]                     # s_j
        # fuzzy basis, eqs. (55)-(56): a_j = [d_z, e_z, f_z, j_t, j_zt]
        a = np.array([slope[0], slope[1], slope[2], vel[j], slope_rate[j]])
        firing = np.array([np.prod(np.exp(-(a - c)**2)) for c in CENTRES])
        eps = firing / firing.sum()
        eps_sq = float(eps @ eps)
        r = math.exp(-g.r_decay * t)
        sigma, lam, q = state["sigma_hat"][j], state["lambda_hat"][j], state["q_hat"][j]
        y = (s * sigma**2 / math.sqrt(s**2 * sigma**2 + r**2)            # eqs. (25)-(27)
             + lam * s / (4.0 * g.iota[j] * eps_sq)
             + g.mass * g.c_pi * g.length * slope_rate[j] + 2.0 * g.k[j] * vel[j])
        pi = -q * y                                                   # eq. (24)
        pi_rate = 0.0 if pi_prev is None else (pi - pi_prev[j]) / (t - t_prev)
        gr = 0.5 * (1.0 + math.tanh(g.p[j] * pi_rate))                # eq. (10)
        gl = 1.0 - gr                                                 # eq. (11)
        theta = state["theta_hat"][j]
        w = (pi + theta[1] * gr + theta[2] * gl) / theta[0]           # eq. (12)
        nu = np.array([w, -gr, -gl])
        # eqs. (28)-(30)
        d_lambda = g.z[j] * s**2 / (4.0 * g.iota[j] * eps_sq) - g.epsilon[j] * lam
        d_theta = g.delta[j] * s * nu - theta                         # eqs. (31)-(33)
        lo, hi = g.theta_min[j], g.theta_max[j]
        outward = ((theta >= hi) & (d_theta > 0)) | ((theta <= lo) & (d_theta < 0))
        d_theta[outward] = 0.0                                        # eq. (40)
        d_sigma = g.gamma_sigma[j] * s - g.gamma_sigma[j] * sigma     # eqs. (34)-(36)
        d_q = g.gamma[j] * s * y - q                                  # eqs. (37)-(39)
        new.setdefault("w", []).append(w)
        new.setdefault("pi", []).append(pi)
        new.setdefault("lambda_hat", []).append(lam + h * d_lambda)
        new.setdefault("theta_hat", []).append(np.clip(theta + h * d_theta, lo, hi))
        new.setdefault("sigma_hat", []).append(sigma + h * d_sigma)
        new.setdefault("q_hat", []).append(q + h * d_q)
    w, pi = np.array(new.pop("w")), np.array(new.pop("pi"))
    return w, pi, {key: np.array(value) for key, value in new.items()}
