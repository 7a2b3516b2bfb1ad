"""Replay of the physical-limit manoeuvre (``recoilctl.ocp.limit.single_shot``) on the nonlinear
model."""

from __future__ import annotations

import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.design.gains import GainTable
from recoilctl.ocp.limit.single_shot import LimitProblem, LimitSolution
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint
from recoilctl.validate.scenario import Scenario
from recoilctl.validate.simulate import simulate
from recoilctl.validate.trajectory import Trajectory


def problem_scenario(problem: LimitProblem, x0: np.ndarray) -> Scenario:
    """The simulation scenario of ``problem`` from 0 s (trim until ``t_start``)."""
    return Scenario(t_end=problem.t_end, output_dt=problem.output_dt, x0=np.asarray(x0),
                    pulse=problem.pulse, recoil_input=np.asarray(problem.recoil_input),
                    shots=tuple(problem.shots))


class OpenLoopReplay(Controller):
    """Plays a stored command sequence back, ignoring the measurement.

    Before the first stored sample it holds the trim command, after the last one that command.

    Parameters
    ----------
    solution : LimitSolution
        The commands and their sample times.
    """

    def __init__(self, solution: LimitSolution):
        super().__init__(kind="open_loop_replay", rate_hz=solution.problem.rate_hz,
                         states=solution.states, controls=solution.controls)
        self.solution = solution

    def step(self, t: float, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The stored command of the sample at ``t`` [s]."""
        k = int(np.searchsorted(self.solution.t_u, t + 1e-9, side="right")) - 1
        u = self.solution.trim_u if k < 0 else self.solution.u[k]
        return np.array(u, dtype=float), z

    def gain_table(self) -> GainTable:
        """No gains: an open-loop sequence."""
        return GainTable(kind=self.kind, rate_hz=self.rate_hz, gains=(), operating_point={},
                         extra={"samples": len(self.solution.t_u)})


def replay(model: PlantModel, op: OperatingPoint, solution: LimitSolution) -> Trajectory:
    """Simulate the optimal commands (held, open loop) on the nonlinear plant from 0 s.

    The trajectory can be judged by :func:`recoilctl.validate.metrics.shot_metrics` (with
    ``aim`` and ``pre_window`` of the problem); its measures reproduce the OCP's within the
    RK4-versus-CVODES integration error (1e-7 deg on the default study).
    """
    return simulate(model, OpenLoopReplay(solution), problem_scenario(solution.problem, op.x))
