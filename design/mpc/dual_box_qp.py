"""Dense box-constrained QP by the dual active-set method of Goldfarb & Idnani in the active
space: the Cholesky factor of :math:`(H^{-1})_{\\mathcal A\\mathcal A}` over the held bounds
updated recursively.

.. math:: \\min_U \\tfrac12 U^T H U + q^T U \\quad \\text{s.t.}\\quad l \\le U \\le u,
          \\qquad H \\succ 0                                                    \\qquad (1)

**Working set.** The bounds held, :math:`\\mathcal A` (in the order they joined), each with
its side :math:`s_i = +1` (:math:`U_i = u_i`) or :math:`-1` (:math:`U_i = l_i`) and its value
:math:`b_i`. With :math:`U^\\star = -H^{-1} q` and :math:`G = (H^{-1})_{\\mathcal A\\mathcal A}`
the working set's point is, as :mod:`recoilctl.design.mpc.box_qp` writes the active-space
step,

.. math:: \\lambda_{\\mathcal A} = G^{-1} (U^\\star_{\\mathcal A} - b_{\\mathcal A}), \\qquad
          U = U^\\star - (H^{-1})_{:\\mathcal A} \\lambda_{\\mathcal A}               \\qquad (2)

(:math:`H U + q + \\lambda = 0`, :math:`\\lambda` zero off :math:`\\mathcal A`); the
multipliers of :math:`s_i U_i \\le s_i b_i` are :math:`\\mu_i = s_i \\lambda_i`.

**The dual method** (Goldfarb & Idnani, "A numerically stable dual method for solving
strictly convex quadratic programs", Math. Programming 27, 1983, 1-33; in the dual space as
DAQP keeps it, Arnström, Bemporad & Axehill, "A dual active-set solver for embedded quadratic
programming using recursive LDL' updates", IEEE Trans. Automat. Control 67(8), 2022) keeps
the point dual feasible, :math:`\\mu_{\\mathcal A} \\ge 0`, and works toward primal
feasibility. Each major iteration takes the most violated free bound :math:`p` (side
:math:`s_p`, violation :math:`v_p = s_p (U_p - b_p) > 0`) and raises its multiplier
:math:`\\lambda_p = s_p t` from zero; with :math:`\\mathcal A` held, (2) moves along

.. math:: w = R^{-1} (H^{-1})_{\\mathcal A p}, \\quad v = R^{-T} w, \\quad
          \\dot\\lambda_{\\mathcal A} = -s_p v, \\quad
          \\dot U = -s_p \\big((H^{-1})_{:p} - (H^{-1})_{:\\mathcal A} v\\big)          \\qquad (3)

(:math:`R R^T = G`), and the violation falls at the rate of the Schur complement
:math:`c = (H^{-1})_{pp} - w^T w > 0` (:math:`H^{-1} \\succ 0`: a bound is never linearly
dependent on the held ones, so the general method's pure dual step does not arise). The
full step :math:`t_f = v_p / c` puts :math:`U_p` on its bound and :math:`p` joins
:math:`\\mathcal A` with :math:`\\mu_p = t`; when the partial step :math:`t_d =
\\min_{\\dot\\mu_i < 0} \\mu_i / (-\\dot\\mu_i)` is shorter, the blocking multiplier reaches
zero first, that bound leaves :math:`\\mathcal A` and the step goes on toward :math:`p`. The
dual objective grows with every full step, so no working set repeats and the method ends,
at the minimiser, when no free variable violates its bounds by more than ``primal_tol``.

**The factor** :math:`R` is never recomputed, only updated:

* :math:`p` joins :math:`\\mathcal A`, last: the new row is :math:`[w^T, \\sqrt c]`, from
  the triangular solve (3) the step already made (:math:`O(n_{\\mathcal A}^2)`, plus the
  :math:`O(n\\, n_{\\mathcal A})` column of :math:`H^{-1}` for (3)). A pivot
  :math:`c \\le` :data:`PIVOT_TOL` :math:`(H^{-1})_{pp}` is a numerical breakdown (rounding
  has overtaken the factor): then, and only then, the factor is computed afresh from
  :math:`(H^{-1})_{\\mathcal A\\mathcal A}`, counted in ``refactorizations``;
* the bound at position :math:`j` leaves :math:`\\mathcal A`: row :math:`j` of :math:`R` is
  deleted and column :math:`j`, now below the diagonal's reach, is turned into the columns
  after it by plane rotations that keep :math:`R R^T` (Gill, Golub, Murray & Saunders,
  "Methods for modifying matrix factorizations", Math. Comp. 28, 1974, 505-535),
  :math:`O((n_{\\mathcal A} - j)^2)`.

**Starts.** Cold: :math:`\\mathcal A = \\emptyset`, :math:`U = U^\\star`. Warm (the previous
sample's held set moved one sample on): its bounds are appended to the factor in index
order (one whose pivot would be a breakdown, or whose value is infinite, is left out), the
point (2) formed and, while a held multiplier has the wrong sign, the most negative
:math:`\\mu_i` is dropped and (2) formed again, which gives the dual feasible start the
method needs.

**Cost.** A change costs :math:`O(n\\, n_{\\mathcal A})`, cheap where few bounds are held,
as in the MPC's QPs (the free-space form, the factor of :math:`H_{\\mathcal F\\mathcal F}`,
costs :math:`O(n_{\\mathcal F}^2)` a change for the same iterates);
``benchmarks/codegen_dual_qp.py`` times the C against the MPC's box QP and DAQP.

**End.** The point (2) is formed once more from the final factor (the incremental steps'
rounding removed). ``iterations`` counts the working-set changes (bounds added and dropped);
a solve that would need more than ``max_iter`` reports no minimiser.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.linalg import solve_triangular

PIVOT_TOL = 1e-14
"""Relative pivot :math:`c / (H^{-1})_{pp}` below which an appended row is a breakdown."""

PRIMAL_TOL = 1e-10
"""Default bound violation accepted at the end [units of :math:`U`]."""

Monitor = Callable[[np.ndarray, np.ndarray], None]
"""Called with the held bounds in factor order and the factor after every change."""


@dataclass(frozen=True)
class DualBoxQPResult:
    """Outcome of :func:`solve_dual_box_qp`.

    Parameters
    ----------
    u : numpy.ndarray or None
        The minimiser, None when the iteration cap was reached first (or the factor broke
        down beyond repair).
    iterations : int
        Working-set changes: bounds added and bounds dropped.
    upper, lower : numpy.ndarray
        Boolean masks of the bounds held at the end (the next warm start).
    multipliers : numpy.ndarray
        :math:`\\lambda_{\\mathcal A}` of (2) on the held bounds (:math:`\\ge 0` at an
        upper, :math:`\\le 0` at a lower bound), zero elsewhere; of the last point when
        capped.
    refactorizations : int
        Fresh factorisations after a breakdown.
    """

    u: np.ndarray | None
    iterations: int
    upper: np.ndarray
    lower: np.ndarray
    multipliers: np.ndarray
    refactorizations: int


def unpacked(hinv: np.ndarray) -> np.ndarray:
    """:math:`H^{-1}` as a square matrix, from itself or from its lower triangle packed by
    rows (the dense layout of :mod:`recoilctl.design.mpc.mpc_c`)."""
    hinv = np.asarray(hinv, dtype=float)
    if hinv.ndim == 2:
        return hinv
    n = int(round((math.sqrt(8 * len(hinv) + 1) - 1) / 2))
    if n * (n + 1) // 2 != len(hinv):
        raise ValueError(f"hinv: {len(hinv)} entries are no packed triangle")
    full = np.zeros((n, n))
    full[np.tril_indices(n)] = hinv
    return full + np.tril(full, -1).T


class _Factor:
    """The lower Cholesky factor :math:`R` of :math:`(H^{-1})_{\\mathcal A\\mathcal A}`, the
    held bounds in :attr:`order`, under the two updates of the module docstring."""

    def __init__(self, hinv: np.ndarray):
        self.hinv = hinv
        self.order = np.zeros(0, dtype=int)
        self.low = np.zeros((0, 0))
        self.refactorizations = 0

    def column(self, var: int) -> tuple[np.ndarray, float]:
        """:math:`w = R^{-1} (H^{-1})_{\\mathcal A, var}` and the Schur complement
        :math:`c`, Eq. (3)."""
        w = solve_triangular(self.low, self.hinv[self.order, var], lower=True,
                             check_finite=False)
        return w, float(self.hinv[var, var] - w @ w)

    def append(self, var: int, w: np.ndarray, c: float, *, refactor: bool) -> bool:
        """Bound ``var`` joins, last (``w``, ``c`` from :meth:`column`); at a breakdown the
        factor is computed afresh when ``refactor``. False when it is not appended."""
        m = len(self.order)
        if c > PIVOT_TOL * self.hinv[var, var]:
            low = np.zeros((m + 1, m + 1))
            low[:m, :m] = self.low
            low[m, :m] = w
            low[m, m] = math.sqrt(c)
            self.low, self.order = low, np.append(self.order, var)
            return True
        if not refactor:
            return False
        self.refactorizations += 1
        order = np.append(self.order, var)
        try:
            self.low = np.linalg.cholesky(self.hinv[np.ix_(order, order)])
        except np.linalg.LinAlgError:
            return False
        self.order = order
        return True

    def delete(self, j: int) -> None:
        """The bound at position ``j`` leaves: row ``j`` deleted, column ``j`` rotated into
        the columns after it."""
        low = np.delete(self.low, j, axis=0)
        x = low[:, j].copy()
        low = np.delete(low, j, axis=1)
        for k in range(j, len(low)):
            d = low[k, k]
            r = math.sqrt(d * d + x[k] * x[k])
            c, s = d / r, x[k] / r
            col = low[k:, k].copy()
            low[k:, k] = c * col + s * x[k:]
            x[k:] = c * x[k:] - s * col
        self.low, self.order = low, np.delete(self.order, j)

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        """:math:`G^{-1} r`, ``rhs`` in factor order."""
        y = solve_triangular(self.low, rhs, lower=True, check_finite=False)
        return solve_triangular(self.low, y, lower=True, trans="T", check_finite=False)


def _point(hinv: np.ndarray, ustar: np.ndarray, bound: np.ndarray, factor: _Factor
           ) -> tuple[np.ndarray, np.ndarray]:
    """The working set's point and :math:`\\lambda_{\\mathcal A}` (factor order), Eq. (2)."""
    a = factor.order
    lam = factor.solve(ustar[a] - bound[a])
    u = ustar - hinv[:, a] @ lam
    u[a] = bound[a]
    return u, lam


