"""ocp: what the problem is -- plant models, recoil pulses, launchers and operating points.

Each plant module has ``build(params) -> PlantModel``; ``operating_point`` trims a model.
"""

from recoilctl.ocp.limit.single_shot import LimitSolution, physical_limit
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.params import ParameterError
from recoilctl.ocp.plants.signals import Signal
from recoilctl.ocp.plants.trim import OperatingPoint, TrimError, operating_point

__all__ = ["LimitSolution", "OperatingPoint", "ParameterError", "PlantModel", "Signal", "TrimError",
           "operating_point", "physical_limit"]
