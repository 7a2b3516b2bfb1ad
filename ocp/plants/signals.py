"""Named signals with SI units: the labels that travel with every vector in the pipeline."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Signal:
    """One scalar signal of a model.

    Parameters
    ----------
    name : str
        Identifier used in study files, JSON and gain tables (e.g. ``"theta_dot"``).
    unit : str
        SI unit (e.g. ``"rad/s"``); ``"1"`` for dimensionless.
    description : str
        What the signal is, including its frame where one applies.
    """

    name: str
    unit: str
    description: str


def names(signals: tuple[Signal, ...]) -> tuple[str, ...]:
    """Return the names of ``signals`` in order."""
    return tuple(s.name for s in signals)


def index_of(signals: tuple[Signal, ...], name: str) -> int:
    """Return the position of the signal called ``name``.

    Raises
    ------
    KeyError
        If no signal has that name; the message lists the valid names.
    """
    for i, s in enumerate(signals):
        if s.name == name:
            return i
    raise KeyError(f"unknown signal {name!r}; expected one of {', '.join(names(signals))}")
