"""Riser-vessel plant parameters (paper section IV), paper values as defaults.

``RiserParameters`` is one frozen object; ``validate()`` checks every field and raises
``ParameterError`` naming the first bad one. ``PARAMETER_TABLE`` lists every field with its
default, unit and meaning, so an FMU slave can register its variables from it.

Valid values: every real parameter is finite and no subnormal number (a nonzero value
below 2.2e-308 in magnitude is no physical value, and its reciprocal overflows); the
physical parameters of :data:`RANGES` lie in their range (positive, with a floor for the
masses, and an upper bound for the stiffnesses and sizes, so that no stiffness term
EI/dz^4, EA/dz^2 overflows and the masses per node stay normal numbers);
``RiserModel`` also refuses parameters whose explicit stability limit is below
:data:`MIN_INTERNAL_STEP`, naming the parameter that sets it (plant/README.md).
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass


#: the finest grid accepted (dz = 0.1 m on the paper's riser); a finer one would take
#: days to run and gigabytes to hold, and is most likely a typing error
MAX_SEGMENTS = 10_000
#: the smallest internal step the plant takes (s): ten million internal steps per
#: simulated second; a smaller stability limit comes from a stiffness, a mass or a grid
#: no riser has, and the run would not end
MIN_INTERNAL_STEP = 1e-7
#: the smallest normal double: a nonzero magnitude below it is subnormal
_SMALLEST_NORMAL = 2.2250738585072014e-308
#: (low, high, unit) of the physical parameters, both ends included; ``low`` 0 means
#: "positive" (0 itself refused). Wide around any riser and vessel of practice (the
#: paper's values are L = 1000, rho = 108, T = 2.75e8, EA = 3.92e8, EI = 1.22e5,
#: m = 9.6e6) and narrow enough for double precision on the finest grid.
RANGES: dict[str, tuple[float, float, str]] = {
    "L": (1.0, 1e5, "m"),
    "rho": (1e-3, 1e6, "kg/m"),
    "T": (0.0, 1e12, "N"),
    "EA": (0.0, 1e13, "N"),
    "EI": (0.0, 1e13, "N.m2"),
    "m": (1.0, 1e12, "kg"),
    "water_density": (1e-3, 1e5, "kg/m3"),
    "outer_diameter": (1e-3, 1e3, "m"),
}


class ParameterError(ValueError):
    """A parameter value is not acceptable; ``name`` is its FMI name, ``value`` the value."""

    def __init__(self, name: str, value: object, reason: str) -> None:
        self.name = name
        self.value = value
        self.reason = reason
        super().__init__(f"parameter {name!r} = {value!r}: {reason}")


@dataclass(frozen=True)
class RiserParameters:
    """Physical, scenario and numerical parameters of the riser-vessel plant (SI units)."""

    # riser and vessel, paper section IV
    L: float = 1000.0           # riser length, m
    rho: float = 108.0          # mass per unit length, kg/m
    T: float = 2.75e8           # tension, N
    EA: float = 3.92e8          # axial stiffness, N
    EI: float = 1.22e5          # bending stiffness, N m^2
    m: float = 9.6e6            # vessel mass, kg
    n_segments: int = 20        # grid segments (paper: dz = 50 m)
    # scenario
    initial_tip_offset: float = 4.0          # d = e = f = offset * z / L at t = 0, velocities 0
    vessel_disturbance: float = 1.0          # scale of Gamma (1 = paper, 0 = off)
    model_uncertainty: float = 0.1           # the 0.1 in Theta (0 = off)
    current_load: float = 1.0                # scale of Phi (0 = off)
    # ocean current (Morison drag), plant/README.md
    water_density: float = 1025.0            # kg/m^3
    drag_coefficient: float = 1.2            # C_D, 1
    outer_diameter: float = 0.5              # hydrodynamic diameter, m
    current_speed_surface: float = 1.0       # mean current at z = L, m/s
    current_speed_seabed: float = 0.2        # mean current at z = 0, m/s
    current_oscillation: float = 0.3         # amplitude of the uniform oscillating part, m/s
    current_period: float = 30.0             # period of the oscillating part, s
    current_heading: float = 0.7853981633974483  # direction in the d-e plane from d, rad
    drag_relative_velocity: float = 0.0      # 0: drag of the current alone, Phi(z, t);
    #                                          1: Morison drag of the relative velocity
    # numerics
    stability_safety: float = 0.8            # internal dt = safety * explicit stability limit
    integrator: int = 0                      # 0: explicit velocity Verlet; 1: IMEX, the
    #                                          linear stiffness implicit (plant/README.md)
    implicit_step: float = 0.03              # largest internal step of the IMEX integrator, s
    kernel: int = 1                          # 1: the compiled kernel (plant/kernel.c),
    #                                          0: the numpy reference (plant/README.md)

    def validate(self) -> None:
        """Raise ``ParameterError`` naming the first field that is not acceptable."""
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name == "n_segments":
                if isinstance(value, bool) or not isinstance(value, numbers.Integral):
                    raise ParameterError(f.name, value, "must be an integer")
                if not 2 <= value <= MAX_SEGMENTS:
                    raise ParameterError(f.name, value,
                                         f"must be an integer from 2 to {MAX_SEGMENTS}")
                continue
            if f.name == "kernel":
                if isinstance(value, bool) or not isinstance(value, numbers.Integral) \
                        or value not in KERNELS:
                    raise ParameterError(f.name, value, "must be 0 (numpy) or 1 (compiled)")
                continue
            if f.name == "integrator":
                if isinstance(value, bool) or not isinstance(value, numbers.Integral) \
                        or value not in INTEGRATORS:
                    raise ParameterError(f.name, value, "must be 0 (explicit) or 1 (IMEX)")
                continue
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ParameterError(f.name, value, "must be a real number")
            if not math.isfinite(value):
                raise ParameterError(f.name, value, "must be finite")
            if f.name in _POSITIVE and not value > 0:
                raise ParameterError(f.name, value, "must be positive")
            if value != 0 and abs(value) < _SMALLEST_NORMAL:
                raise ParameterError(f.name, value, "is a subnormal number (nonzero, "
                                     "below 2.2e-308 in magnitude), no physical value")
            if f.name in RANGES:
                low, high, unit = RANGES[f.name]
                if not low <= value <= high:
                    ends = (f"must be positive and at most {high:g} {unit}" if low == 0
                            else f"must be from {low:g} to {high:g} {unit}")
                    raise ParameterError(f.name, value, ends)
        if not self.drag_coefficient >= 0:
            raise ParameterError("drag_coefficient", self.drag_coefficient, "must be >= 0")
        if not 0 <= self.drag_relative_velocity <= 1:
            raise ParameterError("drag_relative_velocity", self.drag_relative_velocity,
                                 "must be in [0, 1]")
        if not 0 < self.stability_safety <= 1:
            raise ParameterError("stability_safety", self.stability_safety,
                                 "must be in (0, 1]")


_POSITIVE = frozenset({"L", "rho", "T", "EA", "EI", "m", "water_density", "outer_diameter",
                       "current_period", "implicit_step"})

#: Values of the ``integrator`` parameter.
EXPLICIT, IMEX = 0, 1
INTEGRATORS = {EXPLICIT: "explicit velocity Verlet", IMEX: "IMEX (implicit linear stiffness)"}

#: Values of the ``kernel`` parameter.
NUMPY_KERNEL, COMPILED_KERNEL = 0, 1
KERNELS = {NUMPY_KERNEL: "numpy reference", COMPILED_KERNEL: "compiled C kernel"}

_UNITS_AND_MEANING: dict[str, tuple[str, str]] = {
    "L": ("m", "riser length"),
    "rho": ("kg/m", "riser mass per unit length"),
    "T": ("N", "riser tension"),
    "EA": ("N", "axial stiffness"),
    "EI": ("N.m2", "bending stiffness"),
    "m": ("kg", "vessel mass"),
    "n_segments": ("1", "number of grid segments along the riser"),
    "initial_tip_offset": ("m", "initial tip offset, d = e = f = offset z/L at t = 0"),
    "vessel_disturbance": ("1", "scale of the vessel disturbance Gamma (1 = paper, 0 = off)"),
    "model_uncertainty": ("1", "factor of the model uncertainty Theta (paper 0.1, 0 = off)"),
    "current_load": ("1", "scale of the distributed current load Phi (0 = off)"),
    "water_density": ("kg/m3", "sea water density"),
    "drag_coefficient": ("1", "Morison drag coefficient C_D"),
    "outer_diameter": ("m", "riser hydrodynamic outer diameter"),
    "current_speed_surface": ("m/s", "mean current speed at the vessel, z = L"),
    "current_speed_seabed": ("m/s", "mean current speed at the seabed, z = 0"),
    "current_oscillation": ("m/s", "amplitude of the oscillating part of the current"),
    "current_period": ("s", "period of the oscillating part of the current"),
    "current_heading": ("rad", "current direction in the d-e plane, from the d axis"),
    "drag_relative_velocity": ("1", "weight a of the riser velocity in the drag's relative "
                               "velocity U - a v (0 = current alone, 1 = full Morison)"),
    "stability_safety": ("1", "internal step as a fraction of the stability limit of the "
                         "explicitly treated forces"),
    "integrator": ("1", "time integrator: 0 = explicit velocity Verlet, 1 = IMEX (linear "
                   "stiffness implicit midpoint, nonlinear remainder explicit)"),
    "implicit_step": ("s", "largest internal step of the IMEX integrator (accuracy bound)"),
    "kernel": ("1", "fast path: 1 = compiled C kernel (numpy if none can be loaded), "
               "0 = numpy reference"),
}

#: (fmi_name, default, unit, description) for every plant parameter, in field order.
PARAMETER_TABLE: list[tuple[str, float | int, str, str]] = [
    (f.name, f.default, *_UNITS_AND_MEANING[f.name])
    for f in dataclasses.fields(RiserParameters)
]
