"""Pole placement about trim, returned as the same sampled state feedback as the LQR.

Poles are given in the s-plane [1/s]. The default discrete design maps them to
:math:`z = e^{p / f_s}` and places those for the zero-order-hold model at ``rate_hz``, so the
sampled loop has exactly the requested continuous-equivalent poles; ``discrete=False`` places
them for :math:`(A, B)` and samples the resulting continuous law.

Placement with several inputs is not unique; ``control.place`` (``scipy.signal.place_poles``,
Kautsky–Nichols–Van Dooren / Tits–Yang) picks the gain that makes the closed-loop eigenvector
matrix :math:`V` best conditioned. :math:`\\kappa(V)` bounds how far the poles move under a
perturbation of the loop (Bauer–Fike), so it is reported with :math:`\\|K\\|_2` as the gain's
sensitivity.
"""

from __future__ import annotations

import math
from typing import Sequence

import control
import numpy as np
from scipy.optimize import linear_sum_assignment

from recoilctl.design.controller import ControllerError
from recoilctl.design.lqr import (StateFeedback, describe_modes, open_loop, poles_data,
                                  state_feedback, uncontrollable_modes)
from recoilctl.linearize.discretize import discretize
from recoilctl.linearize.linear_model import LinearModel
from recoilctl.ocp.model import PlantModel
from recoilctl.ocp.signals import names
from recoilctl.ocp.trim import OperatingPoint

CONJUGATE_TOL = 1e-9


def _requested(poles: Sequence[complex], n: int) -> np.ndarray:
    try:
        p = np.asarray(poles, dtype=complex).ravel()
    except (TypeError, ValueError):
        raise ControllerError(f"poles must be numbers [1/s] (got {poles!r})") from None
    if p.size != n:
        raise ControllerError(f"poles: the plant has {n} states, so {n} poles are needed "
                              f"(got {p.size})")
    if not np.all(np.isfinite(p)):
        raise ControllerError("poles must be finite")
    scale = max(1.0, float(np.abs(p).max()))
    if not np.allclose(np.sort_complex(p), np.sort_complex(p.conj()), rtol=0,
                       atol=CONJUGATE_TOL * scale):
        raise ControllerError("poles: complex poles must come in conjugate pairs (a real gain "
                              f"cannot place {p[np.abs(p.imag) > 0].tolist()})")
    return p


def _pole_error(achieved: np.ndarray, target: np.ndarray) -> float:
    """Largest relative distance of an achieved pole from its target, matched one to one."""
    distance = np.abs(achieved[:, None] - target[None, :])
    rows, cols = linear_sum_assignment(distance)
    return float(np.max(distance[rows, cols] / np.maximum(np.abs(target[cols]), 1e-300)))


def place(model: PlantModel, op: OperatingPoint, *, poles: Sequence[complex], rate_hz: float,
          discrete: bool = True, lin: LinearModel | None = None,
          saturate: bool = False) -> StateFeedback:
    """State feedback :math:`u = u^* - K (x - x^*)` with closed-loop poles ``poles``.

    .. math::
        \\operatorname{eig}(A_d - B_d K) = \\{e^{p_i / f_s}\\}\\quad\\text{(discrete)},\\qquad
        \\operatorname{eig}(A - B K) = \\{p_i\\}\\quad\\text{(continuous)}

    Parameters
    ----------
    model : PlantModel
        Nonlinear plant.
    op : OperatingPoint
        Trim point of ``model``.
    poles : sequence of complex
        One s-plane pole [1/s] per state (actuator states included); complex poles in
        conjugate pairs, each repeated at most as many times as there are inputs.
    rate_hz : float
        Controller sample rate [Hz], > 0.
    discrete : bool
        Place :math:`e^{p/f_s}` for the zero-order-hold model (default), else ``p`` for
        :math:`(A, B)`.
    lin : LinearModel, optional
        Open-loop linearisation at ``op``, if already computed.
    saturate : bool
        Clip commands to the plant's actuator bounds.

    Returns
    -------
    StateFeedback
        Kind ``"place"``; ``extra`` holds the requested ``poles`` (s-plane), the
        ``target_poles`` and achieved ``closed_loop_poles`` (z-plane when ``discrete``),
        ``pole_error`` (largest relative distance between the two), ``eigenvector_condition``
        :math:`\\kappa_2(V)` and ``gain_norm`` :math:`\\|K\\|_2`.

    Raises
    ------
    ControllerError
        For a wrong number of poles, unpaired complex poles, a pole repeated more often than
        there are inputs, an uncontrollable :math:`(A, B)` pair or a non-positive rate.
    """
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ControllerError(f"rate_hz must be a positive number (got {rate_hz!r})")
    lin = open_loop(model, op, lin)
    requested = _requested(poles, model.nx)
    if discrete:
        disc = discretize(lin, 1.0 / rate_hz)
        a, b, target = disc.Ad, disc.Bd, np.exp(requested / rate_hz)
    else:
        a, b, target = lin.A, lin.B, requested
    stuck = uncontrollable_modes(a, b, discrete=discrete, all_modes=True)
    if stuck:
        raise ControllerError(f"place: (A, B) is not controllable, the inputs "
                              f"{', '.join(names(lin.inputs))} cannot move the mode(s) "
                              f"{describe_modes(stuck, lin.states, discrete)}")
    try:
        k = np.asarray(control.place(a, b, target))
    except ValueError as err:
        raise ControllerError(f"place: cannot place {requested.tolist()} ({err})") from None
    achieved, vectors = np.linalg.eig(a - b @ k)
    extra = {"discrete": discrete, "saturate": saturate, "poles": poles_data(requested),
             "target_poles": poles_data(target), "closed_loop_poles": poles_data(achieved),
             "pole_error": _pole_error(achieved, target),
             "eigenvector_condition": float(np.linalg.cond(vectors)),
             "gain_norm": float(np.linalg.norm(k, 2))}
    return state_feedback(model, op, lin, kind="place", gain=k, integral=(), rate_hz=rate_hz,
                          saturate=saturate, extra=extra)
