"""Per-shot metrics of a closed-loop response: aim at projectile exit, deviation, recovery,
position excursion and control effort.

Every shot is judged over its own window

.. math::
    W_i = [\\max(t^{cmd}_i - t_{pre},\\ t^{fire}_{i-1}),\\ \\max(t^{cmd}_{i+1} - t_{pre},\\
          t^{fire}_i + T_i)]

(the last shot's window ends with the trajectory), which opens ``pre_window`` before the
commanded trigger time so that a feed-forward design's pre-shot tilt is counted, and never
reaches back past the previous shot's pulse start.

The pointing geometry (barrel direction, aim frame) is :mod:`recoilctl.validate.pointing`'s.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from recoilctl.ocp.plants.signals import index_of
from recoilctl.validate.pointing import directions, elevation_azimuth_deg, off_aim_deg
from recoilctl.validate.scenario import ShotEvent
from recoilctl.validate.trajectory import Trajectory

POSITION_STATES = ("x", "y", "z")
_SIGNED = ("exit_elevation_deg", "exit_azimuth_deg")
_EFFORT_UNITS = {"N": "N^2*s", "rad^2/s^2": "rad^4/s^3"}
_NUMERIC = ("exit_error_deg", "exit_elevation_deg", "exit_azimuth_deg", "peak_deviation_deg",
            "recovery_time_s", "recovery_time_inner_s", "peak_position_excursion_m",
            "final_position_excursion_m", "control_effort", "saturation_time_s")


def effort_key(unit: str) -> str:
    """Dictionary key of a control effort in ``unit``: ``"N^2*s"`` -> ``control_effort_N2s``."""
    return "control_effort_" + re.sub(r"[\^*]", "", unit).replace("/", "_")


@dataclass(frozen=True)
class ShotMetrics:
    """What one shot did to the vehicle.

    Parameters
    ----------
    shot : int
        Shot number, from 0.
    fired_s : float
        Start of the recoil pulse :math:`t_f` [s].
    status : str
        ``"ok"``, or ``"unstable"`` when the closed loop diverged (every number is then None).
    window_s : tuple of float
        The shot's window :math:`W_i` [s].
    exit_error_deg : float or None
        Angle between the barrel and its aim when the projectile leaves the muzzle [deg]:
        :math:`\\angle(d(t_e), a)`, :math:`t_e = t_f + t_b` (linear interpolation of the
        attitude between output samples).
    exit_elevation_deg, exit_azimuth_deg : float or None
        Signed components of the exit direction in the aim frame [deg] (negative elevation:
        the shot goes low; positive azimuth: to the right).
    peak_deviation_deg : float or None
        :math:`\\max_{t \\in W_i} \\angle(d(t), a)` [deg], pre-shot tilt included.
    recovery_time_s : float or None
        First output time :math:`t_r \\ge t_f` after which, to the end of :math:`W_i`,
        :math:`\\angle(d, a) \\le` ``tol_deg`` and :math:`\\|\\dot\\eta\\|_\\infty \\le`
        ``tol_rate_deg_s``, as :math:`t_r - t_f` [s]; None if it never settles in the window.
    recovered : bool
        Whether ``recovery_time_s`` exists.
    recovery_time_inner_s : float or None
        The same with the error to the commanded attitude instead of the aim,
        :math:`\\|\\eta - \\eta_{cmd}\\|_\\infty \\le` ``tol_deg`` (the inner loop's own
        settling; the rate bound is the same absolute one) [s].
    recovered_inner : bool
        Whether ``recovery_time_inner_s`` exists.
    peak_position_excursion_m, final_position_excursion_m : float or None
        :math:`\\max_{t \\in W_i} \\|p(t) - p(t^{cmd}_i)\\|` and its value at the window's end
        [m], :math:`p` = the position states (x, y[, z]), measured from the position at the
        commanded shot time, so that drift before the shot does not count as the shot's.
    control_effort : float or None
        :math:`\\int_{W_i} \\|u - u^*\\|^2 dt` with the applied commands held between samples
        [``control_effort_unit``].
    control_effort_unit : str
        ``N^2*s`` for thrusts, ``rad^4/s^3`` for squared rotor speeds.
    saturation_time_s : float or None
        Time in :math:`W_i` the actuator limits clipped a command [s].
    """

    shot: int
    fired_s: float
    status: str
    window_s: tuple[float, float]
    exit_error_deg: float | None
    exit_elevation_deg: float | None
    exit_azimuth_deg: float | None
    peak_deviation_deg: float | None
    recovery_time_s: float | None
    recovered: bool
    recovery_time_inner_s: float | None
    recovered_inner: bool
    peak_position_excursion_m: float | None
    final_position_excursion_m: float | None
    control_effort: float | None
    control_effort_unit: str
    saturation_time_s: float | None

    def as_dict(self) -> dict[str, Any]:
        """JSON-ready values under unit-suffixed keys (``control_effort_N2s``, ...)."""
        out: dict[str, Any] = {"shot": self.shot, "fired_s": self.fired_s,
                               "status": self.status,
                               "window_start_s": self.window_s[0],
                               "window_end_s": self.window_s[1]}
        for name in _NUMERIC:
            key = effort_key(self.control_effort_unit) if name == "control_effort" else name
            out[key] = getattr(self, name)
        out["recovered"] = self.recovered
        out["recovered_inner"] = self.recovered_inner
        return out


def _attitude_rate(traj: Trajectory) -> np.ndarray:
    """:math:`\\|\\dot\\eta\\|_\\infty` per sample [rad/s]: the ``<angle>_dot`` states where the
    plant has them, else central differences of the unwrapped angles."""
    names = [s.name for s in traj.states]
    cols = []
    for a in traj.pointing_states:
        if f"{a}_dot" in names:
            cols.append(traj.state(f"{a}_dot"))
        else:
            cols.append(np.gradient(np.unwrap(traj.state(a)), traj.t))
    return np.max(np.abs(np.column_stack(cols)), axis=1)


def _windows(shots: Sequence[ShotEvent], t_end: float, pre: float) -> list[tuple[float, float]]:
    out = []
    for i, ev in enumerate(shots):
        start = ev.commanded - pre
        if i > 0:
            start = max(start, shots[i - 1].fired)
        end = t_end if i + 1 == len(shots) else max(shots[i + 1].commanded - pre, ev.end)
        out.append((start, min(end, t_end)))
    return out


def _settle(t: np.ndarray, ok: np.ndarray, fired: float) -> float | None:
    """First time after the last violation in ``t >= fired``, minus ``fired`` [s]."""
    after = t >= fired
    ok, t = ok[after], t[after]
    if not ok.size or not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return float(t[bad[-1] + 1] - fired) if bad.size else 0.0


def _held_integral(t: np.ndarray, values: np.ndarray, a: float, b: float) -> float:
    """:math:`\\int_a^b v\\,dt` of samples held from each output time to the next (ZOH)."""
    right = np.append(t[1:], t[-1])
    overlap = np.clip(np.minimum(right, b) - np.maximum(t, a), 0.0, None)
    return float(np.sum(values * overlap))


def _interp(t: np.ndarray, y: np.ndarray, at: float) -> np.ndarray:
    return np.array([np.interp(at, t, col) for col in np.atleast_2d(y.T)])


def _checked(traj: Trajectory, aim: np.ndarray | None) -> tuple[np.ndarray, str]:
    """The aim (zero by default) and the effort unit, after checking ``traj`` can be judged."""
    n_aim = len(traj.pointing_states)
    aim = np.zeros(n_aim) if aim is None else np.asarray(aim, dtype=float).reshape(n_aim)
    n_att = len(traj.attitude_states)
    if traj.attitude_command.shape != (len(traj.t), n_att):
        raise ValueError(f"attitude_command has shape {traj.attitude_command.shape}, expected "
                         f"{(len(traj.t), n_att)}")
    units = {c.unit for c in traj.controls}
    if len(units) != 1:
        raise ValueError(f"control effort needs commands in one unit, got {sorted(units)}")
    unit = units.pop()
    return aim, _EFFORT_UNITS.get(unit, f"({unit})^2*s")


def _diverged(traj: Trajectory) -> bool:
    return traj.info.get("diverged") is not None or not np.all(np.isfinite(traj.x))


def shot_metrics(traj: Trajectory, *, trim_u: np.ndarray, aim: np.ndarray | None = None,
                 barrel_time: float | None = None, tol_deg: float = 0.5,
                 tol_rate_deg_s: float = 5.0, pre_window: float = 0.25,
                 launcher_direction: Sequence[float] | None = None
                 ) -> tuple[ShotMetrics, ...]:
    """One :class:`ShotMetrics` per shot of ``traj``.

    Parameters
    ----------
    traj : Trajectory
        A simulated response with its shots.
    trim_u : numpy.ndarray
        Trim command :math:`u^*` the effort is measured from [control units].
    aim : numpy.ndarray, optional
        Aimed attitude, one value per ``traj.pointing_states`` [rad]; default zero (hover).
    barrel_time : float, optional
        Time from the pulse start to projectile exit :math:`t_b` [s]; default the pulse
        duration.
    tol_deg : float
        Attitude error band of the recovery time [deg].
    tol_rate_deg_s : float
        Attitude rate band of the recovery time [deg/s].
    pre_window : float
        How long before the commanded shot the window opens :math:`t_{pre}` [s].
    launcher_direction : sequence of float, optional
        Body direction of fire for three-axis plants (``Quad3dParams.launcher_direction``).

    Returns
    -------
    tuple of ShotMetrics
        In shot order. If the simulation diverged or the state is not finite, every shot is
        ``status="unstable"`` with no numbers: a divergent design has no settling time.
    """
    if pre_window < 0:
        raise ValueError(f"pre_window must be >= 0 s (got {pre_window!r})")
    aim, effort_unit = _checked(traj, aim)
    t = traj.t
    windows = _windows(traj.shots, float(t[-1]), pre_window)
    if _diverged(traj):
        missing = dict.fromkeys(_NUMERIC)
        return tuple(ShotMetrics(shot=ev.index, fired_s=ev.fired, status="unstable", window_s=w,
                                 recovered=False, recovered_inner=False,
                                 control_effort_unit=effort_unit, **missing)
                     for ev, w in zip(traj.shots, windows))

    series = _Series.of(traj, trim_u=trim_u, aim=aim, tol_deg=tol_deg,
                        tol_rate_deg_s=tol_rate_deg_s, launcher_direction=launcher_direction)
    rows = []
    for ev, window in zip(traj.shots, windows):
        t_exit = ev.fired + (ev.duration if barrel_time is None else barrel_time)
        d_exit = directions(traj.pointing_states, _interp(t, series.att, t_exit)[None, :],
                            aim, launcher_direction)
        el, az = elevation_azimuth_deg(d_exit)
        rows.append(ShotMetrics(
            shot=ev.index, fired_s=ev.fired, status="ok", window_s=window,
            exit_error_deg=float(off_aim_deg(d_exit)[0]), exit_elevation_deg=float(el[0]),
            exit_azimuth_deg=float(az[0]), control_effort_unit=effort_unit,
            **series.window(window, since=ev.fired, station_at=ev.commanded)))
    return tuple(rows)


@dataclass(frozen=True)
class _Series:
    """A response's per-sample pointing error, inner-loop error, rate check, position and
    effort, from which any window is judged."""

    t: np.ndarray
    att: np.ndarray
    err_deg: np.ndarray
    inner_deg: np.ndarray
    rate_ok: np.ndarray
    pos: np.ndarray
    effort: np.ndarray
    saturated: np.ndarray
    tol_deg: float

    @classmethod
    def of(cls, traj: Trajectory, *, trim_u: np.ndarray, aim: np.ndarray, tol_deg: float,
           tol_rate_deg_s: float, launcher_direction: Sequence[float] | None) -> "_Series":
        att = np.column_stack([traj.state(a) for a in traj.pointing_states])
        err_deg = off_aim_deg(directions(traj.pointing_states, att, aim, launcher_direction))
        inner = np.column_stack([traj.state(a) for a in traj.attitude_states])
        inner_deg = np.degrees(np.max(np.abs(np.angle(np.exp(
            1j * (inner - traj.attitude_command)))), axis=1))
        pos_names = [p for p in POSITION_STATES if p in [s.name for s in traj.states]]
        pos = np.column_stack([traj.x[:, index_of(traj.states, p)] for p in pos_names])
        return cls(t=traj.t, att=att, err_deg=err_deg, inner_deg=inner_deg,
                   rate_ok=np.degrees(_attitude_rate(traj)) <= tol_rate_deg_s, pos=pos,
                   effort=np.sum((traj.u - np.asarray(trim_u, dtype=float)) ** 2, axis=1),
                   saturated=traj.saturated.astype(float), tol_deg=tol_deg)

    def window(self, window: tuple[float, float], *, since: float, station_at: float
               ) -> dict[str, Any]:
        """Peak deviation, recovery after ``since``, excursion from the position at
        ``station_at``, effort and saturation over ``window`` [s]."""
        a, b = window
        t = self.t
        inside = (t >= a) & (t <= b)
        station = _interp(t, self.pos, station_at)
        excursion = np.linalg.norm(self.pos - station, axis=1)
        sub = t[inside]
        rec = _settle(sub, (self.err_deg[inside] <= self.tol_deg) & self.rate_ok[inside], since)
        rec_in = _settle(sub, (self.inner_deg[inside] <= self.tol_deg) & self.rate_ok[inside],
                         since)
        return dict(
            peak_deviation_deg=float(np.max(self.err_deg[inside])),
            recovery_time_s=rec, recovered=rec is not None, recovery_time_inner_s=rec_in,
            recovered_inner=rec_in is not None,
            peak_position_excursion_m=float(np.max(excursion[inside])),
            final_position_excursion_m=float(np.linalg.norm(_interp(t, self.pos, b) - station)),
            control_effort=_held_integral(t, self.effort, a, b),
            saturation_time_s=_held_integral(t, self.saturated, a, b))


@dataclass(frozen=True)
class Figures:
    """The numbers a response is judged by, one per :class:`ShotMetrics` number (None where a
    number does not apply or is missing).

    Parameters
    ----------
    exit_error_deg, exit_elevation_deg, exit_azimuth_deg, peak_deviation_deg : float or None
        As :class:`ShotMetrics` [deg].
    recovery_time_s, recovery_time_inner_s : float or None
        As :class:`ShotMetrics` [s].
    peak_position_excursion_m, final_position_excursion_m : float or None
        As :class:`ShotMetrics` [m].
    control_effort : float or None
        As :class:`ShotMetrics` [``control_effort_unit``].
    saturation_time_s : float or None
        As :class:`ShotMetrics` [s].
    control_effort_unit : str
        Unit of ``control_effort``.
    """

    exit_error_deg: float | None
    exit_elevation_deg: float | None
    exit_azimuth_deg: float | None
    peak_deviation_deg: float | None
    recovery_time_s: float | None
    recovery_time_inner_s: float | None
    peak_position_excursion_m: float | None
    final_position_excursion_m: float | None
    control_effort: float | None
    saturation_time_s: float | None
    control_effort_unit: str

    def as_dict(self, *, signed: bool = True) -> dict[str, float | None]:
        """Values under unit-suffixed keys (``control_effort_N2s``); the signed exit
        elevation and azimuth only with ``signed``."""
        return {(effort_key(self.control_effort_unit) if name == "control_effort" else name):
                getattr(self, name) for name in _NUMERIC if signed or name not in _SIGNED}


@dataclass(frozen=True)
class Summary:
    """A response's figures over its shots, or over the whole run when nothing fired.

    Parameters
    ----------
    n_shots : int
        Shots judged (0: the run was judged as a whole, :func:`response_summary`).
    status : str
        ``"unstable"`` if any shot's run diverged, else ``"ok"``.
    recovered_all, recovered_inner_all : bool
        Whether every shot (the run) settled onto the aim and onto the commanded attitude.
    worst, mean : Figures
        Worst and mean of each number over the shots. The signed exit elevation and azimuth
        have no worst (None). A number missing for any shot has neither.
    """

    n_shots: int
    status: str
    recovered_all: bool
    recovered_inner_all: bool
    worst: Figures
    mean: Figures

    def as_dict(self) -> dict[str, Any]:
        """``n_shots``, ``status``, the flags, then ``<number>_max`` and ``<number>_mean``."""
        out: dict[str, Any] = {"n_shots": self.n_shots, "status": self.status,
                               "recovered_all": self.recovered_all,
                               "recovered_inner_all": self.recovered_inner_all}
        for name in _NUMERIC:
            key = effort_key(self.worst.control_effort_unit) if name == "control_effort" \
                else name
            if name not in _SIGNED:
                out[f"{key}_max"] = getattr(self.worst, name)
            out[f"{key}_mean"] = getattr(self.mean, name)
        return out


def summary(metrics: Sequence[ShotMetrics]) -> Summary:
    """Worst and mean of each per-shot number over the shots.

    The signed exit elevation and azimuth have a mean only (their maximum is no worst case).

    A quantity that is missing for any shot (an unrecovered shot's recovery time, every number
    of an unstable run) has no maximum or mean: both are None, never a figure over the
    remaining shots. ``status`` is ``"unstable"`` if any shot is, ``recovered_all`` and
    ``recovered_inner_all`` say whether every shot settled.
    """
    if not metrics:
        raise ValueError("no shots to summarise")
    unit = metrics[0].control_effort_unit

    def over(reduce: Any, name: str, signed_too: bool) -> float | None:
        values = [getattr(m, name) for m in metrics]
        if (name in _SIGNED and not signed_too) or any(v is None for v in values):
            return None
        return float(reduce(values))

    figures = {how: Figures(**{n: over(reduce, n, how == "mean") for n in _NUMERIC},
                            control_effort_unit=unit)
               for how, reduce in (("worst", np.max), ("mean", np.mean))}
    return Summary(n_shots=len(metrics),
                   status="unstable" if any(m.status != "ok" for m in metrics) else "ok",
                   recovered_all=all(m.recovered for m in metrics),
                   recovered_inner_all=all(m.recovered_inner for m in metrics), **figures)


def response_summary(traj: Trajectory, *, trim_u: np.ndarray, aim: np.ndarray | None = None,
                     tol_deg: float = 0.5, tol_rate_deg_s: float = 5.0,
                     launcher_direction: Sequence[float] | None = None) -> Summary:
    """A run in which nothing fired, judged as a whole (the thesis's recovery from initial
    body rates).

    The window is the whole run :math:`[0, t_{end}]`: the peak deviation from the aim, the
    recovery time from :math:`t = 0` (the tolerances of :func:`shot_metrics`), the excursion
    from the starting position, the effort and the saturation time; there is no exit. Every
    number is None when the run diverged.
    """
    aim, effort_unit = _checked(traj, aim)
    blank = dict.fromkeys(_NUMERIC)
    if _diverged(traj):
        none = Figures(**blank, control_effort_unit=effort_unit)
        return Summary(n_shots=0, status="unstable", recovered_all=False,
                       recovered_inner_all=False, worst=none, mean=none)
    series = _Series.of(traj, trim_u=trim_u, aim=aim, tol_deg=tol_deg,
                        tol_rate_deg_s=tol_rate_deg_s, launcher_direction=launcher_direction)
    judged = series.window((float(traj.t[0]), float(traj.t[-1])), since=float(traj.t[0]),
                           station_at=float(traj.t[0]))
    recovered, inner = judged.pop("recovered"), judged.pop("recovered_inner")
    figures = Figures(**(blank | judged), control_effort_unit=effort_unit)
    return Summary(n_shots=0, status="ok", recovered_all=recovered, recovered_inner_all=inner,
                   worst=figures, mean=figures)
