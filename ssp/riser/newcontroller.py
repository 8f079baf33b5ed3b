"""``riser-cosim new-controller``: a ready pythonfmu controller for the riser system.

:func:`write_controller` writes, into a folder of its own,

- ``NAME.py``: a plain pythonfmu 0.7.0 slave script with the exact interface every
  controller of the riser system shares (the twelve tip inputs, the three ``command_j``
  outputs, optional monitors) and a documented ``compute(...)`` to fill in. As written,
  it is a damper, ``command_j = -damping_j * tip_vel_j``;
- ``pythonfmu_compat.py``: the workarounds for pythonfmu 0.7.0's binary, which the
  script imports (so ``pythonfmu build -f NAME.py pythonfmu_compat.py`` works as well as
  ``riser-cosim build-controller NAME.py``);
- ``test_NAME.py``: a pytest file that builds the FMU, validates the riser system with it
  swapped in and runs it;
- ``README.md``: the commands and the interface table.

The script, the test and the README are ``string.Template`` files in
``ssp/riser/templates/`` (``controller.py.tmpl``, ``test_controller.py.tmpl``,
``controller_README.md.tmpl``; ``$$`` is a literal dollar sign there). The interface is
taken from the controller package (``controller.interface``), the one
home of the names, so the generated script cannot drift from the shipped variants.

A controller's name (:func:`check_name`) is the script's module name, its class name and
the FMU's model identifier: a Python identifier that is no keyword, no built-in, no name
of a module the FMU imports (pythonfmu, fmpy, numpy, scipy, tqdm, the project's packages,
the standard library's), none of the names the templates use themselves (``compute``,
``PARAMETERS``, ``np``, ``main``, ...: a class of that name would replace them), and at
most :data:`MAX_NAME` characters, so every file made from it has a valid file name.
A failed :func:`write_controller` leaves nothing behind.
"""
from __future__ import annotations

import ast
import builtins
import contextlib
import functools
import keyword
import re
import string
import sys
from importlib.resources import files as package_files
from pathlib import Path

from controller.interface import COMMAND_NAMES, MEASUREMENT_NAMES, MONITOR_TABLE
from fmus import build as builder

from ..cosim.files import check_writable, write_bytes, write_text
from ..errors import UserError, one_line
from ..inputs import check_regular, read_bytes
from .signals import DIRECTIONS

#: base name -> (unit, meaning) of the twelve inputs, in the order the plant outputs them
INPUTS = {
    "tip": ("m", "tip offset (vessel position) from the straight riser"),
    "tip_vel": ("m/s", "tip velocity"),
    "tip_slope": ("rad", "riser slope at the tip, dj/dz at z = L"),
    "tip_slope_rate": ("rad/s", "rate of the tip slope"),
}
#: the file templates of the new controller's script, test and README
TEMPLATES = package_files(__package__) / "templates"
MAX_SCRIPT_BYTES = 16 << 20  # a controller script (the templates' are a few kilobytes)
#: names a controller may not take: the modules packed beside it, and what it imports
_RESERVED = {"pythonfmu", "pythonfmu3", "pythonfmu_compat", "slavekit", "slavekit3",
             "slavetable", "numpy", "scipy", "fmpy", "tqdm", "controller", "plant",
             "actuator", "fmus", "ssp", "ckernel", "riser_cosim"}
#: the longest name: the longest file made from it (".NAME.fmu.XXXXXXXX", the FMU landing
#: beside its target) stays far below the 255 bytes of a file name
MAX_NAME = 64
#: the templates written as Python (their names are the script's and its test's)
_PYTHON_TEMPLATES = ("controller.py.tmpl", "test_controller.py.tmpl")


@functools.cache
def template_names() -> frozenset[str]:
    """Every name the Python templates bind or use (``compute``, ``np``, ``main``, ...),
    the controller's own name left out."""
    names: set[str] = set()
    for template in _PYTHON_TEMPLATES:
        text = _template(template).safe_substitute(name="NAME_OF_THE_CONTROLLER",
                                                   interface="", inputs="{}")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, ast.Name):
                names.add(node.id)
            elif isinstance(node, (ast.FunctionDef, ast.ClassDef)):
                names.add(node.name)
            elif isinstance(node, ast.alias):
                names.add((node.asname or node.name).split(".")[0])
            elif isinstance(node, ast.arg):
                names.add(node.arg)
    return frozenset(names - {"NAME_OF_THE_CONTROLLER"})


def check_name(name: str, command: str = "new-controller") -> str:
    """``name`` if it can be the FMU's model identifier (a Python class and module name);
    else a UserError naming it (``command``: the subcommand the message begins with)."""
    head = f"{command} {name!r}"
    if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name or ""):
        raise UserError(f"{head}: a name is a letter followed by letters, digits and "
                        f"underscores (it is the FMU's model identifier and the script's "
                        f"class name)")
    if len(name) > MAX_NAME:
        raise UserError(f"{command} '{name[:24]}...': a name has at most {MAX_NAME} "
                        f"characters (it names the FMU's files); this one has {len(name)}")
    if keyword.iskeyword(name) or keyword.issoftkeyword(name):
        raise UserError(f"{head}: a Python keyword; choose another name")
    if name in _RESERVED or name in sys.stdlib_module_names:
        raise UserError(f"{head}: the name of a Python module the FMU imports; choose "
                        f"another name")
    if name in dir(builtins) or name in template_names():
        raise UserError(f"{head}: a name the controller's script or test uses for "
                        f"something else; choose another name")
    return name


