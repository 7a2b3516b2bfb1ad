"""AD linearisation against closed forms: an already linear plant, and planar3dof at hover."""

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pytest

from recoilctl.linearize.linear_model import linearize
from recoilctl.ocp.plants import planar3dof as P
from recoilctl.ocp.plants.model import PlantModel, assemble, parameter_symbols
from recoilctl.ocp.plants.params import param
from recoilctl.ocp.plants.signals import Signal, names
from recoilctl.ocp.plants.trim import operating_point


@dataclass(frozen=True)
class SpringParams:
    m: float = param(2.0, "kg", "mass", minimum=0.0)
    k: float = param(3.0, "N/m", "spring stiffness", minimum=0.0)
    c: float = param(0.5, "N*s/m", "damper coefficient", minimum=0.0)


def _spring_mass_damper(params: SpringParams = SpringParams()) -> PlantModel:
    """m x'' = u + d - k x - c x'; outputs the position and the net force m x''."""
    p, s = parameter_symbols(params)
    x, u, d = ca.SX.sym("x", 2), ca.SX.sym("u", 1), ca.SX.sym("d", 1)
    net = u + d - s["k"] * x[0] - s["c"] * x[1]
    return assemble("spring_mass_damper", params,
                    states=(Signal("x", "m", "position"), Signal("x_dot", "m/s", "velocity")),
                    controls=(Signal("u", "N", "applied force"),),
                    disturbances=(Signal("d", "N", "recoil force"),),
                    outputs=(Signal("x", "m", "position"), Signal("net", "N", "net force")),
                    x=x, u=u, d=d, p=p, xdot=ca.vertcat(x[1], net / s["m"]),
                    y=ca.vertcat(x[0], net), u_min=np.array([-10.0]), u_max=np.array([10.0]),
                    u_nominal=np.array([0.0]))


@dataclass(frozen=True)
class _PID:
    """u = u* - kp (x - x*) - kd x' - ki z,  z' = x - x*."""

    kp: float
    kd: float
    ki: float
    x_ref: float
    u_ref: float
    kind: str = "pid"

    @property
    def internal_states(self):
        return (Signal("int_x", "m*s", "integral of the position error"),)

    @property
    def law(self) -> ca.Function:
        x, z = ca.SX.sym("x", 2), ca.SX.sym("z", 1)
        e = x[0] - self.x_ref
        u = self.u_ref - self.kp * e - self.kd * x[1] - self.ki * z
        return ca.Function("pid", [x, z], [u, e])


@pytest.mark.parametrize("position", [0.0, 0.2, -1.5])
def test_linear_plant_linearises_exactly(position):
    pr = SpringParams()
    model = _spring_mass_damper(pr)
    op = operating_point(model, state={"x": position})
    np.testing.assert_allclose(op.u, [pr.k * position], atol=1e-12)
    lin = linearize(model, op)
    a = np.array([[0.0, 1.0], [-pr.k / pr.m, -pr.c / pr.m]])
    b = np.array([[0.0], [1.0 / pr.m]])
    np.testing.assert_allclose(lin.A, a, atol=1e-12)
    np.testing.assert_allclose(lin.B, b, atol=1e-12)
    np.testing.assert_allclose(lin.E, b, atol=1e-12)
    np.testing.assert_allclose(lin.C, [[1.0, 0.0], [-pr.k, -pr.c]], atol=1e-12)
    np.testing.assert_allclose(lin.D, [[0.0], [1.0]], atol=1e-12)
    assert names(lin.inputs) == ("u",) and names(lin.outputs) == ("x", "net")
    assert not lin.closed_loop


def test_closed_loop_linearisation_is_the_textbook_feedback_formula():
    pr = SpringParams()
    model = _spring_mass_damper(pr)
    op = operating_point(model, state={"x": 0.2})
    pid = _PID(kp=4.0, kd=1.5, ki=0.7, x_ref=0.2, u_ref=float(op.u[0]))
    lin = linearize(model, op, controller=pid)
    a, b = np.array([[0.0, 1.0], [-pr.k / pr.m, -pr.c / pr.m]]), np.array([[0.0], [1.0 / pr.m]])
    k_x, k_z = np.array([[-pid.kp, -pid.kd]]), np.array([[-pid.ki]])
    a_cl = np.block([[a + b @ k_x, b @ k_z], [np.array([[1.0, 0.0]]), np.zeros((1, 1))]])
    c, d = np.array([[1.0, 0.0], [-pr.k, -pr.c]]), np.array([[0.0], [1.0]])
    np.testing.assert_allclose(lin.A, a_cl, atol=1e-12)
    np.testing.assert_allclose(lin.B, np.vstack([b, [[0.0]]]), atol=1e-12)
    np.testing.assert_allclose(lin.E, lin.B, atol=0)
    np.testing.assert_allclose(lin.C, np.hstack([c + d @ k_x, d @ k_z]), atol=1e-12)
    np.testing.assert_allclose(lin.D, [[0.0], [1.0]], atol=1e-12)  # the recoil d feeds "net"
    assert names(lin.states) == ("x", "x_dot", "int_x") and names(lin.inputs) == ("d",)
    # Characteristic polynomial of m s^3 + (c + kd) s^2 + (k + kp) s + ki.
    np.testing.assert_allclose(np.poly(lin.A), np.array([pr.m, pr.c + pid.kd, pr.k + pid.kp,
                                                         pid.ki]) / pr.m, rtol=1e-12)


@pytest.mark.parametrize("params", [P.Planar3DofParams(),
                                    P.Planar3DofParams(m=1.0, I=10.0, tau_motor=0.0,
                                                       f_max=100.0)])
def test_planar3dof_hover_jacobians_match_the_closed_form(params):
    """Eq. (3.7)-(3.9) at hover: x'' = -g theta + F4/m, y'' = (dF1 + dF2 + F3)/m,
    theta'' = (-L1 dF1 + L2 dF2 + tau)/I, actuators F' = (F_cmd - F)/tau_motor."""
    model = P.build(params)
    lin = linearize(model, operating_point(model))
    m, inertia, g = params.m, params.I, params.g
    lagged = params.tau_motor > 0
    n = 8 if lagged else 6
    a, b, e = np.zeros((n, n)), np.zeros((n, 2)), np.zeros((n, 3))
    a[0:3, 3:6] = np.eye(3)
    a[3, 2] = -g
    forces = np.array([[1.0 / m, 1.0 / m], [-params.L1 / inertia, params.L2 / inertia]])
    if lagged:
        a[4:6, 6:8] = forces
        a[6:8, 6:8] = -np.eye(2) / params.tau_motor
        b[6:8, :] = np.eye(2) / params.tau_motor
    else:
        b[4:6, :] = forces
    e[4, 0], e[3, 1], e[5, 2] = 1.0 / m, 1.0 / m, 1.0 / inertia
    np.testing.assert_allclose(lin.A, a, atol=1e-12)
    np.testing.assert_allclose(lin.B, b, atol=1e-12)
    np.testing.assert_allclose(lin.E, e, atol=1e-12)
    np.testing.assert_allclose(lin.C, np.eye(3, n), atol=0)
    np.testing.assert_allclose(lin.D, np.zeros((3, 2)), atol=0)
