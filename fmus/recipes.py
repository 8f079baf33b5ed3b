"""What each FMU of ours is built from, where built FMUs go, and whether one is stale.

Apart from :mod:`fmus.build`, which builds them: a run checks the FMUs it needs with
this module alone, without the builder's imports (pythonfmu's build machinery, the
loader, the byte compiler).
"""
from __future__ import annotations

import hashlib
import os
import re
from dataclasses import dataclass
from pathlib import Path

import ckernel

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
#: packed flat into every FMU, beside the slave script
KIT = (HERE / "slavekit.py", HERE / "slavetable.py", HERE / "pythonfmu_compat.py")
#: the loader's C source and its builder (``fmus.loader.sources()``)
LOADER_SOURCES = (HERE / "loader" / "fmu_loader.c", HERE / "loader" / "__init__.py")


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
    files = [HERE / f"{recipe.module}.py", *KIT, HERE / "build.py", Path(__file__).resolve(),
             *LOADER_SOURCES]
    files += sorted((ROOT / recipe.package).rglob("*.py"))
    files += kernel_sources(recipe)
    return files


def kernel_sources(recipe: Recipe) -> list[Path]:
    """The C kernel of the recipe's core and the loader packed with it."""
    kernel = ROOT / recipe.package / "kernel.c"
    if not kernel.is_file():
        return []
    return [kernel, *sorted((ROOT / "ckernel").glob("*.py"))]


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
