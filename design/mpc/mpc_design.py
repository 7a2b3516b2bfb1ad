"""Discrete linear MPC that plans through the known recoil pulse (feed-forward "pre-spin").

Each sample solves the horizon problem of :mod:`recoilctl.design.mpc.qp` on the zero-order-hold
model about trim (motor lag included) and applies the first command. The commanded shot times are
known in advance, so the pulse enters the prediction as the exact disturbance of the samples
it falls in (:mod:`recoilctl.design.mpc.preview`), and the stage weights follow a schedule fixed
relative to the shot (:mod:`recoilctl.design.mpc.schedule`): an ``aim`` weight on the pointing error
around it and an ``exit`` weight on the pointing error at the projectile's exit instant
itself, between samples. Rate penalties on the command carry the smoothing; the effort
weight is Bryson's, small beside the schedule, so it does not fight the pre-spin.

Everything that depends on where the shot sits in the horizon is precomputed: one QP per
*phase* (the shots' sample offsets from now), each with its fixed Hessian, inverse and OSQP
instance, so that a step only selects its phase and updates vectors and no step
re-factorises, least of all at the shot (:mod:`recoilctl.design.mpc.mpc_controller`).

Trigger jitter (a delay uniform on :math:`[0, J]`) is planned for: the prediction uses the
mean pulse over the delay (the right disturbance for the expected quadratic cost of an
open-loop plan), the aim window is widened by :math:`J`, and the exit term is the mean
squared pointing error over equally spaced delays, each at its own exit instant. For the
aim-hold tuning its weight is scaled by :math:`(T_p / (T_p + J))^2`: the exit instant
spreads over :math:`T_p + J` while the pre-spin rotates the barrel at about 1 rad/s, so the
no-jitter tolerance would forbid the pre-spin; the tolerance widens in proportion to the
window instead. The station-keeping tuning (the default) keeps the full exit weight: it
arrives at the exit with the barrel still, which makes the hit insensitive to the trigger's
timing (robust preview; measured on the default study, a 5 ms jitter gives 0.0017 deg at
exit against 0.060 deg with the widened tolerance).

The default cost holds the station: the vehicle tilts to brake each recoil between shots and
the pointing weighs only around each exit, where it decides the hit; the aim-hold tuning
keeps the barrel still through the shot and lets the vehicle drift (:func:`mpc_weights`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from recoilctl.design.mpc.condensed import condensed
from recoilctl.design.controller import ControllerError
from recoilctl.design.laws.lqr import (BRYSON_THRUST, default_weights, describe_modes, lqr,
                                       uncontrollable_modes, weight_matrix)
from recoilctl.design.mpc.mpc_controller import MPCController, PhaseSolver, linear_terms
from recoilctl.design.mpc.low_rank import rank_updates
from recoilctl.linearize.discretize import discretize
from recoilctl.linearize.linear_model import linearize
from recoilctl.ocp.limit.single_shot import POSITION_STATES
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.design.mpc.qp import PreviewQP, prediction, stack
from recoilctl.ocp.recoil.pulse import Pulse
from recoilctl.design.mpc.schedule import ShotProfile, phase_qp, phases, pointing_rows, shot_profile
from recoilctl.ocp.plants.trim import OperatingPoint

Weights = Mapping[str, float] | np.ndarray | Sequence[Sequence[float]]
FORMULATIONS = ("condensed", "sparse")
OSQP_SETTINGS = {"eps_abs": 1e-6, "eps_rel": 1e-6, "max_iter": 4000, "polishing": False,
                 "adaptive_rho": False, "warm_starting": True, "verbose": False}
"""OSQP settings: a fixed ``rho``, so that no solve re-factorises."""
ACTIVE_SET_ITERATIONS = 25
"""Cap of the dense active-set solver per step."""
RATE_THRUST = 10.0
"""Thrust change per sample [N] the rate penalty's Bryson's rule is given for."""
AIM_HOLD_POSITION = 30.0
"""Horizontal position excursion [m] Bryson's rule is given for aim-hold."""
YAW_STATES = ("psi", "r")
"""Heading and its rate: not tilt, so station-keeping holds them as aim-hold does."""
HOLDS = ("station", "aim")
"""What the default cost holds between shots: the station, or the aim."""
STATION_LIMITS = {"rad": math.radians(20.0), "rad/s": math.radians(100.0), "m": 0.07,
                  "m/s": 0.2}
