"""The run's report as one list of blocks, in the order a reader wants it: the verdict and the
comparison first, then the scenarios' figures, then the inputs and the tuning behind them.

This module also holds the registry of the report's figures (name to builder), so the
renderers and the writer draw exactly the figures that the blocks name.
"""

from __future__ import annotations

from functools import partial
from typing import Any, Callable, Mapping

from matplotlib.figure import Figure as MplFigure

from recoilctl.report.analogy import tuning_blocks
from recoilctl.report.blocks import Block, CsvFile, Figure, Heading, Table
from recoilctl.report.canvas import png_bytes
from recoilctl.report.feedforward_section import feedforward_blocks
from recoilctl.report.format import MISSING
from recoilctl.report.inputs import linear_blocks, study_blocks
from recoilctl.report.jitter_figures import jitter_figure
from recoilctl.report.pattern_figures import burst_figure
from recoilctl.report.requirements_section import requirements_blocks
from recoilctl.report.response_figures import attitude_figure, commands_figure, position_figure
from recoilctl.report.robustness_section import robustness_blocks
from recoilctl.report.robustness_figures import robustness_figure
from recoilctl.report.scenarios import burst_blocks, jitter_blocks, time_blocks
from recoilctl.report.standing_figures import standing_figure
from recoilctl.report.summary import comparison_blocks, verdict_blocks
from recoilctl.report.tuning_figures import tuning_figure

Section = Callable[[Mapping[str, Any]], list[Block]]
SECTIONS: tuple[Section, ...] = (verdict_blocks, requirements_blocks, comparison_blocks,
                                 robustness_blocks,
                                 time_blocks, jitter_blocks, feedforward_blocks, burst_blocks,
                                 study_blocks, linear_blocks, tuning_blocks)
"""The report's sections, in reading order."""
FIGURES: dict[str, Callable[[Mapping[str, Any]], MplFigure]] = {
    "standing": standing_figure,
    "attitude": attitude_figure, "position": position_figure, "commands": commands_figure,
    "jitter": jitter_figure,
    "attitude-all": partial(attitude_figure, every=True),
    "position-all": partial(position_figure, every=True),
    "commands-all": partial(commands_figure, every=True),
    "jitter-all": partial(jitter_figure, every=True),
    "burst": burst_figure, "tuning": tuning_figure, "robustness": robustness_figure}
"""Builder of each figure a :class:`~recoilctl.report.blocks.Figure` block may name (a name
ending ``-all`` draws every design, the figure without it the featured ones)."""


def title(results: Mapping[str, Any]) -> str:
    """The page title: the study's source."""
    return f"recoilctl report: {(results.get('study') or {}).get('source', MISSING)}"


def report_blocks(results: Mapping[str, Any]) -> list[Block]:
    """Every block of the report: the heading, then each of :data:`SECTIONS`."""
    plant = (results.get("study") or {}).get("plant", MISSING)
    out: list[Block] = [Heading(1, f"Recoil mitigation: design comparison, {plant}")]
    for section in SECTIONS:
        out += section(results)
    return out


def figure_names(results: Mapping[str, Any]) -> list[str]:
    """Every figure the report shows, in reading order (``standing``, ``robustness``,
    ``attitude``, ``attitude-all``, ..., ``jitter``, ``jitter-all``, ``burst``, ``tuning``;
    only those the results can fill)."""
    return [b.name for b in report_blocks(results) if isinstance(b, Figure)]


def render_figure(results: Mapping[str, Any], name: str) -> bytes:
    """PNG bytes of the figure ``name`` (one of :func:`figure_names`)."""
    return png_bytes(FIGURES[name](results))


def render_figures(results: Mapping[str, Any]) -> dict[str, bytes]:
    """PNG bytes of every figure the report shows, by name, in reading order
    (:func:`figure_names`)."""
    return {name: render_figure(results, name) for name in figure_names(results)}


def table_files(results: Mapping[str, Any]) -> list[CsvFile]:
    """The CSV file of every table the report keeps in one (the swept tuning grids, the study
    as resolved), in reading order."""
    return [b.csv for b in report_blocks(results) if isinstance(b, Table) and b.csv]


def render_tables(results: Mapping[str, Any]) -> dict[str, str]:
    """CSV text of every table kept in a file, by path relative to the report
    (``tables/tuning_zeta_exact.csv``, ...)."""
    return {f.path: f.text() for f in table_files(results)}
