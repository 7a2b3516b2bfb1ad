r"""What the physical-limit optimal-control problem is: the best any controller could do.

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
leaves free to hold position) or bounded by :math:`\bar r` (``excursion_bound_m``: each
bound gives one point of the trade between holding the aim and holding position); the small
effort term keeps the commands at trim where nothing else asks anything of them. The horizon
starts at trim at the last controller sample before the first window opens (nothing earlier
is judged). :math:`\theta` is the plant's aim angle
(:attr:`~recoilctl.ocp.plants.model.PlantModel.aim`: the pitch, or on ``planar6dof`` the sprung
launcher's angle). On a three-axis plant (``quad3d``) :math:`|\theta - \theta_{aim}|` is the
angle between the barrel direction and the aim, from the Euler angles
(:mod:`recoilctl.ocp.limit.aim_error`), and the excursion is in three dimensions.

The problem and its solution are stated here; :mod:`recoilctl.ocp.limit.single_shot` transcribes and
solves it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from recoilctl.ocp.recoil.pulse import Pulse
from recoilctl.ocp.plants.signals import Signal, index_of

POSITION_STATES = ("x", "y", "z")
"""Position states whose excursion the problem measures (as ``validate.metrics`` does)."""

TIME_DECIMALS = 12
"""Decimals a time is rounded to [s], so that the same instant reached two ways is one node."""


def output_times(t_start: float, t_end: float, output_dt: float) -> np.ndarray:
    """The simulator's output times (every ``output_dt`` from 0) in ``[t_start, t_end]`` [s]:
    where the metrics judge a response."""
    n = int(np.floor(t_end / output_dt + 1e-9))
    t = np.round(np.arange(n + 1) * output_dt, TIME_DECIMALS)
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
        Disturbance per newton of recoil :math:`b`
        (:func:`recoilctl.ocp.recoil.mount.recoil_input`).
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

