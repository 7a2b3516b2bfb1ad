"""planar3dof: hover split by lever arms and the F3 -> y one-to-one channel at hover."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from recoilctl.design.laws.pid import planar_pid
from recoilctl.linearize import linearize
from recoilctl.ocp.plants import planar3dof
from recoilctl.ocp.plants.trim import operating_point

P = planar3dof.Planar3DofParams()
# The built-in default study's PD gains (recoilctl/study/default_study.py), plus integrators on
# theta and y.
GAINS = {"kp_theta": 2.1, "kd_theta": 0.42, "kp_x": 0.48, "kd_x": 0.51, "kp_y": 19.6,
         "kd_y": 10.5, "ki_theta": 0.3, "ki_y": 2.0}


@pytest.mark.parametrize("tau_motor", [0.0, 0.02])
def test_hover_split_by_lever_arms(tau_motor):
    params = dataclasses.replace(P, L1=0.10, L2=0.16, tau_motor=tau_motor)
    op = operating_point(planar3dof.build(params))
    weight = P.m * P.g
    np.testing.assert_allclose(op.u, weight * np.array([0.16, 0.10]) / 0.26, rtol=1e-9)
    assert op.residual < 1e-8


def frequency_response(lin, w: float) -> np.ndarray:
    """Disturbance (F3, F4, tau) -> output (x, y, theta) at s = j w."""
    return lin.C @ np.linalg.solve(1j * w * np.eye(lin.A.shape[0]) - lin.A, lin.E)


@pytest.mark.parametrize("closed_loop", [False, True])
def test_f3_alone_drives_y_at_hover(closed_loop):
    """Eq. (3.7)-(3.8) at theta = 0: y feels F3 only and F3 moves nothing but y (§3.1.2)."""
    model = planar3dof.build(P)
    op = operating_point(model)
    pid = planar_pid(model, op, gains=GAINS, rate_hz=250.0) if closed_loop else None
    lin = linearize(model, op, controller=pid)
    for w in (0.5, 3.0, 20.0):
        g = frequency_response(lin, w)
        np.testing.assert_allclose(g[[0, 2], 0], 0.0, atol=1e-12)  # F3 -> x, theta
        np.testing.assert_allclose(g[1, [1, 2]], 0.0, atol=1e-12)  # F4, tau -> y
        assert abs(g[1, 0]) > 1e-4
        assert abs(g[0, 1]) > 1e-4 and abs(g[0, 2]) > 1e-4  # x is coupled
    if not closed_loop:
        np.testing.assert_allclose(frequency_response(lin, 2.0)[1, 0], -1 / (P.m * 4.0),
                                   rtol=1e-9)  # 1 / (m s^2)
