"""The preview MPC at run time: pick the sample's precomputed phase, solve, fall back.

A step (:meth:`MPCController.step`) looks up the phase of its sample, evaluates the phase's
unconstrained minimiser (an affine law of the measured state and the previous command) and,
when a bound is active, solves the phase's box QP by DAQP's dual active-set method (one
``daqp.Model`` per phase, set up on first use), warm-started from the previous sample's
active set; ``recoilctl bench codegen`` measured it faster than the project's own dense
active-set method (:mod:`recoilctl.design.mpc.box_qp`, which the generated C carries). Problems
with attitude bounds, the sparse formulation and active-set failures go to the phase's OSQP
instance, warm-started from the shifted previous solution; when OSQP fails, times out or
reports anything but *solved*, the step applies the LQR fallback and counts it.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Mapping

import daqp
import numpy as np
import osqp

from recoilctl.design.controller import Controller
from recoilctl.design.gains import Gain, GainTable
from recoilctl.design.mpc.low_rank import RankUpdates
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.design.mpc.qp import PreviewQP, QPForm
from recoilctl.design.mpc.schedule import Phase
from recoilctl.ocp.plants.signals import Signal, names
from recoilctl.ocp.plants.trim import OperatingPoint

_OSQP_SOLVED = 1
_FEASIBILITY_TOL = 1e-9
DAQP_SETTINGS = {"primal_tol": 1e-10}
"""DAQP's settings over its defaults: its primal tolerance tighter than the box slack."""
_DAQP_UPPER, _DAQP_LOWER = 1, 3  # sense: ACTIVE, ACTIVE | LOWER


def linear_terms(form: QPForm, w: np.ndarray, f: np.ndarray, scale: float
                 ) -> tuple[np.ndarray, np.ndarray]:
    """A phase's linear term :math:`q = Q_s s + q_c`: :math:`Q_s` (the map from
    :math:`s = (x_0, \\tilde u_{-1})`) and :math:`q_c` (its disturbance ``w`` and rows'
    offsets ``f``), scaled by the cost scale."""
    return (scale * np.hstack([form.q_x, form.q_u]),
            scale * (form.q_w @ w.ravel() + form.q_f @ f))


class PhaseSolver:
    """One phase's QP, set up once: affine vector maps, OSQP instance (on first use) and,
    condensed, the dense Hessian, its inverse and the unconstrained law :math:`U = M s + m`.

    ``inverse`` is ``(H^-1, M, m)`` of a condensed phase, from the rank updates of
    :mod:`recoilctl.design.mpc.low_rank`.
    """

    def __init__(self, form: QPForm, w: np.ndarray, f: np.ndarray, *, scale: float,
                 settings: Mapping[str, Any],
                 inverse: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None):
        wv = w.ravel()
        self.q_s, self.q_c = linear_terms(form, w, f, scale)
        self.l_x, self.l_c = form.l_x, form.l0 + form.l_w @ wv
        self.u_x, self.u_c = form.u_x, form.u0 + form.u_w @ wv
        self.fixed_bounds = not (np.any(form.l_x) or np.any(form.u_x))
        self.first, self.n_inputs = form.first_input, form.inputs.stop - form.inputs.start
        scaled = scale * form.P
        self._osqp_setup = dict(P=scaled, q=self.q_c, A=form.A, l=self.l_c, u=self.u_c,
                                **settings)
        self._osqp: osqp.OSQP | None = None
        self.dense = inverse is not None
        if inverse is not None:
            upper = scaled.toarray()
            self.hess = upper + np.triu(upper, 1).T
            self.hess_inv = inverse[0]
            self.law = inverse[1:]
            # Condensed rows are the box on U, then the state constraints.
            self.rows = form.A[self.n_inputs:].toarray()
        self._daqp: Any = None

    @property
    def solver(self) -> osqp.OSQP:
        """The phase's OSQP instance, set up on first use (most phases of a condensed MPC
        never need it)."""
        if self._osqp is None:
            self._osqp = osqp.OSQP()
            self._osqp.setup(**self._osqp_setup)
        return self._osqp

    def solve_box(self, q: np.ndarray, upper: np.ndarray, lower: np.ndarray, *,
                  max_iter: int) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """The box QP :math:`\\min \\tfrac12 U^T H U + q^T U`, :math:`l \\le U \\le u` by
        DAQP, warm-started from the bounds guessed active (``upper``, ``lower``); the
        minimiser and its active bounds, or None when DAQP fails or takes more than
        ``max_iter`` iterations."""
        n = self.n_inputs
        if self._daqp is None:
            self._daqp = daqp.Model()
            self._daqp.setup(self.hess, q, np.zeros((0, n)), self.u_c[:n], self.l_c[:n],
                             np.zeros(n, dtype=np.int32))
            self._daqp.settings = dict(self._daqp.settings, **DAQP_SETTINGS)
        settings = self._daqp.settings
        if settings["iter_limit"] != max_iter:
            self._daqp.settings = dict(settings, iter_limit=max_iter)
        sense = np.where(upper, _DAQP_UPPER, np.where(lower, _DAQP_LOWER, 0)).astype(np.int32)
        self._daqp.update(f=q, sense=sense)
        u, _, flag, info = self._daqp.solve()
        if flag <= 0 or not np.all(np.isfinite(u)):
            return None
        lam = np.asarray(info["lam"])
        return np.asarray(u, dtype=float), lam > 0, lam < 0


