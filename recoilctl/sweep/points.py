"""Sweeps: each point of a design space flown on the campaign's machinery and judged, nominally
or by a small campaign.

A point is the study with the point's overrides (:mod:`recoilctl.sweep.space`); its design is
the study's own controller (``study-<kind>``), built on the point's nominal study and rebuilt
from its gain table as a campaign flies it (:func:`recoilctl.campaign.campaign_plan.plan`,
:func:`recoilctl.campaign.campaign_flights.run_task`). Nominally (``samples = 0``) a point flies
the study's own world once: campaign sample 0 without spreads, so that sensor noise, if the
study has any, is the same at every point. With ``samples = M`` it flies the study's campaign of
``M`` samples in the campaign's batches; every point draws the same worlds (common random
numbers), so two points differ by their design, not by their luck.

A point's status is ``ok``; ``unstable`` (its nominal flight diverged); ``failed`` (its design
could not be built or it could not be flown, the error kept); or ``invalid`` (its study is
invalid). Its objectives, all minimised, are :data:`OBJECTIVES`, in a campaign each one's 95 %
quantile in the campaign's summary (:func:`recoilctl.campaign.campaign_summary.summary`, over
the samples drawn: a sample without a value -- not flown, no recovery, no shot before diverging
-- counts as the worst, :mod:`recoilctl.validate.statistics`). The Pareto front is taken over
the points that flew (``ok``).
"""

from __future__ import annotations

import dataclasses
import math
from concurrent.futures import Executor
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from recoilctl import campaign
from recoilctl.base.executors import finished_tasks
from recoilctl.sweep.pareto import pareto_front
from recoilctl.study import Study, StudyError, load_study
from recoilctl.sweep.space import Point

OBJECTIVES = ("exit_error_deg", "peak_deviation_deg", "peak_position_excursion_m",
              "recovery_time_s")
"""Pointing error at projectile exit [deg], peak tilt from the aim [deg], peak station
excursion [m], recovery time [s] (``metrics.json``'s names)."""
STATUSES = ("ok", "unstable", "failed", "invalid")
MAX_CHUNK = 8
"""Most nominal points in one task: few enough to share the points out between workers."""


@dataclass(frozen=True)
class FlownPoint:
    """One point of a sweep, flown (module docstring).

    Parameters
    ----------
    index : int
        The point's row.
    status : str
        One of :data:`STATUSES`.
    design : str or None
        The design flown (``study-<kind>``); None for an invalid study.
    metrics : dict
        The point's value of each of :func:`columns` (None: missing, the worst).
    error : str or None
        Why the point is ``failed`` or ``invalid``.
    """

    index: int
    status: str
    design: str | None
    metrics: dict[str, Any]
    error: str | None = None

    def objectives(self, samples: int) -> tuple[float | None, ...]:
        """The point's objectives, in :func:`objective_columns` order."""
        return tuple(self.metrics.get(c) for c in objective_columns(samples))


def columns(samples: int) -> tuple[str, ...]:
    """The metric columns of a sweep's table: nominal, each metric; in a campaign each
    metric's median and 95 % quantile, the hit rate at exit, the probability of meeting the
    study's requirements and the unstable and failed samples."""
    if not samples:
        return campaign.METRICS
    return tuple(f"{m}_{q}" for m in campaign.METRICS for q in ("p50", "p95")) + (
        "p_exit_within_tol", "p_meets_tolerances", "unstable", "failed")


def objective_columns(samples: int) -> tuple[str, ...]:
    """The columns the Pareto front minimises."""
    return OBJECTIVES if not samples else tuple(f"{m}_p95" for m in OBJECTIVES)


def point_study(path: str | Path | None, overrides: Sequence[str], point: Point) -> Study:
    """The point's study: ``overrides``, then the point's own.

    Raises
    ------
    StudyError
        For an invalid study, or one without a controller or without shots to judge.
    """
    study = load_study(path, tuple(overrides) + point.overrides())
    if study.controller is None:
        raise StudyError("controller: a sweep flies the study's own design; give a "
                         "[controller]")
    if not study.scenario.shots:
        raise StudyError("scenario.shots: a sweep judges shots; give at least one (and a "
                         "[launcher])")
    return study


