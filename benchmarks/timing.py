"""Per-step timing of a controller in closed loop: one wrapper for every method, and the
statistics of its step times."""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.design.gains import GainTable


class TimedController(Controller):
    """Times every :meth:`step` of ``inner`` [ns] (wall clock, ``perf_counter_ns``): the same
    measurement for every method.

    Parameters
    ----------
    inner : Controller
        The controller timed; everything but the timing is its own.
    """

    def __init__(self, inner: Controller):
        self.inner = inner
        self.times_ns: list[int] = []
        super().__init__(kind=inner.kind, rate_hz=inner.rate_hz, states=inner.states,
                         controls=inner.controls, internal_states=inner.internal_states)

    def initial_internal(self) -> np.ndarray:
        """The inner controller's."""
        return self.inner.initial_internal()

    def reset(self) -> None:
        """Resets the inner controller and clears the times."""
        self.inner.reset()
        self.times_ns = []
        super().reset()

    def step(self, t: float, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The inner step, timed."""
        start = time.perf_counter_ns()
        out = self.inner.step(t, x, z)
        self.times_ns.append(time.perf_counter_ns() - start)
        return out

    def attitude_command(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The inner controller's."""
        return self.inner.attitude_command(x, z)

    def stats(self) -> dict[str, Any]:
        """The inner controller's."""
        return self.inner.stats()

    def gain_table(self) -> GainTable:
        """The inner controller's."""
        return self.inner.gain_table()


def step_time_statistics(times_ns: np.ndarray, *, rate_hz: float, shot: np.ndarray
                         ) -> dict[str, float]:
    """Statistics of per-step times, one step per sample from :math:`t = 0`.

    Parameters
    ----------
    times_ns : numpy.ndarray
        Time of each step [ns].
    rate_hz : float
        Sample rate [Hz].
    shot : numpy.ndarray
        Whether each step had the shot in view, boolean like ``times_ns``.

    Returns
    -------
    dict
        ``median_us``, ``p99_us``, ``max_us``, ``mean_us`` [us]; ``shot_median_us`` over the
        steps with the shot in view [us] (NaN without any); ``max_at_s``, when the slowest
        step ran [s].
    """
    us = np.asarray(times_ns, dtype=float) / 1e3
    shot = np.asarray(shot, dtype=bool)
    t = np.arange(len(us)) / rate_hz
    return {"median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99)),
            "max_us": float(us.max()), "mean_us": float(us.mean()),
            "shot_median_us": float(np.median(us[shot])) if shot.any() else math.nan,
            "max_at_s": float(t[np.argmax(us)])}
