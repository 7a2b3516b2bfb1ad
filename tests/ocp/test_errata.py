"""Thesis misprints that no model test shows by itself (index in ocp/ERRATA.md).

Each test types in the printed formula and shows it fails a check that the correct one passes.
"""

from __future__ import annotations

import ast
import dataclasses
import re
from importlib import resources
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq

from recoilctl.ocp.plants import planar6dof, quad3d

c, s, t = np.cos, np.sin, np.tan
angles = st.tuples(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2), st.floats(-3.0, 3.0))
rates = st.tuples(*[st.floats(-5.0, 5.0)] * 3)


def rx(a):
    return np.array([[1, 0, 0], [0, c(a), -s(a)], [0, s(a), c(a)]])


def ry(a):
    return np.array([[c(a), 0, s(a)], [0, 1, 0], [-s(a), 0, c(a)]])


def rz(a):
    return np.array([[c(a), -s(a), 0], [s(a), c(a), 0], [0, 0, 1]])


def r_printed(phi, theta, psi):
    """Eq. (2.1) = (2.33), as printed."""
    return np.array([
        [c(theta) * c(psi), s(theta) * s(phi) * c(psi) - s(psi) * c(phi),
         s(theta) * c(phi) * c(psi) + s(psi) * s(phi)],
        [c(theta) * s(psi), s(theta) * s(phi) * s(psi) + c(psi) * c(phi),
         s(theta) * c(phi) * s(psi) - c(psi) * s(phi)],
        [-s(theta), c(theta) * s(phi), c(theta) * c(phi)]])


def w_inv_printed(phi, theta, psi):
    """Eq. (2.2) = (2.11), as printed."""
    return np.array([[c(theta), s(phi) * s(psi), c(phi) * s(theta)],
                     [0, c(phi) * c(theta), -s(phi) * c(theta)],
                     [0, s(phi), c(phi)]]) / c(theta)


def w_inv_zyx(phi, theta, psi):
    return np.array([[1, s(phi) * t(theta), c(phi) * t(theta)],
                     [0, c(phi), -s(phi)],
                     [0, s(phi) / c(theta), c(phi) / c(theta)]])


def skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


def rotation_rate(eta, eta_dot, h=1e-6):
    return (r_printed(*(eta + h * eta_dot)) - r_printed(*(eta - h * eta_dot))) / (2 * h)


@settings(max_examples=20, deadline=None)
@given(eta=angles)
def test_printed_rotation_matrix_is_zyx_with_phi_as_roll(eta):
    """(2.1): the matrix is Rz(psi) Ry(theta) Rx(phi) -- phi about body x is roll -- not the
    Z1X2Y3 order the text and Fig. 2.1 name, and not theta = roll as the legend says."""
    phi, theta, psi = eta
    np.testing.assert_allclose(r_printed(*eta), rz(psi) @ ry(theta) @ rx(phi), atol=1e-14)
    assert np.allclose(r_printed(0.4, 0.0, 0.0) @ [1, 0, 0], [1, 0, 0])  # phi turns about x
    zxy = rz(psi) @ rx(phi) @ ry(theta)
    assert abs(phi * theta) < 1e-3 or not np.allclose(r_printed(*eta), zxy, atol=1e-6)


@settings(max_examples=20, deadline=None)
@given(eta=angles, omega=rates)
def test_printed_euler_rate_matrix_breaks_kinematics(eta, omega):
    """(2.2)/(2.11): with s(phi) s(psi) in entry (1,2), dR/dt is not R [omega]x."""
    eta, omega = np.array(eta), np.array(omega)
    expected = r_printed(*eta) @ skew(omega)
    np.testing.assert_allclose(rotation_rate(eta, w_inv_zyx(*eta) @ omega), expected,
                               atol=1e-7)
    printed = rotation_rate(eta, w_inv_printed(*eta) @ omega)
    error = np.abs(s(eta[0]) * (s(eta[2]) - s(eta[1])) * omega[1] / c(eta[1]))
    assert error < 1e-3 or not np.allclose(printed, expected, atol=1e-5)


