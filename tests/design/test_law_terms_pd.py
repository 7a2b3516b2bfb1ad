"""The quadcopter PD law (thesis Eq. (2.61)-(2.64), corrected as in ``ocp/ERRATA.md``) term by
term: every gain non-zero, a tilted, spinning, climbing vehicle away from an off-trim set-point,
stepped sample by sample through the Controller interface against the per-rotor rows written
out by hand, and the clipping to ``[0, gamma_max]``."""

from __future__ import annotations

import math

import numpy as np

from recoilctl.design.laws.pd import quad_pd
from recoilctl.ocp.plants import quad3d
from recoilctl.ocp.plants.trim import operating_point

P = quad3d.Quad3dParams()
MODEL = quad3d.build(P)
OP = operating_point(MODEL)
RATE_HZ = 250.0
GAINS = {"kp": 3.0, "kd": 4.0, "kp_z": 2.0, "kd_z": 3.0}
SETPOINT = {"phi": 0.01, "theta": -0.02, "psi": 0.05, "z": 0.4}

# Attitude [rad], body rates [rad/s], height [m] and climb [m/s] of four samples.
SAMPLES = [
    {"phi": 0.10, "theta": -0.20, "psi": 0.30, "p": 0.5, "q": -0.3, "r": 0.2, "z": 0.1,
     "z_dot": 0.3},
    {"phi": -0.15, "theta": 0.25, "psi": -0.10, "p": -0.8, "q": 0.6, "r": -0.4, "z": 0.6,
     "z_dot": -0.2},
    {"phi": 0.30, "theta": 0.05, "psi": 1.20, "p": 1.5, "q": 0.9, "r": 0.7, "z": 0.0,
     "z_dot": 0.0},
    {"phi": 0.00, "theta": 0.00, "psi": 0.00, "p": 0.0, "q": 0.0, "r": 0.0, "z": 0.4,
     "z_dot": 1.0},
]


def state(sample: dict[str, float]) -> np.ndarray:
    x = np.asarray(OP.x, dtype=float).copy()
    for name, value in sample.items():
        x[MODEL.state_index(name)] = value
    return x


def hand_wrench(s: dict[str, float], gains: dict[str, float]) -> tuple[float, np.ndarray]:
    """Thrust [N] of Eq. (2.56) with the height PD and torques [N m] per unit inertia, the
    Euler rates by the corrected Eq. (2.11)."""
    phi, theta = s["phi"], s["theta"]
    sp, cp, tt, ct = math.sin(phi), math.cos(phi), math.tan(theta), math.cos(theta)
    phi_dot = s["p"] + sp * tt * s["q"] + cp * tt * s["r"]
    theta_dot = cp * s["q"] - sp * s["r"]
    psi_dot = sp / ct * s["q"] + cp / ct * s["r"]
    kp, kd = gains["kp"], gains["kd"]
    tau = np.array([-P.Ixx * (kd * phi_dot + kp * (phi - SETPOINT["phi"])),
                    -P.Iyy * (kd * theta_dot + kp * (theta - SETPOINT["theta"])),
                    -P.Izz * (kd * psi_dot + kp * (s["psi"] - SETPOINT["psi"]))])
    thrust = P.m * (P.g - gains["kp_z"] * (s["z"] - SETPOINT["z"])
                    - gains["kd_z"] * s["z_dot"]) / (cp * ct)
    return thrust, tau


def rows(thrust: float, tau: np.ndarray) -> np.ndarray:
    """Squared rotor speeds [rad^2/s^2]: Eq. (2.28)'s mixer (tau_x = L k (g1 - g3),
    tau_y = L k (g4 - g2), tau_z = b (g1 - g2 + g3 - g4)) inverted row by row, as the
    corrected (2.61)-(2.64)."""
    base = thrust / (4 * P.k)
    roll, pitch, yaw = tau[0] / (2 * P.k * P.L), tau[1] / (2 * P.k * P.L), tau[2] / (4 * P.b)
    return np.array([base + roll + yaw, base - pitch - yaw, base - roll + yaw,
                     base + pitch - yaw])


def test_every_gain_against_the_per_rotor_rows_by_hand():
    ctrl = quad_pd(MODEL, OP, gains=GAINS, rate_hz=RATE_HZ, setpoint=SETPOINT)
    z = ctrl.initial_internal()
    assert z.size == 0
    for k, sample in enumerate(SAMPLES):
        u, z = ctrl.step(k / RATE_HZ, state(sample), z)
        np.testing.assert_allclose(u, rows(*hand_wrench(sample, GAINS)), rtol=1e-12)


def test_the_rows_by_hand_invert_the_mixer():
    """The test's own algebra: the hand rows mixed back by Eq. (2.28) give the thrust and
    torques they were made from."""
    thrust, tau = hand_wrench(SAMPLES[0], GAINS)
    g = rows(thrust, tau)
    np.testing.assert_allclose([P.k * g.sum(), P.L * P.k * (g[0] - g[2]),
                                P.L * P.k * (g[3] - g[1]), P.b * (g[0] - g[1] + g[2] - g[3])],
                               [thrust, *tau], rtol=1e-12)


def test_saturation_clips_each_rotor_by_hand():
    """Gains large enough that a sample asks for more than gamma_max on one rotor and less
    than 0 on another: each is clipped to its bound, the others are the hand rows."""
    gains = {"kp": 100.0, "kd": 10.0, "kp_z": 2.0, "kd_z": 3.0}
    ctrl = quad_pd(MODEL, OP, gains=gains, rate_hz=RATE_HZ, setpoint=SETPOINT, saturate=True)
    raw = rows(*hand_wrench(SAMPLES[1], gains))
    assert raw.max() > P.gamma_max and raw.min() < 0.0
    assert np.any((raw > 0) & (raw < P.gamma_max))
    u = ctrl.step(0.0, state(SAMPLES[1]), np.zeros(0))[0]
    np.testing.assert_allclose(u, np.clip(raw, 0.0, P.gamma_max), rtol=1e-12)
