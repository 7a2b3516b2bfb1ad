"""ArduPilot's attitude law at a constant set-point as CasADi expressions: the thrust-vector
error with its heading remainder and yaw limit, and the square-root controller per axis.

Written from the sources the reference cites (:mod:`recoilctl.design.autopilot.ardupilot_attitude`:
``AC_AttitudeControl.cpp`` ``attitude_controller_run_quat``,
``thrust_vector_rotation_angles``; :mod:`recoilctl.design.autopilot.ardupilot_shaping`:
``AP_Math/control.cpp`` ``sqrt_controller``, ``inv_sqrt_controller``), in the plant's own axes:
turning body and world frames alike (FLU/ENU to FRD/NED, half a turn :math:`T` about x) takes
ArduPilot's up :math:`(0, 0, -1)` to :math:`e_z`, cross products to cross products, and each
error vector :math:`e` to :math:`T e`. With :math:`q`, :math:`q_t` the measured and target
attitudes, :math:`b = R(q) e_z`, :math:`t = R(q_t) e_z`, :math:`c = b \\times t`,
:math:`d = b \\cdot t`:

.. math::
    q_c = \\Big(\\sqrt{\\tfrac{1 + d}{2}},\\ \\frac{R(q)^T c}{2\\sqrt{(1 + d)/2}}\\Big), \\quad
    e_{xy} = \\mathrm{rv}(q_c)_{xy}, \\quad
    e_z = \\operatorname{clip}(\\mathrm{rv}(q_c^{-1} q^{-1} q_t)_z, \\pm e_{\\psi,max}) \\qquad (1)

(the tilt correction: the rotation by :math:`\\arccos d` about :math:`c`, in body axes, since
:math:`\\sin(a/2)/\\sin a = 1/(2\\cos(a/2))`; :math:`\\mathrm{rv}(q) = 2\\operatorname{atan2}
(|q_{xyz}|, q_w)\\, q_{xyz}/|q_{xyz}|` the rotation vector, written so that it and its
derivative are finite at the identity), :math:`e_{\\psi,max} = \\min(` ``inv_sqrt_controller``
:math:`(1/K_{P,\\dot\\psi}, K_\\psi, a_\\psi), 45^\\circ)`. Per axis

.. math::
    r_i = \\operatorname{sqrt\\_controller}(e_i, K_i, a_i, \\Delta t), \\quad
    a_i = \\operatorname{clip}(A_i / 2, \\underline a_i, \\overline a_i) \\qquad (2)

with :math:`A_i` = ``ATC_ACC_R/P/Y_MAX`` (Copter 4.7's names, deg/s^2; 0: :math:`r_i = K_i e_i`)
and the clips 40..720 deg/s^2 (roll, pitch), 10..120 (yaw).

At a constant set-point that the target has reached, the target is the set-point and its rate
zero: the input shaping (``ATC_INPUT_TC``, ``ATC_RATE_FF_ENAB``) and the rate feed-forward are
at rest, and :math:`r` is all there is. Left out: ``ATC_RATE_R/P/Y_MAX`` (0, none, by default)
and the feed-forward's scaling beyond a 30 deg thrust error.
"""

from __future__ import annotations

import math

import casadi as ca

from recoilctl.design.autopilot.ardupilot_attitude import angle_accel_limit, yaw_error_max
from recoilctl.design.autopilot.ardupilot_filters import FLT_EPSILON
from recoilctl.design.autopilot.cascade_settings import ap_names
from recoilctl.design.autopilot.px4_attitude_law import body_z, conjugate, euler_quaternion, qmul
from recoilctl.ocp.plants.model import PlantModel

_TINY = 1e-24
"""Below this :math:`|q_{xyz}|^2` the rotation vector takes its limit :math:`2 q_{xyz}/q_w`."""


def rotation_vector(q: ca.SX) -> ca.SX:
    """:math:`\\mathrm{rv}(q)` of Eq. (1) [rad] (``to_axis_angle`` for an angle under
    :math:`\\pi`)."""
    v = q[1:]
    n2 = ca.dot(v, v)
    ratio = ca.if_else(n2 > _TINY, 2 * ca.atan2(ca.sqrt(n2), q[0]) / ca.sqrt(n2), 2 / q[0])
    return ratio * v


