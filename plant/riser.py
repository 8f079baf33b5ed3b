"""The riser-vessel plant: a lumped-mass finite-difference model of paper eqs. (1)-(7).

The conservative forces are the exact gradient of a discrete energy (paper eq. (42) plus the
vessel), so the free system conserves that energy up to the integrator's bounded O(dt^2) error; the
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

import ctypes
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .parameters import (COMPILED_KERNEL, IMEX, MIN_INTERNAL_STEP, ParameterError,
                         RiserParameters)

import ckernel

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


def _force_list(force) -> list[float]:
    """The tip force (force_d, force_e, force_f) as a list of 3 finite floats."""
    u = np.asarray(force, dtype=float)
    if u.shape != (3,):
        raise ValueError("force: expected 3 values (force_d, force_e, force_f), "
                         f"got shape {u.shape}")
    u = u.tolist()
    for j, x in enumerate(u):
        if not math.isfinite(x):
            raise ValueError(f"input 'force_{DIRECTIONS[j]}' = {x!r}: must be finite")
    return u


@dataclass(eq=False)
class Workspace:
    """Preallocated buffers and views of the fast path, by name.

    Every hot operation is one ufunc on a contiguous 1-D array: per-direction rows of
    length N+1 are laid end to end, so a shift by one along the riser is a shift by one
    in memory. Column N of a segment quantity (segment k sits in column k-1) is padding,
    kept at 0 by a mask where it matters. Names ending in ``f`` are flat views of the
    array without it; ``_hi``/``_lo`` are the same buffer shifted by one (k and k-1);
    ``_de`` the d and e rows; ``_in`` the N real segments without the padding column;
    ``_to`` the target of a difference (the slots from index 1 on).
    """

    # state: rows d, e, f, d_t, e_t, f_t, nodes 0..N
    x: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_tip: np.ndarray
    v_tip: np.ndarray
    qf: np.ndarray
    vf: np.ndarray
    q_hi: np.ndarray
    q_lo: np.ndarray
    v_de: np.ndarray
    # per segment: rows delta_d, delta_e, delta_f (q_k - q_{k-1}), delta_d^2 + delta_e^2
    dl: np.ndarray
    dl_q: np.ndarray
    dl_de: np.ndarray
    dl_de_hi: np.ndarray
    dl_de_lo: np.ndarray
    dl_tip: np.ndarray
    dl_g: np.ndarray
    dl_g_in: np.ndarray
    sq: np.ndarray                 # delta_d^2, delta_e^2 laid end to end
    sq_d_in: np.ndarray
    sq_e_in: np.ndarray
    coef_f: np.ndarray             # EA eps_k = coef_f . dl
    # segment forces S_k (d, e rows times dz), column N = 0
    seg: np.ndarray
    seg_de: np.ndarray
    seg_f: np.ndarray
    seg_rows_de: np.ndarray
    seg_hi: np.ndarray
    seg_lo: np.ndarray
    seg_f_in: np.ndarray
    # EA eps_k: the f row of ``seg`` for the explicit scheme; the IMEX remainder puts only
    # its nonlinear part in that row, so it keeps EA eps apart
    tau: np.ndarray
    coef_nl: float                 # EA / (2 dz^2): EA g / 2 = coef_nl * dl_g
    ten: np.ndarray                # EA eps_k + T
    ten_in: np.ndarray
    # EI kappa_i at nodes i = 0..N of d and e (0 at both ends, eq. (7)) and dz * shear
    kap: np.ndarray
    kap_to: np.ndarray
    kap_hi: np.ndarray
    kap_lo: np.ndarray
    kap_mask: np.ndarray
    kap_tip: np.ndarray
    shear: np.ndarray
    shear_to: np.ndarray
    # dt/2 times the position/time accelerations, rows d, e, f
    acc: np.ndarray
    accf: np.ndarray
    acc_to: np.ndarray
    acc_de: np.ndarray
    acc_tip: np.ndarray
    # IMEX: right-hand side, then q_mid, of the implicit midpoint solve; drift buffer
    mid: np.ndarray
    buf: np.ndarray
    # current load: relative velocity w (rows d, e), then dt/2 Phi / M
    w: np.ndarray
    wf: np.ndarray
    wrel: np.ndarray
    v_pred: np.ndarray
    w_osc: np.ndarray
    speed: np.ndarray
    # tip kicks
    tip3: np.ndarray
    vtip3: np.ndarray
    # outputs: the linear map's result, the maxima and the energy; src orders them
    outbuf: np.ndarray
    out_lin: np.ndarray
    out_max: np.ndarray
    out_src: np.ndarray

    @classmethod
    def allocate(cls, p: RiserParameters, n: int, imex: bool) -> "Workspace":
        dz = p.L / n
        m = n + 1
        x = np.zeros((6, m))
        q, v = x[:3], x[3:]
        qf, vf = x.ravel()[:3 * m], x.ravel()[3 * m:]
        dl = np.zeros((4, m))
        dlf = dl.ravel()
        sq = np.zeros(2 * m)
        seg = np.zeros((3, m))
        segf = seg.ravel()
        kap = np.zeros(2 * m)
        kap_mask = np.full((2, m), p.EI / dz**2)
        kap_mask[:, [0, n]] = 0.0
        shear = np.zeros(2 * m)
        acc = np.zeros((3, m))
        accf = acc.ravel()
        ten = np.zeros(m)
        w = np.zeros((2, m))
        ncol = 2 + N_STATIONS
        outbuf = np.zeros(6 * ncol + 4)
        src = [j * ncol for j in range(3)] + [(3 + j) * ncol for j in range(3)] \
            + [j * ncol + 1 for j in range(3)] + [(3 + j) * ncol + 1 for j in range(3)] \
            + [6 * ncol + j for j in range(3)] + [6 * ncol + 3] \
            + [j * ncol + 2 + k for j in range(3) for k in range(N_STATIONS)]
        return cls(
            x=x, q=q, v=v, q_tip=q[:, n], v_tip=v[:, n], qf=qf, vf=vf,
            q_hi=qf[1:], q_lo=qf[:-1], v_de=x.ravel()[3 * m:5 * m],
            dl=dl, dl_q=dlf[:3 * m - 1], dl_de=dlf[:2 * m],
            dl_de_hi=dlf[1:2 * m], dl_de_lo=dlf[:2 * m - 1], dl_tip=dl[:3, n - 1],
            dl_g=dl[3], dl_g_in=dl[3, :n], sq=sq, sq_d_in=sq[:n], sq_e_in=sq[m:m + n],
            coef_f=np.array([0.0, 0.0, p.EA / dz, 0.5 * p.EA / dz**2]),
            seg=seg, seg_de=segf[:2 * m], seg_f=seg[2], seg_rows_de=seg[:2],
            seg_hi=segf[1:], seg_lo=segf[:-1], seg_f_in=seg[2, :n],
            tau=np.zeros(m) if imex else seg[2], coef_nl=0.5 * p.EA / dz**2,
            ten=ten, ten_in=ten[:n],
            kap=kap, kap_to=kap[1:], kap_hi=kap[1:], kap_lo=kap[:-1],
            kap_mask=kap_mask.ravel(), kap_tip=kap.reshape(2, m)[:, n - 1],
            shear=shear, shear_to=shear[:-1],
            acc=acc, accf=accf, acc_to=accf[1:], acc_de=accf[:2 * m], acc_tip=acc[:, n],
            mid=np.zeros(3 * m), buf=np.zeros(3 * m),
            w=w, wf=w.ravel(), wrel=np.zeros(2 * m), v_pred=np.zeros(2 * m),
            w_osc=np.zeros((2, 1)), speed=np.zeros(m),
            tip3=np.zeros(3), vtip3=np.zeros(3),
            outbuf=outbuf, out_lin=outbuf[:6 * ncol].reshape(6, ncol),
            out_max=outbuf[6 * ncol:6 * ncol + 3], out_src=np.array(src),
        )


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
        self._check_internal_step()
        self._dt_last = self.dt_internal
        self._fresh = False                     # the kernel's outputs match the state

        self._init_current_load()
        # tip disturbance Gamma (Assumption 2) and uncertainty factor of Theta
        self._gamma_gain = p.vessel_disturbance * _GAMMA_GAIN
        self._gamma_list = self._gamma_gain.tolist()
        self._u = [0.0, 0.0, 0.0]               # tip force held over the current step
        self._gamma_on = p.vessel_disturbance != 0.0
        self._out_map = self._output_map()
        self._ws = Workspace.allocate(p, n, self._imex)
        self._factors: dict[float, tuple] = {}
        #: why the compiled kernel was asked for but is not used ("" when it is, or when
        #: the numpy path was chosen); an FMU logs it once
        self.kernel_note = ""
        self._native: _NativePlant | None = None
        if p.kernel == COMPILED_KERNEL:
            lib, why = ckernel.load(KERNEL_SOURCE)
            if lib is None:
                self.kernel_note = f"compiled plant kernel unavailable ({why}); using numpy"
            else:
                self._native = _NativePlant(self, lib)
        self._set_half_dt(0.5 * self.dt_internal)

        self.t = 0.0
        self.reset(0.0)

    def _init_current_load(self) -> None:
        """Ocean current (Morison drag): mean profile times heading, lumped at the nodes
        with their tributary lengths (dz inside, dz / 2 at the tip)."""
        p, n, dz = self.params, self._n, self._dz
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

    def _output_map(self) -> np.ndarray:
        """The linear output map, (N+1, 2 + N_STATIONS): columns tip, tip slope and the
        stations z_k = k L / (N_STATIONS - 1), linearly interpolated."""
        p, n, dz = self.params, self._n, self._dz
        out_map = np.zeros((n + 1, 2 + N_STATIONS))
        out_map[n, 0] = 1.0
        out_map[n, 1], out_map[n - 1, 1] = 1.0 / dz, -1.0 / dz
        z_st = np.linspace(0.0, p.L, N_STATIONS)
        i0 = np.minimum((z_st / dz).astype(int), n - 1)
        w = (z_st - self.z[i0]) / dz
        out_map[i0, 2 + np.arange(N_STATIONS)] = 1.0 - w
        out_map[i0 + 1, 2 + np.arange(N_STATIONS)] += w
        return out_map

    def _stability_limit(self) -> float:
        """2 / omega_max, omega_max^2 a Gershgorin bound of M^-1 K (linearised stiffness),
        and 2 / (damping rate) of the explicit relative-velocity drag, |w| taken as twice
        the peak current."""
        p, dz = self.params, self._dz
        omega2_axial = 4.0 * p.EA / (p.rho * dz**2)
        omega2_transverse = 4.0 * p.T / (p.rho * dz**2) + 16.0 * p.EI / (p.rho * dz**4)
        return min(2.0 / math.sqrt(max(omega2_axial, omega2_transverse)), self._drag_limit())

    def _check_internal_step(self) -> None:
        """ParameterError naming the parameter that sets the internal step when the step
        is below MIN_INTERNAL_STEP (a run of such a plant would not end)."""
        dt = self.dt_internal
        if dt >= MIN_INTERNAL_STEP:
            return
        p, dz = self.params, self._dz
        if self._imex and p.implicit_step <= dt:
            name = "implicit_step"
        elif self._drag_limit() * p.stability_safety <= dt:
            name = "drag_relative_velocity"
        else:  # the largest term of the stiffness per mass
            terms = {"EA": p.EA / dz**2, "T": p.T / dz**2, "EI": 4.0 * p.EI / dz**4}
            name = max(terms, key=terms.get)
        value = getattr(p, name)
        raise ParameterError(name, value, f"gives an internal step of {dt:.3g} s (with "
                             f"rho = {p.rho:g} kg/m and dz = L/n_segments = {dz:g} m), "
                             f"below the plant's least, {MIN_INTERNAL_STEP:g} s")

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
        tau = self._ws.tau
        g = float(self._ws.dl_g.max()) / dz**2                  # max of d'^2 + e'^2
        h = max(float(tau.max()), -float(tau.min())) + p.EA * (1.5 * g + math.sqrt(2.0 * g))
        return dz * math.sqrt(p.rho / h) if h > 0.0 else math.inf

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
        if self._native is not None:
            self._native.set_half_dt(self)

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
        # scipy.linalg only here, for IMEX: importing it takes about 0.2 s, two thirds of
        # the first initialisation of an FMU in a process, and the explicit default
        # needs none of it
        from scipy.linalg import lapack

        self._lapack = lapack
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
        rows times dz, into and returned as ``self._ws.acc`` (unscaled); also leaves EA eps
        in ``self._ws.tau`` and EI kappa in ``self._ws.kap`` (energy, Theta).

        With eps = f' + g/2, g = d'^2 + e'^2, the segment forces less their linear parts
        are EA eps d' (d, e) and EA g / 2 (f); bending is linear and entirely implicit.
        """
        ws = self._ws
        np.subtract(ws.q_hi, ws.q_lo, out=ws.dl_q)           # q_k - q_{k-1}
        np.multiply(ws.dl_de, ws.dl_de, out=ws.sq)
        np.add(ws.sq_d_in, ws.sq_e_in, out=ws.dl_g_in)
        np.dot(ws.coef_f, ws.dl, out=ws.tau)                  # EA eps_k
        np.multiply(ws.dl[:2], ws.tau, out=ws.seg_rows_de)    # dz EA eps d'
        np.multiply(ws.dl_g, ws.coef_nl, out=ws.seg_f)        # EA g / 2
        np.subtract(ws.dl_de_hi, ws.dl_de_lo, out=ws.kap_to)
        np.multiply(ws.kap, ws.kap_mask, out=ws.kap)         # EI kappa_i
        np.subtract(ws.seg_hi, ws.seg_lo, out=ws.acc_to)
        return ws.acc

    def _linear_flow(self) -> None:
        """The implicit midpoint rule over dt for M q'' = -K q (node 0 stays 0):
        A q_mid = M (q + dt/2 v), A = M + dt^2/4 K; q <- 2 q_mid - q,
        v <- 4 (q_mid - q) / dt - v. Exactly conserves v.M v / 2 + q.K q / 2."""
        ws = self._ws
        qf, vf, mid, buf = ws.qf, ws.vf, ws.mid, ws.buf
        fac_de, fac_d, fac_e = self._factor
        np.multiply(vf, self._half_dt, out=mid)
        np.add(mid, qf, out=mid)
        np.multiply(mid, self._mass3, out=mid)
        rows = mid.reshape(3, -1)
        lapack = self._lapack                           # set by _factorisation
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
        view = self._ws.q.view()
        view.flags.writeable = False
        return view

    @property
    def v(self) -> np.ndarray:
        view = self._ws.v.view()
        view.flags.writeable = False
        return view

    def reset(self, t0: float = 0.0) -> None:
        """Initial state of paper section IV: d = e = f = offset z/L, velocities 0, t = t0."""
        t0 = float(t0)
        if not math.isfinite(t0):
            raise ValueError(f"reset time t0 = {t0!r}: must be finite")
        self._ws.q[:] = self.params.initial_tip_offset * self.z / self.params.L
        self._ws.v[:] = 0.0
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
            if arr.shape != self._ws.q.shape:
                raise ValueError(f"state {name}: shape {arr.shape}, expected {self._ws.q.shape}")
            if not np.isfinite(arr).all():
                raise ValueError(f"state {name}: must be finite")
            if np.any(arr[:, 0] != 0.0):
                raise ValueError(f"state {name}: the seabed node (column 0) must be 0")
            new[name] = arr
        if t is not None and not math.isfinite(float(t)):
            raise ValueError(f"state t = {t!r}: must be finite")
        if "q" in new:
            self._ws.q[:] = new["q"]
        if "v" in new:
            self._ws.v[:] = new["v"]
        if t is not None:
            self.t = float(t)
        self._position_acc()

    # ------------------------------------------------------------------ forces
    def _conservative(self) -> np.ndarray:
        """Nodal force -dV/dq of the discrete energy (``potential_energy``), d and e rows
        times dz, into and returned as ``self._ws.acc`` (unscaled).

        Segment forces S_k = (EA eps_k + T) d'_k for d, e and EA eps_k for f, eps_k =
        f'_k + (d'_k^2 + e'_k^2) / 2; the nodal force S_{i+1} - S_i is eqs. (1)-(3) inside
        and -(EA eps + T) d_z, -EA eps at the tip, eqs. (4)-(6). Bending enters as the shear
        Q_k = EI (kappa_k - kappa_{k-1}) / dz subtracted from S_k, kappa_0 = kappa_N = 0
        (eq. (7)): -EI d_zzzz inside, +EI d_zzz at the tip.
        """
        ws = self._ws
        np.subtract(ws.q_hi, ws.q_lo, out=ws.dl_q)           # q_k - q_{k-1}
        np.multiply(ws.dl_de, ws.dl_de, out=ws.sq)
        np.add(ws.sq_d_in, ws.sq_e_in, out=ws.dl_g_in)
        np.dot(ws.coef_f, ws.dl, out=ws.seg_f)                # EA eps_k
        np.add(ws.seg_f_in, self.params.T, out=ws.ten_in)
        np.multiply(ws.dl[:2], ws.ten, out=ws.seg_rows_de)    # dz (EA eps + T) d'
        np.subtract(ws.dl_de_hi, ws.dl_de_lo, out=ws.kap_to)
        np.multiply(ws.kap, ws.kap_mask, out=ws.kap)         # EI kappa_i
        np.subtract(ws.kap_hi, ws.kap_lo, out=ws.shear_to)   # dz Q_k
        np.subtract(ws.seg_de, ws.shear, out=ws.seg_de)
        np.subtract(ws.seg_hi, ws.seg_lo, out=ws.acc_to)
        return ws.acc

    def _position_acc(self) -> None:
        """dt/2 times the accelerations that depend on (q, t) only, into ``self._ws.acc``: the
        conservative forces and, at the tip, the control force u (held over the step),
        Theta and the position/time part of Gamma."""
        if self._native is not None:
            self._fresh = False
            self._native.position_acc(self.t, self._u)
            return
        ws = self._ws
        if self._imex:
            self._remainder()
        else:
            self._conservative()
        np.multiply(ws.accf, self._acc_scale, out=ws.accf)
        c, tip3 = self._acc_scale_tip, ws.tip3
        for j, x in enumerate(self._tip_force()):
            tip3[j] = c * x
        np.add(ws.acc_tip, tip3, out=ws.acc_tip)
        if self._drag_static:
            self._drag(self.t, None)
            np.add(ws.acc_de, ws.wf, out=ws.acc_de)

    def _tip_force(self) -> list[float]:
        """u + Gamma (without its velocity part) + Theta at the tip, N, as a list d, e, f.

        Gamma_j = (j + j_t + sin 0.5t) * gain_j, gains 1e4, 1e4, 1e3 (Assumption 2, paper
        section IV), scaled by vessel_disturbance; the j_t part is applied in the kicks.
        Theta (paper section IV) with model_uncertainty in place of the paper's 0.1:
        Theta_d = mu (T d_z + EA d_z f_z + EA d_z e_z^2 - EI d_zzz), Theta_e with d and e
        swapped, Theta_f = mu EA (f_z + d_z^2 + e_z^2).
        """
        ws = self._ws
        force = list(self._u)
        if self._gamma_on:
            s = math.sin(0.5 * self.t)
            for j, (gain, x) in enumerate(zip(self._gamma_list, ws.q_tip.tolist())):
                force[j] += gain * (x + s)
        mu = self.params.model_uncertainty
        if mu != 0.0:
            p, inv_dz = self.params, 1.0 / self._dz
            slope = [x * inv_dz for x in ws.dl_tip.tolist()]          # d_z, e_z, f_z
            # EI d_zzz, EI e_zzz at the tip = EI (0 - kappa_{N-1}) / dz
            ei_d3 = [-x * inv_dz for x in ws.kap_tip.tolist()]
            sd, se, sf = slope
            stretch = p.T + p.EA * sf
            for j, other in ((0, 1), (1, 0)):                          # Theta_d, Theta_e
                force[j] += mu * (slope[j] * (stretch + p.EA * slope[other] * slope[other])
                                  - ei_d3[j])
            force[2] += mu * p.EA * (sf + sd * sd + se * se)
        return force

    def _kick(self, t: float) -> None:
        """First half kick, v_n -> v_{n+1/2}: the cached position part, plus Gamma's
        velocity part at the tip and the relative-velocity drag, explicit in v_n."""
        ws = self._ws
        if self._gamma_on:
            np.multiply(ws.v_tip, self._gamma_v, out=ws.vtip3)
        if self._drag_kick:
            self._drag(t, ws.v_de)
            np.add(ws.v_de, ws.wf, out=ws.v_de)
        np.add(ws.vf, ws.accf, out=ws.vf)
        if self._gamma_on:
            np.add(ws.v_tip, ws.vtip3, out=ws.v_tip)

    def _kick_implicit(self, t: float) -> None:
        """Second half kick, v_{n+1/2} -> v_{n+1}, implicit in the velocity-dependent forces
        so that the pair of kicks is second order and time-symmetric: Gamma's linear
        velocity term exactly, the drag by one predictor-corrector pass."""
        ws = self._ws
        if self._drag_kick:
            self._drag(t, ws.v_de)                         # drag at v_{n+1/2}
            np.add(ws.vf, ws.accf, out=ws.vf)
            np.add(ws.v_de, ws.wf, out=ws.v_pred)    # predicted v_{n+1}
            self._drag(t, ws.v_pred)                       # drag at predicted v_{n+1}
            np.add(ws.v_de, ws.wf, out=ws.v_de)
        else:
            np.add(ws.vf, ws.accf, out=ws.vf)
        if self._gamma_on:
            np.multiply(ws.v_tip, self._gamma_implicit, out=ws.v_tip)

    def _drag(self, t: float, v_de: np.ndarray | None) -> None:
        """dt/2 times the current load per node mass into ``self._ws.w`` (rows d, e):
        Phi = rho_w C_D D |w| w / 2 per metre, w = U(z, t) (cos psi, sin psi) - a (d_t, e_t),
        U = U_b + (U_s - U_b) z / L + U_osc sin(2 pi t / T_osc), a = drag_relative_velocity,
        lumped with each node's tributary length."""
        ws = self._ws
        p, w, speed = self.params, ws.w, ws.speed
        osc = p.current_oscillation * math.sin(2.0 * math.pi * t / p.current_period)
        w_osc = ws.w_osc
        for j, c in enumerate(self._heading):
            w_osc[j, 0] = osc * c
        np.add(self._current_mean, w_osc, out=w)
        if v_de is not None:
            if self._relative != 1.0:
                np.multiply(v_de, self._relative, out=ws.wrel)
                v_de = ws.wrel
            np.subtract(ws.wf, v_de, out=ws.wf)
        np.hypot(w[0], w[1], out=speed)
        np.multiply(speed, self._drag_half, out=speed)
        np.multiply(w, speed, out=w)

    # ------------------------------------------------------------------ step
    def step(self, force, h: float) -> None:
        """Advance by the communication step h with the tip force (force_d, force_e, force_f)
        held constant, in ceil(h / dt_max) equal internal steps (see ``_internal_step``)."""
        native = self._native
        if native is not None:
            # the compiled path: one call that checks h and u, picks the internal step,
            # advances and writes the outputs; Python only when the internal step changes
            try:
                h = float(h)
                # unpacking an array makes numpy scalars, slower to make and to pass
                u0, u1, u2 = force.tolist() if type(force) is np.ndarray else force
                status = native.step(native.address, h, self.t, u0, u1, u2)
            except (TypeError, ValueError, ctypes.ArgumentError):
                status = -2
            if status == -2:                   # the checks below name what is wrong
                h = self._check_step(h)
                u0, u1, u2 = _force_list(force)
                status = native.step(native.address, h, self.t, u0, u1, u2)
            self._fresh = status == 0
            if status == 0:
                self.t += h
                self._u = [u0, u1, u2]
            elif status > 0:
                self.t += status * native.ctx.dt_last
                raise DivergenceError(self.t)
            else:
                self._step_new_dt([u0, u1, u2], h, native.ctx.n_sub_last, native.ctx.dt_last)
            return
        h = self._check_step(h)
        u = _force_list(force)
        n_sub, dt = self._internal_step(h)
        self._hold(u, dt)
        self._advance(n_sub, dt, h)

    @staticmethod
    def _check_step(h) -> float:
        h = float(h)
        if not (math.isfinite(h) and h > 0.0):
            raise ValueError(f"step size 'step' = {h!r}: must be finite and positive")
        return h

    def _step_new_dt(self, u: list[float], h: float, n_sub: int, dt: float) -> None:
        """The compiled step when the internal step changed: rescale (and, for IMEX,
        refactorise) for dt, then advance n_sub steps."""
        native = self._native
        self._u = u
        self._set_half_dt(0.5 * dt)
        self._position_acc()
        t0 = self.t
        failed = native.advance(native.address, n_sub, dt, t0)
        if failed:
            self.t = t0 + failed * dt
            raise DivergenceError(self.t)
        self.t = t0 + h

    def _internal_step(self, h: float) -> tuple[int, float]:
        """(n_sub, dt): the fewest equal internal steps of h within the stability (and,
        for IMEX, accuracy) limit; a dt equal to the previous one up to rounding is
        replaced by it."""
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
        self._dt_last = dt
        return n_sub, dt

    @property
    def dt_internal(self) -> float:
        """Largest internal step (s): the stability limit (explicit) or the accuracy and
        static tip limit (IMEX; the state-dependent remainder limit is applied per step)."""
        return self._dt_internal

    @dt_internal.setter
    def dt_internal(self, value: float) -> None:
        self._dt_internal = float(value)
        if getattr(self, "_native", None) is not None:
            self._native.ctx.dt_internal = self._dt_internal

    @property
    def dt_last(self) -> float:
        """Internal step of the last communication step (s)."""
        return self._dt_last if self._native is None else self._native.ctx.dt_last

    def _hold(self, u: list[float], dt: float) -> None:
        """Make the cached accelerations those of the tip force u and the step dt."""
        if 0.5 * dt != self._half_dt:
            self._u = u
            self._set_half_dt(0.5 * dt)
            self._position_acc()
        elif u != self._u:
            # the cached accelerations hold the previous force: swap it for the new one
            c, du = self._acc_scale_tip, [a - b for a, b in zip(u, self._u)]
            self._u = u
            tip3 = self._ws.tip3
            for j, x in enumerate(du):
                tip3[j] = c * x
            np.add(self._ws.acc_tip, tip3, out=self._ws.acc_tip)

    def _advance(self, n_sub: int, dt: float, h: float) -> None:
        """n_sub internal steps of dt (kick, drift or implicit linear flow, kick), then
        t = t0 + h; DivergenceError on a non-finite state."""
        ws = self._ws
        qf, vf, buf = ws.qf, ws.vf, ws.buf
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
                finite = math.isfinite(float(ws.x.sum()))
        except FloatingPointError as exc:
            self.t = t0 + (k + 1) * dt
            raise DivergenceError(self.t, str(exc)) from None
        self.t = t0 + h
        if not finite:
            raise DivergenceError(self.t)

    # ------------------------------------------------------------------ outputs
    def tip(self) -> np.ndarray:
        return self._ws.q_tip.copy()

    def tip_vel(self) -> np.ndarray:
        return self._ws.v_tip.copy()

    def tip_slope(self) -> np.ndarray:
        """(q_N - q_{N-1}) / dz: second-order accurate at z = L because d_zz(L) = 0."""
        return (self._ws.q_tip - self._ws.q[:, self._n - 1]) / self._dz

    def tip_slope_rate(self) -> np.ndarray:
        return (self._ws.v_tip - self._ws.v[:, self._n - 1]) / self._dz

    def tip_load(self) -> np.ndarray:
        """Gamma + Theta at the tip at the current state and time (N), shape (3,): the tip
        force of the fast path (``_tip_force``) less u, plus Gamma's j_t term, which the
        kicks apply. Not on the fast path."""
        v_tip = self._ws.v_tip.tolist()
        return np.array([f - u + g * x for f, u, g, x in
                         zip(self._tip_force(), self._u, self._gamma_list, v_tip)])

    def max_offset(self) -> np.ndarray:
        return np.abs(self._ws.q).max(axis=1)

    def potential_energy(self) -> float:
        """Discrete V = sum_k dz [EA/2 eps_k^2 + T/2 (d'_k^2 + e'_k^2)]
        + sum_{i=1}^{N-1} dz EI/2 (kappa_d,i^2 + kappa_e,i^2)  (paper eq. (42)),
        from the workspace, which always matches the current state."""
        p, dz = self.params, self._dz
        tau, kap = self._ws.tau, self._ws.kap
        return (0.5 * dz / p.EA) * float(np.dot(tau, tau)) \
            + (0.5 * p.T / dz) * float(self._ws.dl_g.sum()) \
            + (0.5 * dz / p.EI) * float(np.dot(kap, kap))

    def kinetic_energy(self) -> float:
        """sum_i M_i |v_i|^2 / 2: the riser (eq. (42)) and the vessel m |v_N|^2 / 2."""
        v = self._ws.vf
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
        return self._ws.q @ self._out_map[:, 2:]

    @property
    def kernel_in_use(self) -> str:
        """"compiled" or "numpy": the fast path this model runs."""
        return "numpy" if self._native is None else "compiled"

    def outputs(self, out: np.ndarray | None = None) -> np.ndarray:
        """All outputs in the order of OUTPUT_NAMES (49): a new float64 vector, or
        written into ``out`` and returned."""
        if self._native is not None:
            values = self._native.out if self._fresh else self._native.outputs()
            if out is None:
                return values.copy()
            out[:] = values
            return out
        if out is not None:
            out[:] = self.outputs()
            return out
        np.matmul(self._ws.x, self._out_map, out=self._ws.out_lin)
        np.max(np.abs(self._ws.q), axis=1, out=self._ws.out_max)
        self._ws.outbuf[-1] = self.energy()
        return self._ws.outbuf[self._ws.out_src]


