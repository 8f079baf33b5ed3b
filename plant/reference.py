"""Readable reference versions of the fast paths of plant/riser.py, one per fast path.

``RiserModel`` evaluates these quantities with preallocated buffers and in-place ufuncs
(``riser.Workspace``); the functions here compute the same ones from the state in the
plain notation of plant/README.md, allocating as they go. They are for reading and for the
tests (tests/test_plant_reference.py checks that each fast path equals its reference), not
for the hot loop.

Grid: nodes z_i = i dz, i = 0..N, dz = L / N; segment k = 1..N joins nodes k-1 and k.
``q`` and ``v`` have shape (3, N+1), rows d, e, f, column 0 the pinned seabed node.
"""
from __future__ import annotations

import math

import numpy as np

from .parameters import RiserParameters

#: Vessel disturbance gains of Assumption 2 (paper section IV): 1e4 for d, e and 1e3 for f.
GAMMA_GAIN = np.array([1e4, 1e4, 1e3])


def lumped_masses(p: RiserParameters) -> np.ndarray:
    """M_i: rho dz inside, rho dz / 2 + m at the vessel (node 0 pinned, its mass unused)."""
    n = int(p.n_segments)
    dz = p.L / n
    mass = np.full(n + 1, p.rho * dz)
    mass[n] = 0.5 * p.rho * dz + p.m
    return mass


def _slopes_and_curvature(p: RiserParameters, q: np.ndarray):
    n = q.shape[1] - 1
    dz = p.L / n
    slope = np.diff(q, axis=1) / dz                      # d'_k, e'_k, f'_k, k = 1..N
    strain = slope[2] + 0.5 * (slope[0]**2 + slope[1]**2)           # eps_k
    kappa = np.zeros((2, n + 1))                         # kappa_0 = kappa_N = 0, eq. (7)
    kappa[:, 1:n] = (q[:2, 2:] - 2.0 * q[:2, 1:n] + q[:2, :n - 1]) / dz**2
    return dz, slope, strain, kappa


def _nodal(segment_force: np.ndarray) -> np.ndarray:
    """Nodal force S_{i+1} - S_i at nodes i = 1..N (S_{N+1} = 0: the vessel end), 0 at
    the pinned node 0; ``segment_force`` holds S_k, k = 1..N, in columns 0..N-1."""
    rows, n = segment_force.shape
    s = np.zeros((rows, n + 2))                          # S_0 .. S_{N+1}, the ends 0
    s[:, 1:n + 1] = segment_force
    force = s[:, 1:] - s[:, :-1]                         # S_{i+1} - S_i, i = 0..N
    force[:, 0] = 0.0
    return force


def conservative_force(p: RiserParameters, q: np.ndarray) -> np.ndarray:
    """-dV/dq (N), shape (3, N+1): eqs. (1)-(3) inside, the stiffness terms of
    eqs. (4)-(6) at the tip, bending with the boundary conditions of eq. (7).

    Segment forces S_k = (EA eps_k + T) d'_k - Q_k (d, e) and EA eps_k (f), the shear
    Q_k = EI (kappa_k - kappa_{k-1}) / dz; the nodal force is S_{k+1} - S_k.
    """
    dz, slope, strain, kappa = _slopes_and_curvature(p, q)
    shear = p.EI * np.diff(kappa, axis=1) / dz           # Q_k, k = 1..N
    segment = np.empty_like(slope)
    segment[:2] = (p.EA * strain + p.T) * slope[:2] - shear
    segment[2] = p.EA * strain
    return _nodal(segment)


def remainder_force(p: RiserParameters, q: np.ndarray) -> np.ndarray:
    """The nonlinear remainder of the IMEX split, -dV/dq - (-K q) (N), shape (3, N+1):
    segment forces EA eps_k d'_k (d, e) and EA (d'_k^2 + e'_k^2) / 2 (f), i.e. those of
    ``conservative_force`` less their linear parts T d'_k - Q_k and EA f'_k."""
    _, slope, strain, _ = _slopes_and_curvature(p, q)
    segment = np.empty_like(slope)
    segment[:2] = p.EA * strain * slope[:2]
    segment[2] = 0.5 * p.EA * (slope[0]**2 + slope[1]**2)
    return _nodal(segment)


def tip_loads(p: RiserParameters, q: np.ndarray, v: np.ndarray,
              t: float) -> tuple[np.ndarray, np.ndarray]:
    """(Gamma, Theta) at the tip (N), each (3,) over d, e, f (paper eqs. (4)-(6)).

    Gamma_j = vessel_disturbance (j + j_t + sin 0.5t) gain_j, gains 1e4, 1e4, 1e3
    (Assumption 2); Theta (paper section IV), mu = model_uncertainty:
    Theta_d = mu (T d_z + EA d_z f_z + EA d_z e_z^2 - EI d_zzz), Theta_e with d and e
    swapped, Theta_f = mu EA (f_z + d_z^2 + e_z^2); slopes of the tip segment N,
    d_zzz = (kappa_N - kappa_{N-1}) / dz with kappa_N = 0.
    """
    dz, slope, _, kappa = _slopes_and_curvature(p, q)
    gamma = p.vessel_disturbance * GAMMA_GAIN * (q[:, -1] + v[:, -1] + math.sin(0.5 * t))
    dz_, ez, fz = slope[:, -1]
    d3 = (kappa[:, -1] - kappa[:, -2]) / dz              # d_zzz, e_zzz at z = L
    mu = p.model_uncertainty
    theta = np.array([
        mu * (p.T * dz_ + p.EA * dz_ * fz + p.EA * dz_ * ez**2 - p.EI * d3[0]),
        mu * (p.T * ez + p.EA * ez * fz + p.EA * ez * dz_**2 - p.EI * d3[1]),
        mu * p.EA * (fz + dz_**2 + ez**2),
    ])
    return gamma, theta


