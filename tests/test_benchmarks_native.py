"""benchmarks.native runs, and its plain C closed loop does the master's work.

The benchmark's ratios mean something only when the plain C program runs the run it is
compared with: its final outputs must equal the master's on the native FMUs. These
tests run the whole benchmark on a short stop time, and show that the check catches a
closed loop that runs another scenario (one gain changed).
"""
from __future__ import annotations

from pathlib import Path

import pytest

import ckernel
from benchmarks import native
from ssp.cosim import Settings, Simulation

pytestmark = [pytest.mark.integration,
              pytest.mark.skipif(ckernel.compiler() is None, reason="no C compiler")]

STOP = 1.2   # 20 steps of 0.06 s


@pytest.fixture(scope="module")
def dest(built_fmus) -> Path:
    """The built-FMUs folder of the session (its native editions are built in it)."""
    return Path(next(iter(built_fmus.values()))).parent


def test_the_benchmark_runs_and_plain_c_agrees_with_the_master(dest, capsys):
    assert native.main(["--repeat", "1", "--stop", str(STOP), "--segments", "20",
                        "--fmus", str(dest)]) == 0
    out = capsys.readouterr().out
    assert "20 steps of 0.06 s" in out
    line = next(t for t in out.splitlines() if t.startswith("plain C and the master"))
    assert float(line.split("difference ")[1].split()[0]) <= native.CLOSED_LOOP_AGREEMENT
    plant = [t.split() for t in out.splitlines() if t.strip().startswith("20 native FMU")]
    assert len(plant) == 1 and float(plant[0][-4]) <= native.PLANT_AGREEMENT


def test_a_closed_loop_running_another_scenario_is_caught(dest, tmp_path):
    system = native.native_system(dest)
    settings = Settings(stop=STOP, progress=False)
    sim = Simulation(system, settings)
    program = native.compile_closed_loop(tmp_path, system, dest)
    text = native.closed_loop_input(sim)
    _, final = native.run_closed_loop(program, text, 1)
    _, _, master = native.run_master(system, settings)
    assert native.disagreement(final, master)[0] <= native.CLOSED_LOOP_AGREEMENT
    changed = text.replace("param controller k_d 16000000.0", "param controller k_d 17000000.0")
    assert changed != text
    _, other = native.run_closed_loop(program, changed, 1)
    diff, where = native.disagreement(other, master)
    assert diff > native.CLOSED_LOOP_AGREEMENT and where
