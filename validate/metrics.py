"""Per-shot metrics of a closed-loop response: aim at projectile exit, deviation, recovery,
position excursion and control effort.

Every shot is judged over its own window

.. math::
    W_i = [\\max(t^{cmd}_i - t_{pre},\\ t^{fire}_{i-1}),\\ \\max(t^{cmd}_{i+1} - t_{pre},\\
          t^{fire}_i + T_i)]

(the last shot's window ends with the trajectory), which opens ``pre_window`` before the
commanded trigger time so that a feed-forward design's pre-shot tilt is counted, and never
reaches back past the previous shot's pulse start.

Pointing geometry. Planar plants (attitude ``theta``) carry the barrel along body -x; with the
counter-clockwise pitch the barrel's elevation is :math:`-(\\theta - \\theta_{aim})` and its
azimuth is zero. Three-axis plants (``phi, theta, psi``) fire along the body vector
:math:`\\hat n`; the barrel direction is :math:`d = R(\\eta)\\hat n` with
:math:`R = R_z(\\psi) R_y(\\theta) R_x(\\phi)` (Eq. (2.33)) and the aim is
:math:`a = R(\\eta_{aim})\\hat n`. Elevation and azimuth are taken in the aim frame (forward
:math:`a`, right :math:`r = a \\times e_z / |a \\times e_z|`, up :math:`r \\times a`), azimuth
positive to the right seen from behind the launcher.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from recoilctl.ocp.signals import index_of
from recoilctl.validate.scenario import ShotEvent
from recoilctl.validate.trajectory import Trajectory

PLANAR = ("theta",)
THREE_AXIS = ("phi", "theta", "psi")
POSITION_STATES = ("x", "y", "z")
QUAD3D_LAUNCHER_DIRECTION = (1.0, 0.0, 0.0)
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


def _rotate(eta: np.ndarray, n: np.ndarray) -> np.ndarray:
    """:math:`R_z(\\psi) R_y(\\theta) R_x(\\phi)\\,n` for rows ``eta = (phi, theta, psi)``."""
    return Rotation.from_euler("ZYX", np.asarray(eta)[:, ::-1]).apply(n)


def aim_frame(aim_direction: np.ndarray) -> np.ndarray:
    """Rows forward, right, up of the aim frame (inertial z up) for a unit aim direction."""
    right = np.cross(aim_direction, [0.0, 0.0, 1.0])
    if np.linalg.norm(right) < 1e-9:
        raise ValueError("the aim is vertical: no horizontal/vertical split of the error")
    right /= np.linalg.norm(right)
    return np.vstack([aim_direction, right, np.cross(right, aim_direction)])


def directions(attitude_states: tuple[str, ...], attitude: np.ndarray, aim: np.ndarray,
               launcher_direction: Sequence[float] | None = None) -> np.ndarray:
    """Barrel directions in the aim frame (forward, right, up), one unit row per attitude row.

    Parameters
    ----------
    attitude_states : tuple of str
        Names of the columns of ``attitude``: ``("theta",)`` or ``("phi", "theta", "psi")``.
    attitude : numpy.ndarray
        Attitude rows ``(M, n_att)`` [rad].
    aim : numpy.ndarray
        Aimed attitude [rad].
    launcher_direction : sequence of float, optional
        Body direction of fire (three-axis plants; default body +x, the quad3d default).
    """
    if attitude_states == PLANAR:
        if launcher_direction is not None:
            raise ValueError("a planar plant fires along body -x; launcher_direction is for "
                             "three-axis attitudes")
        elevation = -np.angle(np.exp(1j * (attitude[:, 0] - aim[0])))
        return np.column_stack([np.cos(elevation), np.zeros_like(elevation),
                                np.sin(elevation)])
    if attitude_states == THREE_AXIS:
        n = np.asarray(QUAD3D_LAUNCHER_DIRECTION if launcher_direction is None
                       else launcher_direction, dtype=float)
        n = n / np.linalg.norm(n)
        frame = aim_frame(_rotate(aim[None, :], n)[0])
        return _rotate(attitude, n) @ frame.T
    raise ValueError(f"no pointing geometry for attitude states {attitude_states}")


def off_aim_deg(d: np.ndarray) -> np.ndarray:
    """Angle of aim-frame directions from the aim (forward axis) [deg]."""
    return np.degrees(np.arctan2(np.hypot(d[:, 1], d[:, 2]), d[:, 0]))


def elevation_azimuth_deg(d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Elevation :math:`\\arcsin d_u` and azimuth :math:`\\operatorname{atan2}(d_r, d_f)` of
    aim-frame directions [deg]."""
    return (np.degrees(np.arcsin(np.clip(d[:, 2], -1.0, 1.0))),
            np.degrees(np.arctan2(d[:, 1], d[:, 0])))


