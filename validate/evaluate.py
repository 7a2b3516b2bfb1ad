"""Simulate a design on a scenario and judge every shot: the one call reports are built from."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.validate.metrics import (Figures, ShotMetrics, Summary, response_summary,
                                        shot_metrics, summary)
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
class Metrics:
    """What a design did on one scenario: the worst figures, the details, the pattern.

    Parameters
    ----------
    status : str
        ``"ok"``, or ``"unstable"`` when the closed loop diverged.
    worst : Figures
        The worst value of each number over the shots (the only value for a single shot; the
        whole run's when nothing fired).
    recovered, recovered_inner : bool
        Whether every shot settled onto the aim, and onto the commanded attitude.
    diverged_at_s : float or None
        When the simulation stopped on divergence [s].
    per_shot : tuple of ShotMetrics
        Every shot (none when nothing fired).
    summary : Summary
        Worst and mean of each number.
    burst : BurstStatistics or None
        Precision, accuracy and predicted pattern, with two or more shots.
    controller : Mapping
        The design's run statistics (an MPC's solve times and fallbacks).
    """

    status: str
    worst: Figures
    recovered: bool
    recovered_inner: bool
    diverged_at_s: float | None
    per_shot: tuple[ShotMetrics, ...]
    summary: Summary
    burst: BurstStatistics | None
    controller: Mapping[str, Any]

    def headline(self) -> dict[str, Any]:
        """The scalar results under unit-suffixed keys: ``status``, the worst figures
        (``exit_error_deg``, ...), ``recovered``, ``recovered_inner``, ``diverged_at_s`` and
        ``controller``."""
        return {"status": self.status, **self.worst.as_dict(signed=False),
                "recovered": self.recovered, "recovered_inner": self.recovered_inner,
                "diverged_at_s": self.diverged_at_s, "controller": dict(self.controller)}

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready: :meth:`headline` with ``per_shot``, ``summary`` and ``burst``."""
        head = self.headline()
        controller = head.pop("controller")
        return {**head, "per_shot": [m.as_dict() for m in self.per_shot],
                "summary": self.summary.as_dict(),
                "burst": self.burst.as_dict() if self.burst is not None else None,
                "controller": controller}


@dataclass(frozen=True)
class Evaluation:
    """A design's trajectory on a scenario, its per-shot metrics, summary and shot pattern."""

    trajectory: Trajectory
    shots: tuple[ShotMetrics, ...]
    summary: Summary
    burst: BurstStatistics | None
    controller_stats: Mapping[str, Any]

    def metrics(self) -> Metrics:
        """The evaluation's :class:`Metrics` (serialise with :meth:`Metrics.as_dict`)."""
        return Metrics(status=self.summary.status, worst=self.summary.worst,
                       recovered=self.summary.recovered_all,
                       recovered_inner=self.summary.recovered_inner_all,
                       diverged_at_s=self.trajectory.info["diverged"], per_shot=self.shots,
                       summary=self.summary, burst=self.burst, controller=self.controller_stats)


def evaluate(model: PlantModel, controller: Controller, scenario: Scenario, *,
             trim_u: np.ndarray, judging: Judging = Judging(),
             launcher_direction: tuple[float, float, float] | None = None) -> Evaluation:
    """Simulate ``controller`` on ``model`` through ``scenario`` and compute every metric."""
    return judge(simulate(model, controller, scenario), trim_u=trim_u, judging=judging,
                 launcher_direction=launcher_direction, stats=controller.stats())


def judge(traj: Trajectory, *, trim_u: np.ndarray, judging: Judging = Judging(),
          launcher_direction: tuple[float, float, float] | None = None,
          stats: Mapping[str, Any] | None = None) -> Evaluation:
    """Every metric of a simulated response (either simulator's).

    Every shot is judged over its window (:func:`~recoilctl.validate.metrics.shot_metrics`);
    a response without shots is judged as a whole
    (:func:`~recoilctl.validate.metrics.response_summary`).
    """
    stats = dict(stats or {})
    if not traj.shots:
        return Evaluation(trajectory=traj, shots=(), burst=None, controller_stats=stats,
                          summary=response_summary(
                              traj, trim_u=trim_u, tol_deg=judging.tol_deg,
                              tol_rate_deg_s=judging.tol_rate_deg_s,
                              launcher_direction=launcher_direction))
    rows = shot_metrics(traj, trim_u=trim_u, tol_deg=judging.tol_deg,
                        tol_rate_deg_s=judging.tol_rate_deg_s, pre_window=judging.pre_window,
                        launcher_direction=launcher_direction)
    burst = None
    if len(rows) > 1:
        burst = burst_statistics(rows, dispersion_deg=judging.dispersion_deg,
                                 target_distance=judging.target_distance, seed=judging.seed)
    return Evaluation(trajectory=traj, shots=rows, summary=summary(rows), burst=burst,
                      controller_stats=stats)
