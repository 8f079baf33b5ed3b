"""The environment a non-Python FMI host needs to run our FMUs with this Python.

pythonfmu's linux64 binary calls the Python C API but does not link libpython:
inside a Python process (fmpy, libcosimpy) the symbols are already there, in a C,
C++ or Rust host they are not, and loading the binary fails with
``undefined symbol: _Py_NoneStruct``.  The embedded interpreter must also find
its standard library and the packages the FMUs import (numpy, scipy).  So a host
process needs, for the interpreter that has those packages:

``LD_PRELOAD``
    the shared libpython of that interpreter, so that its symbols are global
    before the FMU binary is loaded;
``PYTHONHOME``
    ``sys.base_prefix``: where the standard library lives (a virtual
    environment has none of its own);
``PYTHONPATH``
    every entry of ``sys.path`` outside the standard library: the
    site-packages folders (of the virtual environment, if any) and what
    ``.pth`` files added, which the embedded interpreter would not find
    from ``PYTHONHOME`` alone;
``PATH``
    the interpreter's ``bin`` folder first, for tools that look up ``python3``.

``python -m fmus.hostenv`` (or ``riser-cosim host-env``) prints these as shell
``export`` lines; ``--json`` prints the values those lines give in this shell as
JSON (``PATH`` with the current ``PATH`` after the interpreter's folder, as the
export line has it); ``-- COMMAND ...`` runs a command in that environment (status
127 when it is not found, 126 when it cannot run, as env(1)). This module imports
nothing from pythonfmu.
"""
from __future__ import annotations

import argparse
import json
import os
import shlex
import sys
import sysconfig
from pathlib import Path

#: the variables this module sets, in the order it prints them
VARIABLES = ("LD_PRELOAD", "PYTHONHOME", "PYTHONPATH", "PATH")


class HostEnvError(RuntimeError):
    """The current interpreter cannot serve a non-Python host."""


def libpython_path() -> Path:
    """The shared libpython of the running interpreter.

    Looks in ``LIBDIR`` (and its multiarch subfolder) for ``INSTSONAME`` (e.g.
    ``libpython3.11.so.1.0``) and then ``LDLIBRARY`` (e.g. ``libpython3.11.so``).
    Raises :class:`HostEnvError` when there is none, as for an interpreter built
    without ``--enable-shared`` and no separate libpython package.
    """
    cfg = sysconfig.get_config_var
    names = [n for n in (cfg("INSTSONAME"), cfg("LDLIBRARY")) if n and ".so" in n]
    version = f"{sys.version_info.major}.{sys.version_info.minor}"
    abiflags = getattr(sys, "abiflags", "")
    names.append(f"libpython{version}{abiflags}.so.1.0")
    folders = [cfg("LIBDIR"), os.path.join(cfg("LIBDIR") or "", cfg("MULTIARCH") or ""),
               cfg("LIBPL"), os.path.join(sys.base_prefix, "lib")]
    for folder in folders:
        if not folder:
            continue
        for name in names:
            candidate = Path(folder) / name
            if candidate.is_file():
                return candidate
    raise HostEnvError(
        f"no shared libpython{version} found for {sys.executable} (looked for "
        f"{', '.join(dict.fromkeys(names))} in "
        f"{', '.join(dict.fromkeys(f for f in folders if f))}); "
        "use a Python built with --enable-shared, or install the distribution's "
        f"libpython{version} package"
    )


def _stdlib_folders() -> list[Path]:
    paths = sysconfig.get_paths()
    folders = {Path(paths[k]).resolve() for k in ("stdlib", "platstdlib") if k in paths}
    folders.add(Path(sys.base_prefix, "lib", f"python{sys.version_info.major}"
                     f"{sys.version_info.minor}.zip").resolve())
    return sorted(folders)


