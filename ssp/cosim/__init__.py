"""The co-simulation engine: a :class:`ssp.description.System` in, recorded signals out.

``timeline`` counts the communication points, ``scenario`` reads and schedules
time-stamped changes, ``master`` instantiates, initialises and steps the FMUs (Jacobi or
Gauss-Seidel), ``observers`` records the rows and writes result files, ``fmilog`` keeps
the FMUs' messages for error reports. Nothing here knows the riser.
"""
from .master import (Simulation, catch_signals, check_initialization, check_scenario,
                     run_to_csv, simulate)
from .observers import Recorder, read_csv, write_csv
from .scenario import Scenario, read_scenario
from .settings import Settings, experiment_times
from .timeline import communication_points

__all__ = ["Recorder", "Scenario", "Settings", "Simulation", "catch_signals",
           "check_initialization",
           "check_scenario", "run_to_csv",
           "communication_points", "experiment_times", "read_csv", "read_scenario",
           "simulate", "write_csv"]
