"""The compiled AFFTC step (controller/kernel.c) against the numpy reference path.

The kernel makes the same operations per direction in the same order; only exp, tanh and
hypot are the C library's instead of numpy's vectorised ones, so the two agree to 1e-12
relative (in practice within an ulp) over a run of random measurements.
"""
import numpy as np
import pytest

import ckernel
from controller import make_controller
from controller.afftc import KERNEL_SOURCE

pytestmark = pytest.mark.skipif(ckernel.load(KERNEL_SOURCE)[0] is None,
                                reason="no C compiler and no compiled controller kernel")

SCALE = np.array([4.0] * 3 + [0.5] * 3 + [4e-3] * 3 + [1e-3] * 3)


@pytest.mark.parametrize("differentiate", [0.0, 1.0])
@pytest.mark.parametrize("variant", ["afftc", "afftc_nonsmooth", "afftc_no_inverse"])
def test_compiled_step_equals_numpy(variant, differentiate):
    pair = [make_controller(variant, {"kernel": k, "differentiate": differentiate})
            for k in (0.0, 1.0)]
    assert [c.kernel_in_use for c in pair] == ["numpy", "compiled"]
    rng = np.random.default_rng(11)
    for c in pair:
        c.reset(0.0)
    np.testing.assert_array_equal(pair[1].monitors(), pair[0].monitors())
    for k in range(400):
        meas = rng.normal(size=12) * SCALE
        for c in pair:
            c.step(0.06 * k, 0.06, meas)
        a, b = (np.r_[c.command, c.monitors()] for c in pair)
        np.testing.assert_allclose(b, a, rtol=1e-12, atol=0.0)
        for name in ("command", "pi", "pi_rate", "s"):  # the attributes users read
            assert getattr(pair[1], name).shape == (3,)
            np.testing.assert_allclose(getattr(pair[1], name), getattr(pair[0], name),
                                       rtol=1e-12, atol=0.0)
    for key in pair[0].state:
        np.testing.assert_allclose(pair[1].state[key], pair[0].state[key], rtol=1e-12)


def test_state_set_from_outside_is_used():
    pair = [make_controller("afftc", {"kernel": k}) for k in (0.0, 1.0)]
    meas = np.linspace(-1.0, 1.0, 12) * SCALE
    for c in pair:
        c.reset(0.0)
        c.state["q_hat"] = np.array([2.0, 0.5, 1.5])
        c.state["theta_hat"][:, 0] = 0.9
        c.step(0.0, 0.06, meas)
    np.testing.assert_allclose(pair[1].command, pair[0].command, rtol=1e-12)
    np.testing.assert_allclose(pair[1].state["q_hat"], pair[0].state["q_hat"], rtol=1e-12)


def test_non_finite_measurement_is_named():
    c = make_controller("afftc", {"kernel": 1.0})
    c.reset(0.0)
    meas = np.zeros(12)
    meas[4] = np.nan
    with pytest.raises(ValueError, match="tip_vel_e"):
        c.step(0.0, 0.06, meas)


@pytest.mark.parametrize("kernel", [0.0, 1.0])
def test_write_outputs_is_command_then_monitors(kernel):
    ctl = make_controller("afftc", {"kernel": kernel})
    out = np.full(30, np.nan)
    ctl.reset(0.0)
    ctl.write_outputs(out)
    np.testing.assert_array_equal(out, np.r_[ctl.command, ctl.monitors()])
    rng = np.random.default_rng(3)
    for k in range(3):
        ctl.step(0.06 * k, 0.06, rng.normal(size=12) * SCALE)
        ctl.write_outputs(out)
        np.testing.assert_array_equal(out, np.r_[ctl.command, ctl.monitors()])
    held, value = ctl.command, ctl.command.copy()
    ctl.step(0.18, 0.06, rng.normal(size=12) * SCALE)
    np.testing.assert_array_equal(held, value)            # a command read earlier stays put
    assert not np.array_equal(ctl.command, value)
