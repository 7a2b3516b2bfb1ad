"""The report's section on the requirements: which designs hit every shot and keep station,
how fast each can fire, and the aim correction that centres its burst."""

from __future__ import annotations

from typing import Any, Mapping

from recoilctl.report.blocks import Block, Heading, Paragraph, table
from recoilctl.report.format import MISSING, format_value


def _bounds(req: Mapping[str, Any]) -> str:
    return (f"every shot's exit error at most {format_value(req.get('exit_tol_deg'))} deg, "
            f"within {format_value(req.get('station_m'))} m of the station over the burst, "
            f"tilt at most {format_value(req.get('max_tilt_deg'))} deg, and settled within "
            f"{format_value(req.get('recovery_tol_deg'))} deg of the aim after the last shot")


def _interval(firing: Mapping[str, Any] | None) -> tuple[Any, str]:
    """The firing interval and its bracket as text."""
    if not firing:
        return None, MISSING
    low, high = firing.get("bracket_s") or (None, None)
    if high is None:
        return None, f"misses at {format_value(low)} s (the longest searched)"
    return firing.get("interval_s"), f"{format_value(low)} .. {format_value(high)} s"


def requirements_blocks(results: Mapping[str, Any]) -> list[Block]:
    """The requirements, a table of every design against them, and the OCP's firing
    interval (``id="requirements"``)."""
    req = (results.get("study") or {}).get("requirements")
    blocks: list[Block] = [Heading(2, "Requirements and firing rate")]
    if not req:
        return blocks + [Paragraph("The results carry no requirements.")]
    blocks.append(Paragraph(
        f"A design meets the requirements when its burst has {_bounds(req)}. The firing "
        "interval is the shortest interval between the shots of a burst at which the burst "
        "still meets them, bisected on nonlinear simulations over whole controller samples "
        "(the bracket: the longest interval seen to miss .. the shortest seen to meet). The "
        "aim correction is what to add to the aim so that the burst's exits centre on it "
        "(the negated mean exit offset; the spread is the standard deviation it leaves)."))
    ocp = results.get("ocp") or {}
    limit = ocp.get("firing") or {}
    if limit.get("interval_s"):
        blocks.append(Paragraph(
            f"Physical limit: the station-keeping burst OCP ({limit.get('shots')} shots, the "
            "same bounds as constraints, settled and still at the end) is feasible down to "
            f"an interval of {format_value(limit['interval_s'])} s (bracket "
            f"{_interval(limit)[1]}): no controller can fire faster under these "
            "requirements."))
    else:
        blocks.append(Paragraph("Physical limit of the firing interval: "
                                + (ocp.get("firing_error") or "no interval found in the range "
                                   "searched") + "."))
    rows = []
    verdict_misses = (results.get("verdict") or {}).get("misses") or {}
    for name, d in results["designs"].items():
        burst = d.get("burst") or {}
        check = burst.get("requirements") or {}
        corr = burst.get("aim_correction") or {}
        interval, bracket = _interval(d.get("firing"))
        rows.append([name, check.get("meets"), burst.get("peak_station_excursion_m"),
                     burst.get("max_tilt_deg"), check.get("exit_error_deg"), interval, bracket,
                     corr.get("elevation"), corr.get("azimuth"),
                     corr.get("spread_elevation"),
                     "; ".join(check.get("misses") or verdict_misses.get(name) or [])
                     or MISSING])
    blocks.append(table(
        "Every design's burst against the requirements (" + MISSING + ": not run or failed)",
        ("design", "meets", "station excursion [m]", "max tilt [deg]", "worst exit [deg]",
         "firing interval [s]", "bracket", "aim correction, elevation [deg]",
         "aim correction, azimuth [deg]", "exit spread, elevation [deg]", "misses"),
        rows, table_id="requirements"))
    return blocks
