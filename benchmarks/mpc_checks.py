"""How the MPC benchmark compares the answers of the tools: the closed-loop cost of each run,
and the horizon QP's objective at each tool's solution along this project's trajectory.

Each controller's closed-loop cost (:func:`closed_loop_cost`) is the MPC's own quadratic cost
summed along the trajectory it produced. Along this project's closed-loop trajectory (same
state and previous command at each sample) the QP objective :func:`qp_objective` of each
tool's solution is compared with that of this project's solution (:func:`qp_agreement`), at
up to :data:`QP_CHECKS` samples with the shot in view (:func:`qp_checks`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from recoilctl.benchmarks.mpc_baseline import HorizonController
from recoilctl.design.mpc.box_qp import solve_box_qp
from recoilctl.design.mpc.mpc_design import ACTIVE_SET_ITERATIONS
from recoilctl.design.mpc.mpc_controller import MPCController
from recoilctl.design.mpc.qp import PreviewQP, condense
from recoilctl.ocp.plants.trim import OperatingPoint
from recoilctl.validate.evaluate import Evaluation
from recoilctl.validate.trajectory import Trajectory

QP_CHECKS = 12
"""Samples of this project's trajectory at which the QP objectives are compared."""


def controller_samples(traj: Trajectory, rate_hz: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``traj`` that fall on the samples of a controller at ``rate_hz`` [Hz], and
    their sample numbers :math:`k` (:math:`t = k / f_s`)."""
    ticks = traj.t * rate_hz
    rows = np.flatnonzero(np.abs(ticks - np.round(ticks)) < 1e-6)
    return rows, np.round(ticks[rows]).astype(int)


def qp_objective(qp: PreviewQP, x0: np.ndarray, u_prev: np.ndarray, w: np.ndarray,
                 f: np.ndarray, u: np.ndarray) -> float:
    """The horizon problem's objective (:mod:`recoilctl.design.mpc.qp`) at the inputs ``u``.

    .. math::
        J = \\sum_{k=1}^{N} x_k^T Q_k x_k + \\sum_{k=0}^{N-1} \\left(u_k^T R u_k
            + \\Delta u_k^T S \\Delta u_k\\right) + \\sum_r \\rho_r
            \\left(c_r^T x_{j_r} + d_r^T u_{j_r} + f_r\\right)^2

    with :math:`x_{k+1} = A x_k + B u_k + w_k` simulated from ``x0``; ``u`` is ``(N, nu)``.
    """
    x = [np.asarray(x0, dtype=float)]
    for k in range(qp.horizon):
        x.append(qp.a @ x[-1] + qp.b @ u[k] + w[k])
    x = np.asarray(x)
    du = np.diff(np.vstack([u_prev, u]), axis=0)
    cost = (np.einsum("ki,kij,kj->", x[1:], qp.state_weights, x[1:])
            + np.einsum("ki,ij,kj->", u, qp.effort, u) + np.einsum("ki,ij,kj->", du, qp.rate, du))
    rows = np.einsum("ri,ri->r", qp.row_state, x[qp.row_sample]) \
        + np.einsum("ri,ri->r", qp.row_input, u[qp.row_sample]) + f
    return float(cost + np.sum(qp.row_weight * rows ** 2))


def reference_solution(qp: PreviewQP, x0: np.ndarray, u_prev: np.ndarray, w: np.ndarray,
                       f: np.ndarray, *, active: tuple[np.ndarray, np.ndarray] | None = None
                       ) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """This project's solution of the horizon problem: the condensed QP
    (:func:`recoilctl.design.mpc.qp.condense`) by the dense active-set method the MPC steps with.

    Parameters
    ----------
    qp, x0, u_prev, w, f
        The problem and its parameters (:mod:`recoilctl.design.mpc.qp`).
    active : (numpy.ndarray, numpy.ndarray), optional
        Upper and lower active-set guess (the previous sample's, shifted, as the MPC does);
        default the bounds the unconstrained minimiser violates.

    Returns
    -------
    u : numpy.ndarray
        Inputs ``(N, nu)``.
    active : (numpy.ndarray, numpy.ndarray)
        The active bounds at the solution.
    """
    if len(qp.g_lb):
        raise ValueError("the benchmark problems have no state constraints")
    form = condense(qp)
    q, lb, ub = form.vectors(x0, u_prev, w, f)
    upper = form.P.toarray()
    hess = upper + np.triu(upper, 1).T
    hess_inv = np.linalg.inv(hess)
    free = -hess_inv @ q
    cold = (free > ub, free < lb)
    for guess in ([active] if active is not None else []) + [cold]:
        res = solve_box_qp(hess, hess_inv, q, lb, ub, upper=guess[0], lower=guess[1],
                           max_iter=ACTIVE_SET_ITERATIONS)
        if res.u is not None:
            return res.u.reshape(qp.horizon, qp.nu), (res.upper, res.lower)
    raise RuntimeError("the active-set method did not converge")


def closed_loop_cost(ev: Evaluation, reference: MPCController) -> dict[str, float]:
    """The MPC's cost summed along a closed-loop trajectory, deviations from trim.

    .. math::
        J = \\sum_{k \\ge 1} \\delta x_k^T (Q + a_k C_p^T C_p)\\, \\delta x_k
            + \\sum_{k \\ge 0} \\left(\\delta u_k^T R\\, \\delta u_k
            + \\Delta u_k^T S\\, \\Delta u_k\\right) + \\rho_e \\sum_{\\text{shots}} e_e^2

    over the controller samples :math:`t_k` of the run (the last one's command excluded),
    :math:`a_k` the aim weight on the samples of each shot's aim window,
    :math:`\\Delta u_0 = u_0 - u^*` and :math:`e_e` the pointing error at projectile exit
    [rad] (the ``exit_error_deg`` metric). Weights from the reference's gain table.

    Returns
    -------
    dict
        ``cost`` and its ``exit`` part.
    """
    extra = reference.gain_table().extra
    weights = extra["weights"]
    q, r, s = (np.asarray(weights[k], dtype=float) for k in ("Q", "R", "rate"))
    cpt = np.asarray(extra["pointing_rows"], dtype=float)
    op = reference.operating_point
    traj = ev.trajectory
    rows, k = controller_samples(traj, reference.rate_hz)
    dx, du = traj.x[rows] - op.x, traj.u[rows] - op.u
    ddu = np.diff(np.vstack([np.zeros(len(op.u)), du]), axis=0)
    dt, jitter = 1.0 / reference.rate_hz, extra["jitter_s"]
    aim = np.zeros(len(k))
    for shot in extra["shots_s"]:
        # The aim window of recoilctl.design.mpc.schedule.shot_profile, which has no function of its
        # own to call, and the gain table does not list its samples.
        n_c = math.floor(shot / dt + 1e-9)
        delay = shot - n_c * dt
        lo = n_c + math.ceil((delay - weights["aim_before_s"]) / dt - 1e-9)
        hi = n_c + math.floor((delay + weights["aim_after_s"] + jitter) / dt + 1e-9)
        aim[(k >= lo) & (k <= hi)] += weights["aim"]
    pointing = dx @ cpt.T
    stage = (np.einsum("ki,ij,kj->k", dx, q, dx) + aim * np.sum(pointing ** 2, axis=1))[1:]
    inputs = (np.einsum("ki,ij,kj->k", du, r, du) + np.einsum("ki,ij,kj->k", ddu, s, ddu))[:-1]
    exit_part = weights["exit"] * sum(math.radians(m.exit_error_deg) ** 2 for m in ev.shots)
    return {"cost": float(np.sum(stage) + np.sum(inputs) + exit_part),
            "exit": float(exit_part)}


@dataclass(frozen=True)
class QPCheck:
    """One sample of this project's trajectory and its QP optimum.

    Parameters
    ----------
    t : float
        Sample time [s].
    dx : numpy.ndarray
        State deviation from trim there.
    u_prev : numpy.ndarray
        Scaled previous command.
    qp : PreviewQP
        The problem solved there.
    w, f : numpy.ndarray
        Its disturbance preview and row offsets.
    best : float
        :func:`qp_objective` of :func:`reference_solution` (cost units of ``qp``).
    """

    t: float
    dx: np.ndarray
    u_prev: np.ndarray
    qp: PreviewQP
    w: np.ndarray
    f: np.ndarray
    best: float


def qp_checks(reference: MPCController, ev: Evaluation, op: OperatingPoint) -> list[QPCheck]:
    """Up to :data:`QP_CHECKS` samples of the reference's trajectory ``ev`` with a shot in
    view, with this project's QP optimum; solved at every such sample in turn, each
    warm-started from the last one's active set, as the MPC runs."""
    traj = ev.trajectory
    on, _ = controller_samples(traj, reference.rate_hz)
    shot = [n for n, i in enumerate(on) if reference.phase(float(traj.t[i])) != 0]
    pick = set(np.round(np.linspace(0, len(shot) - 1, QP_CHECKS)).astype(int)) if shot else ()
    scale_u = np.asarray(reference.gain_table().extra["input_scale"], dtype=float)
    nu = len(op.u)
    out, active = [], None
    for m, n in enumerate(shot):
        i = on[n]
        previous = traj.u[on[n - 1]] if n else op.u
        dx, u_prev = traj.x[i] - op.x, (previous - op.u) / scale_u
        qp, w, f = reference.horizon_problem(float(traj.t[i]))
        if active is not None and m and shot[m - 1] == n - 1:
            active = tuple(np.concatenate([a[nu:], a[-nu:]]) for a in active)
        else:
            active = None
        u, active = reference_solution(qp, dx, u_prev, w, f, active=active)
        if m in pick:
            out.append(QPCheck(float(traj.t[i]), dx, u_prev, qp, w, f,
                               qp_objective(qp, dx, u_prev, w, f, u)))
    return out


def qp_agreement(tool: HorizonController, checks: list[QPCheck]) -> dict[str, Any]:
    """The samples compared and the largest :math:`|J_{tool} - J| / \\max(|J|, J_1)` of
    ``tool`` at ``checks``, :math:`J_1` the cost of a unit move of one scaled input (the
    largest diagonal entry of the QP's Hessian, the reciprocal of the MPC's cost scale):
    the floor keeps samples near trim, where :math:`J \\approx 0`, from reading the
    solver's tolerance as a relative error."""
    worst = 0.0
    for c in checks:
        u = tool.solve(c.t, c.dx, c.u_prev)
        got = math.inf if u is None else qp_objective(c.qp, c.dx, c.u_prev, c.w, c.f, u)
        worst = max(worst, abs(got - c.best) / max(abs(c.best), 1.0 / tool.cost_scale))
    return {"qp_checks": len(checks), "qp_cost_rel_err": worst}
