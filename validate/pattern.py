"""Burst statistics: accuracy and precision of the exit directions, and the predicted pattern
of hits on a target once the launcher's own dispersion is added (thesis §5.1).

The vehicle's exit directions :math:`d_i` (unit vectors in the aim frame: forward, right, up;
:mod:`recoilctl.validate.metrics`) give

.. math::
    \\bar d = \\frac{\\sum_i d_i}{\\|\\sum_i d_i\\|},\\quad
    \\text{accuracy} = \\angle(\\bar d, e_f),\\quad
    \\text{max spread} = \\max_{i<j} \\angle(d_i, d_j),\\quad
    2\\sigma = 2\\sqrt{\\tfrac1n \\textstyle\\sum_i \\angle(d_i, \\bar d)^2}

The max spread is the thesis's measure (the largest distance between two holes over the
range, §5.1). The :math:`2\\sigma` is twice the group's RMS angular radius about its mean
direction (its own spread, divided by :math:`n`): in a single plane, as for the planar plants,
it is twice the standard deviation of the exit angle; for a circular Gaussian group with
:math:`\\sigma` per axis it is :math:`2\\sqrt2\\,\\sigma` (2DRMS).

The launcher's dispersion ``dispersion_deg`` is its max spread fixed to the ground (thesis
1.5 deg). It is taken as the diameter of the circle, centred on the mean point of impact, that
holds the fraction :math:`p` (default 0.95) of a circular Gaussian group, so the per-axis
angular standard deviation is

.. math::
    \\sigma_L = \\frac{\\delta / 2}{\\sqrt{-2 \\ln(1 - p)}}

(radial miss is Rayleigh distributed: :math:`P(r \\le \\rho) = 1 - e^{-\\rho^2 / 2\\sigma^2}`).
The thesis fired until the group's max spread stopped growing, i.e. several tens of rounds;
the expected extreme spread of 20 to 50 rounds of a circular Gaussian, 4.5 to 5.2
:math:`\\sigma`, brackets the 95 % circle's diameter :math:`4.9\\,\\sigma`: the 1.5 deg gives
:math:`\\sigma_L` = 0.306 deg.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from recoilctl.validate.metrics import ShotMetrics

THESIS_TARGET_DISTANCE = 1.76
"""Muzzle-to-target distance of the thesis's benchmark [m] (§5.1: 1760 mm)."""
THESIS_DISPERSION_DEG = 1.5
"""Max spread of the thesis's launcher fixed to the ground [deg] (§5.1)."""


def launcher_sigma_deg(dispersion_deg: float, *, coverage: float = 0.95) -> float:
    """Per-axis angular standard deviation of a launcher whose group diameter is
    ``dispersion_deg`` [deg], the diameter holding ``coverage`` of its shots [deg].

    .. math:: \\sigma_L = \\frac{\\delta / 2}{\\sqrt{-2 \\ln(1 - p)}}
    """
    if not dispersion_deg >= 0:
        raise ValueError(f"dispersion_deg must be >= 0 deg (got {dispersion_deg!r})")
    if not 0 < coverage < 1:
        raise ValueError(f"coverage must lie in (0, 1) (got {coverage!r})")
    return 0.5 * dispersion_deg / np.sqrt(-2.0 * np.log1p(-coverage))


def unit_directions(elevation_deg: Sequence[float], azimuth_deg: Sequence[float]) -> np.ndarray:
    """Aim-frame unit vectors :math:`(\\cos e \\cos a, \\cos e \\sin a, \\sin e)` (forward,
    right, up) of elevations and azimuths [deg]."""
    el, az = np.radians(elevation_deg), np.radians(azimuth_deg)
    return np.column_stack([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), np.sin(el)])


def angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between unit vectors, row by row, :math:`\\operatorname{atan2}(|a \\times b|,
    a \\cdot b)` (accurate for small angles) [deg]."""
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1),
                                 np.sum(a * b, axis=-1)))


def max_spread_deg(d: np.ndarray) -> float:
    """Largest angle between any two of the unit directions ``d`` [deg] (0 for one shot)."""
    i, j = np.triu_indices(len(d), k=1)
    return float(np.max(angle_deg(d[i], d[j]))) if i.size else 0.0


def _perturb(d: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Turn each direction by the tangent-plane offsets ``(right, up)`` [rad]:
    :math:`d' = \\cos|\\delta|\\,d + \\sin|\\delta|\\,\\hat\\delta`, so the angle between
    :math:`d` and :math:`d'` is exactly :math:`|\\delta|`."""
    right = np.cross(d, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right, axis=1, keepdims=True)
    up = np.cross(right, d)
    step = offsets[:, :1] * right + offsets[:, 1:] * up
    size = np.linalg.norm(offsets, axis=1, keepdims=True)
    return np.cos(size) * d + np.sinc(size / np.pi) * step


