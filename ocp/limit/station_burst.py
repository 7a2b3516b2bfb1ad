r"""The physical limit of a burst that keeps station: the yardstick of the firing rate.

Where :mod:`recoilctl.ocp.limit.single_shot` asks how still the barrel can be held through a shot,
this problem asks what a station-keeping burst needs: :math:`n` known shots at :math:`t_i`,
every exit on aim, the vehicle back on its station and level enough, and nothing else asked
of the pointing between shots. On the nonlinear plant, with the controller's sample rate
and zero-order hold and the actuator bounds,

.. math::
    \min_{u_0..u_{K-1},\,r}\;& r + w_u \int \big\|(u - u^*) / (u_\max - u_\min)\big\|^2 dt \\
    \text{s.t.}\;& |\alpha(t^e_i) - \alpha_{aim}| \le \epsilon_e, \quad t^e_i = t_i + T \\
    & \|p(t_j) - p(t_0)\| \le r, \qquad |\theta(t_j)| \le \bar\theta
        \quad \forall t_j \\
    & |\alpha(t_f) - \alpha_{aim}| \le \epsilon_r,\qquad
      |\dot\alpha(t_f)| \le \dot\epsilon_r \\
    & \dot x = f(x, u, b R(t), p),\; x(t_0) = x^*,\; u_\min \le u_k \le u_\max

with :math:`|\alpha - \alpha_{aim}|` the pointing error (the aim angle's, or on a three-axis
plant the angle between the barrel and the aim, :mod:`recoilctl.ocp.limit.aim_error`),
:math:`|\theta|` the vehicle's tilt (:math:`\arccos(\cos\phi\cos\theta)` in three axes),
:math:`\dot\alpha` the aim angles' rates, :math:`p` the position states and :math:`t_j` the
nodes (every output sample). The exit attitude is interpolated linearly
between output samples, as the metrics do. The terminal conditions stand in for the
requirement that the vehicle settles after the burst: at the end of the horizon the aim is
within :math:`\epsilon_r` and still. The optimum :math:`r^*` is the smallest station
excursion any controller can keep through the burst under these bounds: the burst is
feasible for a station bound :math:`\bar r` when :math:`r^* \le \bar r`. The station bound
is imposed in its perspective form (:func:`~recoilctl.ocp.limit.single_shot.bound_distance`),
well scaled however small :math:`r^*` is: a light recoil's is a millimetre.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import casadi as ca
import numpy as np

from recoilctl.ocp.limit.aim_error import bound_error, bound_tilt, error_of, tilt_rad
from recoilctl.ocp.limit.single_shot import (bound_distance, effort, initial_guess, interpolated,
                                             solve_ipopt)
from recoilctl.ocp.limit.single_shot_problem import POSITION_STATES, output_times
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.recoil.pulse import Pulse
from recoilctl.ocp.limit.transcription import (TranscriptionSettings, multiple_shooting,
                                               shooting_grid)
from recoilctl.ocp.plants.trim import OperatingPoint

BURST_SETTINGS = TranscriptionSettings(mu_strategy="monotone", mu_init=1e-3,
                                       mumps_pivot_order=0)
"""IPOPT's settings for this problem: the monotone barrier from 1e-3, and MUMPS on the AMD
ordering. With the adaptive update IPOPT holds the barrier high for tens of iterations,
where the thousands of station bounds' barriers push :math:`r` and the effort up (the x500
study's 0.548 s burst: 104 iterations and 112 s, against 44 and 9 s monotone, to the same
optimum within 6e-4 relative; the default study's 0.296 s burst, 50 against 61, within 4e-6).
AMD halves MUMPS's time on these banded KKT systems against its automatic choice (the default
study's 0.296 s burst: 2.3 s against 4.2 s in the linear solves, the same iterates)."""

INSIDE = 1.0 - 1e-4
"""Each bound is imposed this fraction of its value, so that an optimum converged to IPOPT's
tolerance meets the bound itself when the figures are measured."""


@dataclass(frozen=True)
class StationBurst:
    """The optimum of a station-keeping burst (module docstring).

    Parameters
    ----------
    shots : tuple of float
        Shot times [s].
    station_excursion_m : float
        :math:`r^*` [m] at the nodes.
    exit_error_deg : float
        Worst exit error of the optimum [deg].
    max_tilt_deg : float
        Largest tilt [deg].
    status : str
        IPOPT's return status.
    success : bool
        Whether IPOPT converged.
    iterations : int
        IPOPT's iterations.
    solve_time_s : float
        Wall time [s].
    t : numpy.ndarray
        Node times [s].
    x : numpy.ndarray
        Node states ``(N + 1, nx)``.
    """

    shots: tuple[float, ...]
    station_excursion_m: float
    exit_error_deg: float
    max_tilt_deg: float
    status: str
    success: bool
    iterations: int
    solve_time_s: float
    t: np.ndarray
    x: np.ndarray


