r"""The physical-limit optimal-control problem: the best any controller could do.

Knowing the whole shot sequence (commanded = actual trigger times), an open-loop optimal
control on the nonlinear plant, under the plant's actuator bounds and with the controller's
own sample rate and zero-order hold, minimises the aim measure the metrics judge every design
by (:mod:`recoilctl.validate.metrics`):

.. math::
    \min_{u_0..u_{K-1},\,s,\,r}\;& \tfrac{180}{\pi} s + w_p r
        + w_u \int \big\|(u - u^*) / (u_\max - u_\min)\big\|^2 dt \\
    \text{s.t.}\;& |\theta(t_j) - \theta_{aim}| \le s
        \quad \forall t_j \in \textstyle\bigcup_i W_i \\
    & |\theta(t^e_i) - \theta_{aim}| \le \epsilon_e, \quad t^e_i = t_i + T \\
    & \|p(t_j) - p(t_i)\| \le r \;(\le \bar r) \quad \forall t_j \in W_i \\
    & \dot x = f(x, u, b R(t), p),\; x(t_0) = x^*,\; u_\min \le u_k \le u_\max

The :math:`t_j` are the output samples (every ``output_dt`` from 0 s) and :math:`W_i` the
metrics' per-shot windows, which open ``pre_window`` before each shot, so :math:`s` is the
metrics' ``peak_deviation_deg`` (in rad); the exit attitude at :math:`t^e_i` (pulse end) is
interpolated linearly between output samples, as the metrics' ``exit_error_deg`` is, and
:math:`r` is their ``peak_position_excursion_m`` (position :math:`p` from its value at the
shot). The primary term is the peak; the exit error is a constraint; the excursion is a small
secondary term (with the default :math:`w_p` = 0.05 deg/m it uses whatever tilt the peak
leaves free to hold position) or, for the aim/position Pareto front, bounded by
:math:`\bar r`; the small effort term keeps the commands at trim where nothing else asks
anything of them. The horizon starts at trim at the last controller sample before the first
window opens (nothing earlier is judged) and the transcription is
:mod:`recoilctl.ocp.transcription`: commands held per controller sample, an RK4 step per
output sample and 16 across each pulse. :math:`\theta` is the plant's aim angle
(:attr:`~recoilctl.ocp.model.PlantModel.aim`: the pitch, or on ``planar6dof`` the sprung
launcher's angle). On a three-axis plant (``quad3d``) :math:`|\theta - \theta_{aim}|` is the
angle between the barrel direction and the aim, from the Euler angles
(:mod:`recoilctl.ocp.aim_error`), and the excursion is in three dimensions.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import casadi as ca
import numpy as np

from recoilctl.ocp.aim_error import bound_error, error_expression, error_of
from recoilctl.ocp.derivatives import nlp_derivatives
from recoilctl.ocp.model import PlantModel
from recoilctl.ocp.recoil import Pulse
from recoilctl.ocp.signals import Signal, index_of
from recoilctl.ocp.transcription import (Shooting, ShootingGrid, TranscriptionSettings,
                                         multiple_shooting, shooting_grid)
from recoilctl.ocp.trim import OperatingPoint

POSITION_STATES = ("x", "y", "z")
"""Position states whose excursion the problem measures (as ``validate.metrics`` does)."""

_RESOLUTION = 12


def output_times(t_start: float, t_end: float, output_dt: float) -> np.ndarray:
    """The simulator's output times (every ``output_dt`` from 0) in ``[t_start, t_end]`` [s]:
    where the metrics judge a response."""
    n = int(np.floor(t_end / output_dt + 1e-9))
    t = np.round(np.arange(n + 1) * output_dt, _RESOLUTION)
    return t[(t >= t_start - 1e-12) & (t <= t_end + 1e-12)]


@dataclass(frozen=True)
class LimitProblem:
    """What the physical-limit OCP is (the module docstring gives the formulation).

    Parameters
    ----------
    shots : tuple of float
        Shot times, commanded = fired [s].
    pulse : Pulse
        Recoil pulse of every shot [N over s].
    recoil_input : numpy.ndarray
        Disturbance per newton of recoil :math:`b` (:func:`recoilctl.ocp.mount.recoil_input`).
    t_start, t_end : float
        Span [s]; the plant is at trim at ``t_start`` (a controller sample time).
    rate_hz : float
        Controller sample rate [Hz]: commands are held over each sample.
    pre_window : float
        How long before each shot its judging window opens [s].
    output_dt : float
        Spacing of the output samples the measures are taken at [s].
    aim : float or tuple of float
        Aimed attitude :math:`\\theta_{aim}` [rad]: the aim angle, or the Euler angles of the
        aim on a three-axis plant (a float there stands for all three).
    exit_tol_deg : float or None
        Bound :math:`\\epsilon_e` on every shot's exit pointing error [deg]; None: free.
    excursion_bound_m : float or None
        Bound :math:`\\bar r` on every shot's peak position excursion [m]; None: free.
    position_weight : float
        :math:`w_p`, weight of the peak position excursion [deg/m].
    effort_weight : float
        :math:`w_u`, weight of the normalised control effort [deg/s].
    preview : bool
        ``False`` holds the commands at trim up to the first shot's sample (inclusive): the
        best a feedback-only design could do, knowing nothing before the kick (for a single
        shot; later shots are still known in advance).
    """

    shots: tuple[float, ...]
    pulse: Pulse
    recoil_input: np.ndarray
    t_start: float
    t_end: float
    rate_hz: float
    pre_window: float = 0.25
    output_dt: float = 1e-3
    aim: float | tuple[float, ...] = 0.0
    exit_tol_deg: float | None = 0.05
    excursion_bound_m: float | None = None
    position_weight: float = 0.05
    effort_weight: float = 0.01
    preview: bool = True

    def windows(self) -> list[tuple[float, float]]:
        """The metrics' per-shot windows :math:`W_i` [s] (no trigger delay: fired = commanded)."""
        out = []
        for i, ts in enumerate(self.shots):
            start = ts - self.pre_window if i == 0 else max(ts - self.pre_window,
                                                            self.shots[i - 1])
            end = (self.t_end if i + 1 == len(self.shots)
                   else max(self.shots[i + 1] - self.pre_window, ts + self.pulse.duration))
            out.append((start, min(end, self.t_end)))
        return out

    def outputs(self) -> np.ndarray:
        """Output sample times in ``[t_start, t_end]`` [s], on the simulator's grid from 0."""
        return output_times(self.t_start, self.t_end, self.output_dt)

    def as_dict(self) -> dict[str, Any]:
        """Plain data for JSON."""
        out = {k: v for k, v in vars(self).items() if k not in ("pulse", "recoil_input")}
        out["shots"] = list(self.shots)
        out["recoil_input"] = [float(v) for v in self.recoil_input]
        out["pulse"] = {"shape": self.pulse.shape, "impulse_Ns": self.pulse.impulse,
                        "duration_s": self.pulse.duration}
        return out