@dataclass(frozen=True)
class MPCSolverData:
    """Everything :meth:`MPCController.step` reads, as plain values (copies).

    Parameters
    ----------
    phases : tuple of PhaseSolver
        The precomputed QP of each phase.
    phase_keys : tuple of Phase
        Each phase's shots in view, ``((p, profile), ...)`` (:mod:`recoilctl.design.mpc.schedule`).
    shot_delays : tuple of float
        Each profile's commanded trigger time into its sample interval [s].
    first_sample, phase_of : int, numpy.ndarray
        The phase of samples ``first_sample + i`` is ``phase_of[i]`` (0 elsewhere).
    x_trim, u_trim, scale_u : numpy.ndarray
        Trim state and command, and the QP's input scale :math:`s_u`.
    fallback : numpy.ndarray
        The LQR fallback gain.
    u_lb, u_ub : numpy.ndarray
        The command bounds [control units].
    shift : numpy.ndarray
        Index array moving an active set one sample on (the warm start).
    active_set_iterations : int
        Cap of the dense active-set method.
    rank_updates : RankUpdates or None
        The condensed phases as rank updates of phase 0 (:mod:`recoilctl.design.mpc.low_rank`).
    """

    phases: tuple[PhaseSolver, ...]
    phase_keys: tuple[Phase, ...]
    shot_delays: tuple[float, ...]
    first_sample: int
    phase_of: np.ndarray
    x_trim: np.ndarray
    u_trim: np.ndarray
    scale_u: np.ndarray
    fallback: np.ndarray
    u_lb: np.ndarray
    u_ub: np.ndarray
    shift: np.ndarray
    active_set_iterations: int
    rank_updates: RankUpdates | None


