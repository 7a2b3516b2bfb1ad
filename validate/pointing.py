"""Where the barrel points: its direction in the aim frame, from the attitude.

Planar plants (one aim angle, e.g. ``theta``) carry the barrel along body -x; with the
counter-clockwise angle the barrel's elevation is :math:`-(\\theta - \\theta_{aim})` and its
azimuth is zero. Three-axis plants (``phi, theta, psi``) fire along the body vector
:math:`\\hat n`; the barrel direction is :math:`d = R(\\eta)\\hat n` with
:math:`R = R_z(\\psi) R_y(\\theta) R_x(\\phi)` (Eq. (2.33)) and the aim is
:math:`a = R(\\eta_{aim})\\hat n`. Elevation and azimuth are taken in the aim frame (forward
:math:`a`, right :math:`r = a \\times e_z / |a \\times e_z|`, up :math:`r \\times a`), azimuth
positive to the right seen from behind the launcher.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np
from scipy.spatial.transform import Rotation

PLANAR = ("theta",)
QUAD3D_LAUNCHER_DIRECTION = (1.0, 0.0, 0.0)


def _rotate(eta: np.ndarray, n: np.ndarray) -> np.ndarray:
    """:math:`R_z(\\psi) R_y(\\theta) R_x(\\phi)\\,n` for rows ``eta = (phi, theta, psi)``."""
    return Rotation.from_euler("ZYX", np.asarray(eta)[:, ::-1]).apply(n)


def aim_frame(aim_direction: np.ndarray) -> np.ndarray:
    """Rows forward, right, up of the aim frame (inertial z up) for a unit aim direction."""
    right = np.cross(aim_direction, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:
        raise ValueError("the aim is vertical: no horizontal/vertical split of the error")
    right /= np.linalg.norm(right)
    return np.vstack([aim_direction, right, np.cross(right, aim_direction)])


def directions(attitude_states: tuple[str, ...], attitude: np.ndarray, aim: np.ndarray,
               launcher_direction: Sequence[float] | None = None) -> np.ndarray:
    """Barrel directions in the aim frame (forward, right, up), one unit row per attitude row.

    Parameters
    ----------
    attitude_states : tuple of str
        Names of the columns of ``attitude``: one planar angle (the barrel fires along the
        body -x of the body it belongs to) or the Z-Y-X Euler angles ``("phi", "theta",
        "psi")``.
    attitude : numpy.ndarray
        Attitude rows ``(M, n_att)`` [rad].
    aim : numpy.ndarray
        Aimed attitude [rad].
    launcher_direction : sequence of float, optional
        Body direction of fire (three-axis plants; default body +x, the quad3d default).
    """
    if len(attitude_states) == 1:
        if launcher_direction is not None:
            raise ValueError("a planar plant fires along body -x; launcher_direction is for "
                             "three-axis attitudes")
        elevation = -np.angle(np.exp(1j * (attitude[:, 0] - aim[0])))
        return np.column_stack([np.cos(elevation), np.zeros_like(elevation),
                                np.sin(elevation)])
    if len(attitude_states) == 3:
        n = np.asarray(QUAD3D_LAUNCHER_DIRECTION if launcher_direction is None
                       else launcher_direction, dtype=float)
        n = n / np.linalg.norm(n)
        frame = aim_frame(_rotate(aim[None, :], n)[0])
        return _rotate(attitude, n) @ frame.T
    raise ValueError(f"no pointing geometry for attitude states {attitude_states}")


def off_aim_deg(d: np.ndarray) -> np.ndarray:
    """Angle of aim-frame directions from the aim (forward axis) [deg]."""
    return np.degrees(np.arctan2(np.hypot(d[:, 1], d[:, 2]), d[:, 0]))


def elevation_azimuth_deg(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Elevation :math:`\\arcsin d_u` and azimuth :math:`\\operatorname{atan2}(d_r, d_f)` of
    aim-frame directions [deg]."""
    return (np.degrees(np.arcsin(np.clip(d[:, 2], -1.0, 1.0))),
            np.degrees(np.arctan2(d[:, 1], d[:, 0])))
