"""Gain tables: every gain of a design with what it multiplies and its unit."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class Gain:
    """One gain.

    Parameters
    ----------
    name : str
        Gain name as used in studies (``kp_theta``) or ``K[row,col]`` for matrix gains.
    value : float
        Numeric value in ``unit``.
    unit : str
        SI unit of the gain.
    multiplies : str
        The signal the gain multiplies (e.g. ``"error in theta"``).
    """

    name: str
    value: float
    unit: str
    multiplies: str


@dataclass(frozen=True)
class GainTable:
    """All gains of one design, with the sample rate and where the design came from.

    Parameters
    ----------
    design : str
        Controller kind (``"pid"``, ...).
    rate_hz : float
        Sample rate the gains are for [Hz].
    gains : tuple of Gain
        The gains.
    operating_point : dict
        The trim the design is linearised about (``OperatingPoint.as_dict()``).
    extra : dict
        Design-specific data (setpoints, limits).
    """

    design: str
    rate_hz: float
    gains: tuple[Gain, ...]
    operating_point: dict[str, Any]
    extra: dict[str, Any] = field(default_factory=dict)

    def values(self) -> dict[str, float]:
        """Gain values by name."""
        return {g.name: g.value for g in self.gains}

    def as_dict(self) -> dict[str, Any]:
        """Plain data for JSON."""
        return {"design": self.design, "rate_hz": self.rate_hz,
                "gains": [vars(g).copy() for g in self.gains],
                "operating_point": self.operating_point, "extra": self.extra}
