"""What a run records, and what it reads to record it: --record, --interval, the lean
step (connected outputs every step, recorded ones at recorded points), and the time
points computed all at once."""
import random
from fractions import Fraction

import numpy as np
import pytest

from ssp import Settings, Simulation, load_system, simulate
from ssp.cli import main
from ssp.cosim.settings import recorded_steps
from ssp.cosim.timeline import communication_points
from ssp.errors import UserError

pytestmark = pytest.mark.integration
STOP = 6.0  # 100 steps of 0.06 s


@pytest.fixture(scope="module")
def riser(riser_folder):
    return load_system(riser_folder("riser_recording"))


@pytest.fixture(scope="module")
def full(riser):
    return simulate(riser, Settings(stop=STOP))


def test_an_interval_keeps_every_mth_row_and_the_last(riser, full):
    rec = simulate(riser, Settings(stop=STOP + 0.06, interval=0.48))  # 101 steps, m = 8
    reference = simulate(riser, Settings(stop=STOP + 0.06))
    rows = list(range(0, 101, 8)) + [101]
    np.testing.assert_array_equal(rec.time, reference.time[rows])
    assert rec.names == reference.names
    np.testing.assert_array_equal(rec.table(), reference.table()[rows])


def test_record_keeps_the_matching_columns_with_the_same_values(riser, full):
    rec = simulate(riser, Settings(stop=STOP, record=("plant.tip_d", "controller.q_hat_*",
                                                      "actuator.command_?")))
    # in the order of a full run: per component in .ssd order, inputs then outputs
    assert rec.names == [n for n in full.names if n == "plant.tip_d"
                         or n.startswith(("controller.q_hat_", "actuator.command_"))]
    assert len(rec.names) == 7
    for name in rec.names:
        np.testing.assert_array_equal(rec.column(name), full.column(name))


class _CountedReads:
    """A stand-in for the plant's library that notes how many values each
    fmi2GetReal of the step loop asks for."""

    def __init__(self, dll):
        self._dll, self.counts = dll, []

    def __getattr__(self, name):
        real = getattr(self._dll, name)
        if name != "fmi2GetReal":
            return real

        def get_real(component, vr, nvr, value):
            self.counts.append(nvr)
            return real(component, vr, nvr, value)
        return get_real


@pytest.mark.parametrize("record, at_records", [((), 49), (("plant.tip_d", "plant.energy"), 13)])
def test_between_recorded_points_only_connected_outputs_are_read(riser, record, at_records):
    with Simulation(riser, Settings(stop=STOP, interval=0.6, record=record)) as sim:
        sim.initialize()
        plant = sim.units["plant"]
        plant.slave.dll = counted = _CountedReads(plant.slave.dll)
        sim.run()
    # 100 steps: the points 10, 20, ..., 100 are recorded
    assert len(counted.counts) == 100
    assert counted.counts.count(at_records) == 10
    assert counted.counts.count(12) == 90  # the twelve tip signals the controller reads


def test_bad_interval_and_record_are_one_line(capsys, riser, tmp_path):
    ssd = riser.origin
    for argv, needle in [(["--interval", "0.05"], "not a whole multiple"),
                         (["--interval", "-1"], "positive"),
                         (["--record", "plant.nothing*"], "no output or connected input")]:
        assert main(["run", ssd, "--stop", "1.2", "--no-build", "--out",
                     str(tmp_path / "r.csv"), *argv]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and needle in err[0], err
    assert not (tmp_path / "r.csv").exists()


def test_recorded_steps_end_with_the_last_point():
    assert recorded_steps(Settings(), 0.1, 5).tolist() == [0, 1, 2, 3, 4, 5]
    assert recorded_steps(Settings(interval=0.3), 0.1, 7).tolist() == [0, 3, 6, 7]
    assert recorded_steps(Settings(interval=0.3), 0.1, 6).tolist() == [0, 3, 6]
    with pytest.raises(UserError, match="whole multiple"):
        recorded_steps(Settings(interval=0.25), 0.1, 6)


def test_time_points_at_once_equal_the_exact_rational_ones():
    rng = random.Random(7)
    cases = [(0.0, 0.06, 3333), (0.0, 0.1, 3000), (-2.5, 0.003, 5000), (1e6, 0.02, 1000),
             (0.1, 1e-7, 10000), (123.456, 0.7, 2000), (1e15, 0.1, 50)]
    cases += [(round(rng.uniform(-100, 100), rng.randint(0, 6)),
               round(rng.uniform(1e-4, 2), rng.randint(1, 8)) or 0.5, rng.randint(1, 3000))
              for _ in range(100)]
    for t0, h, n in cases:
        f0, fh = Fraction(repr(t0)), Fraction(repr(h))
        exact = np.array([float(f0 + k * fh) for k in range(n + 1)])
        np.testing.assert_array_equal(communication_points(t0, h, n), exact,
                                      err_msg=f"t0={t0}, h={h}, n={n}")
    assert communication_points(0.0, 0.1, 3)[3] == 0.3  # 3 * 0.1 is 0.30000000000000004
