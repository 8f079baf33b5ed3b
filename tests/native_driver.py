"""A minimal FMI 2.0 host in ctypes, for what fmi2_host cannot express: NULL pointers,
calls out of order, a wrong fmuType, an instance used after an error.

It loads a native FMU's linux64 binary directly and keeps every log line its logger
receives. FMI 2.0 messages are printf formats; :meth:`Fmi2Library.lines` gives them as a
host prints them (``%%`` read as ``%``) and refuses a lone ``%``, which a formatting host
would take for an argument that was never passed.
"""
from __future__ import annotations

import ctypes
import math
from pathlib import Path
from xml.etree import ElementTree

OK, WARNING, DISCARD, ERROR, FATAL = range(5)
MODEL_EXCHANGE, CO_SIMULATION = 0, 1

LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int,
                          ctypes.c_char_p, ctypes.c_char_p)
ALLOCATE = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t)
FREE = ctypes.CFUNCTYPE(None, ctypes.c_void_p)
STEP_FINISHED = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_int)


class Callbacks(ctypes.Structure):
    """fmi2CallbackFunctions."""

    _fields_ = [("logger", LOGGER), ("allocateMemory", ALLOCATE), ("freeMemory", FREE),
                ("stepFinished", STEP_FINISHED), ("componentEnvironment", ctypes.c_void_p)]


_VR = ctypes.POINTER(ctypes.c_uint)
_PROTOTYPES = {
    "fmi2Instantiate": (ctypes.c_void_p, [ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                                          ctypes.c_char_p, ctypes.POINTER(Callbacks),
                                          ctypes.c_int, ctypes.c_int]),
    "fmi2FreeInstance": (None, [ctypes.c_void_p]),
    "fmi2SetDebugLogging": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_int, ctypes.c_size_t,
                                           ctypes.c_void_p]),
    "fmi2SetupExperiment": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_int, ctypes.c_double,
                                           ctypes.c_double, ctypes.c_int, ctypes.c_double]),
    "fmi2EnterInitializationMode": (ctypes.c_int, [ctypes.c_void_p]),
    "fmi2ExitInitializationMode": (ctypes.c_int, [ctypes.c_void_p]),
    "fmi2Terminate": (ctypes.c_int, [ctypes.c_void_p]),
    "fmi2Reset": (ctypes.c_int, [ctypes.c_void_p]),
    "fmi2DoStep": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_double, ctypes.c_double,
                                  ctypes.c_int]),
    "fmi2CancelStep": (ctypes.c_int, [ctypes.c_void_p]),
    "fmi2GetRealStatus": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p]),
    "fmi2GetFMUstate": (ctypes.c_int, [ctypes.c_void_p, ctypes.c_void_p]),
}
for _kind in ("Real", "Integer", "Boolean", "String"):
    for _way in ("Get", "Set"):
        _PROTOTYPES[f"fmi2{_way}{_kind}"] = (ctypes.c_int, [ctypes.c_void_p, ctypes.c_void_p,
                                                            ctypes.c_size_t, ctypes.c_void_p])


class Fmi2Library:
    """The binary of an unpacked native FMU, its model description and a logger."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        root = ElementTree.parse(self.folder / "modelDescription.xml").getroot()
        self.guid = root.get("guid")
        identifier = root.find("CoSimulation").get("modelIdentifier")
        self.vr = {v.get("name"): int(v.get("valueReference"))
                   for v in root.find("ModelVariables")}
        self.lib = ctypes.CDLL(str(self.folder / "binaries" / "linux64" / f"{identifier}.so"))
        for name, (restype, argtypes) in _PROTOTYPES.items():
            function = getattr(self.lib, name)
            function.restype, function.argtypes = restype, argtypes
        self.raw: list[tuple[int, str]] = []
        self._logger = LOGGER(self._log)
        self.callbacks = Callbacks(self._logger, ALLOCATE(0), FREE(0), STEP_FINISHED(0), None)

    def _log(self, environment, instance, status, category, message):
        self.raw.append((status, message.decode()))

    def lines(self, status: int = ERROR) -> list[str]:
        """The messages of ``status`` as a host prints them."""
        out = []
        for s, text in self.raw:
            if s != status:
                continue
            assert "%" not in text.replace("%%", ""), f"a lone % in the format {text!r}"
            out.append(text.replace("%%", "%"))
        return out

    def last_error(self) -> str:
        errors = self.lines(ERROR)
        assert errors, f"no error logged; the log: {self.raw}"
        return errors[-1]

    def resource_uri(self) -> bytes:
        return (self.folder / "resources").as_uri().encode()

    def instantiate(self, name=b"instance1", kind=CO_SIMULATION, guid=None, resources=None,
                    callbacks=True):
        """fmi2Instantiate with this FMU's GUID and resources unless told otherwise;
        ``callbacks``: True (ours), None (a NULL pointer) or a Callbacks."""
        pointer = (ctypes.byref(self.callbacks) if callbacks is True
                   else None if callbacks is None else ctypes.byref(callbacks))
        return self.lib.fmi2Instantiate(name, kind, self.guid.encode() if guid is None
                                        else guid, self.resource_uri() if resources is None
                                        else resources, pointer, 0, 1)

    def __getattr__(self, name):
        return getattr(self.lib, name)

    # -- typed value access -------------------------------------------------------------

    def set_real(self, c, names, values) -> int:
        vr = (ctypes.c_uint * len(names))(*(self.vr[n] if isinstance(n, str) else n
                                            for n in names))
        x = (ctypes.c_double * len(values))(*values)
        return self.lib.fmi2SetReal(c, vr, len(names), x)

    def set_integer(self, c, names, values) -> int:
        vr = (ctypes.c_uint * len(names))(*(self.vr[n] for n in names))
        x = (ctypes.c_int * len(values))(*values)
        return self.lib.fmi2SetInteger(c, vr, len(names), x)

    def get_real(self, c, names) -> tuple[int, list[float]]:
        vr = (ctypes.c_uint * len(names))(*(self.vr[n] for n in names))
        x = (ctypes.c_double * len(names))(*[math.nan] * len(names))
        return self.lib.fmi2GetReal(c, vr, len(names), x), list(x)

    def initialised(self, parameters: dict[str, float] | None = None):
        """A new instance after fmi2ExitInitializationMode (asserted OK)."""
        c = self.instantiate()
        assert c, self.raw
        assert self.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == OK
        if parameters:
            assert self.set_real(c, list(parameters), list(parameters.values())) == OK
        assert self.fmi2EnterInitializationMode(c) == OK
        assert self.fmi2ExitInitializationMode(c) == OK, self.raw
        return c
