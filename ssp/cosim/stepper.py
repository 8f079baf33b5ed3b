"""The compiled step loop: the built-in algorithms' steps in C (``stepper.c``), a
segment of communication steps per call.

It applies when every unit is a :class:`ssp.cosim.units.RealUnit` whose three step
calls are the FMU library's own functions (FMI 2.0 co-simulation, in process: not an
isolated FMU, whose calls go through a worker) and the algorithm is exactly
:class:`ssp.cosim.algorithms.GaussSeidel` or :class:`ssp.cosim.algorithms.Jacobi` (a
subclass may change ``step``: it keeps the Python loop), and ``Settings.compiled_loop``
is on. Everything else runs the Python loop, unchanged.

Per step the C makes the calls of the Python algorithm in the same order with the same
arguments (the same value-reference arrays, the inputs gathered from the signal vector
by the same indices, the connected or the recorded outputs read into the same columns),
so the results are bit-identical. It returns to Python at the end of a segment and at
the first call that needs Python: a status other than fmi2OK (the unit's handlers then
act as in the Python loop, and a warning or an FMU's request to end the simulation
resumes the loop after that call) or a non-finite output (``check_finite`` raises the
error of the Python loop). Each recorded step's signal vector lands in a row of
``rows``; the execution hands the rows to the observers after the call.

Without a C compiler (and no library in the cache) the Python loop runs and
:func:`compiled_loop` says why once (``note``).
"""
from __future__ import annotations

import ctypes
from pathlib import Path

import numpy as np

import ckernel

from .algorithms import GaussSeidel, Jacobi
from .units import RealUnit

SOURCE = Path(__file__).with_name("stepper.c")
#: steps of one call at most: a signal (Ctrl-C) is acted on between calls, within a
#: few hundred steps, and the row block stays small
SEGMENT_STEPS = 256
#: wall seconds of one call at most (then it returns after the step it is in): slow FMUs
#: still stream their rows (ssp.cosim.observers.FLUSH_SECONDS) and see a signal acted
#: on within this time of their step's end
SEGMENT_SECONDS = 0.05
# what the C reports it stopped at (stepper.c's WHAT_*)
SET, STEP, GET, NONFINITE = 0, 1, 2, 3


class _Unit(ctypes.Structure):
    """stepper.c's cosim_unit."""

    _fields_ = [("component", ctypes.c_void_p), ("set_real", ctypes.c_void_p),
                ("do_step", ctypes.c_void_p), ("get_real", ctypes.c_void_p),
                ("in_vr", ctypes.c_void_p), ("in_src", ctypes.c_void_p),
                ("u", ctypes.c_void_p), ("n_in", ctypes.c_size_t),
                ("out_vr", ctypes.c_void_p), ("out", ctypes.c_void_p),
                ("n_link", ctypes.c_size_t), ("n_record", ctypes.c_size_t),
                ("n_out", ctypes.c_size_t)]


class Stop(ctypes.Structure):
    """stepper.c's cosim_stop: where and why a call ended before its last step."""

    _fields_ = [("k", ctypes.c_int), ("pos", ctypes.c_int), ("unit", ctypes.c_int),
                ("what", ctypes.c_int), ("status", ctypes.c_int), ("rows", ctypes.c_int),
                ("done", ctypes.c_int)]


def _library():
    """(the loaded stepper library with its signature set, or None, why not)."""
    lib, why = ckernel.load(SOURCE)
    if lib is not None:  # the same signature each time: harmless in concurrent runs
        p = ctypes.c_void_p
        lib.cosim_segment.argtypes = [p, ctypes.c_int, ctypes.c_int, p, ctypes.c_int, p, p,
                                      p, ctypes.c_int, ctypes.c_int, ctypes.c_int,
                                      ctypes.c_double, p, ctypes.POINTER(Stop)]
        lib.cosim_segment.restype = ctypes.c_int
    return lib, why


def _address(function) -> int:
    return ctypes.cast(function, ctypes.c_void_p).value


def _in_process(unit) -> bool:
    """A RealUnit whose step calls are its FMU library's C functions."""
    return type(unit) is RealUnit and all(
        isinstance(f, ctypes._CFuncPtr) for f in (unit._set_real, unit._do_step,
                                                  unit._get_real))


def applies(algorithm, units) -> bool:
    """Whether the compiled loop runs ``algorithm`` (after ``bind_calls``)."""
    return type(algorithm) in (GaussSeidel, Jacobi) and all(map(_in_process, units))


class Stepper:
    """The compiled loop of one run: the units of ``algorithm`` (in its stepping order)
    with their buffers, the clock and the row block.

    :meth:`run` steps from ``k`` (the call at ``pos`` of it) to ``k_end``, or for
    ``SEGMENT_SECONDS``, and returns the :class:`Stop`; ``rows[:stop.rows]`` then holds
    the signal vectors of the recorded steps it completed (the caller takes them and
    sets ``stop.rows`` to 0)."""

    def __init__(self, lib, algorithm, y: np.ndarray, times: np.ndarray, steps: np.ndarray,
                 record_at: np.ndarray):
        self.units = list(algorithm.units)
        self._lib = lib
        self._jacobi = int(type(algorithm) is Jacobi)
        self._y = y
        self._times = np.ascontiguousarray(times, dtype=np.float64)
        self.steps = np.ascontiguousarray(steps, dtype=np.float64)
        self._record_at = np.ascontiguousarray(record_at, dtype=np.uint8)
        self.rows = np.empty((SEGMENT_STEPS, len(y)))
        self._table = (_Unit * len(self.units))()
        for entry, unit in zip(self._table, self.units):
            entry.component = unit.component
            entry.set_real = _address(unit._set_real)
            entry.do_step = _address(unit._do_step)
            entry.get_real = _address(unit._get_real)
            entry.in_vr = ctypes.addressof(unit.in_vr)
            entry.in_src = unit.in_src.ctypes.data
            entry.u = unit.u.ctypes.data
            entry.n_in = unit.n_in
            entry.out_vr = ctypes.addressof(unit.out_vr)
            entry.out = unit.out_view.ctypes.data
            entry.n_link, entry.n_record = unit.n_link, unit.n_record
            entry.n_out = len(unit.out_view)
        self.stop = Stop()
        self._args = (ctypes.addressof(self._table), len(self.units), self._jacobi,
                      y.ctypes.data, len(y), self._times.ctypes.data, self.steps.ctypes.data,
                      self._record_at.ctypes.data)

    def run(self, k: int, pos: int, k_end: int) -> Stop:
        if k_end - k > SEGMENT_STEPS:
            raise ValueError(f"a segment of {k_end - k} steps: at most {SEGMENT_STEPS}")
        self._lib.cosim_segment(*self._args, k, pos, k_end, SEGMENT_SECONDS,
                                self.rows.ctypes.data, ctypes.byref(self.stop))
        return self.stop


def compiled_loop(execution, record_at) -> tuple[Stepper | None, str]:
    """(the :class:`Stepper` of ``execution``'s run, "") when the compiled loop applies
    (:func:`applies`, after ``bind_calls``) and compiles; else (None, why not: "" when
    it does not apply or is switched off)."""
    if not execution.settings.compiled_loop:
        return None, ""
    if not applies(execution.algorithm, execution.algorithm.units):
        return None, ""
    lib, why = _library()
    if lib is None:
        return None, f"compiled step loop unavailable ({why}); stepping in Python"
    return Stepper(lib, execution.algorithm, execution.y, execution.times,
                   np.diff(execution.times), record_at), ""