@dataclass(frozen=True)
class LimitSolution:
    """The optimal open-loop manoeuvre and how good it is.

    Parameters
    ----------
    problem : LimitProblem
        What was solved.
    states, controls : tuple of Signal
        Names and units of the columns of ``x`` and ``u``.
    t : numpy.ndarray
        Node times [s], ``(N + 1,)``.
    x : numpy.ndarray
        Node states, ``(N + 1, nx)``.
    t_u : numpy.ndarray
        Controller sample times [s], ``(K,)``.
    u : numpy.ndarray
        Commands held from each sample time to the next, ``(K, nu)``.
    trim_u : numpy.ndarray
        Trim command (what the replay holds before ``t_start``).
    peak_deviation_deg : float
        Worst :math:`|\\theta - \\theta_{aim}|` at the output samples of the windows [deg].
    exit_error_deg : float
        Worst shot's exit pointing error [deg].
    peak_position_excursion_m : float
        Worst shot's peak position excursion from its shot-time position [m].
    objective : float
        Optimal cost [deg].
    status : str
        IPOPT's return status.
    success : bool
        Whether IPOPT converged.
    iterations : int
        IPOPT iterations.
    solve_time_s : float
        Wall time of the solve [s].
    """

    problem: LimitProblem
    states: tuple[Signal, ...]
    controls: tuple[Signal, ...]
    t: np.ndarray
    x: np.ndarray
    t_u: np.ndarray
    u: np.ndarray
    trim_u: np.ndarray
    peak_deviation_deg: float
    exit_error_deg: float
    peak_position_excursion_m: float
    objective: float
    status: str
    success: bool
    iterations: int
    solve_time_s: float

    def state(self, name: str) -> np.ndarray:
        """Node series of the state called ``name``."""
        return self.x[:, index_of(self.states, name)]

    def lead_time_s(self, fraction: float = 0.05) -> float:
        """How long before the first shot the commands leave trim [s].

        The first sample whose :math:`\\|u_k - u^*\\|_\\infty` exceeds ``fraction`` of its
        largest value over the solution; 0 if that is at or after the shot.
        """
        dev = np.max(np.abs(self.u - self.trim_u), axis=1)
        if not np.any(dev > 0):
            return 0.0
        first = self.t_u[int(np.argmax(dev > fraction * np.max(dev)))]
        return max(0.0, float(self.problem.shots[0] - first))

    def as_dict(self) -> dict[str, Any]:
        """Plain data for JSON: the figures of merit, solver report, problem and trajectories."""
        return {"peak_deviation_deg": self.peak_deviation_deg,
                "exit_error_deg": self.exit_error_deg,
                "peak_position_excursion_m": self.peak_position_excursion_m,
                "lead_time_s": self.lead_time_s(), "objective": self.objective,
                "status": self.status, "success": self.success,
                "iterations": self.iterations, "solve_time_s": self.solve_time_s,
                "problem": self.problem.as_dict(),
                "t_s": self.t.tolist(),
                "x": {s.name: col.tolist() for s, col in zip(self.states, self.x.T)},
                "t_u_s": self.t_u.tolist(),
                "u": {s.name: col.tolist() for s, col in zip(self.controls, self.u.T)}}


