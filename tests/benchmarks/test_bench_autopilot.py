"""The autopilot replay benchmark's harness: the plant's FLU/Z-Y-X state as PX4's and
ArduPilot's quaternions, Euler angles and gyro, against closed forms on pure rotations, the
plant's own rotation matrix and the quaternion kinematics; the cascade against PX4's loops to
rounding where they are the same law (rate P only, filters off, ``MC_YAW_WEIGHT`` 1, the
updates in one order); the agreement of Eq. (2) by hand; the table naming every case. The
cascade's fidelity itself (the issue's 1 % target) is what the benchmark reports, not tested."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from recoilctl.benchmarks import bench_autopilot as bench
from recoilctl.benchmarks.verb import BENCHMARKS
from recoilctl.design.autopilot.ardupilot_rotations import from_euler, to_euler
from recoilctl.ocp.plants.multirotor import build
from recoilctl.ocp.plants.quad3d import rotation_zyx
from recoilctl.ocp.plants.trim import operating_point

T = np.diag([1.0, -1.0, -1.0])
ANGLE = 0.7
"""A rotation large enough that a sine is not its angle [rad]."""


def _matrix(q: np.ndarray) -> np.ndarray:
    """The rotation matrix of a unit Hamilton quaternion (w, x, y, z)."""
    w, x, y, z = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    w1, x1, y1, z1 = a
    w2, x2, y2, z2 = b
    return np.array([w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2, w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
                     w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2, w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2])


@pytest.mark.parametrize("axis, expected", [
    # Roll about forward, the same axis in FLU and FRD: (cos, sin, 0, 0).
    (0, (math.cos(ANGLE / 2), math.sin(ANGLE / 2), 0.0, 0.0)),
    # Pitch about left (nose down) is a negative pitch about right: (cos, 0, -sin, 0).
    (1, (math.cos(ANGLE / 2), 0.0, -math.sin(ANGLE / 2), 0.0)),
    # Yaw about up (to the left) is a negative yaw about down: (cos, 0, 0, -sin).
    (2, (math.cos(ANGLE / 2), 0.0, 0.0, -math.sin(ANGLE / 2))),
])
def test_pure_rotations_in_the_firmwares_frames(axis, expected):
    """Each pure rotation as PX4's FRD-to-NED quaternion and ArduPilot's 3-2-1 angles (the
    angle, its sign turned on pitch and yaw), and a body rate about that axis in FRD."""
    euler = np.zeros(3)
    euler[axis] = ANGLE
    np.testing.assert_allclose(bench.frd_quaternion(euler), expected, rtol=0, atol=1e-15)
    sign = 1.0 if axis == 0 else -1.0
    np.testing.assert_allclose(bench.ned_euler(euler), sign * euler, rtol=0, atol=0)
    np.testing.assert_allclose(from_euler(*bench.ned_euler(euler)), expected, atol=1e-15)
    rate = np.zeros(3)
    rate[axis] = 1.3
    np.testing.assert_allclose(bench.frd(rate), sign * rate, rtol=0, atol=0)


@pytest.mark.parametrize("euler", [(ANGLE, 0.0, 0.0), (0.0, ANGLE, 0.0), (0.0, 0.0, ANGLE),
                                   (0.3, -0.5, 2.0), (-1.1, 0.4, -2.9)])
def test_quaternion_is_the_plants_rotation_turned_half_a_turn_about_x(euler):
    """Eq. (1) against the plant's own R = Rz Ry Rx (``quad3d.rotation_zyx``): the FRD-to-NED
    rotation of the PX4 quaternion is T R T, and ArduPilot's Euler angles of it are
    ``ned_euler``'s."""
    r = np.array(rotation_zyx(*euler), float)
    q = bench.frd_quaternion(np.array(euler))
    np.testing.assert_allclose(_matrix(q), T @ r @ T, rtol=0, atol=1e-14)
    np.testing.assert_allclose(to_euler(q), bench.ned_euler(euler), rtol=0, atol=1e-13)


def test_gyro_is_the_rate_of_the_quaternion():
    """Along the random trajectory the FRD gyro is what turns the FRD quaternion:
    dq/dt = q (0, omega) / 2, by central differences of ``frd_quaternion`` (to the
    difference's O(h^2))."""
    t, h = np.array([0.4, 1.1, 2.3, 3.7]), 1e-5
    angles, rates = bench.random_attitude(t)
    plus, _ = bench.random_attitude(t + h)
    minus, _ = bench.random_attitude(t - h)
    assert np.min(np.max(np.abs(rates), axis=0)) > 0.3
    for k in range(len(t)):
        q = bench.frd_quaternion(angles[k])
        dq = (bench.frd_quaternion(plus[k]) - bench.frd_quaternion(minus[k])) / (2 * h)
        np.testing.assert_allclose(dq, 0.5 * _qmul(q, np.r_[0.0, bench.frd(rates[k])]),
                                   rtol=0, atol=1e-8)


