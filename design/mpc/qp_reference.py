"""The MPC's horizon problem written out in CVXPY, the readable reference of its QP forms.

Tests and benchmarks hold the condensed and stacked QP forms against it. It lives apart from
:mod:`recoilctl.design.mpc.qp` because importing CVXPY takes seconds that the controllers never
need.
"""

from __future__ import annotations

import cvxpy as cp
import numpy as np
import scipy.sparse as sp

from recoilctl.design.mpc.qp import PreviewQP


def solve_cvxpy(qp: PreviewQP, x0: np.ndarray, u_prev: np.ndarray, w: np.ndarray,
                f: np.ndarray, *, solver: str = "CLARABEL") -> tuple[np.ndarray, np.ndarray]:
    """Solve the horizon problem as written (:mod:`recoilctl.design.mpc.qp` docstring) with CVXPY.

    Parameters
    ----------
    qp : PreviewQP
        The problem's matrices.
    x0 : numpy.ndarray
        Measured state deviation from trim ``(nx,)`` [state units].
    u_prev : numpy.ndarray
        Previous command deviation ``(nu,)`` [input units].
    w : numpy.ndarray
        Known disturbance of each sample ``(N, nx)`` [state units].
    f : numpy.ndarray
        Offsets :math:`f_r` of the pointing rows ``(m,)`` [the rows' units].
    solver : str
        CVXPY solver name.

    Returns
    -------
    u, x : numpy.ndarray
        Optimal inputs ``(N, nu)`` and predicted states ``(N+1, nx)``.

    Raises
    ------
    RuntimeError
        If the solver does not report an optimal solution.
    """
    n = qp.horizon
    x = cp.Variable((n + 1, qp.nx))
    u = cp.Variable((n, qp.nu))
    du = u - cp.vstack([cp.reshape(u_prev, (1, qp.nu), order="C"), u[:-1]])
    stages = sp.block_diag(list(qp.state_weights)).toarray()
    eye = np.eye(n)
    # vec(v.T) stacks the rows v_1, v_2, ... to match the block-diagonal weights.
    cost = (cp.quad_form(cp.vec(x[1:].T, order="F"), cp.psd_wrap(stages))
            + cp.quad_form(cp.vec(u.T, order="F"), cp.psd_wrap(np.kron(eye, qp.effort)))
            + cp.quad_form(cp.vec(du.T, order="F"), cp.psd_wrap(np.kron(eye, qp.rate))))
    if len(qp.row_sample):
        rows = cp.hstack([c @ x[j] + d @ u[j] for j, c, d in
                          zip(qp.row_sample, qp.row_state, qp.row_input)]) + f
        cost += cp.sum(cp.multiply(qp.row_weight, cp.square(rows)))
    cons = [x[0] == x0, x[1:] == x[:-1] @ qp.a.T + u @ qp.b.T + w,
            u >= qp.u_lb[None, :], u <= qp.u_ub[None, :]]
    if len(qp.g_lb):
        cons += [x[1:] @ qp.g.T >= qp.g_lb[None, :], x[1:] @ qp.g.T <= qp.g_ub[None, :]]
    problem = cp.Problem(cp.Minimize(cost), cons)
    problem.solve(solver=solver)
    if problem.status != cp.OPTIMAL:
        raise RuntimeError(f"CVXPY reference: {problem.status}")
    return np.asarray(u.value), np.asarray(x.value)
