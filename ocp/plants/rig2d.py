"""Cantilever test rig of the thesis's experiments, Eq. (4.1)-(4.8), torque balance over ``I``.

A two-rotor frame is pivoted at the tip of a long vertical cantilever: the tip moves along x
(``x``, stiffness ``k_cantilever``), the frame pitches about the pivot (``theta``, counter-
clockwise as in :mod:`recoilctl.ocp.plants.planar3dof`), and the height is held (Eq. (4.3)). The
pivot is ``D`` above the frame's centre of mass, so the frame hangs as a pendulum and the
cantilever force :math:`F_3 = -k x` acts ``D`` above it; the launcher's barrel is ``Q`` below
the centre of mass. As printed, the pivot's vertical load is the full weight :math:`M g`
whatever the thrust, and the translation ignores the centre of mass's swing about the pivot.

Because the cantilever carries the weight, any total thrust trims the rig; ``hover_thrust``
chooses it (the thesis ran the motors at speed). The rig *without the gun* (Fig. 4.13,
Eq. (4.1)-(4.4)) is the same model with ``Q = 0``, the recoil input left at zero and the bare
frame's mass and inertia: :data:`BARE_RIG`.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from recoilctl.ocp.plants.actuators import first_order_lag
from recoilctl.ocp.plants.airframe import IRIS, gravity, motor_lag, side_thrust
from recoilctl.ocp.plants.model import PlantModel, assemble, parameter_symbols
from recoilctl.ocp.plants.params import ParameterError, param, validate
from recoilctl.ocp.plants.signals import Signal

BEAM = ("1 m 6061 aluminium flat bar, 25 mm x 6 mm, bent about its weak axis (assumed: the "
        "thesis gives no dimensions)")


@dataclass(frozen=True)
class Rig2dParams:
    """Parameters of :func:`build`; defaults are the planar3dof airframe and pistol on a beam.

    The frame is the iris-class airframe with the thesis's pistol (planar3dof defaults); the
    cantilever is a :data:`BEAM`, whose tip stiffness is :math:`3EI/l^3` = 93 N/m with
    E = 69 GPa, and whose effective tip mass is 33/140 of its 0.405 kg.
    """

    M: float = param(2.28, "kg", "equivalent sprung mass: 2.18 kg airframe + launcher "
                     "(planar3dof default) + 0.096 kg cantilever tip mass (33/140 of the beam)",
                     minimum=0.0)
    I: float = param(0.0331, "kg*m^2", "pitch inertia about the centre of mass (planar3dof "
                     "default)", minimum=0.0)
    L: float = param(0.13, "m", f"rotor lever arm ({IRIS} rotor x-offset)", minimum=0.0)
    D: float = param(0.05, "m", "pivot above the centre of mass (assumed; not given in the "
                     "thesis)", minimum=0.0, strict=False)
    Q: float = param(0.05, "m", "barrel below the centre of mass (planar3dof launcher offset)",
                     minimum=0.0, strict=False)
    k_cantilever: float = param(93.0, "N/m", f"cantilever tip stiffness 3EI/l^3 ({BEAM})",
                                minimum=0.0)
    g: float = gravity()
    tau_motor: float = motor_lag()
    f_max: float = side_thrust()
    hover_thrust: float = param(21.39, "N", "trim total thrust F1 + F2: the weight of the "
                                "2.18 kg airframe and launcher, as if hovering", minimum=0.0,
                                strict=False)


BARE_RIG = Rig2dParams(M=1.596, I=0.029125, Q=0.0, hover_thrust=14.72)
"""The rig without the gun: 1.5 kg iris airframe + 0.096 kg cantilever tip mass, iris Iyy,
no barrel offset, trim thrust the airframe's weight."""

STATES = (
    Signal("x", "m", "cantilever tip (pivot) displacement, horizontal"),
    Signal("theta", "rad", "frame pitch angle about the pivot, counter-clockwise"),
    Signal("x_dot", "m/s", "cantilever tip velocity"),
    Signal("theta_dot", "rad/s", "frame pitch rate"),
)
CONTROLS = (
    Signal("F1", "N", "thrust of the rear rotor pair (lever L behind the centre of mass)"),
    Signal("F2", "N", "thrust of the front rotor pair (lever L ahead of the centre of mass)"),
)
DISTURBANCES = (
    Signal("F4", "N", "recoil force along x, acting Q below the centre of mass"),
)
OUTPUTS = STATES[:2]


def build(params: Rig2dParams = Rig2dParams()) -> PlantModel:
    """Build the cantilever rig.

    .. math::
        M \\ddot x &= F_3 + F_4 - (F_1 + F_2)\\sin\\theta                       && (4.5)\\\\
        I \\ddot\\theta &= -F_3 D + F_4 Q - (F_1 - F_2) L - M g D \\sin\\theta     && (4.6)\\\\
        F_3 &= -k x                                                          && (4.8)

    (Eq. (4.2)/(4.6) print :math:`1/M` for the angular acceleration.) With ``tau_motor > 0``
    the thrusts follow the commands through a first-order lag (states ``F1_act``,
    ``F2_act``).

    Raises
    ------
    ParameterError
        For out-of-range parameters, or a ``hover_thrust`` above ``2 f_max``.
    """
    validate(params)
    if params.hover_thrust > 2 * params.f_max:
        raise ParameterError(f"hover_thrust: must be <= 2 f_max = {2 * params.f_max:g} N "
                             f"(got {params.hover_thrust!r})")
    p, s = parameter_symbols(params)
    q = ca.SX.sym("q", 4)
    u = ca.SX.sym("u", 2)
    d = ca.SX.sym("d", 1)
    lag_states, a, a_dot, thrust = first_order_lag(CONTROLS, u, s["tau_motor"],
                                                   params.tau_motor > 0)
    x, theta = q[0], q[1]
    f1, f2, f4 = thrust[0], thrust[1], d[0]
    f3 = -s["k_cantilever"] * x
    x_dd = (f3 + f4 - (f1 + f2) * ca.sin(theta)) / s["M"]
    theta_dd = (-f3 * s["D"] + f4 * s["Q"] - (f1 - f2) * s["L"]
                - s["M"] * s["g"] * s["D"] * ca.sin(theta)) / s["I"]
    xdot = ca.vertcat(q[2:], x_dd, theta_dd, a_dot)
    return assemble("rig2d", params, states=STATES + lag_states, controls=CONTROLS,
                    disturbances=DISTURBANCES, outputs=OUTPUTS, x=ca.vertcat(q, a), u=u, d=d,
                    p=p, xdot=xdot, y=q[:2], u_min=np.zeros(2), u_max=np.full(2, params.f_max),
                    u_nominal=np.full(2, params.hover_thrust / 2),
                    actuator_states=tuple(sig.name for sig in lag_states),
                    source="thesis Eq. (4.1)-(4.8), torque balance over I")
