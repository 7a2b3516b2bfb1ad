"""Benchmark of the preview MPC's per-step time against CVXPY and do-mpc on the same problems.

Two problems, both with first-order motor lag, sampled at 200 Hz (:func:`problems`):
``planar3dof-lag`` (the default study's plant and launcher: 8 states, 2 inputs, horizon 60)
and ``quad3d-lag`` (the default quad3d with the same pistol: 16 states, 4 inputs, horizon
40). Each goes through one recoil shot in closed loop on the nonlinear model
(:func:`recoilctl.validate.evaluate.evaluate`), the shot known in advance, with three
controllers that solve *the same* horizon QP (:mod:`recoilctl.ocp.qp`) at every sample:

* ``this-project``: :func:`recoilctl.design.mpc.mpc` (precomputed phases, unconstrained law,
  dense active-set method; OSQP only as its fallback, unused here);
* ``cvxpy``: one CVXPY problem built once with Parameters for everything that changes from
  sample to sample (measured state, previous command, disturbance preview, the aim weights
  and the exit rows of the shot schedule), so that DPP compiles it once; solved by CLARABEL;
* ``do-mpc``: a discrete linear do-mpc model of the same sampled dynamics, horizon, weights
  and bounds, the disturbance preview and the shot schedule as time-varying parameters;
  solved by IPOPT (MUMPS), the problem declared a QP (constant derivatives).

CLARABEL and IPOPT stop at the same tolerance, :data:`SOLVER_TOL`, and both see the MPC's
scaling: inputs to [-1, 1]-sized ranges, actuator states likewise, the cost by the MPC's
scale. The timed span is the whole :meth:`~recoilctl.design.controller.Controller.step` of
each controller (phase look-up, parameter update, solve, command), measured by the same
wrapper; each controller first makes one untimed step so that no one-off set-up (CVXPY's
compilation) lands in a sample, and each step's time is its median over :data:`REPEATS`
identical closed-loop runs, which filters out the rest of the machine's interruptions.

The answers are compared two ways. Each controller's closed-loop cost
(:func:`closed_loop_cost`) is the MPC's own quadratic cost summed along the trajectory it
produced. And along this project's closed-loop trajectory (same state and previous command
at each sample) the QP objective :func:`qp_objective` of each tool's solution is compared
with that of this project's solution, at up to :data:`QP_CHECKS` samples with the shot in
view.
"""

from __future__ import annotations

import math
import os
import time
import warnings
from abc import abstractmethod
from dataclasses import dataclass, replace
from typing import Any, Callable

import casadi as ca
import cvxpy as cp
import numpy as np

from recoilctl.design.box_qp import solve_box_qp
from recoilctl.design.controller import Controller
from recoilctl.design.gains import GainTable
from recoilctl.design.mpc import ACTIVE_SET_ITERATIONS, mpc
from recoilctl.design.mpc_controller import MPCController
from recoilctl.ocp import quad3d
from recoilctl.ocp.model import PlantModel
from recoilctl.ocp.mount import recoil_input
from recoilctl.ocp.qp import PreviewQP, condense
from recoilctl.ocp.recoil import Pulse
from recoilctl.ocp.trim import OperatingPoint, operating_point
from recoilctl.study import build_plant, load_study
from recoilctl.validate.evaluate import Evaluation, evaluate
from recoilctl.validate.scenario import Scenario

RATE_HZ = 200.0
"""Sample rate of both problems [Hz] (5 ms)."""
HORIZON = {"planar3dof-lag": 60, "quad3d-lag": 40}
"""Horizon [samples] of the full run."""
QUICK_HORIZON = {"planar3dof-lag": 20, "quad3d-lag": 12}
"""Horizon [samples] of the quick run (a smoke test of the machinery, not a benchmark)."""
STEPS, QUICK_STEPS = 200, 24
"""Closed-loop samples of the full and quick runs; the shot is commanded half-way."""
REPEATS = 3
"""Closed-loop runs per method in the full run."""
SOLVER_TOL = 1e-8
"""Stopping tolerance of CLARABEL (gap and feasibility) and IPOPT."""
QP_CHECKS = 12
"""Samples of this project's trajectory at which the QP objectives are compared."""
METHODS = ("this-project", "cvxpy", "do-mpc")
THIS_PROJECT = "recoilctl.design.mpc: precomputed phases, unconstrained law, dense active set"
TARGETS = ({"problem": "planar3dof-lag", "what": "median_us", "at_most": 150.0},
           {"problem": "planar3dof-lag", "what": "p99_us", "at_most": 1000.0},
           {"problem": "quad3d-lag", "what": "median_us", "at_most": 500.0})
