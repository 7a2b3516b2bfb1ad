"""planar6dof: trim sag, energy and momentum balances, mount modes and the rigid-mount limit."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from recoilctl.linearize import linearize
from recoilctl.ocp.plants import planar6dof
from recoilctl.ocp.plants.planar3dof import Planar3DofParams
from recoilctl.ocp.plants.trim import operating_point

P = planar6dof.Planar6DofParams()
FREE = dataclasses.replace(P, tau_motor=0.0, L3=0.03)
H = 1e-6


def rot(angle: float) -> np.ndarray:
    return np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])


def deflection(params: planar6dof.Planar6DofParams, x: np.ndarray) -> np.ndarray:
    """Launcher centre of mass minus its rest point, quadcopter body axes."""
    return rot(x[2]).T @ (x[3:5] - x[0:2]) + np.array([params.L3, params.L4])


def energy(params: planar6dof.Planar6DofParams, x: np.ndarray) -> float:
    delta = deflection(params, x)
    kinetic = 0.5 * (params.m1 * x[6:8] @ x[6:8] + params.I1 * x[8] ** 2
                     + params.m2 * x[9:11] @ x[9:11] + params.I2 * x[11] ** 2)
    spring = 0.5 * (params.k_x * delta[0] ** 2 + params.k_y * delta[1] ** 2
                    + params.k_theta * (x[5] - x[2]) ** 2)
    return kinetic + spring + params.g * (params.m1 * x[1] + params.m2 * x[4])


def angular_momentum(params: planar6dof.Planar6DofParams, x: np.ndarray) -> float:
    """About the inertial origin."""
    return (params.m1 * (x[0] * x[7] - x[1] * x[6]) + params.I1 * x[8]
            + params.m2 * (x[3] * x[10] - x[4] * x[9]) + params.I2 * x[11])


def along(fn, x: np.ndarray, xdot: np.ndarray):
    """Time derivative of ``fn`` along the flow, by central differences."""
    return (fn(x + H * xdot) - fn(x - H * xdot)) / (2 * H)


def cross(a: np.ndarray, b: np.ndarray) -> float:
    return a[0] * b[1] - a[1] * b[0]


states = st.lists(st.floats(-0.5, 0.5), min_size=12, max_size=12).map(np.array)
mounts = st.fixed_dictionaries({
    "L3": st.floats(-0.1, 0.1), "L4": st.floats(-0.1, 0.15),
    "k_x": st.floats(100.0, 1e4), "k_y": st.floats(100.0, 1e4), "k_theta": st.floats(1.0, 50.0),
    "c_x": st.floats(0.0, 20.0), "c_y": st.floats(0.0, 20.0), "c_theta": st.floats(0.0, 0.1)})


@pytest.mark.parametrize("tau_motor", [0.0, 0.02])
def test_hover_trim_sag_and_thrust_split(tau_motor):
    params = dataclasses.replace(FREE, tau_motor=tau_motor)
    op = operating_point(planar6dof.build(params))
    x = op.as_dict()["x"]
    assert op.residual < 1e-8
    np.testing.assert_allclose(op.u.sum(), (P.m1 + P.m2) * P.g, rtol=1e-10)
    # The launcher hangs L3 behind the centre of mass: the rear rotor carries its moment.
    np.testing.assert_allclose(op.u[1] * P.L2 - op.u[0] * P.L1, -P.m2 * P.g * FREE.L3,
                               rtol=1e-9)
    np.testing.assert_allclose([x["x_pld"], x["y_pld"], x["phi"]],
                               [-FREE.L3, -P.L4 - P.m2 * P.g / P.k_y, 0.0], rtol=1e-10,
                               atol=1e-12)


@settings(max_examples=30, deadline=None)
@given(x=states, mount=mounts)
def test_mount_dissipates_exactly_its_damping_power(x, mount):
    """Rotors off, no recoil: dE/dt = -(c_x dx'^2 + c_y dy'^2 + c_theta (phi' - theta')^2),
    to the central difference's rounding, eps |E| / H (a stiff mount stores kilojoules)."""
    params = dataclasses.replace(P, tau_motor=0.0, **mount)
    xdot = planar6dof.build(params).xdot(x, np.zeros(2), np.zeros(1))
    rate = along(lambda v: deflection(params, v), x, xdot)
    loss = (params.c_x * rate[0] ** 2 + params.c_y * rate[1] ** 2
            + params.c_theta * (x[11] - x[8]) ** 2)
    rounding = 10 * np.finfo(float).eps * abs(energy(params, x)) / H
    np.testing.assert_allclose(along(lambda v: energy(params, v), x, xdot), -loss,
                               atol=1e-6 * (1 + loss) + rounding)


@settings(max_examples=30, deadline=None)
@given(x=states, mount=mounts, thrust=st.tuples(st.floats(0, 14), st.floats(0, 14)),
       recoil=st.floats(-500.0, 500.0))
