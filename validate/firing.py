"""Firing rate: the shortest interval between the shots of a burst that still meets the
requirements (:mod:`recoilctl.validate.requirements`).

The thesis judges a launcher vehicle on accuracy, precision and firing rate: the settling
that lets the next shot go. For an interval :math:`\\Delta` the design flies a burst of
:math:`n` shots :math:`\\Delta` apart on the nonlinear model; the firing interval is

.. math:: \\Delta^* = \\min\\{\\Delta = k / f_s : \\text{the burst at } \\Delta
          \\text{ meets the requirements}\\}

searched by bisection over whole controller samples :math:`k` (shots on the controller's
sample grid, as a synchronised trigger fires them) between ``shortest_s`` and ``longest_s``.
Bisection assumes that a burst which meets the requirements at :math:`\\Delta` meets them at
every longer interval; the result reports its bracket -- the longest interval seen to miss
and the shortest seen to meet -- and every evaluation, so a reader can see where that
assumption was tested.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

from recoilctl.validate.requirements import BurstCheck


@dataclass(frozen=True)
class FiringSearch:
    """Where and how finely the firing interval is searched.

    Parameters
    ----------
    shots : int
        Shots per burst, >= 2.
    shortest_s, longest_s : float
        The search range [s]; ``shortest_s`` is assumed to miss until it is flown.
    resolution_s : float
        Width of the final bracket [s] (rounded up to whole samples).
    longest_first : bool
        Fly ``longest_s`` first, so that a burst which misses it is judged in one flight;
        else fly it only if every shorter interval tried misses (one that meets implies, by
        the bisection's assumption, that the longest does): for a burst dearest to fly at its
        longest interval and expected to meet it, such as the physical-limit OCP's. The
        interval found is the same.
    """

    shots: int = 10
    shortest_s: float = 0.05
    longest_s: float = 2.0
    resolution_s: float = 0.01
    longest_first: bool = True


@dataclass(frozen=True)
class FiringInterval:
    """The result of the search (module docstring).

    Parameters
    ----------
    interval_s : float or None
        :math:`\\Delta^*` [s]; None when even ``longest_s`` misses.
    bracket_s : (float or None, float or None)
        Longest interval seen to miss and shortest seen to meet [s] (None: none seen).
    shots : int
        Shots per burst.
    evaluations : tuple of (float, BurstCheck)
        Every burst flown, in the order flown.
    """

    interval_s: float | None
    bracket_s: tuple[float | None, float | None]
    shots: int
    evaluations: tuple[tuple[float, BurstCheck], ...]

    @property
    def misses(self) -> tuple[str, ...]:
        """What the longest interval missed (why there is no firing interval), else ()."""
        if self.interval_s is not None or not self.evaluations:
            return ()
        return max(self.evaluations, key=lambda e: e[0])[1].misses

    def as_dict(self) -> dict[str, Any]:
        """Plain data for JSON: the interval, its rate, the bracket and every evaluation."""
        return {"interval_s": self.interval_s,
                "rate_hz": 1.0 / self.interval_s if self.interval_s else None,
                "bracket_s": list(self.bracket_s), "shots": self.shots,
                "evaluations": [{"interval_s": t, **c.as_dict()} for t, c in self.evaluations]}


def firing_interval(fly: Callable[[float], BurstCheck], *, rate_hz: float,
                    search: FiringSearch = FiringSearch()) -> FiringInterval:
    """Bisect for the shortest interval whose burst meets the requirements.

    Parameters
    ----------
    fly : callable
        ``fly(interval_s) -> BurstCheck``: a burst of ``search.shots`` shots that far apart,
        flown and checked.
    rate_hz : float
        Controller sample rate [Hz]: intervals are whole samples.
    search : FiringSearch
        Range and resolution.

    Raises
    ------
    ValueError
        For a range that holds no whole sample, or fewer than two shots.
    """
    if search.shots < 2:
        raise ValueError(f"a burst needs at least two shots (got {search.shots})")
    lo = max(1, math.ceil(search.shortest_s * rate_hz - 1e-9))
    hi = math.floor(search.longest_s * rate_hz + 1e-9)
    if hi < lo:
        raise ValueError(f"no whole sample between {search.shortest_s:g} s and "
                         f"{search.longest_s:g} s at {rate_hz:g} Hz")
    step = max(1, math.ceil(search.resolution_s * rate_hz - 1e-9))
    flown: list[tuple[float, BurstCheck]] = []

    def meets(k: int) -> bool:
        flown.append((k / rate_hz, fly(k / rate_hz)))
        return flown[-1][1].meets

    def result(miss: int | None, meet: int | None) -> FiringInterval:
        return FiringInterval(
            interval_s=None if meet is None else meet / rate_hz,
            bracket_s=(None if miss is None else miss / rate_hz,
                       None if meet is None else meet / rate_hz),
            shots=search.shots, evaluations=tuple(flown))

    longest = hi
    if search.longest_first and not meets(hi):
        return result(hi, None)
    miss: int | None = None
    while hi - lo > step:
        mid = (lo + hi) // 2
        if meets(mid):
            hi = mid
        else:
            lo = miss = mid
    if hi == longest and not search.longest_first and not meets(hi):
        return result(hi, None)  # nothing shorter met, nor does the longest
    if miss is None:  # the shortest interval itself has not been flown
        if lo == hi or meets(lo):
            return result(None, lo)
        miss = lo
    return result(miss, hi)
