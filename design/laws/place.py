"""Pole placement about trim, returned as the same sampled state feedback as the LQR.

Poles are given in the s-plane [1/s]. The default discrete design maps them to
:math:`z = e^{p / f_s}` and places those for the zero-order-hold model at ``rate_hz``, so the
sampled loop has exactly the requested continuous-equivalent poles; ``discrete=False`` places
them for :math:`(A, B)` and samples the resulting continuous law.

Placement with several inputs is not unique; ``control.place`` (``scipy.signal.place_poles``,
Tits–Yang, a refinement of Kautsky–Nichols–Van Dooren) picks the gain that makes the
closed-loop eigenvector matrix :math:`V` best conditioned. :math:`\\kappa(V)` bounds how far the
poles move under a perturbation of the loop (Bauer–Fike), so it is reported with
:math:`\\|K\\|_2` as the gain's sensitivity. That conditioning iteration may stop at its
iteration limit (scipy then warns) although the poles are placed; ``place`` keeps the library's
warnings from the console and reports them as notes in the gain table instead.
"""

from __future__ import annotations

import math
import warnings
from typing import Any, Sequence

import control
import numpy as np
from scipy.optimize import linear_sum_assignment

from recoilctl.design.controller import ControllerError
from recoilctl.design.laws.lqr import (StateFeedback, describe_modes, open_loop, poles_data,
                                       state_feedback, uncontrollable_modes)
from recoilctl.linearize.discretize import discretize
from recoilctl.linearize.linear_model import LinearModel
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.signals import names
from recoilctl.ocp.plants.trim import OperatingPoint

CONJUGATE_TOL = 1e-9
PLACED_TOL = 1e-6
"""Largest relative pole error of a well-conditioned placement; beyond the tolerance of
:func:`placed_tolerance` the design is refused."""
EIGENVALUE_ACCURACY = 1e-13
"""Relative accuracy of a computed eigenvalue per unit of eigenvector condition number (a few
hundred machine epsilons): by Bauer-Fike, the poles of a loop with eigenvector matrix V are
computable only to about this times kappa_2(V)."""
UNCONVERGED = "Convergence was not reached"
"""Start of ``scipy.signal.place_poles``'s warning that the conditioning iteration stopped."""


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


def _gain(a: np.ndarray, b: np.ndarray, target: np.ndarray
          ) -> tuple[np.ndarray, list[warnings.WarningMessage]]:
    """``control.place``'s gain and the warnings it raised, kept from the console."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        k = np.asarray(control.place(a, b, target))
    return k, caught


def _notes(caught: list[warnings.WarningMessage], pole_error: float, condition: float
           ) -> dict[str, Any]:
    """``robustness_converged`` and one ``notes`` line per warning of ``control.place``."""
    converged, notes = True, []
    for w in caught:
        message = " ".join(str(w.message).split())
        if message.startswith(UNCONVERGED):
            converged = False
            notes.append(f"placement achieved (largest relative pole error {pole_error:.2g}); "
                         f"the robustness iteration (Tits-Yang, scipy.signal.place_poles) did "
                         f"not converge, kappa_2(V) = {condition:.2g}")
        else:
            notes.append(f"control.place warned ({w.category.__name__}): {message}")
    return {"robustness_converged": converged, "notes": notes}


def placed_tolerance(condition: float) -> float:
    """Largest relative pole error still counted as placed, for eigenvector condition number
    ``condition``: :data:`PLACED_TOL`, or what the eigenvalues can be computed to."""
    return max(PLACED_TOL, EIGENVALUE_ACCURACY * condition)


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
        :math:`\\kappa_2(V)`, ``gain_norm`` :math:`\\|K\\|_2`, ``robustness_converged``
        (whether the conditioning iteration reached its tolerance) and ``notes`` (one line
        per warning of ``control.place``, which does not reach the console).

    Raises
    ------
    ControllerError
        For a wrong number of poles, unpaired complex poles, a pole repeated more often than
        there are inputs, an uncontrollable :math:`(A, B)` pair, a placement that misses the
        poles by more than :func:`placed_tolerance` (relative), or a non-positive rate.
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
        k, caught = _gain(a, b, target)
    except ValueError as err:
        raise ControllerError(f"place: cannot place {requested.tolist()} ({err})") from None
    achieved, vectors = np.linalg.eig(a - b @ k)
    pole_error = _pole_error(achieved, target)
    condition = float(np.linalg.cond(vectors))
    if pole_error > placed_tolerance(condition):
        raise ControllerError(f"place: the closed loop misses the requested poles (largest "
                              f"relative error {pole_error:.2g}, kappa_2(V) = {condition:.2g}); "
                              "they are too close together or too far from the plant's for "
                              "these inputs")
    extra = {"discrete": discrete, "saturate": saturate, "poles": poles_data(requested),
             "target_poles": poles_data(target), "closed_loop_poles": poles_data(achieved),
             "pole_error": pole_error, "eigenvector_condition": condition,
             "gain_norm": float(np.linalg.norm(k, 2)),
             **_notes(caught, pole_error, condition)}
    return state_feedback(model, op, lin, kind="place", gain=k, integral=(), rate_hz=rate_hz,
                          saturate=saturate, extra=extra)
