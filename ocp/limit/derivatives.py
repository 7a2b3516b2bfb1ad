r"""Derivatives of a transcribed OCP assembled from one step's own (the *how* of its solve).

IPOPT asks for the constraint Jacobian and the Hessian of the Lagrangian. Derived by CasADi from
the whole problem expanded to scalars, with every node interval's RK4 step inlined, they cost
more to build than the solve itself does on a burst of a few seconds at 1 kHz nodes (the default
study's 1 s burst: 11 s of 24). Here the continuity constraint's part comes from one step's
derivatives mapped over the intervals it steps,

.. math::
    \frac{\partial g_i}{\partial (x_i, u_{k(i)})} = -\frac{\partial F}{\partial (x, u)}
        (x_i, u_{k(i)}, \text{seg}_i), \qquad
    \nabla^2 \mathcal{L} \mathrel{+}= -\nabla^2_{(x, u)}\, \lambda_i^\top
        F(x_i, u_{k(i)}, \text{seg}_i)

for :math:`g_i = x_{i+1} - F(x_i, u_{k(i)}, \text{seg}_i)` with multipliers :math:`\lambda_i`,
and the rest of the problem (the objective and the other constraints, in which the steps'
outputs do not appear) is derived by CasADi on its own graph, with the steps held constant.
The result is the same derivative (to round-off), in a fraction of the time to build.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from recoilctl.base.native import native
from recoilctl.ocp.limit.transcription import Shooting


def nlp_derivatives(opti: ca.Opti, sh: Shooting) -> dict[str, ca.Function]:
    """IPOPT's ``jac_g`` and ``hess_lag`` for ``opti`` (module docstring), in the scaled
    space the solver sees (``Opti.set_linear_scale``): options for ``Opti.solver``.

    Parameters
    ----------
    opti : casadi.Opti
        The complete problem, ``sh`` transcribed into it.
    sh : Shooting
        Its transcription (:func:`~recoilctl.ocp.limit.transcription.multiple_shooting`).
    """
    baked = opti.advanced  # a copy, baked: the constraints' places in g
    baked.bake()
    x, p, lam = baked.x, baked.p, baked.lam_g
    lam_f = ca.MX.sym("lam_f")
    steps = [c.x_next for c in sh.calls]
    f0, g0 = ca.graph_substitute([baked.f, baked.g], steps,
                                 [ca.MX.zeros(s.sparsity()) for s in steps])
    start = baked.get_meta_con(sh.continuity).start
    nx, n = sh.X.shape[0], sh.grid.n
    rows = start + np.arange(nx * n).reshape(n, nx).T  # g's row of state s, interval i
    xpos, upos = _positions(sh.X, x), _positions(sh.U, x)
    lam_dyn = ca.reshape(lam[rows.ravel(order="F").tolist()], nx, n)

    g_r, g_v, jac_r, jac_c, jac_v, hess_r, hess_c, hess_v = ([] for _ in range(8))
    for c in sh.calls:
        idx, k = c.intervals, sh.grid.hold[c.intervals]
        xs, us = sh.X[:, idx.tolist()], sh.U[:, k.tolist()]
        wpos = np.vstack([xpos[:, idx], upos[:, k]])  # where each (x, u) entry lives
        first, second = _step_derivatives(c.step)
        x_next, dfdw = first.map(len(idx))(xs, us, c.seg)
        g_r.append(rows[:, idx].T.ravel())
        g_v.append(ca.vec(x_next))
        a, b = _pattern(first, 1)
        _scatter(jac_r, jac_c, jac_v, dfdw, rows[a][:, idx], wpos[b])
        a, b = _pattern(second, 0)
        _scatter(hess_r, hess_c, hess_v,
                 second.map(len(idx))(xs, us, c.seg, lam_dyn[:, idx.tolist()]),
                 wpos[a], wpos[b], upper=True)

    # The rest holds no step: expanded to scalars at little cost, and faster to evaluate.
    rest_jac = ca.Function("rest_jac", [x, p], [g0, ca.jacobian(g0, x)]).expand()
    rest_hess = ca.Function("rest_hess", [x, p, lam_f, lam], [ca.triu(ca.jacobian(
        ca.gradient(lam_f * f0 + ca.dot(lam, g0), x), x, {"symmetric": True}))]).expand()
    g, jac = rest_jac(x, p)
    g -= _assembled(g.numel(), 1, g_r, [np.zeros_like(r) for r in g_r], g_v)
    jac -= _assembled(g.numel(), x.numel(), jac_r, jac_c, jac_v)
    hess = rest_hess(x, p, lam_f, lam) - _assembled(x.numel(), x.numel(), hess_r, hess_c,
                                                   hess_v)
    scaled = baked.scale_helper
    return {"jac_g": scaled(ca.Function("nlp_jac_g", [x, p], [g, jac], ["x", "p"],
                                        ["g", "jac_g_x"])),
            "hess_lag": scaled(ca.Function("nlp_hess_l", [x, p, lam_f, lam], [hess],
                                           ["x", "p", "lam_f", "lam_g"],
                                           ["triu_hess_gamma_x_x"]))}


def _step_derivatives(step: ca.Function) -> tuple[ca.Function, ca.Function]:
    """``(x, u, seg) -> (F, dF/d(x, u))`` and ``(x, u, seg, lam) -> d2(lam' F)/d(x, u)2``
    on their structural sparsity, compiled (:mod:`recoilctl.base.native`: the solve's
    evaluations take half the time they do in CasADi's virtual machine)."""
    x, u, seg = (ca.SX.sym(n, step.size1_in(i)) for i, n in enumerate(("x", "u", "seg")))
    lam = ca.SX.sym("lam", step.size1_out(0))
    w = ca.vertcat(x, u)
    f = step(x, u, seg)
    first = ca.Function("step_jac", [x, u, seg], [f, ca.jacobian(f, w)])
    second = ca.Function("step_hess", [x, u, seg, lam], [ca.hessian(ca.dot(lam, f), w)[0]])
    return native(first), native(second)


def _pattern(fn: ca.Function, out: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column of each structural nonzero of ``fn``'s output ``out``, in storage
    order."""
    rows, cols = fn.sparsity_out(out).get_triplet()
    return np.asarray(rows, dtype=np.int64), np.asarray(cols, dtype=np.int64)


def _positions(var: ca.MX, x: ca.MX) -> np.ndarray:
    """Where each entry of the decision variable ``var`` sits in ``x``, shaped as ``var``."""
    sp = ca.jacobian(ca.vec(var), x).sparsity()
    rows, cols = sp.get_triplet()
    out = np.empty(var.numel(), dtype=np.int64)
    out[np.asarray(rows)] = np.asarray(cols)
    return out.reshape(var.shape, order="F")


def _scatter(rows: list, cols: list, values: list, mapped: ca.MX, r: np.ndarray,
             c: np.ndarray, *, upper: bool = False) -> None:
    """Record the nonzeros of a mapped block, the ``k``-th of interval ``j`` at
    ``(r[k, j], c[k, j])``; with ``upper``, only those on or above the diagonal."""
    r, c = r.T.ravel(), c.T.ravel()  # the map's storage order: block after block
    keep = np.flatnonzero(r <= c) if upper else np.arange(len(r))
    rows.append(r[keep])
    cols.append(c[keep])
    values.append(mapped.nz[keep.tolist()])


def _assembled(n_rows: int, n_cols: int, rows: list, cols: list, values: list) -> ca.MX:
    """The sparse sum of the recorded entries, repeated positions added."""
    r, c = np.concatenate(rows), np.concatenate(cols)
    key, where = np.unique(c * n_rows + r, return_inverse=True)  # column-major order
    add = ca.DM(ca.Sparsity.triplet(len(key), len(r), where.tolist(), list(range(len(r)))),
                1.0)
    nz = ca.mtimes(add, ca.vertcat(*values))
    return ca.MX(ca.Sparsity.triplet(n_rows, n_cols, (key % n_rows).tolist(),
                                     (key // n_rows).tolist()), nz)