def screen(path: str | Path | None, overrides: Sequence[str], points: Sequence[Point]
           ) -> dict[int, str]:
    """The points whose study is invalid (:func:`point_study`), with the error: checked
    before anything flies."""
    errors = {}
    for point in points:
        try:
            point_study(path, overrides, point)
        except StudyError as err:
            errors[point.index] = str(err)
    return errors


def fly_point(path: str | Path | None, overrides: Sequence[str], point: Point, *,
              samples: int) -> FlownPoint:
    """Design and fly one point (module docstring)."""
    try:
        study = point_study(path, overrides, point)
    except StudyError as err:
        return FlownPoint(point.index, "invalid", None, {}, str(err))
    name = f"study-{study.controller.kind}"
    try:
        plan = campaign.plan(study, designs=[name])
        if not samples:
            (record,) = campaign.run_task(dataclasses.replace(plan, distributions={},
                                                              nominal={}), name, [0])
            records = [record]
        else:
            records = [r for start in range(0, samples, campaign.BATCH)
                       for r in campaign.run_task(plan, name, list(range(
                           start, min(start + campaign.BATCH, samples))))]
    except Exception as err:  # noqa: BLE001 -- a point that cannot be built or flown is kept
        return FlownPoint(point.index, "failed", name, {}, f"{type(err).__name__}: {err}")
    flown = [r["metrics"] for r in records if "metrics" in r]
    if not flown:
        return FlownPoint(point.index, "failed", name, {}, records[0].get("error"))
    if not samples:
        (m,) = flown
        return FlownPoint(point.index, "ok" if m["status"] == "ok" else "unstable", name,
                      {c: m.get(c) for c in campaign.METRICS})
    summary = campaign.summary(records, designs=[name], requirements=study.requirements)[name]
    metrics: dict[str, Any] = {f"{metric}_{key}": (summary["summary"][metric] or {}).get(key)
                               for metric in campaign.METRICS for key in ("p50", "p95")}
    metrics.update({k: summary[k] for k in ("p_exit_within_tol", "p_meets_tolerances",
                                             "unstable", "failed")})
    return FlownPoint(point.index, "ok", name, metrics)


def fly_points(path: str | Path | None, overrides: Sequence[str], points: Sequence[Point],
               samples: int) -> list[FlownPoint]:
    """One task: the points ``points`` flown one after the other."""
    return [fly_point(path, overrides, p, samples=samples) for p in points]


def fly_all(path: str | Path | None, overrides: Sequence[str], points: Sequence[Point], *,
            samples: int, pool: Executor, workers: int,
            progress: Callable[[int], None] | None = None) -> list[FlownPoint]:
    """Fly every point on ``pool``; returns them in point order.

    Nominal points go out several to a task (at most :data:`MAX_CHUNK`, about four tasks per
    worker), a campaign point alone; a task that fails records its points as failed.

    Raises
    ------
    KeyboardInterrupt
        When interrupted.
    """
    size = 1 if samples else max(1, min(MAX_CHUNK, math.ceil(len(points) / (4 * workers))))
    chunks = [list(points[i:i + size]) for i in range(0, len(points), size)]
    done: dict[int, FlownPoint] = {}
    jobs = [(i, (path, tuple(overrides), chunk, samples)) for i, chunk in enumerate(chunks)]
    for i, future in finished_tasks(pool, fly_points, jobs):
        try:
            batch = future.result()
        except Exception as err:  # noqa: BLE001 -- a failed task's points
            batch = [FlownPoint(p.index, "failed", None, {}, f"{type(err).__name__}: {err}")
                     for p in chunks[i]]
        done.update((j.index, j) for j in batch)
        if progress:
            progress(len(batch))
    return [done[p.index] for p in points]


def front(points: Sequence[FlownPoint], samples: int) -> list[int]:
    """Indices of the points on the Pareto front of :func:`objective_columns`."""
    flown = [j for j in points if j.status == "ok"]
    return [flown[i].index for i in pareto_front([j.objectives(samples) for j in flown])]