"""Bryson's allowed excursions of station-keeping, by state unit: tilt 20 deg, attitude rate
100 deg/s, position 0.07 m, velocity 0.2 m/s (the yaw keeps the aim-hold 1 deg). Chosen by
the firing-rate search on the default study (10-shot bursts at 250 Hz, horizon 60): 0.1 m
gave 0.42 s, 0.07 m 0.384 s, 0.15 m 0.464 s."""
STATION_AIM_WINDOW = 0.01
"""Aim window of station-keeping [s] on each side of the commanded shot: the pointing
weighs only around the exit, where it decides the hit."""


@dataclass(frozen=True)
class MPCWeights:
    """Cost of the MPC, per sample, in SI units (module :mod:`recoilctl.design.mpc.qp`).

    Parameters
    ----------
    Q : Mapping[str, float] or array_like
        Base state weight [1/state unit^2] by state name (missing names 0) or matrix;
        positive semidefinite.
    R : Mapping[str, float] or array_like
        Effort weight on the command's deviation from trim [1/control unit^2]; positive
        definite (it also defines the LQR fallback and the terminal weight).
    rate : Mapping[str, float] or array_like
        Weight on the command's change per sample :math:`\\Delta u` [1/control unit^2];
        positive semidefinite. Unlike effort it does not resist a held pre-spin.
    aim : float
        Extra weight on the pointing error [1/rad^2] on the samples from ``aim_before``
        before to ``aim_after`` after each commanded shot (the pre-shot tilt counts).
    aim_before, aim_after : float
        The aim window [s].
    exit : float
        Weight on the pointing error at projectile exit [1/rad^2].
    exit_station : float
        Weight on the position's excursion from the station at projectile exit [1/m^2]
        (the plant's ``x``, ``y``, ``z``): a station-keeping design that meets the kick at
        the station brakes it as early as the exit allows, rather than being carried past.
    widen_exit : bool
        Under trigger jitter :math:`J`, scale the exit weight by
        :math:`(T_p / (T_p + J))^2` (module docstring): for a design that turns the barrel
        through the exit (the aim-hold pre-spin). A station-keeping design arrives at the
        exit with the barrel still, so its exit tolerance need not widen.
    """

    Q: Weights
    R: Weights
    rate: Weights = field(default_factory=dict)
    aim: float = 0.0
    aim_before: float = 0.1
    aim_after: float = 0.1
    exit: float = 0.0
    exit_station: float = 0.0
    widen_exit: bool = True


def mpc_weights(model: PlantModel, hold: str = "station") -> MPCWeights:
    """Default cost: Bryson weights for what is held between shots, plus the shot schedule.

    Both start from :func:`recoilctl.design.laws.lqr.default_weights` (attitude 1 deg, attitude
    rate 10 deg/s, position 0.1 m, 2 N of thrust per control); command changes weigh as
    10 N per sample (rate penalty), and the exit weight is a 0.001 deg excursion at the
    projectile's exit (practically a constraint).

    ``hold="station"`` (the default design) keeps the station and lets the vehicle tilt to
    brake the recoil's momentum between shots: states weigh by :data:`STATION_LIMITS`
    (tilt 20 deg, rate 100 deg/s, position 0.07 m, velocity 0.2 m/s; yaw stays at 1 deg)
    and the aim weight (0.1 deg) covers only :data:`STATION_AIM_WINDOW` on each side of the
    commanded time, so the pointing counts where it decides the hit.

    ``hold="aim"`` keeps the barrel on the aim through the shot: removing the recoil's
    horizontal momentum takes tilt, which is pointing error, so the horizontal positions
    (``x``, and ``y`` beside ``z``) weigh as :data:`AIM_HOLD_POSITION` excursions and the
    vehicle drifts rather than tilts; the aim weight covers 0.1 s before to 0.15 s after the
    commanded time.

    Raises
    ------
    ControllerError
        For a ``hold`` not in :data:`HOLDS`.
    """
    if hold not in HOLDS:
        raise ControllerError(f"hold must be one of {', '.join(HOLDS)} (got {hold!r})")
    q, r = default_weights(model)
    rate = {k: v * (BRYSON_THRUST / RATE_THRUST) ** 2 for k, v in r.items()}
    aim, exit_weight = 1.0 / math.radians(0.1) ** 2, 1.0 / math.radians(0.001) ** 2
    if hold == "station":
        for s in model.states:
            if s.name not in model.actuator_states and s.unit in STATION_LIMITS \
                    and s.name not in YAW_STATES:
                q[s.name] = 1.0 / STATION_LIMITS[s.unit] ** 2
        return MPCWeights(Q=q, R=r, rate=rate, aim=aim, aim_before=STATION_AIM_WINDOW,
                          aim_after=STATION_AIM_WINDOW, exit=exit_weight, widen_exit=False)
    state = model.state_names()
    vertical = "z" if "z" in state else "y"
    for name in ("x", "y", "z"):
        if name in q and name != vertical:
            q[name] = 1.0 / AIM_HOLD_POSITION ** 2
    return MPCWeights(Q=q, R=r, rate=rate, aim=aim, aim_before=0.1, aim_after=0.15,
                      exit=exit_weight)


