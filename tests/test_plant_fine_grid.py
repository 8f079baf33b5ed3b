"""The physics checks at the fine grids of the speed goals (500 and 2,000 segments), with
the compiled kernel: the free tip periods against x tan x = rho L / m and the energy
conservation of the free system at the paper's amplitude. Slow: each grid is run for as
long as the check needs and no longer (a period from two swings, the energy over one
transverse period); each test's CPU time on this machine is in its docstring."""
import numpy as np
import pytest

from plant import EXPLICIT, IMEX, RiserModel, RiserParameters
from plant.verification import FREE, analytic_periods, crossing_period, run

pytestmark = pytest.mark.slow

#: 2.2 transverse (2.6 axial) periods: 4 zero crossings of d, 5 of f
PERIOD_RUN = 82.0
#: one transverse period and a bit: kinetic and potential energy trade fully
ENERGY_RUN = 40.0


def compiled(**values) -> RiserModel:
    model = RiserModel(RiserParameters(**values))
    assert model.kernel_in_use == "compiled", model.kernel_note
    return model


@pytest.mark.parametrize("n, integrator", [(500, IMEX), (2000, IMEX), (500, EXPLICIT)],
                         ids=["500-imex", "2000-imex", "500-explicit"])
def test_free_tip_periods_at_fine_grids(n, integrator):
    """Within 0.5 % of the analytic periods, the band of the coarse grids, and no worse
    than at 80 segments (the slack of test_period_error_does_not_grow_with_refinement).
    CPU: 0.1 s (500, IMEX), 0.3 s (2,000, IMEX), 0.5 s (500, explicit)."""
    t_d, t_f = analytic_periods()
    errors = {}
    for segments in (80, n):
        model = compiled(n_segments=segments, integrator=integrator,
                         initial_tip_offset=0.01, **FREE)
        t, tips, _ = run(model, PERIOD_RUN, 0.06)
        measured = np.array([crossing_period(t, tips[:, 0], min_crossings=4),
                             crossing_period(t, tips[:, 2], min_crossings=4)])
        errors[segments] = np.abs(measured - [t_d, t_f]) / [t_d, t_f]
        np.testing.assert_allclose(tips[:, 1], tips[:, 0], atol=1e-12)  # e moves like d
    assert np.all(errors[n] < 5e-3)
    assert np.all(errors[n] <= errors[80] + 1e-5)


@pytest.mark.parametrize("n, integrator", [(500, IMEX), (2000, IMEX), (500, EXPLICIT)],
                         ids=["500-imex", "2000-imex", "500-explicit"])
def test_free_energy_conserved_at_fine_grids(n, integrator):
    """The paper's 4 m offset, no loads: |E - E0| / E0 below 1e-5, as on the coarse grids.
    CPU: 0.1 s (500, IMEX), 1.5 s (2,000, IMEX), 0.2 s (500, explicit)."""
    model = compiled(n_segments=n, integrator=integrator, **FREE)
    _, _, energy = run(model, ENERGY_RUN, 0.06)
    assert np.isfinite(energy).all()
    assert np.abs(energy - energy[0]).max() / energy[0] < 1e-5
