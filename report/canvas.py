"""What every figure of the report shares: a matplotlib figure on an Agg canvas (no pyplot
state, nothing shown), one colour per design kept across figures, JSON series as arrays, and
the PNG bytes the reports embed."""

from __future__ import annotations

import io
from typing import Any, Iterable, Mapping, Sequence

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.legend import Legend

from recoilctl.report.standing import featured


def new_figure(width: float, height: float) -> Figure:
    """An empty figure of ``width`` x ``height`` [in] with a constrained layout."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def png_bytes(fig: Figure, *, dpi: int = 100) -> bytes:
    """The figure as PNG bytes, without the writer's metadata (so no URL rides along)."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return buf.getvalue()


def design_colors(results: Mapping[str, Any]) -> dict[str, Any]:
    """A fixed colour per design (distinct up to 20), the same in every figure.

    The featured designs (:func:`~recoilctl.report.standing.featured`) come first, then the
    others in the order of ``results["designs"]``; the first ten take the ten strong colours of
    ``tab20``, the next ten their light companions, so that the featured designs are drawn in
    strong colours and neighbouring designs never share a hue.
    """
    cmap = colormaps["tab20"]
    order = [2 * i for i in range(10)] + [2 * i + 1 for i in range(10)]
    first = featured(results)
    names = list(first) + [n for n in results["designs"] if n not in first]
    return {name: cmap(order[i % 20]) for i, name in enumerate(names)}


def figure_legend(fig: Figure, axes: Iterable[Axes], *, loc: str = "outside right upper",
                  ncols: int = 1) -> Legend:
    """One legend for the whole figure, outside the axes so it hides no data: every labelled
    artist of ``axes``, each label once, in the order first drawn."""
    entries: dict[str, Any] = {}
    for ax in axes:
        for handle, label in zip(*ax.get_legend_handles_labels()):
            entries.setdefault(label, handle)
    return fig.legend(list(entries.values()), list(entries), loc=loc, ncols=ncols,
                      fontsize="small")


def series(values: Sequence[float | None]) -> np.ndarray:
    """A JSON series as floats, null as nan (a gap in the line)."""
    return np.array([np.nan if v is None else v for v in values], dtype=float)
