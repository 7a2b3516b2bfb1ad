"""How the physical-limit OCP (:mod:`recoilctl.ocp.limit.single_shot_problem`, whose docstring
states it) is solved, and the pieces of it the station-keeping burst
(:mod:`recoilctl.ocp.limit.station_burst`) shares.

The transcription is :mod:`recoilctl.ocp.limit.transcription`: commands held per controller sample,
an RK4 step per output sample and 16 across each pulse. The peak :math:`s`, the exits and the
excursion :math:`r` are read at the output samples as the metrics read them, the exit
attitude interpolated linearly between them, and the excursion bounded in its perspective form
(:func:`bound_distance`); IPOPT solves the NLP on derivatives assembled
from the steps' (:mod:`recoilctl.ocp.limit.derivatives`).
"""

from __future__ import annotations

import time
from typing import Any, Callable, Sequence

import casadi as ca
import numpy as np

from recoilctl.ocp.limit.aim_error import bound_error, error_expression, error_of
from recoilctl.ocp.limit.derivatives import nlp_derivatives
from recoilctl.ocp.limit.single_shot_problem import (POSITION_STATES, TIME_DECIMALS, LimitProblem,
                                                     LimitSolution)
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.recoil.pulse import Pulse
from recoilctl.ocp.limit.transcription import (Shooting, ShootingGrid, TranscriptionSettings,
                                               multiple_shooting, shooting_grid)
from recoilctl.ocp.plants.trim import OperatingPoint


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


def bound_distance(opti: ca.Opti, moved: ca.MX, r: ca.MX) -> None:
    r"""Constrain every column :math:`m_j` of ``moved`` [m] to the distance ``r`` [m] (a
    variable bounded below by 0 and started above it), in the perspective form

    .. math:: \|m_j\|^2 / r \le r

    the same set as :math:`\|m_j\|^2 \le r^2` for :math:`r > 0`, convex, and with a
    gradient of order one where it binds (:math:`2 m_j / r` and :math:`-2` in :math:`r`). The
    squared form's gradient, :math:`2 m_j` and :math:`-2 r`, vanishes with the excursion: on
    the x500 study's rifle (:math:`r^* \approx 1` mm) its constraints are of order 1e-6 m²,
    their multipliers of order :math:`1 / (2 r)`, and IPOPT, its dual infeasibility at 1e10
    and its Hessian regularisation at 1e9 by the 17th iteration, left MUMPS a factorisation
    that did not return in minutes. The single shot, whose :math:`r` started at 0 where every
    squared bound has no gradient at all, took 508 iterations on the octo study (83 in this
    form, from 0.1 m) and on the hexa study ended in IPOPT's restoration failure after 2323
    (85 in this form, to a 0.531 deg peak).
    """
    opti.subject_to(ca.sum1(moved**2) / r <= r)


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
        opti.set_initial(r, 0.1)  # bound_distance divides by r
        for ts, (a, b) in zip(problem.shots, windows):
            inside = [grid.node(tj) for tj in outputs if a - 1e-12 <= tj <= b + 1e-12]
            bound_distance(opti, X[pos, inside] - ca.repmat(
                interpolated(X, grid, outputs, pos, ts), 1, len(inside)), r)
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
    (:mod:`recoilctl.ocp.limit.derivatives`); the wall time counts their building."""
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
        Disturbance per newton of recoil (:func:`recoilctl.ocp.recoil.mount.recoil_input`).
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
                           t_start=round(float(t_start), TIME_DECIMALS),
                           t_end=round(float(t_end), TIME_DECIMALS), rate_hz=float(rate_hz),
                           pre_window=pre_window, **options)
    return solve_limit(model, op, problem, settings=settings, initial=initial)
