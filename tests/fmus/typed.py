"""Test FMU (FMI 2.0): one input and one output of each FMI 2.0 type.

After doStep(t, h): ro = k ri + t + h (Real), io = ii + n (Integer), bo = not bi
(Boolean), so = si + "+" (String); after exitInitializationMode the same with t + h = t0.
"""
from pythonfmu import (Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real,
                       String)
from pythonfmu_compat import keep_class_namespace


class typed(Fmi2Slave):  # noqa: N801 (the class name is the FMI model identifier)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        keep_class_namespace(type(self))  # a pythonfmu 0.7.0 fault
        self.k = 1.0
        self.n = 1
        self.ri, self.ii, self.bi, self.si = 0.0, 0, False, ""
        self.ro, self.io, self.bo, self.so = 0.0, 0, False, ""
        self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Integer("n", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable))
        for causality, names in ((Fmi2Causality.input, ("ri", "ii", "bi", "si")),
                                 (Fmi2Causality.output, ("ro", "io", "bo", "so"))):
            for name, kind in zip(names, (Real, Integer, Boolean, String)):
                variability = (Fmi2Variability.continuous if kind is Real
                               else Fmi2Variability.discrete)
                self.register_variable(kind(name, causality=causality,
                                            variability=variability))

    def _update(self, t):
        self.ro = self.k * self.ri + t
        self.io = self.ii + self.n
        self.bo = not self.bi
        self.so = self.si + "+"

    def exit_initialization_mode(self):
        self._update(0.0)

    def do_step(self, current_time, step_size):
        self._update(current_time + step_size)
        return True