def test_momentum_balances(x, mount, thrust, recoil):
    """Linear and angular momentum change only by the external forces and their moments."""
    params = dataclasses.replace(P, tau_motor=0.0, **mount)
    xdot = planar6dof.build(params).xdot(x, np.array(thrust), np.array([recoil]))
    r = rot(x[2])
    barrel = np.array([np.cos(x[5]), np.sin(x[5])])
    rotors = [(x[0:2] + r @ [-params.L1, 0.0], r @ [0.0, thrust[0]]),
              (x[0:2] + r @ [params.L2, 0.0], r @ [0.0, thrust[1]])]
    force = (sum(f for _, f in rotors) + recoil * barrel
             - np.array([0.0, (params.m1 + params.m2) * params.g]))
    moment = (sum(cross(at, f) for at, f in rotors) + cross(x[3:5], recoil * barrel)
              - params.g * (params.m1 * x[0] + params.m2 * x[3]))
    np.testing.assert_allclose(params.m1 * xdot[6:8] + params.m2 * xdot[9:11], force,
                               rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(along(lambda v: angular_momentum(params, v), x, xdot), moment,
                               rtol=1e-7, atol=1e-7)


def test_mount_modes_match_two_body_oscillators():
    """Mount at both centres of mass (L3 = L4 = 0): three decoupled two-body modes."""
    params = dataclasses.replace(P, tau_motor=0.0, L3=0.0, L4=0.0, k_x=3000.0, k_y=5000.0,
                                 k_theta=20.0, c_x=4.0, c_y=6.0, c_theta=0.01)
    model = planar6dof.build(params)
    x = ca.SX.sym("x", model.nx)
    a = np.array(ca.Function("A", [x], [ca.jacobian(model.f(x, 0, 0, model.p), x)])(
        np.zeros(model.nx)))
    mu = P.m1 * P.m2 / (P.m1 + P.m2)
    nu = P.I1 * P.I2 / (P.I1 + P.I2)
    expected = []
    for k, c, mass in ((3000.0, 4.0, mu), (5000.0, 6.0, mu), (20.0, 0.01, nu)):
        sigma = c / (2 * mass)
        wd = np.sqrt(k / mass - sigma ** 2)
        expected += [-sigma + 1j * wd, -sigma - 1j * wd]
    ev = np.linalg.eigvals(a)
    moving = ev[np.abs(ev) > 1e-6]
    key = lambda z: (round(abs(z.imag), 6), z.imag)  # noqa: E731
    np.testing.assert_allclose(sorted(moving, key=key), sorted(expected, key=key), rtol=1e-9)
    assert np.sum(np.abs(ev) <= 1e-6) == 6  # rigid-body translations and rotation


def test_defaults_reduce_to_the_planar3dof_body():
    rigid = Planar3DofParams()
    mu = P.m1 * P.m2 / (P.m1 + P.m2)
    np.testing.assert_allclose(P.m1 + P.m2, rigid.m, rtol=1e-12)
    np.testing.assert_allclose(P.I1 + P.I2 + mu * (P.L3 ** 2 + P.L4 ** 2), rigid.I, rtol=2e-3)


def test_stiff_mount_moves_like_one_rigid_body():
    """Well below the mount modes, pitch and heave answer the combined inertia and mass."""
    params = dataclasses.replace(P, tau_motor=0.0, k_x=1e6, k_y=1e6, k_theta=1e4)
    model = planar6dof.build(params)
    lin = linearize(model, operating_point(model))
    w = 2.0
    response = lin.C @ np.linalg.solve(1j * w * np.eye(model.nx) - lin.A, lin.B)
    torque = np.array([-1.0, 1.0]) / (2 * P.L1)  # unit pitch moment at constant total thrust
    heave = np.array([0.5, 0.5])  # unit total thrust
    mu = P.m1 * P.m2 / (P.m1 + P.m2)
    inertia = P.I1 + P.I2 + mu * P.L4 ** 2
    np.testing.assert_allclose((response @ torque)[2] * -w ** 2, 1 / inertia, rtol=1e-3)
    np.testing.assert_allclose((response @ heave)[1] * -w ** 2, 1 / (P.m1 + P.m2), rtol=1e-3)


def test_recoil_pushes_the_launcher_along_its_barrel():
    model = planar6dof.build(dataclasses.replace(P, tau_motor=0.0))
    x = np.zeros(12)
    x[[3, 4, 5]] = [0.01, -0.07, 0.4]
    kick = model.xdot(x, np.zeros(2), np.array([300.0])) - model.xdot(x, np.zeros(2))
    expected = np.zeros(12)
    expected[[9, 10]] = 300.0 * np.array([np.cos(0.4), np.sin(0.4)]) / P.m2
    np.testing.assert_allclose(kick, expected, atol=1e-9)


def test_default_mount_modes_near_15_hz():
    model = planar6dof.build(P)
    lin = linearize(model, operating_point(model))
    ev = lin.poles()
    mount = ev[np.abs(ev.imag) > 10.0]
    np.testing.assert_allclose(np.abs(mount) / (2 * np.pi), 15.0, rtol=0.06)
    np.testing.assert_allclose(-mount.real / np.abs(mount), 0.1, rtol=0.1)
