"""The adaptive fuzzy fault-tolerant control law, eqs. (24)-(40), vectorised over d, e, f.

Per direction j, with s_j = j_t + c_pi L j_z at the tip:

    Y_j  = s_j sigma_hat_j^2 / sqrt(s_j^2 sigma_hat_j^2 + r^2)
           + Lambda_hat_j s_j / (4 iota_j eps^T eps) + m c_pi L j_zt + 2 k_j j_t   eqs. (25)-(27)
    pi_j = -q_hat_j Y_j                                                          eq. (24)
    w_j  = backlash inverse of pi_j                                              eq. (12)

and the estimates advance once per call over the step h, the theta law through the box
projection of eq. (40): by forward Euler (the default), or with ``adaptive_integration = 1``
by the exact solution of each law with its inputs (s, Y, nu) held over the step. Every law
is linear with a constant leakage, dx/dt = a - lam x, so x(t + h) = x e^{-lam h} +
(a / lam)(1 - e^{-lam h}); for theta the path of each component is monotone, so the
projected solution is the unprojected one clipped to the box.
"""
from __future__ import annotations

import ctypes
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Mapping

import numpy as np

import ckernel

from .backlash_inverse import NoInverse, NonsmoothInverse, SmoothInverse
from .fuzzy import fuzzy_basis_of_sum
from .interface import MEASUREMENT_NAMES, MONITOR_NAMES, BackwardDifference, Measurements
from .parameters import per_direction

# r(t) = exp(-r_decay t) is floored here: exp(-700) is a normal double, so a very long run
# neither raises an underflow nor divides 0 by 0 when s = sigma_hat = 0.
_LOG_R_FLOOR = -700.0


@dataclass(frozen=True)
class AfftcGains:
    """The gains of the AFFTC (eqs. (24)-(39)) as (3,) arrays over d, e, f (scalars where
    shared)."""

    k: np.ndarray
    z: np.ndarray
    epsilon: np.ndarray
    delta: np.ndarray
    gamma: np.ndarray
    gamma_sigma: np.ndarray
    iota: np.ndarray
    p: np.ndarray
    theta_min: np.ndarray      # (3 directions, 3 components)
    theta_max: np.ndarray
    theta_init: np.ndarray
    q_init: np.ndarray
    c_pi: float
    r_decay: float
    length: float
    mass: float
    differentiate: bool
    exact_adaptation: bool = False

    def __post_init__(self) -> None:
        # products the law uses every step, formed once (the same values as inline)
        derived = {"four_iota": 4.0 * self.iota, "two_k": 2.0 * self.k,
                   "c_pi_length": self.c_pi * self.length,
                   "mass_c_pi_length": self.mass * self.c_pi * self.length}
        for name, value in derived.items():
            object.__setattr__(self, name, value)

    @classmethod
    def from_values(cls, v: Mapping[str, float]) -> "AfftcGains":
        """From a resolved parameter dict (see parameters.resolve)."""
        def box(suffix):
            return np.stack([per_direction(v, f"{c}_{suffix}")
                             for c in ("slope", "gap_right", "gap_left")], axis=1)
        return cls(
            k=per_direction(v, "k"), z=per_direction(v, "z"),
            epsilon=per_direction(v, "epsilon"), delta=per_direction(v, "Delta"),
            gamma=per_direction(v, "gamma"), gamma_sigma=per_direction(v, "gamma_sigma"),
            iota=per_direction(v, "iota"), p=per_direction(v, "P"),
            theta_min=box("min"), theta_max=box("max"), theta_init=box("init"),
            q_init=per_direction(v, "q_hat_init"),
            c_pi=v["c_pi"], r_decay=v["r_decay"], length=v["riser_length"],
            mass=v["vessel_mass"], differentiate=bool(v["differentiate"]),
            exact_adaptation=bool(v["adaptive_integration"]),
        )


def r_of_t(t: float, r_decay: float) -> float:
    """r(t) = e^{-r_decay t} (the paper leaves r(t) open), floored at e^{-700}."""
    return math.exp(max(-r_decay * t, _LOG_R_FLOOR))


