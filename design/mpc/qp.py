"""The MPC's quadratic programme: what is minimised over one horizon, and its two QP forms.

Everything is a deviation from the operating point. Over ``N`` samples

.. math::
    \\min_{u_0..u_{N-1}}\\ & \\sum_{k=1}^{N} x_k^T Q_k x_k
        + \\sum_{k=0}^{N-1} \\left(u_k^T R\\, u_k + \\Delta u_k^T S\\, \\Delta u_k\\right)
        + \\sum_r \\rho_r \\left(c_r^T x_{j_r} + d_r^T u_{j_r} + f_r\\right)^2 \\\\
    \\text{s.t.}\\ & x_{k+1} = A x_k + B u_k + w_k,\\quad \\Delta u_k = u_k - u_{k-1},
        \\quad u_{lb} \\le u_k \\le u_{ub},\\quad g_{lb} \\le G x_k \\le g_{ub}\\ (k \\ge 1)

with :math:`x_0` the measured state, :math:`u_{-1}` the previous command, :math:`w_k` the
known disturbance of each sample and the rows :math:`r` pointing errors between samples (the
projectile's exit). :math:`Q_N` carries the terminal weight. The problem's matrices are fixed
by a :class:`PreviewQP`; ``x0``, ``u_prev``, ``w`` and ``f`` are its parameters, and both QP
forms below map them affinely to the vectors of

.. math:: \\min_z \\tfrac12 z^T P z + q^T z \\quad \\text{s.t.}\\quad l \\le A_c z \\le u ,

so that a solver set up once only has its vectors updated. :func:`condense` eliminates the
states (:math:`z = U`); :func:`stack` keeps them (:math:`z = (X, U)`, sparse).
:func:`recoilctl.design.mpc.qp_reference.solve_cvxpy` states the same problem directly: the readable
reference, kept apart so that this module (and the MPC) does not import CVXPY.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp


@dataclass(frozen=True)
class PreviewQP:
    """Matrices of the horizon problem (module docstring), deviations from trim.

    Parameters
    ----------
    a, b : numpy.ndarray
        Sampled dynamics :math:`A` ``(nx, nx)``, :math:`B` ``(nx, nu)``.
    state_weights : numpy.ndarray
        :math:`Q_1 .. Q_N`, ``(N, nx, nx)``, symmetric positive semidefinite.
    effort, rate : numpy.ndarray
        :math:`R`, :math:`S`, ``(nu, nu)``.
    row_sample : numpy.ndarray
        :math:`j_r` of each pointing row, ints in ``[0, N)``, ``(m,)``.
    row_state, row_input : numpy.ndarray
        :math:`c_r` ``(m, nx)`` and :math:`d_r` ``(m, nu)``.
    row_weight : numpy.ndarray
        :math:`\\rho_r \\ge 0`, ``(m,)``.
    u_lb, u_ub : numpy.ndarray
        Input bounds ``(nu,)``.
    g, g_lb, g_ub : numpy.ndarray
        State constraint rows ``(ng, nx)`` and bounds ``(ng,)``; ``ng`` may be 0.
    """

    a: np.ndarray
    b: np.ndarray
    state_weights: np.ndarray
    effort: np.ndarray
    rate: np.ndarray
    row_sample: np.ndarray
    row_state: np.ndarray
    row_input: np.ndarray
    row_weight: np.ndarray
    u_lb: np.ndarray
    u_ub: np.ndarray
    g: np.ndarray
    g_lb: np.ndarray
    g_ub: np.ndarray

    @property
    def horizon(self) -> int:
        """Number of samples :math:`N`."""
        return self.state_weights.shape[0]

    @property
    def nx(self) -> int:
        """Number of states."""
        return self.a.shape[0]

    @property
    def nu(self) -> int:
        """Number of inputs."""
        return self.b.shape[1]


@dataclass(frozen=True)
class QPForm:
    """:math:`\\min \\tfrac12 z^T P z + q^T z`, :math:`l \\le A_c z \\le u`, with the vectors
    affine in the parameters ``x0`` (``nx``), ``u_prev`` (``nu``), ``w`` (``N nx``) and
    ``f`` (``m``):

    .. math::
        q = Q_x x_0 + Q_u u_{-1} + Q_w w + Q_f f,\\quad
        l = l_0 + L_x x_0 + L_w w,\\quad u = u_0 + U_x x_0 + U_w w

    Parameters
    ----------
    P : scipy.sparse.csc_matrix
        Hessian, upper triangle stored.
    A : scipy.sparse.csc_matrix
        Constraint matrix :math:`A_c`.
    q_x, q_u, q_w, q_f : numpy.ndarray
        Maps of the linear term.
    l0, l_x, l_w, u0, u_x, u_w : numpy.ndarray
        Maps of the constraint bounds.
    first_input : slice
        Where :math:`u_0` sits in :math:`z`.
    inputs : slice
        Where :math:`U = (u_0, .., u_{N-1})` sits in :math:`z`.
    """

    P: sp.csc_matrix
    A: sp.csc_matrix
    q_x: np.ndarray
    q_u: np.ndarray
    q_w: np.ndarray
    q_f: np.ndarray
    l0: np.ndarray
    l_x: np.ndarray
    l_w: np.ndarray
    u0: np.ndarray
    u_x: np.ndarray
    u_w: np.ndarray
    first_input: slice
    inputs: slice

    def vectors(self, x0: np.ndarray, u_prev: np.ndarray, w: np.ndarray, f: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(q, l, u)`` at the given parameters (``w`` as ``(N, nx)``)."""
        wv = np.ravel(w)
        q = self.q_x @ x0 + self.q_u @ u_prev + self.q_w @ wv + self.q_f @ f
        return (q, self.l0 + self.l_x @ x0 + self.l_w @ wv,
                self.u0 + self.u_x @ x0 + self.u_w @ wv)


