"""Riser plant core: analytic reference figures first, then the scenario,
the discrete energy, and the error paths. The physics tests run with both integrators
(explicit velocity Verlet and IMEX)."""
import math

import numpy as np
import pytest

from plant import (EXPLICIT, IMEX, OUTPUT_NAMES, OUTPUT_UNITS, DivergenceError, ParameterError,
                   RiserModel, RiserParameters)
from plant.verification import FREE, analytic_periods, crossing_period, run, tip_mass_root

P0 = RiserParameters()
INTEGRATORS = pytest.mark.parametrize("integrator", [EXPLICIT, IMEX], ids=["explicit", "imex"])


@pytest.fixture(scope="module", params=[EXPLICIT, IMEX], ids=["explicit", "imex"])
def free_runs(request):
    """Free system, 0.01 m initial offset, 160 s at h = 0.06 s, for several grids, with
    each integrator."""
    out = {}
    for n in (10, 20, 40, 80):
        model = RiserModel(RiserParameters(n_segments=n, initial_tip_offset=0.01,
                                           integrator=request.param, **FREE))
        out[n] = run(model, 160.0, 0.06)
    return out


def period_errors(run_result) -> tuple[float, float]:
    t, tips, _ = run_result
    t_d, t_f = analytic_periods()
    return (abs(crossing_period(t, tips[:, 0]) - t_d) / t_d,
            abs(crossing_period(t, tips[:, 2]) - t_f) / t_f)


# --------------------------------------------------------------- analytic reference
def test_analytic_reference_figures():
    """The reference figures: kL ~ 0.106, 37.19 s transverse, 31.15 s axial."""
    t_d, t_f = analytic_periods()
    assert tip_mass_root() == pytest.approx(0.106, abs=5e-4)
    assert t_d == pytest.approx(37.19, abs=0.01)
    assert t_f == pytest.approx(31.15, abs=0.01)


@pytest.mark.parametrize("n", [20, 80])
def test_free_tip_periods_match_string_with_tip_mass(free_runs, n):
    err_d, err_f = period_errors(free_runs[n])
    assert err_d < 5e-3 and err_f < 5e-3
    # e moves like d (same initial profile, no coupling at this amplitude)
    t, tips, _ = free_runs[n]
    np.testing.assert_allclose(tips[:, 1], tips[:, 0], atol=1e-12)


def test_free_energy_is_conserved(free_runs):
    _, _, energy = free_runs[20]
    drift = np.abs(energy[:2001] - energy[0]).max() / energy[0]    # first 120 s
    assert drift < 1e-5


@INTEGRATORS
def test_free_energy_conserved_at_large_amplitude(integrator):
    """Paper's 4 m initial offset: the nonlinear axial-transverse coupling is exercised."""
    model = RiserModel(RiserParameters(integrator=integrator, **FREE))
    _, _, energy = run(model, 120.0, 0.06)
    assert np.abs(energy - energy[0]).max() / energy[0] < 1e-5


def test_period_error_does_not_grow_with_refinement(free_runs):
    # The errors are ~1e-5..1e-7, where the crossing fit and the O(dt^2) phase error of the
    # integrator (dt changes with the grid for the explicit one) add noise of order 1e-6;
    # 1e-5 of slack is an order of magnitude below the 5e-3 acceptance band and still
    # fails a grid that diverges.
    slack = 1e-5
    errors = [period_errors(free_runs[n]) for n in (10, 20, 40, 80)]
    for coarse, fine in zip(errors, errors[1:]):
        assert fine[0] <= coarse[0] + slack
        assert fine[1] <= coarse[1] + slack


# --------------------------------------------------------------- static tip force
F_STATIC = np.array([2e5, -1e5, 3e5])


def exact_static_profile(model: RiserModel, force: np.ndarray) -> np.ndarray:
    """The discrete (and continuous) static solution under a tip force is straight: every
    segment carries the tip force, EA eps = F_f and (EA eps + T) d' = F_d, so
    d' = F_d / (T + F_f), e' = F_e / (T + F_f), f' = F_f / EA - (d'^2 + e'^2) / 2."""
    p = model.params
    sd, se = force[:2] / (p.T + force[2])
    sf = force[2] / p.EA - 0.5 * (sd**2 + se**2)
    return np.outer([sd, se, sf], model.z)


