"""ocp: what the problem is -- plant models, recoil pulses, launchers and operating points.

Each plant module has ``build(params) -> PlantModel``; ``operating_point`` trims a model.
"""

from recoilctl.ocp.limit import LimitSolution, physical_limit
from recoilctl.ocp.model import PlantModel
from recoilctl.ocp.params import ParameterError
from recoilctl.ocp.signals import Signal
from recoilctl.ocp.trim import OperatingPoint, TrimError, operating_point

__all__ = ["LimitSolution", "OperatingPoint", "ParameterError", "PlantModel", "Signal", "TrimError",
           "operating_point", "physical_limit"]