"""Per-step time targets of this project's MPC [us]."""
RATIO_TARGETS = {"cvxpy": 10.0, "do-mpc": 30.0}
"""Median speed-up over each tool to reach on every problem."""


@dataclass(frozen=True)
class Problem:
    """One benchmark problem: plant, trim, launcher, horizon and rate."""

    name: str
    model: PlantModel
    op: OperatingPoint
    pulse: Pulse
    recoil_input: np.ndarray
    horizon: int
    rate_hz: float
    launcher_direction: tuple[float, float, float] | None = None


def problems(*, quick: bool = False) -> list[Problem]:
    """The two problems (module docstring); ``quick`` shortens the horizons."""
    study = load_study()
    pulse = study.launcher.pulse
    horizons = QUICK_HORIZON if quick else HORIZON
    planar = build_plant(study)
    quad = quad3d.build()
    return [Problem("planar3dof-lag", planar, operating_point(planar), pulse,
                    recoil_input(planar, offset=study.launcher.offset),
                    horizons["planar3dof-lag"], RATE_HZ),
            Problem("quad3d-lag", quad, operating_point(quad), pulse, recoil_input(quad),
                    horizons["quad3d-lag"], RATE_HZ,
                    launcher_direction=tuple(quad.params.launcher_direction))]


def qp_objective(qp: PreviewQP, x0: np.ndarray, u_prev: np.ndarray, w: np.ndarray,
                 f: np.ndarray, u: np.ndarray) -> float:
    """The horizon problem's objective (:mod:`recoilctl.ocp.qp`) at the inputs ``u``.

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
    (:func:`recoilctl.ocp.qp.condense`) by the dense active-set method the MPC steps with.

    Parameters
    ----------
    qp, x0, u_prev, w, f
        The problem and its parameters (:mod:`recoilctl.ocp.qp`).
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


def _root(m: np.ndarray) -> np.ndarray:
    """:math:`L` with :math:`L^T L = M` for a symmetric positive semidefinite ``m``."""
    values, vectors = np.linalg.eigh((m + m.T) / 2)
    return np.sqrt(np.clip(values, 0.0, None))[:, None] * vectors.T


@dataclass(frozen=True)
class _PhaseData:
    """What changes with the phase, in the form every tool takes it (scaled inputs).

    ``aim`` is the coefficient of :math:`C_p^T C_p` added to each of the states
    :math:`x_0 .. x_N`; the rows are :math:`\\sqrt{\\rho_r}\\,(c_r, d_r, f_r)` with their
    samples.
    """

    qp: PreviewQP
    w: np.ndarray
    aim: np.ndarray
    row_sample: np.ndarray
    row_x: np.ndarray
    row_u: np.ndarray
    row_f: np.ndarray


class _HorizonController(Controller):
    """Solves the horizon problem of ``reference`` (an :class:`MPCController`) at each sample
    with another tool; the command is its first input, or the reference's LQR fallback when
    the tool fails (counted)."""

    def __init__(self, reference: MPCController, *, kind: str, backend: str):
        extra = reference.gain_table().extra
        op = reference.operating_point
        self._ref = reference
        self._x_trim = np.asarray(op.x, dtype=float)
        self._u_trim = np.asarray(op.u, dtype=float)
        self._scale_u = np.asarray(extra["input_scale"], dtype=float)
        self._lower = np.asarray(extra["bounds"]["lower"], dtype=float)
        self._upper = np.asarray(extra["bounds"]["upper"], dtype=float)
        nx, nu = len(reference.states), len(reference.controls)
        self._fallback = np.array([g.value for g in reference.gain_table().gains]).reshape(nu, nx)
        self._pointing = np.asarray(extra["pointing_rows"], dtype=float)
        weights = extra["weights"]
        self._q = np.asarray(weights["Q"], dtype=float)
        self._terminal = np.asarray(extra["terminal"], dtype=float)
        self.horizon = int(extra["horizon"])
        # Every shot may put its exit rows in view at once.
        per_shot = max((len(p["exit_interval"]) for p in extra["shot_profiles"]), default=0)
        self.max_rows = max(1, len(extra["shots_s"]) * per_shot)
        qp = reference.horizon_problem(0.0)[0]
        base = np.repeat(self._q[None], self.horizon, axis=0)
        base[-1] = self._terminal
        self.base_qp = replace(qp, state_weights=base, row_sample=np.zeros(0, int),
                               row_state=np.zeros((0, qp.nx)), row_input=np.zeros((0, qp.nu)),
                               row_weight=np.zeros(0))
        # The MPC's own cost scale, so that every solver sees the same numbers.
        self.cost_scale = 1.0 / float(np.max(condense(self.base_qp).P.diagonal()))
        # The actuator states are in control units: scaled as the MPC scales the controls.
        state = [sig.name for sig in reference.states]
        self.state_scale = np.ones(nx)
        for j, c in enumerate(reference.controls):
            if f"{c.name}_act" in state:
                self.state_scale[state.index(f"{c.name}_act")] = self._scale_u[j]
        self.backend = backend
        self.failures = 0
        self.solver_s: list[float] = []
        self._phases: dict[int, _PhaseData] = {}
        super().__init__(kind=kind, rate_hz=reference.rate_hz, states=reference.states,
                         controls=reference.controls,
                         internal_states=reference.internal_states)

    def initial_internal(self) -> np.ndarray:
        """The trim command, as the reference MPC."""
        return self._u_trim.copy()

    def phase_data(self, t: float) -> _PhaseData:
        """The problem solved at ``t`` [s], cached by phase."""
        key = self._ref.phase(t)
        if key not in self._phases:
            qp, w, f = self._ref.horizon_problem(t)
            mat = self._pointing.T @ self._pointing
            extra = qp.state_weights - self.base_qp.state_weights
            aim = np.einsum("kij,ij->k", extra, mat) / np.sum(mat * mat)
            if not np.allclose(extra, aim[:, None, None] * mat, rtol=0.0,
                               atol=1e-9 * max(1.0, float(np.abs(extra).max()))):
                raise ValueError("phase weights are not the base plus the aim weight")
            root = np.sqrt(qp.row_weight)
            self._phases[key] = _PhaseData(
                qp=qp, w=w, aim=np.concatenate([[0.0], aim]), row_sample=qp.row_sample,
                row_x=root[:, None] * qp.row_state, row_u=root[:, None] * qp.row_input,
                row_f=root * f)
        return self._phases[key]

    @abstractmethod
    def solve(self, t: float, dx: np.ndarray, u_prev: np.ndarray) -> np.ndarray | None:
        """Inputs ``(N, nu)`` (scaled) solving the problem at ``t`` [s] from the state
        deviation ``dx`` and the scaled previous command; None when the tool fails."""

    def step(self, t: float, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Command for the sample at ``t`` [s]; ``z`` is the previous command."""
        dx = x - self._x_trim
        u_s = self.solve(t, dx, (z - self._u_trim) / self._scale_u)
        if u_s is None:
            self.failures += 1
            u = np.clip(self._u_trim - self._fallback @ dx, self._lower, self._upper)
        else:
            u = self._u_trim + self._scale_u * u_s[0]
        return u, u.copy()

    def reset(self) -> None:
        """Previous command back to trim; the failure count and solver times cleared."""
        super().reset()
        self.failures = 0
        self.solver_s = []

    def stats(self) -> dict[str, Any]:
        """Since the last reset: solver failures (steps that applied the LQR fallback) and
        the median time the solver itself reported [us] (the rest of a step is the tool's
        own overhead)."""
        out: dict[str, Any] = {"failures": self.failures}
        if self.solver_s:
            out["solver_median_us"] = 1e6 * float(np.median(self.solver_s))
        return out

    def attitude_command(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The reference's (trim) attitude [rad]."""
        return self._ref.attitude_command(x, z)

    def gain_table(self) -> GainTable:
        """The reference's fallback gains and QP data; the tool in ``extra["backend"]``."""
        table = self._ref.gain_table()
        return GainTable(design=self.kind, rate_hz=self.rate_hz, gains=table.gains,
                         operating_point=table.operating_point,
                         extra={**table.extra, "backend": self.backend})


class CvxpyMPC(_HorizonController):
    """The reference MPC's horizon problem as one parametrised CVXPY problem (DPP).

    Parameters: the state deviation :math:`x_0`, the scaled previous command, the preview
    :math:`w`, the square roots of the aim coefficients per state and the exit rows (as
    rows over the stacked states and inputs, zero where a phase has fewer). The constant
    parts (sampled model, base and terminal weights, effort, rate, bounds) are data. The
    states are variables in the scaling :math:`x = D \\tilde x` of ``state_scale`` (the
    actuator states ~1e6 rad^2/s^2 on quad3d beside attitudes ~1e-3 rad would otherwise
    leave the solver's tolerances meaningless).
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
        cost = (cp.sum_squares(x[1:-1] @ (_root(self._q) * d).T)
                + cp.sum_squares(x[-1] @ (_root(self._terminal) * d).T)
                + cp.sum_squares(cp.multiply(self._aim, x[1:] @ (self._pointing * d).T))
                + cp.sum_squares(u @ _root(qp.effort).T) + cp.sum_squares(du @ _root(qp.rate).T)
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


def _import_do_mpc() -> Any:
    """do-mpc, a benchmark-only dependency, without its notes on optional features."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        import do_mpc
    return do_mpc


class DoMPC(_HorizonController):
    """The reference MPC's horizon problem as a do-mpc MPC on the discrete linear model.

    .. math:: x_{k+1} = A x_k + B u_k + w_k

    in do-mpc's scaling of the states by ``state_scale``, with :math:`w_k` a time-varying
    parameter, as are the aim coefficient :math:`a_k` of each
    state and the exit rows of each sample; stage cost
    :math:`x^T (Q + a_k C_p^T C_p) x + u^T R u + \\|C_k x + D_k u + f_k\\|^2`, terminal
    :math:`x^T (P + a_N C_p^T C_p) x`, and the rate term :math:`\\Delta u^T S \\Delta u` by
    ``set_rterm``. do-mpc's stage sum runs over :math:`x_0 .. x_{N-1}` where the QP's runs
    over :math:`x_1 .. x_N`: the two differ by the constant :math:`x_0^T Q x_0`, not in their
    minimiser.
    """

    def __init__(self, reference: MPCController, *,
                 nlpsol_opts: dict[str, Any] | None = None):
        do_mpc = _import_do_mpc()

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


class _Timed(Controller):
    """Times every :meth:`step` of ``inner`` [ns]: the same measurement for every method."""

    def __init__(self, inner: Controller):
        self.inner = inner
        self.times_ns: list[int] = []
        super().__init__(kind=inner.kind, rate_hz=inner.rate_hz, states=inner.states,
                         controls=inner.controls, internal_states=inner.internal_states)

    def initial_internal(self) -> np.ndarray:
        """The inner controller's."""
        return self.inner.initial_internal()

    def reset(self) -> None:
        """Resets the inner controller and clears the times."""
        self.inner.reset()
        self.times_ns = []
        super().reset()

    def step(self, t: float, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The inner step, timed."""
        start = time.perf_counter_ns()
        out = self.inner.step(t, x, z)
        self.times_ns.append(time.perf_counter_ns() - start)
        return out

    def attitude_command(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The inner controller's."""
        return self.inner.attitude_command(x, z)

    def stats(self) -> dict[str, Any]:
        """The inner controller's."""
        return self.inner.stats()

    def gain_table(self) -> GainTable:
        """The inner controller's."""
        return self.inner.gain_table()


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
    rate = reference.rate_hz
    ticks = traj.t * rate
    on = np.abs(ticks - np.round(ticks)) < 1e-6
    k = np.round(ticks[on]).astype(int)
    dx, du = traj.x[on] - op.x, traj.u[on] - op.u
    ddu = np.diff(np.vstack([np.zeros(len(op.u)), du]), axis=0)
    dt, jitter = 1.0 / rate, extra["jitter_s"]
    aim = np.zeros(len(k))
    for shot in extra["shots_s"]:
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


def _percentiles(times_ns: np.ndarray, reference: MPCController) -> dict[str, float]:
    """Per-step time statistics [us]; ``shot_median_us`` over the samples with the shot in
    view, ``max_at_s`` the time of the slowest step."""
    us = np.asarray(times_ns, dtype=float) / 1e3
    t = np.arange(len(us)) / reference.rate_hz
    shot = np.array([reference.phase(float(tk)) != 0 for tk in t])
    return {"median_us": float(np.median(us)), "p99_us": float(np.percentile(us, 99)),
            "max_us": float(us.max()), "mean_us": float(us.mean()),
            "shot_median_us": float(np.median(us[shot])) if shot.any() else math.nan,
            "max_at_s": float(t[np.argmax(us)])}


def _closed_loop(problem: Problem, controller: Controller, reference: MPCController,
                 scenario: Scenario, repeats: int) -> tuple[dict[str, Any], Evaluation]:
    """One controller through the scenario ``repeats`` times, after one untimed warm-up
    step; each step's time is its median over the repeats (the steps repeat the same work,
    so this filters out interruptions by the rest of the machine). Costs, metrics and
    controller statistics are the first run's; ``solver_median_us`` (the tools' own solver
    time) the median over the runs."""
    timed = _Timed(controller)
    start = time.perf_counter()
    controller.step(0.0, problem.op.x, controller.initial_internal())
    first = time.perf_counter() - start
    runs, stats = [], []
    for i in range(repeats):
        ev_i = evaluate(problem.model, timed, scenario, trim_u=problem.op.u,
                        launcher_direction=problem.launcher_direction)
        runs.append(timed.times_ns)
        stats.append(controller.stats())
        if i == 0:
            ev = ev_i
    times = np.median(np.asarray(runs, dtype=float), axis=0)
    solver = [st["solver_median_us"] for st in stats if "solver_median_us" in st]
    metrics = ev.metrics()
    cost = closed_loop_cost(ev, reference)
    row = {"steps": len(times), "repeats": repeats, **_percentiles(times, reference),
           "first_step_s": first,
           "cost": cost["cost"], "cost_exit": cost["exit"],
           "peak_deviation_deg": metrics["peak_deviation_deg"],
           "exit_error_deg": metrics["exit_error_deg"],
           "diverged_at_s": metrics["diverged_at_s"], "controller_stats": stats[0]}
    if solver:
        row["solver_median_us"] = float(np.median(solver))
    return row, ev


@dataclass(frozen=True)
class _Check:
    """One sample of this project's trajectory and its QP optimum :math:`J`."""

    t: float
    dx: np.ndarray
    u_prev: np.ndarray
    qp: PreviewQP
    w: np.ndarray
    f: np.ndarray
    best: float


def _checks(reference: MPCController, ev: Evaluation, op: OperatingPoint) -> list[_Check]:
    """Up to :data:`QP_CHECKS` samples of the reference's trajectory ``ev`` with a shot in
    view, with this project's QP optimum; solved at every such sample in turn, each
    warm-started from the last one's active set, as the MPC runs."""
    traj = ev.trajectory
    ticks = traj.t * reference.rate_hz
    on = np.flatnonzero(np.abs(ticks - np.round(ticks)) < 1e-6)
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
            out.append(_Check(float(traj.t[i]), dx, u_prev, qp, w, f,
                              qp_objective(qp, dx, u_prev, w, f, u)))
    return out


def _qp_agreement(tool: _HorizonController, checks: list[_Check]) -> dict[str, Any]:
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


def run(*, steps: int | None = None, quick: bool = False, repeats: int | None = None
        ) -> dict[str, Any]:
    """Time the three MPCs on both problems (module docstring).

    Parameters
    ----------
    steps : int, optional
        Closed-loop samples per run (default :data:`STEPS`, quick :data:`QUICK_STEPS`); the
        shot is commanded at the sample half-way.
    quick : bool
        Short horizons (:data:`QUICK_HORIZON`) and one repeat: checks the machinery, times
        nothing of interest.
    repeats : int, optional
        Closed-loop runs per method (default :data:`REPEATS`, quick 1); each step's time is
        its median over them.

    Returns
    -------
    dict
        ``cases``: one row per problem and method with ``problem``, ``method``, ``backend``,
        ``steps``, ``repeats``, per-step times [us] ``median_us``, ``p99_us``, ``max_us``,
        ``mean_us`` and ``shot_median_us`` (the samples with the shot in view), ``max_at_s``
        (when the slowest step ran [s]), ``cost`` (:func:`closed_loop_cost`) and its
        ``cost_exit`` part, ``peak_deviation_deg``, ``exit_error_deg``, ``setup_s`` (build
        time [s]), ``first_step_s`` (the untimed warm-up step [s]), ``controller_stats``,
        ``ratio_vs_this_project``, ``shot_ratio_vs_this_project`` and
        ``p99_ratio_vs_this_project`` (time over this project's) and, for the other tools,
        ``solver_median_us`` (their solver's own time) and ``qp_cost_rel_err`` over
        ``qp_checks`` samples (:func:`_qp_agreement`); a tool that is not installed has
        only ``problem``, ``method`` and ``skipped``. ``problems``: sizes, horizon, rate,
        shot time. ``targets``: each target with its value and whether it is met.
        ``timing`` and ``environment`` say what was measured where.
    """
    n_steps = steps if steps is not None else (QUICK_STEPS if quick else STEPS)
    if isinstance(n_steps, bool) or not isinstance(n_steps, int) or n_steps < 2:
        raise ValueError(f"steps must be an integer >= 2 (got {steps!r})")
    n_repeats = repeats if repeats is not None else (1 if quick else REPEATS)
    if isinstance(n_repeats, bool) or not isinstance(n_repeats, int) or n_repeats < 1:
        raise ValueError(f"repeats must be an integer >= 1 (got {repeats!r})")
    try:
        _import_do_mpc()
        have_do_mpc = True
    except ImportError:
        have_do_mpc = False
    cases: list[dict[str, Any]] = []
    described: dict[str, Any] = {}
    for problem in problems(quick=quick):
        dt = 1.0 / problem.rate_hz
        shot = round((n_steps // 2) * dt, 12)
        scenario = Scenario(t_end=n_steps * dt, output_dt=min(dt, 0.001), x0=problem.op.x,
                            pulse=problem.pulse, recoil_input=problem.recoil_input,
                            shots=(shot,))
        described[problem.name] = {"plant": problem.model.name, "nx": problem.model.nx,
                                   "nu": problem.model.nu, "horizon": problem.horizon,
                                   "rate_hz": problem.rate_hz, "shot_s": shot,
                                   "t_end_s": scenario.t_end}
        start = time.perf_counter()
        reference = mpc(problem.model, problem.op, rate_hz=problem.rate_hz,
                        horizon=problem.horizon, shots=(shot,), pulse=problem.pulse,
                        recoil_input=problem.recoil_input)
        builders: dict[str, Callable[[], _HorizonController]] = {
            "cvxpy": lambda: CvxpyMPC(reference)}
        if have_do_mpc:
            builders["do-mpc"] = lambda: DoMPC(reference)
        setups = {"this-project": time.perf_counter() - start}
        row, ref_ev = _closed_loop(problem, reference, reference, scenario, n_repeats)
        rows = {"this-project": dict(row, backend=THIS_PROJECT)}
        checks = _checks(reference, ref_ev, problem.op)
        for method, build in builders.items():
            start = time.perf_counter()
            tool = build()
            setups[method] = time.perf_counter() - start
            rows[method], _ = _closed_loop(problem, tool, reference, scenario, n_repeats)
            rows[method].update(_qp_agreement(tool, checks), backend=tool.backend)
        base = rows["this-project"]
        for method in METHODS:
            if method not in rows:
                cases.append({"problem": problem.name, "method": method,
                              "skipped": "not installed"})
                continue
            r = rows[method]
            cases.append({"problem": problem.name, "method": method, **r,
                          "setup_s": setups[method],
                          "ratio_vs_this_project": r["median_us"] / base["median_us"],
                          "shot_ratio_vs_this_project":
                              r["shot_median_us"] / base["shot_median_us"],
                          "p99_ratio_vs_this_project": r["p99_us"] / base["p99_us"]})
    return {"cases": cases, "problems": described, "targets": _targets(cases),
            "quick": quick,
            "repeats": n_repeats,
            "timing": "whole Controller.step per sample (phase look-up, parameter update, "
                      "solve, command), wall clock (perf_counter_ns), each step's median over "
                      f"{n_repeats} closed-loop run(s); one untimed warm-up step",
            "environment": {"cpu_count": os.cpu_count(),
                            "OPENBLAS_NUM_THREADS": os.environ.get("OPENBLAS_NUM_THREADS"),
                            "solver_tol": SOLVER_TOL}}


def _targets(cases: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Each target with the measured value and whether it is met."""
    by = {(c["problem"], c["method"]): c for c in cases if "skipped" not in c}
    out = []
    for target in TARGETS:
        case = by.get((target["problem"], "this-project"))
        if case is not None:
            value = case[target["what"]]
            out.append({"problem": target["problem"], "what": f"this-project {target['what']}",
                        "target": f"<= {target['at_most']:g}", "value": value,
                        "met": value <= target["at_most"]})
    for (name, method), case in sorted(by.items()):
        if method in RATIO_TARGETS:
            need = RATIO_TARGETS[method]
            out.append({"problem": name, "what": f"median speed-up over {method}",
                        "target": f">= {need:g}x", "value": case["ratio_vs_this_project"],
                        "met": case["ratio_vs_this_project"] >= need})
    return out


def format_table(result: dict[str, Any]) -> str:
    """The cases and targets of :func:`run` as a plain-text table: per-step times [us]
    (``shot med``: median over the samples with the shot in view; ``solver``: median of the
    time the tool's solver reported itself), the ``x`` columns time over this project's on
    the same problem, the closed-loop cost, exit error and peak deviation, and the QP
    objective's relative excess over this project's along its trajectory."""
    head = (f"{'problem':<16}{'method':<14}{'median':>9}{'shot med':>10}{'p99':>9}{'max':>9}"
            f"{'solver':>9}{'x median':>10}{'x shot':>8}{'x p99':>7}{'cost':>10}"
            f"{'exit deg':>10}{'peak deg':>10}{'QP rel err':>12}")
    lines = [head, "-" * len(head)]
    for c in result["cases"]:
        if "skipped" in c:
            lines.append(f"{c['problem']:<16}{c['method']:<14}  skipped: {c['skipped']}")
            continue
        err = f"{c['qp_cost_rel_err']:.1e}" if "qp_cost_rel_err" in c else "-"
        solver = f"{c['solver_median_us']:.1f}" if "solver_median_us" in c else "-"
        lines.append(
            f"{c['problem']:<16}{c['method']:<14}{c['median_us']:>9.1f}"
            f"{c['shot_median_us']:>10.1f}{c['p99_us']:>9.1f}{c['max_us']:>9.1f}{solver:>9}"
            f"{c['ratio_vs_this_project']:>10.1f}{c['shot_ratio_vs_this_project']:>8.1f}"
            f"{c['p99_ratio_vs_this_project']:>7.1f}{c['cost']:>10.5g}"
            f"{c['exit_error_deg']:>10.4f}{c['peak_deviation_deg']:>10.3f}{err:>12}")
    backends = {c["method"]: c["backend"] for c in result["cases"] if "backend" in c}
    lines += [""] + [f"{m}: {b}" for m, b in backends.items()]
    lines += [f"timing: {result['timing']}", "", "targets:"]
    for t in result["targets"]:
        mark = "met" if t["met"] else "NOT met"
        lines.append(f"  {t['problem']:<16}{t['what']:<34}{t['target']:>10}"
                     f"{t['value']:>12.4g}  {mark}")
    return "\n".join(lines)