def _scalar(value: Any, what: str, *, positive: bool = False) -> float:
    if (isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating))
            or not math.isfinite(value) or value < 0 or (positive and value == 0)):
        need = "> 0" if positive else ">= 0"
        raise ControllerError(f"{what}: must be a finite number {need} (got {value!r})")
    return float(value)


def _shifts(formulation: str, n: int, nx: int, nu: int, ng: int
            ) -> tuple[np.ndarray, np.ndarray]:
    """Index arrays that move a solution and its duals one sample on, the last repeated."""
    def blocks(size: int) -> np.ndarray:
        return np.concatenate([np.arange(size, n * size), np.arange((n - 1) * size, n * size)])
    if formulation == "condensed":
        z = blocks(nu)
        return z, np.concatenate([z, n * nu + blocks(ng)]) if ng else z
    y = [blocks(nx), n * nx + blocks(nu)] + ([n * (nx + nu) + blocks(ng)] if ng else [])
    return np.concatenate([blocks(nx), n * nx + blocks(nu)]), np.concatenate(y)


def _shot_samples(shots: Sequence[float], dt: float) -> list[tuple[int, float]]:
    """(interval index, delay into it [s]) of each commanded shot time."""
    out = []
    for t in shots:
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not math.isfinite(t) \
                or t < 0:
            raise ControllerError(f"shots: times must be finite numbers >= 0 s (got {t!r})")
        k = math.floor(t / dt + 1e-9)
        out.append((k, max(0.0, round(t - k * dt, 12))))
    return out


