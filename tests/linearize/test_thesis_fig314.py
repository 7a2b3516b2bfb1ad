"""Thesis Fig. 3.14: the 6th-order transfer function of the linearised three-DOF model.

The thesis prints

    (0.1 s^4 + 0.4905 s^3 + 0.981 s^2) / (s^6 + 9.905 s^5 + 84.34 s^4 + 343.4 s^3 + 976.3 s^2
    + 1684 s + 2406)

labelled "Input: theta angular impulse, Output: displacement in X". It is the recoil-torque ->
pitch channel (tau -> theta) of planar3dof with m = 1 kg, I = 10 kg m^2, ideal motors and the PID
gains below; the label is a misprint (tau -> x has relative degree 4, the printed function 2).
"""

import numpy as np
import pytest

from recoilctl.design.laws.pid import planar_pid
from recoilctl.linearize.linear_model import linearize
from recoilctl.linearize.second_order import dominant_pair, second_order
from recoilctl.linearize.transfer import transfer_matrix
from recoilctl.ocp.plants import planar3dof as P
from recoilctl.ocp.plants.trim import operating_point

PRINTED_NUM = (0.1, 0.4905, 0.981, 0.0, 0.0)
PRINTED_DEN = (1.0, 9.905, 84.34, 343.4, 976.3, 1684.0, 2406.0)
GAINS = dict(kp_theta=500, kd_theta=50, kp_x=250, kd_x=50, kp_y=9.81, kd_y=4.905)


@pytest.fixture(scope="module")
def tm():
    model = P.build(P.Planar3DofParams(m=1.0, I=10.0, tau_motor=0.0, f_max=100.0))
    op = operating_point(model)
    return transfer_matrix(linearize(model, op, controller=planar_pid(model, op, gains=GAINS,
                                                                      rate_hz=1000)))


def _sig4(values) -> tuple[float, ...]:
    return tuple(float(f"{v:.4g}") for v in values)


def test_fig314_is_tau_to_theta(tm):
    e = tm.entry("tau", "theta")
    assert _sig4(e.full.den) == PRINTED_DEN
    assert _sig4(e.full.num) == PRINTED_NUM
    assert e.full.relative_degree == 2


def test_printed_label_tau_to_x_cannot_be_the_printed_function(tm):
    e = tm.entry("tau", "x")
    assert e.full.relative_degree == 4
    np.testing.assert_allclose(e.full.num, [-0.981, -4.811805, -9.62361], rtol=1e-10)


def test_denominator_is_height_loop_times_pitch_position_quartic(tm):
    # Height: s^2 + kd_y/m s + kp_y/m. Pitch/x: I s^2 theta = -kp_t theta - kd_t s theta
    # + (kp_x + kd_x s) x + tau with s^2 x = -g theta, so the quartic is
    # s^4 + kd_t/I s^3 + kp_t/I s^2 + g kd_x/I s + g kp_x/I.
    g, inertia = 9.81, 10.0
    height = [1.0, 4.905, 9.81]
    quartic = [1.0, 50 / inertia, 500 / inertia, g * 50 / inertia, g * 250 / inertia]
    e = tm.entry("tau", "theta")
    quotient, remainder = np.polydiv(e.full.den, height)
    np.testing.assert_allclose(remainder, 0.0, atol=1e-10 * max(e.full.den))
    np.testing.assert_allclose(quotient, quartic, rtol=1e-12)
    np.testing.assert_allclose(e.minimal.den, quartic, rtol=1e-12)
    np.testing.assert_allclose(e.minimal.num, [1 / inertia, 0.0, 0.0], rtol=1e-12, atol=1e-12)
    assert e.minimal.order == 4


def test_second_order_fits_of_the_fig314_channel(tm):
    """The dominant pair is the lightly damped pitch/position mode; a zero-free Eq. (3.10)
    misses the fast pair the 0.1 s^2 numerator brings forward, so none of the fits explains
    more than about half of the impulse response's energy."""
    e = tm.entry("tau", "theta")
    dom = dominant_pair(e)
    quartic_poles = np.roots(e.minimal.den)
    slow = quartic_poles[np.argmax(quartic_poles.real)]
    np.testing.assert_allclose([dom.wn, dom.zeta], [abs(slow), -slow.real / abs(slow)],
                               rtol=1e-12)
    np.testing.assert_allclose([dom.wn, dom.zeta], [2.4259, 0.11302], rtol=1e-4)

    res = second_order(e)
    # Log decrement: the early crests still carry the faster pair, biasing wn and zeta high.
    np.testing.assert_allclose([res.thesis.wn, res.thesis.zeta], [dom.wn, dom.zeta], rtol=0.02)
    assert res.thesis.wn > dom.wn and res.thesis.zeta > dom.zeta
    # Least squares keeps the frequency but trades damping for the early energy.
    np.testing.assert_allclose(res.least_squares.wn, dom.wn, rtol=0.02)
    assert 0.6 * dom.zeta < res.least_squares.zeta < 0.9 * dom.zeta
    assert res.least_squares.fit_error <= min(res.thesis.fit_error, res.dominant.fit_error)
    for fit in (res.thesis, res.least_squares, res.dominant):
        assert 0.6 < fit.fit_error < 0.8
        assert np.sign(fit.gain) == np.sign(dom.gain)
