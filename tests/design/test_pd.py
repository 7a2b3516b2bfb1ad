"""Quadcopter PD law (thesis Eq. (2.61)-(2.64)): poles, responses, mixer and trim in closed form."""

from __future__ import annotations

import dataclasses

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from recoilctl.design.controller import ControllerError
from recoilctl.design.laws.pd import quad_pd
from recoilctl.linearize import linearize
from recoilctl.ocp.plants import planar3dof, quad3d
from recoilctl.ocp.recoil.pulse import pulse
from recoilctl.ocp.plants.trim import operating_point
from recoilctl.validate.scenario import Scenario
from recoilctl.validate.simulate import simulate

P = quad3d.Quad3dParams()
IDEAL = quad3d.build(dataclasses.replace(P, tau_motor=0.0))
OP = operating_point(IDEAL)
HOVER = P.m * P.g / (4 * P.k)
DRAG = P.kd / P.m  # translational drag pole [1/s]
KP, KD = 3.0, 4.0  # s^2 + 4 s + 3 = (s + 1)(s + 3)
RATE_HZ = 1000.0
GIBIANSKY = 1.745  # 100 deg/s, the disturbance of thesis ref. [5]
PEAK = np.exp(-np.log(3) / 2) / 2 - np.exp(-3 * np.log(3) / 2) / 2  # max of (e^-t - e^-3t)/2


def pd(**kw):
    base = dict(gains=dict(kp=KP, kd=KD), rate_hz=RATE_HZ)
    base.update(kw)
    return quad_pd(IDEAL, OP, **base)


def run(ctrl, *, t_end=4.0, **state):
    x0 = OP.x.copy()
    for name, value in state.items():
        x0[IDEAL.state_index(name)] = value
    sc = Scenario(t_end=t_end, output_dt=0.01, x0=x0, pulse=pulse("rectangle", impulse=1.0,
                  duration=1e-3), recoil_input=np.ones(1))
    return simulate(IDEAL, ctrl, sc)


def sampled(a, kp, kd, x0, t):
    """Exact response of ``y'' = -a y' + w`` under ``w = -kp y - kd y'`` held over 1/RATE_HZ."""
    plant = control.ss([[0.0, 1.0], [0.0, -a]], [[0.0], [1.0]], np.eye(2), 0)
    disc = control.c2d(plant, 1.0 / RATE_HZ, "zoh")
    loop = control.ss(disc.A - disc.B @ [[kp, kd]], disc.B, np.eye(2), 0, 1.0 / RATE_HZ)
    steps = np.round(t * RATE_HZ).astype(int)
    resp = control.initial_response(loop, T=np.arange(steps[-1] + 1) / RATE_HZ, X0=x0)
    return resp.outputs[0][steps]


def roll_closed_form(t, p0):
    """phi'' + 4 phi' + 3 phi = 0, phi(0) = 0, phi'(0) = p0."""
    return p0 / 2 * (np.exp(-t) - np.exp(-3 * t))


def test_linearised_poles_are_those_the_gains_imply():
    kp_z, kd_z = 2.0, 3.0
    lin = linearize(IDEAL, OP, controller=pd(gains=dict(kp=KP, kd=KD, kp_z=kp_z, kd_z=kd_z)))
    vertical = np.roots([1.0, kd_z + DRAG, kp_z])
    expected = np.sort(np.concatenate([[-1.0] * 3, [-3.0] * 3, vertical,  # phi theta psi, z
                                       [-DRAG] * 2, [0.0] * 2]))  # x, y: drag and position
    np.testing.assert_allclose(np.sort(lin.poles().real), expected, rtol=0, atol=1e-8)
    np.testing.assert_allclose(lin.poles().imag, 0.0, atol=1e-8)
    assert lin.controller == {"kind": "pd", "gains": dict(kp=KP, kd=KD, kp_z=kp_z, kd_z=kd_z)}


def test_motor_lag_adds_its_pole_to_each_axis():
    tau = P.tau_motor
    model = quad3d.build(P)
    op = operating_point(model)
    lin = linearize(model, op, controller=quad_pd(model, op, gains=dict(kp=KP, kd=KD),
                                                  rate_hz=RATE_HZ))
    attitude = np.roots([tau, 1.0, KD, KP])
    expected = np.concatenate([np.tile(attitude, 3), [-1.0 / tau, -DRAG, -DRAG, -DRAG,
                                                      0.0, 0.0, 0.0]])
    got = lin.poles()
    assert got.size == expected.size == 16
    for pole in expected:
        assert np.min(np.abs(got - pole)) < 1e-6 * max(1.0, abs(pole))