def interp_weights(times: np.ndarray, at: float) -> list[tuple[float, float]]:
    """``np.interp`` at ``at`` as (time, weight) pairs over the bracketing samples."""
    j = int(np.clip(np.searchsorted(times, at, side="right") - 1, 0, len(times) - 2))
    w = float(np.clip((at - times[j]) / (times[j + 1] - times[j]), 0.0, 1.0))
    return [(times[j], 1.0 - w), (times[j + 1], w)]


def interpolated(X: ca.MX, grid: ShootingGrid, outputs: np.ndarray, rows: int | list[int],
                 at: float) -> ca.MX:
    """Node states ``rows`` of ``X`` at time ``at`` [s], linearly between the bracketing
    output samples (as the metrics read the exit attitude)."""
    return sum(w * X[rows, grid.node(tj)] for tj, w in interp_weights(outputs, at))


def effort(model: PlantModel, op: OperatingPoint, sh: Shooting, t_end: float) -> ca.MX:
    """Normalised control effort :math:`\\int \\|(u - u^*) / (u_\\max - u_\\min)\\|^2 dt` [s]
    of the held commands up to ``t_end``."""
    span = np.asarray(model.u_max, float) - np.asarray(model.u_min, float)
    held = np.diff(np.append(sh.grid.samples, t_end))
    n = sh.U.shape[1]
    du = (sh.U - ca.repmat(ca.DM(op.u), 1, n)) / ca.repmat(ca.DM(span), 1, n)
    return ca.sum2(ca.sum1(du**2) * ca.DM(held).T)


def _build(opti: ca.Opti, model: PlantModel, op: OperatingPoint, problem: LimitProblem,
           settings: TranscriptionSettings) -> tuple[Shooting, dict[str, ca.MX]]:
    """Add the transcription, measures and objective of ``problem`` to ``opti``."""
    outputs = problem.outputs()
    grid = shooting_grid(problem.t_start, problem.t_end, rate_hz=problem.rate_hz,
                         fired=problem.shots, pulse=problem.pulse, extra=outputs,
                         settings=settings)
    sh = multiple_shooting(opti, model, grid, x0=op.x, pulse=problem.pulse,
                           recoil_input=problem.recoil_input)
    X, U = sh.X, sh.U

    att = [model.state_index(a) for a in model.aim]
    aim = np.broadcast_to(np.asarray(problem.aim, dtype=float), (len(att),))
    windows = problem.windows()
    judged = outputs[(outputs >= windows[0][0] - 1e-12) & (outputs <= windows[-1][1] + 1e-12)]
    s = opti.variable()
    opti.subject_to(s >= 0)
    # Away from 0, where the three-axis bound 2 (1 - cos s) has no slope in s.
    opti.set_initial(s, np.radians(1.0))
    err = bound_error(opti, model, X[att, [grid.node(tj) for tj in judged]], aim, s)
    exits = ca.horzcat(*[interpolated(X, grid, outputs, att, ts + problem.pulse.duration)
                         for ts in problem.shots])
    if problem.exit_tol_deg is not None:
        exits = bound_error(opti, model, exits, aim, np.radians(problem.exit_tol_deg))
    else:
        exits = error_expression(model, exits, aim)
    objective = np.degrees(1.0) * s
    if problem.position_weight > 0 or problem.excursion_bound_m is not None:
        pos = [model.state_index(p) for p in POSITION_STATES if p in model.state_names()]
        r = opti.variable()
        opti.subject_to(r >= 0)
        for ts, (a, b) in zip(problem.shots, windows):
            inside = [grid.node(tj) for tj in outputs if a - 1e-12 <= tj <= b + 1e-12]
            moved = X[pos, inside] - ca.repmat(interpolated(X, grid, outputs, pos, ts), 1,
                                         len(inside))
            opti.subject_to(ca.sum1(moved**2) <= r**2)
        if problem.excursion_bound_m is not None:
            opti.subject_to(r <= problem.excursion_bound_m)
        objective += problem.position_weight * r
    if not problem.preview:
        frozen = np.flatnonzero(grid.samples <= problem.shots[0] + 1e-12).tolist()
        opti.subject_to(U[:, frozen] == ca.repmat(ca.DM(op.u), 1, len(frozen)))
    objective += problem.effort_weight * effort(model, op, sh, problem.t_end)
    opti.minimize(objective)
    return sh, {"objective": objective, "exits": exits, "judged": err}