def prediction(qp: PreviewQP) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """State maps :math:`x_k = \\Phi_k x_0 + \\Gamma_k U + \\Psi_k w`, :math:`k = 0..N`.

    Returns
    -------
    phi, gamma, psi : numpy.ndarray
        ``(N+1, nx, nx)``, ``(N+1, nx, N nu)``, ``(N+1, nx, N nx)``.
    """
    n, nx, nu = qp.horizon, qp.nx, qp.nu
    phi = np.empty((n + 1, nx, nx))
    gamma = np.zeros((n + 1, nx, n * nu))
    psi = np.zeros((n + 1, nx, n * nx))
    phi[0] = np.eye(nx)
    for k in range(n):
        phi[k + 1] = qp.a @ phi[k]
        gamma[k + 1] = qp.a @ gamma[k]
        gamma[k + 1][:, k * nu:(k + 1) * nu] += qp.b
        psi[k + 1] = qp.a @ psi[k]
        psi[k + 1][:, k * nx:(k + 1) * nx] += np.eye(nx)
    return phi, gamma, psi


def _bounds(qp: PreviewQP) -> tuple[np.ndarray, np.ndarray]:
    return np.tile(qp.u_lb, qp.horizon), np.tile(qp.u_ub, qp.horizon)


def _input_costs(qp: PreviewQP) -> tuple[np.ndarray, np.ndarray]:
    """Hessian block and ``u_prev`` map of the effort and rate terms (doubled).

    With :math:`\\Delta U = D U - E_0 u_{-1}`, :math:`D^T \\bar S D` is block tridiagonal
    (:math:`2S` on the diagonal, :math:`S` in the last block, :math:`-S` beside it) and
    :math:`D^T \\bar S E_0 = (S, 0, .., 0)`.
    """
    n, nu = qp.horizon, qp.nu
    diagonal = np.full(n, 2.0)
    diagonal[-1] = 1.0
    tridiagonal = np.diag(diagonal) - np.eye(n, k=1) - np.eye(n, k=-1)
    u_prev = np.zeros((n * nu, nu))
    u_prev[:nu] = -2 * qp.rate
    return 2 * (np.kron(np.eye(n), qp.effort) + np.kron(tridiagonal, qp.rate)), u_prev