def test_static_profile_matches_linear_theory():
    # The nonlinear corrections are F_f / T = 1.1e-3 (tension raised by the axial force) for
    # d, e and (d'^2 + e'^2) L / 2 / f_tip = 4.3e-4 for f; rtol 2e-3 covers both.
    p = P0
    model = RiserModel(RiserParameters(initial_tip_offset=0.0, **FREE))
    tip = exact_static_profile(model, F_STATIC)[:, -1]
    linear = np.array([F_STATIC[0] * p.L / p.T, F_STATIC[1] * p.L / p.T, F_STATIC[2] * p.L / p.EA])
    np.testing.assert_allclose(tip, linear, rtol=2e-3)
    assert not np.allclose(tip, linear, rtol=1e-5)      # the correction is really there


@INTEGRATORS
def test_static_profile_stays_at_rest(integrator):
    model = RiserModel(RiserParameters(initial_tip_offset=0.0, integrator=integrator, **FREE))
    q_static = exact_static_profile(model, F_STATIC)
    model.set_state(q=q_static)
    v_max = 0.0
    for _ in range(500):                                    # 30 s
        model.step(F_STATIC, 0.06)
        v_max = max(v_max, float(np.abs(model.v).max()))
    assert v_max < 1e-9                                     # m/s, round-off level
    np.testing.assert_allclose(model.q, q_static, atol=1e-9)


@INTEGRATORS
def test_time_average_from_rest_approaches_static_offset(integrator):
    # From rest at zero the tip oscillates about the static offset with that amplitude;
    # averaged over 4 transverse (5 axial) periods the residue is the unfinished part of a
    # period, below h / (n T) ~ 4e-4 relative; rtol 2e-3.
    model = RiserModel(RiserParameters(initial_tip_offset=0.0, integrator=integrator, **FREE))
    static_tip = exact_static_profile(model, F_STATIC)[:, -1]
    h = 0.06
    t, tips, _ = run(model, 160.0, h, F_STATIC)
    t_d, t_f = analytic_periods()
    for j, period, n_periods in ((0, t_d, 4), (1, t_d, 4), (2, t_f, 5)):
        sel = t <= n_periods * period
        mean = np.trapezoid(tips[sel, j], t[sel]) / t[sel][-1]
        assert mean == pytest.approx(static_tip[j], rel=2e-3)


# --------------------------------------------------------------- step independence
@INTEGRATORS
def test_communication_step_does_not_change_the_trajectory(integrator):
    """Paper scenario, h = 0.01, 0.06, 0.5 s, compared at t = 3, 6, ..., 60 s.

    The internal steps are dt = 0.01, 0.02, 0.0208 s (explicit) and 0.01, 0.03, 0.0294 s
    (IMEX). Both are second order; the dominant error is the phase error of the
    fundamental, A w t (w dt)^2 / c per run, c = 24 for velocity Verlet and 12 for the
    implicit midpoint rule of the IMEX scheme, so two runs differ by about
    A w t w^2 |dt_a^2 - dt_b^2| / c (~2e-5 m and ~2e-6 m here); the tolerance is three
    times that bound.
    """
    t_end, every = 60.0, 3.0
    c = 24 if integrator == EXPLICIT else 12
    omega = 2 * math.pi / analytic_periods()[0]
    results, dts = {}, {}
    for h in (0.01, 0.06, 0.5):
        model = RiserModel(RiserParameters(integrator=integrator))
        stride = int(round(every / h))
        samples, steps = [], set()
        for k in range(1, int(round(t_end / h)) + 1):
            model.step(np.zeros(3), h)
            steps.add(model.dt_last)
            if k % stride == 0:
                samples.append(model.tip())
        assert len(steps) == 1                      # one internal step throughout
        dts[h] = steps.pop()
        results[h] = np.array(samples)
    assert len(results[0.5]) == 20
    amplitude = np.abs(results[0.01]).max()
    for a, b in ((0.01, 0.06), (0.06, 0.5)):
        bound = amplitude * omega * t_end * omega**2 * abs(dts[a]**2 - dts[b]**2) / c
        diff = np.abs(results[a] - results[b]).max()
        assert diff < 3 * bound, (a, b, diff, bound)


