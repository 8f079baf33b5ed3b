"""Hydraulic actuator core: gearbox backlash (eq. (8)), faults (eq. (16)), motor lag,
saturation and a stuck fault, per direction d, e, f. Pure numpy, no FMI import."""
from .backlash import play
from .hydraulic import Actuator
from .parameters import DIRECTIONS, PARAMETER_TABLE, ActuatorParameters, ParameterError

__all__ = ["Actuator", "ActuatorParameters", "ParameterError", "PARAMETER_TABLE", "play",
           "DIRECTIONS"]
