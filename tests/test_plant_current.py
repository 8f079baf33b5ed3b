"""The ocean current load Phi alone (no Gamma, Theta, control): the static tip offset of
a taut string under the integrated Morison load, for both drag forms."""
import math

import numpy as np
import pytest

from plant import RiserModel, RiserParameters

HEADING = 0.6


def static_state(model: RiserModel, steps: int = 3000, h: float = 0.06) -> None:
    """Kinetic damping from rest at q = 0: velocities set to 0 at every peak of the
    kinetic energy, which converges to the static equilibrium of the model's forces."""
    model.set_state(q=np.zeros(model.q.shape), v=np.zeros(model.q.shape))
    peak = 0.0
    for _ in range(steps):
        model.step([0.0, 0.0, 0.0], h)
        kinetic = model.kinetic_energy()
        if kinetic < peak:
            model.set_state(v=np.zeros(model.q.shape))
            peak = 0.0
        else:
            peak = kinetic
    assert model.kinetic_energy() < 1e-12 * model.potential_energy()


@pytest.mark.parametrize("relative", [0.0, 1.0])
def test_static_tip_offset_under_the_current_alone(relative):
    """Taut string under the distributed load phi(z) = rho_w C_D D U(z)^2 / 2 along the
    heading, U = U_b + (U_s - U_b) z / L, pinned at z = 0, the vessel end free of point
    loads: T d'' = -phi, d(0) = 0, T d'(L) = 0, so the tip offset is
    d(L) = (1/T) int_0^L z phi(z) dz = (rho_w C_D D / 2T) (a^2 L^2/2 + 2ab L^3/3 + b^2 L^4/4),
    a = U_b, b = (U_s - U_b)/L. The axial equilibrium has eps = 0 everywhere (no axial
    load), so the tension is exactly T. At rest the relative-velocity drag (a = 1) is the
    same load, w = U - 0.

    Tolerance: the model lumps the load at the nodes with tributary lengths dz (dz/2 at
    the tip), i.e. the trapezoidal rule for int z phi dz; for the cubic z U^2 its error
    is exactly (dz^2/12)(f'(L) - f'(0)), f = z U^2 (Euler-Maclaurin), 1.9e-3 here. So the
    offset equals the integral to that bound (plus 1e-4 for bending, EI/(T L^2) = 4e-10,
    and convergence), and the integral with the trapezoid term added to 1e-4.
    """
    p = RiserParameters(vessel_disturbance=0.0, model_uncertainty=0.0,
                        current_oscillation=0.0, current_heading=HEADING,
                        drag_relative_velocity=relative)
    model = RiserModel(p)
    static_state(model)
    tip = model.tip()

    length, a = p.L, p.current_speed_seabed
    b = (p.current_speed_surface - p.current_speed_seabed) / length
    moment = a**2 * length**2 / 2 + 2 * a * b * length**3 / 3 + b**2 * length**4 / 4
    scale = 0.5 * p.current_load * p.water_density * p.drag_coefficient * p.outer_diameter / p.T
    offset = scale * moment
    dz = p.L / p.n_segments
    slope_l = p.current_speed_surface**2 + 2 * length * p.current_speed_surface * b
    slope_0 = p.current_speed_seabed**2
    trapezoid = dz**2 / 12 * (slope_l - slope_0)              # exact for the cubic z U^2
    bound = abs(trapezoid) / moment

    size = math.hypot(tip[0], tip[1])
    assert size == pytest.approx(offset, rel=bound + 1e-4)
    assert size == pytest.approx(scale * (moment + trapezoid), rel=1e-4)
    # along the current's heading, not against it
    assert math.atan2(tip[1], tip[0]) == pytest.approx(HEADING, abs=1e-9)
    assert tip[0] > 0.0
