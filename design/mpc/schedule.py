"""What a known shot adds to the MPC's horizon problem, and the phases it passes through.

A shot commanded ``delay`` seconds into sample interval :math:`n_c` adds, relative to
:math:`n_c`:

* the exact disturbance :math:`w_k` of the intervals its (mean) pulse touches
  (:mod:`recoilctl.design.mpc.preview`);
* an *aim* weight :math:`C_p^T C_p` on the states of the samples from ``aim_before`` before
  to ``aim_after`` (plus the jitter) after the commanded time;
* *exit* rows: the pointing error at the projectile's exit instant :math:`t_e = t_f + T_p`,
  which falls between samples, from the exact intermediate-time response

  .. math::
      e(t_e) = C_p \\left(e^{A\\tau} x_j + \\textstyle\\int_0^\\tau e^{As} ds\\,B\\, u_j
               + D(t_e) - e^{A\\tau} \\bar D(t_j)\\right),\\qquad \\tau = t_e - t_j,

  where :math:`D(t)` is the state the pulse fired at :math:`t_f` has added by :math:`t` and
  :math:`\\bar D(t_j)` what the prediction's mean pulse has added by the exit's sample
  :math:`t_j` (the two agree without jitter). With a trigger delay uniform on :math:`[0, J]`
  the exit term is the mean over equally spaced delays of the squared error at each delay's
  own exit instant.
  The same response through position rows :math:`C_s` in place of :math:`C_p` gives the
  excursion from the station at the exit, which a station-keeping design may weigh too.

A *phase* is the set of shots in view with their offsets ``p = n_c - k`` from the current
sample :math:`k`; each phase has fixed QP matrices, so the controller precomputes one QP per
phase and only selects it at run time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from scipy.linalg import expm

from recoilctl.ocp.plants.model import PlantModel
from recoilctl.design.mpc.preview import forced_response, interval_disturbances, mean_force
from recoilctl.design.mpc.qp import PreviewQP
from recoilctl.ocp.recoil.pulse import Pulse

EXIT_NODES_PER_SAMPLE = 8
"""Exit instants per sample period of jitter averaged over (at least one)."""

Phase = tuple[tuple[int, int], ...]
"""Shots in view as ``((p, profile index), ...)``; ``()`` is the no-shot phase."""


def pointing_rows(model: PlantModel) -> np.ndarray:
    """Rows :math:`C_p` with :math:`e = C_p\\,\\delta x` the small-angle pointing error [rad].

    Planar plants: the error of the aim angle (:attr:`PlantModel.aim`). Three-axis plants
    firing along the body unit vector
    :math:`\\hat n`: the barrel moves by :math:`\\delta\\eta \\times \\hat n` at level trim
    (:math:`W^{-1} = I`), so :math:`C_p = [\\hat n]_\\times^T C_\\eta` (rank 2: a roll about
    the barrel does not move it).
    """
    state = model.state_names()
    if len(model.aim) == 1:
        return np.eye(model.nx)[[state.index(model.aim[0])]]
    n = np.asarray(getattr(model.params, "launcher_direction", (1.0, 0.0, 0.0)), dtype=float)
    n = n / np.linalg.norm(n)
    skew = np.array([[0.0, -n[2], n[1]], [n[2], 0.0, -n[0]], [-n[1], n[0], 0.0]])
    return skew.T @ np.eye(model.nx)[[state.index(a) for a in model.aim]]


def sampled(a: np.ndarray, b: np.ndarray, tau: float) -> tuple[np.ndarray, np.ndarray]:
    """:math:`e^{A\\tau}` and :math:`\\int_0^\\tau e^{As} ds\\,B` (Van Loan), ``tau >= 0`` [s]."""
    nx, nu = b.shape
    m = expm(np.block([[a, b], [np.zeros((nu, nx + nu))]]) * tau)
    return m[:nx, :nx], m[:nx, nx:]


@dataclass(frozen=True)
class ShotProfile:
    """What one shot adds to the horizon problem, indexed from its commanded interval.

    Parameters
    ----------
    delay : float
        Commanded trigger time after the start of its interval [s], in ``[0, T)``.
    first : int
        First interval the (mean) pulse touches.
    w : numpy.ndarray
        ``(n, nx)``: :math:`w_k` of intervals ``first .. first + n - 1``.
    aim_samples : numpy.ndarray
        Samples whose states carry the aim weight.
    exit_sample : numpy.ndarray
        Interval :math:`j` of each exit row, ``(m,)``.
    exit_state, exit_input, exit_offset, exit_weight : numpy.ndarray
        Rows :math:`c_r` ``(m, nx)``, :math:`d_r` ``(m, nu)``, :math:`f_r`, :math:`\\rho_r`
        of :class:`recoilctl.design.mpc.qp.PreviewQP`.
    """

    delay: float
    first: int
    w: np.ndarray
    aim_samples: np.ndarray
    exit_sample: np.ndarray
    exit_state: np.ndarray
    exit_input: np.ndarray
    exit_offset: np.ndarray
    exit_weight: np.ndarray

    def reach(self, horizon: int) -> tuple[int, int]:
        """Offsets ``p`` (commanded interval minus current sample) for which the shot is in a
        horizon of ``horizon`` samples: an interval in ``[0, N)`` or a weighted state in
        ``[1, N]``."""
        intervals = np.concatenate([self.first + np.arange(len(self.w)), self.exit_sample])
        lo, hi = -int(intervals.max()), horizon - 1 - int(intervals.min())
        if self.aim_samples.size:
            lo = min(lo, 1 - int(self.aim_samples.max()))
            hi = max(hi, horizon - int(self.aim_samples.min()))
        return lo, hi


def shot_profile(a: np.ndarray, b: np.ndarray, e: np.ndarray, cp: np.ndarray, pulse: Pulse, *,
                 dt: float, delay: float, jitter: float, aim_before: float, aim_after: float,
                 exit_weight: float | np.ndarray) -> ShotProfile:
    """The :class:`ShotProfile` of a shot ``delay`` [s] into its interval (module docstring).

    Parameters
    ----------
    a, b : numpy.ndarray
        Continuous-time :math:`A`, :math:`B` (the inputs as the QP scales them).
    e : numpy.ndarray
        State derivative per newton of recoil, :math:`E b`.
    cp : numpy.ndarray
        The rows judged at exit: the pointing rows (:func:`pointing_rows`), and position
        rows below them where the station at exit is weighed.
    pulse : Pulse
        The recoil pulse.
    dt : float
        Sample period [s].
    delay, jitter : float
        Commanded time into the interval and trigger-delay bound [s].
    aim_before, aim_after : float
        Aim window around the commanded time [s].
    exit_weight : float or numpy.ndarray
        :math:`\\rho` of each row of ``cp`` at exit [1/row unit^2] (one value: every row),
        shared by the exit instants.
    """
    first, w = interval_disturbances(a, e, pulse, dt=dt, delay=delay, jitter=jitter)
    force, knots = mean_force(pulse, jitter)
    lo = math.ceil((delay - aim_before) / dt - 1e-9)
    hi = math.floor((delay + aim_after + jitter) / dt + 1e-9)
    nodes = max(1, math.ceil(EXIT_NODES_PER_SAMPLE * jitter / dt))
    # D(t_e) does not depend on when the pulse fired; D-bar(t_j) only on the exit's sample.
    actual = forced_response(a, e, lambda s: float(pulse.force(s)), start=0.0,
                             end=pulse.duration, breakpoints=pulse.breakpoints())
    planned: dict[int, np.ndarray] = {}
    rows = []
    for lag in (np.arange(nodes) + 0.5) / nodes * jitter:
        t_exit = delay + lag + pulse.duration
        j = math.floor(t_exit / dt + 1e-12)
        if j not in planned:
            planned[j] = forced_response(a, e, lambda s: force(s - delay),
                                         start=knots[0] + delay, end=j * dt,
                                         breakpoints=knots + delay)
        phi, gam = sampled(a, b, max(t_exit - j * dt, 0.0))
        rows.append((j, cp @ phi, cp @ gam, cp @ (actual - phi @ planned[j])))
    mp = cp.shape[0]
    return ShotProfile(
        delay=delay, first=first, w=w, aim_samples=np.arange(lo, hi + 1),
        exit_sample=np.repeat([r[0] for r in rows], mp),
        exit_state=np.vstack([r[1] for r in rows]), exit_input=np.vstack([r[2] for r in rows]),
        exit_offset=np.concatenate([r[3] for r in rows]),
        exit_weight=np.tile(np.broadcast_to(np.asarray(exit_weight, dtype=float), (mp,)),
                            len(rows)) / len(rows))


def phases(shots: list[tuple[int, int]], profiles: list[ShotProfile], horizon: int
           ) -> tuple[int, np.ndarray, list[Phase]]:
    """Every phase the samples around the shots pass through.

    Parameters
    ----------
    shots : list of (int, int)
        Commanded interval and profile index of each shot.
    profiles : list of ShotProfile
        The profiles.
    horizon : int
        :math:`N` [samples].

    Returns
    -------
    first : int
        The first sample with a shot in view.
    phase_of : numpy.ndarray
        Phase index of samples ``first, first + 1, ...``; other samples are in phase 0.
    keys : list of Phase
        The distinct phases, ``keys[0] == ()``.
    """
    reach = [(k, i, profiles[i].reach(horizon)) for k, i in shots]
    first = min((k - hi for k, _, (_, hi) in reach), default=0)
    last = max((k - lo for k, _, (lo, _) in reach), default=-1)
    index: dict[Phase, int] = {(): 0}
    phase_of = np.zeros(max(last - first + 1, 0), dtype=int)
    for i, k in enumerate(range(first, last + 1)):
        key = tuple((kc - k, pid) for kc, pid, (lo, hi) in reach if lo <= kc - k <= hi)
        phase_of[i] = index.setdefault(key, len(index))
    return first, phase_of, list(index)


def phase_qp(base: PreviewQP, aim: np.ndarray, key: Phase, profiles: list[ShotProfile]
             ) -> tuple[PreviewQP, np.ndarray, np.ndarray]:
    """The QP of phase ``key``: ``base`` (no shot, no rows) plus each shot in view.

    Parameters
    ----------
    base : PreviewQP
        The no-shot problem.
    aim : numpy.ndarray
        The aim weight matrix added to a state, ``(nx, nx)``.
    key : Phase
        Shots in view.
    profiles : list of ShotProfile
        Their profiles.

    Returns
    -------
    qp, w, f
        The problem, its disturbance ``(N, nx)`` and its rows' offsets ``(m,)``.
    """
    n, nx = base.horizon, base.nx
    weights = base.state_weights.copy()
    w = np.zeros((n, nx))
    rows = []
    for p, index in key:
        prof = profiles[index]
        for k in prof.aim_samples + p:
            if 1 <= k <= n:
                weights[k - 1] += aim
        for i, wi in enumerate(prof.w):
            if 0 <= p + prof.first + i < n:
                w[p + prof.first + i] += wi
        rows += [(j, prof.exit_state[r], prof.exit_input[r], prof.exit_weight[r],
                  prof.exit_offset[r]) for r, j in enumerate(prof.exit_sample + p) if 0 <= j < n]
    m = len(rows)
    qp = replace(base, state_weights=weights,
                 row_sample=np.array([r[0] for r in rows], dtype=int),
                 row_state=np.array([r[1] for r in rows]).reshape(m, nx),
                 row_input=np.array([r[2] for r in rows]).reshape(m, base.nu),
                 row_weight=np.array([r[3] for r in rows]))
    return qp, w, np.array([r[4] for r in rows])