def _upsilon(s, sigma_hat, r, lambda_hat, four_iota_eps_sq, inertia, damping):
    """eqs. (25)-(27) with the products of gains and signals formed by the caller."""
    robust = s * sigma_hat**2 / np.hypot(s * sigma_hat, r)
    fuzzy = lambda_hat * s / four_iota_eps_sq
    return robust + fuzzy + inertia + damping


def project_box(theta, rate, lo, hi):
    """Proj of eq. (40) for a box with Psi = I: a rate component pointing out of the box
    through a face the estimate sits on is zeroed; every other component passes."""
    outward = ((theta >= hi) & (rate > 0.0)) | ((theta <= lo) & (rate < 0.0))
    return np.where(outward, 0.0, rate)


def _clip(x, lo, hi):
    """np.clip's values for finite bounds, as two ufuncs (np.clip's Python layers cost
    more than the arithmetic on these (3,) and (3, 3) arrays)."""
    return np.minimum(np.maximum(x, lo), hi)


def _adaptive_rates(g: AfftcGains, state: dict, s, y, w, gr, gl, four_iota_eps_sq):
    d_lambda = g.z * s**2 / four_iota_eps_sq - g.epsilon * state["lambda_hat"]  # eqs. (28)-(30)
    nu = np.empty((len(w), 3))                                            # nu_j, after eq. (15)
    nu[:, 0], nu[:, 1], nu[:, 2] = w, -gr, -gl
    d_theta = project_box(state["theta_hat"],                   # eqs. (31)-(33), eq. (40)
                          (g.delta * s)[:, None] * nu - state["theta_hat"],
                          g.theta_min, g.theta_max)
    d_sigma = g.gamma_sigma * s - g.gamma_sigma * state["sigma_hat"]      # eqs. (34)-(36)
    d_q = g.gamma * s * y - state["q_hat"]                                # eqs. (37)-(39)
    return {"lambda_hat": d_lambda, "theta_hat": d_theta, "sigma_hat": d_sigma, "q_hat": d_q}


def _leakages(g: AfftcGains) -> dict:
    """The leakage rate lam of each adaptive law dx/dt = a - lam x, eqs. (28)-(39)."""
    return {"lambda_hat": g.epsilon, "theta_hat": np.ones((3, 1)),
            "sigma_hat": g.gamma_sigma, "q_hat": np.ones(3)}


def _exact_step(state: dict, rates: dict, leakages: dict, h: float) -> dict:
    """x(t + h) of dx/dt = a - lam x with a held: x + rate (1 - e^{-lam h}) / lam, where
    rate = a - lam x is the right-hand side at t (the projection's zeros stay zeros)."""
    return {key: state[key] + rate * (-np.expm1(-leakages[key] * h) / leakages[key])
            for key, rate in rates.items()}


