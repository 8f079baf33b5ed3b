"""A value an input cannot take at initialisation is bad input like every other
initialisation failure: an Int64 output out of an Integer input's range, or an integer
without a mapping entry, stops the run before the first step with exit status 2."""
import pytest

from ssp.cli import main
from ssp.cosim import Settings, Simulation
from ssp.description import Override, load_system
from ssp.errors import InitializationError
from typed_systems import write_system

pytestmark = pytest.mark.integration

INT_MAP = ('<ssc:IntegerMappingTransformation><ssc:MapEntry source="2" target="7"/>'
           '</ssc:IntegerMappingTransformation>')


@pytest.fixture
def wide(typed_fmus, tmp_path):
    """typed3's Int64 output c64 (2 * i64) into typed's Integer (Int32) input ii."""
    return write_system(tmp_path / "wide", typed_fmus, {"a": "typed3", "b": "typed"},
                        [("a", "c64", "b", "ii")])


def test_an_int64_out_of_an_integer_inputs_range_is_an_initialisation_error(wide):
    settings = Settings(params=[Override("a", "i64", str(2**31))])
    with pytest.raises(InitializationError) as info:
        with Simulation(load_system(wide), settings) as sim:
            sim.run()
    assert str(info.value) == ("connection a.c64 -> b.ii: the value 4294967296 is outside "
                               "the range of the input's type Integer at t = initialisation")
    assert (info.value.component, info.value.last_good_time) == ("b", None)


def test_the_command_line_exits_2_for_it(wide, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status = main(["run", str(wide), "--out", "out.csv", "--param", f"a.i64={2**31}"])
    err = capsys.readouterr().err.strip().splitlines()
    assert status == 2 and len(err) == 1, err
    assert "is outside the range of the input's type Integer at t = initialisation" in err[0]


def test_an_unmapped_integer_at_initialisation_is_one_too(typed_fmus, tmp_path):
    ssd = write_system(tmp_path / "map", typed_fmus, {"a": "typed", "b": "typed"},
                       [("a", "io", "b", "ii", INT_MAP)])
    settings = Settings(params=[Override("a", "n", "3")])
    with pytest.raises(InitializationError, match="no mapping entry for source value 3 at "
                                                  "t = initialisation"):
        with Simulation(load_system(ssd), settings) as sim:
            sim.run()
