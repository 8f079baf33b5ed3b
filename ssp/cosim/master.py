"""Running a system in one call: :func:`simulate`, :func:`run_to_csv`,
:func:`check_initialization` and :func:`check_scenario`.

The execution itself (:class:`ssp.cosim.execution.Simulation`) owns the FMUs, the
clock, the algorithm (:mod:`ssp.cosim.algorithms`), the observers and the
manipulators; these functions put the usual ones together.
"""
from __future__ import annotations

import signal
from pathlib import Path

from ..description.interface import read_interfaces
from ..description.model import System
from ..description.plans import resolve_parameters
from ..errors import Interrupted, SimulationError
from .execution import Simulation
from .interrupts import catch_signals
from .observers import CsvWriter, Recorder
from .scenario import Scenario, schedule
from .settings import Settings, experiment_times

__all__ = ["Simulation", "catch_signals", "check_initialization", "check_scenario",
           "run_to_csv", "simulate"]


def check_scenario(scenario: Scenario, system: System, settings: Settings) -> dict[int, tuple]:
    """Check ``scenario`` against ``system`` run with ``settings`` (no FMU is loaded);
    return its schedule."""
    _, _, h, n = experiment_times(system, settings)
    interfaces = read_interfaces(system)
    plan = resolve_parameters(system, interfaces, settings.params)
    return schedule(scenario, interfaces, plan, h, n)


def simulate(system: System, settings: Settings | None = None) -> Recorder:
    """Run ``system``; return the recorder (rows up to the stop time, or up to the time
    an FMU asked to end the simulation at: the recorder's ``ended_early``)."""
    with Simulation(system, settings) as sim:
        return sim.run()


def check_initialization(system: System, settings: Settings) -> None:
    """Instantiate every FMU, apply the parameters and go through initialisation, so
    a value an FMU rejects is reported before anything runs; then free them."""
    with Simulation(system, settings) as sim:
        sim.initialize()


def run_to_csv(sim: Simulation, out: Path | None) -> Recorder:
    """Run ``sim`` (a Simulation, not yet started) and write its CSV to ``out`` as the
    run goes (:class:`ssp.cosim.observers.CsvWriter`: ``out.<random>.partial``, renamed
    to ``out`` at the end). A run that fails or is interrupted (SIGINT, SIGTERM, SIGHUP)
    keeps the rows up to the last good step and says so in its error
    (:class:`ssp.errors.Interrupted` for a signal). Returns the recorder."""
    with sim:
        recorder = Recorder()
        writer = sim.add_observer(CsvWriter(out)) if out is not None else None
        try:
            sim.run(recorder)
        except KeyboardInterrupt as stop:
            signum = getattr(stop, "signum", signal.SIGINT)
            name = signal.Signals(signum).name
            if _keep(writer):
                raise Interrupted(signum, f"interrupted by {name}; results up to t = "
                                          f"{writer.last_time:.6g} s written to {out}") from None
            raise Interrupted(signum) from None
        except SimulationError as error:
            if _keep(writer):
                t_last = writer.last_time
                raise type(error)(f"{error}; results up to t = {t_last:.6g} s written "
                                  f"to {out}", error.component, error.time, t_last) from None
            raise
        else:
            if writer is not None:
                writer.finish()
        finally:
            if (writer is not None and writer.stream is not None
                    and writer.stream.temporary.exists()):
                writer.discard()  # nothing worth keeping
    return recorder


def _keep(writer: CsvWriter | None) -> bool:
    """Rename the streamed rows to their target if there are any; True if so."""
    if writer is None or writer.rows == 0:
        return False
    writer.finish()
    return True
