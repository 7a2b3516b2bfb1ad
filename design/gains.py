"""Gain tables: every gain of a design with what it multiplies and its unit, and the matrix
gains (``K[row,col]``) gathered into named matrices."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Any

import numpy as np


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
    kind : str
        The kind of controller that made the table (``"pid"``, ...); written and read as
        the gain files' ``"design"`` field.
    rate_hz : float
        Sample rate the gains are for [Hz].
    gains : tuple of Gain
        The gains.
    operating_point : dict
        The trim the design is linearised about (``OperatingPoint.as_dict()``).
    extra : dict
        Design-specific data (setpoints, limits).
    """

    kind: str
    rate_hz: float
    gains: tuple[Gain, ...]
    operating_point: dict[str, Any]
    extra: dict[str, Any] = field(default_factory=dict)

    @property
    def design(self) -> str:
        """:attr:`kind` under the name the package root's API gave it before the glossary (and
        that the gain files keep), for scripts that read it."""
        return self.kind

    def values(self) -> dict[str, float]:
        """Gain values by name."""
        return {g.name: g.value for g in self.gains}

    def as_dict(self) -> dict[str, Any]:
        """Plain data for JSON."""
        return {"design": self.kind, "rate_hz": self.rate_hz,
                "gains": [vars(g).copy() for g in self.gains],
                "operating_point": self.operating_point, "extra": self.extra}


class ExportError(ValueError):
    """A gain table cannot be exported or read back as asked."""


MATRIX_ENTRY = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\[([^,\[\]]+),([^,\[\]]+)\]")
"""A matrix gain's name: ``name[row,col]``."""


@dataclass(frozen=True)
class GainMatrix:
    """The ``name[row,col]`` gains of a table as one matrix.

    Parameters
    ----------
    name : str
        Matrix name (``K``, ``K_fallback``).
    rows, cols : tuple of str
        Row names (controls) and column names (states, integrators), in table order.
    values : numpy.ndarray
        ``(len(rows), len(cols))`` entries, each in its gain's unit.
    units : tuple of tuple of str
        Unit of each entry.
    """

    name: str
    rows: tuple[str, ...]
    cols: tuple[str, ...]
    values: np.ndarray
    units: tuple[tuple[str, ...], ...]


def gain_matrices(table: GainTable) -> dict[str, GainMatrix]:
    """Gather the gains named ``name[row,col]`` into matrices, rows and columns in table order.

    Raises
    ------
    ExportError
        When a matrix misses an entry or has one twice.
    """
    entries: dict[str, dict[tuple[str, str], Gain]] = {}
    for g in table.gains:
        match = MATRIX_ENTRY.fullmatch(g.name)
        if match:
            name, row, col = match.groups()
            if (row, col) in entries.setdefault(name, {}):
                raise ExportError(f"gain {g.name} appears twice")
            entries[name][(row, col)] = g
    out = {}
    for name, cells in entries.items():
        rows = tuple(dict.fromkeys(r for r, _ in cells))
        cols = tuple(dict.fromkeys(c for _, c in cells))
        missing = [f"{name}[{r},{c}]" for r in rows for c in cols if (r, c) not in cells]
        if missing:
            raise ExportError(f"matrix gain {name} is incomplete: no {', '.join(missing)}")
        out[name] = GainMatrix(
            name=name, rows=rows, cols=cols,
            values=np.array([[cells[r, c].value for c in cols] for r in rows], dtype=float),
            units=tuple(tuple(cells[r, c].unit for c in cols) for r in rows))
    return out
