"""Drive a native component model (fmus/csrc/<component>_model.c, model.h) through ctypes.

The native FMUs are one FMI wrapper around one model; this harness replaces the wrapper
with Python, so a model is tested on its own: ``compile_model(name, folder)`` builds the
pythonfmu edition of the FMU ``name`` (a key of fmus/build.py's RECIPES) to read its model
description, writes the generated ``model_table.h`` from it (fmus/nativebuild.py), and
compiles the model, its core's kernel and pyrepr.c into a shared library with the
native build's flags (no fused multiply-add) and warnings. A ``Core`` holds
one ``native_core`` and the flat values array the wrapper would own.
"""
from __future__ import annotations

import ctypes
import functools
import subprocess
import tempfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np

import ckernel
from fmus import nativebuild
from fmus.build import RECIPES, build_one

_DOUBLES = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
MESSAGE_SIZE = 640          # NATIVE_MESSAGE_SIZE of model.h


class NativeLibrary:
    """The compiled model of one FMU: its library, table rows and slots by name."""

    def __init__(self, name: str, library: Path, rows: list[nativebuild.Row]) -> None:
        self.name = name
        self.path = library
        self.rows = rows
        self.slots = {row.name: row.slot for row in rows}
        self.start_values = np.array([row.start for row in rows])
        lib = self.lib = ctypes.CDLL(str(library))
        lib.model_new.restype = ctypes.c_void_p
        lib.model_new.argtypes = []
        lib.model_start.restype = ctypes.c_int
        lib.model_start.argtypes = [ctypes.c_void_p, _DOUBLES, ctypes.c_double, ctypes.c_char_p]
        lib.model_retune.restype = ctypes.c_int
        lib.model_retune.argtypes = [ctypes.c_void_p, _DOUBLES, ctypes.c_char_p]
        lib.model_step.restype = ctypes.c_int
        lib.model_step.argtypes = [ctypes.c_void_p, _DOUBLES, ctypes.c_double,
                                   ctypes.c_double, ctypes.c_char_p]
        lib.model_free.restype = None
        lib.model_free.argtypes = [ctypes.c_void_p]

    def names(self, causality: str) -> list[str]:
        """The names of the slots of one causality: 'p', 'i' or 'o', in table order."""
        return [row.name for row in self.rows if row.causality == causality]

    def core(self, **values: float) -> "Core":
        """A new core with the start values, ``values`` (name=value) set over them."""
        core = Core(self)
        for name, value in values.items():
            core[name] = value
        return core


class Core:
    """One native_core and its values array; ``start``/``retune``/``step`` return
    (status, message) as the model returned them; ``free`` is idempotent."""

    def __init__(self, library: NativeLibrary) -> None:
        self.library = library
        self.values = library.start_values.copy()
        self.handle = library.lib.model_new()
        if not self.handle:
            raise MemoryError("model_new returned NULL")

    def __setitem__(self, name: str, value: float) -> None:
        self.values[self.library.slots[name]] = value

    def __getitem__(self, name: str) -> float:
        return float(self.values[self.library.slots[name]])

    def get(self, names: list[str]) -> np.ndarray:
        return self.values[[self.library.slots[n] for n in names]]

    def _call(self, function, *args) -> tuple[int, str]:
        message = ctypes.create_string_buffer(MESSAGE_SIZE)
        status = function(self.handle, self.values, *args, message)
        return status, message.value.decode()

    def start(self, start_time: float = 0.0) -> tuple[int, str]:
        return self._call(self.library.lib.model_start, start_time)

    def retune(self) -> tuple[int, str]:
        return self._call(self.library.lib.model_retune)

    def step(self, t: float, h: float) -> tuple[int, str]:
        return self._call(self.library.lib.model_step, t, h)

    def free(self) -> None:
        if self.handle:
            self.library.lib.model_free(self.handle)
            self.handle = None

    def __del__(self) -> None:
        self.free()


def compile_model(name: str, folder: Path) -> NativeLibrary:
    """Build the pythonfmu edition of ``name`` into ``folder``, write the model's table and
    compile the model into ``folder/<name>_model.so``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fmu = build_one(name, folder)
    description = nativebuild.pythonfmu_description(fmu)
    rows = nativebuild.rows_fmi2(description)
    guid = ElementTree.fromstring(description).get("guid")
    recipe = RECIPES[name]
    (folder / "model_table.h").write_text(
        nativebuild.table_header(recipe.identifier, guid, recipe.variant or "", rows, rows))
    model_file, kernel = nativebuild.MODELS[name]
    model = nativebuild.CSRC / model_file
    sources = [model, nativebuild.CSRC / "pyrepr.c"]
    if not nativebuild.kernel_included(model):
        sources.append(kernel)
    library = folder / f"{name}_model{ckernel.SUFFIX}"
    # the native build's flags and warnings, but the model's functions left visible
    command = [*ckernel.compiler().split(), *nativebuild.FLAGS, *nativebuild.WARNINGS,
               "-fPIC", "-shared", "-I", str(folder),
               "-I", str(nativebuild.CSRC), "-I", str(kernel.parent), "-o", str(library),
               *map(str, sources), "-lm"]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"{model_file}: the compiler failed:\n{done.stderr}")
    return NativeLibrary(name, library, rows)


# -- raising calls, for tests that compare a model with a Python core ------------------

_FOLDER = Path(tempfile.mkdtemp(prefix="riser_native_"))


@functools.lru_cache(maxsize=None)
def library(name: str) -> NativeLibrary:
    """The compiled model of ``name``, once per process."""
    return compile_model(name, _FOLDER / name)


class NativeError(RuntimeError):
    """A model call returned an error; ``message`` is its line."""

    def __init__(self, call: str, message: str):
        self.message = message
        super().__init__(f"{call}: {message}")


class Model:
    """A ``Core`` of ``library(name)`` whose ``start``, ``retune`` and ``step`` raise
    NativeError on an error and return the warning line ("" when there is none)."""

    def __init__(self, name: str):
        self.library = library(name)
        self.rows = self.library.rows
        self.lib = self.library.lib
        self.core = self.library.core()
        self.values = self.core.values

    def __setitem__(self, name: str, value: float) -> None:
        self.core[name] = value

    def __getitem__(self, name: str) -> float:
        return self.core[name]

    def set(self, values: dict) -> None:
        for name, value in values.items():
            self.core[name] = value

    def get(self, names) -> np.ndarray:
        return self.core.get(list(names)).copy()

    def names(self, causality: str) -> list[str]:
        return self.library.names(causality)

    @staticmethod
    def _raise(call: str, status: int, message: str) -> str:
        if status > 0:
            raise NativeError(call, message)
        return message if status < 0 else ""

    def start(self, start_time: float = 0.0) -> str:
        return self._raise("start", *self.core.start(start_time))

    def retune(self) -> str:
        return self._raise("retune", *self.core.retune())

    def step(self, t: float, h: float) -> str:
        return self._raise("step", *self.core.step(t, h))

    def free(self) -> None:
        self.core.free()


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


class Agreement:
    """Collects native against Python outputs and checks them within ``rtol``, counting
    the bit-identical ones."""

    def __init__(self, rtol: float):
        self.rtol = rtol
        self.checked = self.identical = 0

    def check(self, native: np.ndarray, python: np.ndarray, where: str) -> None:
        np.testing.assert_allclose(native, python, rtol=self.rtol, atol=0.0, err_msg=where)
        self.checked += native.size
        self.identical += int(np.sum(native.view(np.int64) == python.view(np.int64)))