@pytest.mark.parametrize("p0", [0.05, GIBIANSKY])
def test_roll_from_a_body_rate_kick_follows_the_closed_form(p0):
    traj = run(pd(), p=p0)
    phi = traj.state("phi")
    # from level, a pure roll keeps theta = psi = q = r = 0, where W^-1 e_x = e_x and the
    # gyroscopic term vanishes: the loop is exactly linear at any amplitude, the only
    # difference from the continuous closed form being the zero-order hold
    np.testing.assert_allclose(phi, sampled(0.0, KP, KD, [0.0, p0], traj.t), rtol=0,
                               atol=2e-8)
    np.testing.assert_allclose(phi, roll_closed_form(traj.t, p0), rtol=0,
                               atol=2.5e-3 * PEAK * p0)
    assert np.max(np.abs(phi - roll_closed_form(traj.t, p0))) > 5e-4 * PEAK * p0
    for name in ("theta", "psi", "q", "r"):
        np.testing.assert_allclose(traj.state(name), 0.0, atol=1e-12)


@pytest.mark.parametrize("p0, low, high", [(0.05, 0.0, 0.01), (GIBIANSKY, 0.1, 0.3)])
def test_three_axis_kick_departs_from_the_linear_response_with_amplitude(p0, low, high):
    traj = run(pd(), t_end=5.0, p=p0, q=p0, r=p0)
    eta = np.column_stack([traj.state(a) for a in ("phi", "theta", "psi")])
    linear = roll_closed_form(traj.t, p0)[:, None]
    departure = np.max(np.abs(eta - linear)) / (PEAK * p0)
    # W^-1 away from level and the gyroscopic coupling (Ixx = Iyy != Izz) are second order
    assert low <= departure <= high
    assert np.max(np.abs(eta[-1])) < 0.05 * PEAK * p0  # settled


def test_height_and_yaw_setpoints_are_reached_as_second_order_loops():
    kp_z, kd_z, z_ref, psi_ref = 1.0, 2.0, 1.0, 0.3
    ctrl = pd(gains=dict(kp=KP, kd=KD, kp_z=kp_z, kd_z=kd_z), setpoint=dict(z=z_ref,
                                                                            psi=psi_ref))
    np.testing.assert_array_equal(ctrl.attitude_command(OP.x, ctrl.internal), [0, 0, psi_ref])
    traj = run(ctrl, t_end=6.0)
    z_expected = z_ref + sampled(DRAG, kp_z, kd_z, [-z_ref, 0.0], traj.t)
    psi_expected = psi_ref + sampled(0.0, KP, KD, [-psi_ref, 0.0], traj.t)
    # the integrator's rtol = 1e-10 restarts at each of the 6000 samples
    np.testing.assert_allclose(traj.state("z"), z_expected, rtol=0, atol=2e-6 * z_ref)
    np.testing.assert_allclose(traj.state("psi"), psi_expected, rtol=0, atol=2e-6 * psi_ref)
    assert abs(traj.state("z")[-1] - z_ref) < 0.05 * z_ref
    np.testing.assert_array_equal(traj.attitude_command[-1], [0, 0, psi_ref])


def w_inverse(phi, theta):
    s, c, t = np.sin, np.cos, np.tan
    return np.array([[1, s(phi) * t(theta), c(phi) * t(theta)], [0, c(phi), -s(phi)],
                     [0, s(phi) / c(theta), c(phi) / c(theta)]])


angle = st.floats(-0.6, 0.6)
rate = st.floats(-2.0, 2.0)


@settings(max_examples=40, deadline=None)
@given(eta=st.tuples(angle, angle, angle), omega=st.tuples(rate, rate, rate),
       height=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
       gains=st.tuples(st.floats(0, 20), st.floats(0, 10), st.floats(0, 5), st.floats(0, 5)))
