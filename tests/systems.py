"""Tiny FMUs and systems for testing the master without the riser physics.

The FMU sources are the plain pythonfmu scripts in ``tests/fmus/``, built like ours
(``fmus.build.build_slave``: the pythonfmu 0.7.0 workaround module packed beside them),
with its base-class script where one subclasses another:

- ``gain``: y = k u (parameters k: Real, tunable; n: Integer; on: Boolean);
- ``gain_renamed``: a gain whose output is called ``z`` (a variant missing ``y``);
- ``integrator``: y' = u from y(t0) = x0;
- ``failing``: an integrator whose doStep raises once t >= fail_at (default 1 s);
- ``flaky``: an integrator that misbehaves from t >= ``at`` as its ``mode`` says (it also
  has the integrator's ``fail_at``, never reached by default);
- ``crashy``: an integrator that aborts, exits, segfaults, hangs or goes NaN from
  t >= ``at`` as its ``mode`` says (for isolated runs);
- ``settle``: a lag y' = (u + c - y) / T whose output is defined in initialisation mode
  (y = u + c there, then it starts in that steady state); ``clock`` is the time of the
  last doStep.

``write_loop_ssd(folder, ...)`` writes a two-component feedback loop (integrator ->
gain -> integrator) that uses them; ``write_ssd(folder, components, connections, ...)``
any system of them. Every output after doStep(t, h) is the value at
t + h; after exitInitializationMode it is the value at t0.
"""
from __future__ import annotations

import shutil
import sys
from pathlib import Path

from fmus.build import build_slave

SOURCES = Path(__file__).resolve().parent / "fmus"
TEST_FMUS = ("gain", "gain_renamed", "integrator", "failing", "flaky", "crashy", "settle")
BASES = {"gain_renamed": ("gain",), "failing": ("integrator",), "flaky": ("integrator",)}


def build_test_fmus(folder: Path | str, names=TEST_FMUS) -> dict[str, Path]:
    """Build the test FMUs ``names`` into ``folder``; return name -> path."""
    folder = Path(folder)
    if str(SOURCES) not in sys.path:  # a subclass script imports its base while it builds
        sys.path.insert(0, str(SOURCES))
    return {name: build_slave(SOURCES / f"{name}.py", folder / f"{name}.fmu",
                              [SOURCES / f"{base}.py" for base in BASES.get(name, ())])
            for name in names}


_NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
       'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
       'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues" '
       'xmlns:osp="http://opensimulationplatform.com/SSP/OSPAnnotations"')


def loop_ssd_text(integrator: str = "resources/integrator.fmu",
                  gain: str = "resources/gain.fmu", k: float | None = -0.5,
                  gain_binding: str | None = None, stop: float = 2.0, step: float = 0.1,
                  extra_connection: str = "") -> str:
    """The text of a loop system: integrator.y -> gain.u, gain.y -> integrator.u."""
    if gain_binding is None and k is not None:
        gain_binding = (
            '<ssd:ParameterBinding><ssd:ParameterValues>'
            '<ssv:ParameterSet version="1.0" name="gain_values"><ssv:Parameters>'
            f'<ssv:Parameter name="k"><ssv:Real value="{k!r}"/></ssv:Parameter>'
            '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues></ssd:ParameterBinding>')
    bindings = (f"<ssd:ParameterBindings>{gain_binding}</ssd:ParameterBindings>"
                if gain_binding else "")
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {_NS} version="1.0" name="loop">
  <ssd:System name="loop">
    <ssd:Elements>
      <ssd:Component name="integrator" source="{integrator}">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
      </ssd:Component>
      <ssd:Component name="gain" source="{gain}">
        <ssd:Connectors>
          <ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>
          <ssd:Connector name="y" kind="output"><ssc:Real/></ssd:Connector>
        </ssd:Connectors>
        {bindings}
      </ssd:Component>
    </ssd:Elements>
    <ssd:Connections>
   <ssd:Connection startElement="integrator" startConnector="y" endElement="gain" endConnector="u"/>
   <ssd:Connection startElement="gain" startConnector="y" endElement="integrator" endConnector="u"/>
      {extra_connection}
    </ssd:Connections>
  </ssd:System>
  {default_experiment(stop, step, 0.0)}