class MPCController(Controller):
    """Preview MPC (module docstring) with its precomputed phases and the LQR fallback.

    The internal state is the previous command, the :math:`u_{-1}` of the rate penalty.
    """

    def __init__(self, *, rate_hz: float, model: PlantModel, op: OperatingPoint,
                 phases: list[PhaseSolver],
                 problems: list[tuple[PreviewQP, np.ndarray, np.ndarray]], phase_of: np.ndarray,
                 first_sample: int, scale_u: np.ndarray, fallback: np.ndarray,
                 bounds: tuple[np.ndarray, np.ndarray], shift: tuple[np.ndarray, np.ndarray],
                 active_set_iterations: int, table: dict[str, Any],
                 rank_updates: RankUpdates | None = None, phase_keys: tuple[Phase, ...] = (),
                 shot_delays: tuple[float, ...] = ()):
        self._u_trim = np.asarray(op.u, dtype=float)
        self._phase_keys = phase_keys
        self._shot_delays = shot_delays
        internal = tuple(Signal(f"{c.name}_prev", c.unit, f"previous command {c.name}")
                         for c in model.controls)
        super().__init__(kind="mpc", rate_hz=rate_hz, states=model.states,
                         controls=model.controls, internal_states=internal,
                         attitude_states=model.aim)
        self.operating_point = op
        self._x_trim = np.asarray(op.x, dtype=float)
        state = names(model.states)
        self._aim_trim = np.array([self._x_trim[state.index(a)] for a in model.aim])
        self._phases = phases
        self._problems = problems
        self._phase_of = phase_of
        self._first_sample = first_sample
        self._scale_u = scale_u
        self._fallback = fallback
        self._u_lb, self._u_ub = bounds
        self._shift_z, self._shift_y = shift
        self._active_set_iterations = active_set_iterations
        self._rank_updates = rank_updates
        self._table = table
        self._nu = model.nu
        self._reset_stats()

    def _reset_stats(self) -> None:
        self._times_ns: list[int] = []
        self._counts = {"active_set_solves": 0, "osqp_solves": 0, "fallbacks": 0}
        self._fallback_status: dict[str, int] = {}
        self._warm: tuple[np.ndarray, np.ndarray | None] | None = None
        self._active: tuple[np.ndarray, np.ndarray] | None = None

    def initial_internal(self) -> np.ndarray:
        """The trim command: the loop starts from hover."""
        return self._u_trim.copy()

    def reset(self) -> None:
        """Trim command as previous command; statistics and warm starts cleared."""
        super().reset()
        self._reset_stats()

    def phase(self, t: float) -> int:
        """Index of the precomputed QP used at time ``t`` [s] (0: no shot in view)."""
        k = int(round(t * self.rate_hz)) - self._first_sample
        return int(self._phase_of[k]) if 0 <= k < len(self._phase_of) else 0

    def solver_data(self) -> MPCSolverData:
        """What a step reads, for code generators (:mod:`recoilctl.design.mpc.mpc_c`)."""
        return MPCSolverData(
            phases=tuple(self._phases), phase_keys=self._phase_keys,
            shot_delays=self._shot_delays, first_sample=self._first_sample,
            phase_of=self._phase_of.copy(), x_trim=self._x_trim.copy(),
            u_trim=self._u_trim.copy(), scale_u=self._scale_u.copy(),
            fallback=self._fallback.copy(), u_lb=self._u_lb.copy(), u_ub=self._u_ub.copy(),
            shift=self._shift_z.copy(), active_set_iterations=self._active_set_iterations,
            rank_updates=self._rank_updates)

    def horizon_problem(self, t: float) -> tuple[PreviewQP, np.ndarray, np.ndarray]:
        """The problem solved at ``t`` [s]: ``(qp, w, f)`` of :mod:`recoilctl.design.mpc.qp`.

        Its inputs are scaled, :math:`\\tilde u = (u - u^*) / s_u` with :math:`s_u` the
        gain table's ``input_scale``; its parameters at a sample are
        :math:`x_0 = x - x^*` and :math:`\\tilde u_{-1} = (z - u^*) / s_u`.
        """
        return self._problems[self.phase(t)]

    def step(self, t: float, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Command for the sample at ``t`` [s]; ``z`` is the previous command."""
        start = time.perf_counter_ns()
        ph = self._phases[self.phase(t)]
        dx = x - self._x_trim
        s = np.concatenate([dx, (z - self._u_trim) / self._scale_u])
        u_s = self._dense(ph, s, dx) if ph.dense else None
        if u_s is None:
            u_s = self._osqp(ph, s, dx)
        u = (self._u_trim + self._scale_u * u_s if u_s is not None
             else np.clip(self._u_trim - self._fallback @ dx, self._u_lb, self._u_ub))
        self._times_ns.append(time.perf_counter_ns() - start)
        return u, u.copy()

    def _dense(self, ph: PhaseSolver, s: np.ndarray, dx: np.ndarray) -> np.ndarray | None:
        """The unconstrained minimiser if it is feasible, else the box QP by the active-set
        method from the previous active set; None when neither applies."""
        n = ph.n_inputs
        cand = ph.law[0] @ s + ph.law[1]
        lb, ub = ph.l_c[:n], ph.u_c[:n]
        inside = bool((cand >= lb - _FEASIBILITY_TOL).all()
                      and (cand <= ub + _FEASIBILITY_TOL).all())
        if len(ph.rows):
            rows = ph.rows @ cand
            inside = inside and bool((rows >= ph.l_c[n:] + ph.l_x[n:] @ dx
                                      - _FEASIBILITY_TOL).all()
                                     and (rows <= ph.u_c[n:] + ph.u_x[n:] @ dx
                                          + _FEASIBILITY_TOL).all())
        if inside:
            self._warm, self._active = (cand, None), None
            return cand[:self._nu]
        if len(ph.rows) or not self._active_set_iterations:
            return None
        if self._active is None:
            upper, lower = cand > ub, cand < lb
        else:
            upper, lower = (a[self._shift_z] for a in self._active)
        self._counts["active_set_solves"] += 1
        # DAQP changes one bound per iteration where box_qp changed a block: the budget is
        # box_qp's, its primal-dual cap plus its primal method's 4 n.
        res = ph.solve_box(ph.q_s @ s + ph.q_c, upper, lower,
                           max_iter=self._active_set_iterations + 4 * n)
        self._active = res[1:] if res is not None else None
        if res is None:
            return None
        self._warm = (res[0], None)
        return res[0][:self._nu]

    def _osqp(self, ph: PhaseSolver, s: np.ndarray, dx: np.ndarray) -> np.ndarray | None:
        """The phase's QP by OSQP from the shifted previous solution; None if it fails."""
        self._counts["osqp_solves"] += 1
        q = ph.q_s @ s + ph.q_c
        if ph.fixed_bounds:
            ph.solver.update(q=q)
        else:
            ph.solver.update(q=q, l=ph.l_c + ph.l_x @ dx, u=ph.u_c + ph.u_x @ dx)
        if self._warm is not None and len(self._warm[0]) == len(self._shift_z):
            z_prev, y_prev = self._warm
            y0 = y_prev[self._shift_y] if y_prev is not None else np.zeros(len(self._shift_y))
            ph.solver.warm_start(x=z_prev[self._shift_z], y=y0)
        else:
            # From zero, not from OSQP's own last solution: after a reset that was another
            # run's, and a campaign's worlds must not depend on which flew before them.
            ph.solver.warm_start(x=np.zeros(len(ph.q_c)), y=np.zeros(len(ph.l_c)))
        result = ph.solver.solve(raise_error=False)
        if result.info.status_val != _OSQP_SOLVED or not np.all(np.isfinite(result.x)):
            self._counts["fallbacks"] += 1
            status = str(result.info.status)
            self._fallback_status[status] = self._fallback_status.get(status, 0) + 1
            self._warm = self._active = None
            return None
        self._warm = (result.x, result.y)
        return result.x[ph.first]

    def stats(self) -> dict[str, Any]:
        """Steps, QP solves by method, LQR fallbacks (by OSQP status) and step time [us].

        The step time is the whole :meth:`step`: phase lookup, the unconstrained law and,
        when a bound is active, the active-set or OSQP solve.
        """
        us = np.asarray(self._times_ns, dtype=float) / 1e3
        out: dict[str, Any] = {"steps": len(us), **self._counts,
                               "fallback_status": dict(self._fallback_status)}
        if len(us):
            out.update(solve_time_median_us=float(np.median(us)),
                       solve_time_p99_us=float(np.percentile(us, 99)),
                       solve_time_max_us=float(us.max()))
        return out

    def attitude_command(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The trim attitude [rad]: the MPC aims where it was linearised."""
        return self._aim_trim.copy()

    def gain_table(self) -> GainTable:
        """The LQR fallback gain as ``K_fallback[control,state]``; weights, horizon, bounds
        and the QP's matrices (sampled model, weights, terminal weight, shot profiles) in
        ``extra``."""
        rows = tuple(Gain(f"K_fallback[{c.name},{s.name}]", float(self._fallback[i, j]),
                          f"{c.unit}/({s.unit})", f"deviation of {s.name} from trim "
                          "(LQR fallback)")
                     for i, c in enumerate(self.controls) for j, s in enumerate(self.states))
        return GainTable(kind="mpc", rate_hz=self.rate_hz, gains=rows,
                         operating_point=self.operating_point.as_dict(),
                         extra=dict(self._table))