# ---------------------------------------------------------------------- compiled kernel
#: The C source of the compiled fast path; its library is found or built by ckernel.
KERNEL_SOURCE = Path(__file__).resolve().parent / "kernel.c"

_P = ctypes.POINTER(ctypes.c_double)


class _PlantContext(ctypes.Structure):
    """Mirror of ``plant_ctx`` in plant/kernel.c (same order, same types)."""

    _fields_ = [(name, ctypes.c_long) for name in
                ("n", "m", "imex", "gamma_on", "drag_static", "drag_kick")] \
        + [(name, ctypes.c_double) for name in
           ("T", "EA", "EI", "dz", "inv_dz", "coef_f2", "coef_f3", "coef_nl", "mu",
            "relative", "cur_osc", "cur_period", "heading0", "heading1",
            "half_dt", "acc_scale_tip", "flow_scale")] \
        + [(name, ctypes.c_double * 3) for name in
           ("gamma_gain", "gamma_v", "gamma_implicit", "u")] \
        + [(name, _P) for name in
           ("x", "dl", "sq", "tau", "ten", "seg", "kap", "kap_mask", "shear", "acc",
            "acc_scale", "current_mean", "drag_half", "w", "wrel", "v_pred", "speed",
            "mass3", "mid", "fac_de", "fac_d", "fac_e")] \
        + [("st_index", ctypes.POINTER(ctypes.c_long)), ("st_weight", _P), ("out", _P),
           ("dt_internal", ctypes.c_double), ("safety", ctypes.c_double),
           ("rho", ctypes.c_double), ("n_sub_last", ctypes.c_long),
           ("dt_last", ctypes.c_double)]


