"""quad3d: hover, free fall, rotor torques, recoil and rigid-body invariants in closed form."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from recoilctl.ocp.plants import quad3d
from recoilctl.ocp.plants.params import ParameterError
from recoilctl.ocp.plants.trim import operating_point

P = quad3d.Quad3dParams()
IDEAL = quad3d.build(dataclasses.replace(P, tau_motor=0.0))
HOVER = P.m * P.g / (4 * P.k)
angle = st.floats(-1.2, 1.2)
rate = st.floats(-8.0, 8.0)


def rot_eq_2_33(phi: float, theta: float, psi: float) -> np.ndarray:
    """Eq. (2.33) typed in as printed."""
    c, s = np.cos, np.sin
    return np.array([
        [c(theta) * c(psi), s(theta) * s(phi) * c(psi) - s(psi) * c(phi),
         s(theta) * c(phi) * c(psi) + s(psi) * s(phi)],
        [c(theta) * s(psi), s(theta) * s(phi) * s(psi) + c(psi) * c(phi),
         s(theta) * c(phi) * s(psi) - c(psi) * s(phi)],
        [-s(theta), c(theta) * s(phi), c(theta) * c(phi)]])


def state(*, eta=(0.0, 0.0, 0.0), vel=(0.0, 0.0, 0.0), omega=(0.0, 0.0, 0.0)) -> np.ndarray:
    return np.concatenate([np.zeros(3), eta, vel, omega])


def skew(w: np.ndarray) -> np.ndarray:
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


@pytest.mark.parametrize("tau_motor", [0.0, 0.02])
def test_hover_trim_splits_weight_equally(tau_motor):
    model = quad3d.build(dataclasses.replace(P, tau_motor=tau_motor))
    op = operating_point(model)
    np.testing.assert_allclose(op.u, np.full(4, HOVER), rtol=1e-9)
    np.testing.assert_allclose(op.x[12:], np.full(4, HOVER) if tau_motor else [], rtol=1e-9)
    assert op.residual < 1e-8


def test_thrust_to_weight_from_rotor_limit():
    assert IDEAL.thrust_to_weight == pytest.approx(4 * P.k * P.gamma_max / (P.m * P.g),
                                                   rel=1e-12)
    np.testing.assert_allclose(IDEAL.u_max, np.full(4, 1100.0 ** 2))


def test_free_fall_with_linear_drag():
    v0 = np.array([3.0, -2.0, 5.0])
    sol = solve_ivp(lambda t, x: IDEAL.xdot(x, np.zeros(4)), (0.0, 1.5),
                    state(vel=v0), rtol=1e-11, atol=1e-12, dense_output=True)
    t = np.linspace(0.0, 1.5, 7)
    tc = P.m / P.kd
    v_inf = np.array([0.0, 0.0, -P.g * tc])
    # Closed form of m v' = -m g e_z - kd v.
    pos = (v_inf[:, None] * t + (v0 - v_inf)[:, None] * tc * (1 - np.exp(-t / tc)))
    np.testing.assert_allclose(sol.sol(t)[0:3], pos, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(sol.sol(t)[3:6], 0.0, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(phi=angle, theta=angle, psi=st.floats(-3.0, 3.0))
def test_rotation_matrix_matches_eq_2_33(phi, theta, psi):
    x = state(eta=(phi, theta, psi))
    rot = rot_eq_2_33(phi, theta, psi)
    gravity = np.array([0.0, 0.0, -P.g])
    thrust = 4 * P.k * HOVER
    np.testing.assert_allclose(IDEAL.xdot(x, np.full(4, HOVER))[6:9] - gravity,
                               rot[:, 2] * thrust / P.m, rtol=1e-10, atol=1e-12)
    for col, direction in ((0, (1.0, 0.0, 0.0)), (1, (0.0, 1.0, 0.0))):
        model = quad3d.build(dataclasses.replace(P, tau_motor=0.0,
                                                 launcher_direction=direction))
        acc = model.xdot(x, np.zeros(4), np.array([10.0]))[6:9] - gravity
        np.testing.assert_allclose(acc, -rot[:, col] * 10.0 / P.m, rtol=1e-10, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(phi=angle, theta=angle, psi=st.floats(-3.0, 3.0), p=rate, q=rate, r=rate)
def test_euler_rates_match_rotation_kinematics(phi, theta, psi, p, q, r):
    """dR/dt along the model's Euler-angle rates is R [omega]x (Eq. (2.11), (2.38) corrected)."""
    eta = np.array([phi, theta, psi])
    omega = np.array([p, q, r])
    eta_dot = IDEAL.xdot(state(eta=eta, omega=omega), np.zeros(4))[3:6]
    h = 1e-6
    r_dot = (rot_eq_2_33(*(eta + h * eta_dot)) - rot_eq_2_33(*(eta - h * eta_dot))) / (2 * h)
    np.testing.assert_allclose(r_dot, rot_eq_2_33(*eta) @ skew(omega), atol=1e-7)


@settings(max_examples=25, deadline=None)
@given(phi=angle, theta=angle, psi=angle, p=rate, q=rate, r=rate,
       inertia=st.tuples(*[st.floats(0.01, 0.1)] * 3))
