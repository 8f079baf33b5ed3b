"""Tiny FMUs and systems for testing the master without the riser physics.

``build_test_fmus(folder)`` builds, with pythonfmu:

- ``gain.fmu``: y = k u (parameters k: Real, tunable; n: Integer; on: Boolean);
- ``integrator.fmu``: y' = u from y(t0) = x0;
- ``failing.fmu``: an integrator whose doStep raises once t >= fail_at (default 1 s);
- ``gain_renamed.fmu``: a gain whose output is called ``z`` (a variant missing ``y``);
- ``flaky.fmu``: an integrator that misbehaves from t >= ``at`` (default 1 s) as its
  Integer parameter ``mode`` says: 0 never, 1 doStep returns False (pythonfmu reports
  fmi2Discard), 2 the output becomes NaN, 3 a RuntimeWarning and then an exception,
  4 a SIGINT to its own process (Ctrl-C) while its Python runs;
  a negative ``x0`` is rejected in exitInitializationMode.

``write_loop_ssd(folder, ...)`` writes a two-component feedback loop (integrator ->
gain -> integrator) that uses them. Every output after doStep(t, h) is the value at
t + h; after exitInitializationMode it is the value at t0.
"""
from __future__ import annotations

import contextlib
import io
import logging
from pathlib import Path

# pythonfmu 0.7.0's loader releases a borrowed reference to the script's namespace once
# per fmi2Instantiate; every instance keeps one reference to balance it (the garbage
# collector crashes otherwise; fmus/slavekit.py does the same for our slaves).
_HEADER = ("import sys as _sys\n"
           "from pythonfmu import Fmi2Slave, Fmi2Causality, Fmi2Variability, "
           "Real, Integer, Boolean\n\n")
_KEEP = "        _sys.__dict__.setdefault('_pythonfmu_namespaces', []).append(globals())\n"

_GAIN = _HEADER + '''
class {cls}(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
{keep}        self.k = 2.0
        self.n = 3
        self.on = True
        self.u = 0.0
        self.{out} = 0.0
        self.register_variable(Real("k", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.tunable))
        self.register_variable(Integer("n", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))
        self.register_variable(Boolean("on", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("{out}", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.{out} = self.k * self.u if self.on else 0.0

    def do_step(self, current_time, step_size):
        self.{out} = self.k * self.u if self.on else 0.0
        return True
'''

_INTEGRATOR = _HEADER + '''
class {cls}(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
{keep}        self.x0 = 1.0
        self.fail_at = {fail_at}
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("x0", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("fail_at", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        self.y = self.x0

    def do_step(self, current_time, step_size):
        if current_time >= self.fail_at - 1e-12:
            raise RuntimeError("deliberate failure at t = %g" % current_time)
        self.y = self.y + step_size * self.u
        return True
'''

_FLAKY = _HEADER + '''
import os
import signal
import time
import warnings


class flaky(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
{keep}        self.x0 = 1.0
        self.at = 1.0
        self.mode = 0
        self.u = 0.0
        self.y = 0.0
        self.register_variable(Real("x0", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Real("at", causality=Fmi2Causality.parameter,
                                    variability=Fmi2Variability.fixed))
        self.register_variable(Integer("mode", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed))
        self.register_variable(Real("u", causality=Fmi2Causality.input))
        self.register_variable(Real("y", causality=Fmi2Causality.output))

    def exit_initialization_mode(self):
        if self.x0 < 0:
            raise ValueError("parameter 'x0' = %r: must be >= 0" % self.x0)
        self.y = self.x0

    def do_step(self, current_time, step_size):
        if current_time >= self.at - 1e-12:
            if self.mode == 1:
                return False
            if self.mode == 2:
                self.y = float("nan")
                return True
            if self.mode == 3:
                warnings.warn("overflow encountered in multiply", RuntimeWarning)
                raise RuntimeError("state overflowed at t = %g" % current_time)
            if self.mode == 4:  # Ctrl-C while the FMU's Python runs
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(1.0)
        self.y = self.y + step_size * self.u
        return True
'''

SOURCES = {
    "gain": _GAIN.format(cls="gain", out="y", keep=_KEEP),
    "gain_renamed": _GAIN.format(cls="gain_renamed", out="z", keep=_KEEP),
    "integrator": _INTEGRATOR.format(cls="integrator", fail_at="float('inf')", keep=_KEEP),
    "failing": _INTEGRATOR.format(cls="failing", fail_at="1.0", keep=_KEEP),
    "flaky": _FLAKY.replace("{keep}", _KEEP),
}


def build_test_fmus(folder: Path | str) -> dict[str, Path]:
    """Build every test FMU into ``folder``; return name -> path."""
    from pythonfmu.builder import FmuBuilder

    folder = Path(folder)
    src = folder / "src"
    src.mkdir(parents=True, exist_ok=True)
    paths = {}
    logging.getLogger("pythonfmu").setLevel(logging.WARNING)
    for name, text in SOURCES.items():
        script = src / f"{name}.py"
        script.write_text(text)
        with contextlib.redirect_stdout(io.StringIO()):
            FmuBuilder.build_FMU(script, dest=folder / f"{name}.fmu")
        paths[name] = folder / f"{name}.fmu"
    return paths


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
    bindings = f"<ssd:ParameterBindings>{gain_binding}</ssd:ParameterBindings>" if gain_binding else ""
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
  <ssd:DefaultExperiment startTime="0" stopTime="{stop!r}">
    <ssd:Annotations><ssc:Annotation type="com.opensimulationplatform"><osp:Algorithm>
      <osp:FixedStepAlgorithm baseStepSize="{step!r}"/>
    </osp:Algorithm></ssc:Annotation></ssd:Annotations>
  </ssd:DefaultExperiment>
</ssd:SystemStructureDescription>
'''


def write_loop_ssd(folder: Path | str, fmus: dict[str, Path], name: str = "loop.ssd",
                   **kwargs) -> Path:
    """Write a loop system into ``folder`` with the FMUs copied under resources/."""
    import shutil

    folder = Path(folder)
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    for path in fmus.values():
        shutil.copy2(path, folder / "resources" / Path(path).name)
    target = folder / name
    target.write_text(loop_ssd_text(**kwargs))
    return target


def riser_folder(folder: Path | str, fmus: dict[str, Path]) -> Path:
    """A loose copy of the riser system: SystemStructure.ssd, the .ssv files and every
    FMU in ``fmus`` under resources/ (as ``riser-cosim build`` lays out the .ssp)."""
    import shutil

    from .builds import DEFAULT_SSD, PARAMETER_SETS

    folder = Path(folder)
    (folder / "resources").mkdir(parents=True, exist_ok=True)
    shutil.copy2(DEFAULT_SSD, folder / "SystemStructure.ssd")
    for name in PARAMETER_SETS:
        shutil.copy2(DEFAULT_SSD.parent / name, folder / name)
    for path in fmus.values():
        shutil.copy2(path, folder / "resources" / Path(path).name)
    return folder / "SystemStructure.ssd"


def riser_fmus(request, tmp_path_factory) -> dict[str, Path]:
    """The project's FMUs: the ``built_fmus`` fixture when the suite has it, else built
    here into a temporary folder."""
    import pytest

    try:
        return request.getfixturevalue("built_fmus")
    except pytest.FixtureLookupError:
        from fmus.build import build_all
        return build_all(tmp_path_factory.mktemp("riser_fmus"))
