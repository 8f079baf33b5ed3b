"""Shared by the host tests: sampled inputs, fmpy runs of the same schedule, agreement.

Every host is fed the same sampled inputs before each step, at the same communication
points t_k = k h, and compared with fmpy's FMU2Slave driven in this process.
"""
from pathlib import Path

import numpy as np

STOP, STEP = 10.0, 0.01
N_STEPS = round(STOP / STEP)
TIMES = np.arange(N_STEPS + 1) * STEP
TOLERANCE = 1e-12  # on |host - fmpy| / max(1, |fmpy|)


def _inputs(name: str) -> dict[str, np.ndarray]:
    """Sampled inputs that move each FMU through its range over 10 s."""
    t = TIMES
    if name == "riser_plant":
        return {"force_d": 2e5 * np.sin(0.5 * t), "force_e": -1e5 * np.cos(0.3 * t),
                "force_f": 5e4 * np.sin(1.1 * t)}
    if name == "actuator":  # crosses both backlash gaps (+3e5, -2e5) in every direction
        return {f"command_{x}": a * np.sin(w * t)
                for x, a, w in [("d", 6e5, 1.7), ("e", 4e5, 2.3), ("f", 8e5, 0.9)]}
    if name == "afftc":
        offset = {"d": 4.0 * np.cos(0.2 * t), "e": 3.0 * np.cos(0.25 * t + 0.3),
                  "f": 2.0 * np.cos(0.15 * t + 0.6)}
        rate = {"d": -0.8 * np.sin(0.2 * t), "e": -0.75 * np.sin(0.25 * t + 0.3),
                "f": -0.3 * np.sin(0.15 * t + 0.6)}
        columns = {}
        for x in "def":
            columns[f"tip_{x}"] = offset[x]
            columns[f"tip_vel_{x}"] = rate[x]
            columns[f"tip_slope_{x}"] = 1e-3 * offset[x]
            columns[f"tip_slope_rate_{x}"] = 1e-3 * rate[x]
        return columns
    raise KeyError(name)


def _real_outputs(fmu: Path) -> list[str]:
    from fmpy import read_model_description

    md = read_model_description(fmu)
    return [v.name for v in md.modelVariables if v.causality == "output" and v.type == "Real"]


class _FmpySlave:
    """One FMU2Slave instance driven like the C host drives one."""

    def __init__(self, fmu: Path, folder: str, name: str, parameters: dict[str, float]):
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave

        md = read_model_description(fmu)
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.types = {v.name: v.type for v in md.modelVariables}
        self.slave = FMU2Slave(guid=md.guid, unzipDirectory=folder, instanceName=name,
                               modelIdentifier=md.coSimulation.modelIdentifier)
        self.slave.instantiate()
        self.slave.setupExperiment(startTime=0.0, stopTime=STOP)
        for key, value in parameters.items():
            if self.types[key] == "Integer":
                self.slave.setInteger([self.vr[key]], [int(value)])
            else:
                self.slave.setReal([self.vr[key]], [float(value)])

    def set_inputs(self, inputs: dict[str, np.ndarray], k: int):
        names = list(inputs)
        self.slave.setReal([self.vr[n] for n in names], [float(inputs[n][k]) for n in names])

    def get(self, names):
        return self.slave.getReal([self.vr[n] for n in names])

    def close(self):
        self.slave.terminate()
        self.slave.freeInstance()


def _fmpy_run(fmu: Path, inputs, outputs, parameter_sets: list[dict[str, float]]):
    """Run one instance per parameter set, interleaved step by step, in this process."""
    from fmpy import extract

    folder = extract(fmu)
    slaves = [_FmpySlave(fmu, folder, f"instance{k + 1}", p) for k, p in enumerate(parameter_sets)]
    for s in slaves:
        s.set_inputs(inputs, 0)
        s.slave.enterInitializationMode()
        s.slave.exitInitializationMode()
    rows = [[list(s.get(outputs)) for s in slaves]]
    for k, t in enumerate(TIMES[:-1]):
        for s in slaves:
            s.set_inputs(inputs, k)
            s.slave.doStep(currentCommunicationPoint=t, communicationStepSize=STEP)
        rows.append([list(s.get(outputs)) for s in slaves])
    for s in slaves:
        s.close()
    return [np.array([row[i] for row in rows]) for i in range(len(slaves))]


def _disagreement(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.max(np.abs(a - b) / np.maximum(1.0, np.abs(b))))


