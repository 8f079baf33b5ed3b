"""The master leaves initialisation mode in the order it computes for that, and the order
shows in the values at t0.

``settle`` (y = u + c in initialisation mode, then its state) reads one loop signal,
``mix`` (y = a u + b v + c made from its inputs when it leaves initialisation mode) reads
two, and mix is listed first: the exit order (fewest loop signals first) is settle, mix;
the stepping order and the .ssd order are mix, settle. Left in either of those, settle
would start from mix's output after its exit instead of the value read in initialisation
mode, and the row at t0 would differ.
"""
import pytest

from fmus.build import build_slave
from ssp.cosim import Settings, simulate
from ssp.cosim.algorithms import exit_order_for, gauss_seidel_order
from ssp.description.ssd import load_system
from systems import _NS, SOURCES, default_experiment

A, B, C_MIX, C_SETTLE = 0.5, -2.0, 3.0, 1.0


def connector(name, kind):
    return f'<ssd:Connector name="{name}" kind="{kind}"><ssc:Real/></ssd:Connector>'


def values(name, params):
    entries = "".join(f'<ssv:Parameter name="{k}"><ssv:Real value="{v!r}"/></ssv:Parameter>'
                      for k, v in params.items())
    return ('<ssd:ParameterBindings><ssd:ParameterBinding><ssd:ParameterValues>'
            f'<ssv:ParameterSet version="1.0" name="{name}"><ssv:Parameters>{entries}'
            '</ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>'
            '</ssd:ParameterBinding></ssd:ParameterBindings>')


@pytest.fixture(scope="module")
def loop(tmp_path_factory, test_fmus):
    folder = tmp_path_factory.mktemp("exit_order")
    (folder / "resources").mkdir()
    build_slave(SOURCES / "mix.py", folder / "resources" / "mix.fmu")
    (folder / "resources" / "settle.fmu").write_bytes(test_fmus["settle"].read_bytes())
    mix = (f'<ssd:Component name="mix" source="resources/mix.fmu"><ssd:Connectors>'
           f'{connector("u", "input")}{connector("v", "input")}{connector("y", "output")}'
           f'</ssd:Connectors>{values("mix_values", {"a": A, "b": B, "c": C_MIX})}'
           '</ssd:Component>')
    settle = (f'<ssd:Component name="settle" source="resources/settle.fmu"><ssd:Connectors>'
              f'{connector("u", "input")}{connector("y", "output")}'
              f'{connector("clock", "output")}</ssd:Connectors>'
              f'{values("settle_values", {"c": C_SETTLE, "T": 0.5})}</ssd:Component>')
    links = "".join(f'<ssd:Connection startElement="{a}" startConnector="{x}" '
                    f'endElement="{b}" endConnector="{y}"/>'
                    for a, x, b, y in [("settle", "y", "mix", "u"), ("settle", "y", "mix", "v"),
                                       ("mix", "y", "settle", "u")])
    ssd = folder / "SystemStructure.ssd"
    ssd.write_text(f'''<?xml version="1.0" encoding="UTF-8"?>
<ssd:SystemStructureDescription {_NS} version="1.0" name="exit_order">
  <ssd:System name="exit_order">
    <ssd:Elements>{mix}{settle}</ssd:Elements>
    <ssd:Connections>{links}</ssd:Connections>
  </ssd:System>
  {default_experiment(0.3, 0.1)}
</ssd:SystemStructureDescription>
''')
    return load_system(ssd)


def test_the_exit_order_differs_from_the_stepping_and_the_listed_order(loop):
    assert loop.component_names() == ["mix", "settle"]
    assert gauss_seidel_order(loop) == ["mix", "settle"]
    assert exit_order_for(loop) == ["settle", "mix"]


def test_the_master_leaves_initialisation_in_the_exit_order(loop):
    rec = simulate(loop, Settings(algorithm="gauss-seidel"))
    # in initialisation mode mix.y = c and settle.y = u + c settle at c_mix + c_settle;
    # settle leaves first, with mix.y = c_mix read there, then mix from settle's output
    settle = C_MIX + C_SETTLE
    mix = (A + B) * settle + C_MIX
    assert rec.column("settle.y")[0] == settle
    assert rec.column("mix.y")[0] == mix
    # (in the stepping order, settle would start from mix's output after its exit)
    assert mix + C_SETTLE != settle
