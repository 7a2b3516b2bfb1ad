"""The autopilot cascade term by term: every PX4 and ArduPilot parameter of an axis non-zero
(attitude P, rate P, I with a limit that is reached, D, FF, K, every filter), the height loop,
a rate set-point held between attitude-loop samples and, on ``quad3d``, the attitude error and
the yaw torque low-pass. Each is stepped sample by sample through the Controller interface
against the equations written out here. ArduPilot: the firmware's own recursions (the
``INS_GYRO_FILTER`` biquad at the IMU rate on each loop sample's held rate, ``AC_PID``'s target,
error and derivative alpha filters at the loop rate, the integrator clamped at IMAX, the rate
target the attitude loop left on the previous tick). PX4: the firmware's own recursions at the IMU rate (the gyro biquad, the
backward difference of the filtered rate through the D alpha filter, each loop sample's rate
held over its IMU samples), the integrator's factor, clamp and freeze on the allocation's
unallocated torque, the yaw torque's alpha filter. The command is mixed through the torque
scale and mixer in closed form."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from recoilctl.design.autopilot.allocation import airframe
from recoilctl.design.autopilot.cascade import cascade
from recoilctl.design.autopilot.cascade_settings import CascadeSettings
from recoilctl.design.autopilot.px4_allocation import px4_allocate, px4_normalised_mix
from recoilctl.ocp.plants import planar3dof, quad3d
from recoilctl.ocp.plants.trim import operating_point

RATE_HZ = 250.0
DT = 1.0 / RATE_HZ
SQRT2 = math.sqrt(2.0)
HEIGHT = {"kp_z": 2.0, "kd_z": 3.0}

PLANAR = planar3dof.build()
PLANAR_OP = operating_point(PLANAR)
PP = planar3dof.Planar3DofParams()
CT = PP.f_max / 2  # one rotor of a rotor pair [N]
TORQUE_SCALE = {"px4": 2 * SQRT2 * CT * PP.L1, "ardupilot": 2 * CT * PP.L1}  # [N m]
PLANAR_SP = {"theta": 0.02, "y": 0.3}
# theta [rad], theta_dot [rad/s], y [m], y_dot [m/s] of six samples.
PLANAR_SAMPLES = [(0.03, 0.5, 0.1, 0.2), (0.01, -0.4, 0.15, -0.3), (-0.05, 0.1, 0.2, 0.4),
                  (0.07, 0.9, 0.25, 0.0), (0.00, -0.2, 0.3, -0.1), (-0.02, 0.3, 0.35, 0.1)]

PX4_PITCH = {"MC_PITCH_P": 5.0, "MC_PITCHRATE_P": 0.12, "MC_PITCHRATE_I": 0.3,
             "MC_PITCHRATE_D": 0.004, "MC_PITCHRATE_FF": 0.05, "MC_PITCHRATE_K": 0.8,
             "MC_PR_INT_LIM": 0.0003, "IMU_GYRO_CUTOFF": 40.0, "IMU_DGYRO_CUTOFF": 20.0}
AP_PITCH = {"ATC_ANG_PIT_P": 4.5, "ATC_RAT_PIT_P": 0.135, "ATC_RAT_PIT_I": 0.3,
            "ATC_RAT_PIT_D": 0.0036, "ATC_RAT_PIT_FF": 0.04, "ATC_RAT_PIT_IMAX": 0.0001,
            "ATC_RAT_PIT_FLTT": 20.0, "ATC_RAT_PIT_FLTE": 10.0, "ATC_RAT_PIT_FLTD": 15.0,
            "INS_GYRO_FILTER": 30.0}


def wc(hz: float) -> float:
    return 2 * math.pi * hz


IMU_HZ = 2000.0
"""The IMU rate the cascade assumes at a 250 Hz rate loop [Hz]: eight samples a loop sample."""


class Px4Axis:
    """One PX4 rate axis as the firmware runs it (module docstring); ``s`` is the state the
    cascade shares with it, the integral."""

    def __init__(self, v: dict[str, float], *, tq_cutoff: float = 0.0):
        self.v, self.tq = v, tq_cutoff
        self.w1 = self.w2 = self.y_prev = self.alpha = self.torque = 0.0
        self.s = np.zeros(1)
        om = math.tan(math.pi * v["GYRO"] / IMU_HZ)
        c = 1 + SQRT2 * om + om * om
        self.b = (om * om / c, 2 * om * om / c, om * om / c)
        self.a = (2 * (om * om - 1) / c, (1 - SQRT2 * om + om * om) / c)
        self.d_alpha = (1 / IMU_HZ) / (1 / IMU_HZ + 1 / wc(v["DGYRO"]))

    def step(self, r: float, w: float) -> float:
        """The sample's torque; :meth:`integrate` then updates the integral."""
        v = self.v
        for _ in range(round(IMU_HZ / RATE_HZ)):
            w0 = w - self.a[0] * self.w1 - self.a[1] * self.w2
            y = self.b[0] * w0 + self.b[1] * self.w1 + self.b[2] * self.w2
            self.w2, self.w1 = self.w1, w0
            self.alpha += self.d_alpha * ((y - self.y_prev) * IMU_HZ - self.alpha)
            self.y_prev = y
        eps = r - y
        self.eps = eps
        out = v["K"] * v["P"] * eps + self.s[0] - v["K"] * v["D"] * self.alpha + v["FF"] * r
        if self.tq:
            self.torque += DT / (DT + 1 / wc(self.tq)) * (out - self.torque)
            out = self.torque
        return out

    def integrate(self, unallocated: float = 0.0) -> None:
        """The integral's update, frozen in the direction the allocation could not fly."""
        v, eps = self.v, self.eps
        if unallocated > np.finfo(np.float32).eps:
            eps = min(eps, 0.0)
        elif unallocated < -np.finfo(np.float32).eps:
            eps = max(eps, 0.0)
        factor = max(0.0, 1 - (eps / math.radians(400)) ** 2)
        self.s[0] = min(max(self.s[0] + factor * v["K"] * v["I"] * eps * DT, -v["LIM"]),
                        v["LIM"])


