"""experiment_times: the run's times from the DefaultExperiment and the settings, and
each bad time named in its message."""
import pytest

from ssp.cosim.settings import Settings, experiment_times
from ssp.description.model import DefaultExperiment, System
from ssp.errors import SettingsError
from cosim_flags import both_phrasings, python_phrasing


def system(start=0.0, stop=2.0, step=0.1):
    return System("s", (), (), DefaultExperiment(start, stop, step), origin="s.ssd")


def test_the_settings_override_the_default_experiment():
    assert experiment_times(system(), Settings()) == (0.0, 2.0, 0.1, 20)
    assert experiment_times(system(), Settings(start=0.5, stop=1.0, step=0.05)) == \
        (0.5, 1.0, 0.05, 10)
    assert experiment_times(system(stop=2.05), Settings()) == (0.0, 2.05, 0.1, 20)


@pytest.mark.parametrize("sys_kwargs, settings, message", [
    ({"step": None}, Settings(),
     "s.ssd: no step size (no OSP FixedStepAlgorithm or OMSimulator FixedStepMaster "
     "annotation); give --step"),
    ({"stop": None}, Settings(), "s.ssd: no stop time in DefaultExperiment; give --stop"),
    ({}, Settings(start=float("nan")), "start time nan is not a finite number"),
    ({}, Settings(stop=float("inf")), "stop time inf is not a finite number"),
    ({}, Settings(step=float("-inf")), "step time -inf is not a finite number"),
    ({}, Settings(step=0.0), "step 0.0 must be > 0"),
    ({}, Settings(start=3.0), "stop 2.0 must be > start 3.0"),
    ({}, Settings(step=2.5), "step 2.5 is longer than the run from 0.0 to 2.0"),
])
def test_bad_times_are_named(sys_kwargs, settings, message):
    """``message`` as the command line says it; Python names the fields."""
    with pytest.raises(SettingsError) as error:
        experiment_times(system(**sys_kwargs), settings)
    python, cli = both_phrasings(error.value)
    assert (python, cli) == (python_phrasing(message), message)
