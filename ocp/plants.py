"""Registry of plant models by the name studies use."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

from recoilctl.ocp import planar3dof
from recoilctl.ocp.model import PlantModel


@dataclass(frozen=True)
class PlantEntry:
    """How to build one plant: its parameter dataclass and its ``build`` function."""

    params: type
    build: Callable[[Any], PlantModel]
    planar: bool


PLANTS: dict[str, PlantEntry] = {
    "planar3dof": PlantEntry(planar3dof.Planar3DofParams, planar3dof.build, planar=True),
}
