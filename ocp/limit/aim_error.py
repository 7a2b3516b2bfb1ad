r"""The barrel's pointing error and the body's tilt as CasADi expressions, for the OCPs.

A planar plant's barrel turns with its one aim angle :math:`\alpha`, so its pointing error is
:math:`|\alpha - \alpha_{aim}|` and a bound on it is linear. A three-axis plant (Z-Y-X Euler
angles :math:`\eta = (\phi, \theta, \psi)`) fires along the body vector :math:`\hat n`; the
barrel points along :math:`d = R(\eta)\hat n` and the aim along
:math:`a = R(\eta_{aim})\hat n`, :math:`R = R_z(\psi) R_y(\theta) R_x(\phi)` (Eq. (2.33)).
The error is the angle :math:`e = \angle(d, a)`; a bound :math:`e \le s` is imposed on the
squared chord, smooth where the barrel is on aim (the norm is not):

.. math:: \|d - a\|^2 = 2 (1 - \cos e) \le 2 (1 - \cos s)

The tilt is the angle of the body's vertical axis from the inertial vertical:
:math:`|\theta|` on a planar plant and :math:`\arccos(\cos\phi\cos\theta)` on a three-axis
one, bounded as :math:`\cos\phi\cos\theta \ge \cos\bar\theta`. These are the measures of
:mod:`recoilctl.validate.pointing` and :mod:`recoilctl.validate.station`.
"""

from __future__ import annotations

from typing import Sequence

import casadi as ca
import numpy as np

from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.quad3d import rotation_zyx

THREE_AXIS = ("phi", "theta", "psi")
"""The Z-Y-X Euler angles a three-axis plant aims with."""

CHORD_SCALE = 1.0 / (2.0 * (1.0 - np.cos(np.radians(1.0))))
"""Squared chords are constrained in units of a 1 deg error's (about 3e-4), so that IPOPT sees
constraints of order one."""


def is_three_axis(model: PlantModel) -> bool:
    """Whether ``model`` aims with the Z-Y-X Euler angles (else with one planar angle)."""
    return tuple(model.aim) == THREE_AXIS


def fire_direction(model: PlantModel) -> np.ndarray:
    """The unit body vector :math:`\\hat n` a three-axis plant fires along."""
    n = np.asarray(model.params.launcher_direction, dtype=float)
    return n / np.linalg.norm(n)


def chord2_function(model: PlantModel, aim: Sequence[float]) -> ca.Function:
    """``c(eta)``: squared chord :math:`\\|R(\\eta)\\hat n - a\\|^2` of one attitude column
    ``eta = (phi, theta, psi)`` [rad], in units of :data:`CHORD_SCALE`."""
    n = fire_direction(model)
    eta = ca.SX.sym("eta", 3)
    d = rotation_zyx(eta[0], eta[1], eta[2]) @ ca.DM(n)
    a = ca.Function("a", [eta], [d])(np.asarray(aim, dtype=float))
    return ca.Function("chord2", [eta], [CHORD_SCALE * ca.sumsqr(d - a)])


def chord2(model: PlantModel, attitude: ca.MX, aim: Sequence[float]) -> ca.MX:
    """Squared chords of the columns of ``attitude`` (rows = :attr:`model.aim
    <recoilctl.ocp.plants.model.PlantModel.aim>`), in units of :data:`CHORD_SCALE` (a row)."""
    return chord2_function(model, aim).map(attitude.shape[1])(attitude)


def chord2_bound(angle: ca.MX | float) -> ca.MX | float:
    """:math:`2 (1 - \\cos s)` for an error bound ``angle`` [rad], in units of
    :data:`CHORD_SCALE`."""
    return CHORD_SCALE * 2.0 * (1.0 - ca.cos(angle))


def error_rad(scaled_chord2: np.ndarray) -> np.ndarray:
    """Pointing error [rad] from squared chords in units of :data:`CHORD_SCALE`:
    :math:`e = 2 \\arcsin(\\|d - a\\| / 2)`."""
    c = np.clip(np.asarray(scaled_chord2, dtype=float) / CHORD_SCALE, 0.0, 4.0)
    return 2.0 * np.arcsin(np.sqrt(c) / 2.0)


def error_expression(model: PlantModel, attitude: ca.MX, aim: Sequence[float]) -> ca.MX:
    """The pointing error of each column of ``attitude`` as the OCPs constrain it: the signed
    :math:`\\alpha - \\alpha_{aim}` [rad] (planar) or the squared chord in units of
    :data:`CHORD_SCALE` (three-axis); :func:`error_of` turns its values into errors."""
    if is_three_axis(model):
        return chord2(model, attitude, aim)
    return attitude - float(np.asarray(aim, dtype=float).ravel()[0])


def bound_error(opti: ca.Opti, model: PlantModel, attitude: ca.MX, aim: Sequence[float],
                bound: ca.MX | float) -> ca.MX:
    """Constrain the pointing error of every column of ``attitude`` to ``bound`` [rad] (not
    negative); return :func:`error_expression`."""
    err = error_expression(model, attitude, aim)
    if is_three_axis(model):
        opti.subject_to(err <= chord2_bound(bound))
    else:
        opti.subject_to(opti.bounded(-bound, err, bound))
    return err


def error_of(model: PlantModel, values: np.ndarray) -> np.ndarray:
    """Pointing errors [rad] from the values of :func:`bound_error`'s expression."""
    values = np.atleast_1d(np.asarray(values, dtype=float).ravel())
    return error_rad(values) if is_three_axis(model) else np.abs(values)


def bound_tilt(opti: ca.Opti, model: PlantModel, X: ca.MX, nodes: list[int],
               bound: float) -> None:
    """Constrain the tilt at ``nodes`` of the node states ``X`` to ``bound`` [rad]."""
    theta = X[model.state_index("theta"), nodes]
    if is_three_axis(model):
        phi = X[model.state_index("phi"), nodes]
        opti.subject_to(ca.cos(phi) * ca.cos(theta) >= np.cos(bound))
    else:
        opti.subject_to(opti.bounded(-bound, theta, bound))


def tilt_rad(model: PlantModel, x: np.ndarray) -> np.ndarray:
    """Tilt [rad] of state rows ``x``."""
    theta = x[:, model.state_index("theta")]
    if not is_three_axis(model):
        return np.abs(theta)
    phi = x[:, model.state_index("phi")]
    return np.arccos(np.clip(np.cos(phi) * np.cos(theta), -1.0, 1.0))
