"""Simulate a design on a scenario and judge every shot: the one call reports are built from."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.ocp.model import PlantModel
from recoilctl.validate.metrics import ShotMetrics, shot_metrics, summary
from recoilctl.validate.pattern import BurstStatistics, burst_statistics
from recoilctl.validate.scenario import Scenario
from recoilctl.validate.simulate import simulate
from recoilctl.validate.trajectory import Trajectory


@dataclass(frozen=True)
class Judging:
    """How shots are judged.

    Parameters
    ----------
    tol_deg, tol_rate_deg_s : float
        Recovery tolerances on the attitude [deg] and attitude rate [deg/s].
    pre_window : float
        How long before a commanded shot its window opens [s] (pre-shot tilt counts).
    dispersion_deg : float
        The launcher's own angular precision [deg] for the predicted shot pattern.
    target_distance : float
        Distance to the target [m].
    seed : int
        Seed of the shot-pattern Monte Carlo.
    """

    tol_deg: float = 0.5
    tol_rate_deg_s: float = 5.0
    pre_window: float = 0.25
    dispersion_deg: float = 1.5
    target_distance: float = 1.76
    seed: int = 0


@dataclass(frozen=True)
class Evaluation:
    """A design's trajectory on a scenario, its per-shot metrics, summary and shot pattern."""

    trajectory: Trajectory
    shots: tuple[ShotMetrics, ...]
    summary: dict[str, Any]
    burst: BurstStatistics | None
    controller_stats: dict[str, Any]

    def metrics(self) -> dict[str, Any]:
        """Metrics keyed by unit-suffixed name: the worst shot's value, then the details.

        Keys such as ``exit_error_deg`` hold the worst value over the shots (the only value for
        a single shot); ``per_shot`` lists every shot, ``summary`` the worst and mean of each,
        ``burst`` the precision, accuracy and predicted pattern (with two or more shots),
        ``controller`` the design's run statistics (e.g. MPC solve times and fallbacks).
        """
        worst = {k[:-4]: v for k, v in self.summary.items() if k.endswith("_max")}
        return {"status": self.summary["status"], **worst,
                "recovered": self.summary["recovered_all"],
                "recovered_inner": self.summary["recovered_inner_all"],
                "diverged_at_s": self.trajectory.info["diverged"],
                "per_shot": [m.as_dict() for m in self.shots], "summary": self.summary,
                "burst": self.burst.as_dict() if self.burst is not None else None,
                "controller": self.controller_stats}


def evaluate(model: PlantModel, controller: Controller, scenario: Scenario, *,
             trim_u: np.ndarray, judging: Judging = Judging(),
             launcher_direction: tuple[float, float, float] | None = None) -> Evaluation:
    """Simulate ``controller`` on ``model`` through ``scenario`` and compute every metric."""
    traj = simulate(model, controller, scenario)
    if not traj.shots:
        raise ValueError("the scenario has no shots to judge")
    rows = shot_metrics(traj, trim_u=trim_u, tol_deg=judging.tol_deg,
                        tol_rate_deg_s=judging.tol_rate_deg_s, pre_window=judging.pre_window,
                        launcher_direction=launcher_direction)
    burst = None
    if len(rows) > 1:
        burst = burst_statistics(rows, dispersion_deg=judging.dispersion_deg,
                                 target_distance=judging.target_distance, seed=judging.seed)
    return Evaluation(trajectory=traj, shots=rows, summary=summary(rows), burst=burst,
                      controller_stats=controller.stats())