# --------------------------------------------------------------- paper scenario
@INTEGRATORS
def test_paper_scenario_keeps_swinging_and_slowly_grows(integrator):
    model = RiserModel(RiserParameters(integrator=integrator))
    h = 0.06
    t, tips, energy = run(model, 200.0, h)
    assert np.isfinite(tips).all() and np.isfinite(energy).all()
    assert np.isfinite(model.outputs()).all()
    first, last = t <= 40.0, t >= 160.0
    late = np.abs(tips[last, :2]).max(axis=0)
    assert np.all((late > 3.0) & (late < 6.0))
    # Gamma's +1e4 d_t is negative damping: the swing grows slowly
    assert np.all(late > np.abs(tips[first, :2]).max(axis=0))
    assert 3.0 < np.abs(tips[last, 2]).max() < 6.0


@INTEGRATORS
def test_relative_velocity_drag_damps_the_swing(integrator):
    """With the riser velocity in the drag (full Morison) the current damps the swing."""
    model = RiserModel(RiserParameters(drag_relative_velocity=1.0, integrator=integrator))
    t, tips, _ = run(model, 100.0, 0.06)
    assert np.abs(tips[t >= 60.0, 0]).max() < 0.8 * np.abs(tips[t <= 40.0, 0]).max()


# --------------------------------------------------------------- the discrete energy
@pytest.mark.parametrize("n, amplitude, ei", [(20, 0.1, P0.EI), (6, 8.0, P0.EI),
                                              (8, 1.0, 1e12)])
def test_force_is_minus_gradient_of_energy(n, amplitude, ei):
    """Central differences of V; the paper's EI is ~1e-7 of the tension forces, so a stiff
    riser (EI = 1e12 N m^2, bending ~20 % of the force) checks the bending terms."""
    rng = np.random.default_rng(n)
    model = RiserModel(RiserParameters(n_segments=n, EI=ei, **FREE))
    q = amplitude * rng.standard_normal(model.q.shape)
    q[:, 0] = 0.0
    model.set_state(q=q)
    force = model.conservative_force()
    eps = 1e-5 * amplitude
    grad = np.zeros_like(q)
    for j in range(3):
        for i in range(1, n + 1):
            for sign in (1.0, -1.0):
                qq = q.copy()
                qq[j, i] += sign * eps
                model.set_state(q=qq)
                grad[j, i] += sign * model.potential_energy() / (2 * eps)
    np.testing.assert_allclose(force, -grad, rtol=0, atol=1e-6 * np.abs(force).max())


def test_energy_counts_riser_and_vessel_kinetic_energy():
    p = RiserParameters(n_segments=10, initial_tip_offset=0.0, **FREE)
    model = RiserModel(p)
    v = np.zeros((3, 11))
    v[:, 1:] = [[1.0], [2.0], [3.0]]
    model.set_state(v=v)
    dz = p.L / 10
    expected = 0.5 * 14.0 * (p.rho * dz * 9 + p.rho * dz / 2 + p.m)
    assert model.energy() == pytest.approx(expected, rel=1e-12)


# --------------------------------------------------------------- outputs
def test_output_table():
    assert len(OUTPUT_NAMES) == len(OUTPUT_UNITS) == 49
    assert OUTPUT_NAMES[:3] == ("tip_d", "tip_e", "tip_f")
    assert OUTPUT_NAMES[9:12] == ("tip_slope_rate_d", "tip_slope_rate_e", "tip_slope_rate_f")
    assert OUTPUT_NAMES[15] == "energy" and OUTPUT_UNITS[15] == "J"
    assert OUTPUT_NAMES[16] == "station_d[0]" and OUTPUT_NAMES[-1] == "station_f[10]"
    assert len(set(OUTPUT_NAMES)) == 49


