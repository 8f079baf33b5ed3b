"""The riser-vessel plant as an FMI 2.0 co-simulation slave (a thin wrapper of ``plant``)."""
# classes through their modules: pythonfmu's binary leaks a little for every class it
# finds among the script's names each time it runs the script (fmus/pythonfmu_compat.py)
import plant
import slavekit
from plant import DIRECTIONS, OUTPUT_NAMES, OUTPUT_UNITS, PARAMETER_TABLE

VARIABLES = (
    # the core derives its grid and load gains from these once: all are fixed
    *(slavekit.Variable(name, "parameter", default, unit, text, integer=isinstance(default, int))
      for name, default, unit, text in PARAMETER_TABLE),
    *(slavekit.Variable(f"force_{j}", "input", 0.0, "N",
                        f"actuator force on the vessel, direction {j}")
      for j in DIRECTIONS),
    *(slavekit.Variable(name, "output", 0.0, unit, name)
      for name, unit in zip(OUTPUT_NAMES, OUTPUT_UNITS)),
)


class riser_plant(slavekit.TableSlave):  # noqa: N801 (the class name is the FMI model identifier)
    VARIABLES = VARIABLES
    # eqs. (1)-(7); the text below is part of the GUID, so it keeps its older citation form
    MODEL_DESCRIPTION = "3-D flexible riser with a vessel at the top (paper eqs. 1-7)"

    def start_core(self):
        self.model = plant.RiserModel(self._riser_parameters())
        self.note_kernel(self.model)
        self.model.reset(self.start_time)
        self.model.outputs(self.outputs)

    def step_core(self, current_time, step_size):
        self.model.step(self.inputs, step_size)
        self.model.outputs(self.outputs)

    def _riser_parameters(self):
        values = {n: v for n, v in self.parameters.items()}
        for name in ("n_segments", "integrator", "kernel"):
            values[name] = int(values[name])
        params = plant.RiserParameters(**values)
        params.validate()
        return params
