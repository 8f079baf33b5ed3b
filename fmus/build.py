"""Build every FMU of the project with pythonfmu.

Each FMU is self-contained: the slave script, ``slavekit.py`` and
``pythonfmu_compat.py`` (packed flat beside it), the core package it
wraps (``plant``, ``actuator`` or ``controller``), the component's readme as
documentation, and ``resources/requirements.txt`` for ``pythonfmu deploy``.
Slave modules are named ``<component>_slave.py``. pythonfmu takes the model identifier
(and the binary's name) from the slave class, not from the module, which it packs under
its own name (``resources/slavemodule.txt``). Controller variants share one slave
module; each variant gets a two-line script whose class name is its model identifier.

An FMU is written as every result file is (``ssp.cosim.files``): pythonfmu builds the
archive in a private temporary folder, where the caches are stripped and the loader is
put in, and the finished archive is copied into a new temporary file beside the target
(created with ``O_EXCL | O_NOFOLLOW``, so a symlink planted there is never followed),
fsynced and renamed over the target with one ``os.replace``. A failure at any point
leaves the target as it was and no half-written ``.fmu`` behind.
"""
from __future__ import annotations

import contextlib
import functools
import hashlib
import importlib.util
import io
import logging
import os
import py_compile
import re
import shutil
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

import ckernel
from fmus import loader
from ssp.cosim.files import atomic_file, ensure_folder

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
REQUIREMENTS = "numpy>=1.24\nscipy>=1.10\n"
#: packed flat into every FMU, beside the slave script
KIT = (HERE / "slavekit.py", HERE / "slavetable.py", HERE / "pythonfmu_compat.py")


@dataclass(frozen=True)
class Recipe:
    """How to build one FMU: ``file`` is written from ``module`` wrapping ``package``."""

    file: str              # FMU file name in the destination folder
    identifier: str        # FMI model identifier (the slave class name)
    module: str            # slave module in fmus/, <component>_slave
    package: str           # core package packed into resources/
    variant: str | None = None  # controller variant, given to the generated script


RECIPES = {
    "riser_plant": Recipe("riser_plant.fmu", "riser_plant", "plant_slave", "plant"),
    "actuator": Recipe("actuator.fmu", "hydraulic_actuator", "actuator_slave", "actuator"),
    **{
        name: Recipe(f"{name}.fmu", identifier, "controller_slave", "controller", name)
        for name, identifier in [
            ("afftc", "afftc"),
            ("afftc_nonsmooth", "afftc_nonsmooth"),
            ("afftc_no_inverse", "afftc_no_inverse"),
            ("pd", "pd_controller"),
            ("none", "no_control"),
        ]
    },
}


def sources(recipe: Recipe) -> list[Path]:
    """Every file whose change makes the FMU stale."""
    files = [HERE / f"{recipe.module}.py", *KIT, Path(__file__).resolve(), *loader.sources()]
    files += sorted((ROOT / recipe.package).rglob("*.py"))
    files += kernel_sources(recipe)
    return files


def kernel_sources(recipe: Recipe) -> list[Path]:
    """The C kernel of the recipe's core and the loader packed with it."""
    kernel = ROOT / recipe.package / "kernel.c"
    if not kernel.is_file():
        return []
    return [kernel, *sorted((ROOT / "ckernel").glob("*.py"))]


def kernel_files(recipe: Recipe) -> list[Path]:
    """Project files for the compiled kernel: the ``ckernel`` loader and, when the core's
    ``kernel.c`` compiles here, its library (compiled into the user cache, never beside
    the source), packed flat into resources/, beside the core package, where the
    loader looks first. Without a compiler the FMU runs numpy and says so in its log."""
    kernel = ROOT / recipe.package / "kernel.c"
    if not kernel.is_file():
        return []
    files = [ROOT / "ckernel"]
    try:
        files.append(ckernel.build_library(kernel))
    except ckernel.KernelUnavailableError as error:
        logging.getLogger(__name__).warning("%s: no compiled kernel packed (%s)",
                                            recipe.file, error)
    return files


