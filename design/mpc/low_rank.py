"""The MPC's phase QPs as low-rank updates of the no-shot QP (Woodbury).

A shot in view adds to the condensed no-shot Hessian :math:`H_0` of
:mod:`recoilctl.design.mpc.qp` only rank-one terms: the aim weight on the pointing of a few samples
(one term per sample and pointing direction, from the eigenvectors of the added state weight)
and the exit rows. Each term :math:`t` has a row :math:`g_t` over the scaled inputs
:math:`U` (its value's map from :math:`U`), a free response :math:`e_t` (its map from
:math:`s = (x_0, \\tilde u_{-1})`) and a weight :math:`P_t` in the Hessian's units, so that
phase :math:`p` with terms :math:`T_p` (:math:`r_p` of them, stacked as :math:`G_p`, :math:`E_p`,
:math:`P_p`) has

.. math::
    H_p = H_0 + G_p^T P_p G_p,\\qquad
    H_p^{-1} = H_0^{-1} - V_p S_p^{-1} V_p^T,\\qquad
    M_p = M_0 - V_p S_p^{-1} F_p

with :math:`V_p = H_0^{-1} G_p^T`, :math:`S_p = P_p^{-1} + G_p H_0^{-1} G_p^T` (the Woodbury
identity) and :math:`F_p = G_p M_0 + E_p`; :math:`U^\\star = M_p s + m_p` is the phase's
unconstrained minimiser. The terms are shared across phases — a shot's aim term at sample
:math:`k` is the same row whichever phase puts it there — so one bank of rows, columns
:math:`V = H_0^{-1} G^T`, Gram matrix :math:`Z = G H_0^{-1} G^T` and :math:`F` serves every
phase, and a phase is its term indices, weights and offset :math:`m_p`.

Beside its compactness the form is the accurate one: :math:`H_0` is well conditioned
(condition number 60 on the default study) while the exit weight gives :math:`H_p`
condition numbers near :math:`10^7`; the update only solves with :math:`S_p` (condition
numbers below :math:`2 \\cdot 10^3` there).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import cho_factor, cho_solve

from recoilctl.design.mpc.qp import PreviewQP, QPForm, prediction

_EIGEN_TOL = 1e-9
"""Eigenvalues of an added state weight below this fraction of its largest are zero."""
_CHECK_TOL = 1e-9
"""Largest error of the rebuilt phase Hessian, relative to its largest entry."""


class RankUpdateError(ValueError):
    """A phase's Hessian is not the no-shot one plus its shot terms."""


