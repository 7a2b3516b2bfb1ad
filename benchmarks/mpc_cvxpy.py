"""The CVXPY baseline of the MPC benchmark: the horizon problem as one parametrised problem."""

from __future__ import annotations

from typing import Any

import cvxpy as cp
import numpy as np

from recoilctl.benchmarks.mpc_baseline import SOLVER_TOL, HorizonController, sqrt_factor
from recoilctl.design.mpc.mpc_controller import MPCController


class CvxpyMPC(HorizonController):
    """The reference MPC's horizon problem as one parametrised CVXPY problem (DPP).

    Parameters: the state deviation :math:`x_0`, the scaled previous command, the preview
    :math:`w`, the square roots of the aim coefficients per state and the exit rows (as
    rows over the stacked states and inputs, zero where a phase has fewer). The constant
    parts (sampled model, base and terminal weights, effort, rate, bounds) are data, so that
    DPP compiles the problem once. The states are variables in the scaling
    :math:`x = D \\tilde x` of ``state_scale`` (the actuator states ~1e6 rad^2/s^2 on quad3d
    beside attitudes ~1e-3 rad would otherwise leave the solver's tolerances meaningless).

    Parameters
    ----------
    reference : MPCController
        The MPC whose problem is solved.
    solver : str
        CVXPY solver name.
    solver_options : dict, optional
        Its options; default CLARABEL at :data:`~recoilctl.benchmarks.mpc_baseline.SOLVER_TOL`.
    """

    def __init__(self, reference: MPCController, *, solver: str = "CLARABEL",
                 solver_options: dict[str, Any] | None = None):
        super().__init__(reference, kind="mpc-cvxpy", backend=f"CVXPY {cp.__version__} + "
                         f"{solver}")
        qp = self.base_qp
        n, nx, nu, m = self.horizon, qp.nx, qp.nu, self.max_rows
        d = self.state_scale
        x, u = cp.Variable((n + 1, nx)), cp.Variable((n, nu))
        self._x0, self._u_prev = cp.Parameter(nx), cp.Parameter(nu)
        self._w = cp.Parameter((n, nx))
        self._aim = cp.Parameter((n, 1), nonneg=True)
        self._rows_x, self._rows_u = cp.Parameter((m, n * nx)), cp.Parameter((m, n * nu))
        self._rows_f = cp.Parameter(m)
        du = u - cp.vstack([cp.reshape(self._u_prev, (1, nu), order="C"), u[:-1]])
        rows = (self._rows_x @ cp.reshape(x[:-1], (n * nx,), order="C")
                + self._rows_u @ cp.reshape(u, (n * nu,), order="C") + self._rows_f)
        cost = (cp.sum_squares(x[1:-1] @ (sqrt_factor(self._q) * d).T)
                + cp.sum_squares(x[-1] @ (sqrt_factor(self._terminal) * d).T)
                + cp.sum_squares(cp.multiply(self._aim, x[1:] @ (self._pointing * d).T))
                + cp.sum_squares(u @ sqrt_factor(qp.effort).T)
                + cp.sum_squares(du @ sqrt_factor(qp.rate).T)
                + cp.sum_squares(rows))
        a, b = qp.a * d[None, :] / d[:, None], qp.b / d[:, None]
        cons = [x[0] == self._x0, x[1:] == x[:-1] @ a.T + u @ b.T + self._w,
                u >= qp.u_lb[None, :], u <= qp.u_ub[None, :]]
        if len(qp.g_lb):
            g = qp.g * d
            cons += [x[1:] @ g.T >= qp.g_lb[None, :], x[1:] @ g.T <= qp.g_ub[None, :]]
        self.problem = cp.Problem(cp.Minimize(self.cost_scale * cost), cons)
        if not self.problem.is_dcp(dpp=True):
            raise RuntimeError("the parametrised MPC problem is not DPP")
        self._u = u
        self.inaccurate = 0
        self._solver = solver
        self._options = dict(solver_options if solver_options is not None else
                             {"tol_gap_abs": SOLVER_TOL, "tol_gap_rel": SOLVER_TOL,
                              "tol_feas": SOLVER_TOL} if solver == "CLARABEL" else {})

    def solve(self, t: float, dx: np.ndarray, u_prev: np.ndarray) -> np.ndarray | None:
        """The CVXPY solution (base class); parameters set, problem solved."""
        ph = self.phase_data(t)
        n, nx, nu = self.horizon, len(dx), len(u_prev)
        d = self.state_scale
        self._x0.value, self._u_prev.value, self._w.value = dx / d, u_prev, ph.w / d
        self._aim.value = np.sqrt(ph.aim[1:])[:, None]
        rows_x = np.zeros((self.max_rows, n * nx))
        rows_u = np.zeros((self.max_rows, n * nu))
        rows_f = np.zeros(self.max_rows)
        for r, j in enumerate(ph.row_sample):
            rows_x[r, j * nx:(j + 1) * nx] = ph.row_x[r] * d
            rows_u[r, j * nu:(j + 1) * nu] = ph.row_u[r]
            rows_f[r] = ph.row_f[r]
        self._rows_x.value, self._rows_u.value, self._rows_f.value = rows_x, rows_u, rows_f
        try:
            self.problem.solve(solver=self._solver, warm_start=True, **self._options)
        except cp.error.SolverError:
            return None
        if self.problem.status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            return None
        self.inaccurate += self.problem.status == cp.OPTIMAL_INACCURATE
        self.solver_s.append(self.problem.solver_stats.solve_time)
        return np.asarray(self._u.value)

    def reset(self) -> None:
        """Previous command back to trim; the counts cleared."""
        super().reset()
        self.inaccurate = 0

    def stats(self) -> dict[str, Any]:
        """Failures (LQR fallback applied) and solves CVXPY reported inaccurate."""
        return {**super().stats(), "inaccurate": self.inaccurate}