def contract_rows() -> list[tuple[str, str, str, str]]:
    """(variables, causality, unit, meaning) of the controller interface."""
    assert MEASUREMENT_NAMES == [f"{b}_{j}" for b in INPUTS for j in DIRECTIONS]
    assert COMMAND_NAMES == [f"command_{j}" for j in DIRECTIONS]
    rows = [(f"`{base}_d`, `{base}_e`, `{base}_f`", "input", unit, meaning)
            for base, (unit, meaning) in INPUTS.items()]
    rows.append(("`command_d`, `command_e`, `command_f`", "output", "N",
                 "command w_j to the actuator, held over the next step"))
    rows += [(f"`{base}_j`", "output, optional", unit or "(none)", text.replace("|", "\\|"))
             for base, unit, text in MONITOR_TABLE]
    return rows


def contract_table() -> str:
    """The controller interface as one Markdown table (README and controller/README.md)."""
    lines = ["| variables | causality | unit | meaning |", "|---|---|---|---|"]
    lines += [f"| {names} | {causality} | {unit} | {meaning} |"
              for names, causality, unit, meaning in contract_rows()]
    return "\n".join(lines) + "\n"


# -- the files ---------------------------------------------------------------------------

def _template(name: str) -> string.Template:
    """A file template of ``ssp/riser/templates/`` (``$name`` placeholders)."""
    return string.Template(TEMPLATES.joinpath(name).read_text(encoding="utf-8"))


def _interface_text() -> str:
    """The interface as plain text for the script's docstring."""
    lines = [f"    {base}_j ({unit}): {meaning}, input"
             for base, (unit, meaning) in INPUTS.items()]
    lines.append("    command_j (N): command to the actuator, output")
    lines.append("    monitors (optional outputs): " + ", ".join(
        f"{base}_j ({unit or 'no unit'})" for base, unit, _ in MONITOR_TABLE))
    return "\n".join(lines)


def write_controller(name: str, folder: Path | str | None = None) -> dict[str, Path]:
    """Write the files of controller ``name`` into ``folder`` (default: ``./name``);
    return them by role. Existing files are never overwritten (UserError)."""
    check_name(name)
    folder = Path(folder) if folder is not None else Path(name)
    files = {"script": folder / f"{name}.py", "compat": folder / "pythonfmu_compat.py",
             "test": folder / f"test_{name}.py", "readme": folder / "README.md"}
    try:
        if folder.exists() and not folder.is_dir():
            raise UserError(f"new-controller: --dir {folder}: not a folder")
        taken = [p for p in files.values() if p.exists()]
        new_folders = [p for p in (folder, *folder.parents) if not p.exists()]
    except OSError as error:  # a name too long for the file system
        raise UserError(f"new-controller: --dir {folder}: {error.strerror or error}") from None
    if taken:
        raise UserError(f"new-controller: {taken[0]} exists; give another --dir or name")
    written: list[Path] = []
    try:
        folder.mkdir(parents=True, exist_ok=True)
        inputs = "{" + ", ".join(f'"{base}": "{unit}"'
                                 for base, (unit, _) in INPUTS.items()) + "}"
        texts = {"script": _template("controller.py.tmpl").substitute(
                     name=name, interface=_interface_text(), inputs=inputs),
                 "test": _template("test_controller.py.tmpl").substitute(
                     name=name, folder=folder.as_posix()),
                 "readme": _template("controller_README.md.tmpl").substitute(
                     name=name, folder=folder.as_posix(), table=contract_table())}
        for role, path in files.items():
            written.append(path)
            if role == "compat":
                write_bytes(path, read_bytes(builder.HERE / "pythonfmu_compat.py", "module"))
            else:
                write_text(path, texts[role])
    except BaseException as error:  # nothing of a failed controller is left behind
        for path in written:
            path.unlink(missing_ok=True)
        for made in new_folders:  # the deepest first
            with contextlib.suppress(OSError):
                made.rmdir()
        if isinstance(error, OSError):
            where = error.filename or folder
            raise UserError(f"new-controller: --dir {folder}: cannot write {where}: "
                            f"{error.strerror or error}") from None
        raise
    return files


def build_controller(script: Path | str, target: Path | str | None = None) -> Path:
    """Build a controller script into an FMU (default: beside it, ``NAME.fmu``), with
    ``fmus.build.build_slave`` (the pythonfmu 0.7.0 workarounds packed beside it), which
    writes it with the result writer: atomically, never through a symlink, nothing left
    behind on failure. The target is checked first against the script and the modules
    packed beside it."""
    script = Path(script)
    if script.suffix != ".py" or not script.exists():
        raise UserError(f"build-controller {script}: no such Python script")
    check_name(script.stem, f"build-controller {script}: the script's name")
    check_regular(script, "controller script", MAX_SCRIPT_BYTES)
    target = Path(target) if target is not None else script.with_suffix(".fmu")
    if target.suffix.lower() != ".fmu":
        raise UserError(f"build-controller --out {target}: not an .fmu file name")
    # the script's folder, so it can import what lies beside it (its own modules); its
    # pythonfmu_compat.py is the one the builder packs anyway
    extra = [p for p in script.parent.glob("*.py")
             if p != script and p.name not in {k.name for k in builder.KIT}
             and not p.name.startswith("test_")]
    check_writable(target, "build-controller --out", [script, *extra])
    added = str(script.parent.resolve())
    sys.path.insert(0, added)
    try:
        return builder.build_slave(script, target, extra)
    except UserError:
        raise
    except SystemExit as stop:  # sys.exit() while pythonfmu imports the script
        raise UserError(f"build-controller {script}: the script exits when imported "
                        f"(sys.exit({stop.code!r})); no FMU was built") from None
    except Exception as error:  # the script's own fault: one line naming it
        message = one_line(error) or type(error).__name__
        raise UserError(f"build-controller {script}: {type(error).__name__}: {message}"
                        ) from None
    finally:
        sys.path.remove(added)
