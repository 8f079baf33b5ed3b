"""Test FMU: y = a u + b v + c from two inputs, a component whose output at t0 is made
when it leaves initialisation mode.

In initialisation mode y = c (not yet made from the inputs); exitInitializationMode and
each doStep set y = a u + b v + c from the inputs held then. With two inputs it reads
two loop signals where ``settle`` reads one, so the master's order of leaving
initialisation mode (fewest loop signals first) differs from its stepping order (most
first) and from the .ssd order.
"""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu_compat import keep_class_namespace


class mix(Fmi2Slave):  # noqa: N801 (the class name is the FMI model identifier)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        keep_class_namespace(type(self))  # a pythonfmu 0.7.0 fault
        self.a = 1.0
        self.b = 1.0
        self.c = 0.0
        self.u = 0.0
        self.v = 0.0
        self.y = 0.0
        self.initializing = False
        for name in ("a", "b", "c"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("v", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    getter=lambda: self.c if self.initializing else self.y))

    def enter_initialization_mode(self):
        self.initializing = True

    def _update(self):
        self.y = self.a * self.u + self.b * self.v + self.c

    def exit_initialization_mode(self):
        self.initializing = False
        self._update()

    def do_step(self, current_time, step_size):
        self._update()
        return True
