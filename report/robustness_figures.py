"""Cumulative distributions of a campaign's headline metrics, one line per design."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np
from matplotlib.figure import Figure
from recoilctl.report.canvas import design_colors, figure_legend, new_figure
from recoilctl.report.robustness_section import COLUMNS

LOG_SCALE = ("exit_error_deg", "peak_deviation_deg")
"""Metrics spanning decades across designs, drawn on a log axis."""


def robustness_figure(results: Mapping[str, Any]) -> Figure:
    """Empirical CDFs of exit error [deg], peak deviation [deg], position excursion [m] and
    recovery time [s] over the sampled worlds (a sample without a value, e.g. one that never
    recovered, lifts no curve: the curve ends below 1)."""
    robust = results.get("robustness") or {}
    values = robust.get("values") or {}
    if not values:
        raise ValueError("the run flew no campaign")
    colors = design_colors(results)
    tol = next((d.get("exit_tol_deg") for d in (robust.get("designs") or {}).values()), None)
    fig = new_figure(10.5, 7.0)
    axes = fig.subplots(2, 2).ravel()
    for ax, (metric, label) in zip(axes, COLUMNS):
        for name, series in values.items():
            flown = series.get(metric) or []
            v = np.sort([x for x in flown if x is not None])
            if not len(flown) or not len(v):
                continue
            ax.step(v, np.arange(1, len(v) + 1) / len(flown), where="post",
                    color=colors.get(name), label=name)
        ax.set_xlabel(label)
        ax.set_ylabel("fraction of samples")
        ax.set_ylim(0.0, 1.02)
        if metric in LOG_SCALE:
            ax.set_xscale("log")
        if metric == "exit_error_deg" and tol is not None:
            ax.axvline(tol, color="0.3", linestyle="--", linewidth=1.0)
            ax.annotate("tolerance", (tol, 0.02), rotation=90, ha="right", fontsize=8)
        ax.grid(True, alpha=0.3)
    figure_legend(fig, axes[:1])
    return fig
