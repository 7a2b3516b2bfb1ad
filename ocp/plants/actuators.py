"""First-order actuator lag shared by every plant (motor spin-up/down as one time constant)."""

from __future__ import annotations

import casadi as ca

from recoilctl.ocp.plants.signals import Signal


def first_order_lag(commands: tuple[Signal, ...], u: ca.SX, tau: ca.SX, lagged: bool
                    ) -> tuple[tuple[Signal, ...], ca.SX, ca.SX, ca.SX]:
    """Actuator states that follow the commands with time constant ``tau``.

    .. math:: \\dot a_i = (u_i - a_i) / \\tau

    Parameters
    ----------
    commands : tuple of Signal
        The commanded controls (their names get the suffix ``_act`` as states).
    u : casadi.SX
        Symbolic command vector.
    tau : casadi.SX
        Time constant [s] (symbolic parameter).
    lagged : bool
        ``False`` for ideal actuators: no states, the actual value is the command.

    Returns
    -------
    states : tuple of Signal
        Actuator states (empty when ideal).
    a : casadi.SX
        Symbolic actuator state vector (empty when ideal).
    a_dot : casadi.SX
        Their derivatives.
    actual : casadi.SX
        What the plant feels: ``a`` when lagged, ``u`` when ideal.
    """
    if not lagged:
        return (), ca.SX(0, 1), ca.SX(0, 1), u
    states = tuple(Signal(c.name + "_act", c.unit, f"actual {c.description} (first-order lag)")
                   for c in commands)
    a = ca.SX.sym("a", len(commands))
    return states, a, (u - a) / tau, a
