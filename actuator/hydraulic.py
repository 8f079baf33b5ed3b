"""The hydraulic actuator per direction: backlash, faults, motor lag, saturation, stuck.

Per communication step [t, t + h] with the command w held:

1. b      <- play(b, w)                                       eq. (8)
2. target  = eta(t+h) b + u_fault(t+h)                        eq. (16)
3. x      <- target + (x - target) exp(-h / T_lag)            exact first-order lag
4. y       = clip(x, -limit, limit)       if limit > 0        saturation
5. force   = y, or the frozen value while the stuck fault is active.

All operations are elementwise over the directions d, e, f.
"""
from __future__ import annotations

import ctypes
import math
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike

import ckernel

from .backlash import play
from .parameters import DIRECTIONS, ActuatorParameters, fields

#: The C source of the compiled step; its library is found or built by ckernel.
KERNEL_SOURCE = Path(__file__).resolve().parent / "kernel.c"


_NEVER = np.zeros(len(DIRECTIONS), dtype=bool)   # the latched mask with the fault off
_NEVER.setflags(write=False)


def _as_command(command: ArrayLike) -> np.ndarray:
    """A finite command of shape (3,); ValueError naming the bad entry (command_d, ...)."""
    try:
        w = np.array(command, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"command = {command!r}: must be 3 numbers (d, e, f)") from None
    if w.shape != (len(DIRECTIONS),):
        raise ValueError(f"command = {command!r}: must be 3 numbers (d, e, f)")
    finite = np.isfinite(w)
    if not finite.all():
        k = int(np.argmin(finite))  # first non-finite entry
        raise ValueError(f"command_{DIRECTIONS[k]} = {float(w[k])!r}: must be finite")
    return w


