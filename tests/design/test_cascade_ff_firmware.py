"""``cascade-ff`` on the firmware (issue 25): the profile as the exported files carry it
(each autopilot's normalised units, FRD), added where the firmware adds it -- PX4: to the rate
controller's torque set-point (``vehicle_torque_setpoint``) before the allocator; ArduPilot: to
the rate PIDs' outputs before the mixer (``AC_AttitudeControl::actuator_*_sysid``, the
SystemID mode's mixer inputs) -- from the sample that holds the trigger time plus the row's
time, reproduces the ``cascade-ff`` controller's command sample by sample, the allocation's
saturation (with the profile in it) stopping both integrators alike."""

from __future__ import annotations

import math

import numpy as np
import pytest

from recoilctl.design.autopilot.allocation import wrench_matrix
from recoilctl.design.autopilot.ardupilot_firmware import ArduPilotLoops
from recoilctl.design.autopilot.cascade import FeedForward, cascade
from recoilctl.design.autopilot.cascade_settings import CascadeSettings
from recoilctl.design.autopilot.feedforward import in_autopilot_units, profile_csv
from recoilctl.design.autopilot.px4_firmware import Px4Loops
from recoilctl.ocp.plants.multirotor import MultirotorParams, build
from recoilctl.ocp.plants.trim import operating_point

MODEL = build(MultirotorParams(frame="quad-x"))
OP = operating_point(MODEL)
ATT = ("phi", "theta", "psi")
T = np.array([1.0, -1.0, -1.0])
RATE_HZ, IMU_HZ, LEAD = 250.0, 2000.0, 6
SHOT = 0.1013
"""A trigger off the sample grid (sample 25.3): row j holds from SHOT + (j - LEAD)/f."""
VALUES = {"px4": {"MC_ROLLRATE_I": 0.5, "MC_RR_INT_LIM": 0.05, "MC_PITCHRATE_I": 0.5,
                  "MC_PR_INT_LIM": 0.05, "MC_YAW_TQ_CUTOFF": 3.0},
          "ardupilot": {"ATC_RAT_RLL_IMAX": 0.05, "ATC_RAT_PIT_IMAX": 0.05,
                        "ATC_RATE_FF_ENAB": 0.0}}
"""Low integrator limits; PX4's yaw torque low-pass on (the profile bypasses it); ArduPilot
without input shaping (the cascade's target at rest)."""


def _frd_quaternion(euler):
    c, s = np.cos(np.asarray(euler) / 2), np.sin(np.asarray(euler) / 2)
    q = np.array([c[0] * c[1] * c[2] + s[0] * s[1] * s[2], s[0] * c[1] * c[2] - c[0] * s[1] * s[2],
                  c[0] * s[1] * c[2] + s[0] * c[1] * s[2], c[0] * c[1] * s[2] - s[0] * s[1] * c[2]])
    return q * np.array([1.0, 1.0, -1.0, -1.0])


def _rows(text):
    lines = [ln for ln in text.splitlines() if ln and not ln.startswith("#")][1:]
    return np.array([[float(v) for v in ln.split(",")] for ln in lines])


@pytest.mark.parametrize("autopilot", ["px4", "ardupilot"])
def test_the_exported_profile_added_at_the_firmwares_injection_point_is_cascade_ff(autopilot):
    cascade_values = {k: v for k, v in VALUES[autopilot].items() if k != "ATC_RATE_FF_ENAB"}
    settings = CascadeSettings(autopilot=autopilot, values=cascade_values)
    base = cascade(MODEL, OP, settings=settings, rate_hz=RATE_HZ)
    rng = np.random.default_rng(5)
    profile = np.zeros((40, 4))
    profile[:, 1:] = rng.normal(0.0, 0.4, (40, 3))  # strong enough to saturate the allocation
    ff = FeedForward(rate_hz=RATE_HZ, lead=LEAD, values=profile, shots=(SHOT,))
    ctrl = cascade(MODEL, OP, settings=settings, rate_hz=RATE_HZ, kind="cascade-ff",
                   feedforward=ff)
    rows = _rows(profile_csv(in_autopilot_units(ff, base, wrench_matrix(base.frame, autopilot)),
                             rate_hz=RATE_HZ, lead=LEAD, axes=base.frame.axes,
                             autopilot=autopilot))
    params = {**cascade_values, **VALUES[autopilot]}
    m = round(IMU_HZ / RATE_HZ)
    if autopilot == "px4":
        loops = Px4Loops(params, imu_rate_hz=IMU_HZ, rate_hz=RATE_HZ, attitude_rate_hz=RATE_HZ)
    else:
        loops = ArduPilotLoops(params, IMU_HZ, RATE_HZ)
    signs = np.asarray(ctrl.frame.signs, float)
    z, played, saturated, worst, peak = ctrl.initial_internal(), set(), 0, 0.0, 0.0
    for k in range(60):
        t = k / RATE_HZ
        ramp = min(max((k - 3) / 10.0, 0.0), 1.0)
        attitude = ramp * 0.1 * np.array([math.sin(7 * t), math.cos(5 * t) - 1, math.sin(3 * t)])
        rate = ramp * np.array([0.7 * math.cos(7 * t), -0.5 * math.sin(5 * t),
                                0.3 * math.cos(3 * t)])
        x = np.asarray(OP.x, float).copy()
        for name, value in zip(ATT + ("p", "q", "r"), np.r_[attitude, rate]):
            x[MODEL.state_index(name)] = value
        n_cmd, z = ctrl.normalised(t, x, z)
        unallocated = ctrl.unallocated(n_cmd)
        saturated += bool(np.max(np.abs(unallocated)) > 1e-6)
        gyro = np.tile(T * rate, (m, 1))
        if autopilot == "px4":
            fw = loops.step(_frd_quaternion(attitude), gyro, _frd_quaternion((0.0, 0.0, 0.0)),
                            unallocated=signs * unallocated)
        else:
            fw = loops.step(T * attitude, gyro, np.zeros(3),
                            limits=tuple(np.abs(unallocated) > np.finfo(np.float32).eps))
        inside = np.flatnonzero((SHOT + rows[:, 0] <= t + 1e-9)
                                & (t + 1e-9 < SHOT + rows[:, 0] + 1 / RATE_HZ))
        if inside.size:
            played.add(int(inside[0]))
            fw = fw + rows[inside[0], 2:]
        worst = max(worst, float(np.max(np.abs(signs * n_cmd[1:] - fw))))
        peak = max(peak, float(np.max(np.abs(fw))))
    assert played == set(range(len(rows)))
    assert saturated > 3
    assert worst < 1e-8 * peak
