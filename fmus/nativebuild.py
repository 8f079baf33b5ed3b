"""Build the native editions of our FMUs: C only, no Python inside (``build --native``).

A native FMU is one FMI wrapper (``fmus/csrc/fmi2_wrapper.c`` or ``fmi3_wrapper.c``), one
component model (``fmus/csrc/<component>_model.c`` with the core's ``kernel.c``) and a
variable table generated here. The interface is the pythonfmu edition's: its model
description, written by pythonfmu from the slave's table (``fmus/slavetable.py`` and the
cores' parameter tables), is the one source of the native description and of the C
table (``model_table.h``), so names, value references, causalities, variabilities,
units, start values and descriptions are never typed twice.

Each FMU holds ``binaries/linux64/`` (the system compiler), ``binaries/win64/`` when
mingw-w64 is installed (``x86_64-w64-mingw32-gcc``), and ``sources/`` with every C file
its model description lists, so a host on another platform can compile it. The FMI 3.0
editions hold ``binaries/x86_64-linux/`` and ``binaries/x86_64-windows/``, and list their
sources in ``sources/buildDescription.xml`` (FMI 3.0 has no SourceFiles element).
"""
from __future__ import annotations

import functools
import os
import re
import shutil
import subprocess
import tempfile
import uuid
import zipfile
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree

import ckernel
from fmus import build as pythonfmu_build
from ssp.cosim.files import ensure_folder

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
CSRC = HERE / "csrc"

#: the folder of the native editions inside the FMU folder, and of their FMI 3.0 editions
NATIVE_FOLDER = "native"

#: component -> (model source, the core's kernel) of each FMU of fmus/build.py's RECIPES
MODELS = {
    "riser_plant": ("plant_model.c", ROOT / "plant" / "kernel.c"),
    "actuator": ("actuator_model.c", ROOT / "actuator" / "kernel.c"),
    **{name: ("controller_model.c", ROOT / "controller" / "kernel.c")
       for name in ("afftc", "afftc_nonsmooth", "afftc_no_inverse", "pd", "none")},
}

_CAUSALITY = {"parameter": "p", "input": "i", "output": "o"}
_VARIABILITY = {"fixed": "f", "tunable": "t", "continuous": "c"}
_TYPES = {"Real": "R", "Integer": "I", "Float64": "R", "Int32": "I"}


@dataclass(frozen=True)
class Row:
    """One variable of a native table."""

    name: str
    vr: int
    type: str          # 'R' or 'I'
    causality: str     # 'p', 'i' or 'o'
    variability: str   # 'f', 't' or 'c'
    slot: int
    count: int
    start: float


def enum_name(name: str) -> str:
    """The C enum of a slot: ``station_d[3]`` -> ``V_station_d_3``."""
    return "V_" + re.sub(r"[^A-Za-z0-9_]", "_", name).rstrip("_")


def rows_fmi2(description: str) -> list[Row]:
    """The rows of an FMI 2.0 model description (text), one slot each, in its order."""
    root = ElementTree.fromstring(description)
    rows = []
    for slot, var in enumerate(root.find("ModelVariables")):
        kind = next(iter(var))
        rows.append(Row(var.get("name"), int(var.get("valueReference")), _TYPES[kind.tag],
                        _CAUSALITY[var.get("causality")], _VARIABILITY[var.get("variability")],
                        slot, 1, float(kind.get("start", 0.0))))
    return rows


