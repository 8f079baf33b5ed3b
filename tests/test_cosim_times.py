"""The run's times at their edges: the step limit, a run of exactly one step, recorded
steps with an interval, time points past 2**53, and the --timeout check, each error with
its exact one-line message."""
from fractions import Fraction

import numpy as np
import pytest

from ssp.cosim.settings import MAX_STEPS, Settings, check_isolation, experiment_times, \
    recorded_steps
from ssp.cosim.timeline import communication_points
from ssp.description.model import DefaultExperiment, System
from ssp.errors import SettingsError, UserError
from cosim_flags import both_phrasings, python_phrasing


def system(start=0.0, stop=2.0, step=0.1):
    return System("s", (), (), DefaultExperiment(start, stop, step), origin="s.ssd")


def message(call, *args):
    with pytest.raises(UserError) as info:
        call(*args)
    return str(info.value)


def cli_message(call, *args):
    """The command line's text of the SettingsError that ``call`` raises, checked to
    name the fields as Settings does from Python."""
    with pytest.raises(SettingsError) as info:
        call(*args)
    python, cli = both_phrasings(info.value)
    assert python == python_phrasing(cli) and "--" not in python
    return cli


@pytest.mark.parametrize("start, stop, step, n", [
    (0.0, 0.5, 0.5, 1),      # one step, the whole run
    (0.0, 0.3, 0.1, 3),      # 0.3 / 0.1 = 2.9999999999999996: the last point is 0.3 all the same
    (0.0, float(MAX_STEPS), 1.0, MAX_STEPS),  # exactly at the limit
])
def test_a_run_of_whole_steps_up_to_the_limit_is_accepted(start, stop, step, n):
    assert experiment_times(system(start, stop, step), Settings()) == (start, stop, step, n)


@pytest.mark.parametrize("settings, text", [
    (Settings(stop=MAX_STEPS + 1.0, step=1.0),
     "the run from 0.0 to 10000001.0 s with step 1.0 s would take more than 10000000 "
     "communication steps (the limit)"),
    (Settings(start=-1e308, stop=1e308),  # stop - start overflows to inf
     "the run from -1e+308 to 1e+308 s with step 0.1 s would take more than 10000000 "
     "communication steps (the limit)"),
    (Settings(start=2.0), "stop 2.0 must be > start 2.0"),
])
def test_a_run_too_long_or_of_no_length_is_named(settings, text):
    assert message(experiment_times, system(), settings) == text


@pytest.mark.parametrize("interval, h, n, steps", [
    (0.3, 0.1, 11, [0, 3, 6, 9, 11]),   # the last point is added
    (0.3, 0.1, 9, [0, 3, 6, 9]),
    (0.2, 0.1, 10, [0, 2, 4, 6, 8, 10]),  # the last point is on the grid: not twice
    (0.1, 0.1, 3, [0, 1, 2, 3]),
])
def test_an_interval_records_every_mth_step_and_the_last(interval, h, n, steps):
    recorded = recorded_steps(Settings(interval=interval), h, n)
    assert recorded.tolist() == steps and recorded.dtype.kind == "i"


def test_without_an_interval_every_step_is_recorded():
    assert recorded_steps(Settings(), 0.5, 4).tolist() == [0, 1, 2, 3, 4]


@pytest.mark.parametrize("interval, text", [
    (0.0, "--interval 0.0 must be a positive number of seconds"),
    (-0.2, "--interval -0.2 must be a positive number of seconds"),
    (float("inf"), "--interval inf must be a positive number of seconds"),
    (float("nan"), "--interval nan must be a positive number of seconds"),
    (0.15, "--interval 0.15 is not a whole multiple of the communication step 0.1"),
    (0.05, "--interval 0.05 is not a whole multiple of the communication step 0.1"),
])
def test_a_bad_interval_is_named(interval, text):
    assert cli_message(recorded_steps, Settings(interval=interval), 0.1, 10) == text


@pytest.mark.parametrize("t0, h, n", [
    (0.0, 1e-23, 50),                 # the denominator 10**23 is no exact double
    (900719925474097.8, 0.3, 40),     # t_k * 10 passes 2**53 on the way
    (1e16, 0.5, 4),
    (0.25, 0.5, 4),                   # and below it, with t0 finer than h
])
def test_points_near_two_to_the_53_are_the_exact_ones_rounded_once(t0, h, n):
    f0, fh = Fraction(repr(t0)), Fraction(repr(h))
    expected = [float(f0 + k * fh) for k in range(n + 1)]
    points = communication_points(t0, h, n)
    assert points.dtype == np.float64 and points.tolist() == expected


@pytest.mark.parametrize("settings", [Settings(), Settings(isolate=True),
                                      Settings(isolate=True, timeout=0.5),
                                      Settings(isolate=True, timeout=1e-3)])
def test_an_isolated_run_may_have_a_positive_timeout(settings):
    assert check_isolation(settings) is None


@pytest.mark.parametrize("settings, text", [
    (Settings(timeout=5.0), "--timeout needs --isolate (a call that hangs can only be stopped "
                            "in a worker process)"),
    (Settings(isolate=True, timeout=0.0), "--timeout 0.0 must be a positive number of seconds"),
    (Settings(isolate=True, timeout=-1.0), "--timeout -1.0 must be a positive number of seconds"),
    (Settings(isolate=True, timeout=float("inf")),
     "--timeout inf must be a positive number of seconds"),
    (Settings(isolate=True, timeout=float("nan")),
     "--timeout nan must be a positive number of seconds"),
])
def test_a_bad_timeout_is_named(settings, text):
    assert cli_message(check_isolation, settings) == text
