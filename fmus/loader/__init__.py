"""The loader: the binary that lets our FMUs run in a host without Python.

pythonfmu's binary calls the Python C API without linking libpython, so by itself
it loads only into a process that has Python (fmpy, libcosimpy). ``fmu_loader.c``
beside this module is a small C library that becomes the FMU's binary
(``binaries/<platform>/<identifier>.so``); pythonfmu's binary is packed beside it as
``<identifier>.pythonfmu.so``. At the first instantiation the loader uses the
interpreter of a Python host if there is one, and otherwise loads the libpython
recorded here at build time (``resources/python_runtime.txt``), starts it with the
recorded home and module search path, and then loads the real binary and forwards
every FMI call to it. The comment at the top of ``fmu_loader.c`` has the details.

:func:`install_loader` puts the loader into a built FMU; :func:`runtime_text` is
what it records about the Python that builds. Building the loader needs a C
compiler (``$CC`` or ``gcc``), the Python headers and a shared libpython; where one
is missing :class:`LoaderUnavailableError` says which.
"""
from __future__ import annotations

import functools
import json
import os
import shutil
import subprocess
import sys
import sysconfig
import tempfile
import zipfile
from pathlib import Path

from fmus.hostenv import HostEnvError, libpython_path
from fmus.recipes import LOADER_SOURCES
from ssp.cosim.files import atomic_file

SOURCE = LOADER_SOURCES[0]
#: where the recorded Python is written inside the FMU
RUNTIME_MEMBER = "resources/python_runtime.txt"
#: the suffix of pythonfmu's own binary, beside the loader
REAL_SUFFIX = ".pythonfmu.so"
#: the binaries folder of each FMI version on Linux x86_64
PLATFORM = {2: "linux64", 3: "x86_64-linux"}


class LoaderUnavailableError(RuntimeError):
    """The loader cannot be built with this compiler or this Python."""


def _module_search_path() -> list[str]:
    """``sys.path`` of a fresh interpreter of this Python, without its first entry
    (the current folder): the standard library, site-packages and what ``.pth``
    files and ``PYTHONPATH`` add, every entry that exists."""
    code = "import json, sys; print(json.dumps(sys.path[1:]))"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=tempfile.gettempdir()).stdout
    return [p for p in dict.fromkeys(json.loads(out)) if p and os.path.exists(p)]


@functools.lru_cache(maxsize=None)
def runtime_text() -> str:
    """The lines of ``resources/python_runtime.txt`` for the running Python."""
    try:
        libpython = libpython_path()
    except HostEnvError as error:
        raise LoaderUnavailableError(str(error)) from None
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    lines = [
        "# The Python this FMU starts in a host without Python (written by riser-cosim build).",
        "# On another machine, point these at a Python " + version
        + " with numpy and scipy.",
        f"executable={sys.executable}",
        f"version={version}",
        f"libpython={libpython}",
        f"home={sys.base_prefix}",
        *(f"path={p}" for p in _module_search_path()),
    ]
    return "\n".join(lines) + "\n"


def compile_loader(dest: Path, fmi_major: int, cc: str | None = None) -> Path:
    """Compile ``fmu_loader.c`` for FMI ``fmi_major`` (2 or 3) into ``dest/loader.so``."""
    cc = cc or os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise LoaderUnavailableError(f"no C compiler {cc!r} on PATH")
    include = sysconfig.get_paths()["include"]
    if not Path(include, "Python.h").is_file():
        raise LoaderUnavailableError(f"no Python.h in {include} (install the Python headers)")
    out = Path(dest) / "loader.so"
    proc = subprocess.run(
        [cc, "-std=c11", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror",
         f"-DFMI_MAJOR={fmi_major}", f"-I{include}", "-o", str(out), str(SOURCE),
         "-ldl", "-lpthread"],
        capture_output=True, text=True)
    if proc.returncode != 0:
        raise LoaderUnavailableError(f"{cc} failed on {SOURCE.name}: {proc.stderr.strip()}")
    return out


def install_loader(fmu: Path, identifier: str, fmi_major: int = 2,
                   runtime: str | None = None) -> Path:
    """Make the loader the linux binary of the built FMU ``fmu``, in place, atomically
    (with the result writer, ``ssp.cosim.files.atomic_file``).

    pythonfmu's binary ``binaries/<platform>/<identifier>.so`` is renamed
    ``<identifier>.pythonfmu.so``, the loader takes its name, and ``runtime`` (default
    :func:`runtime_text`) is written to ``resources/python_runtime.txt``. Other
    platforms' binaries are left as they are.
    """
    fmu = Path(fmu)
    runtime = runtime_text() if runtime is None else runtime
    folder = f"binaries/{PLATFORM[fmi_major]}/"
    binary = folder + identifier + ".so"
    with tempfile.TemporaryDirectory(prefix="riser_loader_") as tmp:
        loader = compile_loader(Path(tmp), fmi_major).read_bytes()
        # the result writer: a new file beside the FMU (never through a symlink), renamed
        # over it when complete; removed on any error, the FMU left as it was
        with zipfile.ZipFile(fmu) as zin, \
                atomic_file(fmu, binary=True, suffix=".fmu.tmp") as out, \
                zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as zout:
            names = zin.namelist()
            if binary not in names:
                raise LoaderUnavailableError(f"{fmu.name} has no {binary}")
            for info in zin.infolist():
                if info.filename == RUNTIME_MEMBER:
                    continue
                data = zin.read(info)
                if info.filename == binary:
                    info.filename = folder + identifier + REAL_SUFFIX
                zout.writestr(info, data)
            entry = zipfile.ZipInfo(binary, date_time=zin.getinfo(binary).date_time)
            entry.external_attr = 0o755 << 16
            entry.compress_type = zipfile.ZIP_DEFLATED
            zout.writestr(entry, loader)
            zout.writestr(zipfile.ZipInfo(RUNTIME_MEMBER, entry.date_time), runtime,
                          compress_type=zipfile.ZIP_DEFLATED)
    return fmu


def sources() -> list[Path]:
    """The files whose change makes an FMU with the loader stale."""
    return list(LOADER_SOURCES)
