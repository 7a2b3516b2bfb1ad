"""ArduPilot's attitude controller from an absolute attitude set-point to the body-rate target
of the rate loop, sample by sample: ``AC_AttitudeControl::input_euler_angle_roll_pitch_yaw_rad``
(no yaw slew) and ``attitude_controller_run_quat``, as Copter 4.7 (the current stable release)
and 4.6 run them.

Written from ``libraries/AC_AttitudeControl/AC_AttitudeControl.cpp`` (ArduPilot/ardupilot, no
code copied), two revisions the index holds without their commit ids: for 4.7 the one with
``attitude_command_model`` and the parameter conversion "for 4.7" (Jan 2026); for 4.6 the one of
``AC_AttitudeControl.h`` @ 00f02a67266a (the seven-argument ``input_shaping_angle``). Its
constants are in that header (the angle loop's acceleration clips, the 30 deg thrust-error and
45 deg yaw-error angles, feed-forward on by default) and the defaults in ``var_info``
(``ATC_INPUT_TC`` 0.15 s, ``ATC_RATE_*_MAX`` 0). 4.7 renamed ``ATC_ACCEL_R/P/Y_MAX``
(110000, 110000, 27000 cdeg/s^2) to ``ATC_ACC_R/P/Y_MAX`` (1100, 1100, 270 deg/s^2); that, and
4.7.0's ``limit_total`` = true in the command model (the master revision read passes false;
without ``ATC_RATE_*_MAX`` the two agree), are taken from QGroundControl's 4.7 parameter remap
(``ArduCopterFirmwarePlugin.cc``) and from ports pinned to Copter-4.7.0, not from a
commit-pinned 4.7.0 tree; ArduPilot's own ``Tools/Frame_params/Holybro-X500v2-bdshot.param``
(``tests/data/ardupilot``) writes ``ATC_ACC_P_MAX 1651.67`` where its older copy wrote
``ATC_ACCEL_P_MAX 165167.5``.

Each sample, with the body attitude :math:`q_b` (AHRS) and the gyro the rate loop used:

1. The target attitude moves on by its rate: :math:`q_t \\leftarrow q_t \\otimes
   \\exp(\\omega_t \\Delta t)`, normalised; :math:`\\eta_t` are its Euler angles.
2. With ``ATC_RATE_FF_ENAB`` the Euler-rate targets are shaped per axis from the error
   :math:`\\mathrm{wrap}(\\eta_{d,i} - \\eta_{t,i})` with the Euler-axis acceleration limit
   (:mod:`~recoilctl.design.autopilot.ardupilot_shaping`): 4.7 by ``attitude_command_model``
   (the Euler-axis rate limit inside it; the target acceleration kept as a body vector), 4.6
   by ``input_shaping_angle``, then limited by ``ATC_RATE_*_MAX`` as body rates. They become
   the body rates :math:`\\omega_t`. Without feed-forward the target is the set-point and its
   rates are zero.
3. The error: the rotation that tilts the body's thrust axis onto the target's (its x and y
   components) and then the heading rotation that remains (z). The yaw error is limited to
   :math:`\\min(` ``inv_sqrt_controller`` :math:`(1/K_{P,\\dot\\psi}, K_\\psi,
   \\mathrm{clip}(a_\\psi/2, 10, 120\\ \\mathrm{deg/s^2})), 45^\\circ)`, the target rotated to
   match.
4. Per axis :math:`\\omega_i = ` ``sqrt_controller`` :math:`(e_i, K_i s_i,
   \\mathrm{clip}(a_i/2, \\underline a, \\overline a), \\Delta t)` (roll and pitch 40..720,
   yaw 10..120 deg/s^2; linear where :math:`a_i = 0`), limited by ``ATC_RATE_*_MAX``.
5. The feed-forward :math:`R(q_b^{-1} q_t)\\,\\omega_t` is added in full while the thrust error
   :math:`\\theta_e` is under 30 deg; up to 60 deg roll and pitch take it times
   :math:`s = 1 - (\\theta_e - 30^\\circ)/30^\\circ` and yaw blends to the gyro,
   :math:`\\omega_z \\leftarrow s\\,\\omega_z + (1 - s)\\,g_z`; beyond, the yaw rate is the gyro's
   and nothing is added. :math:`s` also scales the yaw rate PID's feed-forward.

Angles and rates are ArduPilot's: earth north-east-down, body forward-right-down, 3-2-1 Euler.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping

import numpy as np

from recoilctl.design.autopilot.ardupilot_filters import FLT_EPSILON
from recoilctl.design.autopilot.ardupilot_rotations import (ang_vel_to_euler_rate,
                                                            euler_rate_to_ang_vel,
                                                            from_axis_angle, from_euler,
                                                            inverse, multiply, normalize,
                                                            rotate, to_axis_angle, to_euler,
                                                            wrap_pi)
from recoilctl.design.autopilot.ardupilot_shaping import (ang_vel_limit, attitude_command_model,
                                                          euler_accel_limit,
                                                          input_shaping_angle,
                                                          inv_sqrt_controller, sqrt_controller)
from recoilctl.design.autopilot.cascade_settings import AP_DEFAULTS
from recoilctl.design.controller import ControllerError

RELEASES = ("4.7", "4.6")
"""The Copter releases modelled: 4.7 (the current stable one) and 4.6."""
_ACC_DEFAULTS = tuple(AP_DEFAULTS[f"ATC_ACC_{a}_MAX"] for a in "RPY")
ACCEL_NAMES = {"4.7": ("ATC_ACC_{}_MAX", 1.0, _ACC_DEFAULTS),
               "4.6": ("ATC_ACCEL_{}_MAX", 0.01, tuple(100.0 * v for v in _ACC_DEFAULTS))}
"""Each release's acceleration-limit parameters: name pattern, factor to deg/s^2, defaults."""
ATTITUDE_DEFAULTS = {"ATC_RATE_R_MAX": 0.0, "ATC_RATE_P_MAX": 0.0, "ATC_RATE_Y_MAX": 0.0,
                     "ATC_INPUT_TC": 0.15, "ATC_RATE_FF_ENAB": 1.0}