def _excursion(model: PlantModel, problem: LimitProblem, t: np.ndarray, x: np.ndarray
               ) -> float:
    """Worst shot's peak position excursion from its shot-time position at the outputs [m]."""
    outputs = problem.outputs()
    rows = np.searchsorted(t, outputs - 1e-9)
    pos = x[np.ix_(rows, [model.state_index(p) for p in POSITION_STATES
                          if p in model.state_names()])]
    worst = 0.0
    for ts, (a, b) in zip(problem.shots, problem.windows()):
        ref = np.array([np.interp(ts, outputs, col) for col in pos.T])
        inside = (outputs >= a - 1e-12) & (outputs <= b + 1e-12)
        worst = max(worst, float(np.max(np.linalg.norm(pos[inside] - ref, axis=1))))
    return worst


def initial_guess(opti: ca.Opti, sh: Shooting, op: OperatingPoint,
                  initial: LimitSolution | None = None) -> None:
    """Start from trim, or from an earlier solution interpolated onto this grid."""
    if initial is None:
        opti.set_initial(sh.X, np.repeat(np.asarray(op.x)[:, None], sh.grid.n + 1, axis=1))
        opti.set_initial(sh.U, np.repeat(np.asarray(op.u)[:, None], len(sh.grid.samples),
                                         axis=1))
        return
    opti.set_initial(sh.X, np.vstack([np.interp(sh.grid.t, initial.t, col)
                                      for col in initial.x.T]))
    k = np.clip(np.searchsorted(initial.t_u, sh.grid.samples + 1e-9, side="right") - 1, 0, None)
    opti.set_initial(sh.U, initial.u[k].T)


def solve_ipopt(opti: ca.Opti, sh: Shooting, settings: TranscriptionSettings
                ) -> tuple[Callable[[Any], Any], float, dict[str, Any]]:
    """Solve ``opti``, ``sh`` transcribed into it, with IPOPT: ``(value, wall time [s],
    IPOPT's statistics)``, where ``value`` reads the optimum, or the last iterate when IPOPT
    did not converge. The derivatives are assembled from the steps'
    (:mod:`recoilctl.ocp.derivatives`); the wall time counts their building."""
    start = time.perf_counter()
    opti.solver("ipopt", {**settings.ipopt_options(), "expand": False,
                          **nlp_derivatives(opti, sh)})
    try:
        value = opti.solve().value
    except RuntimeError:
        value = opti.debug.value
    return value, time.perf_counter() - start, opti.stats()


