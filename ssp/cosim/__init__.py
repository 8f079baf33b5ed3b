"""The co-simulation engine: a :class:`ssp.description.System` in, recorded signals out.

``timeline`` counts the communication points, ``scenario`` reads and schedules
time-stamped changes, ``layout`` lays out the signal vector and the ``units`` of the
exchange (the Real fast path; ``exchange`` the typed one), ``instances`` loads and calls
the FMUs, ``execution`` owns all of it and the clock, ``algorithms`` steps the FMUs
(Jacobi or Gauss-Seidel), ``observers`` records the rows and writes result files,
``manipulators`` changes variables during the run, ``master`` puts the usual ones
together, ``fmilog`` keeps the FMUs' messages for error reports. Nothing here knows the
riser.
"""
from .algorithms import ALGORITHMS, Algorithm, GaussSeidel, Jacobi
from .execution import Simulation
from .interrupts import catch_signals
from .manipulators import Changes, Components, Manipulator
from .master import check_initialization, check_scenario, run_to_csv, simulate
from .observers import CsvWriter, Observer, Recorder, Signals, read_csv, write_csv
from .scenario import Scenario, read_scenario
from .settings import Settings, experiment_times
from .timeline import communication_points
from .units import Unit

__all__ = ["ALGORITHMS", "Algorithm", "Changes", "Components", "CsvWriter",
           "GaussSeidel", "Jacobi", "Manipulator", "Observer", "Recorder", "Scenario",
           "Settings", "Signals", "Simulation", "Unit", "catch_signals",
           "check_initialization", "check_scenario", "communication_points",
           "experiment_times", "read_csv", "read_scenario", "run_to_csv", "simulate",
           "write_csv"]
