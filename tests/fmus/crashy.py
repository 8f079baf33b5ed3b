"""Test FMU: an integrator that kills or blocks its own process from t >= ``at``
(default 1 s) as its Integer parameter ``mode`` says: 0 never, 1 os.abort() (SIGABRT),
2 os._exit(3), 3 a segmentation fault in native code (a read of address 0 through
ctypes), 4 hangs (sleeps an hour in doStep), 5 its output becomes NaN,
6 it is slow (each doStep sleeps 2 ms), 7 hangs in fmi2GetReal of ``y`` (after the
step), 8 hangs in fmi2SetReal of ``u``. With ``hang_in_init`` = 1 it hangs in
exitInitializationMode instead.

For the tests that stop a command at one moment, the environment variable
CRASHY_PAUSE=WHERE:FILE makes it write its process id to FILE and sleep 5 s there:
WHERE is ``last_step`` (the step that ends at the stop time, given as ``at``) or
``terminate`` (fmi2Terminate, after the last step)."""
import ctypes
import os
import time

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu_compat import keep_class_namespace


class crashy(Fmi2Slave):  # noqa: N801 (the class name is the FMI model identifier)
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        keep_class_namespace(type(self))  # a pythonfmu 0.7.0 fault
        self.x0 = 1.0
        self.at = 1.0
        self.mode = 0
        self.hang_in_init = 0
        self.u = 0.0
        self.y = 0.0
        for name in ("x0", "at"):
            self.register_variable(Real(name, causality=Fmi2Causality.parameter,
                                        variability=Fmi2Variability.fixed))
        for name in ("mode", "hang_in_init"):
            self.register_variable(Integer(name, causality=Fmi2Causality.parameter,
                                           variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input,
                                    setter=self._set_u))
        self.register_variable(Real("y", causality=Fmi2Causality.output,
                                    getter=self._get_y))
        self._late = False  # t >= at reached

    def _set_u(self, value):
        if self._late and self.mode == 8:
            time.sleep(3600.0)
        self.u = value

    def _get_y(self):
        if self._late and self.mode == 7:
            time.sleep(3600.0)
        return self.y

    def _pause(self, where):
        wanted, _, marker = os.environ.get("CRASHY_PAUSE", "").partition(":")
        if wanted == where and marker:
            with open(marker, "w") as f:
                f.write(str(os.getpid()))
            time.sleep(5.0)

    def terminate(self):
        self._pause("terminate")

    def exit_initialization_mode(self):
        if self.hang_in_init:
            time.sleep(3600.0)
        self.y = self.x0

    def do_step(self, current_time, step_size):
        if current_time >= self.at - 1e-12:
            self._late = True
            self._pause("last_step")
            if self.mode == 1:
                os.abort()
            if self.mode == 2:
                os._exit(3)
            if self.mode == 3:
                ctypes.string_at(0)  # reads address 0: SIGSEGV in native code
            if self.mode == 4:
                time.sleep(3600.0)
            if self.mode == 5:
                self.y = float("nan")
                return True
            if self.mode == 6:
                time.sleep(0.002)
        self.y = self.y + step_size * self.u
        return True
