"""Variants of a system: a component's FMU swapped for another, with its own parameters.

``--swap controller=pd.fmu`` and ``--swap "controller=afftc.fmu@P_d=1e-4,P_e=1e-4"``
become :class:`Swap` s; :func:`apply_swaps` puts them into a system, checks that the new
FMU offers every connector the system connects, and skips (with one warning) the names
of the system's parameter sets that only the replaced FMU had. :func:`variant_labels`
gives each variant of a comparison a distinct label and file name.
"""
from __future__ import annotations

from dataclasses import field
from pathlib import Path

from ..description import FmuInterface, Override, System, read_interface, read_interfaces
from ..description.plans import unclaimed_parameters, without_parameters
from ..errors import UserError
from . import builds
from ..records import record


@record
class Swap:
    component: str
    file: str
    params: list[tuple[str, str]] = field(default_factory=list)
    text: str = ""  # the argument as given, for messages

    def overrides(self) -> list[Override]:
        """The @name=value parameters as overrides that name this --swap in errors."""
        return [Override(self.component, n, v, f"--swap {self.text}") for n, v in self.params]

    @property
    def label(self) -> str:
        stem = Path(self.file).stem
        if not self.params:
            return stem
        return f"{stem}({','.join(f'{n}={v}' for n, v in self.params)})"


def parse_swap(text: str) -> Swap:
    """``component=FILE.fmu[@name=value,...]`` -> a :class:`Swap` (ValueError if malformed)."""
    comp, eq, rest = text.partition("=")
    if not (eq and comp and rest):
        raise ValueError(f"--swap {text!r}: expected component=FILE.fmu[@name=value,...]")
    file, at, extra = rest.partition("@")
    params = []
    if at:
        for item in extra.split(","):
            name, eq2, value = item.partition("=")
            if not (eq2 and name):
                raise ValueError(f"--swap {text!r}: {item!r} is not name=value")
            params.append((name.strip(), value.strip()))
    return Swap(comp.strip(), file.strip(), params, text)


def swap_path(swap: Swap, build: bool, say) -> Path:
    """The FMU file of ``swap``: as given, else one of ours by name (built if asked)."""
    path = Path(swap.file)
    if path.suffix.lower() != ".fmu":
        raise UserError(f"--swap {swap.component}={swap.file}: not an .fmu file")
    if not path.is_file() and builds.native_edition(path) is None:
        fallback = builds.fmus_folder() / path.name
        if builds.recipe_for(path.name) is not None and (fallback.is_file() or build):
            path = fallback
        else:
            raise UserError(f"--swap {swap.component}={swap.file}: FMU not found")
    if build:
        path = builds.ensure_fmu(path, say)
    return path


def check_swap_offers(system: System, name: str, interface: FmuInterface) -> None:
    """A swapped-in FMU must offer every connector the system connects to ``name``."""
    needed = []
    for c in system.connections:
        if c.start_element == name:
            needed.append((c.start_connector, "output"))
        if c.end_element == name:
            needed.append((c.end_connector, "input"))
    for connector, causality in needed:
        var = interface.variables.get(connector)
        if var is None or var.causality != causality:
            have = "has no such variable" if var is None else f"has it as {var.causality}"
            raise UserError(f"--swap {name}={interface.path}: the FMU lacks the {causality} "
                            f"'{connector}' that the system connects ({have})")


def _apply_swap(system: System, swap: Swap, build: bool, say) -> System:
    if swap.component not in system.component_names():
        raise UserError(f"--swap {swap.component}={swap.file}: unknown component "
                        f"'{swap.component}' (components: {', '.join(system.component_names())})")
    system = system.with_source(swap.component, swap_path(swap, build, say))
    check_swap_offers(system, swap.component, read_interface(system.component(swap.component)))
    return system


def apply_swaps(system: System, swaps, build: bool, say, warn) -> System:
    """The system with every swap applied; parameters that the system's parameter
    sets give a replaced component and its new FMU lacks are skipped (one ``warn`` per
    component and set)."""
    originals = {}
    for swap in swaps:
        originals.setdefault(swap.component, system.component(swap.component)
                             if swap.component in system.component_names() else None)
        system = _apply_swap(system, swap, build, say)
    return _skip_missing_parameters(system, originals, warn) if originals else system


def _skip_missing_parameters(system: System, originals, warn) -> System:
    """Drop the names of bound parameter sets that no component has any more because
    their component was swapped (names the original FMU had; all unmatched names of
    the set when the original cannot be read). Any other unmatched name stays an error."""
    unclaimed = unclaimed_parameters(system, read_interfaces(system))
    for name, original in originals.items():
        try:
            had = set(read_interface(original).variables)
        except UserError:
            had = None
        comp = system.component(name)
        for pset in comp.bindings:
            names = [n for n in unclaimed.get(pset.origin, []) if had is None or n in had]
            if not names:
                continue
            system = without_parameters(system, pset.origin, names)
            unclaimed[pset.origin] = [n for n in unclaimed[pset.origin] if n not in names]
            listed = ", ".join(names[:8]) + (", ..." if len(names) > 8 else "")
            count = f" ({len(names)} names)" if len(names) > 1 else ""
            origin = Path(pset.source).name if pset.source else pset.origin
            warn(f"{name} ({Path(comp.source).name}) has no parameter {listed}{count} "
                 f"from {origin}; skipped")
    return system


def variant_labels(variants) -> list[str]:
    """One distinct label per variant (``variants``: [(Swap, System)]): the file stem
    (with its @parameters); the same stem from other folders gets its parent folder(s)
    as a prefix, the same file for other components the component. A variant given
    twice is an error."""
    keys, paths = [], []
    for swap, system in variants:
        path = Path(system.component(swap.component).source).resolve()
        key = (swap.component, path, tuple(swap.params))
        if key in keys:
            raise UserError(f"compare: variant {swap.label!r} (--swap {swap.text}) is "
                            f"given twice")
        keys.append(key)
        paths.append(path)
    depth = [0] * len(variants)

    def label(i):
        swap = variants[i][0]
        parts = paths[i].parent.parts[len(paths[i].parent.parts) - depth[i]:] if depth[i] else ()
        return "/".join([*parts, swap.label])
    while True:
        labels = [label(i) for i in range(len(variants))]
        clashing = [i for i, lab in enumerate(labels) if labels.count(lab) > 1]
        if not clashing:
            break
        deeper = [i for i in clashing if depth[i] < len(paths[i].parent.parts) - 1]
        if not deeper or all(paths[i].parent == paths[clashing[0]].parent for i in clashing):
            labels = [f"{variants[i][0].component}:{lab}" if i in clashing else lab
                      for i, lab in enumerate(labels)]
            break
        for i in deeper:
            depth[i] += 1
    files = [safe_name(lab) for lab in labels]
    for i, name in enumerate(files):
        if name in files[:i]:
            raise UserError(f"compare: variants {labels[files.index(name)]!r} and "
                            f"{labels[i]!r} would both write {name}.csv")
    return labels


def safe_name(label: str) -> str:
    """``label`` as a file name: anything but letters, digits and ._-=, becomes _."""
    return "".join(ch if ch.isalnum() or ch in "._-=," else "_" for ch in label)