@dataclass(frozen=True)
class BurstStatistics:
    """Accuracy, precision and predicted hit pattern of a burst.

    Parameters
    ----------
    status : str
        ``"ok"``, or ``"unstable"`` if any shot's run diverged (every number is then None).
    accuracy_offset_deg : float or None
        Angle from the aim to the mean exit direction :math:`\\bar d` [deg].
    accuracy_elevation_deg, accuracy_azimuth_deg : float or None
        Signed components of :math:`\\bar d` [deg] (negative elevation: the burst goes low).
    precision_max_spread_deg : float or None
        Largest angle between two exit directions [deg] (thesis §5.1 "precision").
    precision_2sigma_deg : float or None
        Twice the RMS angle of the exit directions about :math:`\\bar d` [deg].
    cep_m : float or None
        Radius about the mean point of impact holding half the predicted hits [m].
    cep_deg : float or None
        :math:`\\arctan(\\mathrm{CEP} / D)` [deg].
    mpi_m : tuple of float or None
        Mean point of impact (horizontal right, vertical up) on the target [m].
    mpi_offset_m : float or None
        Distance of the mean point of impact from the aim point [m].
    target_distance_m : float
        Muzzle-to-target distance :math:`D` [m].
    launcher_dispersion_deg, launcher_sigma_deg : float
        The launcher's ground max spread [deg] and the per-axis :math:`\\sigma_L` it implies.
    n_shots, n_monte_carlo, seed : int
        Shots in the burst, Monte Carlo hits, and the seed of the draw.
    points : numpy.ndarray
        Predicted hits (horizontal right, vertical up) on the target plane (perpendicular to
        the aim at :math:`D`), ``(n_monte_carlo, 2)`` [m].
    """

    status: str
    accuracy_offset_deg: float | None
    accuracy_elevation_deg: float | None
    accuracy_azimuth_deg: float | None
    precision_max_spread_deg: float | None
    precision_2sigma_deg: float | None
    cep_m: float | None
    cep_deg: float | None
    mpi_m: tuple[float, float] | None
    mpi_offset_m: float | None
    target_distance_m: float
    launcher_dispersion_deg: float
    launcher_sigma_deg: float
    n_shots: int
    n_monte_carlo: int
    seed: int
    points: np.ndarray = field(repr=False, compare=False)

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready numbers (the pattern points are left out: see :attr:`points`)."""
        keys = ("status", "accuracy_offset_deg", "accuracy_elevation_deg",
                "accuracy_azimuth_deg", "precision_max_spread_deg", "precision_2sigma_deg",
                "cep_m", "cep_deg", "mpi_offset_m", "target_distance_m",
                "launcher_dispersion_deg", "launcher_sigma_deg", "n_shots", "n_monte_carlo",
                "seed")
        out = {k: getattr(self, k) for k in keys}
        out["mpi_horizontal_m"], out["mpi_vertical_m"] = self.mpi_m or (None, None)
        return out


def group_statistics(elevation_deg: Sequence[float], azimuth_deg: Sequence[float], *,
                     dispersion_deg: float = THESIS_DISPERSION_DEG,
                     target_distance: float = THESIS_TARGET_DISTANCE,
                     n_monte_carlo: int = 20000, seed: int = 0,
                     coverage: float = 0.95) -> BurstStatistics:
    """Statistics and predicted pattern of exit directions given as elevation/azimuth.

    Hit :math:`k` takes shot :math:`k \\bmod n` (every shot weighs the same), turns its exit
    direction by a launcher error drawn from :math:`N(0, \\sigma_L^2)` per axis, and meets
    the target plane :math:`x_f = D` at :math:`D\\,(d_r / d_f,\\ d_u / d_f)`.

    Parameters
    ----------
    elevation_deg, azimuth_deg : sequence of float
        Exit direction of each shot in the aim frame [deg].
    dispersion_deg : float
        Launcher's ground max spread [deg].
    target_distance : float
        Muzzle-to-target distance :math:`D` [m].
    n_monte_carlo : int
        Number of predicted hits.
    seed : int
        Seed of the launcher draws: the same seed gives the same pattern.
    coverage : float
        Fraction of the launcher's group inside ``dispersion_deg`` (:func:`launcher_sigma_deg`).
    """
    el = np.atleast_1d(np.asarray(elevation_deg, dtype=float))
    az = np.atleast_1d(np.asarray(azimuth_deg, dtype=float))
    if el.shape != az.shape or el.size == 0:
        raise ValueError("need one elevation and one azimuth per shot, at least one shot")
    if not target_distance > 0:
        raise ValueError(f"target_distance must be > 0 m (got {target_distance!r})")
    if not n_monte_carlo >= 1:
        raise ValueError(f"n_monte_carlo must be >= 1 (got {n_monte_carlo!r})")
    sigma = launcher_sigma_deg(dispersion_deg, coverage=coverage)
    d = unit_directions(el, az)
    mean = np.sum(d, axis=0)
    mean /= np.linalg.norm(mean)
    spread = angle_deg(d, np.broadcast_to(mean, d.shape))
    rng = np.random.default_rng(seed)
    shots = d[np.arange(n_monte_carlo) % len(d)]
    hits = _perturb(shots, np.radians(sigma) * rng.standard_normal((n_monte_carlo, 2)))
    if np.any(hits[:, 0] <= 0):
        raise ValueError("a predicted shot misses the target plane (points away from it)")
    points = target_distance * hits[:, 1:] / hits[:, :1]
    mpi = points.mean(axis=0)
    cep = float(np.median(np.linalg.norm(points - mpi, axis=1)))
    mean_el, mean_az = np.degrees([np.arcsin(mean[2]), np.arctan2(mean[1], mean[0])])
    return BurstStatistics(
        status="ok", accuracy_offset_deg=float(angle_deg(mean, np.array([1.0, 0.0, 0.0]))),
        accuracy_elevation_deg=float(mean_el), accuracy_azimuth_deg=float(mean_az),
        precision_max_spread_deg=max_spread_deg(d),
        precision_2sigma_deg=float(2.0 * np.sqrt(np.mean(spread ** 2))), cep_m=cep,
        cep_deg=float(np.degrees(np.arctan(cep / target_distance))),
        mpi_m=(float(mpi[0]), float(mpi[1])), mpi_offset_m=float(np.linalg.norm(mpi)),
        target_distance_m=float(target_distance), launcher_dispersion_deg=float(dispersion_deg),
        launcher_sigma_deg=float(sigma), n_shots=len(d), n_monte_carlo=int(n_monte_carlo),
        seed=int(seed), points=points)


def burst_statistics(metrics: Sequence[ShotMetrics], *,
                     dispersion_deg: float = THESIS_DISPERSION_DEG,
                     target_distance: float = THESIS_TARGET_DISTANCE,
                     n_monte_carlo: int = 20000, seed: int = 0,
                     coverage: float = 0.95) -> BurstStatistics:
    """:func:`group_statistics` of the exit directions of :func:`~recoilctl.validate.metrics.
    shot_metrics` rows; an unstable run gives ``status="unstable"`` and no numbers.

    For a planar plant the vehicle's errors lie in the pitch plane (zero azimuth) while the
    launcher's dispersion still spreads the hits in both directions.
    """
    if not metrics:
        raise ValueError("no shots")
    if any(m.status != "ok" for m in metrics):
        sigma = launcher_sigma_deg(dispersion_deg, coverage=coverage)
        missing = dict.fromkeys(("accuracy_offset_deg", "accuracy_elevation_deg",
                                 "accuracy_azimuth_deg", "precision_max_spread_deg",
                                 "precision_2sigma_deg", "cep_m", "cep_deg", "mpi_m",
                                 "mpi_offset_m"))
        return BurstStatistics(status="unstable", **missing,
                               target_distance_m=float(target_distance),
                               launcher_dispersion_deg=float(dispersion_deg),
                               launcher_sigma_deg=float(sigma), n_shots=len(metrics),
                               n_monte_carlo=int(n_monte_carlo), seed=int(seed),
                               points=np.zeros((0, 2)))
    return group_statistics([m.exit_elevation_deg for m in metrics],
                            [m.exit_azimuth_deg for m in metrics], dispersion_deg=dispersion_deg,
                            target_distance=target_distance, n_monte_carlo=n_monte_carlo,
                            seed=seed, coverage=coverage)
