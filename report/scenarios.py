"""The report's sections on the scenarios: the response through the single shot, the
sensitivity to trigger jitter, and the burst's pattern, precision and accuracy.

The response and jitter figures draw the featured designs
(:func:`~recoilctl.report.standing.featured`), each followed by the collapsed figure of every
design."""

from __future__ import annotations

from typing import Any, Mapping

from recoilctl.report.blocks import Block, Figure, Heading, Paragraph, table
from recoilctl.report.jitter_figures import JITTER_METRICS, jitter_series
from recoilctl.report.pattern_figures import burst_designs
from recoilctl.report.response_figures import trajectories
from recoilctl.report.standing import featured_roles, lead_design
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


def _drawn(results: Mapping[str, Any], have: Mapping[str, Any]) -> str:
    """``mpc (the verdict's design), study-pid (best PID) and lqr (best LQR)``: the featured
    designs among ``have``, each with why it is drawn."""
    named = [f"{n} ({role})" for n, role in featured_roles(results).items() if n in have]
    return ", ".join(named[:-1]) + " and " + named[-1] if len(named) > 1 else "".join(named)


_BEHIND = " The figure of every design follows, one click away."


def _pair(name: str, featured: str, what: str, count: int, every: str,
          have_featured: bool) -> list[Block]:
    """The featured designs' figure and, collapsed behind it, the figure of every design
    (shown open when no featured design can be drawn)."""
    all_designs = Figure(f"{name}-all", f"{what} of all {count} designs. {every}",
                         collapsed=have_featured)
    return [Figure(name, featured + _BEHIND), all_designs] if have_featured else [all_designs]


def time_blocks(results: Mapping[str, Any]) -> list[Block]:
    """Attitude, position and commands against time through the single shot: of the featured
    designs, each with its figure of every design collapsed behind it."""
    blocks: list[Block] = [Heading(2, "Response through the shot")]
    drawn = trajectories(results)
    if not drawn:
        return blocks + [Paragraph("No design has a trajectory to plot.")]
    lead = lead_design(results)
    diverged = [n for n in drawn
                if not parse_status(results["designs"][n].get("status")).single_shot_held]
    common = ("Dotted vertical lines: pulse start of each shot."
              + (f" Outlined thick line: {lead}, the verdict's design." if lead in drawn
                 else ""))
    every = (common + (" Dashed lines: unstable designs (" + ", ".join(diverged)
                       + "; axes scaled to the stable ones)." if diverged else "")
             + _missing(results, drawn, "trajectory"))
    ocp = (", with the physical-limit OCP's pitch dashed black"
           if (results.get("ocp") or {}).get("theta_deg") else "")
    shown = trajectories(results, every=False)
    out: list[Block] = []
    for name, what in (("attitude", "Attitude"), ("position", "Position"),
                       ("commands", "Rotor commands")):
        extra = ocp if name == "attitude" else ""
        out += _pair(name, f"{what} against time through the single shot of "
                     f"{_drawn(results, shown)}{extra}. {common}", what, len(drawn),
                     f"Against time through the single shot{extra}. {every}", bool(shown))
    return blocks + out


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
    shown = jitter_series(results, every=False)
    what = "Exit pointing error (left) and peak deviation (right) against the trigger jitter bound"
    return blocks + [
        table("Exit error and peak deviation against the trigger jitter bound", header, rows),
        *_pair("jitter", f"{what} of {_drawn(results, shown)}; the table above has every "
               "value.", what, len(runs), "One line per design with jitter runs (coinciding "
               "lines hide one another; the table above has every value)."
               + _missing(results, runs, "jitter runs"), bool(shown))]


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
