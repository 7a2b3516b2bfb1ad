"""design: controllers and their gain tables.

Every design takes a plant and an operating point and returns a :class:`Controller`.
"""

from recoilctl.design.controller import Controller, ControllerError
from recoilctl.design.gains import Gain, GainTable
from recoilctl.design.lqr import StateFeedback, default_weights, lqr
from recoilctl.design.mpc import MPCWeights, mpc, mpc_weights
from recoilctl.design.mpc_controller import MPCController
from recoilctl.design.pd import QuadPD, quad_pd
from recoilctl.design.place import place
from recoilctl.design.pid import GAIN_NAMES, PIDSettings, PlanarPID, planar_pid

__all__ = ["GAIN_NAMES", "Controller", "ControllerError", "Gain", "GainTable", "MPCController",
           "MPCWeights", "PIDSettings",
           "PlanarPID", "QuadPD", "StateFeedback", "default_weights", "lqr", "mpc", "mpc_weights", "place",
           "planar_pid", "quad_pd"]