def is_stale(fmu: Path, name: str) -> bool:
    """True when ``fmu`` is missing or older than any of its sources."""
    fmu = Path(fmu)
    if not fmu.is_file():
        return True
    built = fmu.stat().st_mtime
    return any(f.stat().st_mtime > built for f in sources(RECIPES[name]))


def source_checkout() -> Path | None:
    """The project folder when this package runs from a source checkout, else None.

    A source checkout (a clone, installed editable or not at all) is recognised by the
    folder that holds this package: it has a ``pyproject.toml`` whose project is
    riser-cosim, and this package's folder is writable. An installed copy (site-packages,
    a ``--target`` folder) has no ``pyproject.toml`` there; a read-only clone counts as
    installed."""
    try:
        text = (ROOT / "pyproject.toml").read_text()
    except (OSError, UnicodeDecodeError):
        return None
    if not re.search(r"""(?m)^name\s*=\s*["']riser-cosim["']\s*$""", text):
        return None
    return ROOT if os.access(HERE, os.W_OK) else None


def default_folder() -> Path:
    """Where FMUs are built by default: this folder (``fmus/``) in a source checkout,
    else ``fmus/<hash of the installation's folder>`` in the user cache
    (``ckernel.cache_root()``), one folder per installation so that two installed
    versions never use each other's FMUs."""
    if source_checkout() is not None:
        return HERE
    where = hashlib.sha256(str(ROOT).encode()).hexdigest()[:12]
    return ckernel.cache_root() / "fmus" / where


def _variant_script(recipe: Recipe) -> str:
    return (
        f'"""Controller variant {recipe.variant!r} (generated by fmus/build.py)."""\n'
        "from controller_slave import ControllerSlave\n\n\n"
        f"class {recipe.identifier}(ControllerSlave):\n"
        f"    VARIANT = {recipe.variant!r}\n"
    )


def _stage(recipe: Recipe, tmp: Path) -> Path:
    """Write ``requirements.txt`` into ``tmp`` and the core's readme into
    ``tmp/documentation``; return that folder (both editions pack them)."""
    (tmp / "requirements.txt").write_text(REQUIREMENTS)
    docs = tmp / "documentation"
    docs.mkdir()
    readme = ROOT / recipe.package / "README.md"
    if readme.is_file():
        shutil.copy2(readme, docs / "README.md")
    return docs


def build_one(name: str, dest: Path | None = None) -> Path:
    """Build the FMU ``name`` (a key of RECIPES) into ``dest``; return its path."""
    recipe = RECIPES[name]
    dest = ensure_folder(dest if dest is not None else default_folder())
    target = dest / recipe.file
    with tempfile.TemporaryDirectory(prefix="riser_fmu_") as tmp:
        tmp = Path(tmp)
        docs = _stage(recipe, tmp)
        project_files = [ROOT / recipe.package, tmp / "requirements.txt",
                         *kernel_files(recipe)]
        if recipe.variant is None:
            script = HERE / f"{recipe.module}.py"
        else:
            script = tmp / f"{recipe.identifier}.py"
            script.write_text(_variant_script(recipe))
            project_files.append(HERE / f"{recipe.module}.py")
        built = _build_archive(script, tmp / "out", project_files, documentation=docs)
        add_loader(built, recipe.identifier)  # in the private folder: the target untouched
        _land(built, target)
    return target


_LOADER_WARNED: list[str] = []


def add_loader(fmu: Path, identifier: str, fmi_major: int = 2) -> bool:
    """Give the built ``fmu`` the loader (``fmus/loader``), so that it runs in hosts
    without Python; True when it did. Where the loader cannot be built here (no C
    compiler, no Python headers, no shared libpython) the FMU keeps pythonfmu's own
    binary, which needs ``riser-cosim host-env`` outside Python, and one warning
    line says why."""
    try:
        loader.install_loader(fmu, identifier, fmi_major)
    except loader.LoaderUnavailableError as error:
        if not _LOADER_WARNED:
            _LOADER_WARNED.append(str(error))
            print(f"riser-cosim: warning: {error}: the FMUs run outside Python only with "
                  "`riser-cosim host-env`", file=sys.stderr)
        return False
    return True