def thrust_vector_error(q: ca.SX, q_target: ca.SX, yaw_max: float) -> ca.SX:
    """Eq. (1): ArduPilot's attitude error [rad], body axes, the heading part clipped to
    ``yaw_max`` [rad]."""
    b, t = body_z(q), body_z(q_target)
    c, d = ca.cross(b, t), ca.dot(b, t)
    cw = ca.sqrt((1 + d) / 2)
    in_body = qmul(qmul(conjugate(q), ca.vertcat(0, c)), q)[1:]
    correction = ca.vertcat(cw, in_body / (2 * cw))
    tilt = rotation_vector(correction)
    heading = rotation_vector(qmul(qmul(conjugate(correction), conjugate(q)), q_target))[2]
    return ca.vertcat(tilt[0], tilt[1], ca.fmin(ca.fmax(heading, -yaw_max), yaw_max))


def sqrt_controller(error: ca.SX, p: float, limit: float, dt: float) -> ca.SX:
    """``sqrt_controller`` of Eq. (2) [rad/s]: linear :math:`p e` within
    :math:`|e| \\le a/p^2`, the square root beyond, clipped to :math:`|e|/\\Delta t`; linear
    for ``limit`` 0."""
    if limit < FLT_EPSILON:
        rate = p * error
    elif abs(p) < FLT_EPSILON:
        rate = ca.sign(error) * ca.sqrt(2 * limit * ca.fabs(error))
    else:
        linear = limit / (p * p)
        beyond = ca.sign(error) * ca.sqrt(2 * limit * ca.fmax(ca.fabs(error) - linear / 2, 0))
        rate = ca.if_else(ca.fabs(error) > linear, beyond, p * error)
    bound = ca.fabs(error) / dt
    return ca.if_else(ca.fabs(rate) > bound, ca.sign(error) * bound, rate)


def accel_limits(values: dict[str, float], axes: tuple[str, ...]) -> list[float]:
    """:math:`a_i` of Eq. (2) per axis [rad/s^2] (0 where ``ATC_ACC_*_MAX`` is 0)."""
    out = []
    for axis in axes:
        acc = math.radians(values[ap_names(axis)["acc_max"]])
        out.append(0.0 if acc < FLT_EPSILON else
                   angle_accel_limit(("roll", "pitch", "yaw").index(axis), acc))
    return out


def ardupilot_rate_setpoint(model: PlantModel, x: ca.SX, setpoint: dict[str, float],
                            values: dict[str, float], axes: tuple[str, ...], dt: float
                            ) -> tuple[ca.SX, ca.SX]:
    """ArduPilot's rate target [rad/s], Eqs. (1)-(2), and the measured body rates [rad/s] of
    the state ``x``; in the plane the error is :math:`\\theta_{sp} - \\theta`.

    Parameters
    ----------
    model : PlantModel
        The plant (its ``phi, theta, psi, p, q, r`` or ``theta, theta_dot``).
    x : casadi.SX
        Its state.
    setpoint : dict
        The attitude set-point [rad] by state name.
    values : dict
        The cascade's ArduPilot parameters (``ATC_ANG_*_P`` [1/s], ``ATC_ACC_*_MAX``
        [deg/s^2], ``ATC_RAT_YAW_P``).
    axes : tuple of str
        The cascade's axes.
    dt : float
        The attitude controller's step [s].
    """
    idx = model.state_index
    gains = [values[ap_names(a)["att_p"]] for a in axes]
    limits = accel_limits(values, axes)
    if not model.spatial:
        error = [setpoint["theta"] - x[idx("theta")]]
        rates = ca.vertcat(x[idx("theta_dot")])
    else:
        yaw_max = yaw_error_max(gains[2], values[ap_names("yaw")["p"]],
                                math.radians(values[ap_names("yaw")["acc_max"]]))
        q = euler_quaternion(*(x[idx(a)] for a in ("phi", "theta", "psi")))
        q_sp = euler_quaternion(*(ca.SX(setpoint[a]) for a in ("phi", "theta", "psi")))
        e = thrust_vector_error(q, q_sp, yaw_max)
        error = [e[i] for i in range(3)]
        rates = ca.vertcat(*(x[idx(w)] for w in "pqr"))
    return (ca.vertcat(*(sqrt_controller(e, k, a, dt) for e, k, a in zip(error, gains, limits))),
            rates)