class ArduPilotAxis:
    """One ArduPilot rate axis as the firmware runs it (module docstring); ``s`` is the state
    the cascade shares with it, the integral."""

    def __init__(self, v: dict[str, float]):
        self.v = v
        self.w1 = self.w2 = self.target = self.err = self.deriv = self.r_prev = 0.0
        self.s = np.zeros(1)
        om = math.tan(math.pi * v["GYRO"] / IMU_HZ)
        c = 1 + SQRT2 * om + om * om
        self.b = (om * om / c, 2 * om * om / c, om * om / c)
        self.a = (2 * (om * om - 1) / c, (1 - SQRT2 * om + om * om) / c)
        self.alpha = {k: DT / (DT + 1 / wc(v[k])) for k in ("FLTT", "FLTE", "FLTD")}

    def step(self, r: float, w: float) -> float:
        """The sample's torque from the rate target ``r`` the attitude loop computes this
        tick (the rate loop takes the previous tick's) and the held rate ``w``."""
        v, a = self.v, self.alpha
        for _ in range(round(IMU_HZ / RATE_HZ)):
            w0 = w - self.a[0] * self.w1 - self.a[1] * self.w2
            y = self.b[0] * w0 + self.b[1] * self.w1 + self.b[2] * self.w2
            self.w2, self.w1 = self.w1, w0
        self.target += a["FLTT"] * (self.r_prev - self.target)
        last = self.err
        self.err += a["FLTE"] * ((self.target - y) - self.err)
        self.deriv += a["FLTD"] * ((self.err - last) / DT - self.deriv)
        self.s[0] = min(max(self.s[0] + v["I"] * self.err * DT, -v["IMAX"]), v["IMAX"])
        self.r_prev = r
        return v["P"] * self.err + v["D"] * self.deriv + self.s[0] + v["FF"] * self.target


def px4_terms(v: dict[str, float], att: str, rate: str, lim: str) -> dict[str, float]:
    return {"ATT": v[att], **{t: v[rate + t] for t in ("P", "I", "D", "FF", "K")},
            "LIM": v[lim], "GYRO": v["IMU_GYRO_CUTOFF"], "DGYRO": v["IMU_DGYRO_CUTOFF"]}