@settings(max_examples=20, deadline=None)
@given(eta=angles, omega=rates, inertia=st.tuples(*[st.floats(0.01, 0.1)] * 3))
def test_printed_gyroscopic_sign_breaks_angular_momentum(eta, omega, inertia):
    """(2.40)/(2.45): w' = I^-1 tau + (+(Iz - Iy)/Ix q r, ...) makes a torque-free body change
    its inertial angular momentum R I w; Euler's sign, Eq. (2.7)-(2.9), keeps it."""
    eta, omega, moments = np.array(eta), np.array(omega), np.array(inertia)
    ix, iy, iz = moments
    p, q, r = omega
    printed = np.array([(iz - iy) / ix * q * r, (ix - iz) / iy * p * r, (iy - ix) / iz * q * p])
    eta_dot = w_inv_zyx(*eta) @ omega

    def momentum_rate(omega_dot):
        return rotation_rate(eta, eta_dot) @ (moments * omega) + r_printed(*eta) @ (
            moments * omega_dot)

    size = 1 + np.linalg.norm(moments * omega) * np.linalg.norm(omega)
    np.testing.assert_allclose(momentum_rate(-printed), 0.0, atol=1e-6 * size)
    gyro = np.linalg.norm(np.cross(omega, moments * omega))
    assert gyro < 1e-3 or np.linalg.norm(momentum_rate(printed)) > 1.9 * gyro * (1 - 1e-6)


def test_small_angle_rotation_matrix():
    """(2.42): to first order in small phi, theta (psi = 0) entry (1,3) is theta, not
    theta*phi, and entry (2,3) is -phi, not phi."""
    phi, theta = 1e-3, -2e-3
    exact = r_printed(phi, theta, 0.0)
    printed = np.array([[1, theta * phi, theta * phi], [0, 1, phi], [-theta, phi, 1]])
    corrected = np.array([[1, theta * phi, theta], [0, 1, -phi], [-theta, phi, 1]])
    assert np.max(np.abs(exact - corrected)) < 5e-6  # second order: 3e-3^2 / 2
    np.testing.assert_allclose(np.abs(exact - printed)[[0, 1], [2, 2]], [2e-3, 2e-3],
                               rtol=1e-2)


def test_power_is_thrust_times_velocity():
    """(2.17)/(2.18): p dt = T dx gives p = T dx/dt = T v_h, not T dt/dx (nor p dt = T v_h)."""
    thrust, v, dt = 12.0, 3.0, 1e-3
    work = thrust * v * dt  # air moved v dt against thrust T
    np.testing.assert_allclose(work / dt, thrust * (v * dt) / dt, rtol=1e-12)
    assert not np.isclose(work / dt, thrust * dt / (v * dt))


def test_thrust_constant_from_power_balance():
    """(2.22): solving (2.21) for T gives k = (k_v k_tau sqrt(2 rho A) / k_t)^2, not
    (k_v k_t sqrt(2 rho A) / k_tau)^2."""
    k_v, k_t, k_tau, rho, area, omega = 0.012, 0.009, 0.015, 1.225, 0.05, 900.0
    balance = lambda thrust: (k_v * k_tau / k_t * thrust * omega  # noqa: E731
                              - thrust ** 1.5 / np.sqrt(2 * rho * area))
    thrust = brentq(balance, 1e-3, 1e6, xtol=1e-12, rtol=1e-14)
    root = np.sqrt(2 * rho * area)
    np.testing.assert_allclose(thrust, (k_v * k_tau * root / k_t * omega) ** 2, rtol=1e-10)
    assert not np.isclose(thrust, (k_v * k_t * root / k_tau * omega) ** 2, rtol=0.1)


QUAD = quad3d.build(dataclasses.replace(quad3d.Quad3dParams(), tau_motor=0.0))
PQ = quad3d.Quad3dParams()
HOVER = PQ.m * PQ.g / (4 * PQ.k)


