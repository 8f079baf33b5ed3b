"""Any controller variant as an FMI 2.0 co-simulation slave (a thin wrapper of ``controller``).

Every variant has the same variables, so one FMU replaces another in a system
description; ``fmus/build.py`` writes one subclass per variant that sets ``VARIANT``.
"""
from controller import (COMMAND_NAMES, MEASUREMENT_NAMES, MONITOR_NAMES, MONITOR_UNITS,
                        PARAMETER_TABLE, make_controller)
from slavekit import TableSlave, Variable

_MEASUREMENT_UNITS = {"tip": "m", "tip_vel": "m/s", "tip_slope": "rad", "tip_slope_rate": "rad/s"}

VARIABLES = (
    *(Variable(name, "parameter", default, unit, text)
      for name, default, unit, text in PARAMETER_TABLE),
    *(Variable(name, "input", 0.0, _MEASUREMENT_UNITS[name.rsplit("_", 1)[0]],
               f"plant output {name}") for name in MEASUREMENT_NAMES),
    *(Variable(name, "output", 0.0, "N", f"command w to the actuator, direction {name[-1]}")
      for name in COMMAND_NAMES),
    *(Variable(name, "output", 0.0, MONITOR_UNITS[name], f"monitor {name}")
      for name in MONITOR_NAMES),
)


class ControllerSlave(TableSlave):
    VARIANT = "afftc"
    VARIABLES = VARIABLES
    MODEL_DESCRIPTION = "boundary controller of the riser-vessel system"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.description = f"{self.MODEL_DESCRIPTION}: variant {self.VARIANT}"

    def start_core(self):
        self.core = make_controller(self.VARIANT, self.parameters)
        # a variant that writes its outputs itself (AFFTC) saves two copies a step
        self._write_outputs = getattr(self.core, "write_outputs", self._write_generic)
        self.note_kernel(self.core)
        self.core.reset(self.start_time)
        self._publish()

    def step_core(self, current_time, step_size):
        self.core.step(current_time, step_size, self.inputs)
        self._publish()

    def _publish(self):
        self._write_outputs(self.outputs)

    def _write_generic(self, out):
        out[:3] = self.core.command
        out[3:] = self.core.monitors()
