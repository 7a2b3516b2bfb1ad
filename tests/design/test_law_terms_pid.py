"""The planar PID law term by term: all nine gains non-zero, an off-trim set-point and unequal
lever arms, stepped sample by sample through the Controller interface against a hand
computation of the module's law (errors, forward-Euler integrators, the exact inverse of
``F1 + F2 = T``, ``F2 L2 - F1 L1 = M``), saturation and conditional anti-windup."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from recoilctl.design.laws.pid import PIDSettings, planar_pid
from recoilctl.ocp.plants import planar3dof
from recoilctl.ocp.plants.trim import operating_point

RATE_HZ = 250.0
L1, L2 = 0.11, 0.14  # unequal arms [m], so that swapping them shows
MODEL = planar3dof.build(dataclasses.replace(planar3dof.Planar3DofParams(), L1=L1, L2=L2))
OP = operating_point(MODEL)
GAINS = {"kp_theta": 2.1, "ki_theta": 0.7, "kd_theta": 0.42, "kp_x": 0.48, "ki_x": 0.13,
         "kd_x": 0.51, "kp_y": 19.6, "ki_y": 3.1, "kd_y": 10.5}
SETPOINT = {"theta": 0.02, "x": 0.3, "y": -0.2}
RATES = {"theta": "theta_dot", "x": "x_dot", "y": "y_dot"}

# Measured states of five samples [m, rad, m/s, rad/s]: every error and rate non-zero.
SAMPLES = [
    {"x": 0.10, "y": 0.05, "theta": 0.030, "x_dot": 0.20, "y_dot": -0.10, "theta_dot": 0.50},
    {"x": 0.12, "y": 0.04, "theta": -0.010, "x_dot": 0.25, "y_dot": -0.30, "theta_dot": -0.40},
    {"x": 0.18, "y": -0.02, "theta": -0.050, "x_dot": -0.10, "y_dot": 0.20, "theta_dot": 0.10},
    {"x": 0.21, "y": -0.10, "theta": 0.070, "x_dot": 0.05, "y_dot": 0.40, "theta_dot": 0.90},
    {"x": 0.25, "y": -0.15, "theta": 0.000, "x_dot": -0.30, "y_dot": 0.00, "theta_dot": -0.20},
]


def state(sample: dict[str, float]) -> np.ndarray:
    x = np.asarray(OP.x, dtype=float).copy()
    for name, value in sample.items():
        x[MODEL.state_index(name)] = value
    return x


def hand_pid(sample, integral, *, u_min=None, u_max=None, anti_windup=False):
    """One sample of the module docstring's law, written out: command, next integrals
    (theta, x, y) and the pitch command."""
    e = {a: sample[a] - SETPOINT[a] for a in RATES}
    effort = {a: GAINS[f"kp_{a}"] * e[a] + GAINS[f"ki_{a}"] * integral[i]
              + GAINS[f"kd_{a}"] * sample[RATES[a]] for i, a in enumerate(RATES)}
    thrust = OP.u[0] + OP.u[1] - effort["y"]
    torque = -effort["theta"] + effort["x"]
    u_raw = np.array([(thrust * L2 - torque) / (L1 + L2), (thrust * L1 + torque) / (L1 + L2)])
    u = u_raw if u_min is None else np.minimum(np.maximum(u_raw, u_min), u_max)
    clipped = not np.array_equal(u, u_raw)
    step = np.array([e[a] for a in RATES]) / RATE_HZ
    z_next = integral if (anti_windup and clipped) else integral + step
    pitch = SETPOINT["theta"] + effort["x"] / GAINS["kp_theta"]
    return u, z_next, pitch, clipped


def test_every_gain_against_the_hand_law_sample_by_sample():
    ctrl = planar_pid(MODEL, OP, gains=GAINS, rate_hz=RATE_HZ, setpoint=SETPOINT)
    assert [s.name for s in ctrl.internal_states] == ["int_theta", "int_x", "int_y"]
    z = ctrl.initial_internal()
    z_hand = np.zeros(3)
    for k, sample in enumerate(SAMPLES):
        x = state(sample)
        want_u, want_z, want_pitch, _ = hand_pid(sample, z_hand)
        np.testing.assert_allclose(ctrl.attitude_command(x, z), [want_pitch], rtol=1e-12)
        u, z = ctrl.step(k / RATE_HZ, x, z)
        np.testing.assert_allclose(u, want_u, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(z, want_z, rtol=1e-12, atol=1e-15)
        z_hand = want_z


@pytest.mark.parametrize("anti_windup", [False, True])
def test_saturation_and_conditional_anti_windup_against_the_hand_law(anti_windup):
    """Bounds tight enough that samples 0, 3 and 4 clip and 1, 2 do not: the command is the
    hand law's clipped, and with anti-windup the integrals hold exactly on clipped samples."""
    u_min, u_max = np.array([8.5, 6.0]), np.array([10.6, 14.0])
    model = dataclasses.replace(MODEL, u_min=u_min, u_max=u_max)
    ctrl = planar_pid(model, OP, gains=GAINS, rate_hz=RATE_HZ, setpoint=SETPOINT,
                      settings=PIDSettings(saturate=True, anti_windup=anti_windup))
    z = ctrl.initial_internal()
    z_hand = np.zeros(3)
    pattern = []
    for k, sample in enumerate(SAMPLES):
        want_u, want_z, _, clipped = hand_pid(sample, z_hand, u_min=u_min, u_max=u_max,
                                             anti_windup=anti_windup)
        pattern.append(clipped)
        u, z = ctrl.step(k / RATE_HZ, state(sample), z)
        np.testing.assert_allclose(u, want_u, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(z, want_z, rtol=1e-12, atol=1e-15)
        z_hand = want_z
    assert pattern == [True, False, False, True, True]