"""The attitude controller's other defaults beyond the angle P gains (rate limits [deg/s],
[s], flag)."""
ANGLE_ACCEL_CLIP = ((math.radians(40.0), math.radians(720.0)),) * 2 + \
    ((math.radians(10.0), math.radians(120.0)),)
"""``AC_ATTITUDE_ACCEL_{RP,Y}_CONTROLLER_{MIN,MAX}_RADSS`` [rad/s^2]."""
THRUST_ERROR_ANGLE = math.radians(30.0)
"""``AC_ATTITUDE_THRUST_ERROR_ANGLE_RAD``: above it yaw corrections are limited [rad]."""
YAW_MAX_ERROR_ANGLE = math.radians(45.0)
"""``AC_ATTITUDE_YAW_MAX_ERROR_ANGLE_RAD`` [rad]."""
UP = np.array([0.0, 0.0, -1.0])
"""The thrust direction in any body-fixed frame (``thrust_vector_up``)."""
_AXES = ("R", "P", "Y")


@dataclass(frozen=True)
class AttitudeSettings:
    """The attitude controller's parameters in SI units.

    Parameters
    ----------
    angle_p : tuple of float
        ``ATC_ANG_RLL_P``, ``ATC_ANG_PIT_P``, ``ATC_ANG_YAW_P`` [1/s].
    accel_max : tuple of float
        ``ATC_ACC_R/P/Y_MAX`` (4.6: ``ATC_ACCEL_R/P/Y_MAX``) [rad/s^2] (0: a linear angle loop,
        and 4.6's shaping unlimited, 4.7's at 1800 deg/s^2).
    rate_max : tuple of float
        ``ATC_RATE_R/P/Y_MAX`` [rad/s] (0: none).
    input_tc : float
        ``ATC_INPUT_TC`` [s].
    rate_ff : bool
        ``ATC_RATE_FF_ENAB``: the set-point is shaped and its rate fed forward.
    yaw_rate_p : float
        ``ATC_RAT_YAW_P`` [1/(rad/s)] (the yaw error limit).
    release : str
        ``"4.7"`` or ``"4.6"`` (:data:`RELEASES`): which shaping runs.
    """

    angle_p: tuple[float, float, float]
    accel_max: tuple[float, float, float]
    rate_max: tuple[float, float, float]
    input_tc: float
    rate_ff: bool
    yaw_rate_p: float
    release: str = "4.7"

    @classmethod
    def from_params(cls, values: Mapping[str, float], release: str = "4.7") -> "AttitudeSettings":
        """The settings from ArduPilot parameters as ``release`` names them; a missing one
        takes its default."""
        if release not in RELEASES:
            raise ControllerError(f"ArduPilot release must be one of {RELEASES} (got "
                                  f"{release!r})")
        pattern, to_deg, accel_defaults = ACCEL_NAMES[release]
        defaults = {**AP_DEFAULTS, **ATTITUDE_DEFAULTS,
                    **{pattern.format(a): v for a, v in zip(_AXES, accel_defaults)}}

        def get(name):
            return float(values.get(name, defaults[name]))
        for name in ("ATC_INPUT_TC",) + tuple(p.format(a) for p in (pattern, "ATC_RATE_{}_MAX")
                                              for a in _AXES):
            if get(name) < 0.0:
                raise ControllerError(f"{name} = {get(name)} must not be negative")
        return cls(angle_p=tuple(get(f"ATC_ANG_{a}_P") for a in ("RLL", "PIT", "YAW")),
                   accel_max=tuple(math.radians(to_deg * get(pattern.format(a))) for a in _AXES),
                   rate_max=tuple(math.radians(get(f"ATC_RATE_{a}_MAX")) for a in _AXES),
                   input_tc=get("ATC_INPUT_TC"), rate_ff=get("ATC_RATE_FF_ENAB") != 0.0,
                   yaw_rate_p=get("ATC_RAT_YAW_P"), release=release)