def build_slave(script: Path, target: Path, project_files=(), documentation=None) -> Path:
    """Build one slave script into the FMU file ``target``, atomically.

    The files of :data:`KIT` are always packed; the folder of this module is importable
    while pythonfmu loads the script, so slave modules can import them and each other.
    """
    target = Path(target)
    with tempfile.TemporaryDirectory(prefix="riser_fmu_") as tmp:
        _land(_build_archive(script, Path(tmp), project_files, documentation), target)
    return target


def _build_archive(script: Path, folder: Path, project_files=(), documentation=None) -> Path:
    """pythonfmu's FmuBuilder run on ``script`` into the private folder ``folder`` (made
    here); the archive, its caches stripped."""
    FmuBuilder = _pythonfmu_builder()
    project_files = {Path(p) for p in project_files} | set(KIT)
    if str(HERE) not in sys.path:
        sys.path.insert(0, str(HERE))
    folder.mkdir(parents=True, exist_ok=True)
    built = folder / f"{Path(script).stem}.fmu"
    logging.getLogger("pythonfmu").setLevel(logging.WARNING)
    with contextlib.redirect_stdout(io.StringIO()):
        FmuBuilder.build_FMU(script, dest=built, project_files=project_files,
                             documentation_folder=documentation)
    _strip_caches(built)
    return built


def _land(built: Path, target: Path) -> None:
    """Put the finished FMU ``built`` (in a private temporary folder) at ``target`` with
    the result writer (``ssp.cosim.files.atomic_file``): a copy into a new temporary file
    beside the target, never through a symlink, fsynced and renamed over it, so a
    half-built or half-copied FMU never lands in the folder, where a concurrent run may
    read it, even when the temporary folder is on another file system. A failure leaves
    the target as it was and removes the copy."""
    with open(built, "rb") as source, \
            atomic_file(target, binary=True, suffix=".fmu.tmp") as copy:
        shutil.copyfileobj(source, copy, 1 << 20)


def _pythonfmu_builder():
    """pythonfmu's FmuBuilder, packing the files of the installed distribution.

    The builder packs the pythonfmu files and binaries that lie beside its own module
    (``pythonfmu.builder.HERE``). Once an FMU has run in this process, ``pythonfmu`` may be
    the copy packed inside that FMU (its resources folder comes first on sys.path), which
    has no binaries: FMUs built from it would have none either. The builder module of the
    installed distribution is then loaded from its file, under a name of its own inside
    the imported package, so that it packs the installed files; nothing of the imported
    pythonfmu is changed.
    """
    from importlib import metadata

    from pythonfmu import builder

    if _has_binaries(Path(builder.__file__).parent):
        return builder.FmuBuilder
    installed = Path(metadata.distribution("pythonfmu").locate_file("pythonfmu"))
    if not _has_binaries(installed):
        raise RuntimeError(f"pythonfmu at {installed} has no binaries to pack")
    return _builder_at(installed).FmuBuilder


def _has_binaries(folder: Path) -> bool:
    return (folder / "resources" / "binaries").is_dir()


