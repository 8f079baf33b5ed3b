"""Test FMU: a first-order lag y' = (u + c - y) / T that starts in steady state.

Unlike our FMUs, its output is defined in initialisation mode and depends on the input
there: y = u + c, so a master that skips the exchange in initialisation mode starts it
off its steady state. After exitInitializationMode y holds the state x, which starts at
u + c and follows the exact lag over each step. ``clock`` is the communication point the
master passed to the last doStep (0 before the first). Two tunable parameters of the
other types, for scenario changes: the Integer ``n`` (target n u + c, default 1; a
negative n is refused) and the Boolean ``hold`` (the state holds while it is true).
"""
import math

from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu_compat import keep_class_namespace


class settle(Fmi2Slave):  # noqa: N801 (the class name is the FMI model identifier)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        keep_class_namespace(type(self))  # a pythonfmu 0.7.0 fault
        self.c = 0.0
        self.T = 1.0
        self.u = 0.0
        self.x = 0.0
        self.clock = 0.0
        self.initializing = False
        self._n = 1
        self.hold = False
        self.register_variable(Real("c", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("T", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Integer("n", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable,
                                       getter=lambda: self._n, setter=self._set_n))
        self.register_variable(Boolean("hold", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.tunable))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    getter=self._output))
        self.register_variable(Real("clock", causality=Fmi2Causality.output))

    def _set_n(self, value):
        if value < 0:
            raise ValueError("parameter 'n' = %r: must be >= 0" % value)
        self._n = value

    def _output(self):
        return self._n * self.u + self.c if self.initializing else self.x

    def enter_initialization_mode(self):
        self.initializing = True

    def exit_initialization_mode(self):
        self.x = self._n * self.u + self.c
        self.initializing = False

    def do_step(self, current_time, step_size):
        if not self.hold:
            target = self._n * self.u + self.c
            self.x = target + (self.x - target) * math.exp(-step_size / self.T)
        self.clock = current_time
        return True
