"""The do-mpc baseline of the MPC benchmark: the horizon problem as a do-mpc MPC, solved by
IPOPT. do-mpc is a benchmark-only dependency (the ``bench`` extra)."""

from __future__ import annotations

import warnings
from typing import Any

import casadi as ca
import numpy as np

from recoilctl.benchmarks.mpc_baseline import SOLVER_TOL, HorizonController
from recoilctl.design.mpc.mpc_controller import MPCController


def import_do_mpc() -> Any:
    """do-mpc, without its notes on optional features; ImportError when not installed."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        import do_mpc
    return do_mpc


class DoMPC(HorizonController):
    """The reference MPC's horizon problem as a do-mpc MPC on the discrete linear model.

    .. math:: x_{k+1} = A x_k + B u_k + w_k

    in do-mpc's scaling of the states by ``state_scale``, with :math:`w_k` a time-varying
    parameter, as are the aim coefficient :math:`a_k` of each
    state and the exit rows of each sample; stage cost
    :math:`x^T (Q + a_k C_p^T C_p) x + u^T R u + \\|C_k x + D_k u + f_k\\|^2`, terminal
    :math:`x^T (P + a_N C_p^T C_p) x`, and the rate term :math:`\\Delta u^T S \\Delta u` by
    ``set_rterm``. do-mpc's stage sum runs over :math:`x_0 .. x_{N-1}` where the QP's runs
    over :math:`x_1 .. x_N`: the two differ by the constant :math:`x_0^T Q x_0`, not in their
    minimiser. IPOPT (MUMPS) stops at :data:`~recoilctl.benchmarks.mpc_baseline.SOLVER_TOL`,
    told that the problem is a QP (constant derivatives).

    Parameters
    ----------
    reference : MPCController
        The MPC whose problem is solved.
    nlpsol_opts : dict, optional
        CasADi ``nlpsol`` options over the defaults.
    """

    def __init__(self, reference: MPCController, *,
                 nlpsol_opts: dict[str, Any] | None = None):
        do_mpc = import_do_mpc()

        super().__init__(reference, kind="mpc-do-mpc",
                         backend=f"do-mpc {do_mpc.__version__} + IPOPT (MUMPS)")
        qp = self.base_qp
        n, nx, nu, m = self.horizon, qp.nx, qp.nu, self.max_rows
        model = do_mpc.model.Model("discrete", "SX")
        x = model.set_variable("_x", "dx", shape=(nx, 1))
        u = model.set_variable("_u", "u", shape=(nu, 1))
        w = model.set_variable("_tvp", "w", shape=(nx, 1))
        aim = model.set_variable("_tvp", "aim", shape=(1, 1))
        rows_x = model.set_variable("_tvp", "rows_x", shape=(m, nx))
        rows_u = model.set_variable("_tvp", "rows_u", shape=(m, nu))
        rows_f = model.set_variable("_tvp", "rows_f", shape=(m, 1))
        model.set_rhs("dx", ca.DM(qp.a) @ x + ca.DM(qp.b) @ u + w)
        model.setup()
        ctrl = do_mpc.controller.MPC(model)
        ctrl.settings.n_horizon = n
        ctrl.settings.t_step = 1.0 / reference.rate_hz
        ctrl.settings.store_full_solution = False
        ctrl.settings.store_lagr_multiplier = False
        ctrl.settings.store_solver_stats = ["success"]
        # A QP: IPOPT need not re-evaluate derivatives.
        opts = {"ipopt.tol": SOLVER_TOL, "ipopt.print_level": 0, "ipopt.sb": "yes",
                "print_time": 0, "record_time": True, "ipopt.hessian_constant": "yes",
                "ipopt.jac_c_constant": "yes", "ipopt.jac_d_constant": "yes"}
        ctrl.settings.nlpsol_opts = dict(opts, **(nlpsol_opts or {}))
        cpx = ca.DM(self._pointing) @ x
        err = rows_x @ x + rows_u @ u + rows_f
        stage = (ca.bilin(ca.DM(self._q), x, x) + aim * ca.dot(cpx, cpx)
                 + ca.bilin(ca.DM(qp.effort), u, u) + ca.dot(err, err))
        final = ca.bilin(ca.DM(self._terminal), x, x) + aim * ca.dot(cpx, cpx)
        ctrl.set_objective(mterm=self.cost_scale * final, lterm=self.cost_scale * stage)
        du = u - ctrl.u_prev["u"]
        ctrl.set_rterm(rterm=self.cost_scale * ca.bilin(ca.DM(qp.rate), du, du))
        ctrl.scaling["_x", "dx"] = self.state_scale
        ctrl.bounds["lower", "_u", "u"] = qp.u_lb
        ctrl.bounds["upper", "_u", "u"] = qp.u_ub
        self._tvp = ctrl.get_tvp_template()
        self._templates: dict[int, Any] = {}
        ctrl.set_tvp_fun(lambda t_now: self._tvp)
        with warnings.catch_warnings():
            # do-mpc's own checks call numpy on CasADi values (CasADi 3.8's notice).
            warnings.simplefilter("ignore", FutureWarning)
            ctrl.setup()
        ctrl.x0, ctrl.u0 = np.zeros(nx), np.zeros(nu)
        ctrl.set_initial_guess()
        self._ctrl = ctrl

    def reset(self) -> None:
        """Previous command back to trim, the failure count and do-mpc's history cleared
        (its warm start is kept)."""
        super().reset()
        self._ctrl.reset_history()

    def _template(self, t: float) -> Any:
        """The time-varying parameters of the phase at ``t`` [s], filled once per phase."""
        key = self._ref.phase(t)
        if key not in self._templates:
            ph = self.phase_data(t)
            tvp = self._ctrl.get_tvp_template()
            m = self.max_rows
            nx, nu = ph.qp.nx, ph.qp.nu
            for k in range(self.horizon + 1):
                rx, ru, rf = np.zeros((m, nx)), np.zeros((m, nu)), np.zeros((m, 1))
                for r in np.flatnonzero(ph.row_sample == k):
                    slot = int(np.sum(ph.row_sample[:r] == k))
                    rx[slot], ru[slot], rf[slot] = ph.row_x[r], ph.row_u[r], ph.row_f[r]
                tvp["_tvp", k, "w"] = ph.w[k] if k < self.horizon else np.zeros(nx)
                tvp["_tvp", k, "aim"] = ph.aim[k]
                tvp["_tvp", k, "rows_x"] = rx
                tvp["_tvp", k, "rows_u"] = ru
                tvp["_tvp", k, "rows_f"] = rf
            self._templates[key] = tvp
        return self._templates[key]

    def solve(self, t: float, dx: np.ndarray, u_prev: np.ndarray) -> np.ndarray | None:
        """do-mpc's solution (base class): ``make_step`` from ``dx`` with ``u_prev``."""
        self._tvp = self._template(t)
        self._ctrl.u0 = u_prev
        self._ctrl.make_step(dx)
        stats = self._ctrl.solver_stats
        if not bool(stats["success"]):
            return None
        self.solver_s.append(stats["t_wall_total"])
        return np.array([np.asarray(self._ctrl.opt_x_num["_u", k, 0]).ravel()
                         for k in range(self.horizon)])
