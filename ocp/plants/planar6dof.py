"""Planar multirotor and launcher (PLD) joined by a spring-damper mount, thesis Eq. (3.1)-(3.6).

Frames and signs as :mod:`recoilctl.ocp.plants.planar3dof`: inertial x horizontal, y up, angles
counter-clockwise; rotor 1 sits ``L1`` behind the quadcopter's centre of mass, rotor 2 ``L2``
ahead. The launcher's centre of mass rests at the mount point, ``L3`` behind (body -x) and
``L4`` below (body -y) the quadcopter's centre of mass, its barrel parallel to body x.

The mount is three springs and dampers acting on the deflection of the launcher's centre of
mass from its rest point, measured in quadcopter body axes, and on the relative angle:

.. math::
    w = R(\\theta)^T (p_2 - p_1),\\quad \\delta = w - (-L_3, -L_4),\\quad
    \\dot\\delta = R(\\theta)^T (\\dot p_2 - \\dot p_1) - \\dot\\theta\\, S\\, w

with :math:`S = [[0, -1], [1, 0]]`. The mount's force on the quadcopter, in body axes, is
:math:`(F_4, F_3) = K\\delta + C\\dot\\delta` (``F4`` along body x, ``F3`` along the thrust
axis), its torque is
:math:`\\tau = k_\\theta(\\phi - \\theta) + c_\\theta(\\dot\\phi - \\dot\\theta)`, and
the launcher feels the opposite. These are the generalised forces of the spring energy
:math:`\\tfrac12 \\delta^T K \\delta + \\tfrac12 k_\\theta (\\phi-\\theta)^2` and of the matching
dissipation function, so the model conserves energy without dampers and angular momentum
always. That puts the mount force's lever arms at the deflected point
(:math:`L_3 - \\delta_x`, :math:`L_4 - \\delta_y`) where Eq. (3.3) prints the rest offsets
(``ocp/ERRATA.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from recoilctl.ocp.plants import planar3dof
from recoilctl.ocp.plants.actuators import first_order_lag
from recoilctl.ocp.plants.airframe import IRIS, gravity, motor_lag, side_thrust
from recoilctl.ocp.plants.model import PlantModel, assemble, parameter_symbols
from recoilctl.ocp.plants.params import param, validate
from recoilctl.ocp.plants.signals import Signal

MOUNT = ("soft mount tuned to ~15 Hz, clear of the ~1 Hz attitude loop and the 250 Hz "
         "controller rate, as elastomer gimbal isolators on multirotors")


@dataclass(frozen=True)
class Planar6DofParams:
    """Parameters of :func:`build`; defaults are the planar3dof airframe and pistol, split.

    The PX4 SITL iris airframe (1.5 kg, Iyy = 0.029125 kg m^2) carries the thesis's 0.68 kg
    pistol (Fig. 2.7) 0.0727 m below its own centre of mass, i.e. 5 cm below the combined one,
    so that a rigid mount gives back the planar3dof defaults (m = 2.18 kg, I = 0.0331 kg m^2).
    The mount's stiffnesses put its translational modes at
    :math:`\\sqrt{k/\\mu}/2\\pi = 14.7` Hz (reduced mass :math:`\\mu` = 0.468 kg) and its
    rotational mode near 15 Hz, with damping ratio ~0.1 (elastomer loss factor ~0.2).
    """

    m1: float = param(1.5, "kg", f"quadcopter mass without the launcher ({IRIS})", minimum=0.0)
    I1: float = param(0.029125, "kg*m^2", f"quadcopter pitch inertia ({IRIS} Iyy)",
                      minimum=0.0)
    m2: float = param(0.68, "kg", "launcher mass (thesis Fig. 2.7, 680 g pistol)", minimum=0.0)
    I2: float = param(0.0015, "kg*m^2", "launcher pitch inertia about its centre of mass: "
                      "0.68 kg x (0.163 m)^2 / 12 (thesis Fig. 2.7 length)", minimum=0.0)
    L1: float = param(0.13, "m", f"rotor 1 (rear) lever arm ({IRIS} rotor x-offset)",
                      minimum=0.0)
    L2: float = param(0.13, "m", f"rotor 2 (front) lever arm ({IRIS} rotor x-offset)",
                      minimum=0.0)
    L3: float = param(0.0, "m", "mount point behind the quadcopter's centre of mass (body -x)")
    L4: float = param(0.0727, "m", "mount point below the quadcopter's centre of mass (body "
                      "-y): 5 cm below the combined centre of mass + 0.0227 m airframe shift")
    k_x: float = param(4000.0, "N/m", f"mount stiffness along body x ({MOUNT})", minimum=0.0)
    k_y: float = param(4000.0, "N/m", f"mount stiffness along the thrust axis ({MOUNT})",
                       minimum=0.0)
    k_theta: float = param(12.0, "N*m/rad", f"mount torsional stiffness ({MOUNT})",
                           minimum=0.0)
    c_x: float = param(8.7, "N*s/m", "mount damping along body x (zeta ~0.1)", minimum=0.0,
                       strict=False)
    c_y: float = param(8.7, "N*s/m", "mount damping along the thrust axis (zeta ~0.1)",
                       minimum=0.0, strict=False)
    c_theta: float = param(0.026, "N*m*s/rad", "mount torsional damping (zeta ~0.1)",
                           minimum=0.0, strict=False)
    g: float = gravity()
    tau_motor: float = motor_lag()
    f_max: float = side_thrust()


STATES = (
    Signal("x", "m", "quadcopter horizontal position, inertial frame"),
    Signal("y", "m", "quadcopter height, inertial frame (up)"),
    Signal("theta", "rad", "quadcopter pitch angle, counter-clockwise"),
    Signal("x_pld", "m", "launcher centre of mass, horizontal, inertial frame"),
    Signal("y_pld", "m", "launcher centre of mass, height, inertial frame"),
    Signal("phi", "rad", "launcher barrel angle, counter-clockwise"),
    Signal("x_dot", "m/s", "quadcopter horizontal velocity"),
    Signal("y_dot", "m/s", "quadcopter vertical velocity"),
    Signal("theta_dot", "rad/s", "quadcopter pitch rate"),
    Signal("x_pld_dot", "m/s", "launcher horizontal velocity"),
    Signal("y_pld_dot", "m/s", "launcher vertical velocity"),
    Signal("phi_dot", "rad/s", "launcher pitch rate"),
)
CONTROLS = planar3dof.CONTROLS
DISTURBANCES = (
    Signal("F5", "N", "recoil force on the launcher along its barrel axis (cos phi, sin phi)"),
)
OUTPUTS = STATES[:6]


def _rot(angle: ca.SX) -> ca.SX:
    return ca.vertcat(ca.horzcat(ca.cos(angle), -ca.sin(angle)),
                      ca.horzcat(ca.sin(angle), ca.cos(angle)))


def _cross(a: ca.SX, b: ca.SX) -> ca.SX:
    return a[0] * b[1] - a[1] * b[0]


def build(params: Planar6DofParams = Planar6DofParams()) -> PlantModel:
    """Build the sprung-launcher planar model.

    .. math::
        m_1 \\ddot x_1 &= -(F_1 + F_2 + F_3)\\sin\\theta + F_4\\cos\\theta            && (3.1)\\\\
        m_1 \\ddot y_1 &= -m_1 g + (F_1 + F_2 + F_3)\\cos\\theta + F_4\\sin\\theta     && (3.2)\\\\
        I_1 \\ddot\\theta &= -F_1 L_1 + F_2 L_2 - F_3 (L_3 - \\delta_x)
                           + F_4 (L_4 - \\delta_y) + \\tau                            && (3.3)\\\\
        m_2 \\ddot x_2 &= F_5\\cos\\phi - F_4\\cos\\theta + F_3\\sin\\theta            && (3.4)\\\\
        m_2 \\ddot y_2 &= -m_2 g + F_5\\sin\\phi - F_4\\sin\\theta - F_3\\cos\\theta   && (3.5)\\\\
        I_2 \\ddot\\phi &= -\\tau                                                    && (3.6)

    ``F3``, ``F4`` and ``tau`` are the mount's spring-damper force and torque (module
    docstring); ``F5`` is the recoil disturbance. Trim solves for the launcher's states
    (``x_pld``, ``y_pld``, ``phi``: its sag under its weight) as well as the thrusts. With
    ``tau_motor > 0`` the thrusts follow the commands through a first-order lag (states
    ``F1_act``, ``F2_act``).
    """
    validate(params)
    p, s = parameter_symbols(params)
    q = ca.SX.sym("q", 12)
    u = ca.SX.sym("u", 2)
    d = ca.SX.sym("d", 1)
    lag_states, a, a_dot, thrust = first_order_lag(CONTROLS, u, s["tau_motor"],
                                                   params.tau_motor > 0)
    theta, phi = q[2], q[5]
    theta_dot, phi_dot = q[8], q[11]
    rot = _rot(theta)
    w = rot.T @ (q[3:5] - q[0:2])
    w_dot = rot.T @ (q[9:11] - q[6:8]) + theta_dot * ca.vertcat(w[1], -w[0])
    delta = w + ca.vertcat(s["L3"], s["L4"])
    body_force = (ca.vertcat(s["k_x"], s["k_y"]) * delta
                  + ca.vertcat(s["c_x"], s["c_y"]) * w_dot)
    tau = s["k_theta"] * (phi - theta) + s["c_theta"] * (phi_dot - theta_dot)
    mount_force = rot @ body_force
    f1, f2 = thrust[0], thrust[1]
    gravity = ca.vertcat(0, -s["g"])
    acc1 = gravity + (rot @ ca.vertcat(0, f1 + f2) + mount_force) / s["m1"]
    theta_dd = (-f1 * s["L1"] + f2 * s["L2"] + _cross(w, body_force) + tau) / s["I1"]
    recoil = d[0] * ca.vertcat(ca.cos(phi), ca.sin(phi))
    acc2 = gravity + (recoil - mount_force) / s["m2"]
    phi_dd = -tau / s["I2"]
    x = ca.vertcat(q, a)
    xdot = ca.vertcat(q[6:], acc1, theta_dd, acc2, phi_dd, a_dot)
    weight = (params.m1 + params.m2) * params.g
    hover = weight / (params.L1 + params.L2) * np.array([params.L2, params.L1])
    return assemble("planar6dof", params, states=STATES + lag_states, controls=CONTROLS,
                    disturbances=DISTURBANCES, outputs=OUTPUTS, x=x, u=u, d=d, p=p,
                    xdot=xdot, y=q[:6], u_min=np.zeros(2), u_max=np.full(2, params.f_max),
                    u_nominal=np.minimum(hover, params.f_max),
                    actuator_states=tuple(sig.name for sig in lag_states),
                    trim_free=("x_pld", "y_pld", "phi"),
                    thrust_to_weight=2 * params.f_max / weight,
                    source="thesis Eq. (3.1)-(3.6), mount derived from its energy",
                    aim=("phi",))
