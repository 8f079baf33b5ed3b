"""Riser-vessel plant core (paper eqs. (1)-(7)): pure numpy, no FMI import."""
from .parameters import (EXPLICIT, IMEX, INTEGRATORS, PARAMETER_TABLE, ParameterError,
                         RiserParameters)
from .riser import (DIRECTIONS, N_OUTPUTS, N_STATIONS, OUTPUT_NAMES, OUTPUT_UNITS,
                    DivergenceError, RiserModel)

__all__ = [
    "DIRECTIONS", "EXPLICIT", "IMEX", "INTEGRATORS", "N_OUTPUTS", "N_STATIONS", "OUTPUT_NAMES",
    "OUTPUT_UNITS", "PARAMETER_TABLE", "DivergenceError", "ParameterError", "RiserModel",
    "RiserParameters",
]
