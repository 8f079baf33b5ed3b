"""The C host ``fmi2_host`` and what it takes to run our FMUs in it.

``fmi2_host.c`` is a small FMI 2.0 co-simulation host with no dependency but libc
and libdl.  This module compiles it, unpacks an FMU for it and runs it in the
environment of :mod:`fmus.hostenv`; see ``README.md`` beside it.
"""
from __future__ import annotations

import os
import shutil
import subprocess
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

HOST_SOURCE = Path(__file__).resolve().with_name("fmi2_host.c")


def targets_windows(cc: str) -> bool:
    """True when the compiler ``cc`` builds for Windows (mingw-w64): its target triple
    (``-dumpmachine``) names mingw or windows."""
    done = subprocess.run([cc, "-dumpmachine"], capture_output=True, text=True)
    return done.returncode == 0 and any(w in done.stdout for w in ("mingw", "windows"))


def compile_host(dest: Path, cc: str | None = None) -> Path:
    """Compile ``fmi2_host.c`` into the folder ``dest``; return the executable.

    ``cc`` defaults to ``$CC`` or ``gcc``. Warnings are errors: the source is
    kept clean under ``-Wall -Wextra``. A compiler for Windows
    (``x86_64-w64-mingw32-gcc``) gives ``fmi2_host.exe``, which loads an FMU's
    ``binaries/win64`` DLL; it needs only the system's DLLs (libgcc linked in, the
    C runtime's printf replaced by mingw's C99 one so that ``%.17g`` is exact).
    """
    cc = cc or os.environ.get("CC", "gcc")
    if shutil.which(cc) is None:
        raise FileNotFoundError(f"no C compiler {cc!r} on PATH")
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    if targets_windows(cc):
        exe = dest / "fmi2_host.exe"
        platform = ["-D__USE_MINGW_ANSI_STDIO=1", "-static-libgcc"]
        libraries = []
    else:
        exe = dest / "fmi2_host"
        platform, libraries = [], ["-ldl"]
    subprocess.run([cc, "-std=c11", "-O2", "-Wall", "-Wextra", "-Werror", *platform,
                    "-o", str(exe), str(HOST_SOURCE), *libraries], check=True,
                   capture_output=True, text=True)
    return exe


def unpack_fmu(fmu: Path, dest: Path) -> Path:
    """Unzip ``fmu`` into the folder ``dest`` (created); return it."""
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(fmu) as z:
        z.extractall(dest)
    return dest


@dataclass
class HostRun:
    """What one run of ``fmi2_host`` gave: exit status, messages, recorded table."""

    returncode: int
    stderr: str
    names: list[str] = field(default_factory=list)
    values: np.ndarray = field(default_factory=lambda: np.empty((0, 0)))

    def column(self, name: str) -> np.ndarray:
        return self.values[:, self.names.index(name)]


def write_input_table(path: Path, times: Sequence[float],
                      columns: Mapping[str, Sequence[float]]) -> Path:
    """Write a ``-U`` input table: ``time`` and one column per input, ``%.17g``."""
    path = Path(path)
    names = list(columns)
    rows = ["time," + ",".join(names)]
    for i, t in enumerate(times):
        rows.append(",".join(f"{v:.17g}" for v in [t] + [columns[n][i] for n in names]))
    path.write_text("\n".join(rows) + "\n")
    return path


def run_host(exe: Path, fmu_dir: Path, *, stop: float, step: float, instances: int = 1,
             parameters: Sequence[str] = (), inputs: Sequence[str] = (),
             input_table: Path | None = None, outputs: Sequence[str] = (),
             options: Sequence[str] = (), env: Mapping[str, str] | None = None,
             csv: Path | None = None, timeout: float = 600) -> HostRun:
    """Run ``fmi2_host`` on the unpacked FMU ``fmu_dir``; read its CSV if it wrote one.

    ``parameters`` and ``inputs`` are ``[K:]VAR=X`` strings for ``-p`` and ``-u``.
    ``env`` defaults to :func:`fmus.hostenv.host_environment` over ``os.environ``.
    """
    from fmus.hostenv import host_environment

    csv = Path(csv) if csv is not None else Path(fmu_dir).with_suffix(".csv")
    args = [str(exe), "-t", repr(stop), "-h", repr(step), "-n", str(instances),
            "-c", str(csv)]
    for p in parameters:
        args += ["-p", p]
    for u in inputs:
        args += ["-u", u]
    if input_table is not None:
        args += ["-U", str(input_table)]
    for o in outputs:
        args += ["-o", o]
    args += list(options) + [str(fmu_dir)]
    env = dict(env) if env is not None else host_environment(dict(os.environ))
    if csv.exists():
        csv.unlink()
    proc = subprocess.run(args, env=env, capture_output=True, text=True, timeout=timeout)
    run = HostRun(proc.returncode, proc.stderr)
    if csv.is_file() and csv.stat().st_size > 0:
        with open(csv) as f:
            run.names = f.readline().strip().split(",")
        run.values = np.loadtxt(csv, delimiter=",", skiprows=1, ndmin=2)
    return run
