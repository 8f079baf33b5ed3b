"""Cross-check our master against libcosim (libcosimpy) on the same .ssd.

Both run the system with libcosim's algorithm (Jacobi, fixed step); every connector
(each connected output and input) is compared over the run. The error of a signal is
max_k |ours_k - libcosim_k| / max_k |libcosim_k|, relative to the signal's own range,
so a signal crossing zero is not judged by its smallest values.

Two conventions differ and are aligned here, not in the master:
- libcosim stamps an input with the end of the interval over which it was held (the
  sample after the step that used it); we stamp it with the time of the output it
  equals. Our input row k is compared with libcosim's sample k + 1.
- ``time_series_real_samples(..., from_step=0)`` returns one sample short; samples are
  fetched from step 0 (one) and from step 1 (the rest).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..cosim import Settings, Simulation
from ..description import load_system


def run_libcosim(ssd: Path, n_steps: int, names: list[tuple[str, str]],
                 scenario: Path | None = None) -> dict:
    """Sample ``names`` ((component, variable)) at steps 0..n_steps in libcosim, with the
    scenario file ``scenario`` (libcosim's JSON format) loaded in its scenario manager."""
    # optional: libcosimpy comes with the test extra only
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    log_output_level(CosimLogLevel.ERROR)
    execution = CosimExecution.from_ssp_file(str(ssd))
    if scenario is not None:
        from libcosimpy.CosimManipulator import CosimManipulator  # optional, as above

        manager = CosimManipulator.create_scenario_manager()
        if not execution.add_manipulator(manipulator=manager):
            raise RuntimeError("libcosim refused its scenario manager")
    observer = CosimObserver.create_time_series(buffer_size=n_steps + 10)
    execution.add_observer(observer)
    index = {}
    for slave in execution.slave_infos():
        for var in execution.slave_variables(slave.index):
            index[(slave.name.decode(), var.name.decode())] = (slave.index, var.reference)
    for key in names:
        observer.start_time_series(*index[key], CosimVariableType.REAL)
    if scenario is not None and not execution.load_scenario(manager, str(scenario)):
        raise RuntimeError(f"libcosim could not load the scenario {scenario}")
    execution.step(n_steps)
    samples = {}
    for key in names:
        _, steps0, first = observer.time_series_real_samples(*index[key], from_step=0,
                                                             sample_count=3)
        _, steps, rest = observer.time_series_real_samples(*index[key], from_step=1,
                                                           sample_count=n_steps + 5)
        if steps0[0] != 0 or steps[0] != 1 or steps[-1] != n_steps:
            raise RuntimeError(f"libcosim samples of {key}: steps {steps0[:1]} + "
                               f"{steps[:1]}..{steps[-1:]}, expected 0..{n_steps}")
        samples[key] = np.array([first[0], *rest])
    return samples


def compare_with_libcosim(ssd: Path, stop: float) -> dict[str, float]:
    """{component.connector: relative error} of our Jacobi run against libcosim's."""
    system = load_system(ssd)
    with Simulation(system, Settings(algorithm="jacobi", stop=stop)) as sim:
        rec = sim.run()
    n = sim.n_steps
    connectors = []
    for c in system.connections:
        connectors += [(c.start_element, c.start_connector, "output"),
                       (c.end_element, c.end_connector, "input")]
    theirs = run_libcosim(ssd, n, [(comp, var) for comp, var, _ in connectors])
    errors = {}
    for comp, var, causality in connectors:
        ours = rec.column(f"{comp}.{var}")
        ref = theirs[(comp, var)]
        if causality == "input":
            ours, ref = ours[:n], ref[1:]
        scale = float(np.max(np.abs(ref))) or 1.0
        errors[f"{comp}.{var}"] = float(np.max(np.abs(ours - ref)) / scale)
    return errors
