"""The report's lead: the verdict in at most three sentences, the figure of where every design
stands against the requirements, the trade-offs, and the comparison of every design on the
single shot against the physical-limit OCP."""

from __future__ import annotations

from typing import Any, Mapping

from recoilctl.report.blocks import Block, Figure, Heading, Paragraph, table
from recoilctl.report.comparison import comparison_columns, comparison_rows, trade_offs
from recoilctl.report.format import MISSING, format_value
from recoilctl.report.standing import standings
from recoilctl.report.standing_figures import shown
from recoilctl.report.status import parse_status
from recoilctl.report.verdict_section import verdict_sentences


def _later_failures(results: Mapping[str, Any]) -> list[str]:
    """``name (status)`` of each design whose single shot ran but a later scenario failed."""
    return [f"{name} ({d.get('status')})" for name, d in results["designs"].items()
            if parse_status(d.get("status")).failed_scenarios]


def _standing_figure(results: Mapping[str, Any]) -> list[Block]:
    """The figure of every design against the requirements (none without a burst)."""
    rows = shown(results)
    if not rows:
        return []
    left = [f"{s.name} ({results['designs'][s.name].get('status')})"
            for s in standings(results).values() if not s.has_burst]
    shots = next((d["firing"].get("shots") for d in results["designs"].values()
                  if d.get("firing")), None)
    burst = f"a {shots}-shot burst" if shots else "a burst"
    return [Figure("standing", "Every design against the requirements. One row per design, "
                   "in the verdict's order (the verdict's design shaded): its firing "
                   f"interval, the shortest spacing of {burst} that meets every requirement "
                   "(triangle: none up to the longest interval searched, drawn there; dashed: "
                   "the physical-limit OCP's), and over the requirement burst its worst exit "
                   "error, station excursion and tilt against the study's bounds (red lines; "
                   "dot: within, cross: beyond). Settling after the last shot is not drawn; "
                   "the requirements table lists every miss."
                   + (" Not drawn (no burst): " + ", ".join(left) + "." if left else ""))]


def verdict_blocks(results: Mapping[str, Any]) -> list[Block]:
    """The verdict, the figure of where each design stands, the trade-off sentence and which
    designs the verdict leaves out."""
    blocks: list[Block] = [Heading(2, "Verdict"),
                           Paragraph(" ".join(verdict_sentences(results)), verdict=True),
                           *_standing_figure(results), Paragraph(trade_offs(results))]
    later = _later_failures(results)
    if later:
        blocks.append(Paragraph("Single shot completed, a later scenario failed (in the "
                                "comparison and the plots, not weighed in the verdict or the "
                                "trade-offs): " + ", ".join(later) + "."))
    return blocks


def comparison_blocks(results: Mapping[str, Any]) -> list[Block]:
    """The physical-limit OCP's optimum and the comparison table (``id="comparison"``)."""
    blocks: list[Block] = [Heading(2, "Comparison of designs")]
    ocp = results.get("ocp")
    if ocp:
        blocks.append(Paragraph(
            f"Physical-limit OCP ({ocp.get('status')}): peak deviation "
            f"{format_value(ocp.get('peak_deviation_deg'))} deg, exit error "
            f"{format_value(ocp.get('exit_error_deg'))} deg; a design's gap is its peak "
            "deviation over this optimum."))
    else:
        blocks.append(Paragraph("No physical-limit OCP result."))
    columns = comparison_columns(results)
    blocks.append(table("Single shot, every design (" + MISSING
                        + ": no value: failed or unstable run, not recovered, or not an MPC)",
                        (label for _, label in columns),
                        (row.values() for row in comparison_rows(results)),
                        table_id="comparison"))
    return blocks
