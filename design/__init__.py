"""design: controllers of one interface, the design kinds that build them, and gain tables.

Every design takes a plant and an operating point and returns a :class:`Controller`; each kind
is declared once in its family's folder (``laws/*_kind.py``, ``mpc/mpc_kind.py``,
``autopilot/cascade*_kind.py``) and listed in :mod:`~recoilctl.design.registry`.
"""

from recoilctl.design import registry
from recoilctl.design.controller import Controller, ControllerError
from recoilctl.design.gains import ExportError, Gain, GainMatrix, GainTable, gain_matrices
from recoilctl.design.kind import CandidateBase, DesignKind, DesignSpec, Option
from recoilctl.design.laws.lqr import StateFeedback, default_weights, lqr
from recoilctl.design.mpc.mpc_design import MPCWeights, mpc, mpc_weights
from recoilctl.design.mpc.mpc_controller import MPCController
from recoilctl.design.laws.pd import QuadPD, quad_pd
from recoilctl.design.laws.pid import GAIN_NAMES, PIDSettings, PlanarPID, planar_pid
from recoilctl.design.laws.place import place
from recoilctl.design.rebuild import rebuild

__all__ = ["GAIN_NAMES", "CandidateBase", "Controller", "ControllerError", "DesignKind",
           "DesignSpec", "ExportError", "Gain", "GainMatrix", "GainTable", "MPCController",
           "MPCWeights", "Option", "PIDSettings", "PlanarPID", "QuadPD", "StateFeedback",
           "default_weights", "gain_matrices", "lqr", "mpc", "mpc_weights", "place",
           "planar_pid", "quad_pd", "rebuild", "registry"]
