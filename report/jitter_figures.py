"""Trigger-jitter sensitivity: the single shot's exit error and peak deviation against the
bound of the trigger delay, one line per featured design
(:func:`~recoilctl.report.standing.featured`) or, with ``every=True``, per design with jitter
runs."""

from __future__ import annotations

from typing import Any, Mapping

from matplotlib.figure import Figure

from recoilctl.report.canvas import design_colors, figure_legend, new_figure, series
from recoilctl.report.standing import featured

JITTER_METRICS = (("exit_error_deg", "exit error [deg]", "Aim at projectile exit"),
                  ("peak_deviation_deg", "peak deviation [deg]", "Peak deviation from the aim"))
"""Key, axis label and panel title of each jitter metric."""


def jitter_series(results: Mapping[str, Any], *, every: bool = True
                  ) -> dict[str, dict[str, list]]:
    """Per design with jitter runs (only the featured ones with ``every=False``):
    ``jitter_ms`` and the two metrics, in jitter order (a run without a metric, e.g. one that
    failed, gives None)."""
    chosen = None if every else set(featured(results))
    out = {}
    for name, design in results["designs"].items():
        runs = design.get("jitter") or {}
        if not runs or (chosen is not None and name not in chosen):
            continue
        keys = sorted(runs, key=float)
        out[name] = {"jitter_ms": [float(k) for k in keys],
                     **{m: [(runs[k] or {}).get(m) for k in keys] for m, _, _ in JITTER_METRICS}}
    return out


def jitter_figure(results: Mapping[str, Any], *, every: bool = False) -> Figure:
    """Exit error [deg] and peak deviation [deg] against trigger jitter [ms] per featured
    design (per design with ``every=True``)."""
    lines = jitter_series(results, every=every)
    if not lines:
        raise ValueError("no design has jitter runs")
    colors = design_colors(results)
    fig = new_figure(10.5, 4.0)
    axes = fig.subplots(1, 2)
    for ax, (key, label, title) in zip(axes, JITTER_METRICS):
        for name, s in lines.items():
            ax.plot(s["jitter_ms"], series(s[key]), marker="o", color=colors[name], label=name)
        ax.set_xlabel("trigger jitter [ms]")
        ax.set_ylabel(label)
        ax.set_title(title)
        ax.grid(True, alpha=0.3)
    figure_legend(fig, axes[:1])
    return fig