class Actuator:
    """State and step of the three hydraulic actuators (directions d, e, f).

    Outputs ``force`` (u, N), ``backlash`` (b, N) and time ``t`` always refer to the last
    communication point. Parameters may be changed between steps with ``set_parameters``;
    a change acts from the next step on (the outputs at the current time stay as they are).

    Stuck fault: it is *active* at a communication point t_k when stuck = 1 and
    t_k >= stuck_start. The output is frozen at its value at the first communication point
    at which the fault is active, and held while it stays active:
    - reached by ``step`` or ``reset``: the value computed (healthy) at that point;
    - switched on by ``set_parameters`` at time t with stuck_start <= t: the output at t,
      so the next step already returns it.
    Backlash and lag keep evolving underneath; switching the fault off (stuck = 0 or a
    later stuck_start) lets the output follow them again from the next step.
    """

    def __init__(self, params: ActuatorParameters | None = None, kernel: bool = False) -> None:
        self._params = ActuatorParameters() if params is None else params
        #: why the compiled kernel was asked for but is not used ("" otherwise)
        self.kernel_note = ""
        self._native: _NativeActuator | None = None
        if kernel:
            lib, why = ckernel.load(KERNEL_SOURCE)
            if lib is None:
                self.kernel_note = f"compiled actuator kernel unavailable ({why}); using numpy"
            else:
                self._native = _NativeActuator(lib)
        # _decay holds exp(-h / T) for the step size _decay_h and the time constants
        # _decay_T (the parameters' read-only array itself, replaced with the parameters)
        self._decay_h, self._decay_T = np.nan, None
        self._decay = np.zeros(len(DIRECTIONS))
        self._note_switches()
        self.reset()

    def _note_switches(self) -> None:
        """Which stages any direction uses: an unused stage is skipped on the hot path."""
        p = self._params
        self._lagged = p.lag_time_constant > 0
        self._any_lag = bool(self._lagged.any())
        self._any_limit = bool(p.force_limit.any())
        self._any_stuck = bool((p.stuck == 1).any())

    # -- outputs -----------------------------------------------------------------------
    @property
    def force(self) -> np.ndarray:
        """u per direction at time t, N (a copy)."""
        if self._native is not None and self._native.holds_state:
            return self._native.force.copy()
        return self._force.copy()

    @property
    def backlash(self) -> np.ndarray:
        """b, the backlash output before faults, per direction at time t, N (a copy)."""
        if self._native is not None and self._native.holds_state:
            return self._native.b.copy()
        return self._b.copy()

    def write_outputs(self, out: np.ndarray) -> None:
        """u then b per direction (6 values, the FMU's output order) into ``out``."""
        if self._native is not None and self._native.holds_state:
            out[:3], out[3:] = self._native.force, self._native.b
        else:
            out[:3], out[3:] = self._force, self._b

    @property
    def t(self) -> float:
        """Time of the last communication point, s."""
        if self._native is not None and self._native.holds_state:
            return self._native.ctx.t
        return self._t

    @property
    def kernel_in_use(self) -> str:
        """"compiled" or "numpy": the fast path this actuator runs."""
        return "numpy" if self._native is None else "compiled"

    @property
    def params(self) -> ActuatorParameters:
        return self._params

    # -- state changes -----------------------------------------------------------------
    def set_parameters(self, params: ActuatorParameters) -> None:
        """Use new parameters from the next step on (states b and lag are kept)."""
        if not isinstance(params, ActuatorParameters):
            raise TypeError(f"params must be ActuatorParameters, not {type(params).__name__}")
        if self._native is not None:
            self._native.pull(self)
        self._params = params
        self._note_switches()
        self._frozen, self._latched = self._stuck(self._force, self._t)
        if self._native is not None:
            self._native.push(self)

    def reset(self, t0: float = 0.0, command: ArrayLike = (0.0, 0.0, 0.0)) -> None:
        """Start at time t0 with the command held since long before.

        b = play(0, command); the lag starts at rest at its target (no transient);
        the outputs are valid at t0.
        """
        t0 = float(t0)
        if not np.isfinite(t0):
            raise ValueError(f"reset: t0 = {t0!r}: must be finite")
        w = _as_command(command)
        p = self._params
        b = play(0.0, w, p.slope, p.gap_right, p.gap_left)  # eq. (8)
        x = self._target(b, t0)
        self._latched = np.zeros(len(DIRECTIONS), dtype=bool)
        self._frozen = np.zeros(len(DIRECTIONS))
        self._commit(t0, b, x)
        if self._native is not None:
            self._native.push(self)

    def step(self, command: ArrayLike, h: float, *, t_start: float | None = None) -> None:
        """Advance over [t, t + h] with ``command`` held; outputs are then those at t + h.

        ``t_start`` (optional) is the time at the start of the step as the host counts it
        (an FMU's currentCommunicationPoint), so that time-triggered faults use the host's
        clock rather than a sum of step sizes. The state changes only if the step succeeds.
        """
        h = float(h)
        if not (math.isfinite(h) and h > 0):
            raise ValueError(f"step: communication step h = {h!r}: must be positive and finite")
        t = self.t if t_start is None else float(t_start)
        if not math.isfinite(t):
            raise ValueError(f"step: t_start = {t!r}: must be finite")
        if self._native is not None:
            self._native.step(command, t, h)
            return
        w = _as_command(command)
        p = self._params
        t_new = t + h
        b = play(self._b, w, p.slope, p.gap_right, p.gap_left)  # eq. (8)
        target = self._target(b, t_new)                         # eq. (16)
        x = self._lag(self._x, target, h)
        self._commit(t_new, b, x)

    # -- the chain, elementwise over directions -----------------------------------------
    def _target(self, b: np.ndarray, t: float) -> np.ndarray:
        """eq. (16): u = eta b + u_fault, each fault healthy before its start time."""
        p = self._params
        eta = np.where(t >= p.effectiveness_start, p.effectiveness, 1.0)
        u_fault = np.where(t >= p.fault_start,
                           p.fault_amplitude * np.sin(p.fault_frequency * t), 0.0)
        return eta * b + u_fault

    def _lag(self, x: np.ndarray, target: np.ndarray, h: float) -> np.ndarray:
        """x' = (target - x) / T integrated exactly for the held target; T = 0: x = target."""
        if not self._any_lag:
            return target
        T = self._params.lag_time_constant
        lagged = self._lagged
        if h != self._decay_h or T is not self._decay_T:
            # exp(-h/T) underflows to 0 for T << h: that is the exact limit, not an error.
            with np.errstate(over="ignore", under="ignore"):
                self._decay = np.exp(-h / np.where(lagged, T, 1.0))
            self._decay_h, self._decay_T = h, T
        with np.errstate(under="ignore"):
            moved = target + (x - target) * self._decay
        return np.where(lagged, moved, target)

    def _saturate(self, x: np.ndarray) -> np.ndarray:
        if not self._any_limit:
            return x
        limit = self._params.force_limit
        return np.where(limit > 0, np.clip(x, -limit, limit), x)

    def _stuck(self, y: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(frozen values, latched mask) at communication point t with output y."""
        if not self._any_stuck:
            return self._frozen, _NEVER             # no direction can be stuck
        p = self._params
        active = (p.stuck == 1) & (t >= p.stuck_start)
        frozen = np.where(active & ~self._latched, y, self._frozen)
        return frozen, active

    def _commit(self, t: float, b: np.ndarray, x: np.ndarray) -> None:
        y = self._saturate(x)
        frozen, latched = self._stuck(y, t)
        force = np.where(latched, frozen, y) if self._any_stuck else y
        finite = np.isfinite(force)
        if not finite.all():
            k = int(np.argmin(finite))  # first non-finite entry
            raise ValueError(f"force_{DIRECTIONS[k]} = {float(force[k])!r}: not finite "
                             f"(command too large for the parameters?)")
        self._t, self._b, self._x = t, b, x
        self._frozen, self._latched, self._force = frozen, latched, force


class _ActuatorContext(ctypes.Structure):
    """Mirror of ``actuator_ctx`` in actuator/kernel.c."""

    _fields_ = [(name, ctypes.c_double * 3) for name in fields()] \
        + [("decay_h", ctypes.c_double), ("decay", ctypes.c_double * 3),
           ("t", ctypes.c_double)] \
        + [(name, ctypes.c_double * 3) for name in
           ("b", "x", "frozen", "latched", "force", "command")]


class _NativeActuator:
    """The compiled step of one Actuator. After a compiled step the state lives in the
    context (``holds_state``); ``pull`` copies it back before a numpy method changes it and
    ``push`` copies the result in."""

    def __init__(self, lib) -> None:
        lib.actuator_step.restype = ctypes.c_long
        lib.actuator_step.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double]
        self.call = lib.actuator_step
        self.ctx = c = _ActuatorContext()
        self.address = ctypes.addressof(c)
        self.view = {name: np.ctypeslib.as_array(getattr(c, name))
                     for name in ("b", "x", "frozen", "latched", "force", "command")}
        self.b, self.force, self.command = self.view["b"], self.view["force"], self.view["command"]
        self.holds_state = False

    def push(self, act: "Actuator") -> None:
        c, p = self.ctx, act._params
        for name in fields():
            getattr(c, name)[:] = getattr(p, name).tolist()
        c.decay_h = float("nan")
        c.t = act._t
        for name in ("b", "x", "frozen", "force"):
            self.view[name][:] = getattr(act, "_" + name)
        self.view["latched"][:] = act._latched
        self.holds_state = False

    def pull(self, act: "Actuator") -> None:
        if not self.holds_state:
            return
        act._t = self.ctx.t
        for name in ("b", "x", "frozen", "force"):
            setattr(act, "_" + name, self.view[name].copy())
        act._latched = self.view["latched"] != 0.0
        self.holds_state = False

    def step(self, command, t: float, h: float) -> None:
        try:
            self.command[:] = command
        except (TypeError, ValueError):
            _as_command(command)     # raises its error
            raise
        bad = self.call(self.address, t, h)
        if bad:
            if bad > 10:
                _as_command(self.command)   # raises naming the non-finite command
            k = bad - 1
            raise ValueError(f"force_{DIRECTIONS[k]}: not finite "
                             f"(command too large for the parameters?)")
        self.holds_state = True