def solve_limit(model: PlantModel, op: OperatingPoint, problem: LimitProblem, *,
                settings: TranscriptionSettings = TranscriptionSettings(),
                initial: LimitSolution | None = None) -> LimitSolution:
    """Transcribe and solve ``problem`` with IPOPT (see the module docstring).

    Parameters
    ----------
    model : PlantModel
        Nonlinear plant: one aim angle (:attr:`PlantModel.aim`, ``theta``; the sprung
        launcher's ``phi`` on ``planar6dof``) or the Euler angles (``quad3d``).
    op : OperatingPoint
        Trim: the initial state and the command the replay holds outside the span.
    problem : LimitProblem
        What to solve.
    settings : TranscriptionSettings
        Discretisation and solver options.
    initial : LimitSolution, optional
        Warm start (interpolated onto this problem's grid).

    Returns
    -------
    LimitSolution
        With ``success=False`` (and the last iterate) if IPOPT did not converge.
    """
    opti = ca.Opti()
    sh, parts = _build(opti, model, op, problem, settings)
    initial_guess(opti, sh, op, initial)
    value, elapsed, stats = solve_ipopt(opti, sh, settings)
    x = np.asarray(value(sh.X)).reshape(model.nx, -1).T
    # IPOPT meets the actuator bounds to its tolerance (~1e-8 of their range, scaled): the
    # commands a replay holds are the bounded ones.
    u = np.clip(np.asarray(value(sh.U)).reshape(model.nu, -1).T, model.u_min, model.u_max)
    exits = error_of(model, value(parts["exits"]))
    judged = error_of(model, value(parts["judged"]))
    return LimitSolution(
        problem=problem, states=model.states, controls=model.controls, t=sh.grid.t, x=x,
        t_u=sh.grid.samples, u=u, trim_u=np.asarray(op.u, dtype=float),
        peak_deviation_deg=float(np.degrees(judged.max())),
        exit_error_deg=float(np.degrees(exits.max())),
        peak_position_excursion_m=_excursion(model, problem, sh.grid.t, x),
        objective=float(value(parts["objective"])), status=str(stats["return_status"]),
        success=bool(stats["success"]), iterations=int(stats["iter_count"]),
        solve_time_s=elapsed)


def physical_limit(model: PlantModel, op: OperatingPoint, *, pulse: Pulse,
                   recoil_input: np.ndarray, shots: Sequence[float], t_end: float,
                   rate_hz: float, pre_window: float = 0.25, t_start: float | None = None,
                   settings: TranscriptionSettings = TranscriptionSettings(),
                   initial: LimitSolution | None = None, **options: Any) -> LimitSolution:
    """The physical-limit manoeuvre around known shots (the yardstick every design is held to).

    Parameters
    ----------
    model : PlantModel
        Nonlinear plant (planar or three-axis) with its actuator bounds and motor-lag states.
    op : OperatingPoint
        Hover trim, the initial state.
    pulse : Pulse
        Recoil pulse [N over s].
    recoil_input : numpy.ndarray
        Disturbance per newton of recoil (:func:`recoilctl.ocp.mount.recoil_input`).
    shots : sequence of float
        Shot times [s], increasing.
    t_end : float
        End of the horizon and of the last shot's window [s].
    rate_hz : float
        Controller sample rate [Hz].
    pre_window : float
        How long before each shot its window opens [s].
    t_start : float, optional
        Start of the horizon [s]; default the last sample at or before the first window
        opens (nothing before the window is judged, so nothing there helps).
    settings : TranscriptionSettings
        Discretisation and solver options.
    initial : LimitSolution, optional
        Warm start.
    **options
        Further :class:`LimitProblem` fields (``exit_tol_deg``, ``excursion_bound_m``,
        ``position_weight``, ``effort_weight``, ``aim``, ``output_dt``, ``preview``).

    Returns
    -------
    LimitSolution
        The optimum (formulation in the module docstring), ``success=False`` if IPOPT failed.

    Raises
    ------
    ValueError
        For shots out of order or a ``t_start`` off the sample grid.
    """
    shots = tuple(float(t) for t in shots)
    if not shots or any(b <= a for a, b in zip(shots, shots[1:])):
        raise ValueError(f"shots must be a non-empty increasing sequence (got {shots!r})")
    if t_start is None:
        t_start = max(0.0, np.floor((shots[0] - pre_window) * rate_hz + 1e-9) / rate_hz)
    problem = LimitProblem(shots=shots, pulse=pulse, recoil_input=np.asarray(recoil_input),
                           t_start=round(float(t_start), _RESOLUTION),
                           t_end=round(float(t_end), _RESOLUTION), rate_hz=float(rate_hz),
                           pre_window=pre_window, **options)
    return solve_limit(model, op, problem, settings=settings, initial=initial)


