"""The typed exchange: FMI 1.0, 2.0 and 3.0 components, every connectable type, arrays,
unit conversion and the transformations, each against a reference loop written here
on fmpy's slave classes (FMI 3.0, units and mappings: libcosim has none of them)."""
import logging

import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMU1Slave
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from ssp.cosim import Settings, Simulation
from ssp.cosim.timeline import communication_points
from ssp.description import load_system
from ssp.errors import SimulationError, UserError
from typed_systems import enumerations_xml, write_system

pytestmark = pytest.mark.integration

LINEAR = '<ssc:LinearTransformation factor="2" offset="1"/>'
FLIP = ('<ssc:BooleanMappingTransformation><ssc:MapEntry source="true" target="false"/>'
        '<ssc:MapEntry source="false" target="true"/></ssc:BooleanMappingTransformation>')
GETTER = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "String": "String",
          "Float64": "Float64", "Int32": "Int32", "Int64": "Int64", "UInt64": "UInt64",
          "Enumeration": "Int64"}


class Reference:
    """A Jacobi loop over fmpy's FMU1Slave/FMU2Slave/FMU3Slave, with each connection's
    function given by hand: the master's algorithm written out plainly."""

    def __init__(self, fmus: dict, tmp_path):
        self.slaves, self.vars, self.version = {}, {}, {}
        for name, path in fmus.items():
            md = read_model_description(str(path), validate=False)
            cls = {"1.0": FMU1Slave, "2.0": FMU2Slave, "3.0": FMU3Slave}[md.fmiVersion]
            slave = cls(guid=md.guid, unzipDirectory=extract(str(path),
                                                             unzipdir=tmp_path / f"ref_{name}"),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
            slave.instantiate()
            self.slaves[name], self.version[name] = slave, md.fmiVersion
            self.vars[name] = {v.name: v for v in md.modelVariables}

    def get(self, comp, name):
        var, slave = self.vars[comp][name.split("[")[0]], self.slaves[comp]
        kind = GETTER[var.type] if self.version[comp] == "3.0" else (
            "Integer" if var.type == "Enumeration" else var.type)
        if self.version[comp] == "3.0" and var.shape:
            values = getattr(slave, "get" + kind)([var.valueReference], int(np.prod(var.shape)))
            if "[" in name:
                return values[int(name.split("[")[1][:-1]) - 1]
            return values
        value = getattr(slave, "get" + kind)([var.valueReference])[0]
        if var.type == "Boolean":
            return bool(value)
        return value.decode() if isinstance(value, bytes) else value

    def set(self, comp, name, value):
        var, slave = self.vars[comp][name.split("[")[0]], self.slaves[comp]
        kind = GETTER[var.type] if self.version[comp] == "3.0" else (
            "Integer" if var.type == "Enumeration" else var.type)
        values = value if isinstance(value, list) else [value]
        getattr(slave, "set" + kind)([var.valueReference], values)

    def run(self, connections, steps, h, record, params=()):
        """connections: (a, out, b, in, f); an element input 'x[i]' of an array of 3 is
        gathered into one set. Returns {name: [values per row]} for ``record``."""
        for name, slave in self.slaves.items():
            if self.version[name] == "2.0":
                slave.setupExperiment(startTime=0.0)
                slave.enterInitializationMode()
            elif self.version[name] == "3.0":
                slave.enterInitializationMode(startTime=0.0)
        for comp, name, value in params:
            self.set(comp, name, value)
        held = {}

        def exchange(sources, targets):
            values = {(b, i): f(self.get(a, o)) for a, o, b, i, f in connections
                      if a in sources}
            held.update(values)
            arrays = {}
            for (b, i), v in held.items():
                if b not in targets:
                    continue
                if "[" in i:
                    base, k = i.split("[")[0], int(i.split("[")[1][:-1]) - 1
                    arrays.setdefault((b, base), self.get(b, base))[k] = v
                else:
                    self.set(b, i, v)
            for (b, base), v in arrays.items():
                self.set(b, base, v)
        for _ in self.slaves:  # FMI 1.0 read before fmiInitializeSlave, as libcosim does
            exchange(list(self.slaves), list(self.slaves))
        for name, slave in self.slaves.items():
            if self.version[name] == "1.0":
                slave.initialize(tStart=0.0)
            else:
                slave.exitInitializationMode()
        rows = {r: [] for r in record}
        inputs = {(b, i): f for a, o, b, i, f in connections}

        def sample():
            for r in record:
                comp, name = r.split(".", 1)
                if (comp, name) in inputs:  # an input: the converted source value
                    a, o, _, _, f = next(c for c in connections if (c[2], c[3]) == (comp, name))
                    rows[r].append(f(self.get(a, o)))
                else:
                    rows[r].append(self.get(comp, name))
        sample()
        times = communication_points(0.0, h, steps).tolist()  # the master's time points
        for k in range(steps):
            exchange(list(self.slaves), list(self.slaves))
            for slave in self.slaves.values():
                slave.doStep(times[k], times[k + 1] - times[k])
            sample()
        self.close()
        return rows

    def close(self):
        """Terminate and free every instance, keeping the libraries loaded (pythonfmu
        binaries cannot be unloaded cleanly)."""
        free = {"1.0": "fmi1FreeSlaveInstance", "2.0": "fmi2FreeInstance",
                "3.0": "fmi3FreeInstance"}
        for name, slave in self.slaves.items():
            slave.terminate()
            getattr(slave, free[self.version[name]])(slave.component)
        self.slaves = {}


def _ours(ssd, algorithm="jacobi", strings=()):
    with Simulation(load_system(ssd), Settings(algorithm=algorithm)) as sim:
        rec = sim.run()
        final = {s: sim.read(*s.split(".", 1)) for s in strings}
    return rec, final


def _same(x):
    return x


MIXED = [  # (a, out, b, in, inner XML, reference function)
    ("t3", "speed", "t3", "vin", "", lambda v: v / 3.6),  # km/h -> m/s (FMU units)
    ("t3", "c32", "id", "integerIn", "", _same),          # Int32 -> FMI 1.0 Integer
    ("id", "integerOut", "t2", "ii", "", _same),          # FMI 1.0 -> FMI 2.0 Integer
    ("t2", "io", "t3", "i32", "", _same),
    ("t2", "io", "t3", "i64", "", _same),                 # Integer -> Int64
    ("t3", "cu64", "t3", "u64", "", _same),               # UInt64
    ("t3", "flag", "id", "booleanIn", "", _same),
    ("id", "booleanOut", "t2", "bi", FLIP, lambda b: not b),
    ("t2", "bo", "t3", "b", "", _same),
    ("t3", "text", "id", "stringIn", "", _same),
    ("id", "stringOut", "t2", "si", "", _same),
    ("t2", "so", "t3", "s", "", _same),
    ("t2", "ro", "id", "realIn", LINEAR, lambda v: 2 * v + 1),
    ("id", "realOut", "t2", "ri", "", _same),
    ("t3", "vout[1]", "t3", "vin_arr[2]", "", _same),     # array elements
    ("t2", "ro", "t3", "vin_arr[1]", "", _same),
]


def test_fmi1_fmi2_fmi3_every_type_against_reference_loop(typed_fmus, tmp_path):
    comps = {"t3": "typed3", "id": "identity", "t2": "typed"}
    ssd = write_system(tmp_path / "sys", typed_fmus, comps, [c[:5] for c in MIXED], stop=1.0)
    strings = ("t3.text", "t2.so", "id.stringOut")
    rec, final = _ours(ssd, strings=strings)
    record = [n for n in rec.names]
    assert {"t3.vin", "t3.i64", "t3.u64", "t3.vin_arr[2]", "id.realIn", "t2.bi"} <= set(record)
    ref = Reference({n: typed_fmus[f] for n, f in comps.items()}, tmp_path)
    rows = ref.run([(a, o, b, i, f) for a, o, b, i, _, f in MIXED], rec.rows - 1, 0.1,
                   record + list(strings))
    for name in record:
        np.testing.assert_allclose(rec.column(name), np.array(rows[name], dtype=float),
                                   rtol=0, atol=1e-12, err_msg=name)
    for name in strings:
        assert final[name] == rows[name][-1]
    # each hop t3 -> id -> t2 -> t3 appended its mark, round after round
    text = final["t3.text"]
    assert text == "+3" * (len(text) // 2) and len(text) >= 6
    # the conversion is there: vin (m/s) is speed (km/h) / 3.6, row by row
    np.testing.assert_allclose(rec.column("t3.vin"), rec.column("t3.speed") / 3.6, rtol=1e-15)
    # and the transformations: realIn = 2 ro + 1, bi = not booleanOut
    np.testing.assert_array_equal(rec.column("id.realIn"), 2 * rec.column("t2.ro") + 1)
    np.testing.assert_array_equal(rec.column("t2.bi"), 1 - rec.column("id.booleanOut"))


def test_whole_array_connection(typed_fmus, tmp_path):
    conns = [("a", "vout", "b", "vin_arr"), ("b", "vout", "a", "vin_arr")]
    ssd = write_system(tmp_path / "arr", typed_fmus, {"a": "typed3", "b": "typed3"}, conns,
                       stop=0.5)
    rec, final = _ours(ssd, strings=("b.vout",))
    t = rec.time
    for k in range(1, rec.rows):  # vout(t_k) = vin_arr(t_{k-1}) * [1, 2, 3] + t_k
        for j in (1, 2, 3):
            expected = rec.column(f"a.vout[{j}]")[k - 1] * j + t[k]
            assert rec.column(f"b.vout[{j}]")[k] == pytest.approx(expected, abs=1e-12)
            assert rec.column(f"a.vin_arr[{j}]")[k] == rec.column(f"b.vout[{j}]")[k]
    assert final["b.vout"] == [rec.column(f"b.vout[{j}]")[-1] for j in (1, 2, 3)]
    assert rec.column("b.vout[3]")[-1] > 1.0  # the loop carried values


def test_array_shapes_must_agree(typed_fmus, tmp_path):
    ssd = write_system(tmp_path / "bad", typed_fmus, {"a": "typed3", "b": "typed"},
                       [("a", "vout", "b", "ri")])
    with pytest.raises(UserError, match=r"shapes differ \(\[3\] and scalar\)"):
        Simulation(load_system(ssd))


SSD_UNITS = ('<ssd:Units><ssc:Unit name="km/h"><ssc:BaseUnit m="1" s="-1" '
             'factor="0.2777777777777778"/></ssc:Unit><ssc:Unit name="m/s">'
             '<ssc:BaseUnit m="1" s="-1"/></ssc:Unit><ssc:Unit name="degC"><ssc:BaseUnit K="1" '
             'offset="273.15"/></ssc:Unit><ssc:Unit name="degF"><ssc:BaseUnit K="1" '
             'factor="0.5555555555555556" offset="255.3722222222222"/></ssc:Unit>'
             '</ssd:Units>')


@pytest.mark.parametrize("source, target, convert", [
    ("km/h", "m/s", lambda v: v * 0.2777777777777778),
    ("degC", "degF", lambda v: (v + 273.15 - 255.3722222222222) / 0.5555555555555556),
])
def test_ssc_unit_conversion(typed_fmus, tmp_path, source, target, convert):
    conns = [("a", "ro", "b", "ri"), ("b", "ro", "a", "ri")]
    ssd = write_system(tmp_path / "u", typed_fmus, {"a": "typed", "b": "typed"}, conns,
                       units=SSD_UNITS, connector_units={("a", "ro"): source,
                                                         ("b", "ri"): target})
    rec, _ = _ours(ssd)
    ref = Reference({"a": typed_fmus["typed"], "b": typed_fmus["typed"]}, tmp_path)
    rows = ref.run([("a", "ro", "b", "ri", convert), ("b", "ro", "a", "ri", _same)],
                   rec.rows - 1, 0.1, ["a.ro", "b.ri", "b.ro"])
    for name in ("a.ro", "b.ri", "b.ro"):
        np.testing.assert_allclose(rec.column(name), rows[name], rtol=1e-14, atol=1e-14)
    assert rec.column("b.ri")[-1] != rec.column("a.ro")[-1]


def test_suppress_unit_conversion(typed_fmus, tmp_path):
    ssd = write_system(tmp_path / "s", typed_fmus, {"a": "typed", "b": "typed"},
                       [("a", "ro", "b", "ri")], units=SSD_UNITS,
                       connector_units={("a", "ro"): "km/h", ("b", "ri"): "m/s"})
    ssd.write_text(ssd.read_text().replace('endConnector="ri"',
                                           'endConnector="ri" suppressUnitConversion="true"'))
    rec, _ = _ours(ssd)
    np.testing.assert_array_equal(rec.column("b.ri"), rec.column("a.ro"))


def test_units_not_convertible(typed_fmus, tmp_path):
    ssd = write_system(tmp_path / "n", typed_fmus, {"a": "typed", "b": "typed"},
                       [("a", "ro", "b", "ri")], units=SSD_UNITS,
                       connector_units={("a", "ro"): "km/h", ("b", "ri"): "degC"})
    with pytest.raises(UserError, match=r"unit 'km/h' \(m s\^-1\) cannot be converted to "
                                        r"'degC' \(K\)"):
        Simulation(load_system(ssd))


def test_incompatible_types_name_the_connectors(typed_fmus, tmp_path):
    ssd = write_system(tmp_path / "t", typed_fmus, {"a": "typed", "b": "typed"},
                       [("a", "ro", "b", "ri")])
    ssd.write_text(ssd.read_text().replace('endConnector="ri"', 'endConnector="ii"'))
    text = ssd.read_text().replace('<ssd:Connector name="ri" kind="input"><ssc:Real/>',
                                   '<ssd:Connector name="ii" kind="input"><ssc:Integer/>')
    ssd.write_text(text)
    with pytest.raises(UserError, match=r"the output 'a.ro' is Real, the input 'b.ii' is "
                                        r"Integer: incompatible types"):
        Simulation(load_system(ssd))


INT_MAP = ('<ssc:IntegerMappingTransformation><ssc:MapEntry source="1" target="5"/>'
           '<ssc:MapEntry source="2" target="7"/></ssc:IntegerMappingTransformation>')
MODE_TO_GEAR = ('<ssc:EnumerationMappingTransformation>'
                '<ssc:MapEntry source="off" target="reverse"/>'
                '<ssc:MapEntry source="slow" target="park"/>'
                '<ssc:MapEntry source="fast" target="drive"/>'
                '</ssc:EnumerationMappingTransformation>')
MODE_BY_VALUE = ('<ssc:IntegerMappingTransformation><ssc:MapEntry source="10" target="1"/>'
                 '<ssc:MapEntry source="20" target="2"/><ssc:MapEntry source="30" target="0"/>'
                 '</ssc:IntegerMappingTransformation>')


def _n_binding(n):
    return ('<ssd:ParameterBinding><ssd:ParameterValues><ssv:ParameterSet version="1.0" '
            f'name="p"><ssv:Parameters><ssv:Parameter name="n"><ssv:Integer value="{n}"/>'
            '</ssv:Parameter></ssv:Parameters></ssv:ParameterSet></ssd:ParameterValues>'
            '</ssd:ParameterBinding>')


def test_integer_mapping(typed_fmus, tmp_path):
    ssd = write_system(tmp_path / "i", typed_fmus, {"a": "typed", "b": "typed"},
                       [("a", "io", "b", "ii", INT_MAP)], bindings={"a": _n_binding(2)})
    rec, _ = _ours(ssd)
    assert set(rec.column("a.io")) == {2.0}
    np.testing.assert_array_equal(rec.column("b.ii"), 7.0)
    np.testing.assert_array_equal(rec.column("b.io")[1:], 8.0)  # 7 + n (1)


def test_integer_mapping_without_entry_stops_the_run(typed_fmus, tmp_path):
    ssd = write_system(tmp_path / "i3", typed_fmus, {"a": "typed", "b": "typed"},
                       [("a", "io", "b", "ii", INT_MAP)], bindings={"a": _n_binding(3)})
    with pytest.raises(SimulationError) as info:  # a's first output, at initialisation
        _ours(ssd)
    assert str(info.value) == ("connection a.io -> b.ii: no mapping entry for source value 3 "
                               "at t = initialisation")
    assert (info.value.component, info.value.time, info.value.last_good_time) == \
        ("b", 0.0, None)


@pytest.mark.parametrize("inner, table", [(MODE_TO_GEAR, {10: 2, 20: 0, 30: 1}),
                                          (MODE_BY_VALUE, {10: 1, 20: 2, 30: 0})])
def test_enumeration_mappings(typed_fmus, tmp_path, inner, table):
    ssd = write_system(tmp_path / "e", typed_fmus, {"a": "typed3", "b": "typed3"},
                       [("a", "mode", "b", "gear_in", inner)], stop=0.6,
                       enumerations=enumerations_xml(typed_fmus["typed3"]))
    rec, _ = _ours(ssd)
    ref = Reference({"a": typed_fmus["typed3"], "b": typed_fmus["typed3"]}, tmp_path)
    rows = ref.run([("a", "mode", "b", "gear_in", table.get)], rec.rows - 1, 0.1,
                   ["a.mode", "b.gear_in", "b.gear"])
    assert set(rows["a.mode"]) == {10, 20, 30}
    for name in ("a.mode", "b.gear_in", "b.gear"):
        np.testing.assert_array_equal(rec.column(name), rows[name], err_msg=name)


@pytest.mark.parametrize("inner, message", [
    (FLIP.replace('<ssc:MapEntry source="false" target="true"/>', ""),
     "BooleanMappingTransformation has no entry for source value false"),
    (LINEAR, "LinearTransformation is not valid between boolean and boolean connectors"),
])
def test_boolean_mapping_checked_at_load(typed_fmus, tmp_path, inner, message):
    ssd = write_system(tmp_path / "b", typed_fmus, {"a": "typed", "b": "typed"},
                       [("a", "bo", "b", "bi", inner)])
    with pytest.raises(UserError, match=message):
        Simulation(load_system(ssd))


@pytest.mark.parametrize("drop, message", [
    ('<ssc:MapEntry source="fast" target="drive"/>',
     "EnumerationMappingTransformation has no entry for source item 'fast'"),
    ('target="drive"', None),
])
def test_enumeration_mapping_checked_at_load(typed_fmus, tmp_path, drop, message):
    inner = MODE_TO_GEAR.replace(drop, "" if message else 'target="fifth"')
    ssd = write_system(tmp_path / "em", typed_fmus, {"a": "typed3", "b": "typed3"},
                       [("a", "mode", "b", "gear_in", inner)],
                       enumerations=enumerations_xml(typed_fmus["typed3"]))
    expected = message or "target 'fifth' is not an item of the target enumeration"
    with pytest.raises(UserError, match=expected):
        Simulation(load_system(ssd))


@pytest.mark.parametrize("declared", [True, False])  # in ssd:Enumerations, or the FMU's
@pytest.mark.parametrize("source", ["mode", "gear"])
def test_an_enumeration_connects_without_mapping_only_to_the_same_one(typed_fmus, tmp_path,
                                                                      source, declared):
    enumerations = enumerations_xml(typed_fmus["typed3"]) if declared else ""
    ssd = write_system(tmp_path / source, typed_fmus, {"a": "typed3", "b": "typed3"},
                       [("a", source, "b", "gear_in"), ("b", "gear", "a", "gear_in")],
                       stop=0.6, enumerations=enumerations)
    if source == "mode":  # Mode (10, 20, 30) into Gear (0, 1, 2)
        with pytest.raises(UserError, match=r"connection a.mode -> b.gear_in: the "
                                            r"enumerations of the two connectors differ"):
            Simulation(load_system(ssd))
        return
    rec, _ = _ours(ssd)  # a row holds the outputs at t and the inputs they were set to
    np.testing.assert_array_equal(rec.column("b.gear_in"), rec.column("a.gear"))
    np.testing.assert_array_equal(rec.column("a.gear_in"), rec.column("b.gear"))
    assert set(rec.column("a.gear")) == {0, 1, 2}  # the gears go round


def test_connectors_declared_with_one_ssd_enumeration_connect_without_mapping(typed_fmus,
                                                                              tmp_path):
    # the .ssd declares both ends as its own enumeration "Gear": the declaration, not the
    # FMU's own type of 'mode', says what the connector carries (SSP 1.0, ssc:Enumeration)
    ssd = write_system(tmp_path / "g", typed_fmus, {"a": "typed3", "b": "typed3"},
                       [("a", "mode", "b", "gear_in")], stop=0.3,
                       enumerations=enumerations_xml(typed_fmus["typed3"]))
    ssd.write_text(ssd.read_text().replace('<ssc:Enumeration name="Mode"/>',
                                           '<ssc:Enumeration name="Gear"/>'))
    with Simulation(load_system(ssd)) as sim:
        assert sim.run().rows == 4


def test_integer_mapping_of_an_enumeration_checked_at_load(typed_fmus, tmp_path):
    inner = MODE_BY_VALUE.replace('<ssc:MapEntry source="20" target="2"/>', "")
    ssd = write_system(tmp_path / "im", typed_fmus, {"a": "typed3", "b": "typed3"},
                       [("a", "mode", "b", "gear_in", inner)],
                       enumerations=enumerations_xml(typed_fmus["typed3"]))
    with pytest.raises(UserError, match=r"IntegerMappingTransformation has no entry for "
                                        r"source value 20 \('slow'\)"):
        Simulation(load_system(ssd))


def test_typed_path_equals_real_path_on_a_real_system(test_fmus, typed_fmus, tmp_path):
    """The loop of Real FMI 2.0 FMUs, once on the ctypes path and once through the
    typed exchange (forced by an identity transformation): the same numbers."""
    from systems import write_loop_ssd
    plain = write_loop_ssd(tmp_path / "plain", test_fmus)
    typed = write_loop_ssd(tmp_path / "typed", test_fmus)
    typed.write_text(typed.read_text().replace(
        'endElement="gain" endConnector="u"/>',
        'endElement="gain" endConnector="u"><ssc:LinearTransformation/></ssd:Connection>'))
    for algorithm in ("jacobi", "gauss-seidel"):
        a, _ = _ours(plain, algorithm)
        b, _ = _ours(typed, algorithm)
        assert a.names == b.names
        np.testing.assert_array_equal(a.table(), b.table())


def _typed_pair(typed_fmus, tmp_path):
    conns = [("a", "io", "b", "ii"), ("b", "io", "a", "ii")]
    return load_system(write_system(tmp_path / "pair", typed_fmus,
                                    {"a": "typed", "b": "typed"}, conns, stop=0.5))


def _failing(message):
    def call(*args, **kwargs):
        raise RuntimeError(message)
    return call


@pytest.mark.parametrize("call, function, where", [
    ("set", "setInputs", "setting its inputs before the step"), ("do_step", "doStep", "the step"),
    ("get", "getOutputs", "getting its outputs after the step")])
@pytest.mark.parametrize("status, name", [(3, "fmi2Error"), (4, "fmi2Fatal"), (7, "status 7")])
def test_a_failed_typed_call_in_the_step_loop_names_the_call_and_its_status(
        typed_fmus, tmp_path, call, function, where, status, name):
    with Simulation(_typed_pair(typed_fmus, tmp_path)) as sim:
        sim.initialize()
        setattr(sim.units["b"].adapter, call, _failing(f"x failed with status {status}"))
        with pytest.raises(SimulationError) as info:
            sim.run()
    error = info.value
    assert (error.component, error.time, error.last_good_time) == ("b", 0.0, 0.0)
    assert str(error) == (f"component 'b' (typed.fmu) failed in {where} from t = 0 s: "
                          f"{function} returned {name}")


def test_an_fmu_that_asks_to_end_ends_the_run_after_that_step(typed_fmus, tmp_path, caplog):
    caplog.set_level(logging.INFO, logger="ssp")
    with Simulation(_typed_pair(typed_fmus, tmp_path)) as sim:
        sim.initialize()
        adapter = sim.units["b"].adapter
        steps = []

        def do_step(t, h):
            steps.append(t)
            return t + h if len(steps) == 3 else None  # fmi3DoStep's terminateSimulation
        adapter.do_step = do_step
        rec = sim.run()
    assert rec.time.tolist() == pytest.approx([0.0, 0.1, 0.2, 0.3])
    assert rec.ended_early == ("b", rec.time[-1])
    assert [r.getMessage() for r in caplog.records] == [
        "component 'b' (typed.fmu) asked to end the simulation in the step from t = 0.2 s "
        "(reached t = 0.3 s); the run ends at t = 0.3 s"]


@pytest.mark.parametrize("call, function, first", [
    ("get", "getOutputs", "0"), ("do_step", "doStep", "0.1"), ("set", "setInputs", "0.1")])
def test_a_typed_warning_is_reported_once_and_the_run_goes_on(typed_fmus, tmp_path, caplog,
                                                              call, function, first):
    caplog.set_level(logging.INFO, logger="ssp")
    with Simulation(_typed_pair(typed_fmus, tmp_path)) as sim:
        sim.initialize()
        adapter = sim.units["b"].adapter
        real, calls = getattr(adapter, call), []

        def warn_from_the_second(*args):
            calls.append(args)
            if len(calls) >= 2:
                raise RuntimeError("x failed with status 1")
            return real(*args)
        setattr(adapter, call, warn_from_the_second)
        rec = sim.run()
    assert rec.rows == 6
    assert [(r.levelname, r.getMessage()) for r in caplog.records] == [
        ("WARNING", f"component 'b' (typed.fmu) returned fmi2Warning from {function} at "
                    f"t = {first} s; further warnings of it are not reported")]


def test_an_fmi1_fmu_unreadable_before_initialisation_gets_its_inputs_at_t0(
        typed_fmus, tmp_path, monkeypatch):
    """FMI 1.0 has no initialisation mode: an FMU may refuse reads before
    fmiInitializeSlave. It then misses the exchange in initialisation mode; under Jacobi
    the master repeats that exchange at t0 for its inputs and reads it again."""
    from ssp.cosim import slaves
    comps = {"t3": "typed3", "id": "identity", "t2": "typed"}
    ssd = write_system(tmp_path / "sys", typed_fmus, comps, [c[:5] for c in MIXED], stop=0.5)
    readable, _ = _ours(ssd)
    get = slaves.Slave.get
    refused = []

    def refusing(self, kind, vrs, n=None):
        if self.version == "1.0" and not self.initialized:
            refused.append(kind)
            raise RuntimeError("fmiGetReal failed with status 3")
        return get(self, kind, vrs, n)
    monkeypatch.setattr(slaves.Slave, "get", refusing)
    late, _ = _ours(ssd)
    assert refused  # the FMI 1.0 FMU did refuse
    assert late.names == readable.names
    # the late exchange set the identity FMU's inputs at t0 and read it again: its
    # outputs at t0 are those inputs
    for kind in ("integer", "real", "boolean"):
        assert late.column(f"id.{kind}Out")[0] == late.column(f"id.{kind}In")[0], kind
    # at t0 (row 0) the FMI 1.0 FMU's inputs are its sources' outputs, as in every row
    for rec in (readable, late):
        np.testing.assert_array_equal(rec.column("id.realIn"), 2 * rec.column("t2.ro") + 1)
        np.testing.assert_array_equal(rec.column("id.integerIn"), rec.column("t3.c32"))
        np.testing.assert_array_equal(rec.column("id.booleanIn"), rec.column("t3.flag"))


def test_an_integer_mapping_without_entry_after_initialisation_names_its_time(typed_fmus,
                                                                              tmp_path):
    """a.io = a.ii + 1 and b.io = b.ii + 1 around the loop: a.io = 1 maps to 5 in
    initialisation, b.io = 6 reaches a, and a.io = 7, which the mapping does not hold,
    is exchanged for the first step, from t = 0 (not "initialisation")."""
    mapping = INT_MAP.replace('source="2" target="7"', 'source="6" target="6"')
    ssd = write_system(tmp_path / "mid", typed_fmus, {"a": "typed", "b": "typed"},
                       [("a", "io", "b", "ii", mapping), ("b", "io", "a", "ii")])
    with pytest.raises(SimulationError) as info:
        _ours(ssd, algorithm="gauss-seidel")
    error = info.value
    assert str(error) == ("connection a.io -> b.ii: no mapping entry for source value 7 "
                          "at t = 0 s")
    assert (error.component, error.time, error.last_good_time) == ("b", 0.0, 0.0)


@pytest.mark.parametrize("i64, value", [(1073741824, 2147483648), (-1073741825, -2147483650)])
def test_a_value_outside_the_inputs_type_stops_the_run(typed_fmus, tmp_path, i64, value):
    """typed3's Int64 output c64 = 2 i64 into an Int32 input."""
    binding = _n_binding(i64).replace('name="n"', 'name="i64"')
    ssd = write_system(tmp_path / "range", typed_fmus, {"a": "typed3", "b": "typed3"},
                       [("a", "c64", "b", "i32")], bindings={"a": binding})
    with pytest.raises(SimulationError) as info:
        _ours(ssd)
    error = info.value
    assert str(error) == (f"connection a.c64 -> b.i32: the value {value} is outside the "
                          "range of the input's type Int32 at t = initialisation")
    assert (error.component, error.time, error.last_good_time) == ("b", 0.0, None)



def test_a_typed_output_that_overflows_is_named_with_its_time(typed_fmus, tmp_path):
    """ro = k ri + t with k = 1e300 around the loop a -> b -> a: inf by the third step."""
    binding = _n_binding(0).replace('name="n"><ssv:Integer value="0"/>',
                                    'name="k"><ssv:Real value="1e300"/>')
    ssd = write_system(tmp_path / "inf", typed_fmus, {"a": "typed", "b": "typed"},
                       [("a", "ro", "b", "ri"), ("b", "ro", "a", "ri")],
                       bindings={"a": binding, "b": binding})
    with Simulation(load_system(ssd), Settings(algorithm="gauss-seidel")) as sim:
        with pytest.raises(SimulationError) as info:
            sim.run()
        rows = sim.result.rows
    error = info.value
    assert str(error) == ("component 'a' (typed.fmu) returned the non-finite output 'ro' = "
                          "inf at t = 0.2 s")
    assert (error.component, error.time, error.last_good_time, rows) == ("a", 0.2, 0.1, 2)
