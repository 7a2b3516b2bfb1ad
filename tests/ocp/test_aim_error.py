"""The OCPs' pointing error and tilt in CasADi: closed-form rotations, the validation's own
measure (scipy rotations, :mod:`recoilctl.validate.pointing`) as the second method, and a
bound that means what it says in a tiny NLP with a closed-form optimum."""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from recoilctl.ocp.limit import aim_error
from recoilctl.ocp.plants import planar3dof, quad3d
from recoilctl.validate.pointing import directions, off_aim_deg

QUAD = quad3d.build()
SIDEWAYS = quad3d.build(quad3d.Quad3dParams(launcher_direction=(0.0, 2.0, 0.0)))
angle = st.floats(-1.2, 1.2)


def error_deg(model, eta, aim=(0.0, 0.0, 0.0)) -> float:
    values = aim_error.error_expression(model, ca.DM(np.reshape(eta, (3, 1))), aim)
    return float(np.degrees(aim_error.error_of(model, np.asarray(ca.DM(values)))[0]))


@pytest.mark.parametrize("eta, model, expected", [
    ((0.3, 0.0, 0.0), QUAD, 0.0),            # rolling about the barrel does not turn it
    ((0.0, 0.2, 0.0), QUAD, 0.2),
    ((0.0, 0.0, -0.25), QUAD, 0.25),
    ((0.4, 0.0, 0.0), SIDEWAYS, 0.4),        # a barrel along body y turns with the roll
    ((0.0, 0.3, 0.0), SIDEWAYS, 0.0),
])
def test_single_axis_rotations(eta, model, expected):
    assert error_deg(model, eta) == pytest.approx(np.degrees(expected), abs=1e-9)


@settings(max_examples=60, deadline=None)
@given(eta=st.tuples(angle, angle, angle), aim=st.tuples(angle, angle, angle),
       n=st.tuples(st.floats(0.2, 1.0), st.floats(-1.0, 1.0), st.floats(-0.5, 0.5)))
def test_error_is_the_validations_off_aim_angle(eta, aim, n):
    """The chord form against scipy's Z-Y-X rotation of the barrel, any aim and direction
    (kept off the vertical, where the aim frame is undefined)."""
    model = quad3d.build(quad3d.Quad3dParams(launcher_direction=n))
    d = directions(aim_error.THREE_AXIS, np.array([eta]), np.array(aim), n)
    assert error_deg(model, eta, aim) == pytest.approx(off_aim_deg(d)[0], abs=1e-7)


def test_planar_error_is_the_signed_angle():
    model = planar3dof.build()
    values = aim_error.error_expression(model, ca.DM([[0.1, -0.3]]), (0.05,))
    assert np.asarray(ca.DM(values)).ravel() == pytest.approx([0.05, -0.35])
    assert aim_error.error_of(model, np.asarray(ca.DM(values))) == pytest.approx([0.05, 0.35])


@settings(max_examples=40, deadline=None)
@given(phi=angle, theta=angle, psi=angle)
def test_tilt_is_the_body_axis_angle_from_vertical(phi, theta, psi):
    x = np.zeros((1, QUAD.nx))
    for name, v in (("phi", phi), ("theta", theta), ("psi", psi)):
        x[0, QUAD.state_index(name)] = v
    body_z = quad3d.rotation_zyx(phi, theta, psi) @ ca.DM([0.0, 0.0, 1.0])
    expected = np.arccos(np.clip(float(body_z[2]), -1.0, 1.0))
    assert aim_error.tilt_rad(QUAD, x)[0] == pytest.approx(expected, abs=1e-9)


def test_a_bound_is_the_error_the_optimum_reaches():
    """max psi subject to error <= 2 deg with the barrel's pitch free: the barrel can only
    yaw 2 deg, and pitching it does not help (closed form: psi* = 2 deg, theta* = 0)."""
    opti = ca.Opti()
    eta = opti.variable(3)
    opti.subject_to(eta[0] == 0)
    opti.subject_to(opti.bounded(-0.5, eta[1:], 0.5))
    err = aim_error.bound_error(opti, QUAD, eta, (0.0, 0.0, 0.0), np.radians(2.0))
    opti.minimize(-eta[2])
    opti.set_initial(eta, [0.0, 0.01, 0.01])
    opti.solver("ipopt", {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes"}})
    sol = opti.solve()
    assert np.degrees(sol.value(eta)[1:]) == pytest.approx([0.0, 2.0], abs=1e-6)
    assert np.degrees(aim_error.error_of(QUAD, sol.value(err))) == pytest.approx([2.0])