def planar_state(theta, theta_dot, y, y_dot) -> np.ndarray:
    x = np.asarray(PLANAR_OP.x, float).copy()
    for name, value in (("theta", theta), ("theta_dot", theta_dot), ("y", y), ("y_dot", y_dot)):
        x[PLANAR.state_index(name)] = value
    return x


def planar_command(torque_n: float, theta: float, y: float, y_dot: float, autopilot: str
                   ) -> np.ndarray:
    """Tilt-compensated height PD and F1 + F2 = T, L2 F2 - L1 F1 = G_tau torque."""
    trim = float(np.sum(PLANAR_OP.u))
    mass = trim / PP.g
    thrust = (trim - mass * (HEIGHT["kp_z"] * (y - PLANAR_SP["y"]) + HEIGHT["kd_z"] * y_dot)
              ) / math.cos(theta)
    moment = TORQUE_SCALE[autopilot] * torque_n
    return np.array([(thrust * PP.L2 - moment) / (PP.L1 + PP.L2),
                     (thrust * PP.L1 + moment) / (PP.L1 + PP.L2)])


@pytest.mark.parametrize("autopilot, values, divider", [
    ("px4", PX4_PITCH, 1), ("px4", PX4_PITCH, 2), ("ardupilot", AP_PITCH, 1),
    ("ardupilot", AP_PITCH, 2)])
def test_planar_pitch_axis_every_term_by_hand(autopilot, values, divider):
    ctrl = cascade(PLANAR, PLANAR_OP, rate_hz=RATE_HZ, setpoint=PLANAR_SP,
                   settings=CascadeSettings(autopilot=autopilot, values=values, **HEIGHT,
                                            attitude_rate_hz=RATE_HZ / divider))
    names = [s.name for s in ctrl.internal_states]
    if autopilot == "px4":
        terms = px4_terms(values, "MC_PITCH_P", "MC_PITCHRATE_", "MC_PR_INT_LIM")
        hand, integral, limit = Px4Axis(terms), 0, terms["LIM"]
        shared = [names.index("pitch_integrator")]
        assert len(names) == 4 + (divider > 1)  # the gyro chain's three modes, the integral
    else:
        terms = {"ATT": values["ATC_ANG_PIT_P"], "GYRO": values["INS_GYRO_FILTER"],
                 **{k[len("ATC_RAT_PIT_"):]: values[k] for k in values
                    if k.startswith("ATC_RAT_PIT_")}}
        hand, integral, limit = ArduPilotAxis(terms), 0, terms["IMAX"]
        shared = [names.index("pitch_integrator")]
        # the gyro biquad's two modes, the target, error and derivative filters, the integral
        assert len(names) == 6 + (divider > 1)
    z = ctrl.initial_internal()
    clamped = []
    r = 0.0
    for k, (theta, theta_dot, y, y_dot) in enumerate(PLANAR_SAMPLES):
        if k % divider == 0:
            r = terms["ATT"] * (PLANAR_SP["theta"] - theta)
        want = planar_command(hand.step(r, theta_dot), theta, y, y_dot, autopilot)
        if autopilot == "px4":
            hand.integrate()
        u, z = ctrl.step(k * DT, planar_state(theta, theta_dot, y, y_dot), z)
        np.testing.assert_allclose(u, want, rtol=1e-9)
        np.testing.assert_allclose(z[shared], hand.s, rtol=1e-8, atol=1e-12)
        if divider > 1:
            assert z[-1] == pytest.approx(r, rel=1e-12)
        clamped.append(abs(hand.s[integral]) == limit)
    # The integral runs free at first and is then held at its limit.
    assert not clamped[0] and any(clamped)