def test_printed_yaw_mixer_gives_no_yaw_torque():
    """(2.52)-(2.55), (2.61)-(2.64): the yaw PD term with one sign on all four rotors changes
    the total thrust and exerts no yaw torque; alternating it (rotors 1, 3 vs 2, 4) does."""
    kp, psi = 5.0e4, 0.2
    x = np.zeros(12)
    x[5] = psi
    printed = QUAD.xdot(x, HOVER - kp * psi * np.ones(4))
    alternating = QUAD.xdot(x, HOVER - kp * psi * np.array([1.0, -1.0, 1.0, -1.0]))
    np.testing.assert_allclose(printed[11], 0.0, atol=1e-12)
    np.testing.assert_allclose(printed[8], -4 * PQ.k * kp * psi / PQ.m, rtol=1e-12)
    np.testing.assert_allclose(alternating[11], -4 * PQ.b * kp * psi / PQ.Izz, rtol=1e-12)
    np.testing.assert_allclose(alternating[8], 0.0, atol=1e-12)


def test_printed_pitch_mixer_cancels_its_derivative_term():
    """(2.50): w2^2 = +Kp e - Kd e' with (2.51) w4^2 = -Kp e - Kd e' leaves no damping in
    tau_y = L k (w4^2 - w2^2); the sign of (2.62), +Kd e', keeps it."""
    kd, rate = 1.0e4, 0.5
    x = np.zeros(12)
    x[10] = rate  # the pitch rate e' of the loop
    printed = QUAD.xdot(x, HOVER + kd * rate * np.array([0.0, -1.0, 0.0, -1.0]))
    fixed = QUAD.xdot(x, HOVER + kd * rate * np.array([0.0, 1.0, 0.0, -1.0]))
    np.testing.assert_allclose(printed[10], 0.0, atol=1e-12)
    np.testing.assert_allclose(fixed[10], -2 * PQ.L * PQ.k * kd * rate / PQ.Iyy, rtol=1e-12)


@settings(max_examples=20, deadline=None)
@given(x=st.lists(st.floats(-0.3, 0.3), min_size=12, max_size=12).map(np.array))
def test_printed_mount_lever_arms_break_angular_momentum(x):
    """(3.3): with the rest offsets L3, L4 as lever arms the mount force pair has a net moment
    delta x F, so angular momentum about a fixed point drifts; the deflected arms balance."""
    params = dataclasses.replace(planar6dof.Planar6DofParams(), tau_motor=0.0, c_x=0.0,
                                 c_y=0.0, c_theta=0.0, L3=0.04)
    xdot = planar6dof.build(params).xdot(x, np.zeros(2), np.zeros(1))
    rot = np.array([[c(x[2]), -s(x[2])], [s(x[2]), c(x[2])]])
    delta = rot.T @ (x[3:5] - x[0:2]) + [params.L3, params.L4]
    f4, f3 = params.k_x * delta[0], params.k_y * delta[1]
    printed = xdot.copy()
    printed[8] -= (delta[0] * f3 - delta[1] * f4) / params.I1

    def momentum_rate(rates):
        return (params.m1 * (x[0] * rates[7] - x[1] * rates[6]) + params.I1 * rates[8]
                + params.m2 * (x[3] * rates[10] - x[4] * rates[9]) + params.I2 * rates[11])

    gravity = -params.g * (params.m1 * x[0] + params.m2 * x[3])
    np.testing.assert_allclose(momentum_rate(xdot), gravity, atol=1e-9)
    np.testing.assert_allclose(momentum_rate(printed) - gravity,
                               -(delta[0] * f3 - delta[1] * f4), atol=1e-9)


def test_every_errata_reference_names_an_existing_test():
    text = (resources.files("recoilctl.ocp") / "ERRATA.md").read_text(encoding="utf-8")
    references = re.findall(r"`([\w/]+\.py)::(\w+)`", text)
    assert len(references) >= 20
    tests = Path(__file__).resolve().parents[1]
    for path, name in references:
        tree = ast.parse((tests / path).read_text(encoding="utf-8"))
        defined = {node.name for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)}
        assert name in defined, f"ERRATA.md cites {path}::{name}, which does not exist"
