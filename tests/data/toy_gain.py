"""A toy slave for testing slavekit: y integrates gain * u."""
from slavekit import SlaveError, TableSlave, Variable


class toy_gain(TableSlave):  # noqa: N801
    VARIABLES = (
        Variable("gain", "parameter", 2.0, "1", "gain", tunable=True),
        Variable("cells", "parameter", 3, "", "an integer parameter", integer=True),
        Variable("u", "input", 0.0, "N", "input"),
        Variable("y", "output", 0.0, "N.s", "integral of gain * u"),
    )

    def start_core(self):
        if not self.parameters["gain"] > 0:
            raise SlaveError(f"parameter 'gain' = {self.parameters['gain']!r}: must be positive")
        self.outputs[0] = 0.0

    def step_core(self, current_time, step_size):
        self.outputs[0] += self.parameters["gain"] * self.inputs[0] * step_size
