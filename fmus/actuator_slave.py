"""The hydraulic actuator as an FMI 2.0 co-simulation slave (a thin wrapper of ``actuator``)."""
# classes through their modules: pythonfmu's binary leaks a little for every class it
# finds among the script's names each time it runs the script (fmus/pythonfmu_compat.py)
import actuator
import slavekit
from actuator import DIRECTIONS, PARAMETER_TABLE

VARIABLES = (
    # every actuator parameter is tunable: a scenario may start a fault mid-run
    *(slavekit.Variable(name, "parameter", default, unit, text, tunable=True)
      for name, default, unit, text in PARAMETER_TABLE),
    slavekit.Variable("kernel", "parameter", 1, "1", "fast path: 1 = compiled C kernel (numpy "
                      "if none can be loaded), 0 = numpy reference", integer=True),
    *(slavekit.Variable(f"command_{j}", "input", 0.0, "N",
                        f"command w from the controller, direction {j}")
      for j in DIRECTIONS),
    *(slavekit.Variable(f"force_{j}", "output", 0.0, "N",
                        f"force u applied to the vessel, direction {j}")
      for j in DIRECTIONS),
    *(slavekit.Variable(f"backlash_{j}", "output", 0.0, "N",
               f"backlash output b before faults, direction {j}")
      for j in DIRECTIONS),
)


class hydraulic_actuator(slavekit.TableSlave):  # noqa: N801 (the class name is the FMI model identifier)
    VARIABLES = VARIABLES
    # backlash eq. (8), faults eq. (16); the text below is part of the GUID, so it keeps
    # its older citation form
    MODEL_DESCRIPTION = "hydraulic actuator: backlash (eq. 8), faults (eq. 16), lag, saturation"

    def start_core(self):
        self.core = actuator.Actuator(self._actuator_parameters(),
                                      kernel=self.parameters["kernel"] == 1)
        self.note_kernel(self.core)
        self.core.reset(self.start_time, self.inputs)
        self._publish()

    def retune_core(self):
        self.core.set_parameters(self._actuator_parameters())

    def _actuator_parameters(self):
        return actuator.ActuatorParameters.from_flat(
            {k: v for k, v in self.parameters.items() if k != "kernel"})

    def step_core(self, current_time, step_size):
        self.core.step(self.inputs, step_size, t_start=current_time)
        self._publish()

    def _publish(self):
        self.core.write_outputs(self.outputs)          # force_j, then backlash_j
