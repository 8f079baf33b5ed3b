"""Small systems of the typed test FMUs, for the typed exchange tests.

``ssd_text`` writes an .ssd from components and connections; each connector is declared
with the ssc type of its FMU variable (libcosim needs one on every connector).
``build_typed_fmus`` builds ``typed`` (FMI 2.0, tests/fmus/typed.py) and ``typed3``
(FMI 3.0, tests/fmus/fmi3/typed3.py, built with pythonfmu3); ``thirdparty`` is the
folder of FMUs and systems from libcosim's test data, copied before use.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from fmpy import read_model_description

from ssp.description.types import SSC_TYPE, family
from systems import build_test_fmus, default_experiment

SOURCES = Path(__file__).resolve().parent / "fmus"
_DATA = Path("shared", "thirdparty", "libcosim-testdata")
# beside the repository (../shared), found from the repository's copy in mutants/ too
THIRDPARTY = next((up / _DATA for up in Path(__file__).resolve().parents[1:]
                   if (up / _DATA).is_dir()), Path(__file__).parents[1].parent / _DATA)

NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
      'xmlns:ssm="http://ssp-standard.org/SSP1/SystemStructureParameterMapping" '
      'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"')


def build_typed_fmus(folder: Path) -> dict[str, Path]:
    """typed.fmu (FMI 2.0), typed3.fmu (FMI 3.0) and identity.fmu (FMI 1.0, copied
    from the third-party folder) in ``folder``."""
    from pythonfmu3 import FmuBuilder  # the test extra's FMI 3.0 builder

    folder = Path(folder)
    fmus = build_test_fmus(folder, names=("typed",))
    fmus["typed3"] = Path(FmuBuilder.build_FMU(SOURCES / "fmi3" / "typed3.py", dest=folder))
    fmus["identity"] = copy_thirdparty("fmi1/identity.fmu", folder / "identity.fmu")
    return fmus


def copy_thirdparty(relative: str, target: Path) -> Path:
    """A writable copy of a third-party file or folder (the originals are read-only); the
    test is skipped, saying so, where the shared test data is not beside the repository."""
    source = THIRDPARTY / relative
    if not source.exists():
        pytest.skip(f"no third-party test data at {source}")
    if source.is_dir():
        shutil.copytree(source, target)
    else:
        shutil.copyfile(source, target)
    return target


def _ssc(fmu: Path, name: str) -> tuple[str, str]:
    """(ssc type, extra attributes) of the connector ``name`` of ``fmu``."""
    md = read_model_description(str(fmu), validate=False)
    base = name.split("[")[0]
    for v in md.modelVariables:
        if v.name == base:
            ssc = SSC_TYPE[family(v.type)]
            return ssc, (f' name="{v.declaredType.name}"' if ssc == "Enumeration" else "")
    raise KeyError(name)


def enumerations_xml(fmu: Path) -> str:
    """ssd:Enumerations with the enumeration types of ``fmu``."""
    md = read_model_description(str(fmu), validate=False)
    enums = [t for t in md.typeDefinitions if t.type == "Enumeration"]
    return "<ssd:Enumerations>" + "".join(
        f'<ssc:Enumeration name="{t.name}">' + "".join(
            f'<ssc:Item name="{i.name}" value="{i.value}"/>' for i in t.items)
        + "</ssc:Enumeration>" for t in enums) + "</ssd:Enumerations>"


def ssd_text(components: dict[str, Path], connections: list[tuple], stop: float = 1.0,
             step: float = 0.1, bindings: dict[str, str] | None = None,
             units: str = "", connector_units: dict[tuple[str, str], str] | None = None,
             enumerations: str = "") -> str:
    """An .ssd of ``components`` (name: FMU path, given relative to the .ssd's folder as
    its file name) and ``connections`` ((a, out, b, in) or (a, out, b, in, inner XML)).
    """
    bindings = bindings or {}
    connector_units = connector_units or {}
    used: dict[str, dict[str, str]] = {name: {} for name in components}
    for c in connections:
        used[c[0]][c[1]] = "output"
        used[c[2]][c[3]] = "input"
    elements = []
    for name, path in components.items():
        conns = []
        for connector, kind in used[name].items():
            ssc, attr = _ssc(path, connector)
            unit = connector_units.get((name, connector))
            attr += f' unit="{unit}"' if unit else ""
            conns.append(f'<ssd:Connector name="{connector}" kind="{kind}">'
                         f'<ssc:{ssc}{attr}/></ssd:Connector>')
        binding = bindings.get(name, "")
        binding = f"<ssd:ParameterBindings>{binding}</ssd:ParameterBindings>" if binding else ""
        elements.append(f'<ssd:Component name="{name}" source="{Path(path).name}">'
                        f'<ssd:Connectors>{"".join(conns)}</ssd:Connectors>{binding}'
                        f'</ssd:Component>')
    links = []
    for c in connections:
        inner = c[4] if len(c) > 4 else ""
        links.append(f'<ssd:Connection startElement="{c[0]}" startConnector="{c[1]}" '
                     f'endElement="{c[2]}" endConnector="{c[3]}">{inner}</ssd:Connection>')
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {NS} version="1.0" name="typed">
  <ssd:System name="typed">
    <ssd:Elements>{"".join(elements)}</ssd:Elements>
    <ssd:Connections>{"".join(links)}</ssd:Connections>
  </ssd:System>
  {enumerations}
  {units}
  {default_experiment(stop, step)}
</ssd:SystemStructureDescription>
'''


def write_system(folder: Path, fmus: dict[str, Path], components: dict[str, str],
                 connections: list[tuple], **kwargs) -> Path:
    """Write SystemStructure.ssd into ``folder`` with the FMUs beside it; ``components``
    maps instance name -> FMU name (a key of ``fmus``)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    paths = {}
    for instance, fmu in components.items():
        target = folder / Path(fmus[fmu]).name
        if not target.exists():
            shutil.copyfile(fmus[fmu], target)
        paths[instance] = target
    ssd = folder / "SystemStructure.ssd"
    ssd.write_text(ssd_text(paths, connections, **kwargs))
    return ssd
