"""The ArduPilot cascade as ArduPilot runs it (issue 25): the whole cascade against the
firmware reference (:class:`~recoilctl.design.autopilot.ardupilot_firmware.ArduPilotLoops`)
on one state sequence, its rate loop against ``AC_PID``'s equations by hand, its attitude law
against the reference's thrust-vector error and square-root controller, and its refusals."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pytest
from scipy.linalg import expm

from recoilctl.design.autopilot.ardupilot_attitude import thrust_vector_rotation
from recoilctl.design.autopilot.ardupilot_attitude_law import (sqrt_controller,
                                                               thrust_vector_error)
from recoilctl.design.autopilot.ardupilot_firmware import ArduPilotLoops
from recoilctl.design.autopilot.ardupilot_rotations import from_euler
from recoilctl.design.autopilot.ardupilot_shaping import sqrt_controller as sqrt_reference
from recoilctl.design.autopilot.cascade import cascade
from recoilctl.design.autopilot.cascade_settings import AP_DEFAULTS, CascadeSettings
from recoilctl.design.autopilot.px4_attitude_law import euler_quaternion
from recoilctl.design.controller import ControllerError
from recoilctl.ocp.plants.multirotor import MultirotorParams, build
from recoilctl.ocp.plants.trim import operating_point

MODEL = build(MultirotorParams(frame="quad-x"))
OP = operating_point(MODEL)
ATT = ("phi", "theta", "psi")
T = np.array([1.0, -1.0, -1.0])
"""FLU to FRD (and the plant's Z-Y-X angles to ArduPilot's 3-2-1 ones)."""
EVERY = {"ATC_ANG_RLL_P": 5.0, "ATC_ANG_PIT_P": 5.5, "ATC_ANG_YAW_P": 4.0,
         "ATC_RAT_RLL_P": 0.12, "ATC_RAT_RLL_I": 0.25, "ATC_RAT_RLL_D": 0.0035,
         "ATC_RAT_RLL_FF": 0.02, "ATC_RAT_RLL_IMAX": 0.07, "ATC_RAT_RLL_FLTT": 25.0,
         "ATC_RAT_RLL_FLTE": 15.0, "ATC_RAT_RLL_FLTD": 30.0, "ATC_RAT_RLL_PDMX": 0.06,
         "ATC_RAT_PIT_P": 0.13, "ATC_RAT_PIT_I": 0.3, "ATC_RAT_PIT_D": 0.004,
         "ATC_RAT_PIT_FF": 0.025, "ATC_RAT_PIT_IMAX": 0.05, "ATC_RAT_PIT_FLTT": 22.0,
         "ATC_RAT_PIT_FLTE": 0.0, "ATC_RAT_PIT_FLTD": 28.0,
         "ATC_RAT_YAW_P": 0.2, "ATC_RAT_YAW_I": 0.12, "ATC_RAT_YAW_D": 0.001,
         "ATC_RAT_YAW_FF": 0.04, "ATC_RAT_YAW_IMAX": 0.025, "ATC_RAT_YAW_FLTT": 15.0,
         "ATC_RAT_YAW_FLTE": 3.0, "ATC_RAT_YAW_FLTD": 10.0, "INS_GYRO_FILTER": 40.0,
         "ATC_ACC_R_MAX": 300.0, "ATC_ACC_P_MAX": 400.0, "ATC_ACC_Y_MAX": 150.0}
"""Every rate-loop term of every axis non-zero and off its default (pitch without its error
filter), roll's P + D limited, and the square-root controller's linear zone small enough that
the random attitudes leave it."""
FIRMWARE_ONLY = {"ATC_RATE_FF_ENAB": 0.0}
"""No input shaping: the firmware's target is the set-point, as the cascade's is at rest."""


def _state(attitude=(0.0, 0.0, 0.0), rate=(0.0, 0.0, 0.0)) -> np.ndarray:
    x = np.asarray(OP.x, float).copy()
    for name, value in zip(ATT + ("p", "q", "r"), tuple(attitude) + tuple(rate)):
        x[MODEL.state_index(name)] = value
    return x


def _cascade(values, *, rate_hz=400.0, setpoint=(0.0, 0.0, 0.0)):
    return cascade(MODEL, OP, settings=CascadeSettings(autopilot="ardupilot", values=values),
                   rate_hz=rate_hz, setpoint=dict(zip(ATT, setpoint)))


@pytest.mark.parametrize("rate_hz", [250.0, 400.0])
def test_cascade_equals_the_firmware_reference_with_the_gyro_held(rate_hz):
    """Random attitudes and rates that saturate every integrator at IMAX, cut roll's P + D at
    PDMX and leave the square-root controller's linear zone: the cascade's torque (FRD) equals
    :class:`ArduPilotLoops` (4.7, 2 kHz IMU, each loop sample's rate held over its IMU
    samples) to 1e-9 at every sample, from rest; the allocation never saturates, so neither
    stops its integrators on it."""
    n, m = 400, round(2000.0 / rate_hz)
    rng = np.random.default_rng(7)
    t = np.arange(n) / rate_hz
    attitude = np.stack([0.25 * np.sin(2 * math.pi * f * t + ph)
                         for f, ph in zip((1.3, 0.9, 0.5), rng.uniform(0, 6, 3))], axis=1)
    rate = np.cumsum(rng.normal(0.0, 0.05, (n, 3)), axis=0).clip(-1.5, 1.5)
    ramp = np.clip((np.arange(n) - 5) / 40.0, 0.0, 1.0)[:, None]
    attitude, rate = ramp * attitude, ramp * rate
    setpoint = (0.05, -0.1, 0.2)
    ctrl = _cascade(EVERY, rate_hz=rate_hz, setpoint=setpoint)
    loops = ArduPilotLoops({**EVERY, **FIRMWARE_ONLY}, 2000.0, rate_hz)
    signs = np.asarray(ctrl.frame.signs, float)
    z, diff, peak = ctrl.initial_internal(), [], 0.0
    at_imax, pd_cut, beyond_linear = np.zeros(3, int), 0, 0
    for k in range(n):
        x = _state(attitude[k], rate[k])
        n_cmd, z = ctrl.normalised(k / rate_hz, x, z)
        assert np.max(np.abs(ctrl.unallocated(n_cmd))) < 1e-9
        firmware = loops.step(T * attitude[k], np.tile(T * rate[k], (m, 1)), T * setpoint)
        at_imax += [abs(loops.pids[a].integrator) >= loops.pids[a].gains.imax * (1 - 1e-9)
                    for a in ("roll", "pitch", "yaw")]
        pd_cut += loops.pids["roll"].pd_limited
        beyond_linear += abs(loops.rate_target[0]) > 0.5 * math.radians(300.0) / 5.0
        diff.append(signs * n_cmd[1:] - firmware)
        peak = max(peak, float(np.max(np.abs(firmware))))
    assert np.all(at_imax > n // 10) and pd_cut > n // 20 and beyond_linear > n // 20
    assert np.max(np.abs(diff)) < 1e-9 * peak


def test_roll_rate_loop_by_hand():
    """A roll rate step against the vehicle held level: the torque is ``AC_PID``'s equations
    written out here (the rate target one tick late through FLTT, error and derivative alpha
    filters, the integrator to IMAX, FF on the filtered target), the gyro at rest."""
    values = {"ATC_RAT_RLL_P": 0.12, "ATC_RAT_RLL_I": 0.25, "ATC_RAT_RLL_D": 0.0035,
              "ATC_RAT_RLL_FF": 0.02, "ATC_RAT_RLL_IMAX": 0.01, "ATC_RAT_RLL_FLTT": 25.0,
              "ATC_RAT_RLL_FLTE": 15.0, "ATC_RAT_RLL_FLTD": 30.0, "ATC_ANG_RLL_P": 5.0,
              "ATC_ACC_R_MAX": 0.0}
    f = 400.0
    ctrl = _cascade(values, rate_hz=f, setpoint=(0.1, 0.0, 0.0))
    v = {**AP_DEFAULTS, **values}

    def alpha(hz):
        return (1 / f) / (1 / f + 1 / (2 * math.pi * hz))
    a_t, a_e, a_d = (alpha(v[f"ATC_RAT_RLL_{k}"]) for k in ("FLTT", "FLTE", "FLTD"))
    r = 5.0 * 0.1
    target = err = deriv = integ = 0.0
    z, x = ctrl.initial_internal(), _state()
    for k in range(200):
        n_cmd, z = ctrl.normalised(k / f, x, z)
        last_err = err
        err += a_e * (target - err)
        deriv += a_d * ((err - last_err) * f - deriv)
        integ = min(integ + 0.25 * err / f, 0.01)
        by_hand = 0.12 * err + 0.0035 * deriv + integ + 0.02 * target
        assert ctrl.frame.signs[0] * n_cmd[1] == pytest.approx(by_hand, rel=1e-12, abs=1e-15)
        target += a_t * (r - target)
    assert integ == 0.01


def test_integrator_stops_while_the_allocation_saturates_unless_it_shrinks():
    """A roll rate error so large that the allocation saturates: from then on the integrator
    does not grow; with the error reversed against it, it shrinks."""
    values = {"ATC_RAT_RLL_I": 2.0, "ATC_RAT_RLL_IMAX": 0.5, "ATC_RAT_RLL_P": 0.5}
    ctrl = _cascade(values)
    i = [s.name for s in ctrl.internal_states].index("roll_integrator")
    z, frozen = ctrl.initial_internal(), 0
    for k in range(40):
        n_cmd, z_next = ctrl.normalised(k / 400.0, _state(rate=(-5.0, 0.0, 0.0)), z)
        if np.max(np.abs(ctrl.unallocated(n_cmd))) > 1e-3:
            assert z_next[i] == z[i] != 0.0
            frozen += 1
        z = z_next
    assert frozen > 10
    held_i = z[i]
    for k in range(40, 80):
        _, z = ctrl.normalised(k / 400.0, _state(rate=(5.0, 0.0, 0.0)), z)
    assert abs(z[i]) < abs(held_i)


def test_attitude_law_against_the_reference():
    """The thrust-vector error equals the reference's ``thrust_vector_rotation`` (turned into
    FRD) at random attitudes to 1e-12, its Jacobian at the set-point is minus the identity, and
    the square-root controller equals the reference's on a grid through both zones."""
    e, s = ca.SX.sym("e", 3), ca.SX.sym("s", 3)
    err = thrust_vector_error(euler_quaternion(e[0], e[1], e[2]),
                              euler_quaternion(s[0], s[1], s[2]), 10.0)
    f = ca.Function("f", [e, s], [err, ca.jacobian(err, e)])
    rng = np.random.default_rng(11)
    for _ in range(100):
        a, b = rng.uniform(-0.7, 0.7, 3), rng.uniform(-0.7, 0.7, 3)
        _, ref, _ = thrust_vector_rotation(from_euler(*(T * b)), from_euler(*(T * a)))
        np.testing.assert_allclose(np.asarray(f(a, b)[0]).ravel(), T * ref, atol=1e-12)
    np.testing.assert_allclose(np.asarray(f(np.zeros(3), np.zeros(3))[1]), -np.eye(3),
                               atol=1e-12)
    x = ca.SX.sym("x")
    g = ca.Function("g", [x], [sqrt_controller(x, 4.5, 9.6, 1 / 400)])
    for value in np.linspace(-2.0, 2.0, 81):
        assert float(g(value)) == pytest.approx(sqrt_reference(value, 4.5, 9.6, 1 / 400),
                                                rel=1e-12, abs=1e-15)


def test_the_law_is_the_exact_continuous_equivalent_of_the_map():
    """Held over a sample the law's filter dynamics give back the sampled map."""
    d = _cascade(EVERY)._d
    nz, nv = d["G"].shape
    big = np.zeros((nz + nv, nz + nv))
    big[:nz, :nz], big[:nz, nz:] = d["F"], d["G"]
    e = expm(big / 400.0)
    np.testing.assert_allclose(e[:nz, :nz], d["Phi"], atol=1e-9)
    np.testing.assert_allclose(e[:nz, nz:], d["Gamma"], atol=1e-9)


@pytest.mark.parametrize("values, key", [({"ATC_RAT_RLL_FLTT": 0.0}, "ATC_RAT_RLL_FLTT"),
                                         ({"ATC_RAT_PIT_FLTD": 0.0}, "ATC_RAT_PIT_FLTD"),
                                         ({"ATC_RAT_YAW_D_FF": 0.001}, "ATC_RAT_YAW_D_FF")])
def test_pure_delays_are_refused_naming_the_parameter(values, key):
    with pytest.raises(ControllerError, match=key):
        _cascade(values)