def test_rotor_speeds_deliver_exactly_the_commanded_thrust_and_torques(eta, omega, height,
                                                                       gains):
    kp, kd, kp_z, kd_z = gains
    ctrl = pd(gains=dict(kp=kp, kd=kd, kp_z=kp_z, kd_z=kd_z))
    x = np.zeros(12)
    x[3:6], x[9:12], (x[2], x[8]) = eta, omega, height
    phi, theta, _ = eta
    inertia = np.array([P.Ixx, P.Iyy, P.Izz])
    torque = -inertia * (kd * w_inverse(phi, theta) @ omega + kp * np.asarray(eta))
    thrust = P.m * (P.g - kp_z * height[0] - kd_z * height[1]) / (np.cos(phi) * np.cos(theta))
    xdot = IDEAL.xdot(x, ctrl(0.0, x))
    w = np.asarray(omega)
    np.testing.assert_allclose(inertia * xdot[9:12] + np.cross(w, inertia * w), torque,
                               rtol=1e-9, atol=1e-12)
    axis = Rotation.from_euler("ZYX", eta[::-1]).as_matrix()[:, 2]
    specific = xdot[6:9] + [0.0, 0.0, P.g] + DRAG * x[6:9]
    np.testing.assert_allclose(specific, thrust / P.m * axis, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("tau_motor", [0.0, P.tau_motor])
def test_trim_commands_the_hover_rotor_speeds(tau_motor):
    model = quad3d.build(dataclasses.replace(P, tau_motor=tau_motor))
    op = operating_point(model)
    ctrl = quad_pd(model, op, gains=dict(kp=KP, kd=KD, kp_z=1.0, kd_z=1.0), rate_hz=RATE_HZ)
    np.testing.assert_allclose(ctrl(0.0, op.x), np.full(4, HOVER), rtol=1e-12)


@pytest.mark.parametrize("phi, theta", [(0.2, 0.0), (0.0, -0.2), (0.2, 0.3)])
def test_thrust_keeps_its_vertical_component_at_the_weight_when_tilted(phi, theta):
    x = OP.x.copy()
    x[IDEAL.state_index("phi")], x[IDEAL.state_index("theta")] = phi, theta
    ctrl = pd(setpoint=dict(phi=phi, theta=theta))  # no attitude error, pure compensation
    u = ctrl(0.0, x)
    np.testing.assert_allclose(P.k * np.sum(u) * np.cos(phi) * np.cos(theta), P.m * P.g,
                               rtol=1e-12)
    np.testing.assert_allclose(IDEAL.xdot(x, u)[IDEAL.state_index("z_dot")], 0.0, atol=1e-12)
    assert P.k * np.sum(u) > P.m * P.g * 1.01


def test_saturation_clips_to_the_rotor_limits():
    x = OP.x.copy()
    x[IDEAL.state_index("phi")] = 1.0
    free = pd(gains=dict(kp=400.0))(0.0, x)
    clipped = pd(gains=dict(kp=400.0), saturate=True)(0.0, x)
    assert free.max() > P.gamma_max and free.min() < 0.0
    np.testing.assert_array_equal(clipped, np.clip(free, 0.0, P.gamma_max))


def test_gain_table_names_units_and_setpoint():
    table = pd(gains=dict(kp=KP, kd=KD, kd_z=0.5)).gain_table()
    assert table.kind == "pd" and table.rate_hz == RATE_HZ
    assert [(g.name, g.unit) for g in table.gains] == [
        ("kp", "1/s^2"), ("kd", "1/s"), ("kp_z", "1/s^2"), ("kd_z", "1/s")]
    assert table.values() == dict(kp=KP, kd=KD, kp_z=0.0, kd_z=0.5)
    assert table.extra["setpoint"] == dict(phi=0.0, theta=0.0, psi=0.0, z=0.0)
    assert table.operating_point["u"]["gamma1"] == pytest.approx(HOVER, rel=1e-12)


def test_interface():
    ctrl = pd()
    assert ctrl.kind == "pd" and ctrl.attitude_states == ("phi", "theta", "psi")
    assert ctrl.internal_states == () and ctrl.internal.size == 0
    assert ctrl.states == IDEAL.states and ctrl.controls == IDEAL.controls


@pytest.mark.parametrize("kw, match", [
    (dict(gains=dict(kp_theta=1.0)), "unknown PD gain"),
    (dict(gains=dict(kp=float("nan"))), "finite"),
    (dict(gains=dict(kd=float("inf"))), "finite"),
    (dict(gains=dict(kp="3")), "finite"),
    (dict(setpoint=dict(x=1.0)), "unknown PD setpoint"),
    (dict(rate_hz=0.0), "rate_hz"),
])
def test_bad_settings_are_rejected(kw, match):
    with pytest.raises(ControllerError, match=match):
        pd(**kw)


def test_other_plants_are_rejected():
    planar = planar3dof.build()
    with pytest.raises(ControllerError, match="quad3d"):
        quad_pd(planar, operating_point(planar), gains=dict(kp=KP), rate_hz=RATE_HZ)
    with pytest.raises(ControllerError, match="operating point"):
        quad_pd(IDEAL, operating_point(planar), gains=dict(kp=KP), rate_hz=RATE_HZ)
