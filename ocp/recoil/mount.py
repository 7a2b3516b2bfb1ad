"""How the launcher's recoil force enters each plant's disturbance inputs."""

from __future__ import annotations

import numpy as np

from recoilctl.ocp.plants.model import PlantModel


def recoil_input(model: PlantModel, *, offset: float = 0.0) -> np.ndarray:
    """Disturbance vector per newton of recoil, :math:`d(t) = b\\,R(t)`.

    For ``planar3dof`` the barrel points along body -x at the perpendicular distance
    ``offset`` [m] below the centre of mass (the thesis's Q), so, as in Eq. (4.5)-(4.6),

    .. math:: F_3 = 0,\\quad F_4 = R(t),\\quad \\tau = Q\\,R(t).

    The other plants carry the launcher geometry in their own parameters and take the recoil
    magnitude as their single disturbance input.

    Parameters
    ----------
    model : PlantModel
        The plant the launcher is mounted on.
    offset : float
        Barrel offset below the centre of mass [m]; planar3dof only.
    """
    if model.name == "planar3dof":
        return np.array([0.0, 1.0, offset])
    if model.nd != 1:
        raise ValueError(f"no recoil mapping for {model.name} with {model.nd} disturbances")
    return np.ones(1)