def mpc(model: PlantModel, op: OperatingPoint, *, rate_hz: float, horizon: int,
        shots: Sequence[float] = (), pulse: Pulse | None = None,
        recoil_input: np.ndarray | None = None, weights: MPCWeights | None = None,
        preview: bool = True, jitter: float = 0.0,
        bounds: tuple[np.ndarray, np.ndarray] | None = None,
        attitude_bound: float | None = None, fallback: np.ndarray | None = None,
        formulation: str = "condensed", active_set_iterations: int = ACTIVE_SET_ITERATIONS,
        solver_settings: Mapping[str, Any] | None = None) -> MPCController:
    """Build the preview MPC of ``model`` about ``op`` (module docstring).

    Parameters
    ----------
    model : PlantModel
        Nonlinear plant; the MPC uses its linearisation at ``op`` sampled at ``rate_hz``.
    op : OperatingPoint
        Trim point of ``model``.
    rate_hz : float
        Sample rate [Hz], > 0.
    horizon : int
        Prediction horizon :math:`N` [samples]; it must hold the (jittered) pulse and the exit
        sample, and should cover the motor lag plus the pre-spin (about 0.25 s).
    shots : sequence of float
        Commanded shot times [s], known in advance.
    pulse : Pulse
        The recoil pulse of every shot; required with shots and ``preview``.
    recoil_input : numpy.ndarray
        Disturbance per newton of recoil :math:`b`
        (:func:`recoilctl.ocp.recoil.mount.recoil_input`).
    weights : MPCWeights, optional
        The cost; default :func:`mpc_weights`.
    preview : bool
        Plan through the known shots; ``False`` ignores them (MPC without preview).
    jitter : float
        Upper bound :math:`J` of the uniform trigger delay planned against [s].
    bounds : (numpy.ndarray, numpy.ndarray), optional
        Command bounds [control units]; default the model's actuator bounds.
    attitude_bound : float, optional
        Hard bound on the magnitude of the attitude states over the horizon [rad]; a step
        whose QP is then infeasible falls back to LQR.
    fallback : numpy.ndarray, optional
        Gain :math:`K` of the fallback law :math:`u = u^* - K (x - x^*)` (clipped to the
        bounds); default the discrete LQR of ``weights.Q``, ``weights.R``.
    formulation : str
        ``"condensed"`` (states eliminated, dense; default) or ``"sparse"`` (OSQP only).
    active_set_iterations : int
        Cap of the dense active-set solver (condensed, no attitude bound); 0 skips it and
        leaves active bounds to OSQP.
    solver_settings : Mapping, optional
        OSQP settings over :data:`OSQP_SETTINGS` (e.g. ``max_iter``, ``time_limit`` [s]).

    Raises
    ------
    ControllerError
        For weights that are not (semi)definite, a horizon shorter than the pulse's effect, an
        unstabilisable sampled pair, a missing pulse, or malformed options.
    """
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ControllerError(f"rate_hz must be a positive number (got {rate_hz!r})")
    if isinstance(horizon, bool) or not isinstance(horizon, (int, np.integer)) or horizon < 1:
        raise ControllerError(f"horizon must be a positive number of samples (got {horizon!r})")
    if formulation not in FORMULATIONS:
        raise ControllerError(f"formulation must be one of {', '.join(FORMULATIONS)} "
                              f"(got {formulation!r})")
    if op.model != model.name:
        raise ControllerError(f"operating point is for {op.model}, not {model.name}")
    jitter = _scalar(jitter, "jitter [s]")
    weights = mpc_weights(model) if weights is None else weights
    q = weight_matrix(weights.Q, model.states, "MPC weights Q", definite=False)
    r = weight_matrix(weights.R, model.controls, "MPC weights R", definite=True)
    s = weight_matrix(weights.rate, model.controls, "MPC weights rate", definite=False)
    aim, exit_weight, exit_station = (_scalar(getattr(weights, k), f"MPC weights {k}")
                                      for k in ("aim", "exit", "exit_station"))
    before, after = (_scalar(getattr(weights, k), f"MPC weights {k} [s]")
                     for k in ("aim_before", "aim_after"))
    dt = 1.0 / rate_hz
    timed = _shot_samples(shots, dt) if preview else []
    if timed and (pulse is None or recoil_input is None):
        raise ControllerError("preview of shots needs the pulse and the recoil_input vector b")
    if timed:
        need = math.ceil((pulse.duration + jitter) / dt - 1e-9) + 1
        if horizon < need:
            raise ControllerError(
                f"horizon {horizon} samples ({horizon * dt * 1e3:.3g} ms) is shorter than the "
                f"pulse's effect: the {pulse.duration * 1e3:.3g} ms pulse plus "
                f"{jitter * 1e3:.3g} ms jitter and the exit sample need {need} samples")
    lo, hi = (np.asarray(model.u_min, float), np.asarray(model.u_max, float)) if bounds is None \
        else (np.asarray(bounds[0], float).reshape(model.nu),
              np.asarray(bounds[1], float).reshape(model.nu))
    if not np.all((lo <= op.u) & (op.u <= hi) & (lo < hi)):
        raise ControllerError(f"bounds {lo.tolist()} .. {hi.tolist()} must hold the trim "
                              f"command {np.asarray(op.u).tolist()}")
    bound = None if attitude_bound is None else _scalar(attitude_bound, "attitude_bound [rad]",
                                                        positive=True)

    lin = linearize(model, op)
    disc = discretize(lin, dt)
    stuck = uncontrollable_modes(disc.Ad, disc.Bd, discrete=True)
    if stuck:
        raise ControllerError(f"MPC: the sampled pair (A, B) is not stabilisable; the inputs "
                              f"cannot move the mode(s) "
                              f"{describe_modes(stuck, lin.states, True)}")
    law = lqr(model, op, Q=q, R=r, rate_hz=rate_hz, lin=lin)
    gain = law.K if fallback is None else np.asarray(fallback, dtype=float)
    if gain.shape != (model.nu, model.nx):
        raise ControllerError(f"fallback gain must be {model.nu}x{model.nx} (got {gain.shape})")
    terminal = np.asarray(law.extra["S"])

    # The QP works in inputs scaled to [-1, 1]-sized ranges: rotor speeds squared (~1e6)
    # and thrusts (~10 N) then condition alike.
    su = (hi - lo) / 2
    cp = pointing_rows(model)
    # The rows judged at each exit: the pointing, and the station where it is weighed.
    station = [model.state_index(n) for n in POSITION_STATES if n in model.state_names()] \
        if exit_station else []
    judged = np.vstack([cp, np.eye(model.nx)[station]])
    att = [model.state_index(a) for a in model.aim]
    g = np.eye(model.nx)[att] if bound is not None else np.zeros((0, model.nx))
    stage = np.repeat(q[None], horizon, axis=0)
    stage[-1] = terminal
    base = PreviewQP(
        a=disc.Ad, b=disc.Bd * su, state_weights=stage, effort=su[:, None] * r * su,
        rate=su[:, None] * s * su, row_sample=np.zeros(0, int),
        row_state=np.zeros((0, model.nx)), row_input=np.zeros((0, model.nu)),
        row_weight=np.zeros(0), u_lb=(lo - op.u) / su, u_ub=(hi - op.u) / su, g=g,
        g_lb=-(bound or 0.0) - g @ op.x, g_ub=(bound or 0.0) - g @ op.x)
    kick = lin.E @ np.asarray(recoil_input, dtype=float) if timed else np.zeros(model.nx)
    # With jitter the exit instant spreads over T_p + J; the pre-spin rotates the barrel
    # through it, so the exit tolerance widens in proportion (weight by its square).
    exit_spread = exit_weight * (pulse.duration / (pulse.duration + jitter)) ** 2 \
        if timed and weights.widen_exit else exit_weight
    profiles: list[ShotProfile] = []
    index: dict[float, int] = {}
    for _, delay in timed:
        if delay not in index:
            index[delay] = len(profiles)
            profiles.append(shot_profile(
                lin.A, lin.B * su, kick, judged, pulse, dt=dt, delay=delay, jitter=jitter,
                aim_before=before, aim_after=after,
                exit_weight=np.r_[np.full(len(cp), exit_spread),
                                  np.full(len(station), exit_station)]))
    first, phase_of, keys = phases([(k, index[d]) for k, d in timed], profiles, horizon)
    problems = [phase_qp(base, aim * cp.T @ cp, key, profiles) for key in keys]
    # One cost scale for every phase, so that OSQP's tolerances mean the same in each.
    maps = prediction(base)  # the same A, B and horizon in every phase
    scale = 1.0 / float(np.max(condensed(base, maps).P.diagonal()))

    dense = formulation == "condensed"
    forms = [condensed(qp, maps) if dense else stack(qp) for qp, _, _ in problems]
    settings = dict(OSQP_SETTINGS, **(solver_settings or {}))
    updates = rank_updates([qp for qp, _, _ in problems], forms,
                           [linear_terms(form, w, f, scale)[1]
                            for form, (_, w, f) in zip(forms, problems)],
                           scale=scale) if dense else None
    table = {"horizon": horizon, "preview": preview, "jitter_s": jitter,
             "formulation": formulation, "shots_s": [float(t) for t in shots] if preview else [],
             "phases": len(keys), "bounds": {"lower": lo.tolist(), "upper": hi.tolist()},
             "attitude_bound_rad": bound, "input_scale": su.tolist(),
             "weights": {"Q": q.tolist(), "R": r.tolist(), "rate": s.tolist(), "aim": aim,
                         "aim_before_s": before, "aim_after_s": after, "exit": exit_weight,
                         "exit_station": exit_station, "widen_exit": bool(weights.widen_exit)},
             "Ad": disc.Ad.tolist(), "Bd": disc.Bd.tolist(), "terminal": terminal.tolist(),
             "pointing_rows": cp.tolist(),
             "shot_profiles": [{"delay_s": p.delay, "first_interval": p.first,
                                "w": p.w.tolist(), "exit_interval": p.exit_sample.tolist(),
                                "exit_state": p.exit_state.tolist(),
                                "exit_input_per_scaled_u": p.exit_input.tolist(),
                                "exit_offset": p.exit_offset.tolist(),
                                "exit_weight": p.exit_weight.tolist()} for p in profiles]}
    return MPCController(
        rate_hz=rate_hz, model=model, op=op,
        phases=[PhaseSolver(form, w, f, scale=scale, settings=settings,
                            inverse=updates.phase(i) if updates is not None else None)
                for i, (form, (_, w, f)) in enumerate(zip(forms, problems))],
        problems=problems, rank_updates=updates,
        phase_of=phase_of, first_sample=first, scale_u=su, fallback=gain, bounds=(lo, hi),
        phase_keys=tuple(keys), shot_delays=tuple(p.delay for p in profiles),
        shift=_shifts(formulation, horizon, model.nx, model.nu, len(g)),
        active_set_iterations=int(active_set_iterations), table=table)