def _attitude_rate(traj: Trajectory) -> np.ndarray:
    """:math:`\\|\\dot\\eta\\|_\\infty` per sample [rad/s]: the ``<angle>_dot`` states where the
    plant has them, else central differences of the unwrapped angles."""
    names = [s.name for s in traj.states]
    cols = []
    for a in traj.attitude_states:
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
        Aimed attitude, one value per ``traj.attitude_states`` [rad]; default zero (hover).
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
    n_att = len(traj.attitude_states)
    aim = np.zeros(n_att) if aim is None else np.asarray(aim, dtype=float).reshape(n_att)
    if traj.attitude_command.shape != (len(traj.t), n_att):
        raise ValueError(f"attitude_command has shape {traj.attitude_command.shape}, expected "
                         f"{(len(traj.t), n_att)}")
    if pre_window < 0:
        raise ValueError(f"pre_window must be >= 0 s (got {pre_window!r})")
    units = {c.unit for c in traj.controls}
    if len(units) != 1:
        raise ValueError(f"control effort needs commands in one unit, got {sorted(units)}")
    unit = units.pop()
    effort_unit = _EFFORT_UNITS.get(unit, f"({unit})^2*s")
    t = traj.t
    windows = _windows(traj.shots, float(t[-1]), pre_window)
    if traj.info.get("diverged") is not None or not np.all(np.isfinite(traj.x)):
        missing = dict.fromkeys(_NUMERIC)
        return tuple(ShotMetrics(shot=ev.index, fired_s=ev.fired, status="unstable", window_s=w,
                                 recovered=False, recovered_inner=False,
                                 control_effort_unit=effort_unit, **missing)
                     for ev, w in zip(traj.shots, windows))

    att = np.column_stack([traj.state(a) for a in traj.attitude_states])
    err_deg = off_aim_deg(directions(traj.attitude_states, att, aim, launcher_direction))
    inner_deg = np.degrees(np.max(np.abs(np.angle(np.exp(1j * (att - traj.attitude_command)))),
                                  axis=1))
    rate_ok = np.degrees(_attitude_rate(traj)) <= tol_rate_deg_s
    pos_names = [p for p in POSITION_STATES if p in [s.name for s in traj.states]]
    pos = np.column_stack([traj.x[:, index_of(traj.states, p)] for p in pos_names])
    effort = np.sum((traj.u - np.asarray(trim_u, dtype=float)) ** 2, axis=1)
    rows = []
    for ev, (a, b) in zip(traj.shots, windows):
        inside = (t >= a) & (t <= b)
        t_exit = ev.fired + (ev.duration if barrel_time is None else barrel_time)
        d_exit = directions(traj.attitude_states, _interp(t, att, t_exit)[None, :], aim,
                            launcher_direction)
        el, az = elevation_azimuth_deg(d_exit)
        excursion = np.linalg.norm(pos - _interp(t, pos, ev.commanded), axis=1)
        final = np.linalg.norm(_interp(t, pos, b) - _interp(t, pos, ev.commanded))
        sub = t[inside]
        rec = _settle(sub, (err_deg[inside] <= tol_deg) & rate_ok[inside], ev.fired)
        rec_in = _settle(sub, (inner_deg[inside] <= tol_deg) & rate_ok[inside], ev.fired)
        rows.append(ShotMetrics(
            shot=ev.index, fired_s=ev.fired, status="ok", window_s=(a, b),
            exit_error_deg=float(off_aim_deg(d_exit)[0]), exit_elevation_deg=float(el[0]),
            exit_azimuth_deg=float(az[0]), peak_deviation_deg=float(np.max(err_deg[inside])),
            recovery_time_s=rec, recovered=rec is not None, recovery_time_inner_s=rec_in,
            recovered_inner=rec_in is not None,
            peak_position_excursion_m=float(np.max(excursion[inside])),
            final_position_excursion_m=float(final),
            control_effort=_held_integral(t, effort, a, b), control_effort_unit=effort_unit,
            saturation_time_s=_held_integral(t, traj.saturated.astype(float), a, b)))
    return tuple(rows)


def summary(metrics: Sequence[ShotMetrics]) -> dict[str, Any]:
    """Worst (``_max``) and mean (``_mean``) of each per-shot number over the shots.

    The signed exit elevation and azimuth have a mean only (their maximum is no worst case).

    A quantity that is missing for any shot (an unrecovered shot's recovery time, every number
    of an unstable run) has no maximum or mean: both are None, never a figure over the
    remaining shots. ``status`` is ``"unstable"`` if any shot is, ``recovered_all`` and
    ``recovered_inner_all`` say whether every shot settled.
    """
    if not metrics:
        raise ValueError("no shots to summarise")
    rows = [m.as_dict() for m in metrics]
    out: dict[str, Any] = {"n_shots": len(rows),
                           "status": "unstable" if any(m.status != "ok" for m in metrics)
                           else "ok",
                           "recovered_all": all(m.recovered for m in metrics),
                           "recovered_inner_all": all(m.recovered_inner for m in metrics)}
    for key in rows[0]:
        if key in ("shot", "fired_s", "status", "window_start_s", "window_end_s", "recovered",
                   "recovered_inner"):
            continue
        values = [r[key] for r in rows]
        complete = all(v is not None for v in values)
        if key not in _SIGNED:
            out[f"{key}_max"] = float(np.max(values)) if complete else None
        out[f"{key}_mean"] = float(np.mean(values)) if complete else None
    return out
