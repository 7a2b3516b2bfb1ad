"""The report's lead: the verdict with the trade-offs, and the comparison of every design on
the single shot against the physical-limit OCP."""

from __future__ import annotations

from typing import Any, Mapping

from recoilctl.report.blocks import Block, Heading, Paragraph, table
from recoilctl.report.comparison import comparison_columns, comparison_rows, trade_offs
from recoilctl.report.format import MISSING, format_value
from recoilctl.report.status import parse_status


def _later_failures(results: Mapping[str, Any]) -> list[str]:
    """``name (status)`` of each design whose single shot ran but a later scenario failed."""
    return [f"{name} ({d.get('status')})" for name, d in results["designs"].items()
            if parse_status(d.get("status")).failed_scenarios]


def verdict_blocks(results: Mapping[str, Any]) -> list[Block]:
    """The verdict, the trade-off sentence and which designs the verdict leaves out."""
    verdict = results.get("verdict") or {}
    text = verdict.get("text") or "No verdict in the results."
    best = verdict.get("best")
    blocks: list[Block] = [Heading(2, "Verdict"),
                           Paragraph((f"Best design: {best}. " if best else "") + text,
                                     verdict=True),
                           Paragraph(trade_offs(results))]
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
