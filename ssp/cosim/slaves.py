"""FMI 1.0, 2.0 and 3.0 co-simulation FMUs behind one small interface.

fmpy's FMU1Slave, FMU2Slave and FMU3Slave differ in their life cycles and their
getters; :class:`Slave` gives the master one of each:

=====================  ===============================  ==============================
master                 FMI 1.0 (FMU1Slave)              FMI 3.0 (FMU3Slave)
=====================  ===============================  ==============================
``instantiate``        fmiInstantiateSlave              fmi3InstantiateCoSimulation
``setup_experiment``   (remembers t0)                   (remembers t0)
``enter_initialization`` (nothing: FMI 1.0 has no mode)  fmi3EnterInitializationMode(t0)
``exit_initialization``  fmiInitializeSlave(t0)          fmi3ExitInitializationMode
``do_step``            fmiDoStep(t, h, newStep=true)    fmi3DoStep(t, h, true)
``terminate``/``free`` fmiTerminateSlave/FreeSlave...   fmi3Terminate/fmi3FreeInstance
=====================  ===============================  ==============================

FMI 2.0 maps one to one (setupExperiment, enterInitializationMode, ...). FMI 1.0 sets
parameters and inputs before fmiInitializeSlave, as it asks; reading an FMI 1.0 FMU
before then is tried (libcosim does it) but a failure is not an error there
(``readable_in_init`` is False until fmiInitializeSlave). FMI 3.0 runs without
event mode. Values of FMI 3.0 arrays are read and set flat, row-major, as FMI 3.0 lays
them out; an FMI 3.0 Binary value is Python ``bytes``. Each library stays loaded after
the instance is freed (the master's rule for pythonfmu binaries).

A request to end the simulation comes back from :meth:`Slave.do_step` as the time the
FMU reached: FMI 3.0's ``terminateSimulation`` output of fmi3DoStep, or FMI 2.0's
fmi2DoStep returning fmi2Discard with fmi2GetBooleanStatus(fmi2Terminated) true (the
time is fmi2GetRealStatus(fmi2LastSuccessfulTime)). FMI 1.0 has no such status kind
(its fmiStatusKind ends at fmiLastSuccessfulTime): an fmiDiscard of fmiDoStep is a
failure.
"""
from __future__ import annotations

import re

from fmpy.fmi1 import FMU1Slave
from fmpy.fmi2 import FMU2Slave, fmi2LastSuccessfulTime, fmi2Terminated
from fmpy.fmi3 import FMU3Slave

from ..description.interface import FmuInterface

# fmpy's getter/setter name of each FMI type (FMI 1.0/2.0 names, FMI 3.0 names)
_ACCESS = {
    "Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String",
    "Float32": "Float32", "Float64": "Float64", "Int8": "Int8", "UInt8": "UInt8",
    "Int16": "Int16", "UInt16": "UInt16", "Int32": "Int32", "UInt32": "UInt32",
    "Int64": "Int64", "UInt64": "UInt64", "Binary": "Binary",
}
DISCARD = 2  # fmi1Discard, fmi2Discard


def status_of(error: Exception) -> int:
    """The FMI status of a failed call (fmpy puts it in the message only)."""
    found = re.search(r"with status (\d)", str(error))
    return int(found.group(1)) if found else 3


