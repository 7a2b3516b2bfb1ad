"""The spring-mass-damper analogy's tables as heat maps: damping ratio and damped frequency of
the swept channel over the ``kp_theta`` x ``kd_theta`` grid (thesis Figs. 3.16/3.17)."""

from __future__ import annotations

import re
from typing import Any, Mapping

import numpy as np
from matplotlib.figure import Figure

from recoilctl.report.canvas import figure_legend, new_figure, series
from recoilctl.report.format import format_value

_TABLE_HEADER = re.compile(r"^(?P<q>\w+) \[(?P<qu>[^\]]*)\]: (?P<r>\w+) \[(?P<ru>[^\]]*)\] "
                           r"\(rows\) \\ (?P<c>\w+) \[(?P<cu>[^\]]*)\] \(columns\)$")
_TABLE_FIGURES = {"zeta": "Fig. 3.16", "wd": "Fig. 3.17"}
_METHODS = ("thesis", "exact")


def table_axes(header: str) -> dict[str, str]:
    """Quantity, row and column names and units of an analogy table's header cell.

    ``"zeta [1]: kp_theta [N*m/rad] (rows) \\ kd_theta [N*m*s/rad] (columns)"`` gives
    ``q, qu, r, ru, c, cu`` = quantity, its unit, row gain, its unit, column gain, its unit.
    """
    match = _TABLE_HEADER.match(header)
    if match is None:
        raise ValueError(f"not an analogy table header: {header!r}")
    return match.groupdict()


def _edges(centres: np.ndarray) -> np.ndarray:
    """Cell edges around grid values: geometric midpoints on a positive grid."""
    v = np.log(centres) if np.all(centres > 0) else centres
    if v.size == 1:
        mid = np.array([v[0] - 0.5, v[0] + 0.5])
    else:
        inner = 0.5 * (v[1:] + v[:-1])
        mid = np.concatenate([[2 * v[0] - inner[0]], inner, [2 * v[-1] - inner[-1]]])
    return np.exp(mid) if np.all(centres > 0) else mid


def _grid_ticks(axis: Any, values: np.ndarray, most: int = 6) -> None:
    """Ticks at (up to ``most``) grid values, labelled in the report's number format."""
    ticks = values[np.unique(np.linspace(0, len(values) - 1, min(most, len(values)))
                             .round().astype(int))]
    axis.set_ticks(ticks, labels=[format_value(float(v)) for v in ticks])
    axis.set_ticks([], minor=True)


def tuning_figure(results: Mapping[str, Any]) -> Figure:
    """Heat maps of the damping ratio and damped frequency over ``kp_theta`` x ``kd_theta``
    (thesis Figs. 3.16/3.17), one column per fit method, the chosen gains starred."""
    tuning = results.get("tuning")
    if not tuning:
        raise ValueError("results have no tuning")
    tables = {q: tuning["tables"][q] for q in _TABLE_FIGURES if q in tuning["tables"]}
    methods = [m for m in _METHODS if any(m in t for t in tables.values())]
    fig = new_figure(4.6 * len(methods), 3.8 * len(tables))
    axes = fig.subplots(len(tables), len(methods), squeeze=False)
    chosen = (tuning.get("choice") or {}).get("gains") or {}
    starred = False
    for row, (quantity, by_method) in enumerate(tables.items()):
        for col, method in enumerate(methods):
            ax = axes[row, col]
            if method not in by_method:
                ax.set_visible(False)
                continue
            table = by_method[method]
            names = table_axes(table[0][0])
            cols = np.asarray(table[0][1:], dtype=float)
            rows = np.asarray([r[0] for r in table[1:]], dtype=float)
            values = np.ma.masked_invalid(np.array([series(r[1:]) for r in table[1:]]))
            mesh = ax.pcolormesh(_edges(cols), _edges(rows), values, cmap="viridis")
            if np.all(cols > 0) and np.all(rows > 0):
                ax.set_xscale("log")
                ax.set_yscale("log")
            _grid_ticks(ax.xaxis, cols)
            _grid_ticks(ax.yaxis, rows)
            if names["c"] in chosen and names["r"] in chosen:
                ax.plot(chosen[names["c"]], chosen[names["r"]], marker="*", markersize=14,
                        color="red", markeredgecolor="white", linestyle="none",
                        label="chosen gains")
                starred = True
            fig.colorbar(mesh, ax=ax, label=f"{names['q']} [{names['qu']}]")
            ax.set_xlabel(f"{names['c']} [{names['cu']}]")
            ax.set_ylabel(f"{names['r']} [{names['ru']}]")
            ax.set_title(f"{quantity}, {method} fit ({_TABLE_FIGURES[quantity]})",
                         fontsize="small")
    if starred:
        figure_legend(fig, fig.axes, loc="outside lower center")
    return fig
