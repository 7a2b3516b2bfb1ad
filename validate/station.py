"""Station keeping over a burst: how far the vehicle leaves its station, and how far it tilts.

The *station* is where the vehicle hovers before the burst: the position states
:math:`p = (x, y[, z])` of the scenario's start. Unlike the per-shot excursion of
:mod:`recoilctl.validate.metrics` (measured from the position at each shot, so that a
vehicle sliding back a little at every shot looks still), the station excursion accumulates
over the whole burst:

.. math:: r_s = \\max_t \\|p(t) - p(0)\\|

The tilt is the angle between the vehicle's vertical axis and the inertial vertical: the pitch
:math:`|\\theta|` of a planar vehicle (a sprung launcher's own angle ``phi`` on ``planar6dof``
is not the vehicle's), and :math:`\\arccos(\\cos\\phi\\cos\\theta)` of the Z-Y-X Euler angles
``phi, theta, psi`` of a three-axis vehicle (the yaw does not tilt).
"""

from __future__ import annotations

import numpy as np

from recoilctl.validate.trajectory import Trajectory

POSITION_STATES = ("x", "y", "z")
"""Position states [m]; a planar plant has two of them (x, y)."""


def _names(traj: Trajectory) -> tuple[str, ...]:
    return tuple(s.name for s in traj.states)


def station_excursion_m(traj: Trajectory) -> float:
    """Peak distance of the position states from their start, :math:`r_s` [m].

    Raises
    ------
    ValueError
        For a trajectory without position states.
    """
    names = _names(traj)
    cols = [names.index(p) for p in POSITION_STATES if p in names]
    if not cols:
        raise ValueError("the trajectory has no position states (x, y, z)")
    moved = traj.x[:, cols] - traj.x[0, cols]
    return float(np.max(np.linalg.norm(moved, axis=1)))


def tilt_deg(traj: Trajectory) -> np.ndarray:
    """The body's tilt from level at every output sample [deg] (module docstring).

    Raises
    ------
    ValueError
        For a trajectory without a pitch state ``theta``.
    """
    names = _names(traj)
    if "theta" not in names:
        raise ValueError("the trajectory has no pitch state theta")
    theta = traj.x[:, names.index("theta")]
    if not {"phi", "psi"} <= set(names):
        return np.degrees(np.abs(np.angle(np.exp(1j * theta))))
    phi = traj.x[:, names.index("phi")]
    return np.degrees(np.arccos(np.clip(np.cos(phi) * np.cos(theta), -1.0, 1.0)))


def max_tilt_deg(traj: Trajectory) -> float:
    """Largest tilt over the trajectory [deg]."""
    return float(np.max(tilt_deg(traj)))
