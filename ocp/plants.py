"""Registry of plant models by the name studies use."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from recoilctl.ocp import planar3dof, planar6dof, quad3d, rig2d
from recoilctl.ocp.model import PlantModel


@dataclass(frozen=True)
class PlantEntry:
    """How to build one plant and how a launcher is mounted on it.

    Parameters
    ----------
    params : type
        The plant's parameter dataclass.
    build : callable
        ``build(params) -> PlantModel``.
    launcher_keys : tuple of str
        The ``[launcher]`` geometry keys the plant takes: ``offset`` (planar models),
        ``position``/``direction`` (``quad3d``), none where the geometry is in its parameters.
    """

    params: type
    build: Callable[[Any], PlantModel]
    launcher_keys: tuple[str, ...]


PLANTS: dict[str, PlantEntry] = {
    "planar3dof": PlantEntry(planar3dof.Planar3DofParams, planar3dof.build, ("offset",)),
    "planar6dof": PlantEntry(planar6dof.Planar6DofParams, planar6dof.build, ()),
    "quad3d": PlantEntry(quad3d.Quad3dParams, quad3d.build, ("position", "direction")),
    "rig2d": PlantEntry(rig2d.Rig2dParams, rig2d.build, ("offset",)),
}