@dataclass(frozen=True)
class RankUpdates:
    """The phases of one condensed MPC as rank updates of phase 0 (module docstring).

    Parameters
    ----------
    hess_inv : numpy.ndarray
        :math:`H_0^{-1}`, ``(n, n)``.
    law : numpy.ndarray
        :math:`M_0`, ``(n, ns)``.
    rows : numpy.ndarray
        The bank's rows :math:`g_t`, ``(n_terms, n)``.
    columns : numpy.ndarray
        :math:`(H_0^{-1} g_t)^T`, ``(n_terms, n)``.
    gram : numpy.ndarray
        :math:`Z = G H_0^{-1} G^T`, ``(n_terms, n_terms)``.
    free : numpy.ndarray
        :math:`F = G M_0 + E`, ``(n_terms, ns)``.
    terms : tuple of numpy.ndarray
        Per phase, the bank indices of its terms (ints; empty for phase 0).
    weights : tuple of numpy.ndarray
        Per phase, :math:`P_t` of its terms (> 0).
    offsets : numpy.ndarray
        Per phase, :math:`m_p`, ``(n_phases, n)``.
    """

    hess_inv: np.ndarray
    law: np.ndarray
    rows: np.ndarray
    columns: np.ndarray
    gram: np.ndarray
    free: np.ndarray
    terms: tuple[np.ndarray, ...]
    weights: tuple[np.ndarray, ...]
    offsets: np.ndarray

    @property
    def rank(self) -> int:
        """The most terms of any phase, :math:`\\max_p r_p`."""
        return max((len(t) for t in self.terms), default=0)

    def update(self, p: int) -> np.ndarray:
        """:math:`S_p`, ``(r_p, r_p)``."""
        idx = self.terms[p]
        return np.diag(1.0 / self.weights[p]) + self.gram[np.ix_(idx, idx)]

    def phase(self, p: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:math:`H_p^{-1}`, :math:`M_p` and :math:`m_p` of phase ``p``."""
        idx = self.terms[p]
        if not len(idx):
            return self.hess_inv, self.law, self.offsets[p]
        factor = cho_factor(self.update(p), lower=True)
        v = self.columns[idx].T
        hess_inv = self.hess_inv - v @ cho_solve(factor, v.T)
        return (hess_inv + hess_inv.T) / 2, self.law - v @ cho_solve(factor, self.free[idx]), \
            self.offsets[p]


def _terms(qp: PreviewQP, base: PreviewQP, maps: tuple[np.ndarray, np.ndarray, np.ndarray]
           ) -> list[tuple[tuple, np.ndarray, np.ndarray, float]]:
    """``(key, g, e, rho)`` of each rank-one term ``qp`` adds to ``base`` (unscaled)."""
    phi, gamma, _ = maps
    nu = base.nu
    out = []
    added = qp.state_weights - base.state_weights
    for k in np.flatnonzero(np.abs(added).sum(axis=(1, 2))):
        lam, vec = np.linalg.eigh((added[k] + added[k].T) / 2)
        if lam.min() < -_EIGEN_TOL * lam.max():
            raise RankUpdateError(f"the weight a shot adds to sample {k + 1} is not positive "
                                  "semidefinite")
        for i in np.flatnonzero(lam > _EIGEN_TOL * lam.max()):
            v = vec[:, i] * np.sign(vec[np.argmax(np.abs(vec[:, i])), i])
            out.append((("state", int(k), tuple(np.round(v, 12))), v @ gamma[k + 1],
                        v @ phi[k + 1], float(lam[i])))
    for r, j in enumerate(qp.row_sample):
        if qp.row_weight[r] <= 0:
            continue
        g = qp.row_state[r] @ gamma[j]
        g[j * nu:(j + 1) * nu] += qp.row_input[r]
        out.append((("row", int(j), tuple(qp.row_state[r]), tuple(qp.row_input[r])), g,
                    qp.row_state[r] @ phi[j], float(qp.row_weight[r])))
    return out


def rank_updates(problems: list[PreviewQP], forms: list[QPForm], offsets: list[np.ndarray],
                 *, scale: float) -> RankUpdates:
    """The :class:`RankUpdates` of a condensed MPC's phases.

    Parameters
    ----------
    problems : list of PreviewQP
        Each phase's problem, ``problems[0]`` the no-shot one.
    forms : list of QPForm
        Their condensed forms (:func:`recoilctl.design.mpc.qp.condense`).
    offsets : list of numpy.ndarray
        Each phase's constant linear term :math:`q_c` (scaled as the Hessian).
    scale : float
        The cost scale of every phase's Hessian and linear term.

    Raises
    ------
    RankUpdateError
        When a phase's Hessian differs from phase 0's by more than its terms.
    """
    base = problems[0]
    maps = prediction(base)
    nu = base.nu
    upper = scale * forms[0].P.toarray()
    h0 = upper + np.triu(upper, 1).T
    h0_inv = np.linalg.inv(h0)
    h0_inv = (h0_inv + h0_inv.T) / 2
    m0 = -h0_inv @ (scale * np.hstack([forms[0].q_x, forms[0].q_u]))
    bank: dict[tuple, int] = {}
    rows: list[np.ndarray] = []
    free: list[np.ndarray] = []
    terms, weights = [], []
    for p, qp in enumerate(problems):
        idx, w = [], []
        for key, g, e, rho in _terms(qp, base, maps):
            if key not in bank:
                bank[key] = len(rows)
                rows.append(g)
                free.append(np.concatenate([e, np.zeros(nu)]))
            idx.append(bank[key])
            w.append(2.0 * scale * rho)
        terms.append(np.array(idx, dtype=int))
        weights.append(np.array(w))
    n, ns = h0.shape[0], m0.shape[1]
    g = np.array(rows).reshape(len(rows), n)
    columns = g @ h0_inv
    gram = columns @ g.T
    f = g @ m0 + np.array(free).reshape(len(rows), ns)
    ranked = RankUpdates(hess_inv=h0_inv, law=m0, rows=g, columns=columns,
                         gram=(gram + gram.T) / 2, free=f, terms=tuple(terms),
                         weights=tuple(weights), offsets=np.zeros((len(problems), n)))
    m = np.empty((len(problems), n))
    for p, (form, q_c) in enumerate(zip(forms, offsets)):
        upper = scale * form.P.toarray()
        hess = upper + np.triu(upper, 1).T
        gp = g[terms[p]]
        rebuilt = h0 + gp.T @ (weights[p][:, None] * gp)
        if np.abs(rebuilt - hess).max() > _CHECK_TOL * np.abs(hess).max():
            raise RankUpdateError(f"phase {p}'s Hessian is not the no-shot one plus its "
                                  f"{len(terms[p])} shot terms")
        # m_p = -H_p^-1 q_c by the same update, on the vector
        m[p] = -h0_inv @ q_c
        if len(terms[p]):
            v = columns[terms[p]].T
            m[p] += v @ cho_solve(cho_factor(ranked.update(p), lower=True), v.T @ q_c)
    return replace(ranked, offsets=m)
