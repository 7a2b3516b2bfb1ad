"""Planar (pitch-plane) multirotor with a rigidly mounted launcher, thesis Eq. (3.7)-(3.9).

The inertial frame has x horizontal and y up; ``theta`` is the counter-clockwise pitch angle, so
a positive ``theta`` tilts the thrust axis towards -x. Rotor 1 sits ``L1`` behind the centre of
mass (-x side), rotor 2 ``L2`` ahead of it.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from recoilctl.ocp.plants.actuators import first_order_lag
from recoilctl.ocp.plants.airframe import IRIS, gravity, motor_lag, side_thrust
from recoilctl.ocp.plants.model import PlantModel, assemble, parameter_symbols
from recoilctl.ocp.plants.params import param, validate
from recoilctl.ocp.plants.signals import Signal



@dataclass(frozen=True)
class Planar3DofParams:
    """Parameters of :func:`build`; defaults are an iris-class airframe carrying the thesis pistol.

    The defaults combine the PX4 SITL iris airframe (1.5 kg, Iyy = 0.029125 kg m^2, rotors
    0.13 m fore and aft of the centre of mass, rotor thrust constant 5.84e-6 N/(rad/s)^2 up to
    1100 rad/s, motor time constants 12.5 ms up / 25 ms down) with the thesis's 0.68 kg
    pistol (Fig. 2.7) whose barrel axis is 5 cm below the combined centre of mass.
    """

    m: float = param(2.18, "kg", f"total mass: 1.5 kg airframe ({IRIS}) + 0.68 kg launcher "
                     "(thesis Fig. 2.7)", minimum=0.0)
    I: float = param(0.0331, "kg*m^2", "pitch inertia about the centre of mass: iris "
                     "0.029125 + launcher point mass 0.05 m below + airframe COM shift "
                     "0.0227 m + launcher's own 0.68*0.163^2/12", minimum=0.0)
    L1: float = param(0.13, "m", f"rotor 1 (rear) lever arm ({IRIS} rotor x-offset)",
                      minimum=0.0)
    L2: float = param(0.13, "m", f"rotor 2 (front) lever arm ({IRIS} rotor x-offset)",
                      minimum=0.0)
    g: float = gravity()
    tau_motor: float = motor_lag()
    f_max: float = side_thrust()


STATES = (
    Signal("x", "m", "horizontal position, inertial frame"),
    Signal("y", "m", "height, inertial frame (up)"),
    Signal("theta", "rad", "pitch angle, counter-clockwise"),
    Signal("x_dot", "m/s", "horizontal velocity, inertial frame"),
    Signal("y_dot", "m/s", "vertical velocity, inertial frame"),
    Signal("theta_dot", "rad/s", "pitch rate"),
)
CONTROLS = (
    Signal("F1", "N", "thrust of rotor 1 (rear, lever L1)"),
    Signal("F2", "N", "thrust of rotor 2 (front, lever L2)"),
)
DISTURBANCES = (
    Signal("F3", "N", "recoil force along the body thrust axis"),
    Signal("F4", "N", "recoil force along body x"),
    Signal("tau", "N*m", "recoil torque about the centre of mass"),
)
OUTPUTS = STATES[:3]


def build(params: Planar3DofParams = Planar3DofParams()) -> PlantModel:
    """Build the rigid-launcher planar model.

    .. math::
        m \\ddot x &= -(F_1 + F_2 + F_3)\\sin\\theta + F_4\\cos\\theta   && (3.7)\\\\
        m \\ddot y &= -m g + (F_1 + F_2 + F_3)\\cos\\theta + F_4\\sin\\theta && (3.8)\\\\
        I \\ddot\\theta &= -F_1 L_1 + F_2 L_2 + \\tau                   && (3.9)

    With ``tau_motor > 0`` the rotor thrusts follow the commands through a first-order lag
    (states ``F1_act``, ``F2_act``).
    """
    validate(params)
    p, s = parameter_symbols(params)
    q = ca.SX.sym("q", 6)
    u = ca.SX.sym("u", 2)
    d = ca.SX.sym("d", 3)
    lag_states, a, a_dot, thrust = first_order_lag(CONTROLS, u, s["tau_motor"],
                                                   params.tau_motor > 0)
    theta = q[2]
    f1, f2 = thrust[0], thrust[1]
    f3, f4, tau = d[0], d[1], d[2]
    axial = f1 + f2 + f3
    acc = ca.vertcat(
        (-axial * ca.sin(theta) + f4 * ca.cos(theta)) / s["m"],
        -s["g"] + (axial * ca.cos(theta) + f4 * ca.sin(theta)) / s["m"],
        (-f1 * s["L1"] + f2 * s["L2"] + tau) / s["I"],
    )
    x = ca.vertcat(q, a)
    xdot = ca.vertcat(q[3:], acc, a_dot)
    weight = params.m * params.g
    hover = weight / (params.L1 + params.L2) * np.array([params.L2, params.L1])
    return assemble("planar3dof", params, states=STATES + lag_states, controls=CONTROLS,
                    disturbances=DISTURBANCES, outputs=OUTPUTS, x=x, u=u, d=d, p=p,
                    xdot=xdot, y=q[:3], u_min=np.zeros(2), u_max=np.full(2, params.f_max),
                    u_nominal=np.minimum(hover, params.f_max),
                    actuator_states=tuple(sig.name for sig in lag_states),
                    thrust_to_weight=2 * params.f_max / weight,
                    source="thesis Eq. (3.7)-(3.9)")
