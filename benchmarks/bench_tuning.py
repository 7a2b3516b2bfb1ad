"""Benchmark of the thesis §3.2 gain grid (steps 1-3) against the point-by-point route."""

from __future__ import annotations

import time
from statistics import median
from typing import Any, Mapping

import numpy as np

from recoilctl.design.laws.pid import planar_pid
from recoilctl.design.analogy.grid import fit_grid
from recoilctl.linearize.linear_model import linearize
from recoilctl.linearize.second_order import dominant_pair, fit_log_decrement
from recoilctl.linearize.transfer import impulse, transfer_matrix
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint

KP_RANGE = (0.5, 10.0)
"""Swept ``kp_theta`` [N*m/rad]: about 0.25 to 5 times the default study's 2.1."""
KD_RANGE = (0.05, 1.5)
"""Swept ``kd_theta`` [N*m*s/rad]: about 0.1 to 3.5 times the default study's 0.42."""
BASELINE_POINTS = 10


def _point_by_point(model: PlantModel, op: OperatingPoint, base: dict[str, float],
                    kp: float, kd: float, t: np.ndarray) -> None:
    """One grid point the direct way: linearise, minimal transfer function, both fits."""
    ctrl = planar_pid(model, op, gains={**base, "kp_theta": kp, "kd_theta": kd}, rate_hz=250.0)
    entry = transfer_matrix(linearize(model, op, controller=ctrl)).entry("tau", "theta")
    dominant_pair(entry)
    fit_log_decrement(*impulse(entry, t))


def run(model: PlantModel, op: OperatingPoint, *, base_gains: Mapping[str, float],
        grid: int = 100, repeats: int = 5) -> dict[str, Any]:
    """Time a ``grid`` x ``grid`` analogy grid of the torque -> pitch channel, and the direct
    route.

    The grid is the whole of :func:`recoilctl.design.analogy.grid.fit_grid` (its three
    linearisations included; trim is done once, outside the timing). The alternative does each
    point on its own (``linearize``, ``transfer_matrix``, dominant pair, impulse response and
    logarithmic decrement), timed on :data:`BASELINE_POINTS` stable points and scaled to the grid.

    Returns
    -------
    dict
        ``grid``, ``points``, ``repeats``, ``seconds`` (median [s]), ``all_seconds``,
        ``microseconds_per_point``, ``stable_points``, ``samples`` per record,
        ``baseline_microseconds_per_point``, ``baseline_seconds_estimate`` and ``speedup``.
    """
    base = dict(base_gains)
    kw = dict(base_gains=base, kp_values=np.linspace(*KP_RANGE, grid),
              kd_values=np.linspace(*KD_RANGE, grid))
    result = fit_grid(model, op, **kw)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = fit_grid(model, op, **kw)
        times.append(time.perf_counter() - start)
    seconds = median(times)
    t = np.linspace(0.0, 5.0, 2048)
    rows, cols = np.nonzero(result.stable)
    pick = np.random.default_rng(0).choice(len(rows), BASELINE_POINTS, replace=False)
    start = time.perf_counter()
    for i in pick:
        _point_by_point(model, op, base, result.kp_values[rows[i]], result.kd_values[cols[i]],
                        t)
    per_point = (time.perf_counter() - start) / BASELINE_POINTS
    return {"grid": grid, "points": grid * grid, "repeats": repeats, "seconds": seconds,
            "all_seconds": times, "microseconds_per_point": 1e6 * seconds / grid**2,
            "stable_points": int(result.stable.sum()), "samples": result.samples,
            "baseline_microseconds_per_point": 1e6 * per_point,
            "baseline_seconds_estimate": per_point * grid**2,
            "speedup": per_point * grid**2 / seconds}