@functools.lru_cache(maxsize=None)
def _builder_at(folder: Path):
    """The module ``folder/builder.py``, loaded once; its relative imports (the slave
    base class among them) resolve in the imported ``pythonfmu`` package, as the slave
    scripts' imports do."""
    spec = importlib.util.spec_from_file_location("pythonfmu._installed_builder",
                                                  folder / "builder.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


#: a compiled kernel inside a packed package folder: left beside its source by an older
#: build; the FMU's own library lies flat in resources/ (:func:`kernel_files`)
_LEFT_KERNEL = re.compile(r"resources/.+/[^/]+-[0-9a-f]{12}" + re.escape(ckernel.SUFFIX))


def _left_behind(name: str) -> bool:
    return "__pycache__" in name or _LEFT_KERNEL.fullmatch(name) is not None


def _strip_caches(fmu: Path) -> None:
    """Drop what copying a package folder brings along (__pycache__ entries and compiled
    kernels that older builds left beside their sources), and add the bytecode of every
    packed module for the Python that builds it (:func:`_bytecode`)."""
    with zipfile.ZipFile(fmu) as zin:
        items = [(info, zin.read(info)) for info in zin.infolist()
                 if not _left_behind(info.filename)]
    cached = _bytecode([(info.filename, data) for info, data in items])
    with atomic_file(fmu, binary=True, suffix=".fmu.tmp") as f, \
            zipfile.ZipFile(f, "w", zipfile.ZIP_DEFLATED) as zout:
        for info, data in items:
            zout.writestr(info, data)
        for name, data in cached:
            zout.writestr(name, data)


def _bytecode(members: list[tuple[str, bytes]]) -> list[tuple[str, bytes]]:
    """(archive name, bytes) of the bytecode cache of each module under resources/, as
    this Python writes it (``__pycache__/NAME.cpython-311.pyc``), checked by the hash of
    its source (PEP 552): an FMU is unzipped afresh for every run, with new file times,
    so a time-stamped cache would never be used and every run would compile the slave
    and its cores again; a hash-checked one is used while the source is the one it was
    compiled from, and other Pythons ignore it (another name)."""
    tag = sys.implementation.cache_tag
    out = []
    with tempfile.TemporaryDirectory(prefix="riser_pyc_") as tmp:
        for name, data in members:
            if not (name.startswith("resources/") and name.endswith(".py")):
                continue
            source = Path(tmp, "source.py")
            source.write_bytes(data)
            folder, _, file = name.rpartition("/")
            try:
                compiled = py_compile.compile(
                    str(source), cfile=str(Path(tmp, "out.pyc")), dfile=name, doraise=True,
                    invalidation_mode=py_compile.PycInvalidationMode.CHECKED_HASH)
            except py_compile.PyCompileError:  # a module this Python cannot compile
                continue                      # is compiled where it runs, if it can be
            out.append((f"{folder}/__pycache__/{file[:-3]}.{tag}.pyc",
                        Path(compiled).read_bytes()))
    return out


def build_all(dest: Path | None = None, names=None) -> dict[str, Path]:
    """Build the FMUs ``names`` (default: all) into ``dest`` (default: :func:`default_folder`)."""
    names = list(RECIPES) if names is None else list(names)
    unknown = [n for n in names if n not in RECIPES]
    if unknown:
        raise ValueError(f"unknown FMU {unknown[0]!r}; known: {', '.join(RECIPES)}")
    return {name: build_one(name, dest) for name in names}


# -- FMI 3.0 editions (pythonfmu3) --------------------------------------------------
#
# The same slave modules and cores over fmus/slavekit3.py. Every module an FMI 3.0
# edition packs flat is named <name>_fmi3 (slavekit_fmi3, plant_slave_fmi3, ...; the slave
# module's one `from slavekit import` line is rewritten): a Python host that loads an
# FMI 2.0 and an FMI 3.0 FMU shares one sys.modules, and each must find its own kit.
# Each FMU gets a two-line script whose class (the model identifier) adds pythonfmu3's
# Fmi3Slave, which pythonfmu3's builder looks for by name. Same file names as the FMI 2.0
# editions, in the folder fmi3/ of the destination.

FMI3_FOLDER = "fmi3"
FMI3_SUFFIX = "_fmi3"
#: packed flat into every FMI 3.0 FMU: (source, name inside the FMU)
KIT3 = ((HERE / "slavekit3.py", "slavekit_fmi3.py"), (HERE / "slavetable.py", "slavetable.py"))


def fmi3_folder(dest: Path | None = None) -> Path:
    return (Path(dest) if dest is not None else default_folder()) / FMI3_FOLDER


def _fmi3_script(recipe: Recipe) -> str:
    variant = ("" if recipe.variant is None else f"    VARIANT = {recipe.variant!r}\n")
    base = "ControllerSlave" if recipe.variant is not None else recipe.identifier
    return (
        f'"""FMI 3.0 edition of {recipe.identifier!r} (generated by fmus/build.py)."""\n'
        "from pythonfmu3 import Fmi3Slave\n\n"
        f"from {recipe.module}{FMI3_SUFFIX} import {base} as _Slave\n\n\n"
        f"class {recipe.identifier}(_Slave, Fmi3Slave):\n"
        f"{variant or '    pass'}\n"
    )


def _fmi3_slave_module(recipe: Recipe) -> str:
    """The slave module's text, importing the FMI 3.0 kit."""
    text = (HERE / f"{recipe.module}.py").read_text()
    old = "from slavekit import "
    if text.count(old) != 1:
        raise RuntimeError(f"{recipe.module}.py: expected one line '{old}...'")
    return text.replace(old, f"from slavekit{FMI3_SUFFIX} import ")


@contextlib.contextmanager
def _own_modules(names):
    """Import ``names`` afresh inside the block, then give back the modules they were:
    the FMI 3.0 build imports slavekit and the slave modules from its own folder."""
    saved = {n: sys.modules.pop(n) for n in names if n in sys.modules}
    try:
        yield
    finally:
        for n in names:
            sys.modules.pop(n, None)
        sys.modules.update(saved)


def build_one_fmi3(name: str, dest: Path | None = None) -> Path:
    """Build the FMI 3.0 edition of ``name`` into ``fmi3_folder(dest)``; return its path."""
    from pythonfmu3 import FmuBuilder

    recipe = RECIPES[name]
    folder = ensure_folder(fmi3_folder(dest))
    target = folder / recipe.file
    with tempfile.TemporaryDirectory(prefix="riser_fmu3_") as tmp:
        tmp = Path(tmp)
        docs = _stage(recipe, tmp)
        kit = tmp / "kit"
        kit.mkdir()
        for source, packed in KIT3:
            shutil.copy2(source, kit / packed)
        (kit / f"{recipe.module}{FMI3_SUFFIX}.py").write_text(_fmi3_slave_module(recipe))
        script = kit / f"{recipe.identifier}{FMI3_SUFFIX}.py"
        script.write_text(_fmi3_script(recipe))
        project_files = {ROOT / recipe.package, tmp / "requirements.txt",
                         *(p for p in kit.iterdir() if p != script), *kernel_files(recipe)}
        partial = tmp / "out" / target.name
        partial.parent.mkdir()
        logging.getLogger("pythonfmu3").setLevel(logging.WARNING)
        with _own_modules([f"slavekit{FMI3_SUFFIX}", "slavetable", f"{recipe.module}{FMI3_SUFFIX}",
                           f"{recipe.identifier}{FMI3_SUFFIX}"]), \
                contextlib.redirect_stdout(io.StringIO()):
            FmuBuilder.build_FMU(script, dest=partial.parent, project_files=project_files,
                                 documentation_folder=docs)
        built = partial.parent / f"{recipe.identifier}.fmu"  # named after the class
        _strip_caches(built)
        add_loader(built, recipe.identifier, fmi_major=3)
        _land(built, target)
    return target


def build_all_fmi3(dest: Path | None = None, names=None) -> dict[str, Path]:
    """Build the FMI 3.0 editions of ``names`` (default: all) into ``fmi3_folder(dest)``."""
    names = list(RECIPES) if names is None else list(names)
    unknown = [n for n in names if n not in RECIPES]
    if unknown:
        raise ValueError(f"unknown FMU {unknown[0]!r}; known: {', '.join(RECIPES)}")
    return {name: build_one_fmi3(name, dest) for name in names}
