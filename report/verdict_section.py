"""The verdict as the report's reader meets it: at most three sentences, the verdict's design
with its figures, its nearest competitor with theirs, and how the others fare, every number
``results.json``'s own (:mod:`recoilctl.report.standing`)."""

from __future__ import annotations

from typing import Any, Mapping

from recoilctl.report.format import format_value
from recoilctl.report.standing import Standing, lead_design, nearest_competitor, standings


def _bounds(req: Mapping[str, Any]) -> str:
    return (f"exit error at most {format_value(req.get('exit_tol_deg'))} deg at every shot, "
            f"within {format_value(req.get('station_m'))} m of the station, tilt at most "
            f"{format_value(req.get('max_tilt_deg'))} deg, settled within "
            f"{format_value(req.get('recovery_tol_deg'))} deg after the last shot")


def _burst(s: Standing) -> str:
    """``worst exit error ... deg, ... m from the station, tilt ... deg`` over the
    requirement burst."""
    return (f"worst exit error {format_value(s.exit_error_deg)} deg, "
            f"{format_value(s.station_m)} m from the station, tilt "
            f"{format_value(s.max_tilt_deg)} deg")


_COUNTS = ("no", "one", "two", "three", "four")


def _misses(s: Standing) -> str:
    """``falls short on two: a; b``."""
    n = len(s.misses)
    return f"falls short on {_COUNTS[n] if n < len(_COUNTS) else n}: " + "; ".join(s.misses)


def _interval(s: Standing, ref: Standing) -> str:
    """The firing interval of ``s`` and how it compares with that of ``ref``."""
    if s.interval_s is None:
        return "has no firing interval in the range searched"
    ratio = (f" ({format_value(s.interval_s / ref.interval_s)} times {ref.name}'s)"
             if ref.interval_s and ref is not s else "")
    return f"has a firing interval of {format_value(s.interval_s)} s{ratio}"


def _lead(s: Standing, req: Mapping[str, Any]) -> list[str]:
    """The sentence (or two, when nothing meets) on the verdict's design."""
    if s.meets:
        rate = (f"the shortest firing interval, {format_value(s.interval_s)} s "
                f"({format_value(1.0 / s.interval_s)} shots/s)" if s.interval_s
                else "no firing interval in the range searched")
        return [f"{s.name} meets every requirement with {rate}; over the requirement burst: "
                f"{_burst(s)}."]
    return [f"No design meets every requirement ({_bounds(req)}).",
            f"The nearest, {s.name}, {_interval(s, s)}; over the requirement burst: "
            f"{_burst(s)}, and it {_misses(s)}."]


def _competitor(s: Standing, lead: Standing) -> str:
    if s.meets:
        return (f"The nearest competitor, {s.name}, also meets every requirement and "
                f"{_interval(s, lead)}; over the requirement burst: {_burst(s)}.")
    who = f"The nearest competitor, {s.name}," if lead.meets else f"Next comes {s.name}, which"
    return (f"{who} {_interval(s, lead)}; over the requirement burst: {_burst(s)}, and it "
            f"{_misses(s)}.")


def _others(every: Mapping[str, Standing], named: set[str], where: str) -> str:
    meeting = [n for n, s in every.items() if s.meets and n not in named]
    missing = sum(1 for n, s in every.items() if not s.meets and n not in named)
    parts = ([f"also meeting every requirement, in order: {', '.join(meeting)}"]
             if meeting else [])
    if missing:
        parts.append(f"{missing} other design{'s miss' if missing > 1 else ' misses'} at least "
                     "one requirement")
    if not parts:
        return ""
    text = "; ".join(parts)
    return text[0].upper() + text[1:] + f" ({where})."


WHERE = ("the figure below shows where each design stands; the requirements table lists "
         "every miss")
"""Where the report's reader finds the designs the verdict only counts."""


def verdict_sentences(results: Mapping[str, Any], *, where: str = WHERE) -> list[str]:
    """The verdict, at most three sentences: the verdict's design (or, when none meets the
    requirements, that none does and the nearest), the nearest competitor, and the others
    (``where`` says where each of them is shown); the results' own verdict text when no design
    has a burst to weigh."""
    verdict = results.get("verdict") or {}
    lead, rival = lead_design(results), nearest_competitor(results)
    every = standings(results)
    if lead is None or not every[lead].has_burst:
        text = verdict.get("text") or "No verdict in the results."
        best = verdict.get("best")
        return [f"Best design: {best}.", text] if best else [text]
    req = (results.get("study") or {}).get("requirements") or {}
    out = _lead(every[lead], req)
    if rival is not None:
        out.append(_competitor(every[rival], every[lead]))
    if len(out) < 3:
        others = _others(every, {lead, rival}, where)
        out += [others] if others else []
    return out
