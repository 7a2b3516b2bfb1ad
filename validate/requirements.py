"""What a launcher vehicle must do on a burst, and which of it a design misses.

A burst *meets the requirements* when

* every shot's exit error is at most ``exit_tol_deg`` (the hit),
* the vehicle stays within ``station_m`` of its station over the whole burst
  (:func:`recoilctl.validate.station.station_excursion_m`),
* it never tilts more than ``max_tilt_deg`` (:func:`recoilctl.validate.station.max_tilt_deg`),
* and after the last shot it settles back onto the aim, within ``recovery_tol_deg``, by the
  end of the run (:attr:`recoilctl.validate.metrics.ShotMetrics.recovered` judged with that
  tolerance).

Between shots the vehicle may tilt (within the bound) to brake the recoil's momentum: only the
barrel's pointing at each exit decides a hit.

The same judgement holds any flight to the requirements, whatever its scenario flew (a single
shot too has a station excursion and a tilt): the main job's burst (:func:`check`), and each
world of a campaign or a sweep from the figures its record keeps (:func:`sample_check`, on
:func:`flight_figures` beside the headline metrics).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from recoilctl.validate.metrics import ShotMetrics
from recoilctl.validate.station import max_tilt_deg, station_excursion_m
from recoilctl.validate.trajectory import Trajectory

NAMES = ("exit_tol_deg", "station_m", "max_tilt_deg", "recovery_tol_deg")
"""The requirements by name, in the order they are checked and reported."""


@dataclass(frozen=True)
class Requirements:
    """The bounds a burst is held to (module docstring).

    Parameters
    ----------
    exit_tol_deg : float
        Bound on every shot's exit error [deg].
    station_m : float
        Bound on the distance from the station [m].
    max_tilt_deg : float
        Bound on the tilt [deg].
    recovery_tol_deg : float
        Pointing tolerance the vehicle settles within after the last shot [deg].
    """

    exit_tol_deg: float = 0.05
    station_m: float = 0.3
    max_tilt_deg: float = 20.0
    recovery_tol_deg: float = 0.5

    def as_dict(self) -> dict[str, float]:
        """``{name: bound}`` in :data:`NAMES` order."""
        return {name: getattr(self, name) for name in NAMES}


@dataclass(frozen=True)
class BurstCheck:
    """A burst measured against :class:`Requirements`.

    Parameters
    ----------
    exit_error_deg : float or None
        Worst shot's exit error [deg] (None when a shot did not exit).
    station_excursion_m : float
        Peak distance from the station [m].
    max_tilt_deg : float
        Largest tilt [deg].
    recovered : bool
        Whether the vehicle settled within ``recovery_tol_deg`` after the last shot.
    misses : tuple of str
        One phrase per requirement missed, in :data:`NAMES` order (empty: all met).
    """

    exit_error_deg: float | None
    station_excursion_m: float
    max_tilt_deg: float
    recovered: bool
    misses: tuple[str, ...]

    @property
    def meets(self) -> bool:
        """Whether every requirement is met."""
        return not self.misses

    def as_dict(self) -> dict[str, Any]:
        """Plain data for JSON."""
        return {"meets": self.meets, "misses": list(self.misses),
                "exit_error_deg": self.exit_error_deg,
                "station_excursion_m": self.station_excursion_m,
                "max_tilt_deg": self.max_tilt_deg, "recovered": self.recovered}


def check(requirements: Requirements, traj: Trajectory, shots: Sequence[ShotMetrics]
          ) -> BurstCheck:
    """Measure a burst against ``requirements``.

    Parameters
    ----------
    requirements : Requirements
        The bounds.
    traj : Trajectory
        The burst's response, from the station (its first sample) to the end of the run.
    shots : sequence of ShotMetrics
        Its shots, judged with ``tol_deg = requirements.recovery_tol_deg``.
    """
    errors = [m.exit_error_deg for m in shots]
    worst = None if not errors or None in errors else max(errors)
    figures = flight_figures(traj, shots)
    return judged(requirements, exit_error_deg=worst,
                  worst_shot=errors.index(worst) if worst is not None else None,
                  station_excursion_m=figures["peak_station_excursion_m"],
                  max_tilt_deg=figures["max_tilt_deg"], recovered=figures["settled"])


def judged(requirements: Requirements, *, exit_error_deg: float | None,
           station_excursion_m: float, max_tilt_deg: float, recovered: bool,
           worst_shot: int | None = None) -> BurstCheck:
    """A :class:`BurstCheck` of the measured figures (``worst_shot``: index of the shot with
    the worst exit error, for the message)."""
    r = requirements
    misses = []
    if exit_error_deg is None:
        misses.append("a shot did not exit (the closed loop diverged)")
    elif exit_error_deg > r.exit_tol_deg:
        where = f" (shot {worst_shot + 1})" if worst_shot is not None else ""
        misses.append(f"exit error {exit_error_deg:.3g} deg > {r.exit_tol_deg:g} deg{where}")
    if station_excursion_m > r.station_m:
        misses.append(f"station excursion {station_excursion_m:.3g} m > {r.station_m:g} m")
    if max_tilt_deg > r.max_tilt_deg:
        misses.append(f"tilt {max_tilt_deg:.3g} deg > {r.max_tilt_deg:g} deg")
    if not recovered:
        misses.append(f"does not settle within {r.recovery_tol_deg:g} deg after the last shot")
    return BurstCheck(exit_error_deg=exit_error_deg, station_excursion_m=station_excursion_m,
                      max_tilt_deg=max_tilt_deg, recovered=recovered, misses=tuple(misses))


JUDGED = ("peak_station_excursion_m", "max_tilt_deg", "settled")
"""What :func:`flight_figures` adds to a flight's record for :func:`sample_check`."""


def flight_figures(traj: Trajectory, shots: Sequence[ShotMetrics]) -> dict[str, Any]:
    """What the requirements judge of a flight beside its exit errors: ``peak_station_excursion_m``
    [m] and ``max_tilt_deg`` [deg] (``metrics.json``'s names) over the whole flight, and
    ``settled``, whether it settled after its last shot (``shots`` judged with
    ``tol_deg = requirements.recovery_tol_deg``; a flight without shots never has)."""
    return {"peak_station_excursion_m": station_excursion_m(traj),
            "max_tilt_deg": max_tilt_deg(traj),
            "settled": bool(shots) and bool(shots[-1].recovered)}


def sample_check(requirements: Requirements, metrics: Mapping[str, Any]) -> BurstCheck:
    """A flown sample held to ``requirements`` (module docstring).

    Parameters
    ----------
    requirements : Requirements
        The bounds.
    metrics : Mapping[str, Any]
        The sample's headline metrics (``status``, ``exit_error_deg`` [deg]) with its
        :func:`flight_figures` (:data:`JUDGED`); a closed loop that did not hold (``status``
        other than ``"ok"``) has no exit to judge, and a figure it lacks counts as beyond its
        bound.
    """
    held = metrics.get("status") == "ok"
    station, tilt = metrics.get("peak_station_excursion_m"), metrics.get("max_tilt_deg")
    return judged(requirements, exit_error_deg=metrics.get("exit_error_deg") if held else None,
                  station_excursion_m=math.inf if station is None else station,
                  max_tilt_deg=math.inf if tilt is None else tilt,
                  recovered=bool(metrics.get("settled")))
