"""The link to the FMU builder (``fmus.build``) and the packaged .ssp archive.

Checking an FMU of ours needs :mod:`fmus.recipes` only; the builder is imported when
something is built.

``run`` builds any FMU of ours that a system needs and that is missing or older than its
sources into the built-FMUs folder (:func:`fmus_folder`): the folder chosen for the
command (:func:`fmus_in`), else the project's ``fmus/`` in a source checkout, else a
folder of the per-user cache (``fmus.build.default_folder``). FMUs anywhere else (inside
an .ssp, or a file given to ``--swap``) are used as they are.
"""
from __future__ import annotations

import contextlib
import contextvars
import shutil
import sys
import zipfile
from pathlib import Path

from fmus import recipes

from ..cosim.files import atomic_path
from ..description.model import System
from ..errors import UserError, one_line
from . import DEFAULT_SSD, HERE, PARAMETER_SETS

ARCHIVE_NAME = "riser.ssp"


_CHOSEN: contextvars.ContextVar[Path | None] = contextvars.ContextVar("fmus_folder",
                                                                      default=None)


def fmus_folder() -> Path:
    """Where FMUs of ours are built and found: the folder of :func:`fmus_in`, else the
    builder's default (``fmus/`` in a source checkout, else the user cache)."""
    chosen = _CHOSEN.get()
    return chosen if chosen is not None else Path(recipes.default_folder())


@contextlib.contextmanager
def fmus_in(folder: Path | str | None):
    """Inside the block, :func:`fmus_folder` is ``folder`` (None: the default)."""
    if folder is None:
        yield
        return
    folder = Path(folder).expanduser().resolve()
    if folder.exists() and not folder.is_dir():
        raise UserError(f"{folder}: not a folder (for the built FMUs)")
    token = _CHOSEN.set(folder)
    try:
        yield
    finally:
        _CHOSEN.reset(token)


def recipe_for(file_name: str) -> str | None:
    """The builder's name for an FMU file of ours (``afftc.fmu`` -> ``afftc``), or None."""
    for name, recipe in recipes.RECIPES.items():
        if recipe.file == file_name:
            return name
    return None


def _is_stale(path: Path, name: str) -> bool:
    return bool(recipes.is_stale(path, name))


def stale_in_archive(system_path: Path, system: System) -> list[str]:
    """The FMUs of ours in an .ssp archive that is older than their sources (file
    names, in .ssd order); empty for anything else or without the builder."""
    system_path = Path(system_path)
    if system_path.suffix.lower() != ".ssp" or not system_path.is_file():
        return []
    stale = []
    for comp in system.components:
        file = Path(comp.source).name
        name = recipe_for(file)
        try:
            if name is not None and _is_stale(system_path, name) and file not in stale:
                stale.append(file)
        except (UserError, OSError):
            return []
    return stale


def native_edition(path: Path) -> int | None:
    """The FMI version (2 or 3) when ``path`` names a native edition of ours in the
    built-FMUs folder (``native/`` or ``native/fmi3/`` of :func:`fmus_folder`), else None."""
    parent = Path(path).parent.resolve()
    if parent.name not in ("native", "fmi3"):
        return None                     # not even the folder's name: no import needed
    from fmus import nativebuild

    for fmi in (2, 3):
        if parent == nativebuild.folder(fmus_folder(), fmi).resolve():
            return fmi
    return None


def ensure_fmu(path: Path, say=print) -> Path:
    """Build ``path`` if it is one of ours in the built-FMUs folder (or missing, with a
    name of ours) and is missing or stale; return the path to use. A path into the
    native folder (``native/``, ``native/fmi3/``) is built as a native edition."""
    path = Path(path)
    folder = fmus_folder()
    name = recipe_for(path.name)
    if name is None:
        return path
    fmi = native_edition(path)
    if fmi is not None:
        return _ensure_native(path, name, fmi, say)
    ours = path.parent.resolve() == folder.resolve()
    if not ours and path.is_file():
        return path  # an FMU somewhere else (an .ssp archive, a user's file)
    target = folder / path.name
    if target.is_file() and not _is_stale(target, name):
        return target
    reason = "missing" if not target.is_file() else "older than its sources"
    say(f"riser-cosim: building {target.name} ({reason}) into {folder}")
    from fmus import build as builder  # here: checking costs none of its imports

    try:
        builder.build_one(name, folder)
    except Exception as error:
        raise UserError(f"building {target.name} failed: {one_line(error)}") from None
    return target


