"""The riser-vessel plant: a lumped-mass finite-difference model of paper eqs. (1)-(7).

The conservative forces are the exact gradient of a discrete energy (paper eq. (42) plus the vessel), so
the free system conserves that energy up to the integrator's bounded O(dt^2) error; the
vessel disturbance Gamma, the model uncertainty Theta, the ocean-current load Phi and the
control force act at the tip (Phi along the riser) as explicit non-conservative forces.
Two time integrators (parameter ``integrator``), both with as many equal internal steps
per communication step as they need:

- explicit velocity Verlet, the step from the stability limit of the grid (wave speeds);
- IMEX: the linear stiffness (tension, axial stiffness, bending) by the implicit midpoint
  rule, unconditionally stable and exactly energy-conserving for that part, with the
  small nonlinear remainder and the tip forces as explicit kicks around it; the step
  from accuracy (``implicit_step``) and from the stability of the explicit remainder,
  which is about 1/sqrt(strain + slope) times the wave-speed limit.

See plant/README.md.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.linalg import lapack

from .parameters import IMEX, ParameterError, RiserParameters

DIRECTIONS: tuple[str, ...] = ("d", "e", "f")

#: Number of fixed profile stations z_k = k L / (N_STATIONS - 1), independent of the grid.
N_STATIONS = 11

#: Vessel disturbance gains of Assumption 2 (paper section IV): 1e4 for d, e and 1e3 for f.
_GAMMA_GAIN = np.array([1e4, 1e4, 1e3])


def _output_table() -> tuple[tuple[str, ...], tuple[str, ...]]:
    names: list[str] = []
    units: list[str] = []
    for field, unit in (("tip", "m"), ("tip_vel", "m/s"), ("tip_slope", "rad"),
                        ("tip_slope_rate", "rad/s"), ("max_offset", "m")):
        names += [f"{field}_{j}" for j in DIRECTIONS]
        units += [unit] * 3
    names.append("energy")
    units.append("J")
    for j in DIRECTIONS:
        names += [f"station_{j}[{k}]" for k in range(N_STATIONS)]
        units += ["m"] * N_STATIONS
    return tuple(names), tuple(units)


#: FMI names of the entries of ``RiserModel.outputs()``, in order (49 entries).
#: OUTPUT_UNITS holds their units. tip_slope_f is the axial strain f_z (dimensionless),
#: listed as rad like the transverse slopes.
OUTPUT_NAMES, OUTPUT_UNITS = _output_table()
N_OUTPUTS = len(OUTPUT_NAMES)


class DivergenceError(FloatingPointError):
    """The plant state became non-finite; ``time`` is the internal time it was detected."""

    def __init__(self, time: float, detail: str = "") -> None:
        self.time = time
        msg = f"riser state became non-finite at t = {time:.6g} s"
        super().__init__(msg + (f" ({detail})" if detail else ""))


class RiserModel:
    """State, step and outputs of the riser-vessel plant.

    ``q`` and ``v`` (read-only views, shape (3, N+1), rows d, e, f) are the nodal
    deflections and velocities; column 0 is the pinned seabed node and stays 0. Change the
    state only with ``reset`` or ``set_state``: the position-dependent forces are cached.
    """

    STATIONS = N_STATIONS

    def __init__(self, params: RiserParameters) -> None:
        params.validate()
        self.params = p = params
        n = self._n = int(p.n_segments)
        self._dz = dz = p.L / n
        self.z = np.linspace(0.0, p.L, n + 1)

        # lumped masses: rho dz inside, rho dz / 2 + m at the vessel; node 0 is pinned
        mass = np.full(n + 1, p.rho * dz)
        mass[n] = 0.5 * p.rho * dz + p.m
        self._mass = mass
        self._mass3 = np.tile(mass, 3)
        self._inv_mass = np.zeros(n + 1)
        self._inv_mass[1:] = 1.0 / mass[1:]

        self._imex = p.integrator == IMEX
        if self._imex:
            # the state-dependent limit of the explicit remainder is applied in step()
            self.dt_internal = min(p.implicit_step,
                                   p.stability_safety * self._imex_static_limit())
        else:
            self.dt_internal = p.stability_safety * self._stability_limit()
        #: internal step of the last communication step (s)
        self.dt_last = self.dt_internal

        # ocean current (Morison drag): mean profile times heading, lumped at the nodes
        drag_on = p.current_load != 0.0 and p.drag_coefficient != 0.0
        # relative-velocity drag is evaluated in each kick, current-only drag (a function
        # of z and t alone) with the position forces
        self._drag_kick = drag_on and p.drag_relative_velocity != 0.0
        self._drag_static = drag_on and not self._drag_kick
        self._relative = p.drag_relative_velocity
        heading = np.array([math.cos(p.current_heading), math.sin(p.current_heading)])
        self._heading = heading.tolist()
        mean = p.current_speed_seabed \
            + (p.current_speed_surface - p.current_speed_seabed) * self.z / p.L
        self._current_mean = heading[:, None] * mean                     # (2, N+1), m/s
        tributary = np.full(n + 1, dz)
        tributary[n] = 0.5 * dz
        self._drag_acc = (0.5 * p.current_load * p.water_density * p.drag_coefficient
                          * p.outer_diameter) * tributary * self._inv_mass  # 1/m

        # tip disturbance Gamma (Assumption 2) and uncertainty factor of Theta
        self._gamma_gain = p.vessel_disturbance * _GAMMA_GAIN
        self._gamma_list = self._gamma_gain.tolist()
        self._u = [0.0, 0.0, 0.0]               # tip force held over the current step
        self._gamma_on = p.vessel_disturbance != 0.0

        # linear output map: columns tip, tip slope, stations z_k = k L / 10
        out_map = np.zeros((n + 1, 2 + N_STATIONS))
        out_map[n, 0] = 1.0
        out_map[n, 1], out_map[n - 1, 1] = 1.0 / dz, -1.0 / dz
        z_st = np.linspace(0.0, p.L, N_STATIONS)
        i0 = np.minimum((z_st / dz).astype(int), n - 1)
        w = (z_st - self.z[i0]) / dz
        out_map[i0, 2 + np.arange(N_STATIONS)] = 1.0 - w
        out_map[i0 + 1, 2 + np.arange(N_STATIONS)] += w
        self._out_map = out_map
        self._build_workspace()

        self.t = 0.0
        self.reset(0.0)

    def _stability_limit(self) -> float:
        """2 / omega_max, omega_max^2 a Gershgorin bound of M^-1 K (linearised stiffness),
        and 2 / (damping rate) of the explicit relative-velocity drag, |w| taken as twice
        the peak current."""
        p, dz = self.params, self._dz
        omega2_axial = 4.0 * p.EA / (p.rho * dz**2)
        omega2_transverse = 4.0 * p.T / (p.rho * dz**2) + 16.0 * p.EI / (p.rho * dz**4)
        return min(2.0 / math.sqrt(max(omega2_axial, omega2_transverse)), self._drag_limit())

    def _drag_limit(self) -> float:
        """2 / (damping rate) of the explicit relative-velocity drag, |w| taken as twice the
        peak current; infinite without it."""
        p = self.params
        u_peak = max(abs(p.current_speed_surface), abs(p.current_speed_seabed)) \
            + abs(p.current_oscillation)
        rate = abs(p.current_load * p.drag_relative_velocity) * p.water_density \
            * p.drag_coefficient * p.outer_diameter * 2.0 * u_peak / p.rho
        return 2.0 / rate if rate > 0.0 else math.inf

    def _imex_static_limit(self) -> float:
        """Stability limit of the explicit tip and drag forces of the IMEX integrator:
        2 / omega of the tip stiffness of Theta and of Gamma's position term on the tip
        mass, and the drag limit of ``_stability_limit``. The state-dependent limit of
        the nonlinear remainder is ``_remainder_limit``."""
        p, dz = self.params, self._dz
        k_tip = abs(p.model_uncertainty) * ((p.T + 2.0 * p.EA) / dz + p.EI / dz**3) \
            + abs(p.vessel_disturbance) * float(_GAMMA_GAIN.max())
        limit = math.inf
        if k_tip > 0.0:
            limit = 2.0 / math.sqrt(k_tip / self._mass[self._n])
        return min(limit, self._drag_limit())

    def _remainder_limit(self) -> float:
        """2 / omega_max of the explicit nonlinear remainder at the current state.

        Per segment the Hessian of EA/2 (f' g + g^2/4), g = d'^2 + e'^2, in the slopes
        (d', e', f') is EA [[eps + d'^2, d'e', d'], [d'e', eps + e'^2, e'], [d', e', 0]];
        its rows sum to at most EA (|eps| + 1.5 g + |d'| + |e'|) <= EA (|eps| + 1.5 g
        + sqrt(2 g)) =: H, and the nodal Gershgorin bound is omega^2 <= 4 H / (rho dz^2),
        so the limit is dz sqrt(rho / H). Maxima are taken separately (an upper bound).
        """
        p, dz = self.params, self._dz
        tau = self._tau
        g = float(self._dl_g.max()) / dz**2                  # max of d'^2 + e'^2
        h = max(float(tau.max()), -float(tau.min())) + p.EA * (1.5 * g + math.sqrt(2.0 * g))
        return dz * math.sqrt(p.rho / h) if h > 0.0 else math.inf

    def _build_workspace(self) -> None:
        """Preallocated buffers and views for the fast path.

        Every hot operation is one ufunc on a contiguous 1-D array: per-direction rows of
        length N+1 are laid end to end, so a shift by one along the riser is a shift by one
        in memory. Column N of a segment quantity (segment k sits in column k-1) is padding,
        kept at 0 by a mask where it matters.
        """
        p, n, dz = self.params, self._n, self._dz
        m = n + 1
        self._x = np.zeros((6, m))              # state: rows d, e, f, d_t, e_t, f_t
        self._q, self._v = self._x[:3], self._x[3:]
        self._q_tip, self._v_tip = self._q[:, n], self._v[:, n]
        qf = self._x.ravel()[:3 * m]
        self._qf, self._vf = qf, self._x.ravel()[3 * m:]
        self._q_hi, self._q_lo = qf[1:], qf[:-1]
        self._v_de = self._x.ravel()[3 * m:5 * m]
        # per segment: rows delta_d, delta_e, delta_f (q_k - q_{k-1}), delta_d^2 + delta_e^2
        self._dl = np.zeros((4, m))
        dlf = self._dl.ravel()
        self._dl_q = dlf[:3 * m - 1]
        self._dl_de = dlf[:2 * m]
        self._dl_de_hi, self._dl_de_lo = dlf[1:2 * m], dlf[:2 * m - 1]
        self._dl_tip = self._dl[:3, n - 1]
        self._sq = np.zeros(2 * m)
        self._sq_d, self._sq_e = self._sq[:m], self._sq[m:]
        self._dl_g = self._dl[3]
        self._dl_g_in = self._dl[3, :n]
        self._sq_d_in, self._sq_e_in = self._sq[:n], self._sq[m:m + n]
        self._coef_f = np.array([0.0, 0.0, p.EA / dz, 0.5 * p.EA / dz**2])
        # segment forces S_k (d, e rows times dz), column N = 0
        self._seg = np.zeros((3, m))
        segf = self._seg.ravel()
        self._seg_de, self._seg_f = segf[:2 * m], self._seg[2]
        self._seg_rows_de = self._seg[:2]
        self._seg_hi, self._seg_lo = segf[1:], segf[:-1]
        self._seg_f_in = self._seg[2, :n]
        # EA eps_k: the f-row segment force of the explicit scheme; the IMEX remainder
        # puts only its nonlinear part in that row, so it keeps EA eps apart
        self._tau = np.zeros(m) if self._imex else self._seg_f
        self._coef_nl = 0.5 * p.EA / dz**2
        self._mid = np.zeros(3 * m)
        self._factors: dict[float, tuple] = {}
        self._ten = np.zeros(m)
        self._ten_in = self._ten[:n]
        # EI kappa_i at nodes i = 0..N of d and e (0 at both ends, eq. (7)) and dz * shear
        self._kap = np.zeros(2 * m)
        self._kap_to = self._kap[1:]
        self._kap_hi, self._kap_lo = self._kap[1:], self._kap[:-1]
        self._kap_mask = np.full((2, m), p.EI / dz**2)
        self._kap_mask[:, [0, n]] = 0.0
        self._kap_mask = self._kap_mask.ravel()
        self._kap_tip = self._kap.reshape(2, m)[:, n - 1]
        self._shear = np.zeros(2 * m)
        self._shear_to = self._shear[:-1]
        self._acc = np.zeros((3, m))            # dt/2 times position/time accelerations
        self._accf = self._acc.ravel()
        self._acc_to = self._accf[1:]
        self._acc_de = self._accf[:2 * m]
        self._acc_tip = self._acc[:, n]
        self._buf = np.zeros(3 * m)
        self._w = np.zeros((2, m))
        self._wf = self._w.ravel()
        self._wrel = np.zeros(2 * m)
        self._v_pred = np.zeros(2 * m)
        self._w_osc = np.zeros((2, 1))
        self._speed = np.zeros(m)
        self._tip3 = np.zeros(3)
        self._vtip3 = np.zeros(3)
        ncol = 2 + N_STATIONS
        self._outbuf = np.zeros(6 * ncol + 4)
        self._out_lin = self._outbuf[:6 * ncol].reshape(6, ncol)
        self._out_max = self._outbuf[6 * ncol:6 * ncol + 3]
        src = [j * ncol for j in range(3)] + [(3 + j) * ncol for j in range(3)] \
            + [j * ncol + 1 for j in range(3)] + [(3 + j) * ncol + 1 for j in range(3)] \
            + [6 * ncol + j for j in range(3)] + [6 * ncol + 3] \
            + [j * ncol + 2 + k for j in range(3) for k in range(N_STATIONS)]
        self._out_src = np.array(src)
        self._set_half_dt(0.5 * self.dt_internal)

    def _set_half_dt(self, half_dt: float) -> None:
        """Fold dt/2 and 1/M (and 1/dz for the d, e rows) into the acceleration scales;
        for IMEX also pick (or make) the factorisation for dt."""
        self._half_dt = half_dt
        if self._imex:
            self._factor = self._factorisation(2.0 * half_dt)
        scale = np.empty((3, self._n + 1))
        scale[:] = half_dt * self._inv_mass
        scale[:2] /= self._dz
        self._acc_scale = scale.ravel()
        self._acc_scale_tip = half_dt * self._inv_mass[self._n]
        self._gamma_v = self._acc_scale_tip * self._gamma_gain
        self._gamma_implicit = 1.0 / (1.0 - self._gamma_v)
        self._drag_half = half_dt * self._drag_acc

    # ------------------------------------------------------------------ IMEX parts
    def linear_stiffness(self) -> tuple[np.ndarray, np.ndarray]:
        """Bands of the linear stiffness K (N/m) of one direction block, nodes 0..N:
        (transverse d and e, shape (3, N+1), axial f, shape (2, N+1)); row k holds the
        k-th super-diagonal, left-aligned (row 0 the diagonal).

        K is the Hessian of the quadratic part of the discrete energy,
        sum_k dz [EA/2 f'_k^2 + T/2 (d'_k^2 + e'_k^2)] + sum_i dz EI/2 kappa_i^2, so -K q is
        the conservative force with eps replaced by f' and EA eps + T by T. The rows and
        columns of the pinned node 0 are zero.
        """
        from scipy import sparse

        p, n, dz = self.params, self._n, self._dz
        m = n + 1
        one = np.ones(n)
        diff = sparse.diags([-one, one], [0, 1], shape=(n, m))          # segments
        curv = sparse.diags([one[1:], -2.0 * one[1:], one[1:]], [0, 1, 2],
                            shape=(n - 1, m))                            # nodes 1..N-1
        free = sparse.diags(np.r_[0.0, np.ones(n)])                      # node 0 pinned
        lap = free @ (diff.T @ diff) @ free
        bend = free @ (curv.T @ curv) @ free
        transverse = (p.T / dz) * lap + (p.EI / dz**3) * bend
        axial = (p.EA / dz) * lap
        bands_t = np.zeros((3, m))
        bands_a = np.zeros((2, m))
        for k in range(3):
            bands_t[k, :m - k] = transverse.diagonal(k)
        for k in range(2):
            bands_a[k, :m - k] = axial.diagonal(k)
        return bands_t, bands_a

    def _factorisation(self, dt: float) -> tuple:
        """Cholesky factors of A = M + dt^2/4 K (banded: d and e share one, f is
        tridiagonal), node 0 an identity row; cached per dt."""
        found = self._factors.get(dt)
        if found is not None:
            return found
        if len(self._factors) >= 8:
            self._factors.clear()
        n = self._n
        transverse, axial = self.linear_stiffness()
        c = 0.25 * dt * dt
        mass = self._mass.copy()
        mass[0] = 1.0                               # node 0: the identity row, x_0 = 0
        ab = np.zeros((3, n + 1))                   # LAPACK upper band storage, kd = 2
        ab[2] = mass + c * transverse[0]
        ab[1, 1:] = c * transverse[1, :n]
        ab[0, 2:] = c * transverse[2, :n - 1]
        fac_de, info = lapack.dpbtrf(ab)
        if info != 0:
            raise FloatingPointError(f"IMEX factorisation failed (dpbtrf info {info})")
        fac_d, fac_e, info = lapack.dpttrf(mass + c * axial[0], c * axial[1, :n])
        if info != 0:
            raise FloatingPointError(f"IMEX factorisation failed (dpttrf info {info})")
        found = self._factors[dt] = (fac_de, fac_d, fac_e)
        return found

    def _remainder(self) -> np.ndarray:
        """The nonlinear remainder of the conservative force, -dV/dq - (-K q), d and e
        rows times dz, into and returned as ``self._acc`` (unscaled); also leaves EA eps
        in ``self._tau`` and EI kappa in ``self._kap`` (energy, Theta).

        With eps = f' + g/2, g = d'^2 + e'^2, the segment forces less their linear parts
        are EA eps d' (d, e) and EA g / 2 (f); bending is linear and entirely implicit.
        """
        np.subtract(self._q_hi, self._q_lo, out=self._dl_q)           # q_k - q_{k-1}
        np.multiply(self._dl_de, self._dl_de, out=self._sq)
        np.add(self._sq_d_in, self._sq_e_in, out=self._dl_g_in)
        np.dot(self._coef_f, self._dl, out=self._tau)                  # EA eps_k
        np.multiply(self._dl[:2], self._tau, out=self._seg_rows_de)    # dz EA eps d'
        np.multiply(self._dl_g, self._coef_nl, out=self._seg_f)        # EA g / 2
        np.subtract(self._dl_de_hi, self._dl_de_lo, out=self._kap_to)
        np.multiply(self._kap, self._kap_mask, out=self._kap)         # EI kappa_i
        np.subtract(self._seg_hi, self._seg_lo, out=self._acc_to)
        return self._acc

    def _linear_flow(self) -> None:
        """The implicit midpoint rule over dt for M q'' = -K q (node 0 stays 0):
        A q_mid = M (q + dt/2 v), A = M + dt^2/4 K; q <- 2 q_mid - q,
        v <- 4 (q_mid - q) / dt - v. Exactly conserves v.M v / 2 + q.K q / 2."""
        qf, vf, mid, buf = self._qf, self._vf, self._mid, self._buf
        fac_de, fac_d, fac_e = self._factor
        np.multiply(vf, self._half_dt, out=mid)
        np.add(mid, qf, out=mid)
        np.multiply(mid, self._mass3, out=mid)
        rows = mid.reshape(3, -1)
        lapack.dpbtrs(fac_de, rows[:2].T, overwrite_b=1)          # in place: q_mid
        lapack.dpttrs(fac_d, fac_e, rows[2], overwrite_b=1)
        np.subtract(mid, qf, out=mid)                              # q_mid - q
        np.multiply(mid, 2.0 / self._half_dt, out=buf)
        np.subtract(buf, vf, out=vf)
        np.multiply(mid, 2.0, out=mid)
        np.add(qf, mid, out=qf)

    # ------------------------------------------------------------------ state
    @property
    def n_segments(self) -> int:
        return self._n

    @property
    def q(self) -> np.ndarray:
        view = self._q.view()
        view.flags.writeable = False
        return view

    @property
    def v(self) -> np.ndarray:
        view = self._v.view()
        view.flags.writeable = False
        return view

    def reset(self, t0: float = 0.0) -> None:
        """Initial state of paper section IV: d = e = f = offset z/L, velocities 0, t = t0."""
        t0 = float(t0)
        if not math.isfinite(t0):
            raise ValueError(f"reset time t0 = {t0!r}: must be finite")
        self._q[:] = self.params.initial_tip_offset * self.z / self.params.L
        self._v[:] = 0.0
        self._u = [0.0, 0.0, 0.0]
        self.t = t0
        self._position_acc()

    def set_state(self, q: np.ndarray | None = None, v: np.ndarray | None = None,
                  t: float | None = None) -> None:
        """Replace deflections, velocities and/or time; the seabed node must stay at 0."""
        new = {}
        for name, value in (("q", q), ("v", v)):
            if value is None:
                continue
            arr = np.asarray(value, dtype=float)
            if arr.shape != self._q.shape:
                raise ValueError(f"state {name}: shape {arr.shape}, expected {self._q.shape}")
            if not np.isfinite(arr).all():
                raise ValueError(f"state {name}: must be finite")
            if np.any(arr[:, 0] != 0.0):
                raise ValueError(f"state {name}: the seabed node (column 0) must be 0")
            new[name] = arr
        if t is not None and not math.isfinite(float(t)):
            raise ValueError(f"state t = {t!r}: must be finite")
        if "q" in new:
            self._q[:] = new["q"]
        if "v" in new:
            self._v[:] = new["v"]
        if t is not None:
            self.t = float(t)
        self._position_acc()

    # ------------------------------------------------------------------ forces
    def _conservative(self) -> np.ndarray:
        """Nodal force -dV/dq of the discrete energy (``potential_energy``), d and e rows
        times dz, into and returned as ``self._acc`` (unscaled).

        Segment forces S_k = (EA eps_k + T) d'_k for d, e and EA eps_k for f, eps_k =
        f'_k + (d'_k^2 + e'_k^2) / 2; the nodal force S_{i+1} - S_i is eqs. (1)-(3) inside
        and -(EA eps + T) d_z, -EA eps at the tip, eqs. (4)-(6). Bending enters as the shear
        Q_k = EI (kappa_k - kappa_{k-1}) / dz subtracted from S_k, kappa_0 = kappa_N = 0
        (eq. (7)): -EI d_zzzz inside, +EI d_zzz at the tip.
        """
        np.subtract(self._q_hi, self._q_lo, out=self._dl_q)           # q_k - q_{k-1}
        np.multiply(self._dl_de, self._dl_de, out=self._sq)
        np.add(self._sq_d_in, self._sq_e_in, out=self._dl_g_in)
        np.dot(self._coef_f, self._dl, out=self._seg_f)                # EA eps_k
        np.add(self._seg_f_in, self.params.T, out=self._ten_in)
        np.multiply(self._dl[:2], self._ten, out=self._seg_rows_de)    # dz (EA eps + T) d'
        np.subtract(self._dl_de_hi, self._dl_de_lo, out=self._kap_to)
        np.multiply(self._kap, self._kap_mask, out=self._kap)         # EI kappa_i
        np.subtract(self._kap_hi, self._kap_lo, out=self._shear_to)   # dz Q_k
        np.subtract(self._seg_de, self._shear, out=self._seg_de)
        np.subtract(self._seg_hi, self._seg_lo, out=self._acc_to)
        return self._acc

    def _position_acc(self) -> None:
        """dt/2 times the accelerations that depend on (q, t) only, into ``self._acc``: the
        conservative forces and, at the tip, the control force u (held over the step),
        Theta and the position/time part of Gamma."""
        if self._imex:
            self._remainder()
        else:
            self._conservative()
        np.multiply(self._accf, self._acc_scale, out=self._accf)
        tip = self._tip_force()
        c = self._acc_scale_tip
        tip3 = self._tip3
        tip3[0], tip3[1], tip3[2] = c * tip[0], c * tip[1], c * tip[2]
        np.add(self._acc_tip, tip3, out=self._acc_tip)
        if self._drag_static:
            self._drag(self.t, None)
            np.add(self._acc_de, self._wf, out=self._acc_de)

    def _tip_force(self) -> list[float]:
        """u + Gamma (without its velocity part) + Theta at the tip, N, as a list d, e, f.

        Gamma_j = (j + j_t + sin 0.5t) * gain_j, gains 1e4, 1e4, 1e3 (Assumption 2, paper
        section IV), scaled by vessel_disturbance; the j_t part is applied in the kicks.
        Theta (paper section IV) with model_uncertainty in place of the paper's 0.1:
        Theta_d = mu (T d_z + EA d_z f_z + EA d_z e_z^2 - EI d_zzz), Theta_e with d and e
        swapped, Theta_f = mu EA (f_z + d_z^2 + e_z^2).
        """
        force = list(self._u)
        if self._gamma_on:
            s = math.sin(0.5 * self.t)
            for j, (gain, x) in enumerate(zip(self._gamma_list, self._q_tip.tolist())):
                force[j] += gain * (x + s)
        mu = self.params.model_uncertainty
        if mu != 0.0:
            p, inv_dz = self.params, 1.0 / self._dz
            sd, se, sf = (x * inv_dz for x in self._dl_tip.tolist())
            # EI d_zzz at the tip = EI (0 - kappa_{N-1}) / dz
            ei_d3d, ei_d3e = (-x * inv_dz for x in self._kap_tip.tolist())
            stretch = p.T + p.EA * sf
            force[0] += mu * (sd * (stretch + p.EA * se * se) - ei_d3d)
            force[1] += mu * (se * (stretch + p.EA * sd * sd) - ei_d3e)
            force[2] += mu * p.EA * (sf + sd * sd + se * se)
        return force

    def _kick(self, t: float) -> None:
        """First half kick, v_n -> v_{n+1/2}: the cached position part, plus Gamma's
        velocity part at the tip and the relative-velocity drag, explicit in v_n."""
        if self._gamma_on:
            np.multiply(self._v_tip, self._gamma_v, out=self._vtip3)
        if self._drag_kick:
            self._drag(t, self._v_de)
            np.add(self._v_de, self._wf, out=self._v_de)
        np.add(self._vf, self._accf, out=self._vf)
        if self._gamma_on:
            np.add(self._v_tip, self._vtip3, out=self._v_tip)

    def _kick_implicit(self, t: float) -> None:
        """Second half kick, v_{n+1/2} -> v_{n+1}, implicit in the velocity-dependent forces
        so that the pair of kicks is second order and time-symmetric: Gamma's linear
        velocity term exactly, the drag by one predictor-corrector pass."""
        if self._drag_kick:
            self._drag(t, self._v_de)                         # drag at v_{n+1/2}
            np.add(self._vf, self._accf, out=self._vf)
            np.add(self._v_de, self._wf, out=self._v_pred)    # predicted v_{n+1}
            self._drag(t, self._v_pred)                       # drag at predicted v_{n+1}
            np.add(self._v_de, self._wf, out=self._v_de)
        else:
            np.add(self._vf, self._accf, out=self._vf)
        if self._gamma_on:
            np.multiply(self._v_tip, self._gamma_implicit, out=self._v_tip)

    def _drag(self, t: float, v_de: np.ndarray | None) -> None:
        """dt/2 times the current load per node mass into ``self._w`` (rows d, e):
        Phi = rho_w C_D D |w| w / 2 per metre, w = U(z, t) (cos psi, sin psi) - a (d_t, e_t),
        U = U_b + (U_s - U_b) z / L + U_osc sin(2 pi t / T_osc), a = drag_relative_velocity,
        lumped with each node's tributary length."""
        p, w, speed = self.params, self._w, self._speed
        osc = p.current_oscillation * math.sin(2.0 * math.pi * t / p.current_period)
        w_osc = self._w_osc
        w_osc[0, 0], w_osc[1, 0] = osc * self._heading[0], osc * self._heading[1]
        np.add(self._current_mean, w_osc, out=w)
        if v_de is not None:
            if self._relative != 1.0:
                np.multiply(v_de, self._relative, out=self._wrel)
                v_de = self._wrel
            np.subtract(self._wf, v_de, out=self._wf)
        np.hypot(w[0], w[1], out=speed)
        np.multiply(speed, self._drag_half, out=speed)
        np.multiply(w, speed, out=w)

    # ------------------------------------------------------------------ step
    def step(self, force, h: float) -> None:
        """Advance by the communication step h with the tip force (force_d, force_e, force_f)
        held constant, in ceil(h / dt_internal) equal velocity-Verlet steps."""
        h = float(h)
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"step size 'step' = {h!r}: must be finite and positive")
        u = np.asarray(force, dtype=float)
        if u.shape != (3,):
            raise ValueError("force: expected 3 values (force_d, force_e, force_f), "
                             f"got shape {u.shape}")
        u = u.tolist()
        for j, x in enumerate(u):
            if not math.isfinite(x):
                raise ValueError(f"input 'force_{DIRECTIONS[j]}' = {x!r}: must be finite")

        dt_max = self.dt_internal
        if self._imex:
            dt_max = min(dt_max, self.params.stability_safety * self._remainder_limit())
        # a small relative tolerance so that h = 3.0000000001 dt_max still takes 3 steps
        n_sub = max(1, math.ceil(h / dt_max * (1.0 - 1e-9)))
        dt = h / n_sub
        if abs(0.5 * dt - self._half_dt) <= 1e-12 * self._half_dt:
            # the same step up to rounding: a master's steps t_{k+1} - t_k of exactly
            # rounded points differ in the last bits, which would otherwise rescale the
            # cached accelerations (and refactorise for IMEX) on most steps
            dt = 2.0 * self._half_dt
        self.dt_last = dt
        if 0.5 * dt != self._half_dt:
            self._u = u
            self._set_half_dt(0.5 * dt)
            self._position_acc()
        elif u != self._u:
            # the cached accelerations hold the previous force: swap it for the new one
            c, du = self._acc_scale_tip, [a - b for a, b in zip(u, self._u)]
            self._u = u
            tip3 = self._tip3
            tip3[0], tip3[1], tip3[2] = c * du[0], c * du[1], c * du[2]
            np.add(self._acc_tip, tip3, out=self._acc_tip)
        qf, vf, buf = self._qf, self._vf, self._buf
        kick, kick_implicit, position_acc = self._kick, self._kick_implicit, self._position_acc
        flow = self._linear_flow if self._imex else None
        t0 = self.t
        k = 0
        try:
            with np.errstate(over="raise", invalid="raise", divide="raise", under="ignore"):
                for k in range(n_sub):
                    kick(t0 + k * dt)
                    if flow is None:
                        np.multiply(vf, dt, out=buf)                  # drift
                        np.add(qf, buf, out=qf)
                    else:
                        flow()                                        # implicit linear part
                    self.t = t0 + (k + 1) * dt
                    position_acc()
                    kick_implicit(self.t)
                finite = math.isfinite(float(self._x.sum()))
        except FloatingPointError as exc:
            self.t = t0 + (k + 1) * dt
            raise DivergenceError(self.t, str(exc)) from None
        self.t = t0 + h
        if not finite:
            raise DivergenceError(self.t)

    # ------------------------------------------------------------------ outputs
    def tip(self) -> np.ndarray:
        return self._q_tip.copy()

    def tip_vel(self) -> np.ndarray:
        return self._v_tip.copy()

    def tip_slope(self) -> np.ndarray:
        """(q_N - q_{N-1}) / dz: second-order accurate at z = L because d_zz(L) = 0."""
        return (self._q_tip - self._q[:, self._n - 1]) / self._dz

    def tip_slope_rate(self) -> np.ndarray:
        return (self._v_tip - self._v[:, self._n - 1]) / self._dz

    def max_offset(self) -> np.ndarray:
        return np.abs(self._q).max(axis=1)

    def potential_energy(self) -> float:
        """Discrete V = sum_k dz [EA/2 eps_k^2 + T/2 (d'_k^2 + e'_k^2)]
        + sum_{i=1}^{N-1} dz EI/2 (kappa_d,i^2 + kappa_e,i^2)  (paper eq. (42)),
        from the workspace, which always matches the current state."""
        p, dz = self.params, self._dz
        tau, kap = self._tau, self._kap
        return (0.5 * dz / p.EA) * float(np.dot(tau, tau)) \
            + (0.5 * p.T / dz) * float(self._dl_g.sum()) \
            + (0.5 * dz / p.EI) * float(np.dot(kap, kap))

    def kinetic_energy(self) -> float:
        """sum_i M_i |v_i|^2 / 2: the riser (eq. (42)) and the vessel m |v_N|^2 / 2."""
        v = self._vf
        return 0.5 * float(np.dot(self._mass3, v * v))

    def energy(self) -> float:
        """E = V + kinetic energy (J), the functional whose gradient gives the forces."""
        return self.potential_energy() + self.kinetic_energy()

    def conservative_force(self) -> np.ndarray:
        """-dV/dq at the current state (N), shape (3, N+1), column 0 set to 0.
        Not on the fast path (the tests compare it with finite differences of V)."""
        force = self._conservative().copy()
        force[:2] /= self._dz
        force[:, 0] = 0.0
        self._position_acc()
        return force

    def stations(self) -> np.ndarray:
        """Deflections at z_k = k L / 10, k = 0..10, linearly interpolated; shape (3, 11)."""
        return self._q @ self._out_map[:, 2:]

    def outputs(self) -> np.ndarray:
        """All outputs as one new float64 vector in the order of OUTPUT_NAMES (49)."""
        np.matmul(self._x, self._out_map, out=self._out_lin)
        np.max(np.abs(self._q), axis=1, out=self._out_max)
        self._outbuf[-1] = self.energy()
        return self._outbuf[self._out_src]