@INTEGRATORS
@pytest.mark.parametrize("n", [7, 20])
def test_outputs_agree_with_accessors(n, integrator):
    model = RiserModel(RiserParameters(n_segments=n, integrator=integrator))
    for _ in range(20):
        model.step(np.array([1e5, -2e5, 5e4]), 0.06)
    out = model.outputs()
    expected = np.concatenate([model.tip(), model.tip_vel(), model.tip_slope(),
                               model.tip_slope_rate(), model.max_offset(), [model.energy()],
                               model.stations().ravel()])
    np.testing.assert_allclose(out, expected, rtol=1e-13, atol=1e-13)
    z_st = np.linspace(0, model.params.L, 11)
    for j in range(3):
        np.testing.assert_allclose(model.stations()[j], np.interp(z_st, model.z, model.q[j]),
                                   atol=1e-12)
    out[0] = 1e9
    assert model.outputs()[0] != 1e9                        # a fresh vector every call


def test_initial_state_and_reset():
    model = RiserModel(P0)
    np.testing.assert_allclose(model.tip(), [4.0, 4.0, 4.0])
    np.testing.assert_allclose(model.tip_slope(), [4e-3] * 3)
    assert model.t == 0.0 and not model.v.any()
    model.step(np.zeros(3), 0.06)
    model.reset(10.0)
    assert model.t == 10.0 and not model.v.any()
    np.testing.assert_allclose(model.q[0], 4.0 * model.z / model.params.L)
    with pytest.raises(ValueError):
        model.q[0, 1] = 1.0                                 # the state is read-only


@INTEGRATORS
def test_time_is_accurate_after_many_steps(integrator):
    model = RiserModel(RiserParameters(integrator=integrator, **FREE))
    for _ in range(1000):
        model.step(np.zeros(3), 0.06)
    assert model.t == pytest.approx(60.0, abs=1e-9)


# --------------------------------------------------------------- errors
BAD = [
    ("L", 0.0), ("L", -1.0), ("rho", 0.0), ("T", -1.0), ("EA", -1.0), ("EI", 0.0),
    ("m", 0.0), ("water_density", 0.0), ("outer_diameter", -0.5), ("current_period", 0.0),
    ("n_segments", 1), ("n_segments", 10_001), ("n_segments", 10**9), ("n_segments", 2.5),
    ("n_segments", True), ("drag_coefficient", -0.1),
    ("stability_safety", 0.0), ("stability_safety", 1.5), ("drag_relative_velocity", 2.0),
    ("L", math.nan), ("EA", math.inf), ("vessel_disturbance", math.nan),
    ("model_uncertainty", math.inf), ("current_load", -math.inf),
    ("initial_tip_offset", math.nan), ("current_heading", math.inf),
    ("integrator", 2), ("integrator", 1.0), ("integrator", -1), ("implicit_step", 0.0),
    ("implicit_step", math.nan),
]


@pytest.mark.parametrize("name, value", BAD)
def test_bad_parameter_is_named(name, value):
    params = RiserParameters(**{name: value})
    with pytest.raises(ParameterError) as info:
        RiserModel(params)
    assert info.value.name == name
    assert f"'{name}'" in str(info.value)


def test_parameter_error_message():
    with pytest.raises(ParameterError, match=r"^parameter 'EA' = -1.0: must be positive$"):
        RiserParameters(EA=-1.0).validate()


def test_switches_may_be_zero():
    RiserParameters(vessel_disturbance=0.0, model_uncertainty=0.0, current_load=0.0,
                    drag_coefficient=0.0, initial_tip_offset=0.0).validate()


@pytest.mark.parametrize("j", range(3))
@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_force_is_named(j, bad):
    model = RiserModel(P0)
    force = np.zeros(3)
    force[j] = bad
    with pytest.raises(ValueError, match=f"force_{'def'[j]}"):
        model.step(force, 0.06)


@pytest.mark.parametrize("h", [0.0, -0.06, math.nan, math.inf])
def test_bad_step_is_named(h):
    with pytest.raises(ValueError, match="'step'"):
        RiserModel(P0).step(np.zeros(3), h)


def test_divergence_is_reported_with_time():
    model = RiserModel(P0)
    model.dt_internal = 0.2                                 # far above the stability limit
    with pytest.raises(DivergenceError) as info:
        for _ in range(2000):
            model.step(np.zeros(3), 0.2)
    assert isinstance(info.value, FloatingPointError)
    assert 0.0 < info.value.time <= 400.0
    assert "t =" in str(info.value)
