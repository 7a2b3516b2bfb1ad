"""What a design's ``status`` in ``results.json`` says: how its single shot went and which
later scenarios failed.

A status reads ``ok``, ``unstable`` (the closed loop diverged or is not stable), ``failed`` (the
design did not get through its single shot) or ``failed: <scenario>, <scenario>`` (the single
shot ran, with its metrics and trajectory, but the named later scenarios failed, e.g.
``failed: jitter 5 ms, burst``).
"""

from __future__ import annotations

from dataclasses import dataclass

_FAILED = "failed"


@dataclass(frozen=True)
class DesignStatus:
    """A parsed design status.

    Parameters
    ----------
    text : str
        The status as stored in the results.
    failed_scenarios : tuple of str
        Later scenarios that failed after a completed single shot (``("jitter 5 ms",
        "burst")``); empty for ``ok``, ``unstable`` and a plain ``failed``.
    """

    text: str
    failed_scenarios: tuple[str, ...] = ()

    @property
    def ok(self) -> bool:
        """Every scenario ran and the closed loop held."""
        return self.text == "ok"

    @property
    def single_shot_held(self) -> bool:
        """The single shot ran and the closed loop held through it (``ok`` or a later
        scenario's failure), so its metrics and trajectory are a stable design's."""
        return self.ok or bool(self.failed_scenarios)


def parse_status(text: str | None) -> DesignStatus:
    """Read a design's ``status`` (None, from a design without one, reads as ``failed``)."""
    text = _FAILED if text is None else str(text)
    head, sep, tail = text.partition(":")
    if head.strip() == _FAILED and sep:
        scenarios = tuple(s.strip() for s in tail.split(",") if s.strip())
        return DesignStatus(text, scenarios)
    return DesignStatus(text)
