"""The LQR law term by term: :math:`u = u^* - K_x (x - x^*) - K_z z`,
:math:`z^+ = z + (y_i - y_i^*) / f_s` with integrators on ``x`` and ``y``, stepped sample by
sample through the Controller interface against the same equations by hand, its clipping, and
the gain itself against the discrete Riccati equation solved by scipy on a zero-order-hold
model built here with ``scipy.linalg.expm``."""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg import expm, solve_continuous_are, solve_discrete_are

from recoilctl.design.laws.lqr import lqr
from recoilctl.linearize.linear_model import linearize
from recoilctl.ocp.plants import planar3dof
from recoilctl.ocp.plants.trim import operating_point

RATE_HZ = 250.0
MODEL = planar3dof.build()
OP = operating_point(MODEL)
LIN = linearize(MODEL, OP)
NAMES = MODEL.state_names()
# Bryson's rule written out: 1 deg, 10 deg/s, 0.1 m; 2 N per rotor pair; integrals 0.1 m s.
Q = {"x": 100.0, "y": 100.0, "theta": 1 / math.radians(1.0) ** 2,
     "theta_dot": 1 / math.radians(10.0) ** 2, "int_x": 100.0, "int_y": 100.0}
R = {"F1": 0.25, "F2": 0.25}
INTEGRAL = ("x", "y")

# Deviations from trim of four samples, every state (motor states included) non-zero.
DEVIATIONS = np.array([
    [0.10, -0.05, 0.03, 0.20, -0.10, 0.50, 0.40, -0.30],
    [0.12, -0.02, -0.01, 0.25, 0.30, -0.40, -0.20, 0.10],
    [-0.08, 0.06, 0.05, -0.10, 0.20, 0.10, 0.60, 0.50],
    [0.00, 0.09, -0.02, 0.05, -0.40, 0.90, -0.10, -0.70],
])


def design(**kw):
    return lqr(MODEL, OP, Q=Q, R=R, rate_hz=RATE_HZ, integral=INTEGRAL, **kw)


def weights() -> tuple[np.ndarray, np.ndarray]:
    columns = list(NAMES) + [f"int_{n}" for n in INTEGRAL]
    return np.diag([Q.get(n, 0.0) for n in columns]), np.diag([R["F1"], R["F2"]])


def test_law_with_integrators_sample_by_sample_by_hand():
    ctrl = design()
    k = ctrl.K
    assert k.shape == (2, 10) and np.all(k[:, 8:] != 0.0)
    x_star, u_star = np.asarray(OP.x, float), np.asarray(OP.u, float)
    rows = [NAMES.index(n) for n in INTEGRAL]
    z = ctrl.initial_internal()
    z_hand = np.zeros(2)
    for j, dx in enumerate(DEVIATIONS):
        x = x_star + dx
        want = u_star - k[:, :8] @ dx - k[:, 8:] @ z_hand
        u, z = ctrl.step(j / RATE_HZ, x, z)
        np.testing.assert_allclose(u, want, rtol=1e-12, atol=1e-12)
        z_hand = z_hand + dx[rows] / RATE_HZ
        np.testing.assert_allclose(z, z_hand, rtol=1e-12, atol=1e-15)


def test_saturation_clips_the_hand_command():
    ctrl, free = design(saturate=True), design()
    x = np.asarray(OP.x, float) + 20 * DEVIATIONS[1]
    raw = np.asarray(OP.u, float) - free.K[:, :8] @ (20 * DEVIATIONS[1])
    assert raw.min() < MODEL.u_min.min() or raw.max() > MODEL.u_max.max()
    u, _ = ctrl.step(0.0, x, ctrl.initial_internal())
    np.testing.assert_allclose(u, np.clip(raw, MODEL.u_min, MODEL.u_max), rtol=1e-12)


def test_discrete_gain_solves_the_riccati_equation_of_the_sampled_loop():
    """Zero-order hold of (A, B) by the block exponential, the forward-Euler integrators
    appended, scipy's DARE, K = (R + B'SB)^-1 B'SA."""
    n, m, dt = 8, 2, 1.0 / RATE_HZ
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = LIN.A, LIN.B
    e = expm(block * dt)
    ci = np.zeros((2, n))
    ci[0, NAMES.index("x")] = ci[1, NAMES.index("y")] = 1.0
    a = np.block([[e[:n, :n], np.zeros((n, 2))], [ci * dt, np.eye(2)]])
    b = np.vstack([e[:n, n:], np.zeros((2, m))])
    q, r = weights()
    s = solve_discrete_are(a, b, q, r)
    k = np.linalg.solve(r + b.T @ s @ b, b.T @ s @ a)
    np.testing.assert_allclose(design().K, k, rtol=1e-6, atol=1e-9 * np.abs(k).max())


def test_continuous_gain_solves_the_continuous_riccati_equation():
    n = 8
    ci = np.zeros((2, n))
    ci[0, NAMES.index("x")] = ci[1, NAMES.index("y")] = 1.0
    a = np.block([[LIN.A, np.zeros((n, 2))], [ci, np.zeros((2, 2))]])
    b = np.vstack([LIN.B, np.zeros((2, 2))])
    q, r = weights()
    s = solve_continuous_are(a, b, q, r)
    k = np.linalg.solve(r, b.T @ s)
    np.testing.assert_allclose(design(discrete=False).K, k, rtol=1e-6,
                               atol=1e-9 * np.abs(k).max())
