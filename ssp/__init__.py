"""riser-cosim's SSP master: read a system, run it, read its results.

The layers, each importing only those before it::

    description  <-  cosim (the engine)  <-  riser (the application)  <-  cli

The public API::

    import ssp
    system = ssp.load_system("ssp/riser/riser.ssd", fallbacks=["fmus"])
    settings = ssp.Settings(stop=60, params=[ssp.Override.parse("controller.P_d=1e-4")])
    result = ssp.simulate(system, settings)
    tip = result.column("plant.tip_d")
"""
from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

# the public API: name -> the module that defines it, imported on first use, so that
# importing ssp.errors or the command line's --version pulls in no numpy or fmpy
_API = {"Recorder": "cosim", "Settings": "cosim", "Simulation": "cosim",
        "read_scenario": "cosim", "simulate": "cosim", "Override": "description",
        "System": "description", "load_system": "description", "read_ssv": "description",
        "SimulationError": "errors", "UserError": "errors"}
__all__ = ["Override", "Recorder", "Settings", "SimulationError", "Simulation", "System",
           "UserError", "load_system", "read_scenario", "read_ssv", "simulate"]

if TYPE_CHECKING:
    from .cosim import Recorder, Settings, Simulation, read_scenario, simulate
    from .description import Override, System, load_system, read_ssv
    from .errors import SimulationError, UserError


def __getattr__(name: str):
    """A name of the public API, imported from its module on first use."""
    if name not in _API:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_API[name]}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_API})
