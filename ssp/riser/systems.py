"""The system a command runs: a SYSTEM argument (default: the riser system) and its
``--ssv`` replacement."""
from __future__ import annotations

from pathlib import Path

from ..description import System, load_system, read_ssv
from ..errors import UserError
from . import DEFAULT_SSD, builds


def load(system_arg: str | None, ssv: str | None, warn) -> tuple[Path, System]:
    """(the path given, the system) with ``ssv`` bound wherever the system binds an .ssv
    file; FMUs of ours are found among the built ones (``builds.ensure_built`` builds
    what is missing)."""
    system_path = Path(system_arg) if system_arg else DEFAULT_SSD
    system = load_system(system_path, fallbacks=(builds.fmus_folder(),))
    stale = builds.stale_in_archive(system_path, system)
    if stale:
        warn(f"{system_path} is older than the sources of {', '.join(stale)}; it runs "
             f"the FMUs it holds ('riser-cosim build' updates it)")
    if ssv:
        pset = read_ssv(ssv)
        if not any(b.source for c in system.components for b in c.bindings):
            raise UserError(f"--ssv {ssv}: {system.origin} binds no .ssv file to replace")
        system = system.with_bindings({c.name: tuple(pset if b.source else b for b in c.bindings)
                                       for c in system.components})
    return system_path, system


def default_name(system_path: Path, ssv: str | None, scenario: str | None = None) -> str:
    """The stem of a run's default result file: system, parameter set, scenario."""
    stem = system_path.stem if system_path.suffix else system_path.name
    name = f"{stem}-{Path(ssv).stem}" if ssv else stem
    return f"{name}-{Path(scenario).stem}" if scenario else name
