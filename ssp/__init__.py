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
from .cosim import Recorder, Settings, Simulation, read_scenario, simulate
from .description import Override, System, load_system, read_ssv
from .errors import SimulationError, UserError

__all__ = ["Override", "Recorder", "Settings", "SimulationError", "Simulation", "System",
           "UserError", "load_system", "read_scenario", "read_ssv", "simulate"]
