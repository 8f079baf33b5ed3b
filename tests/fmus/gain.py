"""Test FMU: y = k u (k: Real, tunable; n: Integer; on: Boolean, off gives 0)."""
from pythonfmu import Boolean, Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu_compat import keep_class_namespace


class gain(Fmi2Slave):  # noqa: N801 (the class name is the FMI model identifier)
    OUTPUT = "y"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        keep_class_namespace(type(self))  # a pythonfmu 0.7.0 fault
        self.k = 2.0
        self.n = 3
        self.on = True
        self.u = 0.0
        setattr(self, self.OUTPUT, 0.0)
        self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Integer("n", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))
        self.register_variable(Boolean("on", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real(self.OUTPUT, causality=Fmi2Causality.output))

    def _update(self):
        setattr(self, self.OUTPUT, self.k * self.u if self.on else 0.0)

    def exit_initialization_mode(self):
        self._update()

    def do_step(self, current_time, step_size):
        self._update()
        return True
