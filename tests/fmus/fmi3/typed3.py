"""Test FMU (FMI 3.0, pythonfmu3): the FMI 3.0 types pythonfmu3 offers, an array, units.

Parameters v0 (km/h, default 36) and a (km/h per s, default 3.6). After doStep(t, h),
with t1 = t + h:
    speed  = v0 + a t1              Float64 output in km/h
    dist   = dist + h vin           Float64 output in m, integrating the input vin (m/s)
    c32    = i32 + 1                Int32;  c64 = 2 i64 (Int64);  cu64 = u64 + 1 (UInt64)
    flag   = not b                  Boolean
    text   = s + "3"                String
    vout   = vin_arr * [1, 2, 3] + t1   Float64 array [3], from the input array vin_arr
    mode   = off, slow, fast, off, ... by step count (Enumeration Mode: 10, 20, 30)
    gear   = the item after gear_in (Enumeration Gear: park 0, drive 1, reverse 2)
After exitInitializationMode the same at t1 = t0 with dist = 0 and mode = off.

pythonfmu3 0.3.4 reads and sets an Enumeration through its Int64 getter and setter,
which ask for the variable's dimensions and size, which an Enumeration lacks:
``_enumeration`` gives it none and size 1.
The array input needs an explicit setter: pythonfmu3 0.3.4 reshapes with
np.reshape(v, newshape=...), which numpy 2.4 no longer accepts.
"""
from enum import Enum

import numpy as np
from pythonfmu3 import (Boolean, Dimension, Enumeration, EnumerationType, Fmi3Causality,
                        Fmi3Slave, Fmi3Variability, Float64, Int32, Int64, String, UInt64,
                        Unit)

OUT = Fmi3Causality.output
IN = Fmi3Causality.input
Mode = Enum("Mode", {"off": 10, "slow": 20, "fast": 30})
Gear = Enum("Gear", {"park": 0, "drive": 1, "reverse": 2})


def _enumeration(name, causality, var_type, **kwargs):
    variable = Enumeration(name, causality=causality, variability=Fmi3Variability.discrete,
                           **kwargs)
    variable.dimensions = []  # a pythonfmu3 0.3.4 fault (see the module text)
    variable.size = lambda variables: 1
    return variable


class typed3(Fmi3Slave):  # noqa: N801 (the class name is the FMI model identifier)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.v0 = 36.0
        self.a = 3.6
        self.vin = 0.0
        self.i32, self.i64, self.u64, self.b, self.s = 0, 0, 0, False, ""
        self.speed, self.dist = 0.0, 0.0
        self.c32, self.c64, self.cu64, self.flag, self.text = 0, 0, 0, False, ""
        self.steps, self.mode, self.gear_in, self.gear = 0, 10, 0, 1
        self.vin_arr = np.zeros(3)
        self.vout = np.zeros(3)
        self.register_units([Unit("km/h", m=1, s=-1, factor=1 / 3.6), Unit("m/s", m=1, s=-1),
                             Unit("m", m=1)])
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous))
        self.time = 0.0
        for name, unit in (("v0", "km/h"), ("a", None)):
            self.register_variable(Float64(name, causality=Fmi3Causality.parameter,
                                           variability=Fmi3Variability.tunable, unit=unit,
                                           start=getattr(self, name)))
        self.register_variable(Float64("vin", causality=IN, unit="m/s", start=0.0,
                                       variability=Fmi3Variability.continuous))
        for name, kind in (("i32", Int32), ("i64", Int64), ("u64", UInt64),
                           ("b", Boolean), ("s", String)):
            self.register_variable(kind(name, causality=IN, start=getattr(self, name),
                                        variability=Fmi3Variability.discrete))
        dims = [Dimension(start="3")]
        self.register_variable(Float64(
            "vin_arr", causality=IN, variability=Fmi3Variability.continuous,
            dimensions=dims, start=[0.0, 0.0, 0.0],
            setter=lambda v: setattr(self, "vin_arr", np.reshape(np.asarray(v), (3,)))))
        self.register_variable(Float64("speed", causality=OUT, unit="km/h",
                                       variability=Fmi3Variability.continuous))
        self.register_variable(Float64("dist", causality=OUT, unit="m",
                                       variability=Fmi3Variability.continuous))
        for name, kind in (("c32", Int32), ("c64", Int64), ("cu64", UInt64),
                           ("flag", Boolean), ("text", String)):
            self.register_variable(kind(name, causality=OUT,
                                        variability=Fmi3Variability.discrete))
        self.register_variable(Float64("vout", causality=OUT, dimensions=dims,
                                       variability=Fmi3Variability.continuous))
        mode, gear = EnumerationType("Mode", values=Mode), EnumerationType("Gear", values=Gear)
        self.register_variable(_enumeration("mode", OUT, mode), var_type=mode)
        self.register_variable(_enumeration("gear_in", IN, gear, start=0), var_type=gear)
        self.register_variable(_enumeration("gear", OUT, gear), var_type=gear)

    def _update(self, t1):
        self.speed = self.v0 + self.a * t1
        self.c32 = self.i32 + 1
        self.c64 = 2 * self.i64
        self.cu64 = self.u64 + 1
        self.flag = not self.b
        self.text = self.s + "3"
        self.vout = self.vin_arr * np.array([1.0, 2.0, 3.0]) + t1
        self.mode = (10, 20, 30)[self.steps % 3]
        self.gear = (self.gear_in + 1) % 3

    def exit_initialization_mode(self):
        self.dist = 0.0
        self.steps = 0
        self._update(self.time)

    def do_step(self, current_time, step_size):
        self.dist = self.dist + step_size * self.vin
        self.time = current_time + step_size
        self.steps += 1
        self._update(self.time)
        return True