def rows_fmi3(description: str, slots: list[Row]) -> list[Row]:
    """The rows of an FMI 3.0 model description (text), on the slots of the FMI 2.0 rows
    ``slots``: a scalar takes the slot of its FMI 2.0 name, an array of n the n slots of
    ``name[0]`` to ``name[n-1]``."""
    root = ElementTree.fromstring(description)
    by_name = {r.name: r for r in slots}
    rows = []
    for var in root.find("ModelVariables"):
        if var.get("causality") == "independent":
            continue
        dimension = var.find("Dimension")
        count = int(dimension.get("start")) if dimension is not None else 1
        first = by_name[f"{var.get('name')}[0]" if dimension is not None else var.get("name")]
        for k in range(count):
            name = f"{var.get('name')}[{k}]" if dimension is not None else var.get("name")
            if by_name[name].slot != first.slot + k:
                raise ValueError(f"{name}: the slots of an array are not consecutive")
        rows.append(Row(var.get("name"), int(var.get("valueReference")), _TYPES[var.tag],
                        _CAUSALITY[var.get("causality")], _VARIABILITY[var.get("variability")],
                        first.slot, count, float(var.get("start", 0.0) or 0.0)))
    return rows


def independent_vr(description: str) -> int | None:
    """The value reference of an FMI 3.0 model description's independent variable (time),
    which the wrapper serves from its own clock; None when there is none."""
    root = ElementTree.fromstring(description)
    for var in root.find("ModelVariables"):
        if var.get("causality") == "independent":
            return int(var.get("valueReference"))
    return None


