"""Closed-loop stability check: an unstable gain set is an error, not a huge metric."""

from __future__ import annotations

import numpy as np

from recoilctl.linearize.linear_model import LinearModel

MARGINAL_TOL = 1e-9


class UnstableError(ValueError):
    """The closed loop has a pole in the open right half-plane."""


def require_stable(lin: LinearModel, *, tol: float = MARGINAL_TOL) -> None:
    """Raise :class:`UnstableError` if a closed-loop pole has real part above ``tol`` [1/s].

    Poles on the imaginary axis (e.g. the line of equilibria of a PID on theta with only a
    proportional x term) pass: they do not grow.
    """
    poles = lin.poles()
    bad = poles[poles.real > tol * max(1.0, float(np.max(np.abs(poles), initial=0.0)))]
    if bad.size:
        shown = ", ".join(f"{p.real:.3g}{p.imag:+.3g}j" for p in bad[:3])
        gains = lin.controller["gains"] if lin.controller else {}
        named = ", ".join(f"{k}={v:g}" for k, v in gains.items() if v)
        raise UnstableError(f"controller.gains: the closed loop is unstable at trim (poles "
                            f"{shown} 1/s) with {named}")