def angle_accel_limit(axis: int, accel_max: float) -> float:
    """The square-root angle controller's second-order limit of ``axis`` (0 roll, 1 pitch,
    2 yaw): half its acceleration limit ``accel_max`` within :data:`ANGLE_ACCEL_CLIP`
    [rad/s^2] (step 4 of the module docstring)."""
    low, high = ANGLE_ACCEL_CLIP[axis]
    return min(max(accel_max / 2.0, low), high)


def yaw_error_max(angle_p: float, rate_p: float, accel_max: float) -> float:
    """The heading error's limit [rad] (step 3 of the module docstring) for the yaw angle P
    [1/s], yaw rate P and yaw acceleration limit [rad/s^2]; infinite (no limit) when either
    gain is zero."""
    if abs(rate_p) < FLT_EPSILON or abs(angle_p) < FLT_EPSILON:
        return math.inf
    return min(inv_sqrt_controller(1.0 / rate_p, angle_p, angle_accel_limit(2, accel_max)),
               YAW_MAX_ERROR_ANGLE)


def thrust_vector_rotation(target: np.ndarray, body: np.ndarray) -> tuple[np.ndarray,
                                                                           np.ndarray, float]:
    """``thrust_vector_rotation_angles``: the thrust-axis correction quaternion, the error
    vector [rad] (x, y: the tilt; z: the heading that remains) and the thrust error angle
    [rad]."""
    target_up, body_up = rotate(target, UP), rotate(body, UP)
    cross = np.cross(body_up, target_up)
    angle = math.acos(min(max(float(body_up @ target_up), -1.0), 1.0))
    length = float(np.linalg.norm(cross))
    axis = UP if length < FLT_EPSILON or abs(angle) < FLT_EPSILON else cross / length
    axis = rotate(inverse(body), axis)
    correction = np.concatenate(([math.cos(angle / 2)], axis * math.sin(angle / 2)))
    tilt = to_axis_angle(correction)
    heading = to_axis_angle(multiply(multiply(inverse(correction), inverse(body)), target))
    return correction, np.array([tilt[0], tilt[1], heading[2]]), angle


