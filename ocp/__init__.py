"""ocp: what the problem is -- plant models, recoil pulses, launchers and operating points.

Each plant module has ``build(params) -> PlantModel``; ``operating_point`` trims a model.
"""

from recoilctl.ocp.model import PlantModel
from recoilctl.ocp.params import ParameterError
from recoilctl.ocp.signals import Signal
from recoilctl.ocp.trim import OperatingPoint, TrimError, operating_point

__all__ = ["OperatingPoint", "ParameterError", "PlantModel", "Signal", "TrimError",
           "operating_point"]
