"""Aim compensation: the offset a user dials into the launcher so the burst centres on the aim.

The thesis concludes that a controller's accuracy offset can be compensated "by aiming upwards
by a certain amount". Over a burst of :math:`n` shots with exit elevations :math:`e_i` and
azimuths :math:`a_i` in the aim frame (:mod:`recoilctl.validate.pointing`), the correction is
the negated mean offset and its spread the sample standard deviation:

.. math:: c_e = -\\bar e, \\quad c_a = -\\bar a, \\quad
          s_e = \\sqrt{\\tfrac{1}{n-1} \\textstyle\\sum (e_i - \\bar e)^2}

Adding :math:`(c_e, c_a)` to the aim (or the launcher's mount) moves every exit by that amount,
so the corrected exits have zero mean and the same spread: the correction removes the bias
(accuracy), not the scatter (precision).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np


@dataclass(frozen=True)
class AimCorrection:
    """The aim correction of one burst.

    Parameters
    ----------
    elevation_deg, azimuth_deg : float
        What to add to the aim [deg]: positive elevation aims higher, positive azimuth to the
        right (seen from behind the launcher).
    spread_elevation_deg, spread_azimuth_deg : float
        Sample standard deviation of the exits about their mean [deg] (0 for one shot).
    shots : int
        Exits it is taken over.
    """

    elevation_deg: float
    azimuth_deg: float
    spread_elevation_deg: float
    spread_azimuth_deg: float
    shots: int

    def apply(self, exits: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
        """The exits ``(elevation, azimuth)`` [deg] with the correction added."""
        return [(e + self.elevation_deg, a + self.azimuth_deg) for e, a in exits]

    def as_dict(self) -> dict[str, Any]:
        """``{"elevation", "azimuth"}`` [deg] (the ``metrics.json`` entry)."""
        return {"elevation": self.elevation_deg, "azimuth": self.azimuth_deg}

    def details(self) -> dict[str, Any]:
        """:meth:`as_dict` with the spread and the number of shots."""
        return {**self.as_dict(), "spread_elevation": self.spread_elevation_deg,
                "spread_azimuth": self.spread_azimuth_deg, "shots": self.shots}


def aim_correction(exits: Sequence[tuple[float | None, float | None]]) -> AimCorrection | None:
    """The correction (module docstring) over the exits that happened; None if none did.

    Parameters
    ----------
    exits : sequence of (float or None, float or None)
        Each shot's exit elevation and azimuth [deg]; None for a shot that did not exit
        (the closed loop diverged before).
    """
    done = np.array([(e, a) for e, a in exits if e is not None and a is not None], dtype=float)
    if len(done) == 0:
        return None
    mean = done.mean(axis=0)
    spread = done.std(axis=0, ddof=1) if len(done) > 1 else np.zeros(2)
    return AimCorrection(elevation_deg=float(-mean[0]) + 0.0,  # + 0.0: no negative zero
                         azimuth_deg=float(-mean[1]) + 0.0,
                         spread_elevation_deg=float(spread[0]),
                         spread_azimuth_deg=float(spread[1]), shots=len(done))