class AttitudeController:
    """The attitude controller's state and its step (module docstring).

    Parameters
    ----------
    settings : AttitudeSettings
        Its parameters.
    dt : float
        Its step [s] (the loop's).

    Attributes
    ----------
    rate_target : numpy.ndarray
        The body-rate target it hands the rate loop (``_ang_vel_body_rads``) [rad/s].
    feedforward_scalar : float
        :math:`s` of the module docstring (scales the yaw rate feed-forward).
    thrust_error : float
        The angle between the target's and the body's thrust axes [rad].
    """

    def __init__(self, settings: AttitudeSettings, dt: float):
        self.settings, self.dt = settings, dt
        self.target = np.array([1.0, 0.0, 0.0, 0.0])
        self.euler_rate_target = np.zeros(3)
        self.ang_vel_target = np.zeros(3)
        self.ang_accel_target = np.zeros(3)
        self.rate_target = np.zeros(3)
        self.feedforward_scalar = 1.0
        self.thrust_error = 0.0

    def relax(self, body: np.ndarray, gyro: np.ndarray) -> None:
        """``relax_attitude_controllers``: the target onto the body attitude and rates."""
        self.target = np.array(body, float)
        self.ang_vel_target = np.array(gyro, float)
        self.ang_accel_target = np.zeros(3)
        self.euler_rate_target = ang_vel_to_euler_rate(self.target, self.ang_vel_target,
                                                       np.zeros(3))
        self.thrust_error = 0.0
        self.rate_target = np.array(gyro, float)

    def input_euler_angles(self, setpoint: np.ndarray, body: np.ndarray, gyro: np.ndarray,
                           angle_p_scale=(1.0, 1.0, 1.0)) -> np.ndarray:
        """One sample to the roll, pitch, yaw set-point [rad]: the new rate target [rad/s].

        Parameters
        ----------
        setpoint : numpy.ndarray
            Desired roll, pitch, yaw [rad].
        body : numpy.ndarray
            The AHRS attitude, body to earth quaternion.
        gyro : numpy.ndarray
            The body rates the rate loop used this sample [rad/s].
        angle_p_scale : sequence of float
            Multipliers on the angle P gains (``_angle_P_scale``).
        """
        s, dt = self.settings, self.dt
        self.target = normalize(multiply(self.target, from_axis_angle(self.ang_vel_target * dt)))
        euler = to_euler(self.target)
        if s.rate_ff and s.release == "4.7":
            self._command_model(setpoint, euler)
        elif s.rate_ff:
            accel = euler_accel_limit(self.target, np.array(s.accel_max))
            self.euler_rate_target = np.array([
                input_shaping_angle(wrap_pi(setpoint[i] - euler[i]), s.input_tc, accel[i],
                                    self.euler_rate_target[i], dt) for i in range(3)])
            rates = euler_rate_to_ang_vel(self.target, self.euler_rate_target)
            self.ang_vel_target = ang_vel_limit(rates, *s.rate_max)
            self.euler_rate_target = ang_vel_to_euler_rate(self.target, self.ang_vel_target,
                                                           self.euler_rate_target)
        else:
            self.target = from_euler(*setpoint)
            self.euler_rate_target = np.zeros(3)
            self.ang_vel_target = np.zeros(3)
            self.ang_accel_target = np.zeros(3)
        return self._run_quat(np.asarray(body, float), np.asarray(gyro, float), angle_p_scale)

    def _command_model(self, setpoint: np.ndarray, euler: np.ndarray) -> None:
        """4.7: the Euler-axis command model, its acceleration kept as a body vector."""
        s = self.settings
        accel = euler_accel_limit(self.target, np.array(s.accel_max))
        rate_max = euler_accel_limit(self.target, np.array(s.rate_max))
        euler_accel = ang_vel_to_euler_rate(self.target, self.ang_accel_target, np.zeros(3))
        for i in range(3):
            self.euler_rate_target[i], euler_accel[i] = attitude_command_model(
                wrap_pi(setpoint[i] - euler[i]), 0.0, self.euler_rate_target[i], euler_accel[i],
                abs(rate_max[i]), accel[i], s.input_tc, self.dt)
        self.ang_vel_target = euler_rate_to_ang_vel(self.target, self.euler_rate_target)
        self.ang_accel_target = euler_rate_to_ang_vel(self.target, euler_accel)

    def _limit_heading(self, error: np.ndarray, correction: np.ndarray,
                       body: np.ndarray) -> np.ndarray:
        s = self.settings
        error_max = yaw_error_max(s.angle_p[2], s.yaw_rate_p, s.accel_max[2])
        if abs(error[2]) > error_max:
            error = error.copy()
            error[2] = min(max(wrap_pi(error[2]), -error_max), error_max)
            heading = from_axis_angle(np.array([0.0, 0.0, error[2]]))
            self.target = multiply(multiply(body, correction), heading)
        return error

    def _run_quat(self, body: np.ndarray, gyro: np.ndarray, angle_p_scale) -> np.ndarray:
        s = self.settings
        correction, error, self.thrust_error = thrust_vector_rotation(self.target, body)
        error = self._limit_heading(error, correction, body)
        rate = np.zeros(3)
        for i in range(3):
            gain = s.angle_p[i] * angle_p_scale[i]
            if abs(s.accel_max[i]) >= FLT_EPSILON:
                rate[i] = sqrt_controller(error[i], gain, angle_accel_limit(i, s.accel_max[i]),
                                          self.dt)
            else:
                rate[i] = gain * error[i]
        rate = ang_vel_limit(rate, *s.rate_max)
        feedforward = rotate(multiply(inverse(body), self.target), self.ang_vel_target)
        self.feedforward_scalar = 1.0
        if self.thrust_error > 2.0 * THRUST_ERROR_ANGLE:
            rate[2] = gyro[2]
        elif self.thrust_error > THRUST_ERROR_ANGLE:
            scale = 1.0 - (self.thrust_error - THRUST_ERROR_ANGLE) / THRUST_ERROR_ANGLE
            self.feedforward_scalar = scale
            rate[:2] += feedforward[:2] * scale
            rate[2] = gyro[2] * (1.0 - scale) + (rate[2] + feedforward[2]) * scale
        else:
            rate += feedforward
        self.rate_target = rate
        return rate