def condense(qp: PreviewQP, maps: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
             ) -> QPForm:
    """Dense form over :math:`z = U`: the states eliminated by :func:`prediction` (``maps``:
    its result when already computed for the same :math:`A, B` and horizon).

    .. math::
        P = 2\\,(\\Gamma^T \\bar Q \\Gamma + \\bar R + D^T \\bar S D + G_r^T \\rho G_r)

    with :math:`G_r` the rows' map from :math:`U`; the box on :math:`U` and the state
    constraints :math:`\\bar G (\\Phi x_0 + \\Gamma U + \\Psi w)` are the rows of :math:`A_c`.
    """
    n, nx, nu = qp.horizon, qp.nx, qp.nu
    phi, gamma, psi = prediction(qp) if maps is None else maps
    # M_k = Gamma_k^T Q_k^T, so that the block-diagonal Q-bar is never formed (batched BLAS
    # products throughout).
    m_k = np.matmul(qp.state_weights, gamma[1:]).transpose(0, 2, 1)
    # (Gamma^T Q-bar Psi)'s block i is sum_{k > i} M_k A^(k-1-i): a backward recursion.
    q_w = np.empty((n * nu, n, nx))
    acc = np.zeros((n * nu, nx))
    for i in range(n - 1, -1, -1):
        acc = m_k[i] + acc @ qp.a
        q_w[:, i] = acc
    rows = qp.row_sample
    r_x = np.einsum("mi,mij->mj", qp.row_state, phi[rows])
    r_u = np.einsum("mi,mij->mj", qp.row_state, gamma[rows])
    for i, j in enumerate(rows):
        r_u[i, j * nu:(j + 1) * nu] += qp.row_input[i]
    r_w = np.einsum("mi,mij->mj", qp.row_state, psi[rows])
    rho = np.diag(qp.row_weight)
    h_u, q_u = _input_costs(qp)
    stacked = m_k.transpose(1, 0, 2).reshape(n * nu, n * nx)
    hess = 2 * (stacked @ gamma[1:].reshape(n * nx, n * nu) + r_u.T @ rho @ r_u) + h_u
    hess = (hess + hess.T) / 2
    lb, ub = _bounds(qp)
    ng = len(qp.g_lb)
    gu = np.einsum("gi,kim->kgm", qp.g, gamma[1:]).reshape(n * ng, n * nu)
    gx = np.einsum("gi,kij->kgj", qp.g, phi[1:]).reshape(n * ng, nx)
    gw = np.einsum("gi,kij->kgj", qp.g, psi[1:]).reshape(n * ng, n * nx)
    return QPForm(
        P=sp.csc_matrix(np.triu(hess)), A=sp.csc_matrix(np.vstack([np.eye(n * nu), gu])),
        q_x=2 * (stacked @ phi[1:].reshape(n * nx, nx) + r_u.T @ rho @ r_x), q_u=q_u,
        q_w=2 * (q_w.reshape(n * nu, n * nx) + r_u.T @ rho @ r_w), q_f=2 * r_u.T @ rho,
        l0=np.concatenate([lb, np.tile(qp.g_lb, n)]),
        l_x=np.vstack([np.zeros((n * nu, nx)), -gx]),
        l_w=np.vstack([np.zeros((n * nu, n * nx)), -gw]),
        u0=np.concatenate([ub, np.tile(qp.g_ub, n)]),
        u_x=np.vstack([np.zeros((n * nu, nx)), -gx]),
        u_w=np.vstack([np.zeros((n * nu, n * nx)), -gw]),
        first_input=slice(0, nu), inputs=slice(0, n * nu))


def stack(qp: PreviewQP) -> QPForm:
    """Sparse form over :math:`z = (x_1..x_N, u_0..u_{N-1})` with the dynamics as equality
    rows :math:`x_{k+1} - A x_k - B u_k = w_k` (:math:`A x_0` moves to the bounds)."""
    n, nx, nu = qp.horizon, qp.nx, qp.nu
    nxs, nus = n * nx, n * nu
    # Row r reads c_r x_j (j >= 1 from z, j = 0 the parameter x0) + d_r u_j.
    m = len(qp.row_sample)
    r_z = np.zeros((m, nxs + nus))
    r_x = np.zeros((m, nx))
    for i, j in enumerate(qp.row_sample):
        if j == 0:
            r_x[i] = qp.row_state[i]
        else:
            r_z[i, (j - 1) * nx:j * nx] = qp.row_state[i]
        r_z[i, nxs + j * nu:nxs + (j + 1) * nu] = qp.row_input[i]
    rho = np.diag(qp.row_weight)
    h_u, q_u = _input_costs(qp)
    hess = sp.block_diag([sp.block_diag([2 * w for w in qp.state_weights]), sp.csc_matrix(h_u)])
    hess = (hess + sp.csc_matrix(2 * r_z.T @ rho @ r_z)).tocsc()
    shift = sp.eye(n, k=-1)
    dyn = sp.hstack([sp.eye(nxs) - sp.kron(shift, qp.a), -sp.kron(sp.eye(n), qp.b)])
    box = sp.hstack([sp.csc_matrix((nus, nxs)), sp.eye(nus)])
    ng = len(qp.g_lb)
    states = sp.hstack([sp.kron(sp.eye(n), qp.g), sp.csc_matrix((n * ng, nus))])
    lb, ub = _bounds(qp)
    ax = np.zeros((nxs + nus + n * ng, nx))
    ax[:nx] = qp.a
    aw = np.zeros((nxs + nus + n * ng, nxs))
    aw[:nxs] = np.eye(nxs)
    return QPForm(
        P=sp.triu(hess).tocsc(), A=sp.vstack([dyn, box, states]).tocsc(),
        q_x=2 * r_z.T @ rho @ r_x, q_u=np.vstack([np.zeros((nxs, nu)), q_u]),
        q_w=np.zeros((nxs + nus, nxs)), q_f=2 * r_z.T @ rho,
        l0=np.concatenate([np.zeros(nxs), lb, np.tile(qp.g_lb, n)]),
        l_x=ax, l_w=aw,
        u0=np.concatenate([np.zeros(nxs), ub, np.tile(qp.g_ub, n)]),
        u_x=ax, u_w=aw,
        first_input=slice(nxs, nxs + nu), inputs=slice(nxs, nxs + nus))