class Slave:
    """One FMU instance of any FMI version (see the module text)."""

    def __init__(self, fmu: FmuInterface, unzipdir: str, name: str, raw_class=None):
        self.version = fmu.fmi_version
        self.name = name
        self.t0 = 0.0
        self.initialized = False
        cls = raw_class or {"1.0": FMU1Slave, "2.0": FMU2Slave, "3.0": FMU3Slave}[self.version]
        self.raw = cls(guid=fmu.guid, unzipDirectory=unzipdir,
                       modelIdentifier=fmu.identifier, instanceName=name)

    @property
    def readable_in_init(self) -> bool:
        return self.version != "1.0" or self.initialized

    # -- life cycle ---------------------------------------------------------------

    def instantiate(self, log) -> None:
        raw = self.raw
        if self.version == "2.0":
            raw.instantiate(callbacks=log.callbacks, loggingOn=True)
        elif self.version == "1.0":
            raw.instantiate(loggingOn=False)
        else:
            name = self.name.encode("utf-8")

            def message(env, status, category, text):
                log._log(env, name, status, category, text)
            raw.instantiate(loggingOn=True, logMessage=message)

    def setup_experiment(self, t0: float) -> None:
        self.t0 = t0
        if self.version == "2.0":
            self.raw.setupExperiment(startTime=t0)

    def enter_initialization(self) -> None:
        if self.version == "2.0":
            self.raw.enterInitializationMode()
        elif self.version == "3.0":
            self.raw.enterInitializationMode(startTime=self.t0)

    def exit_initialization(self) -> None:
        if self.version == "1.0":
            self.raw.initialize(tStart=self.t0)
        else:
            self.raw.exitInitializationMode()
        self.initialized = True

    def do_step(self, t: float, h: float) -> float | None:
        """One step from ``t``; None, or the time the FMU reached when it asks to end the
        simulation (see the module text). Any other failure raises."""
        if self.version == "3.0":
            _, terminate, early, reached = self.raw.doStep(t, h)
            if not terminate:
                return None
            return float(reached) if early else t + h
        try:
            self.raw.doStep(t, h)
        except Exception as error:
            reached = self.ending(t + h) if status_of(error) == DISCARD else None
            if reached is None:
                raise
            return reached
        return None

    def ending(self, t_next: float) -> float | None:
        """After fmi2DoStep returned fmi2Discard: the time the FMU reached if it asks to
        end the simulation (fmi2Terminated; ``t_next`` when it cannot tell its last
        successful time), else None (the discard is a failure)."""
        if self.version != "2.0":
            return None
        try:
            if not self.raw.getBooleanStatus(fmi2Terminated):
                return None
        except Exception:  # the FMU cannot say: the discard stands
            return None
        try:
            return float(self.raw.getRealStatus(fmi2LastSuccessfulTime))
        except Exception:
            return t_next

    def terminate(self) -> None:
        self.raw.terminate()

    def free(self) -> None:
        raw = self.raw
        free = {"1.0": "fmi1FreeSlaveInstance", "2.0": "fmi2FreeInstance",
                "3.0": "fmi3FreeInstance"}[self.version]
        getattr(raw, free)(raw.component)

    # -- values -------------------------------------------------------------------

    def get(self, kind: str, vrs: list[int], n: int | None = None) -> list:
        """The values of ``vrs`` (``n`` values in all for FMI 3.0 arrays) as Python
        values: float, int, bool or str."""
        if kind == "Enumeration":
            kind = "Int64" if self.version == "3.0" else "Integer"
        getter = getattr(self.raw, "get" + _ACCESS[kind])
        values = getter(vrs, n) if self.version == "3.0" and n is not None else getter(vrs)
        if kind == "Boolean":
            return [bool(v) for v in values]
        if kind == "String":
            return [v.decode("utf-8") if isinstance(v, bytes) else ("" if v is None else v)
                    for v in values]
        if kind == "Binary":
            return [b"" if v is None else bytes(v) for v in values]
        return list(values)

    def set(self, kind: str, vrs: list[int], values: list) -> None:
        if kind == "Enumeration":
            kind = "Int64" if self.version == "3.0" else "Integer"
        getattr(self.raw, "set" + _ACCESS[kind])(vrs, values)


def make_slave(fmu: FmuInterface, unzipdir: str, name: str, raw_class=None) -> Slave:
    """The slave of ``fmu``'s FMI version, its library loaded (not yet instantiated);
    ``raw_class`` replaces fmpy's class (the isolation proxy of an FMU2Slave)."""
    return Slave(fmu, unzipdir, name, raw_class)
