"""Dense box-constrained QP by the primal-dual active-set method, warm-started.

.. math:: \\min_U \\tfrac12 U^T H U + q^T U \\quad \\text{s.t.}\\quad l \\le U \\le u,
          \\qquad H \\succ 0

The KKT conditions are :math:`H U + q + \\lambda = 0` with :math:`\\lambda_i \\ge 0` where
:math:`U_i = u_i`, :math:`\\lambda_i \\le 0` where :math:`U_i = l_i` and :math:`\\lambda_i = 0`
in between. Each iteration fixes the guessed active bounds, solves the equality-constrained
problem exactly and re-guesses the active sets from

.. math:: \\mathcal U = \\{i: \\lambda_i + c\\,(U_i - u_i) > 0\\},\\quad
          \\mathcal L = \\{i: \\lambda_i + c\\,(U_i - l_i) < 0\\}

(Hintermüller, Ito & Kunisch, SIAM J. Optim. 13(3), 2002: a semismooth Newton method); it
stops, at an exact KKT point, when the guess repeats. From the previous sample's active set
an MPC step needs one or two iterations. The method can cycle on a general :math:`H`; after
``max_iter`` iterations the primal active-set method (Nocedal & Wright, *Numerical
Optimization*, Alg. 16.3), which cannot, takes over from the projection of the last iterate:
it moves along the free-variable Newton step until a bound blocks it (then held), and at
the minimiser with the held bounds frees the one whose multiplier has the wrong sign the
most, or stops. Its total iterations are capped too (``4 n``); a capped solve reports no
minimiser.

The equality-constrained step is solved in whichever space is smaller: over the free
variables with :math:`H_{FF}`, or over the active ones with the precomputed
:math:`H^{-1}` (:math:`\\lambda_A = (H^{-1})_{AA}^{-1}(U^\\star_A - b_A)`,
:math:`U = U^\\star - (H^{-1})_{:A} \\lambda_A`, :math:`U^\\star = -H^{-1} q`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve

_C = 1.0


@dataclass(frozen=True)
class BoxQPResult:
    """Outcome of :func:`solve_box_qp`.

    Parameters
    ----------
    u : numpy.ndarray or None
        The minimiser, None if the iteration cap was reached first.
    iterations : int
        Equality-constrained solves done.
    upper, lower : numpy.ndarray
        Boolean masks of the bounds active at the end (the next warm start).
    """

    u: np.ndarray | None
    iterations: int
    upper: np.ndarray
    lower: np.ndarray


def solve_box_qp(hess: np.ndarray, hess_inv: np.ndarray, q: np.ndarray, lb: np.ndarray,
                 ub: np.ndarray, *, upper: np.ndarray, lower: np.ndarray,
                 max_iter: int = 25) -> BoxQPResult:
    """Solve the box QP (module docstring) from the active-set guess ``upper``, ``lower``.

    Parameters
    ----------
    hess, hess_inv : numpy.ndarray
        :math:`H` (symmetric positive definite) and :math:`H^{-1}`.
    q, lb, ub : numpy.ndarray
        Linear term and bounds.
    upper, lower : numpy.ndarray
        Boolean masks: bounds guessed active (disjoint).
    max_iter : int
        Cap on the iterations.
    """
    u_star = -hess_inv @ q
    u = u_star
    for it in range(1, max_iter + 1):
        active = upper | lower
        u = u_star.copy()
        lam = np.zeros_like(q)
        if active.any():
            bound = np.where(upper, ub, lb)[active]
            free = ~active
            n_active = int(active.sum())
            if n_active <= len(q) - n_active:
                mu = solve(hess_inv[np.ix_(active, active)], u_star[active] - bound,
                           assume_a="pos", check_finite=False)
                u = u_star - hess_inv[:, active] @ mu
            elif free.any():
                u[free] = solve(hess[np.ix_(free, free)],
                                -q[free] - hess[np.ix_(free, active)] @ bound,
                                assume_a="pos", check_finite=False)
            u[active] = bound
            lam[active] = -(hess[active] @ u + q[active])
        new_upper = lam + _C * (u - ub) > 0
        new_lower = lam + _C * (u - lb) < 0
        if np.array_equal(new_upper, upper) and np.array_equal(new_lower, lower):
            return BoxQPResult(u, it, upper, lower)
        upper, lower = new_upper, new_lower
    return _primal(hess, q, lb, ub, np.clip(u, lb, ub), done=max_iter,
                   max_iter=max_iter + 4 * len(q))


def _free_step(hess: np.ndarray, grad: np.ndarray, free: np.ndarray) -> np.ndarray:
    step = np.zeros_like(grad)
    if free.any():
        step[free] = solve(hess[np.ix_(free, free)], -grad[free], assume_a="pos",
                           check_finite=False)
    return step


def _primal(hess: np.ndarray, q: np.ndarray, lb: np.ndarray, ub: np.ndarray, u: np.ndarray,
            *, done: int, max_iter: int) -> BoxQPResult:
    """Primal active-set iterations from the feasible point ``u`` (module docstring)."""
    upper, lower = u >= ub, u <= lb
    for it in range(done + 1, max_iter + 1):
        step = _free_step(hess, hess @ u + q, ~(upper | lower))
        room = np.where(step > 0, (ub - u) / np.where(step > 0, step, 1.0),
                        np.where(step < 0, (lb - u) / np.where(step < 0, step, 1.0), np.inf))
        block = int(np.argmin(room))
        if room[block] < 1.0:  # a bound blocks the step: it is held from now on
            u = np.clip(u + room[block] * step, lb, ub)
            upper[block], lower[block] = step[block] > 0, step[block] < 0
            continue
        # The minimiser with these bounds held; multipliers -grad: >= 0 at an upper bound,
        # <= 0 at a lower one.
        u = u + step
        grad = hess @ u + q
        wrong = np.where(upper, grad, 0.0) - np.where(lower, grad, 0.0)
        if not np.any(wrong > 0):
            return BoxQPResult(u, it, upper, lower)
        worst = int(np.argmax(wrong))
        upper[worst] = lower[worst] = False
    return BoxQPResult(None, max_iter, upper, lower)
