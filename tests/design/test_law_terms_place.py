"""Pole placement's law term by term: :math:`u = u^* - K (x - x^*)` stepped sample by sample
through the Controller interface against the hand command, and the gain's closed loop on a
zero-order-hold model built here with ``scipy.linalg.expm``: its eigenvalues are
:math:`e^{p_i / f_s}` (discrete design), or :math:`p_i` for :math:`A - B K` (continuous)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from recoilctl.design.laws.place import place
from recoilctl.linearize.linear_model import linearize
from recoilctl.ocp.plants import planar3dof
from recoilctl.ocp.plants.trim import operating_point

RATE_HZ = 250.0
MODEL = planar3dof.build()
OP = operating_point(MODEL)
LIN = linearize(MODEL, OP)
POLES = np.array([-6.4 + 4.8j, -6.4 - 4.8j, -1.2 + 0.9j, -1.2 - 0.9j, -2.4, -3.6, -40.0, -45.0])
DEVIATIONS = np.array([
    [0.10, -0.05, 0.03, 0.20, -0.10, 0.50, 0.40, -0.30],
    [0.12, -0.02, -0.01, 0.25, 0.30, -0.40, -0.20, 0.10],
    [-0.08, 0.06, 0.05, -0.10, 0.20, 0.10, 0.60, 0.50],
])


def ordered(p: np.ndarray) -> np.ndarray:
    p = np.asarray(p, dtype=complex)
    return p[np.lexsort((p.imag, p.real))]


@pytest.mark.parametrize("discrete", [True, False])
def test_law_sample_by_sample_by_hand(discrete):
    ctrl = place(MODEL, OP, poles=POLES, rate_hz=RATE_HZ, discrete=discrete)
    assert ctrl.K.shape == (2, 8) and ctrl.initial_internal().size == 0
    z = ctrl.initial_internal()
    for j, dx in enumerate(DEVIATIONS):
        u, z = ctrl.step(j / RATE_HZ, np.asarray(OP.x, float) + dx, z)
        np.testing.assert_allclose(u, np.asarray(OP.u, float) - ctrl.K @ dx, rtol=1e-12,
                                   atol=1e-12)


def test_discrete_gain_places_the_mapped_poles_of_the_sampled_loop():
    n, m = 8, 2
    block = np.zeros((n + m, n + m))
    block[:n, :n], block[:n, n:] = LIN.A, LIN.B
    e = expm(block / RATE_HZ)
    k = place(MODEL, OP, poles=POLES, rate_hz=RATE_HZ).K
    achieved = np.linalg.eigvals(e[:n, :n] - e[:n, n:] @ k)
    np.testing.assert_allclose(ordered(achieved), ordered(np.exp(POLES / RATE_HZ)), rtol=1e-8)


def test_continuous_gain_places_the_poles():
    k = place(MODEL, OP, poles=POLES, rate_hz=RATE_HZ, discrete=False).K
    np.testing.assert_allclose(ordered(np.linalg.eigvals(LIN.A - LIN.B @ k)), ordered(POLES),
                               rtol=1e-8)
