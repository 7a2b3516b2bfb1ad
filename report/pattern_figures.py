"""The burst's predicted shot pattern on the target, one panel per design: the hits, the CEP
circle about the mean point of impact, and the aim point; and the same hits with the design's
aim correction applied (each hit moved by the target distance times the tangent of the
correction's azimuth and elevation)."""

from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from recoilctl.report.canvas import design_colors, new_figure
from recoilctl.report.format import format_value


def burst_designs(results: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    """Burst result of every design whose pattern has points, by design name."""
    return {name: d["burst"] for name, d in results["designs"].items()
            if d.get("burst") and d["burst"].get("points")}


def corrected_points(points: np.ndarray, correction: Mapping[str, Any] | None,
                     distance: float) -> np.ndarray | None:
    """Hits [m] (horizontal, vertical) moved by an aim correction [deg] at ``distance`` [m];
    None without a correction."""
    if not correction or correction.get("elevation") is None or not len(points):
        return None
    shift = distance * np.tan(np.radians([correction["azimuth"], correction["elevation"]]))
    return points + shift


def burst_figure(results: Mapping[str, Any]) -> Figure:
    """Predicted shot pattern on the target [m] per design: hits, CEP circle about the mean
    point of impact, and the aim point, and the hits with the aim correction applied;
    accuracy and precision in each title."""
    distance = float(((results.get("study") or {}).get("scenario") or {})
                     .get("target_distance", 0.0))
    bursts = burst_designs(results)
    if not bursts:
        raise ValueError("no design has a burst pattern")
    colors = design_colors(results)
    ncols = min(3, len(bursts))
    nrows = math.ceil(len(bursts) / ncols)
    fig = new_figure(3.6 * ncols, 3.8 * nrows)
    axes = fig.subplots(nrows, ncols, squeeze=False)
    for ax in axes.flat[len(bursts):]:
        ax.set_visible(False)
    for ax, (name, burst) in zip(axes.flat, bursts.items()):
        m = burst.get("metrics") or {}
        pts = np.asarray(burst["points"], dtype=float)
        # Small faint dots for a Monte Carlo cloud, larger ones for a handful of hits.
        ax.scatter(pts[:, 0], pts[:, 1], s=16 if len(pts) <= 200 else 4,
                   alpha=float(np.clip(40.0 / len(pts), 0.2, 0.6)), color=colors[name],
                   label="predicted hits", rasterized=True, gid="hits", linewidths=0)
        moved = corrected_points(pts, burst.get("aim_correction"), distance)
        if moved is not None:
            ax.scatter(moved[:, 0], moved[:, 1], s=16 if len(pts) <= 200 else 4,
                       alpha=float(np.clip(40.0 / len(pts), 0.2, 0.6)), color="0.45",
                       marker="s", label="with the aim correction", rasterized=True,
                       gid="corrected", linewidths=0)
        centre = (m.get("mpi_horizontal_m"), m.get("mpi_vertical_m"))
        if None not in centre:
            ax.plot(*centre, marker="x", color="black", linestyle="none", zorder=4,
                    label="mean point of impact")
            if m.get("cep_m") is not None:
                ax.add_patch(Circle(centre, m["cep_m"], fill=False, edgecolor="black",
                                    linewidth=1.5, zorder=3, label="CEP", gid="cep"))
        ax.plot(0.0, 0.0, marker="+", markersize=14, color="red", linestyle="none", zorder=4,
                label="aim point")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_xlabel("horizontal [m]")
        ax.set_ylabel("vertical [m]")
        ax.set_title(f"{name}\naccuracy {format_value(m.get('accuracy_offset_deg'))} deg, "
                     f"precision {format_value(m.get('precision_max_spread_deg'))} deg\n"
                     f"CEP {format_value(m.get('cep_m'))} m", fontsize="small")
        ax.grid(True, alpha=0.3)
    handles, labels = axes.flat[0].get_legend_handles_labels()
    legend = fig.legend(handles, labels, loc="outside lower center",
                        ncols=len(labels) if ncols > 1 else 2, fontsize="small")
    for handle in legend.legend_handles:
        handle.set_alpha(1.0)
    return fig