def _ptr(array: np.ndarray):
    """A double pointer to a C-contiguous float64 array (which must outlive its use)."""
    if array.dtype != np.float64 or not array.flags.c_contiguous:
        raise ValueError("kernel buffers must be C-contiguous float64 arrays")
    return array.ctypes.data_as(_P)


class _NativePlant:
    """The compiled fast path of one RiserModel: a ``plant_ctx`` pointing at the model's
    own Workspace buffers, so that everything read from them in Python (energy, tip loads,
    the IMEX step limit) stays valid. Calls: position_acc, hold + advance, outputs."""

    def __init__(self, model: "RiserModel", lib) -> None:
        p, ws, n = model.params, model._ws, model._n
        self.lib = lib
        for name, restype in (("plant_position_acc", None), ("plant_hold", None),
                              ("plant_advance", ctypes.c_long), ("plant_outputs", None),
                              ("plant_step", ctypes.c_long)):
            getattr(lib, name).restype = restype
        lib.plant_step.argtypes = [ctypes.c_void_p] + [ctypes.c_double] * 5
        lib.plant_position_acc.argtypes = [ctypes.c_void_p, ctypes.c_double]
        lib.plant_hold.argtypes = [ctypes.c_void_p] + [ctypes.c_double] * 3
        lib.plant_advance.argtypes = [ctypes.c_void_p, ctypes.c_long, ctypes.c_double,
                                      ctypes.c_double]
        lib.plant_outputs.argtypes = [ctypes.c_void_p]
        self.ctx = c = _PlantContext()
        self.address = ctypes.addressof(c)
        self.out = np.zeros(N_OUTPUTS)
        z_st = np.linspace(0.0, p.L, N_STATIONS)
        self.st_index = np.minimum((z_st / model._dz).astype(int), n - 1).astype(np.int_)
        self.st_weight = (z_st - model.z[self.st_index]) / model._dz
        self.current_mean = np.ascontiguousarray(model._current_mean)
        c.n, c.m, c.imex = n, n + 1, int(model._imex)
        c.gamma_on, c.drag_static, c.drag_kick = (int(model._gamma_on), int(model._drag_static),
                                                  int(model._drag_kick))
        c.T, c.EA, c.EI, c.dz, c.inv_dz = p.T, p.EA, p.EI, model._dz, 1.0 / model._dz
        c.coef_f2, c.coef_f3 = float(ws.coef_f[2]), float(ws.coef_f[3])
        c.coef_nl, c.mu, c.relative = ws.coef_nl, p.model_uncertainty, model._relative
        c.cur_osc, c.cur_period = p.current_oscillation, p.current_period
        c.heading0, c.heading1 = model._heading
        c.gamma_gain[:] = model._gamma_list
        for name, array in (("x", ws.x), ("dl", ws.dl), ("sq", ws.sq), ("tau", ws.tau),
                            ("ten", ws.ten), ("seg", ws.seg), ("kap", ws.kap),
                            ("kap_mask", ws.kap_mask), ("shear", ws.shear), ("acc", ws.acc),
                            ("current_mean", self.current_mean), ("w", ws.w),
                            ("wrel", ws.wrel), ("v_pred", ws.v_pred), ("speed", ws.speed),
                            ("mass3", model._mass3), ("mid", ws.mid), ("st_weight", self.st_weight),
                            ("out", self.out)):
            setattr(c, name, _ptr(array))
        c.st_index = self.st_index.ctypes.data_as(ctypes.POINTER(ctypes.c_long))
        self._keep: tuple = ()
        c.dt_internal, c.safety, c.rho = model.dt_internal, p.stability_safety, p.rho
        c.dt_last = model.dt_internal
        self.advance = lib.plant_advance
        self.step = lib.plant_step
        self._outputs = lib.plant_outputs

    def set_half_dt(self, model: "RiserModel") -> None:
        """The dt-dependent scales and (IMEX) factors after RiserModel._set_half_dt."""
        c = self.ctx
        c.half_dt = model._half_dt
        c.acc_scale_tip = model._acc_scale_tip
        c.flow_scale = 2.0 / model._half_dt
        c.gamma_v[:] = model._gamma_v.tolist()
        c.gamma_implicit[:] = model._gamma_implicit.tolist()
        keep = [model._acc_scale, np.ascontiguousarray(model._drag_half)]
        c.acc_scale, c.drag_half = _ptr(keep[0]), _ptr(keep[1])
        if model._imex:
            fac_de, fac_d, fac_e = (np.ascontiguousarray(a, dtype=float) for a in model._factor)
            keep += [fac_de, fac_d, fac_e]
            c.fac_de, c.fac_d, c.fac_e = _ptr(fac_de), _ptr(fac_d), _ptr(fac_e)
        self._keep = tuple(keep)

    def position_acc(self, t: float, u: list[float]) -> None:
        self.ctx.u[:] = u
        self.lib.plant_position_acc(self.address, t)

    def outputs(self) -> np.ndarray:
        self._outputs(self.address)
        return self.out
