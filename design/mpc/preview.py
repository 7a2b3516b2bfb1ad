"""A known recoil pulse as the discrete disturbance it is over each controller sample.

A pulse lasts well under a sample, so it is no sample-long force: the state it adds over the
sample :math:`[t_k, t_k + T]` it falls in is the exact forced response of the linear model,

.. math::
    w_k = \\int_{t_k}^{t_k + T} e^{A (t_k + T - s)}\\, E\\, b\\; R(s - t_f)\\, ds ,

integrated by adaptive Gauss–Kronrod quadrature (``scipy.integrate.quad_vec``) of the
matrix-exponential integrand, split at the pulse's breakpoints where :math:`R` is not smooth,
so each piece converges to round-off. A trigger delay uniform on :math:`[0, J]` is planned for
through the mean force

.. math::
    \\bar R(t) = \\frac{1}{J} \\int_0^J R(t - \\delta)\\, d\\delta
              = \\frac{C(t) - C(t - J)}{J}, \\qquad C(t) = \\int_0^t R\\, ds ,

exact from the pulse's own antiderivative (:meth:`Pulse.impulse_between`). For a quadratic
cost the mean disturbance is the right one to plan an open-loop sequence against: the cost's
expectation is its value at the mean plus a term the controls do not change.
"""

from __future__ import annotations

from typing import Callable

import numpy as np
from scipy.integrate import quad_vec
from scipy.linalg import expm

from recoilctl.ocp.recoil.pulse import Pulse

_EPSREL = 1e-12


def mean_force(pulse: Pulse, jitter: float = 0.0) -> tuple[Callable[[float], float],
                                                            np.ndarray]:
    """Force :math:`\\bar R(t)` [N] of ``pulse`` averaged over a delay uniform on [0, jitter].

    Parameters
    ----------
    pulse : Pulse
        The recoil pulse, starting at ``t = 0``.
    jitter : float
        Upper bound :math:`J` of the trigger delay [s], >= 0; 0 gives the pulse itself.

    Returns
    -------
    force : callable
        :math:`\\bar R(t)` [N] for a scalar time [s] after the commanded trigger.
    breakpoints : numpy.ndarray
        Times [s] where :math:`\\bar R` is not smooth, sorted; its support is their span.
    """
    if not jitter >= 0:
        raise ValueError(f"jitter must be >= 0 s (got {jitter!r})")
    knots = np.asarray(pulse.breakpoints(), dtype=float)
    if jitter == 0:
        return (lambda t: float(pulse.force(t))), knots
    return ((lambda t: float(pulse.impulse_between(t - jitter, t)) / jitter),
            np.unique(np.concatenate([knots, knots + jitter])))


def forced_response(a: np.ndarray, e: np.ndarray, force: Callable[[float], float], *,
                    start: float, end: float, breakpoints: np.ndarray) -> np.ndarray:
    """State a scalar force adds to :math:`\\dot x = A x + e R(t)` from ``start`` to ``end``.

    .. math:: \\int_{start}^{end} e^{A (end - s)}\\, e\\, R(s)\\, ds

    Parameters
    ----------
    a : numpy.ndarray
        Continuous-time state matrix :math:`A` [1/s].
    e : numpy.ndarray
        State derivative per unit force, :math:`E b` [state units / (N s)].
    force : callable
        :math:`R(s)` [N], zero outside the span of ``breakpoints``.
    start, end : float
        Integration window [s], ``start <= end``.
    breakpoints : numpy.ndarray
        Times [s] where ``force`` is not smooth; its support is their span.
    """
    lo, hi = max(start, float(breakpoints[0])), min(end, float(breakpoints[-1]))
    if hi <= lo:
        return np.zeros(a.shape[0])
    inner = [float(p) for p in breakpoints if lo < p < hi]
    value, _ = quad_vec(lambda s: expm(a * (end - s)) @ e * force(s), lo, hi,
                        epsabs=0.0, epsrel=_EPSREL, norm="max", points=inner or None)
    return np.asarray(value, dtype=float)


def interval_disturbances(a: np.ndarray, e: np.ndarray, pulse: Pulse, *, dt: float,
                          delay: float = 0.0, jitter: float = 0.0
                          ) -> tuple[int, np.ndarray]:
    """:math:`w_k` of every sample interval the (mean) pulse touches.

    Time is counted from the start of the sample interval the commanded trigger falls in.

    Parameters
    ----------
    a, e : numpy.ndarray
        As :func:`forced_response`.
    pulse : Pulse
        Recoil pulse.
    dt : float
        Sample period :math:`T` [s].
    delay : float
        Commanded trigger time after the start of its interval [s], in ``[0, dt)``.
    jitter : float
        Upper bound of the uniform trigger delay [s] (:func:`mean_force`).

    Returns
    -------
    first : int
        Index of the first interval touched, relative to the commanded one (0).
    w : numpy.ndarray
        ``(n, nx)``: :math:`w_k` of intervals ``first .. first + n - 1``.
    """
    force, knots = mean_force(pulse, jitter)
    knots = knots + delay
    first = int(np.floor(knots[0] / dt))
    last = int(np.ceil(knots[-1] / dt - 1e-12))
    rows = [forced_response(a, e, lambda s: force(s - delay), start=k * dt, end=(k + 1) * dt,
                            breakpoints=knots) for k in range(first, max(last, first + 1))]
    return first, np.array(rows)
