"""Where each design stands against the requirements, read off ``results.json``: the figures
the verdict weighs (firing interval, the requirement burst's worst exit error, station
excursion and tilt, the misses), every design in the verdict's order, the nearest competitor
of its design, and the few designs the report's figures draw in front.

The order extends the verdict's (:mod:`recoilctl.validate.verdict`) past the designs that meet
the requirements: first those, in the verdict's ranking; then every other design with a
burst, by firing interval (a design with one meets every requirement when it fires slower;
one without ranks after it), then by how many requirements it misses, then by its worst exit
error; last the designs without a burst (unstable or failed).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

from recoilctl.report.status import parse_status

FAMILIES = (("PID", ("pid",)), ("LQR", ("lqr",)), ("cascade", ("cascade",)))
"""The baseline families the time-response figures draw one design of: label, kinds."""


@dataclass(frozen=True)
class Standing:
    """One design against the requirements.

    Parameters
    ----------
    name, kind : str
        The design and its kind.
    meets : bool
        It meets every requirement (the verdict's ranking holds it).
    interval_s : float or None
        Its firing interval [s] (None: no interval met in the range searched, or not searched).
    longest_searched_s : float or None
        The longest interval its search flew [s] (the bracket's lower end when it found no
        interval; None when no search ran).
    exit_error_deg, station_m, max_tilt_deg : float or None
        Over the requirement burst: the worst exit error [deg], the largest distance from the
        station [m] and the largest tilt [deg] (None without a burst).
    misses : tuple of str
        What it misses (the verdict's words; empty when it meets every requirement).
    """

    name: str
    kind: str
    meets: bool
    interval_s: float | None
    longest_searched_s: float | None
    exit_error_deg: float | None
    station_m: float | None
    max_tilt_deg: float | None
    misses: tuple[str, ...]

    @property
    def has_burst(self) -> bool:
        """The requirement burst was flown and judged."""
        return self.exit_error_deg is not None or self.station_m is not None


def _standing(name: str, design: Mapping[str, Any], verdict: Mapping[str, Any]) -> Standing:
    burst = design.get("burst") or {}
    check = burst.get("requirements") or {}
    firing = design.get("firing") or {}
    low, _ = firing.get("bracket_s") or (None, None)
    return Standing(
        name=name, kind=str(design.get("kind")), meets=name in (verdict.get("ranking") or ()),
        interval_s=firing.get("interval_s"), longest_searched_s=low,
        exit_error_deg=check.get("exit_error_deg"),
        station_m=check.get("station_excursion_m", burst.get("peak_station_excursion_m")),
        max_tilt_deg=check.get("max_tilt_deg", burst.get("max_tilt_deg")),
        misses=tuple((verdict.get("misses") or {}).get(name) or check.get("misses") or ()))


def standings(results: Mapping[str, Any]) -> dict[str, Standing]:
    """Every design's :class:`Standing`, in the verdict's order (module docstring)."""
    verdict = results.get("verdict") or {}
    every = {n: _standing(n, d, verdict) for n, d in results["designs"].items()}
    ranking = [n for n in verdict.get("ranking") or () if n in every]

    def key(s: Standing) -> tuple[bool, float, int, float]:
        return (not s.has_burst, math.inf if s.interval_s is None else s.interval_s,
                len(s.misses), math.inf if s.exit_error_deg is None else s.exit_error_deg)

    rest = sorted((s for n, s in every.items() if n not in ranking), key=key)
    return {s.name: s for s in [every[n] for n in ranking] + rest}


def lead_design(results: Mapping[str, Any]) -> str | None:
    """The verdict's design: its best, else the design nearest to meeting the requirements
    (the first of :func:`standings` with a burst); None when no design has a burst."""
    best = (results.get("verdict") or {}).get("best")
    if best in results["designs"]:
        return best
    first = next((s for s in standings(results).values() if s.has_burst), None)
    return first.name if first else None


def nearest_competitor(results: Mapping[str, Any]) -> str | None:
    """The design after :func:`lead_design` in the verdict's order, among those with a
    burst (None when there is none)."""
    lead = lead_design(results)
    return next((s.name for s in standings(results).values()
                 if s.has_burst and s.name != lead), None)


def featured(results: Mapping[str, Any]) -> tuple[str, ...]:
    """The designs the figures draw in front: :func:`lead_design` and the first design of
    each of :data:`FAMILIES` in the verdict's order whose single shot held, once each."""
    held = [n for n in standings(results)
            if parse_status(results["designs"][n].get("status")).single_shot_held]
    lead = lead_design(results)
    out = [lead] if lead in held else []
    for _, kinds in FAMILIES:
        first = next((n for n in held if results["designs"][n].get("kind") in kinds), None)
        if first is not None and first not in out:
            out.append(first)
    return tuple(out)


def featured_roles(results: Mapping[str, Any]) -> dict[str, str]:
    """Why each of :func:`featured` is drawn: ``"the verdict's design"`` (``"nearest to the
    requirements"`` when none meets them), ``"best PID"``, ...; both for the verdict's design
    when it is also its family's first."""
    best = (results.get("verdict") or {}).get("best")
    lead = lead_design(results)
    out = {}
    for name in featured(results):
        kind = results["designs"][name].get("kind")
        family = next((label for label, kinds in FAMILIES if kind in kinds), None)
        roles = ([("the verdict's design" if name == best else "nearest to the requirements")]
                 if name == lead else [])
        out[name] = ", ".join(roles + ([f"best {family}"] if family else []))
    return out