def test_agreement_by_hand():
    """Eq. (2): per axis the largest difference over the firmware's largest magnitude."""
    cascade = np.array([[1.0, 0.0, 2.0], [0.5, -1.0, 0.0]])
    firmware = np.array([[0.8, 0.1, 2.0], [0.5, -2.0, 1.0]])
    np.testing.assert_allclose(bench.agreement(cascade, firmware), [0.2 / 0.8, 0.5, 0.5],
                               rtol=1e-15)


P_ONLY = {**bench.PX4_VALUES, "IMU_GYRO_CUTOFF": 0.0, "IMU_DGYRO_CUTOFF": 0.0,
          "MC_YAW_TQ_CUTOFF": 0.0,
          **{f"MC_{a}RATE_{t}": 0.0 for a in ("ROLL", "PITCH", "YAW") for t in "ID"},
          **{f"MC_{a}RATE_FF": 0.0 for a in ("ROLL", "PITCH", "YAW")}}
"""PX4's rate P (times K, 1.1, 0.95, 1.2) alone, every filter off: no internal state, so the
cascade's and the firmware's updates are in one order."""
SAME_LAW = {"MC_YAW_WEIGHT": 1.0,
            **{f"MC_{a}RATE_MAX": 2000.0 for a in ("ROLL", "PITCH", "YAW")}}
"""The firmware's attitude error made the full quaternion error, its rate limits out of reach
(the set-points stay under 200 deg/s, the integrator factor's 400 deg/s does not enter)."""


@pytest.fixture(scope="module")
def plant():
    model = build(bench.VEHICLE)
    return model, operating_point(model)


@pytest.mark.parametrize("case", [c for c in bench.CASES if c.autopilot == "px4"],
                         ids=lambda c: c.name)
@pytest.mark.parametrize("rate_hz", bench.RATES_HZ)
def test_cascade_equals_px4_on_the_same_law(plant, case, rate_hz):
    """Rate P only, filters off: the cascade's torque (FRD) equals PX4's to 1e-6 of its peak on
    every PX4 case's states (the attitude loop at 50 Hz included, and v1.18 where the
    set-point is constant, so that its reference model stays at rest), at PX4's own yaw
    weight and rate limits and with SAME_LAW's on both sides; the cascade at PX4's yaw weight
    against a firmware at 1 differs by more than 1 %."""
    model, op = plant
    releases = ("v1.17",) if case.setpoint is not None else bench.RELEASES["px4"]
    for values in (P_ONLY, {**P_ONLY, **SAME_LAW}):
        same = dataclasses.replace(case, values=values)
        flight = bench.fly(same, rate_hz, model=model, op=op, quick=True)
        assert np.min(np.max(np.abs(flight.torque), axis=0)) > 0.02
        for row in bench.compare(same, rate_hz, model=model, op=op, quick=True):
            if row["release"] in releases:
                assert max(row["agreement"].values()) < 1e-6, row
    flight = bench.fly(dataclasses.replace(case, values=P_ONLY), rate_hz, model=model, op=op,
                       quick=True)
    firmware, _ = bench.px4_torque(flight, {**P_ONLY, **SAME_LAW}, rate_hz=rate_hz,
                                   attitude_rate_hz=case.attitude_rate_hz, release="v1.17")
    assert max(bench.agreement(flight.torque, firmware)) > 0.01


@pytest.fixture(scope="module")
def quick():
    return bench.run(quick=True)


def test_table_names_every_case(quick):
    """One row per autopilot, release, case and rate, each with its samples (the case's
    length times the rate); the random cases' integrators at their limit on a fifth of the
    samples or more (on PX4 roll and pitch: yaw's freezes on the allocator's status); the
    table prints every row, its agreement in per cent."""
    assert "autopilot" in BENCHMARKS
    rows = {(r["autopilot"], r["release"], r["case"], r["rate_hz"]): r for r in quick["cases"]}
    assert set(rows) == {(c.autopilot, release, c.name, rate) for c in bench.CASES
                         for release in bench.RELEASES[c.autopilot] for rate in bench.RATES_HZ}
    table = bench.format_table(quick).splitlines()
    for c in bench.CASES:
        for release in bench.RELEASES[c.autopilot]:
            for rate in bench.RATES_HZ:
                row = rows[(c.autopilot, release, c.name, rate)]
                assert row["samples"] == round(c.quick_seconds * rate)
                if c.flight == "random":
                    # PX4 gives up yaw first when the motors saturate, and its yaw
                    # integrator freezes on the allocator's status: roll and pitch saturate.
                    axes = ("roll", "pitch") if c.autopilot == "px4" else bench.AXES
                    assert min(row["integrator_at_limit"][a] for a in axes) >= 0.2
                printed = [line for line in table if line.startswith(
                    f"{c.autopilot:<11}{release:<9}{c.name:<52}{rate:>5.0f} Hz")]
                assert len(printed) == 1
                cells = printed[0].split("%")[:3]
                np.testing.assert_allclose(
                    [float(x.split()[-1]) for x in cells],
                    [100 * row["agreement"][a] for a in bench.AXES], atol=0.05)