@dataclass(frozen=True)
class FiringInterval:
    """The shortest interval between two shots that the physical limit keeps on aim.

    Parameters
    ----------
    interval_s : float
        Shortest safe interval, a whole number of controller samples [s].
    pointing_tol_deg : float
        The tolerance on the peak attitude deviation over both shots' windows [deg].
    solution : LimitSolution
        The optimal two-shot manoeuvre at ``interval_s``.
    evaluations : tuple of tuple of float
        Every (interval [s], optimal peak deviation [deg]) evaluated, shortest first; the
        peak is ``inf`` where IPOPT failed.
    """

    interval_s: float
    pointing_tol_deg: float
    solution: LimitSolution
    evaluations: tuple[tuple[float, float], ...]

    @property
    def firing_rate_hz(self) -> float:
        """Shots per second at the shortest safe interval [1/s]."""
        return 1.0 / self.interval_s

    def as_dict(self) -> dict[str, Any]:
        """Plain data for JSON (the solution's figures of merit, not its trajectories)."""
        return {"interval_s": self.interval_s, "firing_rate_hz": self.firing_rate_hz,
                "pointing_tol_deg": self.pointing_tol_deg,
                "peak_deviation_deg": self.solution.peak_deviation_deg,
                "exit_error_deg": self.solution.exit_error_deg,
                "evaluations": [list(e) for e in self.evaluations]}


def shortest_interval(model: PlantModel, op: OperatingPoint, *, pointing_tol_deg: float,
                      pulse: Pulse, recoil_input: np.ndarray, rate_hz: float,
                      pre_window: float = 0.25, settle: float = 0.35,
                      shortest: float | None = None, longest: float = 0.5,
                      settings: TranscriptionSettings = TranscriptionSettings(),
                      **options: Any) -> FiringInterval:
    """Shortest interval between two shots for which the physical limit holds the aim.

    An interval :math:`\\Delta` is safe when the two-shot OCP (shots at :math:`t_1` and
    :math:`t_1 + \\Delta`, both exits within ``exit_tol_deg``) reaches a peak deviation over
    both windows :math:`P^*(\\Delta)` of at most ``pointing_tol_deg``:

    .. math:: \\Delta^* = \\min\\{\\Delta = k / f_s : P^*(\\Delta) \\le \\epsilon\\}

    A bound on the exit error and the attitude at the second shot alone would be met at any
    interval (the vehicle can arrive at the second shot on aim but spinning), so the whole
    burst's peak deviation is what is bounded. Both shots are on the controller's sample
    grid (the trigger synchronised with the controller clock, as in the default study): a
    shot between samples cannot have its counter-torque switched at the kick.

    :math:`P^*` is not monotone in :math:`\\Delta`: it dips to the one-shot limit where the
    first shot's braking stroke is also the second shot's pre-spin (about
    :math:`\\Delta\\omega / \\alpha`, the kick's rate over the largest pitch acceleration),
    rises while the rotors have to reverse in between, and returns to the one-shot limit
    once the vehicle can settle. So the search is a scan over whole samples upwards from
    ``shortest`` to the first safe interval, not a bisection.

    Parameters
    ----------
    model, op : PlantModel, OperatingPoint
        Plant and hover trim.
    pointing_tol_deg : float
        Tolerance :math:`\\epsilon` on the peak attitude deviation [deg].
    pulse, recoil_input
        Recoil pulse and its disturbance direction.
    rate_hz : float
        Controller sample rate :math:`f_s` [Hz]; the pulse must be shorter than a sample.
    pre_window : float
        Time from the start (trim) to the first shot, and window lead [s].
    settle : float
        Horizon after the second shot [s].
    shortest : float, optional
        Where the scan starts [s]; default one sample.
    longest : float
        Where it gives up [s].
    settings : TranscriptionSettings
        Discretisation and solver options.
    **options
        Further :class:`LimitProblem` fields; ``position_weight`` defaults to 0 (aim only).

    Raises
    ------
    ValueError
        If no interval up to ``longest`` is safe (e.g. the tolerance is below the one-shot
        limit).
    """
    if not pulse.duration < 1.0 / rate_hz:
        raise ValueError(f"the pulse ({pulse.duration:g} s) must be shorter than a sample")
    options.setdefault("position_weight", 0.0)
    t1 = np.ceil(pre_window * rate_hz - 1e-9) / rate_hz
    first = 1 if shortest is None else max(1, int(np.ceil(shortest * rate_hz - 1e-9)))
    evaluations: list[tuple[float, float]] = []
    for k in range(first, int(np.floor(longest * rate_hz + 1e-9)) + 1):
        interval = k / rate_hz
        sol = physical_limit(model, op, pulse=pulse, recoil_input=recoil_input,
                             shots=(t1, t1 + interval), t_end=t1 + interval + settle,
                             rate_hz=rate_hz, pre_window=pre_window, t_start=0.0,
                             settings=settings, **options)
        evaluations.append((interval, sol.peak_deviation_deg if sol.success else np.inf))
        if evaluations[-1][1] <= pointing_tol_deg:
            return FiringInterval(interval_s=interval, pointing_tol_deg=float(pointing_tol_deg),
                                  solution=sol, evaluations=tuple(evaluations))
    best = min(evaluations, key=lambda e: e[1], default=(None, np.inf))
    raise ValueError(f"no interval up to {longest:g} s is safe for {pointing_tol_deg:g} deg "
                     f"(best: {best[1]:.3g} deg at {best[0]} s)")


