"""The plant's parameters: each physical one has a valid range, and a value outside it,
a subnormal number or a combination whose internal step would not let a run end is
refused at initialisation with one line naming the parameter and the value."""
import pytest

from plant import ParameterError, RiserModel, RiserParameters
from plant.parameters import MIN_INTERNAL_STEP, RANGES
from ssp.cli import main

pytestmark = pytest.mark.integration


OUT_OF_RANGE = [
    ("EI", 1e308), ("EI", 1e20), ("EA", 1e300), ("T", 1e300), ("L", 1e-300), ("L", 1e6),
    ("rho", 1e-5), ("rho", 1e7), ("m", 0.5), ("m", 1e13), ("water_density", 1e6),
    ("outer_diameter", 1e4),
]
SUBNORMAL = [("m", 1e-320), ("rho", 1e-320), ("EI", 5e-324), ("water_density", 1e-310),
             ("current_speed_surface", -1e-320), ("initial_tip_offset", 4e-320)]


@pytest.mark.parametrize("name, value", OUT_OF_RANGE + SUBNORMAL)
def test_a_value_outside_its_range_is_named(name, value):
    with pytest.raises(ParameterError) as info:
        RiserParameters(**{name: value}).validate()
    assert info.value.name == name
    assert str(info.value).startswith(f"parameter '{name}' = {value!r}: ")
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("name", sorted(RANGES))
def test_the_ends_of_each_range_are_valid(name):
    low, high, _ = RANGES[name]
    for value in (low or 1e-300, high):  # low 0: positive, down to tiny normal numbers
        RiserModel(RiserParameters(**{name: value}))


@pytest.mark.parametrize("kwargs, name", [
    (dict(EI=1e13, n_segments=10_000), "EI"),
    (dict(T=1e12, rho=1e-3, n_segments=10_000), "T"),
    (dict(EA=1e13, rho=1e-3, L=1.0, n_segments=1000), "EA"),
    (dict(integrator=1, implicit_step=1e-9), "implicit_step"),
])
def test_an_internal_step_that_would_not_end_names_its_parameter(kwargs, name):
    params = RiserParameters(**kwargs)
    params.validate()  # every value on its own is in range
    with pytest.raises(ParameterError, match=rf"^parameter '{name}' = .*below the "
                                             rf"plant's least, {MIN_INTERNAL_STEP:g} s$"):
        RiserModel(params)


def test_the_paper_values_are_inside_every_range():
    paper = RiserParameters()
    for name, (low, high, _) in RANGES.items():
        assert low < getattr(paper, name) < high


@pytest.fixture(scope="module")
def riser(riser_folder):
    return riser_folder("riser_params")


@pytest.mark.parametrize("param, detail", [
    ("plant.EI=1e308", "parameter 'EI' = 1e+308: must be positive and at most 1e+13 N.m2"),
    ("plant.m=1e-320", "parameter 'm' = 1e-320: is a subnormal number"),
    ("plant.EI=1e13", None),  # in range; valid with the paper's grid
])
def test_the_fmu_names_the_parameter_at_initialisation(capsys, tmp_path, riser, param,
                                                       detail):
    out = tmp_path / "r.csv"
    code = main(["run", str(riser), "--stop", "0.12", "--param", param, "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    if detail is None:
        assert code == 0, err
        return
    assert code == 2
    assert len(err) == 1 and err[0].startswith(
        "riser-cosim: error: component 'plant' (riser_plant.fmu) rejected its parameters "
        f"in exitInitializationMode: {detail}"), err
    assert not out.exists()
