"""Second-order fits (thesis §3.2 step 1) against exact second-order data and closed forms."""

import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings
from hypothesis import strategies as st

from recoilctl.linearize.second_order import (FitError, SecondOrderFit, dominant_pair,
                                              fit_least_squares, fit_log_decrement, second_order,
                                              time_grid)
from recoilctl.linearize.transfer import Polynomials, TransferEntry
from recoilctl.ocp.plants.signals import Signal

U = Signal("u", "N", "test input")
Y = Signal("y", "m", "test output")


def _entry(num, den) -> TransferEntry:
    poly = Polynomials(num=tuple(float(v) for v in num), den=tuple(float(v) for v in den))
    return TransferEntry(input=U, output=Y, full=poly, minimal=poly)


def _synthetic(gain, wn, zeta, response, n=4000):
    """Exact Eq. (3.10) response by scipy.signal (independent of the fitted model's formula)."""
    sigma = zeta * wn
    wd = wn * np.sqrt(max(1.0 - zeta**2, 0.0))
    slow = sigma - wn * np.sqrt(max(zeta**2 - 1.0, 0.0))
    t_end = max(8.0 / slow, 2.0 * 2.0 * np.pi / wd if wd > 0 else 0.0)
    t = np.linspace(0.0, t_end, n)
    sys = ([gain * wn**2], [1.0, 2.0 * zeta * wn, wn**2])
    fn = scipy.signal.impulse if response == "impulse" else scipy.signal.step
    return fn(sys, T=t)


responses = st.sampled_from(["impulse", "step"])
gains = st.floats(0.1, 5.0) | st.floats(-5.0, -0.1)


@settings(max_examples=40, deadline=None)
@given(zeta=st.floats(0.05, 0.9), wn=st.floats(0.5, 50.0), gain=gains, response=responses)
def test_both_methods_recover_underdamped_parameters(zeta, wn, gain, response):
    t, y = _synthetic(gain, wn, zeta, response)
    for fit in (fit_log_decrement(t, y, response=response),
                fit_least_squares(t, y, response=response)):
        np.testing.assert_allclose([fit.zeta, fit.wn, fit.gain], [zeta, wn, gain], rtol=0.01)
        np.testing.assert_allclose(fit.wd, wn * np.sqrt(1 - zeta**2), rtol=0.01)
        assert fit.fit_error < 1e-3
    assert fit.fit_error < 1e-8  # least squares on exact data


@settings(max_examples=25, deadline=None)
@given(zeta=st.floats(1.0, 3.0), wn=st.floats(0.5, 50.0), gain=gains, response=responses)
def test_least_squares_recovers_critically_and_overdamped(zeta, wn, gain, response):
    t, y = _synthetic(gain, wn, zeta, response)
    fit = fit_least_squares(t, y, response=response)
    np.testing.assert_allclose([fit.zeta, fit.wn, fit.gain], [zeta, wn, gain], rtol=0.01)
    assert fit.fit_error < 1e-6


@pytest.mark.parametrize("zeta", [0.0, 0.3, 1.0, 2.5])
@pytest.mark.parametrize("response", ["impulse", "step"])
def test_model_response_matches_scipy(zeta, response):
    fit = SecondOrderFit(gain=1.7, wn=3.0, zeta=zeta, wd=0.0, fit_error=0.0, method="test")
    t = np.linspace(0.0, 10.0, 501)
    fn = scipy.signal.impulse if response == "impulse" else scipy.signal.step
    _, ref = fn(([1.7 * 9.0], [1.0, 6.0 * zeta, 9.0]), T=t)
    np.testing.assert_allclose(fit.evaluate(t, response=response), ref, rtol=1e-8, atol=1e-10)


def test_log_decrement_is_none_without_oscillation():
    t, y = _synthetic(1.0, 2.0, 1.5, "impulse")
    assert fit_log_decrement(t, y) is None
    assert fit_log_decrement(t, np.exp(-t), response="step") is None


def test_bad_inputs_are_rejected():
    t = np.linspace(0.0, 1.0, 10)
    with pytest.raises(ValueError, match="response"):
        fit_least_squares(t, t, response="ramp")
    with pytest.raises(ValueError, match="identically zero"):
        fit_log_decrement(t, np.zeros_like(t))
    with pytest.raises(ValueError, match="equally long"):
        fit_least_squares(t, t[:-1])


