"""design: controllers and their gain tables.

Every design takes a plant and an operating point and returns a controller value.
"""

from recoilctl.design.pid import GAIN_NAMES, ControllerError, PlanarPID, planar_pid

__all__ = ["GAIN_NAMES", "ControllerError", "PlanarPID", "planar_pid"]