class AfftcController:
    """The AFFTC law with a choice of backlash inverse (smooth = the paper's)."""

    def __init__(self, gains: AfftcGains, inverse: str = "smooth", kernel: bool = False):
        self.gains = gains
        #: why the compiled kernel was asked for but is not used ("" otherwise)
        self.kernel_note = ""
        self._native: _NativeAfftc | None = None
        # the compiled step advances the adaptive laws by forward Euler only
        if kernel and not gains.exact_adaptation:
            lib, why = ckernel.load(KERNEL_SOURCE)
            if lib is None:
                self.kernel_note = f"compiled controller kernel unavailable ({why}); using numpy"
            else:
                self._native = _NativeAfftc(lib, gains, inverse)
        if inverse == "smooth":
            self.inverse = SmoothInverse(gains.p)
        elif inverse == "nonsmooth":
            self.inverse = NonsmoothInverse()
        elif inverse == "none":
            self.inverse = NoInverse(gains.p)
        else:
            raise ValueError(f"unknown backlash inverse {inverse!r}")
        self.sensors = Measurements(gains.differentiate)
        self.pi_rate_of = BackwardDifference()
        self.reset(0.0)

    def reset(self, t0: float) -> None:
        g = self.gains
        self.t0 = float(t0)
        self.state = {
            "lambda_hat": np.zeros(3),
            "theta_hat": g.theta_init.copy(),
            "sigma_hat": np.zeros(3),
            "q_hat": g.q_init.copy(),
        }
        self.sensors.reset()
        self.pi_rate_of.reset()
        self.inverse.reset()
        self.command = np.zeros(3)
        self.pi = np.zeros(3)
        self.pi_rate = np.zeros(3)
        self.s = np.zeros(3)
        if self._native is not None:
            self._native.reset(self)

    @property
    def kernel_in_use(self) -> str:
        """"compiled" or "numpy": the fast path this controller runs."""
        return "numpy" if self._native is None else "compiled"

    def step(self, t: float, h: float, meas: np.ndarray) -> None:
        if self._native is not None:
            self._native.step(self, t, h, meas)
            return
        g, st = self.gains, self.state
        pos, vel, slope, slope_rate = self.sensors.update(t, meas)
        s = vel + g.c_pi_length * slope                                   # s_j
        # eqs. (55)-(56): the basis of a_j = [d_z, e_z, f_z, j_t, j_zt] depends on its sum
        # only, summed in the order fuzzy_basis sums a_j (the same values)
        eps = fuzzy_basis_of_sum(slope.sum() + vel + slope_rate)
        eps_sq = np.einsum("jl,jl->j", eps, eps)                          # eps^T eps in [1/5, 1]
        four_iota_eps_sq = g.four_iota * eps_sq
        r = r_of_t(t, g.r_decay)
        y = _upsilon(s, st["sigma_hat"], r, st["lambda_hat"], four_iota_eps_sq,
                     g.mass_c_pi_length * slope_rate, g.two_k * vel)      # eqs. (25)-(27)
        pi = -st["q_hat"] * y                                             # eq. (24)
        pi_rate = self.pi_rate_of(t, pi)
        w, gr, gl = self.inverse(pi, pi_rate, st["theta_hat"])           # eqs. (10)-(12)
        rates = _adaptive_rates(g, st, s, y, w, gr, gl, four_iota_eps_sq)
        if g.exact_adaptation:
            st.update(_exact_step(st, rates, _leakages(g), h))
        else:
            for key, rate in rates.items():                               # forward Euler
                st[key] = st[key] + h * rate
        st["theta_hat"] = _clip(st["theta_hat"], g.theta_min, g.theta_max)    # eq. (40)
        self.command, self.pi, self.pi_rate, self.s = w, pi, pi_rate, s

    def write_outputs(self, out: np.ndarray) -> None:
        """The command, then the monitors (the FMU's 30 outputs, in order) into ``out``."""
        if self._native is not None:
            out[:] = self._native.out
        else:
            out[:3], out[3:] = self.command, self.monitors()

    def monitors(self) -> np.ndarray:
        if self._native is not None:
            return self._native.out[3:].copy()
        st = self.state
        out = np.concatenate([self.pi, self.pi_rate, self.s, st["lambda_hat"],
                              st["theta_hat"][:, 0], st["theta_hat"][:, 1],
                              st["theta_hat"][:, 2], st["sigma_hat"], st["q_hat"]])
        assert out.size == len(MONITOR_NAMES)
        return out


# ---------------------------------------------------------------------- compiled kernel
#: The C source of the compiled AFFTC step; its library is found or built by ckernel.
KERNEL_SOURCE = Path(__file__).resolve().parent / "kernel.c"

_INVERSES = {"smooth": 0, "nonsmooth": 1, "none": 2}