def _c_string(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _c_double(x: float) -> str:
    return repr(float(x)) if x == x and abs(x) != float("inf") else "0.0"


def table_header(identifier: str, guid: str, variant: str, rows: list[Row],
                 slots: list[Row], time_vr: int | None = None) -> str:
    """The text of ``model_table.h``: the enum of the slots (``slots``, FMI 2.0 rows), the
    table of the variables the wrapper serves (``rows``) and, for FMI 3.0, the value
    reference of the independent variable ``time_vr``."""
    n_slots = slots[-1].slot + 1
    time_lines = [f"#define NATIVE_TIME_VR {time_vr}u"] if time_vr is not None else []
    lines = [
        f"/* Generated by fmus/nativebuild.py from the model description of {identifier}. */",
        "#ifndef RISER_NATIVE_TABLE_H", "#define RISER_NATIVE_TABLE_H", "",
        '#include "model.h"', "",
        f"#define NATIVE_MODEL_IDENTIFIER {_c_string(identifier)}",
        f"#define NATIVE_GUID {_c_string(guid)}",
        f"#define NATIVE_VARIANT {_c_string(variant)}",
        f"#define NATIVE_N_SLOTS {n_slots}",
        f"#define NATIVE_N_VARIABLES {len(rows)}", *time_lines, "",
        "enum {",
        *(f"    {enum_name(r.name)} = {r.slot}," for r in slots),
        "};", "",
        "static const native_variable NATIVE_VARIABLES[NATIVE_N_VARIABLES] = {",
        *(f"    {{{_c_string(r.name)}, {r.vr}u, '{r.type}', '{r.causality}', "
          f"'{r.variability}', {r.slot}, {r.count}, {_c_double(r.start)}}},"
          for r in rows),
        "};", "", "#endif", "",
    ]
    return "\n".join(lines)


def pythonfmu_description(fmu: Path) -> str:
    """The model description of a built pythonfmu edition."""
    with zipfile.ZipFile(fmu) as archive:
        return archive.read("modelDescription.xml").decode()


# -- building ---------------------------------------------------------------------

#: the compilers of the platforms: linux64 always (the system compiler), win64 where
#: mingw-w64 is installed
WIN64_COMPILER = "x86_64-w64-mingw32-gcc"
#: the kernel flags (no fused multiply-add: the arithmetic is numpy's), no -shared
FLAGS = tuple(f for f in ckernel.FLAGS if f not in ("-shared", "-fPIC"))
WARNINGS = ("-Wall", "-Wextra", "-Werror")


class NativeBuildError(RuntimeError):
    """A native FMU could not be built (a compiler failed, a source is missing)."""


def folder(dest: Path | None = None, fmi: int = 2) -> Path:
    """Where the native editions go: ``<dest>/native`` (FMI 2.0) or ``<dest>/native/fmi3``."""
    base = (Path(dest) if dest is not None else pythonfmu_build.default_folder()) / NATIVE_FOLDER
    return base / pythonfmu_build.FMI3_FOLDER if fmi == 3 else base


@functools.lru_cache(maxsize=None)
def fmi_headers() -> Path:
    """The folder of the FMI standard's C headers (fmi2Functions.h, fmi3Functions.h), as
    fmpy ships them: a host provides them, the FMU's sources/ does not hold them."""
    import fmpy

    found = Path(fmpy.__file__).resolve().parent / "c-code"
    if not (found / "fmi2Functions.h").is_file():
        raise NativeBuildError(f"{found}: no FMI headers (fmi2Functions.h) in fmpy")
    return found


def native_guid(pythonfmu_guid: str, fmi: int) -> str:
    """The GUID (FMI 3.0: instantiation token) of a native edition: its own, derived from
    the pythonfmu edition's, so a host that caches FMUs by GUID never mixes the two."""
    return "{" + str(uuid.uuid5(uuid.NAMESPACE_URL,
                                f"riser-cosim-native-fmi{fmi}:{pythonfmu_guid}")) + "}"


def kernel_included(model: Path) -> bool:
    """True when the model source #includes its kernel (one translation unit)."""
    return '#include "kernel.c"' in model.read_text()


def source_files(name: str, fmi: int) -> list[tuple[Path, str]]:
    """(file, name in sources/) of every C file of the native edition of ``name``; the
    ones to compile first, then the headers."""
    model_file, kernel = MODELS[name]
    model = CSRC / model_file
    compiled = [(CSRC / f"fmi{fmi}_wrapper.c", f"fmi{fmi}_wrapper.c"), (model, model_file),
                (CSRC / "pyrepr.c", "pyrepr.c")]
    headers = [(CSRC / "model.h", "model.h"), (CSRC / "slots.h", "slots.h")]
    kernel_header = kernel.with_suffix(".h")
    if kernel_header.is_file():
        headers.append((kernel_header, "kernel.h"))
    if kernel_included(model):
        headers.append((kernel, "kernel.c"))
    else:
        compiled.append((kernel, "kernel.c"))
    return compiled + headers


def compiled_names(name: str, fmi: int) -> list[str]:
    """The names in sources/ a host compiles (the model description's SourceFiles)."""
    return [member for _, member in source_files(name, fmi) if member.endswith(".c")
            and not (member == "kernel.c" and kernel_included(CSRC / MODELS[name][0]))]


def compile_binary(sources: Path, names: list[str], output: Path, compiler: str,
                   windows: bool) -> None:
    """Compile the C files ``names`` of the folder ``sources`` into the shared library
    ``output``; NativeBuildError with the compiler's first error line on failure."""
    output.parent.mkdir(parents=True, exist_ok=True)
    flags = [*FLAGS, *WARNINGS, "-fvisibility=hidden", "-shared", "-I", str(sources),
             "-I", str(fmi_headers())]
    # Windows: mingw's C99 printf, not the C runtime's, so that %zu and the messages'
    # numbers read as on Linux; libgcc linked in, so the DLL needs no mingw DLL beside it
    flags += ["-D__USE_MINGW_ANSI_STDIO=1", "-static-libgcc"] if windows else ["-fPIC"]
    command = [compiler, *flags, "-o", str(output), *(str(sources / n) for n in names), "-lm"]
    done = subprocess.run(command, capture_output=True, text=True)
    if done.returncode != 0:
        lines = [line for line in done.stderr.splitlines() if "error" in line] \
            or done.stderr.splitlines() or ["(no output)"]
        raise NativeBuildError(f"{output.name}: {compiler} failed: {lines[0].strip()}")


def native_description(description: str, name: str, guid: str, fmi: int) -> str:
    """The pythonfmu edition's model description made the native edition's: its own
    GUID (FMI 3.0: instantiation token), no execution tool, the source files listed
    (FMI 2.0; FMI 3.0 lists them in :func:`build_description`), and nothing else changed
    (variables, units, structure are the same)."""
    from importlib import metadata

    root = ElementTree.fromstring(description)
    version = metadata.version("riser-cosim")
    root.set("generationTool", f"riser-cosim {version} (native C edition)")
    root.set("guid" if fmi == 2 else "instantiationToken", guid)
    cosim = root.find("CoSimulation")
    if fmi == 2:
        cosim.set("needsExecutionTool", "false")
        cosim.set("canBeInstantiatedOnlyOncePerProcess", "false")
        cosim.set("canNotUseMemoryManagementFunctions", "true")
        for old in cosim.findall("SourceFiles"):
            cosim.remove(old)
        files = ElementTree.SubElement(cosim, "SourceFiles")
        for member in compiled_names(name, fmi):
            ElementTree.SubElement(files, "File", {"name": member})
    else:
        # FMI 3.0 lists the sources in sources/buildDescription.xml (build_description)
        cosim.set("needsExecutionTool", "false")
        cosim.set("canBeInstantiatedOnlyOncePerProcess", "false")
        cosim.set("canGetAndSetFMUState", "false")
        cosim.set("canSerializeFMUState", "false")
        cosim.set("hasEventMode", "false")
        cosim.set("providesIntermediateUpdate", "false")
    ElementTree.indent(root, space="\t")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            + ElementTree.tostring(root, encoding="unicode") + "\n")