</ssd:SystemStructureDescription>
'''


def default_experiment(stop: float, step: float, start: float = 0.0) -> str:
    """An ssd:DefaultExperiment with the OSP fixed-step annotation libcosim reads."""
    return (f'<ssd:DefaultExperiment startTime="{start!r}" stopTime="{stop!r}">\n'
            '    <ssd:Annotations><ssc:Annotation type="com.opensimulationplatform">'
            f'<osp:Algorithm><osp:FixedStepAlgorithm baseStepSize="{step!r}"/>'
            '</osp:Algorithm></ssc:Annotation></ssd:Annotations>\n'
            '  </ssd:DefaultExperiment>')


def write_loop_ssd(folder: Path | str, fmus: dict[str, Path], name: str = "loop.ssd",
                   **kwargs) -> Path:
    """Write a loop system into ``folder`` with the FMUs copied under resources/."""
    folder = Path(folder)
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    for path in fmus.values():
        shutil.copy2(path, folder / "resources" / Path(path).name)
    target = folder / name
    target.write_text(loop_ssd_text(**kwargs))
    return target


def ssd_text(components, connections, stop: float = 2.0, step: float = 0.1,
             start: float = 0.0) -> str:
    """The text of a system. ``components``: (name, FMU name, {parameter: Real value}),
    listed in this order; each FMU of tests/fmus has one input ``u`` and the outputs
    named in OUTPUTS. ``connections``: (start component, connector, end component,
    connector)."""
    elements = []
    for name, fmu, params in components:
        connectors = '<ssd:Connector name="u" kind="input"><ssc:Real/></ssd:Connector>' + "".join(
            f'<ssd:Connector name="{out}" kind="output"><ssc:Real/></ssd:Connector>'
            for out in OUTPUTS[fmu])
        values = "".join(f'<ssv:Parameter name="{key}"><ssv:Real value="{value!r}"/>'
                         '</ssv:Parameter>' for key, value in params.items())
        binding = ('<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
                   f'<ssv:ParameterSet version="1.0" name="{name}_values"><ssv:Parameters>'
                   f'{values}</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>'
                   '</ssd:ParameterBinding></ssd:ParameterBindings>') if params else ""
        elements.append(f'<ssd:Component name="{name}" source="resources/{fmu}.fmu">'
                        f'<ssd:Connectors>{connectors}</ssd:Connectors>{binding}'
                        '</ssd:Component>')
    links = "".join(f'<ssd:Connection startElement="{a}" startConnector="{x}" '
                    f'endElement="{b}" endConnector="{y}"/>' for a, x, b, y in connections)
    return f'''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {_NS} version="1.0" name="system">
  <ssd:System name="system">
    <ssd:Elements>{"".join(elements)}</ssd:Elements>
    <ssd:Connections>{links}</ssd:Connections>
  </ssd:System>
  {default_experiment(stop, step, start)}
</ssd:SystemStructureDescription>
'''


OUTPUTS = {"gain": ("y",), "integrator": ("y",), "settle": ("y", "clock")}


def write_ssd(folder: Path | str, fmus: dict[str, Path], components, connections,
              name: str = "SystemStructure.ssd", **kwargs) -> Path:
    """Write the system ``ssd_text(components, connections, **kwargs)`` into ``folder``
    with the FMUs it uses copied under resources/."""
    folder = Path(folder)
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    for fmu in {fmu for _, fmu, _ in components}:
        shutil.copy2(fmus[fmu], folder / "resources" / f"{fmu}.fmu")
    target = folder / name
    target.write_text(ssd_text(components, connections, **kwargs))
    return target


def damage_binary(fmu: Path, member: str = "binaries/linux64/gain.so") -> None:
    """Overwrite 64 bytes inside ``member`` of the archive ``fmu``: its CRC no longer
    matches, so extracting it fails."""
    import zipfile
    with zipfile.ZipFile(fmu) as z:
        info = z.getinfo(member)
    data = bytearray(fmu.read_bytes())
    start = info.header_offset + 30 + len(info.filename) + len(info.extra) + 1000
    data[start:start + 64] = bytes(64)
    fmu.write_bytes(bytes(data))


def one_error(capsys, argv, code: int | None = None) -> tuple[int, str]:
    """Run the command line on ``argv`` in this process: it must print one
    ``riser-cosim: error:`` line and no traceback (and exit with ``code``, when given);
    (exit status, that line)."""
    from ssp.cli import main

    status = main(argv)
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert code is None or status == code, err
    assert len(lines) == 1 and lines[0].startswith("riser-cosim: error: "), err
    assert "Traceback" not in err and "unexpected" not in err, err
    return status, lines[0]


def recorded_bar(monkeypatch) -> list:
    """The progress bar's calls, kept in the returned list: (steps, wanted) when made,
    each update's count, then "closed"."""
    calls = []

    class Bar:
        def update(self, n):
            calls.append(n)

        def close(self):
            calls.append("closed")

    from ssp.cosim import observers

    monkeypatch.setattr(observers, "progress_bar",
                        lambda n, wanted: calls.append((n, wanted)) or Bar())
    return calls
