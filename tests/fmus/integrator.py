"""Test FMU: y' = u from y(t0) = x0; doStep raises once t >= fail_at (default never)."""
from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real
from pythonfmu_compat import keep_class_namespace


class integrator(Fmi2Slave):  # noqa: N801 (the class name is the FMI model identifier)
    FAIL_AT = float("inf")

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        keep_class_namespace(type(self))  # a pythonfmu 0.7.0 fault
        self.x0 = 1.0
        self.fail_at = self.FAIL_AT
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("x0", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.y = self.x0

    def do_step(self, current_time, step_size):
        if current_time >= self.fail_at - 1e-12:
            raise RuntimeError("deliberate failure at t = %g" % current_time)
        self.y = self.y + step_size * self.u
        return True
