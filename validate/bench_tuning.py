"""Benchmark of the thesis §3.2 sweep (steps 1-3) on the built-in default study."""

from __future__ import annotations

import time
from statistics import median
from typing import Any

import numpy as np

from recoilctl.design.sweep import sweep
from recoilctl.ocp.plants import PLANTS
from recoilctl.ocp.trim import operating_point
from recoilctl.study import load_study

KP_RANGE = (0.5, 10.0)
"""Swept ``kp_theta`` [N*m/rad]: about 0.25 to 5 times the default study's 2.1."""
KD_RANGE = (0.05, 1.5)
"""Swept ``kd_theta`` [N*m*s/rad]: about 0.1 to 3.5 times the default study's 0.42."""


def run(grid: int = 100, *, repeats: int = 5) -> dict[str, Any]:
    """Time a ``grid`` x ``grid`` sweep of the default study's torque -> pitch channel.

    Each repeat is the whole of :func:`recoilctl.design.sweep.sweep` (the three
    linearisations included); trim is done once, outside the timing.

    Parameters
    ----------
    grid : int
        Points per gain axis.
    repeats : int
        Timed repeats after one untimed warm-up.

    Returns
    -------
    dict
        ``grid``, ``points``, ``repeats``, ``seconds`` (median [s]), ``all_seconds``,
        ``microseconds_per_point`` (median), ``stable_points`` and ``samples`` per record.
    """
    study = load_study()
    model = PLANTS[study.plant.model].build(study.plant.params)
    op = operating_point(model)
    kw = dict(base_gains=dict(study.controller.gains), kp_values=np.linspace(*KP_RANGE, grid),
              kd_values=np.linspace(*KD_RANGE, grid))
    result = sweep(model, op, **kw)
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = sweep(model, op, **kw)
        times.append(time.perf_counter() - start)
    seconds = median(times)
    return {"grid": grid, "points": grid * grid, "repeats": repeats, "seconds": seconds,
            "all_seconds": times, "microseconds_per_point": 1e6 * seconds / grid**2,
            "stable_points": int(result.stable.sum()), "samples": result.samples}