def current_load(p: RiserParameters, v: np.ndarray, t: float) -> np.ndarray:
    """The Morison current load Phi lumped at the nodes (N), shape (2, N+1), rows d, e:
    Phi = current_load rho_w C_D D |w| w / 2 per metre times the tributary length (dz
    inside, dz / 2 at the tip), w = U(z, t) (cos psi, sin psi) - a (d_t, e_t),
    U = U_b + (U_s - U_b) z / L + U_osc sin(2 pi t / T_osc), a = drag_relative_velocity.
    Zero where the load is switched off (current_load = 0 or C_D = 0)."""
    n = v.shape[1] - 1
    dz = p.L / n
    z = np.linspace(0.0, p.L, n + 1)
    speed = p.current_speed_seabed + (p.current_speed_surface - p.current_speed_seabed) * z / p.L \
        + p.current_oscillation * math.sin(2.0 * math.pi * t / p.current_period)
    heading = np.array([math.cos(p.current_heading), math.sin(p.current_heading)])
    w = heading[:, None] * speed - p.drag_relative_velocity * v[:2]
    tributary = np.full(n + 1, dz)
    tributary[n] = 0.5 * dz
    per_metre = 0.5 * p.current_load * p.water_density * p.drag_coefficient \
        * p.outer_diameter * np.hypot(w[0], w[1]) * w
    load = per_metre * tributary
    load[:, 0] = 0.0
    return load


def linear_flow(p: RiserParameters, q: np.ndarray, v: np.ndarray, dt: float,
                stiffness: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The implicit midpoint rule over dt for M q'' = -K q (the linear part of the IMEX
    step), with the dense (3(N+1))^2 stiffness K: (M + dt^2/4 K) q_mid = M (q + dt/2 v),
    q_new = 2 q_mid - q, v_new = 4 (q_mid - q) / dt - v; node 0 stays 0."""
    mass = np.tile(lumped_masses(p), 3)
    free = np.ones_like(mass, dtype=bool)
    free[::q.shape[1]] = False                           # node 0 of each direction
    a = np.diag(mass) + 0.25 * dt * dt * stiffness
    q_mid = np.zeros_like(mass)
    rhs = mass * (q.ravel() + 0.5 * dt * v.ravel())
    q_mid[free] = np.linalg.solve(a[np.ix_(free, free)], rhs[free])
    q_new = 2.0 * q_mid - q.ravel()
    v_new = 4.0 * (q_mid - q.ravel()) / dt - v.ravel()
    return q_new.reshape(q.shape), v_new.reshape(v.shape)


def verlet_step(p: RiserParameters, q: np.ndarray, v: np.ndarray, t: float, u,
                dt: float) -> tuple[np.ndarray, np.ndarray]:
    """One internal step of the explicit integrator (velocity Verlet), tip force u held.

    a(q, t) = (conservative force + Phi(v = 0 if a = 0) + at the tip u + Gamma without
    its j_t term + Theta) / M;  c = vessel_disturbance gain_j (Gamma's j_t coefficient),
    Phi_v the drag when it depends on the velocity (drag_relative_velocity != 0):

        v_half = v + dt/2 (a(q, t) + Phi_v(v) / M + c v_tip / m_tip)
        q_new  = q + dt v_half
        v'     = v_half + dt/2 a(q_new, t + dt)
        v_pred = v' + dt/2 Phi_v(v_half) / M          (predictor)
        v_new  = v' + dt/2 Phi_v(v_pred) / M          (corrector)
        v_new_tip <- v_new_tip / (1 - dt/2 c / m_tip)  (Gamma's j_t term, implicit)
    """
    mass = lumped_masses(p)
    inv_mass = np.zeros_like(mass)
    inv_mass[1:] = 1.0 / mass[1:]
    relative = p.drag_relative_velocity != 0.0
    c = p.vessel_disturbance * GAMMA_GAIN
    zero = np.zeros_like(v)

    def position_acc(qq, tt):
        force = conservative_force(p, qq)
        gamma, theta = tip_loads(p, qq, zero, tt)        # Gamma without its j_t term
        force[:, -1] += np.asarray(u, dtype=float) + gamma + theta
        if not relative:
            force[:2] += current_load(p, zero, tt)
        return force * inv_mass

    def drag_acc(vv, tt):
        acc = np.zeros_like(vv)
        if relative:
            acc[:2] = current_load(p, vv, tt) * inv_mass
        return acc

    v_half = v + 0.5 * dt * (position_acc(q, t) + drag_acc(v, t))
    v_half[:, -1] += 0.5 * dt * c * v[:, -1] * inv_mass[-1]
    q_new = q + dt * v_half
    v_prime = v_half + 0.5 * dt * position_acc(q_new, t + dt)
    v_pred = v_prime + 0.5 * dt * drag_acc(v_half, t + dt)
    v_new = v_prime + 0.5 * dt * drag_acc(v_pred, t + dt)
    v_new[:, -1] /= 1.0 - 0.5 * dt * c * inv_mass[-1]
    return q_new, v_new