def build_description(name: str, identifier: str) -> str:
    """``sources/buildDescription.xml`` of the FMI 3.0 native edition of ``name`` (FMI 3.0,
    section 2.5.3): one build configuration, the C files a host compiles, the feature
    macro the kernels need, and the flags that keep the arithmetic numpy's (no fused
    multiply-add) for a gcc-compatible compiler."""
    root = ElementTree.Element("fmiBuildDescription", {"fmiVersion": "3.0"})
    config = ElementTree.SubElement(root, "BuildConfiguration", {
        "modelIdentifier": identifier,
        "description": "the native C edition: FMI 3.0 wrapper, model and kernel"})
    files = ElementTree.SubElement(config, "SourceFileSet", {
        "language": "C99", "compiler": "gcc",
        "compilerOptions": " ".join(f for f in FLAGS if not f.startswith(("-std", "-D")))})
    for member in compiled_names(name, 3):
        ElementTree.SubElement(files, "SourceFile", {"name": member})
    ElementTree.SubElement(files, "PreprocessorDefinition", {
        "name": "_DEFAULT_SOURCE",
        "description": "the declarations of the C library the kernels use (glibc)"})
    ElementTree.indent(root, space="\t")
    return ('<?xml version="1.0" encoding="UTF-8"?>\n'
            + ElementTree.tostring(root, encoding="unicode") + "\n")


def _pythonfmu_edition(name: str, dest: Path | None, fmi: int) -> Path:
    """The pythonfmu edition of ``name`` (FMI ``fmi``), built if missing or stale."""
    base = Path(dest) if dest is not None else pythonfmu_build.default_folder()
    recipe = pythonfmu_build.RECIPES[name]
    if fmi == 3:
        fmu = pythonfmu_build.fmi3_folder(base) / recipe.file
        if not fmu.is_file():
            pythonfmu_build.build_one_fmi3(name, base)
        return fmu
    fmu = base / recipe.file
    if pythonfmu_build.is_stale(fmu, name):
        pythonfmu_build.build_one(name, base)
    return fmu


