"""Statistics over sampled worlds: one definition of a quantile, a mean and a probability for
campaigns, sweeps, the robustness check and the report.

Every statistic is over the samples *drawn*. A sample without a value -- one that could not be
flown, or was flown without this figure (it never recovered, no shot exited) -- counts as
worse than any value:

* a quantile is numpy's default (linear interpolation between the two nearest order
  statistics) over every sample drawn, a sample without a value ranked above every value; a
  quantile whose interpolation reaches such a sample is None (missing), and so is ``max``
  when any sample has no value;
* ``mean`` and ``std`` (the population standard deviation) are over the ``n`` samples that
  have a value;
* a probability is the fraction of the samples drawn for which the event holds; a sample that
  could not be flown is a miss.

With :math:`n` samples sorted, :math:`v_0 \\le \\dots \\le v_{n-1}`, the :math:`q` quantile
is, with :math:`h = q (n - 1)`,

.. math:: Q(q) = v_{\\lfloor h \\rfloor}
          + (h - \\lfloor h \\rfloor)(v_{\\lfloor h \\rfloor + 1} - v_{\\lfloor h \\rfloor})
"""

from __future__ import annotations

import math
from typing import Any, Iterable, Sequence

import numpy as np

QUANTILES = {"p05": 5.0, "p50": 50.0, "p95": 95.0}
"""The quantiles a summary reports, by key, as percentages [%]."""


def quantile(values: Sequence[float | None], percent: float) -> float | None:
    """The ``percent`` quantile of ``values`` (module docstring; None: a sample without one).

    Parameters
    ----------
    values : sequence of float or None
        One entry per sample drawn.
    percent : float
        The level, 0 to 100 [%].
    """
    present = [float(v) for v in values if v is not None]
    if not present:
        return None
    h = percent / 100 * (len(values) - 1)
    reached = math.floor(h) if h == math.floor(h) else math.floor(h) + 1
    if reached >= len(present):
        return None
    # The samples without a value sort last and take no part in the interpolation, so any
    # stand-in of at least the largest value gives numpy's own result to the last bit.
    padded = present + [max(present)] * (len(values) - len(present))
    return float(np.percentile(padded, percent))


def statistics(values: Sequence[float | None]) -> dict[str, Any] | None:
    """``mean, std, p05, p50, p95, max`` and ``n`` of ``values`` (module docstring); None when
    no sample has a value.

    Parameters
    ----------
    values : sequence of float or None
        One entry per sample drawn.
    """
    present = np.array([v for v in values if v is not None], dtype=float)
    if not present.size:
        return None
    return {"mean": float(present.mean()), "std": float(present.std()),
            **{key: quantile(values, q) for key, q in QUANTILES.items()},
            "max": float(present.max()) if present.size == len(values) else None,
            "n": int(present.size)}


def probability(events: Iterable[bool | None]) -> float | None:
    """The fraction of samples for which the event holds (None: not flown, a miss); None for
    no samples."""
    flags = [e is not None and bool(e) for e in events]
    return sum(flags) / len(flags) if flags else None
