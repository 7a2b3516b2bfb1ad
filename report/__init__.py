"""report: the comparison report of a run (HTML, Markdown, figures, CSV tables), rebuilt from
its saved ``results.json`` alone; it reads the stages below it and writes through
recoilctl.base.io."""

from recoilctl.report.blocks import TABLE_DIR, Block, CsvFile, Figure, Heading, Paragraph, Table
from recoilctl.report.comparison import TRADE_OFFS, comparison_columns, comparison_rows, trade_offs
from recoilctl.report.document import (FIGURES, SECTIONS, figure_names, render_figure,
                                       render_figures, render_tables, report_blocks, table_files)
from recoilctl.report.feedforward_section import played_mpc
from recoilctl.report.format import MISSING, format_value
from recoilctl.report.html_page import render_html
from recoilctl.report.jitter_figures import jitter_figure, jitter_series
from recoilctl.report.markdown_page import md_escape, render_markdown
from recoilctl.report.pattern_figures import burst_designs, burst_figure
from recoilctl.report.response_figures import (SHOT_GID, attitude_figure, command_unit,
                                               commands_figure, position_figure, trajectories)
from recoilctl.report.standing import Standing, featured, lead_design, nearest_competitor, standings
from recoilctl.report.standing_figures import standing_figure
from recoilctl.report.status import DesignStatus, parse_status
from recoilctl.report.tuning_figures import table_axes, tuning_figure
from recoilctl.report.verdict_section import verdict_sentences
from recoilctl.report.write import FIGURE_DIR, write_report

__all__ = [
    "TABLE_DIR", "Block", "CsvFile", "Figure", "Heading", "Paragraph", "Table",
    "TRADE_OFFS", "comparison_columns", "comparison_rows", "trade_offs",
    "FIGURES", "SECTIONS", "figure_names", "render_figure", "render_figures", "render_tables",
    "report_blocks", "table_files",
    "MISSING", "format_value", "render_html", "jitter_figure", "jitter_series", "md_escape",
    "render_markdown", "burst_designs", "burst_figure", "SHOT_GID", "attitude_figure",
    "command_unit", "commands_figure", "position_figure", "trajectories", "DesignStatus",
    "parse_status", "table_axes", "tuning_figure", "FIGURE_DIR", "write_report", "played_mpc",
    "Standing", "featured", "lead_design", "nearest_competitor", "standings", "standing_figure",
    "verdict_sentences"]