def station_burst(model: PlantModel, op: OperatingPoint, *, pulse: Pulse,
                  recoil_input: np.ndarray, shots: Sequence[float], settle: float,
                  rate_hz: float, exit_tol_deg: float, max_tilt_deg: float,
                  recovery_tol_deg: float, recovery_tol_rate_deg_s: float,
                  output_dt: float = 1e-3, effort_weight: float = 0.01,
                  settings: TranscriptionSettings = BURST_SETTINGS) -> StationBurst:
    """Solve the station-keeping burst (module docstring) from trim at ``0.25 s`` before the
    first shot (a controller sample) to ``settle`` after the last.

    Parameters
    ----------
    model, op : PlantModel, OperatingPoint
        Plant (one aim angle or the Euler angles, a pitch ``theta``, position states) and
        its hover trim.
    pulse, recoil_input
        The recoil pulse and its disturbance direction.
    shots : sequence of float
        Shot times [s], increasing, on the controller's sample grid.
    settle : float
        Horizon after the last shot [s].
    rate_hz : float
        Controller sample rate [Hz].
    exit_tol_deg, max_tilt_deg, recovery_tol_deg, recovery_tol_rate_deg_s : float
        :math:`\\epsilon_e`, :math:`\\bar\\theta`, :math:`\\epsilon_r` [deg] and
        :math:`\\dot\\epsilon_r` [deg/s].
    output_dt : float
        Node spacing [s].
    effort_weight : float
        :math:`w_u` [m].
    settings : TranscriptionSettings
        Discretisation and solver options (default :data:`BURST_SETTINGS`).

    Raises
    ------
    ValueError
        For a plant without an aim or a pitch, or shots out of order.
    """
    names = model.state_names()
    if not model.aim or "theta" not in names:
        raise ValueError(f"the station-keeping burst needs a plant that aims and has a pitch "
                         f"theta; {model.name} has states {', '.join(names)}")
    shots = tuple(float(t) for t in shots)
    if not shots or any(b <= a for a, b in zip(shots, shots[1:])):
        raise ValueError(f"shots must be a non-empty increasing sequence (got {shots!r})")
    t0 = max(0.0, np.floor((shots[0] - 0.25) * rate_hz + 1e-9) / rate_hz)
    t_end = np.ceil((shots[-1] + settle) * rate_hz - 1e-9) / rate_hz
    outputs = output_times(t0, t_end, output_dt)
    opti = ca.Opti()
    grid = shooting_grid(t0, t_end, rate_hz=rate_hz, fired=shots, pulse=pulse, extra=outputs,
                         settings=settings)
    sh = multiple_shooting(opti, model, grid, x0=op.x, pulse=pulse, recoil_input=recoil_input)
    X, U = sh.X, sh.U
    att = [model.state_index(a) for a in model.aim]
    aim0 = np.asarray(op.x, dtype=float)[att]

    exits = bound_error(opti, model,
                        ca.horzcat(*[interpolated(X, grid, outputs, att, ts + pulse.duration)
                                     for ts in shots]),
                        aim0, np.radians(exit_tol_deg) * INSIDE)
    nodes = [grid.node(tj) for tj in outputs]
    bound_tilt(opti, model, X, nodes, np.radians(max_tilt_deg) * INSIDE)
    pos = [model.state_index(p) for p in POSITION_STATES if p in names]
    r = opti.variable()
    opti.subject_to(r >= 0)
    opti.set_initial(r, 0.1)
    moved = X[pos, nodes] - ca.repmat(ca.DM(np.asarray(op.x)[pos]), 1, len(nodes))
    bound_distance(opti, moved, r)
    bound_error(opti, model, X[att, -1], aim0, np.radians(recovery_tol_deg) * INSIDE)
    rates = model.f(X[:, -1], U[:, -1], ca.DM.zeros(model.nd), model.p)[att]
    still = np.radians(recovery_tol_rate_deg_s) * INSIDE
    opti.subject_to(opti.bounded(-still, rates, still))
    opti.minimize(r + effort_weight * effort(model, op, sh, t_end))
    initial_guess(opti, sh, op)
    value, elapsed, stats = solve_ipopt(opti, sh, settings)
    x = np.asarray(value(X)).reshape(model.nx, -1).T
    return StationBurst(
        shots=shots,
        station_excursion_m=float(np.max(np.linalg.norm(x[np.ix_(nodes, pos)]
                                                        - np.asarray(op.x)[pos], axis=1))),
        exit_error_deg=float(np.degrees(np.max(error_of(model, value(exits))))),
        max_tilt_deg=float(np.degrees(np.max(tilt_rad(model, x[nodes])))),
        status=str(stats["return_status"]), success=bool(stats["success"]),
        iterations=int(stats["iter_count"]), solve_time_s=elapsed, t=grid.t, x=x)
