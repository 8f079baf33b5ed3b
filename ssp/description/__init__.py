"""The system description: SSP 1.0 files read into a plain data model, and what the
FMUs of a system offer (their interfaces and the parameter plan).

Nothing here runs an FMU: ``ssp.cosim`` does.
"""
from .interface import FmuInterface, MissingFmuError, Variable, read_interface, read_interfaces
from .model import (Component, Connection, Connector, DefaultExperiment, Parameter,
                    ParameterSet, System)
from .plans import Override, resolve_parameters
from .ssd import load_system, read_ssd, read_ssv

__all__ = ["Component", "Connection", "Connector", "DefaultExperiment", "FmuInterface",
           "MissingFmuError", "Override", "Parameter", "ParameterSet", "System", "Variable",
           "load_system", "read_interface", "read_interfaces", "read_ssd", "read_ssv",
           "resolve_parameters"]