def test_dominant_pair_of_a_lagged_second_order_system():
    # G = K wn^2 / (s^2 + 2 zeta wn s + wn^2) * a / (s + a): the rest R = K wn^2 a / (s + a).
    k, wn, zeta, a = 2.0, 3.0, 0.2, 40.0
    den = np.polymul([1.0, 2 * zeta * wn, wn**2], [1.0, a])
    fit = dominant_pair(_entry([k * wn**2 * a], den))
    p1 = complex(-zeta * wn, wn * np.sqrt(1 - zeta**2))
    np.testing.assert_allclose([fit.wn, fit.zeta, fit.wd], [wn, zeta, p1.imag], rtol=1e-10)
    np.testing.assert_allclose(fit.gain, abs(k * a / (p1 + a)), rtol=1e-10)
    assert fit.method == "dominant_pair" and np.isnan(fit.fit_error)


def test_dominant_pair_of_real_poles_and_bare_denominator():
    fit = dominant_pair(np.polymul([1.0, 1.0], np.polymul([1.0, 4.0], [1.0, 10.0])))
    np.testing.assert_allclose([fit.wn, fit.zeta, fit.gain, fit.wd], [2.0, 1.25, 1.0, 0.0],
                               rtol=1e-12)
    # Residue matching: 8 / ((s+1)(s+4)(s+10)) -> R(-1) = 8 / 9, K = R / wn^2.
    ent = dominant_pair(Polynomials(num=(8.0,), den=tuple(np.poly([-1.0, -4.0, -10.0]))))
    np.testing.assert_allclose(ent.gain, 8.0 / 9.0 / 4.0, rtol=1e-12)


@pytest.mark.parametrize("num, den, match", [
    ((0.0,), (1.0,), "identically zero"),
    ((1.0,), (1.0, 0.0, 0.0), "not asymptotically stable"),
    ((1.0,), (1.0, -1.0, 4.0), "not asymptotically stable"),
    ((1.0,), (1.0, 2.0), "1 pole"),
    ((1.0,), tuple(np.poly([-1.0, -2 + 5j, -2 - 5j]).real), "no real partner"),
])
def test_no_second_order_fit_for_zero_unstable_or_first_order(num, den, match):
    with pytest.raises(FitError, match=match):
        second_order(_entry(num, den))


@pytest.mark.parametrize("response", ["impulse", "step"])
def test_second_order_of_an_exact_second_order_entry(response):
    k, wn, zeta = 0.5, 4.0, 0.3
    res = second_order(_entry([k * wn**2], [1.0, 2 * zeta * wn, wn**2]), response=response)
    for fit in (res.thesis, res.least_squares, res.dominant):
        np.testing.assert_allclose([fit.gain, fit.wn, fit.zeta], [k, wn, zeta], rtol=1e-4)
    assert res.least_squares.fit_error < 1e-8 and res.dominant.fit_error < 1e-8
    assert res.as_dict() == {"gain": res.least_squares.gain, "wn": res.least_squares.wn,
                             "zeta": res.least_squares.zeta, "wd": res.least_squares.wd,
                             "fit_error": res.least_squares.fit_error}


def test_time_grid_covers_eight_slow_time_constants_and_two_periods():
    slow = _entry([1.0], np.polymul([1.0, 0.2, 1.0], [1.0, 50.0]))  # sigma = 0.1 1/s
    t = time_grid(slow)
    assert t[0] == 0.0 and t[-1] == pytest.approx(80.0)
    heavy = _entry([1.0], [1.0, 1.8, 1.0])  # zeta 0.9: 2 periods outlast 8 time constants
    assert time_grid(heavy)[-1] == pytest.approx(2 * 2 * np.pi / np.sqrt(1 - 0.81))


def test_time_grid_is_bounded_for_a_pair_just_below_critical_damping():
    from recoilctl.design.laws.pid import planar_pid
    from recoilctl.linearize import linearize, transfer_matrix
    from recoilctl.linearize.second_order import second_order, time_grid
    from recoilctl.ocp.plants import planar3dof
    from recoilctl.ocp.plants.trim import operating_point

    model = planar3dof.build(planar3dof.Planar3DofParams(tau_motor=0.0))
    op = operating_point(model)
    # kd = 2 sqrt(kp I) (1 - 1e-9): zeta just below 1, damped period ~ 1e4 s
    gains = {"kp_theta": 3.31, "kd_theta": 0.662, "kp_y": 19.6, "kd_y": 10.5}
    entry = transfer_matrix(linearize(model, op, controller=planar_pid(
        model, op, gains=gains, rate_hz=250.0))).entry("tau", "theta")
    t = time_grid(entry)
    assert t[-1] <= 40.0 / 10.0 + 1e-9
    fit = second_order(entry).least_squares
    assert abs(fit.zeta - 1.0) < 1e-6 and abs(fit.wn - 10.0) < 1e-6
