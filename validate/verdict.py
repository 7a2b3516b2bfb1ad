"""The main job's verdict: the best design among those that meet the requirements.

A design *meets the requirements* when every part of its judging ran and its burst met every
bound of :class:`~recoilctl.validate.requirements.Requirements`. Among those, the best is the
one with the shortest firing interval (:mod:`recoilctl.validate.firing`; a design whose
search did not run ranks after every searched one), ties broken by the burst's worst exit
error. Every other design is named with what it misses. The single shot's peak deviation --
the ranking of aim alone -- stays in the comparison table; it does not decide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping

from recoilctl.validate.requirements import Requirements
from recoilctl.validate.run import DesignResult


@dataclass(frozen=True)
class Verdict:
    """The best design, why, and what every other one misses.

    Parameters
    ----------
    best : str or None
        Its name (None when no design meets the requirements).
    text : str
        The verdict in plain words.
    ranking : tuple of str
        The designs that meet the requirements, best first.
    misses : Mapping[str, tuple of str]
        What each other design misses, by name.
    """

    best: str | None
    text: str
    ranking: tuple[str, ...] = ()
    misses: Mapping[str, tuple[str, ...]] = field(default_factory=dict)

    def as_dict(self) -> dict[str, Any]:
        """``{"best", "text", "ranking", "misses"}``."""
        return {"best": self.best, "text": self.text, "ranking": list(self.ranking),
                "misses": {k: list(v) for k, v in self.misses.items()}}


def design_misses(d: DesignResult) -> tuple[str, ...]:
    """What ``d`` misses of the requirements (empty when it meets them)."""
    if d.status == "unstable":
        return ("the closed loop is unstable",)
    if d.failed:
        return (f"{d.status} ({d.error})",)
    if d.burst is None:
        return ("no burst was flown",)
    return d.burst.check.misses


def _bounds(r: Requirements) -> str:
    return (f"exit error <= {r.exit_tol_deg:g} deg at every shot, within {r.station_m:g} m of "
            f"the station, tilt <= {r.max_tilt_deg:g} deg, settled within "
            f"{r.recovery_tol_deg:g} deg after the burst")


def verdict(designs: Mapping[str, DesignResult], requirements: Requirements) -> Verdict:
    """Rank the designs that meet ``requirements`` (module docstring)."""
    misses = {n: design_misses(d) for n, d in designs.items()}
    meeting = [n for n, m in misses.items() if not m]
    others = {n: m for n, m in misses.items() if m}
    missing = "; ".join(f"{n}: {m[0]}" + (f" (and {len(m) - 1} more)" if len(m) > 1 else "")
                        for n, m in others.items())
    if not meeting:
        return Verdict(None, f"No design meets the requirements ({_bounds(requirements)}). "
                       f"{missing}.", (), others)

    def key(name: str) -> tuple[float, float]:
        d = designs[name]
        interval = d.firing.interval_s if d.firing and d.firing.interval_s else math.inf
        return (interval, d.burst.check.exit_error_deg)

    ranking = tuple(sorted(meeting, key=key))
    best = designs[ranking[0]]
    c = best.burst.check
    interval = best.firing.interval_s if best.firing else None
    rate = (f"the shortest firing interval, {interval:.3f} s ({1 / interval:.2f} shots/s)"
            if interval else "no firing interval searched")
    text = (f"{ranking[0]} meets every requirement ({_bounds(requirements)}) with {rate}; over "
            f"the burst its worst exit error is {c.exit_error_deg:.3f} deg, it stays within "
            f"{c.station_excursion_m:.3f} m of the station and tilts at most "
            f"{c.max_tilt_deg:.1f} deg.")
    if len(ranking) > 1:
        text += f" Also meeting them, in order: {', '.join(ranking[1:])}."
    if others:
        text += f" Missing them: {missing}."
    return Verdict(ranking[0], text, ranking, others)
