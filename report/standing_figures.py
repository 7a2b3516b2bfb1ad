"""The figure under the verdict: every design with a requirement burst as one row, in the
verdict's order (:func:`~recoilctl.report.standing.standings`), against each quantity the
requirements bound: its firing interval (with the physical-limit OCP's), and over the
requirement burst its worst exit error, station excursion and tilt, each with the study's
bound drawn.

A row names its design on the axis, so the figure needs no legend: a filled dot is within
the bound, a cross beyond it, and a triangle in the firing-interval panel marks the longest
interval searched for a design that met the requirements at none (``gid`` ``"within"``,
``"beyond"``, ``"interval"``, ``"no-interval"``; the bounds ``"requirement"``, the OCP's
interval ``"limit"``). The verdict's design is shaded.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from recoilctl.report.canvas import new_figure
from recoilctl.report.format import format_value
from recoilctl.report.standing import Standing, lead_design, standings

PANELS = (("exit_error_deg", "exit_tol_deg", "worst exit error [deg]", "log"),
          ("station_m", "station_m", "station excursion [m]", "log"),
          ("max_tilt_deg", "max_tilt_deg", "max tilt [deg]", "linear"))
"""The burst's quantities after the firing interval: Standing field, requirement key, axis
label, scale."""
WITHIN, BEYOND = "#3366aa", "#cc3311"
"""Colours of a value within its bound and beyond it."""
_LEAD_SHADE = "#dde8f7"


def shown(results: Mapping[str, Any]) -> list[Standing]:
    """The rows of the figure: every design with a requirement burst, in the verdict's
    order."""
    return [s for s in standings(results).values() if s.has_burst]


def _points(ax: Axes, xs: Sequence[float | None], rows: Sequence[int], *, gid: str,
            color: str, marker: str, filled: bool) -> None:
    keep = [(x, r) for x, r in zip(xs, rows) if x is not None]
    if not keep:
        return
    x, y = np.array(keep, dtype=float).T
    ax.scatter(x, y, s=36, marker=marker, gid=gid, zorder=3, linewidths=1.4,
               facecolors=color if filled else "none", edgecolors=color)


def _plain_ticks(ax: Axes, values: Sequence[float | None]) -> None:
    """Plain tick labels (``0.5``, not ``5 x 10^-1``); on a log axis at each power of ten,
    or at 1, 2 and 5 times it when the values span less than two decades."""
    if ax.get_xscale() == "log":
        span = [v for v in values if v is not None and v > 0]
        narrow = len(span) < 2 or np.log10(max(span) / min(span)) < 2.0
        ax.xaxis.set_major_locator(LogLocator(base=10.0,
                                              subs=(1.0, 2.0, 5.0) if narrow else (1.0,)))
        ax.xaxis.set_minor_formatter(NullFormatter())
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))


def _interval_panel(ax: Axes, rows: Sequence[Standing], ocp_interval: float | None) -> None:
    index = range(len(rows))
    _points(ax, [s.interval_s for s in rows], index, gid="interval", color=WITHIN,
            marker="o", filled=True)
    _points(ax, [s.longest_searched_s if s.interval_s is None else None for s in rows], index,
            gid="no-interval", color=BEYOND, marker=">", filled=False)
    if ocp_interval:
        ax.axvline(ocp_interval, color="black", linestyle="--", linewidth=1.0, gid="limit")
        ax.annotate("OCP limit", (ocp_interval, 1.0), xycoords=("data", "axes fraction"),
                    xytext=(3, -3), textcoords="offset points", va="top", fontsize="small")
    ax.set_xscale("log")
    _plain_ticks(ax, [s.interval_s or s.longest_searched_s for s in rows] + [ocp_interval])
    ax.set_xlabel("firing interval [s]")
    ax.set_title("Firing interval (shorter is better)", fontsize="medium")


def _bound_panel(ax: Axes, rows: Sequence[Standing], field: str, bound: float | None,
                 label: str, scale: str) -> None:
    values = [getattr(s, field) for s in rows]
    inside = [v if v is not None and (bound is None or v <= bound) else None for v in values]
    outside = [v if v is not None and bound is not None and v > bound else None
               for v in values]
    _points(ax, inside, range(len(rows)), gid="within", color=WITHIN, marker="o", filled=True)
    _points(ax, outside, range(len(rows)), gid="beyond", color=BEYOND, marker="X", filled=True)
    if bound is not None:
        ax.axvline(bound, color=BEYOND, linestyle="-", linewidth=1.2, gid="requirement")
        ax.annotate(f"limit {format_value(bound)}", (bound, 1.0),
                    xycoords=("data", "axes fraction"), xytext=(3, -3),
                    textcoords="offset points", va="top", fontsize="small", color=BEYOND)
    ax.set_xscale(scale)
    _plain_ticks(ax, values + [bound])
    ax.set_xlabel(label)
    ax.set_title(label.split(" [")[0].capitalize(), fontsize="medium")


def standing_figure(results: Mapping[str, Any]) -> Figure:
    """Every design's firing interval [s] and, over the requirement burst, worst exit error
    [deg], station excursion [m] and tilt [deg], one row per design, the bounds drawn."""
    rows = shown(results)
    if not rows:
        raise ValueError("no design has a requirement burst to place")
    req = (results.get("study") or {}).get("requirements") or {}
    ocp_interval = ((results.get("ocp") or {}).get("firing") or {}).get("interval_s")
    lead = lead_design(results)
    fig = new_figure(11.0, 0.26 * len(rows) + 1.3)
    axes = fig.subplots(1, 1 + len(PANELS), sharey=True)
    _interval_panel(axes[0], rows, ocp_interval)
    for ax, (field, key, label, scale) in zip(axes[1:], PANELS):
        _bound_panel(ax, rows, field, req.get(key), label, scale)
    for ax in axes:
        ax.grid(True, axis="x", alpha=0.3, which="both")
        ax.grid(True, axis="y", alpha=0.15)
        for i, s in enumerate(rows):
            if s.name == lead:
                ax.axhspan(i - 0.5, i + 0.5, color=_LEAD_SHADE, zorder=0)
    axes[0].set_yticks(range(len(rows)), [s.name for s in rows])
    axes[0].set_ylim(len(rows) - 0.5, -0.5)
    for tick, s in zip(axes[0].get_yticklabels(), rows):
        tick.set_fontweight("bold" if s.name == lead else "normal")
    return fig
