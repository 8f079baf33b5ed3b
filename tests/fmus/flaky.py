"""Test FMU: an integrator that misbehaves from t >= ``at`` (default 1 s) as its Integer
parameter ``mode`` says: 0 never, 1 doStep returns False (pythonfmu reports
fmi2Discard, then fmi2Terminated: a request to end the run at the step's start), 2 the
output becomes NaN, 3 a RuntimeWarning and then an exception, 4 a SIGINT to its own
process (Ctrl-C) while its Python runs. A negative ``x0`` is rejected in
exitInitializationMode."""
import os
import signal
import time
import warnings

from integrator import integrator
from pythonfmu import Fmi2Causality, Fmi2Variability, Integer, Real


class flaky(integrator):  # noqa: N801 (the class name is the FMI model identifier)
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.at = 1.0
        self.mode = 0
        self.register_variable(Real("at", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Integer("mode", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))

    def exit_initialization_mode(self):
        if self.x0 < 0:
            raise ValueError("parameter 'x0' = %r: must be >= 0" % self.x0)
        super().exit_initialization_mode()

    def do_step(self, current_time, step_size):
        if current_time >= self.at - 1e-12:
            if self.mode == 1:
                return False
            if self.mode == 2:
                self.y = float("nan")
                return True
            if self.mode == 3:
                warnings.warn("overflow encountered in multiply", RuntimeWarning, stacklevel=1)
                raise RuntimeError("state overflowed at t = %g" % current_time)
            if self.mode == 4:  # Ctrl-C while the FMU's Python runs
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1.0)
        return super().do_step(current_time, step_size)