QUAD = quad3d.build()
QUAD_OP = operating_point(QUAD)
QP = quad3d.Quad3dParams()
QUAD_CT = QP.k * QP.gamma_max
QUAD_SCALE = np.array([2 * QUAD_CT * QP.L, 2 * QUAD_CT * QP.L, 4 * QUAD_CT * QP.b / QP.k])
QUAD_SP = {"phi": 0.02, "theta": -0.03, "psi": 0.1, "z": 0.5}
PX4_QUAD = {"MC_ROLL_P": 6.0, "MC_PITCH_P": 5.0, "MC_YAW_P": 2.5,
            "MC_ROLLRATE_P": 0.14, "MC_ROLLRATE_I": 0.25, "MC_ROLLRATE_D": 0.003,
            "MC_ROLLRATE_FF": 0.02, "MC_ROLLRATE_K": 1.1, "MC_RR_INT_LIM": 0.3,
            "MC_PITCHRATE_P": 0.12, "MC_PITCHRATE_I": 0.3, "MC_PITCHRATE_D": 0.004,
            "MC_PITCHRATE_FF": 0.05, "MC_PITCHRATE_K": 0.8, "MC_PR_INT_LIM": 0.0012,
            "MC_YAWRATE_P": 0.2, "MC_YAWRATE_I": 0.1, "MC_YAWRATE_D": 0.002,
            "MC_YAWRATE_FF": 0.03, "MC_YAWRATE_K": 0.9, "MC_YR_INT_LIM": 0.3,
            "IMU_GYRO_CUTOFF": 40.0, "IMU_DGYRO_CUTOFF": 20.0, "MC_YAW_TQ_CUTOFF": 5.0}
# phi, theta, psi [rad], p, q, r [rad/s], z [m], z_dot [m/s] of six samples; the last is
# yawed more than half a turn from the set-point, where the error takes the shorter way.
QUAD_SAMPLES = [(0.10, -0.20, 0.30, 0.5, -0.3, 0.2, 0.1, 0.3),
                (-0.15, 0.25, -0.10, -0.8, 0.6, -0.4, 0.6, -0.2),
                (0.30, 0.05, 1.20, 1.5, 0.9, 0.7, 0.0, 0.0),
                (0.02, -0.03, 0.10, 0.0, 0.0, 0.0, 0.5, 0.0),
                (-0.05, 0.10, -0.40, -0.2, 0.4, 1.0, 0.3, 0.5),
                (0.04, 0.02, -3.10, 0.1, -0.2, 0.3, 0.4, 0.1)]


def quad_rows(thrust: float, tau: np.ndarray) -> np.ndarray:
    """Eq. (2.28)'s mixer (corrected) inverted row by row [rad^2/s^2]."""
    base = thrust / (4 * QP.k)
    roll, pitch, yaw = tau[0] / (2 * QP.k * QP.L), tau[1] / (2 * QP.k * QP.L), tau[2] / (4 * QP.b)
    return np.array([base + roll + yaw, base - pitch - yaw, base - roll + yaw, base + pitch - yaw])


def quad_allocated(thrust: float, torque_n: np.ndarray) -> np.ndarray:
    """The normalised command through PX4's allocation (``px4_allocate``, MC_AIRMODE 0) on
    quad3d's '+' (PX4's rotor i is quad3d's rotor i; FRD signs 1, -1, -1; a unit of thrust
    4 CT N), each rotor's output times CT over k [rad^2/s^2]."""
    mix, _ = px4_normalised_mix(airframe(QUAD).rotors)
    c = np.r_[torque_n * [1.0, -1.0, -1.0], 0.0, 0.0, -thrust / (4 * QUAD_CT)]
    return px4_allocate(mix, c).output * QUAD_CT / QP.k


def px4_rate_setpoint(phi: float, theta: float, psi: float) -> np.ndarray:
    """PX4's rate set-point (``AttitudeControl::update``) with scipy's rotations: the tilt
    first (the shortest rotation of the body z axis onto the set-point's), then the yaw
    weight's share of the remaining yaw, the yaw gain over the weight, the rate limits."""
    w = 0.4
    q = Rotation.from_euler("ZYX", [psi, theta, phi])
    q_sp = Rotation.from_euler("ZYX", [QUAD_SP["psi"], QUAD_SP["theta"], QUAD_SP["phi"]])
    a, b = q.apply([0, 0, 1]), q_sp.apply([0, 0, 1])
    axis = np.cross(a, b)
    norm = np.linalg.norm(axis)
    tilt = Rotation.from_rotvec(axis / norm * math.atan2(norm, a @ b) if norm > 0 else axis)
    red = tilt * q
    delta = (red.inv() * q_sp).as_quat()  # x, y, z, w
    delta = delta * math.copysign(1.0, delta[3])
    qd = red * Rotation.from_rotvec([0.0, 0.0, 2 * w * math.atan2(delta[2], delta[3])])
    qe = (q.inv() * qd).as_quat()
    e = 2 * math.copysign(1.0, qe[3]) * qe[:3]
    gains = np.array([PX4_QUAD["MC_ROLL_P"], PX4_QUAD["MC_PITCH_P"], PX4_QUAD["MC_YAW_P"] / w])
    limit = np.radians([220.0, 220.0, 200.0])
    return np.clip(gains * e, -limit, limit)


