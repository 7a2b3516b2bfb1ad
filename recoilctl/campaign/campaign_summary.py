"""A campaign's summary: per design each metric's statistics over the samples drawn, the
probabilities of meeting the study's requirements, the samples that could not be flown and
the worst ones (:mod:`recoilctl.validate.statistics`)."""

from __future__ import annotations

from typing import Any, Sequence

from recoilctl.validate.requirements import Requirements, sample_check
from recoilctl.validate.statistics import probability, statistics

EXIT_TOL_DEG = Requirements().exit_tol_deg
"""Exit error :func:`summary`'s ``p_exit_within_tol`` counts as a hit by default [deg]; the
verbs pass the study's ``[requirements]``."""
METRICS = ("exit_error_deg", "peak_deviation_deg", "recovery_time_s", "recovery_time_inner_s",
           "peak_position_excursion_m", "final_position_excursion_m", "saturation_time_s")
"""The metrics a campaign summarises (``metrics.json``'s names); control effort too."""


def summary(records: Sequence[dict[str, Any]], *, designs: Sequence[str],
            requirements: Requirements = Requirements()) -> dict[str, Any]:
    """Per design each metric's ``mean, std, p05, p50, p95, max`` and ``n`` (the samples that
    have it: an unrecovered sample has no recovery time), ``p_exit_within_tol`` (exit error at
    most ``requirements.exit_tol_deg``), ``p_meets_tolerances`` (every one of
    ``requirements``, :func:`~recoilctl.validate.requirements.sample_check`), ``unstable``
    and ``failed`` (samples that could not be flown).

    Every statistic is over the samples drawn, a sample without a value counting as worse
    than any (:mod:`recoilctl.validate.statistics`): an unflown sample is a miss.
    """
    out: dict[str, Any] = {}
    for name in designs:
        mine = [r.get("metrics") for r in records if r["design"] == name]
        flown = [m for m in mine if m is not None]
        effort = [k for k in (flown[0] if flown else {}) if k.startswith("control_effort_")]
        stats = {m: statistics([None if f is None else f.get(m) for f in mine])
                 for m in METRICS + tuple(effort)}
        tol = requirements.exit_tol_deg
        hits = [f is not None and f["exit_error_deg"] is not None and f["exit_error_deg"] <= tol
                for f in mine]
        out[name] = {"summary": stats, "p_exit_within_tol": probability(hits),
                     "p_meets_tolerances": probability(
                         f is not None and sample_check(requirements, f).meets for f in mine),
                     "exit_tol_deg": tol,
                     "unstable": sum(f["status"] != "ok" for f in flown),
                     "failed": len(mine) - len(flown)}
    return out


def failures(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """The samples that could not be flown, with their draw and the error."""
    return [{k: r[k] for k in ("design", "sample", "draw", "error")} for r in records
            if "error" in r]


def worst(records: Sequence[dict[str, Any]], design: str, *, count: int = 10,
          metric: str = "peak_deviation_deg") -> list[dict[str, Any]]:
    """The ``count`` flown samples of ``design`` with the largest ``metric``, with draws."""
    flown = [r for r in records if r["design"] == design and "metrics" in r
             and r["metrics"].get(metric) is not None]
    return sorted(flown, key=lambda r: -r["metrics"][metric])[:count]