def python_path() -> list[str]:
    """``sys.path`` without the standard library, its first entry and duplicates.

    The first entry is the folder of the running script (or the current folder
    for ``-m`` and ``-c``), which describes this process, not the environment.
    """
    stdlib = _stdlib_folders()
    site_folders = {Path(p).resolve() for p in _site_packages()}
    kept: dict[str, None] = {}
    entries = list(sys.path)
    if entries and not sys.flags.safe_path:
        entries = entries[1:]  # the script's folder or the current one, not the env's
    for entry in entries:
        if not entry:
            continue
        path = Path(entry).resolve()
        if not path.exists():
            continue
        in_stdlib = any(path == s or s in path.parents for s in stdlib)
        if in_stdlib and path not in site_folders:
            continue
        kept.setdefault(str(path), None)
    for folder in _site_packages():  # present even if the interpreter ran with -S
        if Path(folder).is_dir():
            kept.setdefault(str(Path(folder).resolve()), None)
    return list(kept)


def _site_packages() -> list[str]:
    paths = sysconfig.get_paths()
    return list(dict.fromkeys(paths[k] for k in ("purelib", "platlib") if k in paths))


def host_environment(base: dict[str, str] | None = None) -> dict[str, str]:
    """The variables a non-Python host needs, as exact values.

    With ``base`` (e.g. ``os.environ``), returns a full environment for a child
    process: ``base`` with these variables set, an existing ``LD_PRELOAD`` kept
    after libpython and an existing ``PATH`` after the interpreter's folder.
    """
    bindir = str(Path(sys.executable).parent)
    env = {
        "LD_PRELOAD": str(libpython_path()),
        "PYTHONHOME": sys.base_prefix,
        "PYTHONPATH": os.pathsep.join(python_path()),
        "PATH": bindir,
    }
    if base is None:
        return env
    full = dict(base)
    for key in ("LD_PRELOAD", "PATH"):
        old = base.get(key, "")
        sep = ":" if key == "LD_PRELOAD" else os.pathsep
        full[key] = env[key] + (sep + old if old else "")
    full["PYTHONHOME"] = env["PYTHONHOME"]
    full["PYTHONPATH"] = env["PYTHONPATH"]
    return full


def export_lines(env: dict[str, str] | None = None) -> str:
    """Shell lines that set the environment; ``PATH`` keeps what the shell has."""
    env = host_environment() if env is None else env
    lines = []
    for key in VARIABLES:
        if key == "PATH":
            lines.append(f'export PATH={shlex.quote(env[key])}:"$PATH"')
        else:
            lines.append(f"export {key}={shlex.quote(env[key])}")
    return "\n".join(lines) + "\n"


def create_command_parser(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser.description = ("Print the environment (LD_PRELOAD, PYTHONHOME, PYTHONPATH, PATH) "
                          "that a non-Python FMI host needs to run the FMUs with this Python.")
    parser.add_argument("--json", action="store_true", help="print JSON instead of export lines")
    parser.add_argument("command", nargs=argparse.REMAINDER,
                        help="after '--': a command to run in that environment")
    return parser


def json_environment(env: dict[str, str] | None = None,
                     base: dict[str, str] | None = None) -> dict[str, str]:
    """The values the export lines give in a shell whose environment is ``base``
    (default: this process's): the same, with ``PATH`` resolved as the interpreter's
    folder followed by the ``PATH`` of ``base``."""
    env = dict(host_environment() if env is None else env)
    base = os.environ if base is None else base
    if base.get("PATH"):
        env["PATH"] = env["PATH"] + os.pathsep + base["PATH"]
    return env


def _error(message: str) -> None:
    print(f"riser-cosim: error: host-env: {message}", file=sys.stderr)


def main(argv: list[str] | None = None) -> int:
    parser = create_command_parser(argparse.ArgumentParser(prog="riser-cosim host-env"))
    args = parser.parse_args(argv)
    command = args.command[1:] if args.command[:1] == ["--"] else args.command
    try:
        if command:
            env = host_environment(dict(os.environ))
        else:
            env = host_environment()
    except HostEnvError as error:
        _error(str(error))
        return 1
    if command:
        sys.stdout.flush()
        try:
            os.execvpe(command[0], command, env)
        except FileNotFoundError:
            _error(f"cannot run {command[0]!r}: command not found")
            return 127
        except OSError as error:  # e.g. not executable; strerror, not the bytes path
            _error(f"cannot run {command[0]!r}: {error.strerror or type(error).__name__}")
            return 126
    if args.json:
        print(json.dumps(json_environment(env), indent=2))
    else:
        sys.stdout.write(export_lines(env))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
