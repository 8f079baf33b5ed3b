"""System connectors and nested systems (ssp.description.systems): a two-level system
of Reference FMUs against a loop written on fmpy's FMU2Slave, the precedence of
bindings, qualified names on the command line and in scenarios, and the refusals."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave

import ssp
from ssp.description.systems import split_name
from ssp.errors import UserError

REFERENCE = next((up / "shared" / "thirdparty" / "reference-fmus" / "fmi2"
                  for up in Path(__file__).resolve().parents[1:]
                  if (up / "shared" / "thirdparty" / "reference-fmus" / "fmi2").is_dir()),
                 Path("/absent"))
needs_reference = pytest.mark.skipif(not (REFERENCE / "Feedthrough.fmu").is_file(),
                                     reason=f"{REFERENCE} is absent")

NS = ('xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
      'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" '
      'xmlns:ssv="http://ssp-standard.org/SSP1/SystemStructureParameterValues"')
IN, OUT = "Float64_continuous_input", "Float64_continuous_output"
DIN, DOUT = "Float64_discrete_input", "Float64_discrete_output"
FIXED, TUNABLE = "Float64_fixed_parameter", "Float64_tunable_parameter"


def connector(name: str, kind: str, unit: str = "") -> str:
    real = f'<ssc:Real unit="{unit}"/>' if unit else "<ssc:Real/>"
    return f'<ssd:Connector name="{name}" kind="{kind}">{real}</ssd:Connector>'


def values(name: str, **params) -> str:
    items = "".join(f'<ssv:Parameter name="{n.replace("__", ".")}"><ssv:Real value="{v}"/>'
                    f'</ssv:Parameter>' for n, v in params.items())
    return (f'<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
            f'<ssv:ParameterSet version="1.0" name="{name}"><ssv:Parameters>{items}'
            f'</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>'
            f'</ssd:ParameterBinding></ssd:ParameterBindings>')


def connection(start: str, end: str, inner: str = "") -> str:
    (se, sc), (ee, ec) = start.rsplit(".", 1), end.rsplit(".", 1)
    head = (f'<ssd:Connection startElement="{se}" startConnector="{sc}" '
            f'endElement="{ee}" endConnector="{ec}"')
    return f"{head}>{inner}</ssd:Connection>" if inner else f"{head}/>"


def linear(factor, offset=0) -> str:
    return f'<ssc:LinearTransformation factor="{factor}" offset="{offset}"/>'


def component(name: str, fmu: str, bindings: str = "") -> str:
    return (f'<ssd:Component name="{name}" source="resources/{fmu}.fmu">{bindings}'
            f'</ssd:Component>')


# The system: the root "top" holds the component ft2 and the system "sub"; sub holds
# the component ft and the system "inner"; inner holds the component dq.
#   top.gain_in (input, 2.5) -> [1.5x+0.5] sub.u -> [2x+1] ft.Float64_continuous_input
#   top.gain_in -> sub.p (inout) -> ft.Float64_discrete_input
#   top.k_top (parameter, 0.7) -> sub.kp -> ft.Float64_fixed_parameter
#   sub.inner.k (parameter: sub binds 0.3, top binds 0.8) -> [x/2] dq.k
#   dq.x -> inner.b -> sub.x -> [3x] ft2.Float64_continuous_input
#   ft.Float64_continuous_output -> sub.y -> top.x_out (output)
#   ft2.Float64_continuous_output -> top.echo (output; written end to start)
#   top.k_top -> top.k_echo (calculatedParameter)
def nested_ssd(edit=lambda text: text) -> str:
    inner = ('<ssd:System name="inner"><ssd:Connectors>'
             + connector("k", "parameter") + connector("b", "output")
             + '</ssd:Connectors><ssd:Elements>' + component("dq", "Dahlquist")
             + '</ssd:Elements><ssd:Connections>'
             + connection(".k", "dq.k", linear(0.5)) + connection("dq.x", ".b")
             + '</ssd:Connections></ssd:System>')
    sub = ('<ssd:System name="sub"><ssd:Connectors>'
           + connector("u", "input") + connector("p", "inout") + connector("kp", "parameter")
           + connector("y", "output") + connector("x", "output")
           + '</ssd:Connectors>'
           + values("sub", inner__k=0.3, ft__Float64_tunable_parameter=2.0)
           + '<ssd:Elements>'
           + component("ft", "Feedthrough", values("ft", Float64_tunable_parameter=1.0))
           + inner + '</ssd:Elements><ssd:Connections>'
           + connection(".u", f"ft.{IN}", linear(2, 1)) + connection(".p", f"ft.{DIN}")
           + connection(".kp", f"ft.{FIXED}") + connection(f"ft.{OUT}", ".y")
           + connection("inner.b", ".x")
           + '</ssd:Connections></ssd:System>')
    text = (f'<?xml version="1.0" encoding="UTF-8"?>'
            f'<ssd:SystemStructureDescription {NS} name="nested" version="1.0">'
            f'<ssd:System name="top"><ssd:Connectors>'
            + connector("gain_in", "input") + connector("k_top", "parameter")
            + connector("x_out", "output") + connector("echo", "output")
            + connector("k_echo", "calculatedParameter")
            + '</ssd:Connectors>'
            + values("top", gain_in=2.5, k_top=0.7, sub__inner__k=0.8,
                     sub__ft__Float64_tunable_parameter=3.0)
            + '<ssd:Elements>' + component("ft2", "Feedthrough") + sub
            + '</ssd:Elements><ssd:Connections>'
            + connection(".gain_in", "sub.u", linear(1.5, 0.5))
            + connection(".gain_in", "sub.p")
            + connection(".k_top", "sub.kp") + connection("sub.y", ".x_out")
            + connection("sub.x", f"ft2.{IN}", linear(3))
            + connection(".echo", f"ft2.{OUT}")  # start and end do not give the direction
            + connection(".k_top", ".k_echo")
            + '</ssd:Connections></ssd:System>'
            '<ssd:DefaultExperiment startTime="0" stopTime="1"/>'
            '</ssd:SystemStructureDescription>')
    return edit(text)


@pytest.fixture
def folder(tmp_path):
    if not (REFERENCE / "Feedthrough.fmu").is_file():
        pytest.skip(f"{REFERENCE} is absent")
    (tmp_path / "resources").mkdir()
    for name in ("Feedthrough", "Dahlquist"):
        shutil.copy(REFERENCE / f"{name}.fmu", tmp_path / "resources")
    return tmp_path


def write(folder: Path, text: str) -> Path:
    path = folder / "SystemStructure.ssd"
    path.write_text(text, encoding="utf-8")
    return path


def reference_loop(folder: Path, h: float, n: int) -> dict[str, float]:
    """The same exchange written on fmpy's FMU2Slave (Jacobi: every input from the
    outputs at t_k): the final values by recorded name."""
    fmus = {}
    for name, fmu in (("ft2", "Feedthrough"), ("sub.ft", "Feedthrough"),
                      ("sub.inner.dq", "Dahlquist")):
        path = folder / "resources" / f"{fmu}.fmu"
        md = read_model_description(path)
        slave = FMU2Slave(guid=md.guid, unzipDirectory=extract(path),
                          modelIdentifier=md.coSimulation.modelIdentifier,
                          instanceName=name)
        vr = {v.name: v.valueReference for v in md.modelVariables}
        slave.instantiate()
        slave.setupExperiment(startTime=0.0)
        slave.enterInitializationMode()
        fmus[name] = (slave, vr)
    gain_in, k_top = 2.5, 0.7

    def set_(name, var, value):
        slave, vr = fmus[name]
        slave.setReal([vr[var]], [value])

    def get(name, var):
        slave, vr = fmus[name]
        return slave.getReal([vr[var]])[0]

    set_("sub.ft", TUNABLE, 3.0)  # the root's binding wins over sub's and ft's
    set_("sub.inner.dq", "k", 0.5 * 0.8)  # the root's binding of sub.inner.k, halved
    set_("sub.ft", FIXED, k_top)
    set_("sub.ft", IN, 2 * (1.5 * gain_in + 0.5) + 1)
    set_("sub.ft", DIN, gain_in)
    set_("ft2", IN, 3 * get("sub.inner.dq", "x"))
    for slave, _ in fmus.values():
        slave.exitInitializationMode()
    t = 0.0
    for k in range(n):
        x = get("sub.inner.dq", "x")
        set_("ft2", IN, 3 * x)
        for slave, _ in fmus.values():
            slave.doStep(currentCommunicationPoint=t, communicationStepSize=h)
        t = (k + 1) * h
    result = {"sub.inner.dq.x": get("sub.inner.dq", "x"), "ft2." + OUT: get("ft2", OUT),
              "sub.ft." + OUT: get("sub.ft", OUT), "sub.ft." + DOUT: get("sub.ft", DOUT),
              "x_out": get("sub.ft", OUT), "echo": get("ft2", OUT),
              "ft.tunable": get("sub.ft", TUNABLE), "dq.k": get("sub.inner.dq", "k")}
    for slave, _ in fmus.values():
        slave.terminate()
        slave.freeInstance()
    return result


def test_a_two_level_system_runs_as_the_loop_written_on_fmpy(folder):
    system = ssp.load_system(write(folder, nested_ssd()))
    assert system.component_names() == ["ft2", "sub.ft", "sub.inner.dq"]
    with ssp.Simulation(system, ssp.Settings(step=0.1, algorithm="jacobi")) as sim:
        result = sim.run()
        tunable, k = sim.read("sub.ft", TUNABLE), sim.read("sub.inner.dq", "k")
    expected = reference_loop(folder, 0.1, 10)
    assert result.time[-1] == 1.0
    for name in ("sub.inner.dq.x", f"ft2.{OUT}", f"sub.ft.{OUT}", f"sub.ft.{DOUT}", "x_out",
                 "echo"):
        assert result.column(name)[-1] == expected[name], name
    assert (tunable, k) == (expected["ft.tunable"], expected["dq.k"]) == (3.0, 0.4)
    assert result.column("x_out")[-1] == 9.5 and result.column(f"sub.ft.{DOUT}")[-1] == 2.5
    # the connectors that hold values, and the calculated parameter fed by one
    for name, value in (("gain_in", 2.5), ("k_top", 0.7), ("sub.inner.k", 0.8),
                        ("k_echo", 0.7)):
        assert np.all(result.column(name) == value), name
    assert result.column("echo")[-1] != 0.0  # 3 x(t) of the decaying state


def test_outer_bindings_win_over_inner_ones(folder):
    """SSP 1.0, ParameterBindings: bindings at a higher level take precedence."""
    def without_root_binding(text):
        return text.replace('<ssv:Parameter name="sub.ft.Float64_tunable_parameter">'
                            '<ssv:Real value="3.0"/></ssv:Parameter>', "")
    system = ssp.load_system(write(folder, nested_ssd(without_root_binding)))
    ft = system.component("sub.ft")
    assert [p.value for b in ft.bindings for p in b.parameters
            if p.name == TUNABLE] == [1.0, 2.0]  # ft's own, then sub's: sub's wins
    system = ssp.load_system(write(folder, nested_ssd()))
    assert [p.value for b in system.component("sub.ft").bindings for p in b.parameters
            if p.name == TUNABLE] == [1.0, 2.0, 3.0]
    assert {v.name: v.value for v in system.values}["sub.inner.k"] == 0.8  # not 0.3


def test_qualified_names_in_param_record_and_scenario(folder, tmp_path):
    path = write(folder, nested_ssd())
    scenario = tmp_path / "s.json"
    scenario.write_text(json.dumps({"events": [
        {"time": 0.5, "model": "sub.ft", "variable": TUNABLE, "action": "override",
         "value": 9.0},
        {"time": 0.5, "model": "sub", "variable": f"ft.{TUNABLE}", "action": "override",
         "value": 9.0}]}))
    out = tmp_path / "out.csv"
    run = subprocess.run(
        [sys.executable, "-m", "ssp.cli", "run", str(path), "--step", "0.1", "--no-build",
         "--param", "gain_in=4", "--param", "sub.inner.k=2", "--param",
         f"sub.ft.{TUNABLE}=5", "--record", "x_out,sub.inner.dq.*,gain_in",
         "--scenario", str(scenario), "--algorithm", "jacobi", "--out", str(out)],
        capture_output=True, text=True)
    assert "event 1 already sets this variable" in run.stderr  # both name sub.ft
    scenario.write_text(json.dumps({"events": [
        {"time": 0.5, "model": "sub", "variable": f"ft.{TUNABLE}", "action": "override",
         "value": 9.0}]}))
    run = subprocess.run(
        [sys.executable, "-m", "ssp.cli", "run", str(path), "--step", "0.1", "--no-build",
         "--param", "gain_in=4", "--param", "sub.inner.k=2", "--param",
         f"sub.ft.{TUNABLE}=5", "--record", "x_out,sub.inner.dq.*,gain_in",
         "--scenario", str(scenario), "--algorithm", "jacobi", "--out", str(out)],
        capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    header, *rows = out.read_text().splitlines()
    assert header == "time,sub.inner.dq.x,gain_in,x_out"
    last = [float(v) for v in rows[-1].split(",")]
    assert last[2:] == [4.0, 14.0]  # 2 (1.5 * 4 + 0.5) + 1
    k = 0.5 * 2  # dq.k from the overridden connector
    assert last[1] == pytest.approx(np.exp(-k * 1.0), rel=0.1)


def test_split_name_takes_the_longest_owner():
    owners = ["sub", "sub.ft", "plant"]
    assert split_name("sub.ft.k", owners, "") == ("sub.ft", "k")
    assert split_name("sub.k", owners, "") == ("sub", "k")
    assert split_name("plant.tip.mass", owners, "") == ("plant", "tip.mass")
    assert split_name("Input", owners, "") == ("", "Input")


def _error(folder: Path, edit) -> str:
    path = write(folder, nested_ssd(edit))
    with pytest.raises(UserError) as info:
        system = ssp.load_system(path)
        ssp.simulate(system, ssp.Settings(step=0.1))
    message = str(info.value)
    assert "\n" not in message
    return message.replace(str(path), "FILE")


REFUSALS = {
    "a connector fed twice": (
        lambda t: t.replace(connection(".k_top", "sub.kp"),
                            connection(".k_top", "sub.kp") + connection(".gain_in", "sub.kp")),
        "FILE: system 'top': connection .gain_in -> sub.kp: connector 'sub.kp' is fed by "
        "more than one connection (.k_top -> sub.kp and .gain_in -> sub.kp)"),
    "a connector a nested system lacks": (
        lambda t: t.replace(connection(".k_top", "sub.kp"), connection(".k_top", "sub.kq")),
        "FILE: system 'top': connection .k_top -> sub.kq: nested system 'sub' has no "
        "connector 'kq'"),
    "an own connector the system lacks": (
        lambda t: t.replace(connection("inner.b", ".x"), connection("inner.b", ".z")),
        "FILE: system 'sub': connection inner.b -> .z: system 'sub' has no connector 'z'"),
    "two sources connected": (
        lambda t: t.replace(connection(".k_top", ".k_echo"), connection(".k_top", ".gain_in")),
        "FILE: system 'top': connection .k_top -> .gain_in: connects two sources (k_top and "
        "gain_in); one end must feed the other"),
    "a mapping composed with another transformation": (
        lambda t: t.replace(connection(".gain_in", "sub.u", linear(1.5, 0.5)), connection(
            ".gain_in", "sub.u", '<ssc:BooleanMappingTransformation><ssc:MapEntry '
            'source="true" target="false"/><ssc:MapEntry source="false" target="true"/>'
            '</ssc:BooleanMappingTransformation>')),
        "FILE: system 'top': connection .gain_in -> sub.u: cannot compose a mapping "
        "transformation with other transformations on the path .gain_in -> sub.u ; "
        ".u -> ft.Float64_continuous_input"),
    "a transformation on the way to a root output": (
        lambda t: t.replace(connection("sub.y", ".x_out"),
                            connection("sub.y", ".x_out", linear(2))),
        "FILE: system 'top': connection sub.y -> .x_out: a transformation on the way to the "
        "system output 'x_out' is not supported (it is recorded as the value of the "
        "variable that feeds it)"),
    "a transformation through a connector with a unit": (
        lambda t: t.replace(connector("u", "input"), connector("u", "input", "m")).replace(
            connection(".gain_in", "sub.u", linear(1.5, 0.5)),
            connection(".gain_in", "sub.u", linear(2))
        ).replace("<ssd:DefaultExperiment", '<ssd:Units><ssc:Unit name="m"><ssc:BaseUnit '
                  'm="1"/></ssc:Unit></ssd:Units><ssd:DefaultExperiment'),
        "FILE: system 'top': connection .gain_in -> sub.u: cannot compose the "
        "transformations of the path .gain_in -> sub.u ; .u -> ft.Float64_continuous_input "
        "with the unit 'm' of connector 'sub.u'"),
    "a binding that names nothing": (
        lambda t: t.replace('name="inner.k"><ssv:Real value="0.3"/>',
                            'name="inner.q"><ssv:Real value="0.3"/>'),
        "FILE (inline parameter set 'sub'): system-level parameter 'inner.q' of system "
        "'sub' names no component variable and no system connector (names relative to the "
        "system: component.variable, subsystem.connector, connector)"),
    "a connection into an element of a nested system": (
        lambda t: t.replace(connection(".k_top", ".k_echo"),
                            connection(".k_top", ".k_echo")
                            + connection(".gain_in", "sub.ft.Float64_discrete_input")),
        "FILE: system 'top': connection .gain_in -> sub.ft.Float64_discrete_input: unknown "
        "component 'sub.ft' (components: ft2, sub)"),
    "an element name used twice": (
        lambda t: t.replace('<ssd:Component name="ft2"', '<ssd:Component name="sub"'),
        "FILE: element name 'sub' is used twice"),
    "a root value of the wrong type": (
        lambda t: t.replace('<ssv:Parameter name="k_top"><ssv:Real value="0.7"/>',
                            '<ssv:Parameter name="k_top"><ssv:Boolean value="true"/>'),
        "FILE (inline parameter set 'top'): parameter 'k_top' (system connector 'k_top'): "
        "an ssv:Boolean value (true) cannot set a Real variable"),
}


@pytest.mark.parametrize("case", sorted(REFUSALS))
def test_a_construct_the_resolution_cannot_run_is_one_line_naming_file_and_element(
        folder, case):
    edit, message = REFUSALS[case]
    assert _error(folder, edit) == message


def test_a_param_naming_no_root_connector_is_one_line(folder):
    system = ssp.load_system(write(folder, nested_ssd()))
    with pytest.raises(UserError, match=r"^--param nope=1: 'nope' is not a connector of the "
                                        r"root system that takes a value \(connectors: "
                                        r"gain_in, k_top, sub.inner.k\)"):
        ssp.simulate(system, ssp.Settings(step=0.1, params=[
            ssp.Override("", "nope", "1", "--param nope=1")]))


def test_a_swap_names_a_component_of_a_nested_system(folder, tmp_path):
    path = write(folder, nested_ssd())
    other = tmp_path / "other.fmu"
    shutil.copy(REFERENCE / "Feedthrough.fmu", other)
    out = tmp_path / "swap.csv"
    run = subprocess.run(
        [sys.executable, "-m", "ssp.cli", "run", str(path), "--step", "0.1", "--no-build",
         "--swap", f"sub.ft={other}@{TUNABLE}=7", "--record", "x_out", "--out", str(out)],
        capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert out.read_text().splitlines()[-1] == "1.0,9.5"
    run = subprocess.run(
        [sys.executable, "-m", "ssp.cli", "run", str(path), "--step", "0.1", "--no-build",
         "--swap", f"sub.nope={other}", "--out", str(out)], capture_output=True, text=True)
    assert run.returncode == 2 and len(run.stderr.strip().splitlines()) == 1, run.stderr


UNITS = ('<ssd:Units><ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit><ssc:Unit name="km">'
         '<ssc:BaseUnit m="1" factor="1000"/></ssc:Unit></ssd:Units><ssd:DefaultExperiment')


def in_km(text: str, suppress: bool = False) -> str:
    """gain_in in km, feeding ft's discrete input declared in m."""
    declared = (f'<ssd:Component name="ft" source="resources/Feedthrough.fmu">'
                f'<ssd:Connectors>{connector(DIN, "input", "m")}</ssd:Connectors>')
    text = (text.replace(connector("gain_in", "input"), connector("gain_in", "input", "km"))
            .replace('<ssd:Component name="ft" source="resources/Feedthrough.fmu">', declared)
            .replace("<ssd:DefaultExperiment", UNITS))
    if suppress:
        text = text.replace(connection(".p", f"ft.{DIN}"), connection(".p", f"ft.{DIN}")
                            .replace("/>", ' suppressUnitConversion="true"/>'))
    return text


