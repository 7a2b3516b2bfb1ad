"""Parameter declarations every plant shares: the iris-class airframe's gravity, rotor lag and
thrust limit, declared once so that their defaults and sources stay the same everywhere."""

from __future__ import annotations

from typing import Any

from recoilctl.ocp.plants.params import param

IRIS = "PX4 SITL iris model (Tools/sitl_gazebo/models/iris/iris.sdf)"
"""Source of the airframe defaults."""


def gravity() -> Any:
    """``g`` [m/s^2]: the thesis's 9.81."""
    return param(9.81, "m/s^2", "gravitational acceleration (thesis value)", minimum=0.0)


def motor_lag(what: str = "rotor thrust") -> Any:
    """``tau_motor`` [s]: first-order lag of ``what``, 0 = ideal."""
    return param(0.02, "s", f"{what} time constant, 0 = ideal (between the 12.5 ms up / "
                 f"25 ms down constants of the {IRIS})", minimum=0.0, strict=False)


def side_thrust() -> Any:
    """``f_max`` [N]: the thrust limit of one side of a planar model (two iris rotors)."""
    return param(14.14, "N", "maximum thrust of one side (two iris rotors: "
                 "2 x 5.84e-6 x 1100^2)", minimum=0.0)
