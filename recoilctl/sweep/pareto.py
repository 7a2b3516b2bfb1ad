"""The Pareto front of a table: the rows no other row beats in every objective.

Row :math:`a` dominates row :math:`b` when it is no worse in every objective and better in
one, every objective minimised:

.. math:: a \\prec b \\iff \\forall k\\; a_k \\le b_k \\;\\wedge\\; \\exists k\\; a_k < b_k

A missing value (an unrecovered shot has no recovery time) counts as the worst, ``+inf``; rows
with equal objectives do not dominate each other and are all on the front.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np


def pareto_front(objectives: Sequence[Sequence[float | None]]) -> list[int]:
    """Indices of the non-dominated rows of ``objectives``, in row order.

    Parameters
    ----------
    objectives : sequence of sequences of float or None
        One row per candidate, one column per objective (minimised); None is the worst.

    Returns
    -------
    list of int
        The rows on the front.

    Raises
    ------
    ValueError
        For rows of different lengths, or a NaN.
    """
    rows = [[np.inf if v is None else float(v) for v in row] for row in objectives]
    if not rows:
        return []
    if len({len(row) for row in rows}) > 1:
        raise ValueError("every row needs one value per objective")
    table = np.array(rows, dtype=float)
    if np.isnan(table).any():
        raise ValueError("an objective is NaN (give None for a missing value)")
    front = []
    for i, row in enumerate(table):
        dominated = np.all(table <= row, axis=1) & np.any(table < row, axis=1)
        if not dominated.any():
            front.append(i)
    return front