def stage_sources(name: str, sources: Path, fmi: int = 2,
                  dest: Path | None = None) -> tuple[list[str], str]:
    """Copy every C file of the native edition of ``name`` into the folder ``sources``
    and write its ``model_table.h`` there (the pythonfmu edition of ``dest`` is the
    interface, built if missing); return (the names to compile, the model description
    of the native edition). A program that calls the model directly compiles these
    files as the FMU's binary is compiled."""
    if name not in MODELS:
        raise ValueError(f"unknown FMU {name!r}; known: {', '.join(MODELS)}")
    recipe = pythonfmu_build.RECIPES[name]
    reference = _pythonfmu_edition(name, dest, 2)
    description2 = pythonfmu_description(reference)
    slots = rows_fmi2(description2)
    if fmi == 3:
        description = pythonfmu_description(_pythonfmu_edition(name, dest, 3))
        rows = rows_fmi3(description, slots)
        old_guid = ElementTree.fromstring(description).get("instantiationToken")
        time_vr = independent_vr(description)
    else:
        description, rows, time_vr = description2, slots, None
        old_guid = ElementTree.fromstring(description).get("guid")
    guid = native_guid(old_guid, fmi)
    sources = Path(sources)
    sources.mkdir(parents=True, exist_ok=True)
    for source, member in source_files(name, fmi):
        if not source.is_file():
            raise NativeBuildError(f"{recipe.file}: no source {source}")
        shutil.copy2(source, sources / member)
    (sources / "model_table.h").write_text(
        table_header(recipe.identifier, guid, recipe.variant or "", rows, slots, time_vr))
    if fmi == 3:
        (sources / "buildDescription.xml").write_text(
            build_description(name, recipe.identifier))
    return compiled_names(name, fmi), native_description(description, name, guid, fmi)


def build_one(name: str, dest: Path | None = None, fmi: int = 2) -> Path:
    """Build the native edition of ``name`` (a key of fmus.build.RECIPES) into
    :func:`folder` of ``dest``; return its path."""
    if name not in MODELS:
        raise ValueError(f"unknown FMU {name!r}; known: {', '.join(MODELS)}")
    recipe = pythonfmu_build.RECIPES[name]
    target = ensure_folder(folder(dest, fmi)) / recipe.file
    with tempfile.TemporaryDirectory(prefix="riser_native_") as tmp:
        stage = Path(tmp) / "fmu"
        sources = stage / "sources"
        names, description = stage_sources(name, sources, fmi, dest)
        (stage / "modelDescription.xml").write_text(description)
        docs = stage / "documentation"
        docs.mkdir()
        readme = ROOT / recipe.package / "README.md"
        if readme.is_file():
            shutil.copy2(readme, docs / "README.md")
        resources = stage / "resources"
        resources.mkdir()
        (resources / "edition.txt").write_text(
            f"{recipe.identifier}: native C edition of riser-cosim; no Python needed.\n")
        cc = ckernel.compiler()
        if cc is None:
            chosen = os.environ.get("CC")
            raise NativeBuildError(f"$CC = {chosen!r} is not on PATH" if chosen else
                                   "no C compiler (cc, gcc or clang) on PATH; set $CC")
        platform = "x86_64-linux" if fmi == 3 else "linux64"
        compile_binary(sources, names, stage / "binaries" / platform / f"{recipe.identifier}.so",
                       cc, windows=False)
        if shutil.which(WIN64_COMPILER):
            platform = "x86_64-windows" if fmi == 3 else "win64"
            compile_binary(sources, names,
                           stage / "binaries" / platform / f"{recipe.identifier}.dll",
                           WIN64_COMPILER, windows=True)
        archive = Path(tmp) / recipe.file
        with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as z:
            for path in sorted(stage.rglob("*")):
                if path.is_file():
                    z.write(path, path.relative_to(stage).as_posix())
        pythonfmu_build._land(archive, target)
    return target


def build_all(dest: Path | None = None, fmi: int = 2, names=None) -> dict[str, Path]:
    """Build the native editions ``names`` (default: all) into :func:`folder` of ``dest``."""
    names = list(MODELS) if names is None else list(names)
    return {name: build_one(name, dest, fmi) for name in names}


def is_stale(fmu: Path, name: str, fmi: int = 2) -> bool:
    """True when the native ``fmu`` is missing or older than a source it is built from:
    its C files, this module, or what the interface is written from (the slave tables)."""
    fmu = Path(fmu)
    if not fmu.is_file():
        return True
    built = fmu.stat().st_mtime
    files = [Path(__file__).resolve(), *(s for s, _ in source_files(name, fmi)),
             *pythonfmu_build.sources(pythonfmu_build.RECIPES[name])]
    return any(f.stat().st_mtime > built for f in files if f.is_file())