@dataclass(frozen=True)
class ParetoPoint:
    """One point of the aim-hold versus position-hold front.

    Parameters
    ----------
    excursion_bound_m : float or None
        The bound :math:`\\bar r` imposed [m]; None for the aim-only end.
    peak_deviation_deg : float
        Optimal peak attitude deviation [deg].
    peak_position_excursion_m : float
        Its peak position excursion [m].
    exit_error_deg : float
        Its worst exit pointing error [deg].
    success : bool
        Whether IPOPT converged.
    solution : LimitSolution
        The manoeuvre.
    """

    excursion_bound_m: float | None
    peak_deviation_deg: float
    peak_position_excursion_m: float
    exit_error_deg: float
    success: bool
    solution: LimitSolution

    def as_dict(self) -> dict[str, Any]:
        """Plain data for JSON (the figures of merit)."""
        return {"excursion_bound_m": self.excursion_bound_m,
                "peak_deviation_deg": self.peak_deviation_deg,
                "peak_position_excursion_m": self.peak_position_excursion_m,
                "exit_error_deg": self.exit_error_deg, "success": self.success}


def pareto_aim_vs_position(model: PlantModel, op: OperatingPoint, *, pulse: Pulse,
                           recoil_input: np.ndarray, shots: Sequence[float], t_end: float,
                           rate_hz: float, bounds_m: Sequence[float] | None = None,
                           fractions: Sequence[float] = (0.8, 0.6, 0.4, 0.2),
                           settings: TranscriptionSettings = TranscriptionSettings(),
                           **options: Any) -> tuple[ParetoPoint, ...]:
    """Pareto front of peak attitude deviation against peak position excursion.

    Epsilon-constraint method: the aim-only optimum (its excursion :math:`r_0`) first, then
    the peak deviation minimised under :math:`\\|p(t) - p(t_i)\\| \\le \\bar r` for each bound,
    each solve warm-started from the previous one.

    .. math:: P^*(\\bar r) = \\min\\{\\,s : r \\le \\bar r\\,\\}

    Parameters
    ----------
    model, op, pulse, recoil_input, shots, t_end, rate_hz
        As :func:`physical_limit`.
    bounds_m : sequence of float, optional
        Excursion bounds :math:`\\bar r` [m]; default ``fractions`` of :math:`r_0`.
    fractions : sequence of float
        Default bounds as fractions of :math:`r_0`.
    settings : TranscriptionSettings
        Discretisation and solver options.
    **options
        Further :func:`physical_limit` options.

    Returns
    -------
    tuple of ParetoPoint
        The aim-only end first, then one point per bound from the loosest to the tightest.
    """
    common = dict(pulse=pulse, recoil_input=recoil_input, shots=shots, t_end=t_end,
                  rate_hz=rate_hz, settings=settings, **options)
    sol = physical_limit(model, op, **common)
    points = [ParetoPoint(None, sol.peak_deviation_deg, sol.peak_position_excursion_m,
                          sol.exit_error_deg, sol.success, sol)]
    if bounds_m is None:
        bounds_m = [f * sol.peak_position_excursion_m for f in fractions]
    for bound in sorted(bounds_m, reverse=True):
        sol = physical_limit(model, op, excursion_bound_m=float(bound), initial=sol, **common)
        points.append(ParetoPoint(float(bound), sol.peak_deviation_deg,
                                  sol.peak_position_excursion_m, sol.exit_error_deg,
                                  sol.success, sol))
    return tuple(points)