def test_torque_free_rotation_conserves_energy_and_momentum(phi, theta, psi, p, q, r, inertia):
    """Equal rotor speeds exert no torque: rotational energy, |I w| and the inertial angular
    momentum R I w are constant (the last only with Euler's gyroscopic sign, Eq. (2.6))."""
    params = dataclasses.replace(P, tau_motor=0.0, Ixx=inertia[0], Iyy=inertia[1],
                                 Izz=inertia[2])
    model = quad3d.build(params)
    moments = np.array(inertia)
    x = state(eta=(phi, theta, psi), omega=(p, q, r))
    xdot = model.xdot(x, np.full(4, HOVER))
    omega, omega_dot = x[9:12], xdot[9:12]
    body_momentum = moments * omega
    np.testing.assert_allclose(omega @ (moments * omega_dot), 0.0,
                               atol=1e-10 * (1 + omega @ body_momentum))
    np.testing.assert_allclose(body_momentum @ (moments * omega_dot), 0.0,
                               atol=1e-10 * (1 + body_momentum @ body_momentum))
    h = 1e-6

    def inertial_momentum(xs: np.ndarray) -> np.ndarray:
        return rot_eq_2_33(*xs[3:6]) @ (moments * xs[9:12])

    rate_of_change = (inertial_momentum(x + h * xdot) - inertial_momentum(x - h * xdot)) / (2 * h)
    np.testing.assert_allclose(rate_of_change, 0.0,
                               atol=1e-7 * (1 + np.linalg.norm(body_momentum)))


def test_tumbling_body_keeps_inertial_angular_momentum():
    x0 = state(eta=(0.1, -0.2, 0.3), omega=(0.05, 6.0, 0.3))  # spin about the middle axis
    params = dataclasses.replace(P, tau_motor=0.0, Ixx=0.02, Iyy=0.03, Izz=0.05)
    model = quad3d.build(params)
    moments = np.array([0.02, 0.03, 0.05])
    sol = solve_ivp(lambda t, x: model.xdot(x, np.full(4, HOVER)), (0.0, 2.0), x0,
                    rtol=1e-11, atol=1e-12, t_eval=np.linspace(0, 2.0, 41))
    momentum = np.array([rot_eq_2_33(*x[3:6]) @ (moments * x[9:12]) for x in sol.y.T])
    energy = 0.5 * np.sum(moments * sol.y[9:12].T ** 2, axis=1)
    assert np.ptp(sol.y[9]) > 1.0  # the intermediate-axis spin really tumbles
    np.testing.assert_allclose(momentum, momentum[:1].repeat(len(momentum), 0), atol=1e-8)
    np.testing.assert_allclose(energy, energy[0], rtol=1e-9)


def test_pure_yaw_torque_from_alternating_rotors():
    delta = 2.0e4
    u = HOVER + delta * np.array([1.0, -1.0, 1.0, -1.0])
    xdot = IDEAL.xdot(state(), u)
    np.testing.assert_allclose(xdot[9:12], [0.0, 0.0, 4 * P.b * delta / P.Izz], rtol=1e-12,
                               atol=1e-12)
    np.testing.assert_allclose(xdot[6:9], 0.0, atol=1e-12)


def test_roll_and_pitch_torques_of_the_plus_layout():
    delta = 1.0e4
    roll = IDEAL.xdot(state(), HOVER + delta * np.array([1.0, 0.0, -1.0, 0.0]))
    pitch = IDEAL.xdot(state(), HOVER + delta * np.array([0.0, -1.0, 0.0, 1.0]))
    np.testing.assert_allclose(roll[9:12], [2 * P.L * P.k * delta / P.Ixx, 0.0, 0.0],
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(pitch[9:12], [0.0, 2 * P.L * P.k * delta / P.Iyy, 0.0],
                               rtol=1e-12, atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(position=st.tuples(*[st.floats(-0.3, 0.3)] * 3),
       direction=st.tuples(*[st.floats(-1.0, 1.0)] * 3).filter(
           lambda v: np.linalg.norm(v) > 0.1),
       force=st.floats(0.0, 3000.0))
def test_recoil_torque_is_position_cross_force(position, direction, force):
    params = dataclasses.replace(P, tau_motor=0.0, launcher_position=position,
                                 launcher_direction=direction)
    xdot = quad3d.build(params).xdot(state(), np.full(4, HOVER), np.array([force]))
    recoil = -force * np.array(direction) / np.linalg.norm(direction)
    moments = np.array([P.Ixx, P.Iyy, P.Izz])
    np.testing.assert_allclose(xdot[9:12], np.cross(position, recoil) / moments,
                               rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(xdot[6:9], recoil / P.m, rtol=1e-10, atol=1e-9)


def test_launcher_direction_is_normalised():
    long = quad3d.build(dataclasses.replace(P, launcher_direction=(3.0, 0.0, 4.0)))
    unit = quad3d.build(dataclasses.replace(P, launcher_direction=(0.6, 0.0, 0.8)))
    x = np.concatenate([state(), np.full(4, HOVER)])
    np.testing.assert_allclose(long.xdot(x, np.full(4, HOVER), np.array([500.0])),
                               unit.xdot(x, np.full(4, HOVER), np.array([500.0])), rtol=1e-12)


def test_zero_launcher_direction_is_rejected():
    with pytest.raises(ParameterError, match="launcher_direction: must be a non-zero vector"):
        quad3d.build(dataclasses.replace(P, launcher_direction=(0.0, 0.0, 0.0)))


def test_motor_lag_follows_commands():
    model = quad3d.build(P)
    x = np.concatenate([state(), np.full(4, HOVER)])
    xdot = model.xdot(x, np.full(4, HOVER + 1000.0))
    np.testing.assert_allclose(xdot[12:], np.full(4, 1000.0 / P.tau_motor), rtol=1e-12)
    assert model.state_names()[12:] == ("gamma1_act", "gamma2_act", "gamma3_act", "gamma4_act")