def _ensure_native(path: Path, name: str, fmi: int, say) -> Path:
    from fmus import nativebuild

    target = path.parent.resolve() / path.name
    if not nativebuild.is_stale(target, name, fmi):
        return target
    reason = "missing" if not target.is_file() else "older than its sources"
    say(f"riser-cosim: building the native {target.name} ({reason}) into {target.parent}")
    try:
        nativebuild.build_one(name, fmus_folder(), fmi)
    except Exception as error:
        raise UserError(f"building the native {target.name} failed: "
                        f"{one_line(error)}") from None
    return target


def ensure_built(system: System, say=print) -> System:
    """The system with every FMU of ours built and up to date."""
    for comp in system.components:
        path = ensure_fmu(comp.source, say)
        if path != comp.source:
            system = system.with_source(comp.name, path)
    return system


def build(dest: Path | None = None, say=print) -> dict[str, Path]:
    """Build every FMU into ``dest`` (default :func:`fmus_folder`) and write the .ssp
    archive there."""
    from fmus import build as builder

    dest = Path(dest) if dest is not None else fmus_folder()
    if dest.exists() and not dest.is_dir():
        raise UserError(f"{dest}: not a folder")
    built = {}
    for name in builder.RECIPES:
        say(f"riser-cosim: building {builder.RECIPES[name].file}")
        try:
            built[name] = builder.build_one(name, dest)
        except Exception as error:
            raise UserError(f"building {builder.RECIPES[name].file} failed: "
                            f"{one_line(error)}") from None
    archive = write_archive(dest / ARCHIVE_NAME, list(built.values()))
    say(f"riser-cosim: wrote {archive}")
    return built


def build_fmi3(dest: Path | None = None, say=print) -> dict[str, Path]:
    """Build the FMI 3.0 edition of every FMU into ``dest``/fmi3 (default: fmi3/ of
    :func:`fmus_folder`) and write the .ssp archive of the system with them there."""
    from fmus import build as builder

    dest = Path(dest) if dest is not None else fmus_folder()
    if dest.exists() and not dest.is_dir():
        raise UserError(f"{dest}: not a folder")
    built = {}
    for name in builder.RECIPES:
        say(f"riser-cosim: building {builder.FMI3_FOLDER}/{builder.RECIPES[name].file} "
            "(FMI 3.0)")
        try:
            built[name] = builder.build_one_fmi3(name, dest)
        except Exception as error:
            raise UserError(f"building the FMI 3.0 {builder.RECIPES[name].file} failed: "
                            f"{one_line(error)}") from None
    archive = write_archive(builder.fmi3_folder(dest) / ARCHIVE_NAME, list(built.values()))
    say(f"riser-cosim: wrote {archive}")
    return built


def build_native(dest: Path | None = None, fmi: int = 2, say=print) -> dict[str, Path]:
    """Build the native edition (C only, ``fmus.nativebuild``) of every FMU into
    ``dest``/native (FMI 3.0: ``dest``/native/fmi3; default: under :func:`fmus_folder`)
    and write the .ssp archive of the system with them there."""
    from fmus import nativebuild

    dest = Path(dest) if dest is not None else fmus_folder()
    if dest.exists() and not dest.is_dir():
        raise UserError(f"{dest}: not a folder")
    folder = nativebuild.folder(dest, fmi)
    built = {}
    for name in nativebuild.MODELS:
        file = recipes.RECIPES[name].file
        say(f"riser-cosim: building {folder.relative_to(dest).as_posix()}/{file} "
            f"(native, FMI {fmi}.0)")
        try:
            built[name] = nativebuild.build_one(name, dest, fmi)
        except Exception as error:
            raise UserError(f"building the native {file} failed: {one_line(error)}") from None
    archive = write_archive(folder / ARCHIVE_NAME, list(built.values()))
    say(f"riser-cosim: wrote {archive}")
    return built


def write_archive(target: Path, fmus: list[Path]) -> Path:
    """The .ssp: SystemStructure.ssd (riser.ssd), the parameter sets, resources/*.fmu."""
    target = Path(target)
    with atomic_path(target) as tmp:
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as z:
            for source, member in _layout(fmus):
                z.write(source, member)
    return target


def write_folder(folder: Path, fmus) -> Path:
    """A loose copy of the riser system laid out as in the .ssp (SystemStructure.ssd,
    the parameter sets, ``fmus`` under resources/); returns the .ssd path."""
    folder = Path(folder)
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    for source, member in _layout(fmus):
        shutil.copy2(source, folder / member)
    return folder / "SystemStructure.ssd"


def _layout(fmus) -> list[tuple[Path, str]]:
    """(file, member name) of every file of the riser system's .ssp."""
    return ([(DEFAULT_SSD, "SystemStructure.ssd")]
            + [(HERE / name, name) for name in PARAMETER_SETS]
            + [(Path(fmu), f"resources/{Path(fmu).name}") for fmu in fmus])


def stderr_say(message: str) -> None:
    print(message, file=sys.stderr)
