"""rig2d: trim at any total thrust, small oscillations in closed form, recoil, with/without gun."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from recoilctl.linearize import linearize
from recoilctl.ocp.plants import rig2d
from recoilctl.ocp.plants.params import ParameterError
from recoilctl.ocp.plants.trim import operating_point

P = rig2d.Rig2dParams()


def frequencies(params: rig2d.Rig2dParams) -> np.ndarray:
    model = rig2d.build(params)
    return np.sort(np.abs(np.linalg.eigvals(linearize(model, operating_point(model)).A)))


@pytest.mark.parametrize("params", [P, rig2d.BARE_RIG, dataclasses.replace(P, tau_motor=0.0)])
def test_trim_splits_the_chosen_thrust_evenly(params):
    op = operating_point(rig2d.build(params))
    np.testing.assert_allclose(op.u, np.full(2, params.hover_thrust / 2), rtol=1e-8)
    assert op.residual < 1e-8


def test_small_oscillation_frequencies_motors_off():
    """Zero thrust: cantilever sqrt(k/M) and pendulum sqrt(M g D / I) (over I, not M)."""
    params = dataclasses.replace(P, tau_motor=0.0, hover_thrust=0.0)
    expected = np.sort(np.repeat([np.sqrt(P.k_cantilever / P.M),
                                  np.sqrt(P.M * P.g * P.D / P.I)], 2))
    np.testing.assert_allclose(frequencies(params), expected, rtol=1e-9)


@pytest.mark.parametrize("thrust", [0.0, 8.0, 21.39])
def test_characteristic_polynomial_with_thrust(thrust):
    """Total thrust T couples the modes: lambda^4 + (k/M + M g D/I) lambda^2
    + k D (M g + T)/(M I) = 0 (a flutter pair once T is a few newtons, defaults)."""
    params = dataclasses.replace(P, tau_motor=0.0, hover_thrust=thrust)
    model = rig2d.build(params)
    a = linearize(model, operating_point(model)).A
    trace = P.k_cantilever / P.M + P.M * P.g * P.D / P.I
    det = P.k_cantilever * P.D * (P.M * P.g + thrust) / (P.M * P.I)
    np.testing.assert_allclose(np.poly(a), [1.0, 0.0, trace, 0.0, det], rtol=1e-9, atol=1e-9)


def test_recoil_force_and_torque():
    model = rig2d.build(dataclasses.replace(P, tau_motor=0.0))
    u = np.full(2, P.hover_thrust / 2)
    kick = model.xdot(np.zeros(4), u, np.array([200.0])) - model.xdot(np.zeros(4), u)
    np.testing.assert_allclose(kick, [0.0, 0.0, 200.0 / P.M, 200.0 * P.Q / P.I], rtol=1e-12)


def test_without_the_gun_recoil_exerts_no_torque():
    model = rig2d.build(rig2d.BARE_RIG)
    x = np.array([0.01, 0.02, 0.0, 0.0, 7.0, 7.0])
    kick = model.xdot(x, np.full(2, 7.0), np.array([50.0])) - model.xdot(x, np.full(2, 7.0))
    np.testing.assert_allclose(kick, [0.0, 0.0, 50.0 / rig2d.BARE_RIG.M, 0.0, 0.0, 0.0],
                               atol=1e-12)


def test_rotor_torque_sign_matches_planar3dof():
    """F2 > F1 raises theta, as F2 L2 - F1 L1 in Eq. (3.9)."""
    model = rig2d.build(dataclasses.replace(P, tau_motor=0.0))
    xdot = model.xdot(np.zeros(4), np.array([10.0, 11.0]))
    np.testing.assert_allclose(xdot[3], 1.0 * P.L / P.I, rtol=1e-12)


def test_cantilever_and_pivot_forces():
    model = rig2d.build(dataclasses.replace(P, tau_motor=0.0))
    x = np.array([0.02, 0.1, 0.0, 0.0])
    thrust = np.full(2, 9.0)
    xdot = model.xdot(x, thrust)
    f3 = -P.k_cantilever * 0.02
    np.testing.assert_allclose(xdot[2], (f3 - 18.0 * np.sin(0.1)) / P.M, rtol=1e-12)
    np.testing.assert_allclose(xdot[3], (-f3 * P.D - P.M * P.g * P.D * np.sin(0.1)) / P.I,
                               rtol=1e-12)


def test_hover_thrust_above_the_rotor_limit_is_rejected():
    with pytest.raises(ParameterError, match="hover_thrust: must be <= 2 f_max = 28.28 N"):
        rig2d.build(dataclasses.replace(P, hover_thrust=30.0))
