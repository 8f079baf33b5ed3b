"""Drive a native component model (fmus/csrc/<component>_model.c) through ctypes.

``build_library(name)`` compiles the model of the FMU ``name`` (a key of fmus/build.py's
RECIPES), its core's kernel.c and pyrepr.c, with the variable table generated from the
pythonfmu edition's model description, into a shared library (once per process and
name). ``NativeModel`` wraps one core of it: model_new / model_start / model_retune /
model_step / model_free on a numpy values array, with the values set and read by FMI
name. Tests compare it with the Python cores, without the FMI wrapper in between.
"""
from __future__ import annotations

import ctypes
import functools
import subprocess
import tempfile
from pathlib import Path

import numpy as np

import ckernel
from fmus import build, nativebuild

MESSAGE_SIZE = 640
_FOLDER = Path(tempfile.mkdtemp(prefix="riser_native_"))


@functools.lru_cache(maxsize=None)
def description(name: str) -> str:
    """The model description of the pythonfmu edition of ``name``, built once."""
    fmu = build.build_one(name, _FOLDER / "fmus")
    return nativebuild.pythonfmu_description(fmu)


@functools.lru_cache(maxsize=None)
def rows(name: str) -> tuple:
    return tuple(nativebuild.rows_fmi2(description(name)))


@functools.lru_cache(maxsize=None)
def build_library(name: str, dest: Path | None = None) -> Path:
    """The shared library of the native model of ``name``, compiled into ``dest``."""
    recipe = build.RECIPES[name]
    model, kernel = nativebuild.MODELS[name]
    folder = Path(dest if dest is not None else _FOLDER) / name
    folder.mkdir(parents=True, exist_ok=True)
    table = rows(name)
    (folder / "model_table.h").write_text(nativebuild.table_header(
        recipe.identifier, "{guid}", recipe.variant or "", list(table), list(table)))
    library = folder / f"{name}{ckernel.SUFFIX}"
    command = [ckernel.compiler() or "cc", *ckernel.FLAGS, "-Wall", "-Werror",
               f"-I{folder}", f"-I{nativebuild.CSRC}",
               str(nativebuild.CSRC / model), str(kernel), str(nativebuild.CSRC / "pyrepr.c"),
               "-o", str(library), "-lm"]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{model}: compilation failed:\n{done.stderr}")
    return library


@functools.lru_cache(maxsize=None)
def _load(name: str) -> ctypes.CDLL:
    lib = ctypes.CDLL(str(build_library(name)))
    values = ctypes.POINTER(ctypes.c_double)
    lib.model_new.restype = ctypes.c_void_p
    lib.model_new.argtypes = []
    lib.model_start.restype = ctypes.c_int
    lib.model_start.argtypes = [ctypes.c_void_p, values, ctypes.c_double, ctypes.c_char_p]
    lib.model_retune.restype = ctypes.c_int
    lib.model_retune.argtypes = [ctypes.c_void_p, values, ctypes.c_char_p]
    lib.model_step.restype = ctypes.c_int
    lib.model_step.argtypes = [ctypes.c_void_p, values, ctypes.c_double, ctypes.c_double,
                               ctypes.c_char_p]
    lib.model_free.restype = None
    lib.model_free.argtypes = [ctypes.c_void_p]
    return lib


class NativeError(RuntimeError):
    """A model call returned an error; ``message`` is its line."""

    def __init__(self, call: str, message: str):
        self.message = message
        super().__init__(f"{call}: {message}")


class NativeModel:
    """One core of the native model of ``name``, its values at their start values.

    ``start``, ``step`` and ``retune`` raise NativeError on an error and return the
    warning line ("" when there is none)."""

    def __init__(self, name: str):
        self.name = name
        self.lib = _load(name)
        self.rows = rows(name)
        self.slot = {r.name: r.slot for r in self.rows}
        self.values = np.array([r.start for r in self.rows], dtype=float)
        self.core = self.lib.model_new()
        if not self.core:
            raise MemoryError(name)

    def __setitem__(self, name: str, value: float) -> None:
        self.values[self.slot[name]] = value

    def __getitem__(self, name: str) -> float:
        return float(self.values[self.slot[name]])

    def set(self, values: dict) -> None:
        for name, value in values.items():
            self[name] = value

    def get(self, names) -> np.ndarray:
        return self.values[[self.slot[n] for n in names]].copy()

    def names(self, causality: str) -> list[str]:
        """The FMI names of causality 'p', 'i' or 'o', in table order."""
        return [r.name for r in self.rows if r.causality == causality]

    def _call(self, call: str, rc: int, message: ctypes.Array) -> str:
        text = message.value.decode()
        if rc > 0:
            raise NativeError(call, text)
        return text if rc < 0 else ""

    def _pointer(self):
        return self.values.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def start(self, start_time: float = 0.0) -> str:
        message = ctypes.create_string_buffer(MESSAGE_SIZE)
        return self._call("start", self.lib.model_start(self.core, self._pointer(),
                                                         start_time, message), message)

    def retune(self) -> str:
        message = ctypes.create_string_buffer(MESSAGE_SIZE)
        return self._call("retune", self.lib.model_retune(self.core, self._pointer(),
                                                           message), message)

    def step(self, t: float, h: float) -> str:
        message = ctypes.create_string_buffer(MESSAGE_SIZE)
        return self._call("step", self.lib.model_step(self.core, self._pointer(), t, h,
                                                       message), message)

    def free(self) -> None:
        if getattr(self, "core", None):
            self.lib.model_free(self.core)
            self.core = None

    def __del__(self):
        self.free()


@functools.lru_cache(maxsize=None)
def paper_run(stop: float = 200.0) -> dict[str, np.ndarray]:
    """The columns of ``riser-cosim run --stop STOP --out FILE`` (the paper's closed loop
    with the pythonfmu FMUs), by column name; run once per process."""
    from ssp.cli import main

    out = _FOLDER / f"paper_{stop!r}.csv"
    status = main(["run", "--stop", repr(stop), "--out", str(out)])
    if status != 0:
        raise RuntimeError(f"riser-cosim run failed with status {status}")
    header = out.read_text().split("\n", 1)[0].split(",")
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    return {name: data[:, k] for k, name in enumerate(header)}
