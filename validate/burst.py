"""A design's burst at a given interval, flown on the nonlinear model and held to the
requirements: what the firing-rate search (:mod:`recoilctl.validate.firing`) asks of each
interval.

The burst is the run's burst scenario (start, launcher, trigger jitter, sensors) with ``n``
shots ``interval`` apart from its first shot, and a settling time after the last one. It is
flown on the batch simulator (:mod:`recoilctl.validate.batch`, RK4 at the output spacing,
which agrees with CVODES to well below the requirements' resolution), or with CVODES
(:mod:`recoilctl.validate.simulate`) where the batch's time grid does not fit the scenario.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.validate.batch import BatchError, World, simulate_batch
from recoilctl.validate.evaluate import Judging
from recoilctl.validate.metrics import ShotMetrics, shot_metrics
from recoilctl.validate.requirements import BurstCheck, Requirements, check
from recoilctl.validate.scenario import Scenario
from recoilctl.validate.simulate import simulate
from recoilctl.validate.trajectory import Trajectory

DesignBuilder = Callable[[Scenario], Controller]
"""Builds a design told the scenario's shot times (a preview design plans with them)."""


def burst_at(base: Scenario, *, shots: int, interval: float, settle: float,
             rate_hz: float) -> Scenario:
    """``base`` with ``shots`` shots ``interval`` [s] apart from its first, ending ``settle``
    [s] after the last (rounded up to a controller sample)."""
    first = base.shots[0]
    times = tuple(round(first + k * interval, 9) for k in range(shots))
    t_end = math.ceil((times[-1] + settle) * rate_hz - 1e-6) / rate_hz
    return dataclasses.replace(base, shots=times, t_end=round(t_end, 9))


def fly(model: PlantModel, controller: Controller, scenario: Scenario) -> Trajectory:
    """The closed loop through ``scenario``: batch simulator, or CVODES where it cannot."""
    try:
        return simulate_batch(model, controller, [World(p=model.p, scenario=scenario)])[0]
    except BatchError:
        return simulate(model, controller, scenario)


def shots_at_requirements(traj: Trajectory, requirements: Requirements, judging: Judging, *,
                          trim_u: np.ndarray,
                          launcher_direction: tuple[float, float, float] | None = None,
                          shots: Sequence[ShotMetrics] | None = None
                          ) -> Sequence[ShotMetrics]:
    """``traj``'s shots judged with the requirement's recovery tolerance, as the requirements
    judge them (``shots``: the shots already judged with ``judging``, reused when its
    tolerance is the requirement's)."""
    if shots is not None and judging.tol_deg == requirements.recovery_tol_deg:
        return shots
    return shot_metrics(traj, trim_u=trim_u, tol_deg=requirements.recovery_tol_deg,
                        tol_rate_deg_s=judging.tol_rate_deg_s, pre_window=judging.pre_window,
                        launcher_direction=launcher_direction)


def burst_check(traj: Trajectory, requirements: Requirements, judging: Judging, *,
                trim_u: np.ndarray,
                launcher_direction: tuple[float, float, float] | None = None,
                shots: Sequence[ShotMetrics] | None = None) -> BurstCheck:
    """``traj`` held to ``requirements``, its shots judged with the requirement's recovery
    tolerance (:func:`shots_at_requirements`)."""
    return check(requirements, traj, shots_at_requirements(
        traj, requirements, judging, trim_u=trim_u, launcher_direction=launcher_direction,
        shots=shots))


@dataclass(frozen=True)
class BurstFlight:
    """Flies one design's bursts and checks them (a callable of the interval [s]).

    Parameters
    ----------
    model : PlantModel
        The nominal plant.
    build : callable
        The design for a scenario (:data:`DesignBuilder`).
    base : Scenario
        The burst scenario whose shots are respaced.
    requirements : Requirements
        What each burst is held to.
    judging : Judging
        How shots are judged (its recovery tolerance is replaced by the requirement's).
    trim_u : numpy.ndarray
        Trim command [control units].
    rate_hz : float
        The design's sample rate [Hz] (the burst ends on a sample).
    shots : int
        Shots per burst.
    settle : float
        Time after the last shot [s].
    launcher_direction : tuple of float, optional
        Body direction of fire of a three-axis plant.
    """

    model: PlantModel
    build: DesignBuilder
    base: Scenario
    requirements: Requirements
    judging: Judging
    trim_u: np.ndarray
    rate_hz: float
    shots: int
    settle: float
    launcher_direction: tuple[float, float, float] | None = None

    def __call__(self, interval: float) -> BurstCheck:
        """The burst ``interval`` [s] apart, flown and checked."""
        scenario = burst_at(self.base, shots=self.shots, interval=interval,
                            settle=self.settle, rate_hz=self.rate_hz)
        traj = fly(self.model, self.build(scenario), scenario)
        return burst_check(traj, self.requirements, self.judging, trim_u=self.trim_u,
                           launcher_direction=self.launcher_direction)
