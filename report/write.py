"""Writing a run's report next to its results: ``report.html``, ``report.md``, the Markdown's
``figures/<name>.png`` and the large tables' ``tables/<name>.csv``, each file atomically."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any, Mapping

from recoilctl.base.io import write_atomic
from recoilctl.report.document import render_figures, render_tables
from recoilctl.report.html_page import render_html
from recoilctl.report.markdown_page import render_markdown

FIGURE_DIR = "figures"
"""Folder, next to ``report.md``, of the Markdown report's PNG figures."""


def write_report(results: Mapping[str, Any], directory: str | os.PathLike[str], *,
                 figures: Mapping[str, bytes] | None = None) -> dict[str, Path]:
    """Write ``report.html``, ``report.md``, ``figures/<name>.png`` and ``tables/<name>.csv``.

    Each file is written atomically (:func:`recoilctl.base.io.write_atomic`); the figures are
    rendered once for both reports.

    Parameters
    ----------
    results : Mapping
        The ``results.json`` dictionary.
    directory : str or PathLike
        The run folder.
    figures : Mapping of str to bytes, optional
        The figures already rendered (:func:`~recoilctl.report.document.render_figures`).

    Returns
    -------
    dict of str to Path
        Every file written, keyed by its path relative to ``directory``
        (``"report.html"``, ``"report.md"``, ``"figures/attitude.png"``,
        ``"tables/tuning_zeta_exact.csv"``, ...).
    """
    root = Path(directory)
    pngs = render_figures(results) if figures is None else dict(figures)
    files: dict[str, str | bytes] = {f"{FIGURE_DIR}/{name}.png": png for name, png in pngs.items()}
    files.update(render_tables(results))
    files["report.html"] = render_html(results, figures=pngs)
    files["report.md"] = render_markdown(results, figure_dir=FIGURE_DIR)
    return {rel: write_atomic(root / rel, data) for rel, data in files.items()}
