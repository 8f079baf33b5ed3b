"""The riser-vessel plant as an FMI 2.0 co-simulation slave (a thin wrapper of ``plant``)."""
from dataclasses import fields

from plant import OUTPUT_NAMES, OUTPUT_UNITS, RiserModel, RiserParameters
from slavekit import TableSlave, Variable

# unit and meaning of every field of RiserParameters; defaults come from the core
PARAMETER_INFO = {
    "L": ("m", "riser length"),
    "rho": ("kg/m", "riser mass per unit length"),
    "T": ("N", "riser tension"),
    "EA": ("N", "axial stiffness"),
    "EI": ("N.m2", "bending stiffness"),
    "m": ("kg", "vessel mass"),
    "n_segments": ("", "number of finite-difference segments"),
    "initial_tip_offset": ("m", "initial tip offset: d = e = f = offset * z / L"),
    "vessel_disturbance": ("1", "scale of the vessel disturbance Gamma (1 = paper, 0 = off)"),
    "model_uncertainty": ("1", "factor of the model uncertainty Theta (paper 0.1, 0 = off)"),
    "current_load": ("1", "scale of the ocean-current load Phi (0 = off)"),
    "water_density": ("kg/m3", "sea water density"),
    "drag_coefficient": ("1", "Morison drag coefficient"),
    "outer_diameter": ("m", "hydrodynamic diameter of the riser"),
    "current_speed_surface": ("m/s", "mean current speed at the vessel"),
    "current_speed_seabed": ("m/s", "mean current speed at the seabed"),
    "current_oscillation": ("m/s", "amplitude of the oscillating part of the current"),
    "current_period": ("s", "period of the oscillating part of the current"),
    "current_heading": ("rad", "current direction in the d-e plane, from the d axis"),
    "stability_safety": ("1", "internal step as a fraction of the explicit stability limit"),
}
# scales of the loads may change between steps; the grid and the structure may not
TUNABLE = {"vessel_disturbance", "model_uncertainty", "current_load"}
DIRECTIONS = ("d", "e", "f")


def _parameter_rows():
    for field in fields(RiserParameters):
        unit, text = PARAMETER_INFO.get(field.name, ("", field.name))
        yield Variable(field.name, "parameter", field.default, unit, text,
                       integer=isinstance(field.default, int) and not isinstance(field.default, bool),
                       tunable=field.name in TUNABLE)


VARIABLES = (
    *_parameter_rows(),
    *(Variable(f"force_{j}", "input", 0.0, "N", f"actuator force on the vessel, direction {j}")
      for j in DIRECTIONS),
    *(Variable(name, "output", 0.0, unit, name) for name, unit in zip(OUTPUT_NAMES, OUTPUT_UNITS)),
)


class riser_plant(TableSlave):  # noqa: N801 (the class name is the FMI model identifier)
    VARIABLES = VARIABLES
    MODEL_DESCRIPTION = "3-D flexible riser with a vessel at the top (paper eqs. 1-7)"

    def start_core(self):
        self.model = RiserModel(self._riser_parameters())
        self.model.reset(self.start_time)
        self.outputs[:] = self.model.outputs()

    def retune_core(self):
        self.model.params = self._riser_parameters()

    def step_core(self, current_time, step_size):
        self.model.step(self.inputs, step_size)
        self.outputs[:] = self.model.outputs()

    def _riser_parameters(self):
        values = {n: v for n, v in self.parameters.items()}
        values["n_segments"] = int(values["n_segments"])
        params = RiserParameters(**values)
        params.validate()
        return params