class _AfftcContext(ctypes.Structure):
    """Mirror of ``afftc_ctx`` in controller/kernel.c."""

    _fields_ = [(name, ctypes.c_long) for name in
                ("inverse", "differentiate", "have_t_prev", "have_pi_prev")] \
        + [(name, ctypes.c_double) for name in ("c_pi_length", "mass_c_pi_length", "r_decay")] \
        + [(name, ctypes.c_double * 3) for name in
           ("two_k", "z", "epsilon", "delta", "gamma", "gamma_sigma", "four_iota", "p",
            "limit")] \
        + [(name, ctypes.c_double * 9) for name in ("theta_min", "theta_max")] \
        + [("lambda_hat", ctypes.c_double * 3), ("theta_hat", ctypes.c_double * 9),
           ("sigma_hat", ctypes.c_double * 3), ("q_hat", ctypes.c_double * 3),
           ("t_prev", ctypes.c_double), ("pos_prev", ctypes.c_double * 3),
           ("slope_prev", ctypes.c_double * 3), ("pi_t_prev", ctypes.c_double),
           ("pi_prev", ctypes.c_double * 3), ("gr_prev", ctypes.c_double * 3),
           ("meas", ctypes.c_double * 12), ("out", ctypes.c_double * 30)]


class _NativeAfftc:
    """The compiled step of one AfftcController; its state lives in the C context, and
    ``reset``/``step`` copy it to the controller's numpy attributes."""

    def __init__(self, lib, g: AfftcGains, inverse: str) -> None:
        lib.afftc_step.restype = ctypes.c_long
        lib.afftc_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double]
        self.call = lib.afftc_step
        self.ctx = c = _AfftcContext()
        self.address = ctypes.addressof(c)
        c.inverse, c.differentiate = _INVERSES[inverse], int(g.differentiate)
        c.c_pi_length, c.mass_c_pi_length, c.r_decay = (g.c_pi_length, g.mass_c_pi_length,
                                                        g.r_decay)
        for name, value in (("two_k", g.two_k), ("z", g.z), ("epsilon", g.epsilon),
                            ("delta", g.delta), ("gamma", g.gamma),
                            ("gamma_sigma", g.gamma_sigma), ("four_iota", g.four_iota),
                            ("p", g.p), ("limit", 40.0 / np.asarray(g.p, dtype=float)),
                            ("theta_min", g.theta_min), ("theta_max", g.theta_max)):
            getattr(c, name)[:] = np.asarray(value, dtype=float).ravel().tolist()
        self.meas = np.ctypeslib.as_array(c.meas)
        self.out = np.ctypeslib.as_array(c.out)
        # the estimates as numpy views of the context: ctl.state holds these
        self.views = {"lambda_hat": np.ctypeslib.as_array(c.lambda_hat),
                      "theta_hat": np.ctypeslib.as_array(c.theta_hat).reshape(3, 3),
                      "sigma_hat": np.ctypeslib.as_array(c.sigma_hat),
                      "q_hat": np.ctypeslib.as_array(c.q_hat)}

    def reset(self, ctl: "AfftcController") -> None:
        c = self.ctx
        c.have_t_prev = c.have_pi_prev = 0
        c.gr_prev[:] = [0.5, 0.5, 0.5]
        self._adopt(ctl.state)
        v, out = self.views, self.out         # the monitors of the initial estimates
        out[:12] = 0.0
        out[12:15], out[24:27], out[27:30] = v["lambda_hat"], v["sigma_hat"], v["q_hat"]
        out[15:24] = v["theta_hat"].T.ravel()

    def _adopt(self, state: dict) -> None:
        """Make ``state``'s entries the context's views (copying values set from outside)."""
        for key, view in self.views.items():
            if state[key] is not view:
                view[...] = state[key]
                state[key] = view

    def step(self, ctl: "AfftcController", t: float, h: float, meas) -> None:
        self._adopt(ctl.state)
        self.meas[:] = meas
        bad = self.call(self.address, t, h)
        if bad:
            raise ValueError(f"non-finite measurement at t = {t!r}: "
                             f"{MEASUREMENT_NAMES[bad - 1]}")
        out = self.out[:12].copy()              # one copy, four views of it
        ctl.command, ctl.pi, ctl.pi_rate, ctl.s = out[0:3], out[3:6], out[6:9], out[9:12]