def solve_dual_box_qp(hinv: np.ndarray, ustar: np.ndarray, lb: np.ndarray, ub: np.ndarray,
                      *, upper: np.ndarray | None = None, lower: np.ndarray | None = None,
                      max_iter: int = 100, primal_tol: float = PRIMAL_TOL,
                      monitor: Monitor | None = None) -> DualBoxQPResult:
    """Solve the box QP (1) by the dual active-set method (module docstring).

    Parameters
    ----------
    hinv : numpy.ndarray
        :math:`H^{-1}`, symmetric positive definite: ``(n, n)``, or its lower triangle
        packed by rows, ``(n (n + 1) / 2,)``.
    ustar : numpy.ndarray
        The unconstrained minimiser :math:`U^\\star = -H^{-1} q`, ``(n,)``.
    lb, ub : numpy.ndarray
        Bounds, ``(n,)`` (:math:`l \\le u`; infinite bounds allowed).
    upper, lower : numpy.ndarray, optional
        Boolean masks (disjoint) of a warm-start working set; none: the cold start.
    max_iter : int
        Cap on the working-set changes.
    primal_tol : float
        Bound violation accepted at the end [units of :math:`U`].
    monitor : callable, optional
        ``monitor(order, factor)`` after the start and after every factor change (the tests
        hold the factor against a fresh one).
    """
    hinv = unpacked(hinv)
    ustar, lb, ub = (np.asarray(v, dtype=float) for v in (ustar, lb, ub))
    n = len(ustar)
    factor = _Factor(hinv)
    side = np.zeros(n, dtype=int)
    if upper is not None and lower is not None:
        side = np.where(upper & np.isfinite(ub), 1,
                        np.where(lower & np.isfinite(lb), -1, 0))
    bound = np.where(side > 0, ub, np.where(side < 0, lb, 0.0))
    for var in np.flatnonzero(side):
        if not factor.append(int(var), *factor.column(int(var)), refactor=False):
            side[var] = 0
    iterations = 0

    def watch() -> None:
        if monitor is not None:
            monitor(factor.order.copy(), factor.low.copy())

    def result(u: np.ndarray | None, lam: np.ndarray) -> DualBoxQPResult:
        signed = np.zeros(n)
        signed[factor.order] = lam
        return DualBoxQPResult(u, iterations, side > 0, side < 0, signed,
                               factor.refactorizations)

    def drop(j: int) -> None:
        side[factor.order[j]] = 0
        factor.delete(j)
        watch()

    watch()
    u, lam = _point(hinv, ustar, bound, factor)
    while len(lam) and (side[factor.order] * lam).min() < 0:
        if iterations == max_iter:
            return result(None, lam)
        iterations += 1
        drop(int(np.argmin(side[factor.order] * lam)))
        u, lam = _point(hinv, ustar, bound, factor)
    while True:
        over = np.where(side == 0, np.maximum(u - ub, lb - u), -np.inf)
        p = int(np.argmax(over))
        if not over[p] > primal_tol:
            u, lam = _point(hinv, ustar, bound, factor)
            return result(u, lam)
        s_p = 1 if u[p] > ub[p] else -1
        b_p = ub[p] if s_p > 0 else lb[p]
        t_p = 0.0
        while True:
            held = factor.order
            w, c = factor.column(p)
            v = solve_triangular(factor.low, w, lower=True, trans="T", check_finite=False)
            du = -s_p * (hinv[:, p] - hinv[:, held] @ v)
            dlam = -s_p * v
            mu, dmu = side[held] * lam, side[held] * dlam
            falling = dmu < 0
            ratios = np.full(len(held), np.inf)
            ratios[falling] = np.maximum(mu[falling], 0.0) / -dmu[falling]
            k = int(np.argmin(ratios)) if len(held) else -1
            t = s_p * (u[p] - b_p) / c
            if iterations == max_iter:
                return result(None, lam)
            iterations += 1
            partial = k >= 0 and ratios[k] < t
            if partial:
                t = ratios[k]
            free = side == 0
            u[free] += t * du[free]
            lam = lam + t * dlam
            t_p += t
            if partial:
                lam = np.delete(lam, k)
                drop(k)
                continue
            u[p], side[p], bound[p] = b_p, s_p, b_p
            if not factor.append(p, w, c, refactor=True):
                side[p] = 0
                return result(None, lam)
            lam = np.append(lam, s_p * t_p)
            watch()
            break
