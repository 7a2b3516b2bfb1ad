"""``recoilctl sweep``: a sweep of a study's design parameters in a folder, on the executor
asked for.

The folder holds ``sweep.csv`` (one row per point: the swept values, status, design, metrics,
error), ``pareto.csv`` (the rows on the Pareto front, :mod:`recoilctl.sweep.points`), ``sweep.json``
(the object ``--json`` prints) and ``study.json`` (the study as resolved, before the points'
overrides). Every file is written once every point is flown: an interrupted sweep writes
nothing, and input that is wrong for every point is refused before anything flies.
"""

from __future__ import annotations

import csv
import io
import json
import time
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

from recoilctl import campaign
from recoilctl.sweep import points as sweep_points
from recoilctl.base.executors import executor
from recoilctl.base.io import write_atomic
from recoilctl.study import StudyError, load_study, study_as_dict
from recoilctl.sweep.space import Axis, Point, grid, latin_hypercube

TABLE = "sweep.csv"
FRONT = "pareto.csv"
REPORT = "sweep.json"


@dataclass(frozen=True)
class SweepResult:
    """A finished sweep.

    Parameters
    ----------
    points : list of Point
        The points, in table order.
    flown : list of FlownPoint
        Each point flown, in the same order.
    report : dict
        The ``sweep.json`` object.
    """

    points: list[Point]
    flown: list[sweep_points.FlownPoint]
    report: dict[str, Any]


def _named(axes: Sequence[Axis], message: str) -> str:
    """An error every point shares, prefixed with the flag of the axis it is about."""
    for axis in axes:
        if message.startswith(axis.key):
            return f"{axis.flag}: {message}"
    return message


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _csv(rows: Sequence[dict[str, Any]], keys: Sequence[str], metrics: Sequence[str]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["index", *keys, "status", "design", *metrics, "error"])
    for row in rows:
        writer.writerow([_cell(v) for v in (row["index"], *(row["values"][k] for k in keys),
                                            row["status"], row["design"],
                                            *(row["metrics"].get(m) for m in metrics),
                                            row["error"])])
    return buffer.getvalue()


def run_sweep(path: str | Path | None, overrides: Sequence[str], axes: Sequence[Axis],
              out: Path, *, lhs: int | None = None, seed: int = 0, samples: int = 0,
              executor_name: str = "processes", workers: int | None = None,
              scheduler: str | None = None, progress: Callable[[int], None] | None = None,
              started: Callable[[int], None] | None = None) -> SweepResult:
    """Sweep the study at ``path`` with ``overrides`` over ``axes`` into ``out``.

    Parameters
    ----------
    path : str or pathlib.Path or None
        The study file (None: the built-in study); with a remote Dask scheduler it must be
        readable at the same path on the workers.
    overrides : sequence of str
        ``--set`` assignments, applied before each point's.
    axes : sequence of Axis
        The swept keys (:mod:`recoilctl.sweep.space`).
    out : pathlib.Path
        The sweep folder (module docstring).
    lhs : int, optional
        Points of a Latin hypercube; default the grid of the axes.
    seed : int
        The hypercube's seed.
    samples : int
        0: each point flown nominally; M: by an M-sample campaign of its study.
    executor_name, workers, scheduler
        The executor (:func:`recoilctl.base.executors.executor`).
    progress : callable, optional
        Called with the number of points each finished task flew.
    started : callable, optional
        Called with the number of points to fly once they are checked.

    Raises
    ------
    StudyError
        For a bad study or override, a bad axis, ``samples < 0``, or an error every point's
        study has (naming the axis when it is about its key).
    """
    begin = time.perf_counter()
    if samples < 0:
        raise StudyError(f"--samples: must be at least 0 (got {samples})")
    study = load_study(path, tuple(overrides))
    points = grid(axes) if lhs is None else latin_hypercube(axes, lhs, seed=seed)
    invalid = sweep_points.screen(path, overrides, points)
    if len(invalid) == len(points):
        raise StudyError(_named(axes, invalid[points[0].index]))
    todo = [p for p in points if p.index not in invalid]
    if started:
        started(len(todo))
    with executor(executor_name, workers=workers, scheduler=scheduler) as (pool, used):
        by_index = {j.index: j for j in sweep_points.fly_all(
            path, overrides, todo, samples=samples, pool=pool, workers=used, progress=progress)}
    flown = [by_index.get(p.index) or sweep_points.FlownPoint(p.index, "invalid", None, {},
                                                              invalid[p.index])
             for p in points]
    pareto = sweep_points.front(flown, samples)
    metrics = sweep_points.columns(samples)
    rows = [{"index": p.index, "values": p.values, "status": j.status, "design": j.design,
             "metrics": {m: j.metrics.get(m) for m in metrics}, "error": j.error}
            for p, j in zip(points, flown)]
    counts = Counter(j.status for j in flown)
    report = {"study": study.source, "out": str(out),
              "mode": "grid" if lhs is None else "lhs", "lhs_seed": None if lhs is None else seed,
              "samples": samples, "campaign_seed": study.campaign.seed if samples else None,
              "distributions": {k: d.describe() for k, d in sorted(
                  campaign.distributions_of(study).items())} if samples else None,
              "executor": executor_name, "workers": used,
              "params": [a.describe() for a in axes],
              "objectives": list(sweep_points.objective_columns(samples)),
              "columns": list(metrics),
              "points": rows, "pareto": pareto,
              "counts": {s: counts.get(s, 0) for s in sweep_points.STATUSES},
              "seconds": time.perf_counter() - begin}
    keys = [a.key for a in axes]
    on_front = set(pareto)
    write_atomic(out / "study.json", json.dumps(study_as_dict(study), indent=1))
    write_atomic(out / TABLE, _csv(rows, keys, metrics))
    write_atomic(out / FRONT, _csv([r for r in rows if r["index"] in on_front], keys, metrics))
    write_atomic(out / REPORT, json.dumps(report, indent=1, allow_nan=False))
    return SweepResult(points=points, flown=flown, report=report)
