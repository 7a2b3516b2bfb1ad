"""The report's sections on the scenarios: the response through the single shot, the
sensitivity to trigger jitter, and the burst's pattern, precision and accuracy."""

from __future__ import annotations

from typing import Any, Mapping

from recoilctl.report.blocks import Block, Figure, Heading, Paragraph, table
from recoilctl.report.jitter_figures import JITTER_METRICS
from recoilctl.report.pattern_figures import burst_designs
from recoilctl.report.response_figures import trajectories
from recoilctl.report.status import parse_status

_BURST_COLUMNS = (("status", "status"), ("accuracy_offset_deg", "accuracy offset [deg]"),
                  ("accuracy_elevation_deg", "accuracy elevation [deg]"),
                  ("accuracy_azimuth_deg", "accuracy azimuth [deg]"),
                  ("precision_max_spread_deg", "precision, max spread [deg]"),
                  ("precision_2sigma_deg", "precision, 2 sigma [deg]"), ("cep_m", "CEP [m]"),
                  ("mpi_offset_m", "MPI offset [m]"), ("n_shots", "shots"),
                  ("target_distance_m", "target distance [m]"))


def _missing(results: Mapping[str, Any], have: Mapping[str, Any], what: str) -> str:
    """`` Not drawn (no <what>): a (failed), b (failed: burst).`` or nothing."""
    left = [f"{n} ({d.get('status')})" for n, d in results["designs"].items() if n not in have]
    return f" Not drawn (no {what}): " + ", ".join(left) + "." if left else ""


def time_blocks(results: Mapping[str, Any]) -> list[Block]:
    """Attitude, position and commands against time through the single shot."""
    blocks: list[Block] = [Heading(2, "Response through the shot")]
    drawn = trajectories(results)
    if not drawn:
        return blocks + [Paragraph("No design has a trajectory to plot.")]
    best = (results.get("verdict") or {}).get("best")
    diverged = [n for n in drawn
                if not parse_status(results["designs"][n].get("status")).single_shot_held]
    common = ("Dotted vertical lines: pulse start of each shot."
              + (f" Outlined thick line: {best}, the verdict's best design."
                 if best in drawn else "")
              + (" Dashed lines: unstable designs (" + ", ".join(diverged)
                 + "; axes scaled to the stable ones)." if diverged else "")
              + _missing(results, drawn, "trajectory"))
    return blocks + [
        Figure("attitude", "Attitude of every design against time through the single shot"
               + (", with the physical-limit OCP's pitch dashed black. " if
                  (results.get("ocp") or {}).get("theta_deg") else ". ") + common),
        Figure("position", "Position of every design against time. " + common),
        Figure("commands", "Rotor commands of every design against time. " + common)]


def jitter_blocks(results: Mapping[str, Any]) -> list[Block]:
    """Exit error and peak deviation at each trigger jitter bound, as a table and a figure."""
    blocks: list[Block] = [Heading(2, "Trigger jitter")]
    runs = {n: d["jitter"] for n, d in results["designs"].items() if d.get("jitter")}
    if not runs:
        return blocks + [Paragraph("No design has jitter runs.")]
    keys = sorted({k for r in runs.values() for k in r}, key=float)
    header = ["design"] + [f"{label}, {k} ms" for _, label, _ in JITTER_METRICS for k in keys]
    rows = ([name] + [(r.get(k) or {}).get(m) for m, _, _ in JITTER_METRICS for k in keys]
            for name, r in runs.items())
    return blocks + [
        table("Exit error and peak deviation against the trigger jitter bound", header, rows),
        Figure("jitter", "Exit pointing error (left) and peak deviation (right) against the "
               "trigger jitter bound, one line per design with jitter runs (coinciding "
               "lines hide one another; the table above has every value)."
               + _missing(results, runs, "jitter runs"))]


def burst_blocks(results: Mapping[str, Any]) -> list[Block]:
    """The burst statistics per design and the predicted shot patterns."""
    blocks: list[Block] = [Heading(2, "Burst: shot pattern, precision and accuracy")]
    with_burst = {n: d["burst"] for n, d in results["designs"].items() if d.get("burst")}
    if not with_burst:
        return blocks + [Paragraph("No design has a burst result."
                                   + _missing(results, with_burst, "burst result"))]
    blocks.append(table("Burst statistics per design (accuracy: mean exit direction from the "
                        "aim; precision: spread of the exit directions)",
                        ["design"] + [label for _, label in _BURST_COLUMNS],
                        ([n] + [(b.get("metrics") or {}).get(k) for k, _ in _BURST_COLUMNS]
                         for n, b in with_burst.items())))
    patterns = burst_designs(results)
    if patterns:
        blocks.append(Figure("burst", "Predicted shot pattern on the target per design: "
                             "predicted hits, CEP circle about the mean point of impact (x), "
                             "and the aim point (+); grey squares: the same hits with the "
                             "design's aim correction applied (Requirements section); "
                             "accuracy offset, precision (max spread) and CEP in each "
                             "title." + _missing(results, patterns,
                                                                 "burst pattern")))
    return blocks
