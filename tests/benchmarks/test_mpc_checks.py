"""The MPC benchmark's yardsticks: one QP objective stated three ways, and this project's
reference solution is what the MPC applies and what CVXPY finds."""

from __future__ import annotations

import numpy as np
import pytest

from recoilctl.benchmarks.mpc_checks import qp_objective, reference_solution
from recoilctl.benchmarks.mpc_cvxpy import CvxpyMPC
from recoilctl.benchmarks.mpc_problems import problems
from recoilctl.design.mpc.mpc_design import mpc
from recoilctl.design.mpc.qp import condense


@pytest.fixture(scope="module")
def planar():
    """The quick planar problem's MPC with its shot 30 ms in, and a sample before it."""
    prob = problems(quick=True)[0]
    ctrl = mpc(prob.model, prob.op, rate_hz=prob.rate_hz, horizon=prob.horizon, shots=(0.06,),
               pulse=prob.pulse, recoil_input=prob.recoil_input, weights=prob.weights())
    return prob, ctrl, 0.03


def test_objective_matches_the_condensed_qp_and_the_cvxpy_value(planar):
    """Three statements of one objective: :func:`qp_objective` (simulated), the condensed
    QP (up to a constant of the parameters) and the CVXPY problem's value."""
    prob, ctrl, t = planar
    qp, w, f = ctrl.horizon_problem(t)
    assert len(qp.row_sample) and np.ptp(qp.state_weights.reshape(qp.horizon, -1), axis=0).any()
    rng = np.random.default_rng(1)
    x0 = 0.01 * rng.standard_normal(qp.nx)
    u_prev = 0.1 * rng.standard_normal(qp.nu)
    form = condense(qp)
    q, _, _ = form.vectors(x0, u_prev, w, f)
    upper = form.P.toarray()
    hess = upper + np.triu(upper, 1).T
    u1, u2 = (0.3 * rng.standard_normal((qp.horizon, qp.nu)) for _ in range(2))
    dense = [0.5 * u.ravel() @ hess @ u.ravel() + q @ u.ravel() for u in (u1, u2)]
    np.testing.assert_allclose(qp_objective(qp, x0, u_prev, w, f, u1)
                               - qp_objective(qp, x0, u_prev, w, f, u2),
                               dense[0] - dense[1], rtol=1e-9)
    cvx = CvxpyMPC(ctrl)
    u = cvx.solve(t, x0, u_prev)
    np.testing.assert_allclose(cvx.problem.value / cvx.cost_scale,
                               qp_objective(qp, x0, u_prev, w, f, u), rtol=1e-7)


def test_reference_solution_is_what_the_mpc_applies(planar):
    prob, ctrl, t = planar
    qp, w, f = ctrl.horizon_problem(t)
    u, _ = ctrl.step(t, prob.op.x, prob.op.u)
    assert ctrl.stats()["active_set_solves"] == 1  # the pre-spin saturates a rotor
    scale = np.asarray(ctrl.gain_table().extra["input_scale"])
    ref, _ = reference_solution(qp, np.zeros(qp.nx), np.zeros(qp.nu), w, f)
    np.testing.assert_allclose((u - prob.op.u) / scale, ref[0], rtol=0, atol=1e-9)
    cvx = CvxpyMPC(ctrl).solve(t, np.zeros(qp.nx), np.zeros(qp.nu))
    np.testing.assert_allclose(cvx, ref, rtol=0, atol=1e-4)
