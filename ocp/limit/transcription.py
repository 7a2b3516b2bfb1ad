"""Multiple-shooting transcription of a sampled plant with recoil pulses (the *how* of an OCP).

Controls are piecewise constant over the controller's samples :math:`[t_k, t_{k+1})` (the
zero-order hold every real controller has). The state is a decision variable at every node of
a finer grid: the samples, the output times the metrics look at, each pulse's start, end and
interior breakpoints, and ``pulse_steps`` equal sub-intervals across each pulse; gaps longer
than ``max_step`` are split evenly. Each node interval is one step of CasADi's fixed-step RK4
integrator (``casadi.integrator(..., "rk")``) on the nonlinear right-hand side, with the recoil
force :math:`d(t) = b R(t - t_f)` evaluated inside the step, so the integration never straddles
a pulse edge and the kick is resolved; an interval no pulse acts in takes the step without the
force.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import casadi as ca
import numpy as np

from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.recoil.pulse import Pulse

_RESOLUTION = 12  # node times rounded to 1e-12 s so that coinciding cuts merge (as the simulator)


@dataclass(frozen=True)
class TranscriptionSettings:
    """How the OCP is discretised and solved.

    Parameters
    ----------
    pulse_steps : int
        RK4 steps across one recoil pulse.
    max_step : float
        Longest RK4 step outside the pulses [s].
    max_iter : int
        IPOPT iteration limit.
    tol : float
        IPOPT convergence tolerance.
    print_level : int
        IPOPT verbosity (0 silent, 5 full).
    mu_strategy : str
        IPOPT's barrier update: ``"adaptive"`` converges on the three-axis pointing OCPs
        where ``"monotone"`` stalls in tiny steps, and costs the planar ones nothing (the
        station-keeping burst takes the monotone one,
        :data:`~recoilctl.ocp.limit.station_burst.BURST_SETTINGS`).
    mu_init : float, optional
        IPOPT's first barrier parameter (its default, 0.1, when None).
    mumps_pivot_order : int, optional
        MUMPS's fill-reducing ordering of the KKT matrix (IPOPT's ``mumps_pivot_order``:
        0 AMD, 5 METIS, 7 MUMPS's own choice, the default when None).
    """

    pulse_steps: int = 16
    max_step: float = 1e-3
    max_iter: int = 3000
    tol: float = 1e-8
    print_level: int = 0
    mu_strategy: str = "adaptive"
    mu_init: float | None = None
    mumps_pivot_order: int | None = None

    def ipopt_options(self) -> dict[str, object]:
        """Options for ``Opti.solver("ipopt", ...)``, expanded to SX (faster derivatives
        where CasADi derives the whole problem; :func:`recoilctl.ocp.limit.single_shot.solve_ipopt`
        gives its own, :mod:`recoilctl.ocp.limit.derivatives`)."""
        ipopt = {"max_iter": self.max_iter, "tol": self.tol, "print_level": self.print_level,
                 "mu_strategy": self.mu_strategy, "sb": "yes"}
        if self.mu_init is not None:
            ipopt["mu_init"] = self.mu_init
        if self.mumps_pivot_order is not None:
            ipopt["mumps_pivot_order"] = self.mumps_pivot_order
        return {"print_time": False, "expand": True, "ipopt": ipopt}


@dataclass(frozen=True)
class ShootingGrid:
    """Node times, the controller sample each interval holds, and the pulse active in it.

    Parameters
    ----------
    t : numpy.ndarray
        Node times [s], ``(N + 1,)``, strictly increasing.
    samples : numpy.ndarray
        Controller sample times [s], ``(K,)``; command ``k`` is held over
        ``[samples[k], samples[k + 1])``.
    hold : numpy.ndarray
        Index into ``samples`` of the command held over node interval ``i``, ``(N,)``.
    fired : numpy.ndarray
        Start of the pulse acting over interval ``i`` [s], NaN where none does, ``(N,)``.
    """

    t: np.ndarray
    samples: np.ndarray
    hold: np.ndarray
    fired: np.ndarray

    @property
    def n(self) -> int:
        """Number of node intervals."""
        return len(self.t) - 1

    def node(self, time: float) -> int:
        """Index of the node at ``time`` [s] (which must be one)."""
        i = int(np.clip(np.searchsorted(self.t, time), 1, len(self.t) - 1))
        i = i if abs(self.t[i] - time) < abs(self.t[i - 1] - time) else i - 1
        if abs(self.t[i] - time) > 1e-9:
            raise ValueError(f"{time!r} s is not a node of the grid")
        return i


def shooting_grid(t_start: float, t_end: float, *, rate_hz: float, fired: Sequence[float] = (),
                  pulse: Pulse | None = None, extra: Sequence[float] = (),
                  settings: TranscriptionSettings = TranscriptionSettings()) -> ShootingGrid:
    """Node grid from ``t_start`` (a controller sample) to ``t_end`` [s].

    Parameters
    ----------
    t_start, t_end : float
        Span [s]; ``t_start`` must be a multiple of the sample period ``1 / rate_hz``, so that
        the grid's samples are the ones a controller started at 0 s has.
    rate_hz : float
        Controller sample rate [Hz].
    fired : sequence of float
        Pulse start times [s].
    pulse : Pulse, optional
        The recoil pulse (required with ``fired``); every pulse must lie within the span.
    extra : sequence of float
        More times that must be nodes (e.g. output samples) [s].
    settings : TranscriptionSettings
        Pulse resolution and longest step.
    """
    dt = 1.0 / rate_hz
    t_end = round(t_end, _RESOLUTION)
    k0 = round(t_start * rate_hz)
    if abs(k0 * dt - t_start) > 1e-9 or not t_end > t_start:
        raise ValueError(f"t_start must be a sample time (k / {rate_hz:g} Hz) before t_end "
                         f"(got {t_start!r}, {t_end!r})")
    k1 = int(np.ceil(t_end * rate_hz - 1e-9))
    samples = np.round(np.arange(k0, k1) * dt, _RESOLUTION)
    cuts = [samples, [t_end], np.asarray(extra, dtype=float)]
    if len(fired) and pulse is None:
        raise ValueError("pulse start times need the pulse")
    for tf in fired:
        if not samples[0] <= tf <= t_end - pulse.duration:
            raise ValueError(f"the pulse at {tf:g} s must lie within [{samples[0]:g}, "
                             f"{t_end:g}] s")
        knots = tf + pulse.breakpoints()
        for a, b in zip(knots, knots[1:]):
            pieces = max(1, int(np.ceil(settings.pulse_steps * (b - a) / pulse.duration - 1e-9)))
            cuts.append(np.linspace(a, b, pieces + 1))
    line = np.unique(np.round(np.concatenate(cuts), _RESOLUTION))
    line = line[(line >= samples[0]) & (line <= t_end)]
    nodes = [line[:1]]
    for a, b in zip(line, line[1:]):
        pieces = max(1, int(np.ceil((b - a) / settings.max_step - 1e-9)))
        nodes.append(np.linspace(a, b, pieces + 1)[1:])
    t = np.round(np.concatenate(nodes), _RESOLUTION)
    hold = np.searchsorted(samples, t[:-1] + 1e-12, side="right") - 1
    active = np.full(len(t) - 1, np.nan)
    for tf in fired:
        inside = (t[:-1] >= tf - 1e-12) & (t[1:] <= tf + pulse.duration + 1e-12)
        active[inside] = tf
    return ShootingGrid(t=t, samples=samples, hold=hold, fired=active)


def step_function(model: PlantModel, *, pulse: Pulse | None = None,
                  recoil_input: np.ndarray | None = None) -> ca.Function:
    """One RK4 step ``F(x, u, seg) -> x_next`` on normalised time, ``seg = [t0, h, t_f, on]``.

    .. math::
        \\frac{dx}{ds} = h\\, f\\big(x, u, b\\,R(t_0 + s h - t_f)\\,\\text{on}, p\\big),
        \\quad s \\in [0, 1]

    The pulse time is clamped to :math:`[0, T]`: an interval inside a pulse lies wholly in
    it, and the clamp keeps round-off at its ends from switching the force off.
    """
    x = ca.MX.sym("x", model.nx)
    u = ca.MX.sym("u", model.nu)
    seg = ca.MX.sym("seg", 4)
    s = ca.MX.sym("s")
    if pulse is None:
        d = ca.DM.zeros(model.nd)
    else:
        tau = ca.fmin(ca.fmax(seg[0] + s * seg[1] - seg[2], 0.0), pulse.duration)
        d = ca.DM(np.asarray(recoil_input, dtype=float)) * pulse.casadi_force(tau) * seg[3]
    dae = {"x": x, "p": ca.vertcat(u, seg), "t": s, "ode": seg[1] * model.f(x, u, d, model.p)}
    rk = ca.integrator("rk4_step", "rk", dae, 0.0, 1.0,
                       {"number_of_finite_elements": 1, "simplify": True})
    xs, us, ss = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu), ca.SX.sym("seg", 4)
    return ca.Function("step", [xs, us, ss], [rk(x0=xs, p=ca.vertcat(us, ss))["xf"]],
                       ["x", "u", "seg"], ["x_next"])


@dataclass(frozen=True)
class StepCall:
    """One step function mapped over some node intervals.

    Parameters
    ----------
    step : casadi.Function
        ``F(x, u, seg) -> x_next`` (:func:`step_function`).
    intervals : numpy.ndarray
        The node intervals it steps, ``(n,)``.
    seg : numpy.ndarray
        Their ``[t0, h, t_f, on]`` columns, ``(4, n)``.
    x_next : casadi.MX
        The mapped call's states at the intervals' ends, ``(nx, n)``.
    """

    step: ca.Function
    intervals: np.ndarray
    seg: np.ndarray
    x_next: ca.MX


@dataclass(frozen=True)
class Shooting:
    """Decision variables of a transcribed plant: node states and held commands.

    Parameters
    ----------
    grid : ShootingGrid
        The node grid.
    X : casadi.MX
        Node states, ``(nx, N + 1)``.
    U : casadi.MX
        Commands, one column per controller sample, ``(nu, K)``.
    calls : tuple of StepCall
        The mapped steps the continuity constraint is made of.
    continuity : casadi.MX
        The constraint :math:`x_{i+1} = F(x_i, u_{k(i)}, \\text{seg}_i)` as given to the
        problem (:mod:`recoilctl.ocp.limit.derivatives` takes its derivatives from the steps').
    """

    grid: ShootingGrid
    X: ca.MX
    U: ca.MX
    calls: tuple[StepCall, ...]
    continuity: ca.MX


def _command_span(model: PlantModel) -> np.ndarray:
    """Each command's range :math:`u_\\max - u_\\min` where both are finite, else 1: the
    scale IPOPT sees it in (squared rotor speeds reach 1e6)."""
    span = np.asarray(model.u_max, dtype=float) - np.asarray(model.u_min, dtype=float)
    return np.where(np.isfinite(span) & (span > 0), span, 1.0)


def multiple_shooting(opti: ca.Opti, model: PlantModel, grid: ShootingGrid, *,
                      x0: np.ndarray, pulse: Pulse | None = None,
                      recoil_input: np.ndarray | None = None) -> Shooting:
    """Add node states, held commands, continuity and actuator bounds to ``opti``.

    .. math::
        x_0 = x(t_\\text{start}),\\quad x_{i+1} = F(x_i, u_{k(i)}, \\text{seg}_i),\\quad
        u_\\min \\le u_k \\le u_\\max

    Parameters
    ----------
    opti : casadi.Opti
        Problem to add to.
    model : PlantModel
        Nonlinear plant.
    grid : ShootingGrid
        Node grid (:func:`shooting_grid`).
    x0 : numpy.ndarray
        Initial state.
    pulse : Pulse, optional
        Recoil pulse of the shots in ``grid.fired``.
    recoil_input : numpy.ndarray, optional
        Disturbance per newton of recoil :math:`b`.
    """
    X = opti.variable(model.nx, grid.n + 1)
    U = opti.variable(model.nu, len(grid.samples))
    on = np.isfinite(grid.fired)
    seg = np.vstack([grid.t[:-1], np.diff(grid.t), np.where(on, grid.fired, 0.0),
                     on.astype(float)])
    # The intervals no pulse acts in take the step without the recoil force: a third fewer
    # operations, and the same states (the force it leaves out is zero there).
    calls = []
    for inside, fn in ((~on, step_function(model)),
                       (on, step_function(model, pulse=pulse, recoil_input=recoil_input))):
        idx = np.flatnonzero(inside)
        if len(idx):
            calls.append(StepCall(step=fn, intervals=idx, seg=seg[:, idx], x_next=fn.map(
                len(idx))(X[:, idx.tolist()], U[:, grid.hold[idx].tolist()], seg[:, idx])))
    order = np.argsort(np.concatenate([c.intervals for c in calls]), kind="stable")
    span = _command_span(model)
    opti.set_linear_scale(U, ca.repmat(ca.DM(span), 1, U.shape[1]))
    lag = np.ones(model.nx)
    for i, name in enumerate(model.actuator_states):
        lag[model.state_index(name)] = span[i]
    opti.set_linear_scale(X, ca.repmat(ca.DM(lag), 1, X.shape[1]))
    opti.subject_to(X[:, 0] == np.asarray(x0, dtype=float))
    continuity = X[:, 1:] == ca.horzcat(*[c.x_next for c in calls])[:, order.tolist()]
    opti.subject_to(continuity)
    for i in range(model.nu):
        lo, hi = float(model.u_min[i]), float(model.u_max[i])
        if np.isfinite(lo):
            opti.subject_to(U[i, :] >= lo)
        if np.isfinite(hi):
            opti.subject_to(U[i, :] <= hi)
    return Shooting(grid=grid, X=X, U=U, calls=tuple(calls), continuity=continuity)