def test_quad3d_three_axes_with_yaw_weighted_error_and_yaw_torque_lowpass_by_hand():
    ctrl = cascade(QUAD, QUAD_OP, rate_hz=RATE_HZ, setpoint=QUAD_SP,
                   settings=CascadeSettings(values=PX4_QUAD, **HEIGHT))
    axes = [Px4Axis(px4_terms(PX4_QUAD, "MC_ROLL_P", "MC_ROLLRATE_", "MC_RR_INT_LIM")),
            Px4Axis(px4_terms(PX4_QUAD, "MC_PITCH_P", "MC_PITCHRATE_", "MC_PR_INT_LIM")),
            Px4Axis(px4_terms(PX4_QUAD, "MC_YAW_P", "MC_YAWRATE_", "MC_YR_INT_LIM"),
                    tq_cutoff=PX4_QUAD["MC_YAW_TQ_CUTOFF"])]
    mix, _ = px4_normalised_mix(airframe(QUAD).rotors)
    trim = QP.k * float(np.sum(QUAD_OP.u))
    mass = trim / QP.g
    names = [s.name for s in ctrl.internal_states]
    shared = [names.index(f"{a}_integrator") for a in ("roll", "pitch", "yaw")]
    desaturated, left = [], []
    z = ctrl.initial_internal()
    for k, (phi, theta, psi, p, q, r, height, climb) in enumerate(QUAD_SAMPLES):
        x = np.asarray(QUAD_OP.x, float).copy()
        for name, value in zip(("phi", "theta", "psi", "p", "q", "r", "z", "z_dot"),
                               (phi, theta, psi, p, q, r, height, climb)):
            x[QUAD.state_index(name)] = value
        rate_sp = px4_rate_setpoint(phi, theta, psi)
        torque_n = np.array([a.step(sp, w) for a, sp, w in zip(axes, rate_sp, (p, q, r))])
        thrust = (trim - mass * (HEIGHT["kp_z"] * (height - QUAD_SP["z"])
                                 + HEIGHT["kd_z"] * climb)) / (math.cos(phi) * math.cos(theta))
        c = np.r_[torque_n * [1.0, -1.0, -1.0], 0.0, 0.0, -thrust / (4 * QUAD_CT)]
        flown = np.linalg.pinv(mix) @ px4_allocate(mix, c).output
        unallocated = (c[:3] - flown[:3]) * [1.0, -1.0, -1.0]
        for a, share in zip(axes, unallocated):
            a.integrate(share)
        u, z = ctrl.step(k * DT, x, z)
        linear = quad_rows(thrust, QUAD_SCALE * torque_n)
        np.testing.assert_allclose(u, quad_allocated(thrust, torque_n), rtol=1e-9)
        desaturated.append(not np.allclose(u, linear, rtol=1e-9, atol=0.0))
        left.append(bool(np.max(np.abs(unallocated)) > 1e-6))
        np.testing.assert_allclose(z[shared], np.concatenate([a.s for a in axes]), rtol=1e-8,
                                   atol=1e-12)
    # Samples 1 and 2 ask a rotor beyond gamma_max: PX4 desaturates and still flies every
    # torque whole (nothing unallocated, no integrator frozen); the rest is linear.
    assert desaturated == [False, True, True, False, False, False] and not any(left)
    assert abs(axes[1].s[0]) == PX4_QUAD["MC_PR_INT_LIM"]