@pytest.mark.parametrize("suppress, expected", [(False, 2500.0), (True, 2.5)])
def test_a_system_input_value_converts_to_the_unit_of_what_it_feeds(folder, suppress,
                                                                    expected):
    system = ssp.load_system(write(folder, nested_ssd(lambda t: in_km(t, suppress))))
    result = ssp.simulate(system, ssp.Settings(step=0.1, stop=0.2))
    assert result.column(f"sub.ft.{DOUT}")[-1] == expected
    assert result.column(f"sub.ft.{OUT}")[-1] == 9.5  # no unit on that path's ends


@pytest.mark.parametrize("text, message", [
    ("sub.nope=1", "parameter override sub.nope=1: nested system 'sub' has no connector "
                   "'nope' that takes a value (connectors that do: sub.inner.k)"),
    ("sub.inner.k=x", "parameter override sub.inner.k=x (system connector 'sub.inner.k'): "
                      "'x' is not a number"),
])
def test_a_param_on_a_nested_connector_is_checked(folder, text, message):
    system = ssp.load_system(write(folder, nested_ssd()))
    with pytest.raises(UserError) as info:
        ssp.simulate(system, ssp.Settings(step=0.1, params=[ssp.Override.parse(text)]))
    assert str(info.value) == message


def test_a_param_on_a_variable_a_connector_feeds_is_named_as_not_applied(folder, caplog):
    """The connected value wins over --param (as OMSimulator's does); the user hears it."""
    system = ssp.load_system(write(folder, nested_ssd()))
    override = ssp.Override.parse("sub.ft.Float64_continuous_input=5")
    with caplog.at_level("WARNING", logger="ssp"):
        ssp.simulate(system, ssp.Settings(step=0.1, stop=0.2, params=[override]))
    warned = [r.getMessage() for r in caplog.records if r.name.startswith("ssp")]
    assert len(warned) == 1, warned
    assert warned[0].startswith("parameter override sub.ft.Float64_continuous_input=5: not "
                                "applied: the connection "), warned
    assert warned[0].endswith("feeds sub.ft.Float64_continuous_input (a connected value "
                              "wins)"), warned
