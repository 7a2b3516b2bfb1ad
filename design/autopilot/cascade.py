"""The autopilot's cascade as a design: attitude P, rate PID with feed-forward and filters,
normalised torque, the airframe's allocation -- exactly what a PX4 or ArduPilot parameter set
does, at the autopilot's loop rates.

Per axis (roll, pitch, yaw; the planar plants have pitch only), with the attitude error
:math:`e` [rad] (the body-frame rotation vector from the measured to the set-point attitude,
PX4's :math:`2\\,\\mathrm{sign}(q_{e,w})\\, q_{e,xyz}`; in the plane :math:`\\theta_{sp}-\\theta`)
and the measured body rate :math:`\\omega` [rad/s]:

.. math::
    r = P_{att}\\, e \\qquad \\text{(rate set-point, held between attitude-loop samples)}

**PX4** (``mc_att_control/AttitudeControl/AttitudeControl.cpp`` @ 014866564299,
``mc_rate_control/RateControl/RateControl.cpp`` @ 1a3829573bac,
``mc_rate_control/MulticopterRateControl.cpp`` @ 8ab295e86874: ``MC_*RATE_K`` multiplies P, I
and D, not FF), with :math:`\\omega_f = L_{g}(s)\\,\\omega` the gyro low-pass
(``IMU_GYRO_CUTOFF``, second-order Butterworth) and :math:`\\alpha_f = s\\, L_{d}(s)\\,\\omega`
the angular acceleration through the D-term low-pass (``IMU_DGYRO_CUTOFF``, second-order
Butterworth; ``sensors/vehicle_angular_velocity/imu_gyro_parameters.yaml`` @ 00623da7b49e):

.. math::
    \\tau_n = K (P (r - \\omega_f) + I \\textstyle\\int (r - \\omega_f) - D\\, \\alpha_f)
              + F\\, r, \\qquad |K I \\textstyle\\int| \\le \\text{INT\\_LIM}

and on yaw the first-order ``MC_YAW_TQ_CUTOFF`` low-pass on :math:`\\tau_n`.

**ArduPilot** (``AC_AttitudeControl/AC_AttitudeControl_Multi.cpp`` @ 0074fbc97028,
``AC_PID/AC_PID.cpp`` @ 00e79c1a8aca ``update_all``): the gyro through the second-order
``INS_GYRO_FILTER``, the target through the first-order ``FLTT``, the error through ``FLTE``
and the error's derivative through ``FLTD`` (a first-order filter :math:`f` is
:math:`\\omega_c/(s + \\omega_c)`, 0 Hz = none):

.. math::
    r_f = f_T\\, r, \\quad \\epsilon = f_E (r_f - \\omega_f), \\quad
    \\tau_n = P \\epsilon + I \\textstyle\\int \\epsilon + D\\, s f_D\\, \\epsilon + F\\, r_f,
    \\qquad |I \\textstyle\\int| \\le \\text{IMAX}

The normalised torques and the collective thrust go through the airframe's allocation
(:func:`recoilctl.design.autopilot.allocation.wrench_matrix`) and the plant's exact mixer inverse.
The collective thrust comes from a height PD that stands in for the position controller (PX4
``mc_pos_control``, ArduPilot ``AC_PosControl``), with tilt compensation, and is not exported:

.. math:: T = \\frac{T^* - m^* (k_{p,z} (h - h_{sp}) + k_{d,z} \\dot h)}{\\cos\\phi\\cos\\theta}

with :math:`m^* = T^*/g` the trim thrust over gravity.

What is left out, and why it does not change the linearisation about hover: PX4's integrator
factor :math:`1 - (e_\\omega / 400°/s)^2` (above 0.97 below 70 deg/s of rate error), its
attitude reference model (a constant set-point leaves it at rest) and the tilt-prioritised
reduced attitude with yaw weight (equal to the full quaternion error to first order);
ArduPilot's square-root angle controller (linear for small errors), its input shaping and slew
limiter (``SMAX`` = 0); both autopilots' rate limits, notch filters, battery scaling and the
mixer's saturation handling (``saturate`` clips the commands to the actuator bounds only).

The continuous law ``(x, z) -> (u, z_dot)`` (:attr:`Cascade.law`) is what linearisation sees;
:meth:`Cascade.step` advances the filter and integrator states exactly over a sample with the
measurement held (zero-order hold of their linear dynamics), clamps the integrators and holds
the rate set-point between attitude-loop samples (``attitude_rate_hz`` below the rate loop's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Mapping

import casadi as ca
import numpy as np
from scipy.linalg import expm

from recoilctl.design.autopilot.allocation import (Airframe, airframe, rotors_from_parameters,
                                                   wrench_matrix)
from recoilctl.design.controller import Controller, ControllerError
from recoilctl.design.evaluator import Evaluator
from recoilctl.design.gains import Gain, GainTable
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.signals import Signal
from recoilctl.ocp.plants.trim import OperatingPoint

AXIS_STATES = {"roll": ("phi", "p"), "pitch": ("theta", "q"), "yaw": ("psi", "r")}
PLANAR_AXIS = ("theta", "theta_dot")
PX4_AXIS = {"roll": ("MC_ROLL_P", "MC_ROLLRATE_", "MC_RR_INT_LIM"),
            "pitch": ("MC_PITCH_P", "MC_PITCHRATE_", "MC_PR_INT_LIM"),
            "yaw": ("MC_YAW_P", "MC_YAWRATE_", "MC_YR_INT_LIM")}
AP_AXIS = {"roll": "RLL", "pitch": "PIT", "yaw": "YAW"}
HEIGHT_GAINS = {"kp_z": "1/s^2", "kd_z": "1/s"}


def px4_names(axis: str) -> dict[str, str]:
    """PX4's parameter of each term of ``axis``: att_p, p, i, d, ff, k, imax."""
    att, rate, lim = PX4_AXIS[axis]
    return {"att_p": att, "p": rate + "P", "i": rate + "I", "d": rate + "D", "ff": rate + "FF",
            "k": rate + "K", "imax": lim}


def ap_names(axis: str) -> dict[str, str]:
    """ArduPilot's parameter of each term of ``axis``: att_p, p, i, d, ff, imax, fltt, flte,
    fltd."""
    a = AP_AXIS[axis]
    return {"att_p": f"ATC_ANG_{a}_P", "p": f"ATC_RAT_{a}_P", "i": f"ATC_RAT_{a}_I",
            "d": f"ATC_RAT_{a}_D", "ff": f"ATC_RAT_{a}_FF", "imax": f"ATC_RAT_{a}_IMAX",
            "fltt": f"ATC_RAT_{a}_FLTT", "flte": f"ATC_RAT_{a}_FLTE",
            "fltd": f"ATC_RAT_{a}_FLTD"}


PX4_DEFAULTS: dict[str, float] = {
    "MC_ROLL_P": 4.0, "MC_PITCH_P": 4.0, "MC_YAW_P": 2.8,
    **{px4_names(a)["p"]: v for a, v in (("roll", 0.15), ("pitch", 0.15), ("yaw", 0.2))},
    **{px4_names(a)["i"]: v for a, v in (("roll", 0.2), ("pitch", 0.2), ("yaw", 0.1))},
    **{px4_names(a)["d"]: v for a, v in (("roll", 0.003), ("pitch", 0.003), ("yaw", 0.0))},
    **{px4_names(a)[t]: v for a in PX4_AXIS for t, v in (("ff", 0.0), ("k", 1.0),
                                                         ("imax", 0.3))},
    "IMU_GYRO_CUTOFF": 40.0, "IMU_DGYRO_CUTOFF": 20.0, "MC_YAW_TQ_CUTOFF": 2.0}
"""PX4's defaults (mc_att_control_params.yaml @ 29b5fbefb1a9, mc_rate_control_params.yaml
@ 0227117ffe33, imu_gyro_parameters.yaml @ 00623da7b49e)."""
AP_DEFAULTS: dict[str, float] = {
    **{ap_names(a)["att_p"]: 4.5 for a in AP_AXIS},
    **{ap_names(a)[t]: v for a in ("roll", "pitch") for t, v in (
        ("p", 0.135), ("i", 0.135), ("d", 0.0036), ("ff", 0.0), ("imax", 0.5), ("fltt", 20.0),
        ("flte", 0.0), ("fltd", 20.0))},
    **{ap_names("yaw")[t]: v for t, v in (
        ("p", 0.18), ("i", 0.018), ("d", 0.0), ("ff", 0.0), ("imax", 0.5), ("fltt", 20.0),
        ("flte", 2.5), ("fltd", 20.0))},
    "INS_GYRO_FILTER": 20.0}
"""ArduPilot Copter's defaults (AC_AttitudeControl_Multi.h @ 0074fbc97028: rate PIDs and their
filters; AC_ATTITUDE_CONTROL_ANGLE_P 4.5; AP_InertialSensor INS_GYRO_FILTER 20 Hz)."""
DEFAULTS = {"px4": PX4_DEFAULTS, "ardupilot": AP_DEFAULTS}


def parameter_names(autopilot: str, axes: tuple[str, ...]) -> tuple[str, ...]:
    """The autopilot parameters a cascade on ``axes`` sets, in file order."""
    if autopilot == "px4":
        names = [n for a in axes for n in px4_names(a).values()]
        names += ["IMU_GYRO_CUTOFF", "IMU_DGYRO_CUTOFF"] + (["MC_YAW_TQ_CUTOFF"]
                                                           if "yaw" in axes else [])
        return tuple(names)
    if autopilot == "ardupilot":
        return tuple([n for a in axes for n in ap_names(a).values()] + ["INS_GYRO_FILTER"])
    raise ControllerError(f"autopilot must be px4 or ardupilot (got {autopilot!r})")


UNITS = {"att_p": "1/s", "p": "1/(rad/s)", "i": "1/rad", "d": "1/(rad/s^2)", "ff": "1/(rad/s)",
         "k": "1", "imax": "1", "fltt": "Hz", "flte": "Hz", "fltd": "Hz"}
WHAT = {"att_p": "{a} angle error -> rate set-point",
        "p": "{a} rate error -> normalised torque", "i": "integral of the {a} rate error",
        "d": "{a} angular acceleration (PX4) / rate-error derivative (ArduPilot)",
        "ff": "{a} rate set-point -> normalised torque", "k": "{a} rate P, I, D together",
        "imax": "{a} integrator limit [normalised torque]",
        "fltt": "{a} rate target low-pass", "flte": "{a} rate error low-pass",
        "fltd": "{a} derivative low-pass"}


def parameter_unit(name: str) -> tuple[str, str]:
    """Unit and meaning of a cascade parameter by its autopilot name."""
    for axis in AXIS_STATES:
        for table in (px4_names(axis), ap_names(axis)):
            for term, n in table.items():
                if n == name:
                    return UNITS[term], WHAT[term].format(a=axis)
    if name in HEIGHT_GAINS:
        return HEIGHT_GAINS[name], ("height error" if name == "kp_z" else "climb rate") + \
            " -> vertical acceleration (stands in for the position controller; not exported)"
    return "Hz", {"IMU_GYRO_CUTOFF": "gyro low-pass (2nd order)",
                  "IMU_DGYRO_CUTOFF": "D-term angular-acceleration low-pass (2nd order)",
                  "MC_YAW_TQ_CUTOFF": "yaw torque low-pass (1st order)",
                  "INS_GYRO_FILTER": "gyro low-pass (2nd order)"}.get(name, name)


@dataclass(frozen=True)
class CascadeSettings:
    """A cascade: the autopilot, its parameters, the height loop, loop rates and airframe.

    Parameters
    ----------
    autopilot : str
        ``"px4"`` or ``"ardupilot"``.
    values : Mapping[str, float]
        The autopilot's parameters (:func:`parameter_names`); missing ones take
        :data:`DEFAULTS`.
    kp_z, kd_z : float
        Height loop [1/s^2], [1/s].
    attitude_rate_hz : float or None
        Attitude-loop rate [Hz]; a whole fraction of the rate loop's (default: the same).
    airframe : Mapping[str, float]
        The airframe parameters the autopilot mixes for: PX4 ``CA_ROTOR_COUNT``,
        ``CA_ROTORn_PX/PY/PZ/KM/CT``; ArduPilot ``FRAME_CLASS``, ``FRAME_TYPE``. Missing ones are
        the plant's own airframe (:func:`recoilctl.design.autopilot.allocation.airframe`).
    """

    autopilot: str = "px4"
    values: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    kp_z: float = 0.0
    kd_z: float = 0.0
    attitude_rate_hz: float | None = None
    airframe: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))

    def full(self, axes: tuple[str, ...]) -> dict[str, float]:
        """Every parameter of ``axes``, defaults filled in."""
        names = parameter_names(self.autopilot, axes)
        unknown = sorted(set(self.values) - set(names))
        if unknown:
            raise ControllerError(f"{self.autopilot} cascade on {', '.join(axes)}: unknown "
                                  f"parameter(s) {', '.join(unknown)}")
        defaults = DEFAULTS[self.autopilot]
        out = {}
        for n in names:
            v = self.values.get(n, defaults[n])
            if isinstance(v, bool) or not isinstance(v, (int, float, np.number)) \
                    or not math.isfinite(v) or v < 0:
                raise ControllerError(f"{n} must be a finite number >= 0 (got {v!r})")
            out[n] = float(v)
        return out


@dataclass(frozen=True)
class FeedForward:
    """A profile of normalised commands played relative to each commanded shot.

    Parameters
    ----------
    rate_hz : float
        Sample rate of the profile [Hz].
    lead : int
        Samples before the trigger; sample ``j`` holds over
        :math:`[t_s + (j - lead)/f, t_s + (j - lead + 1)/f)`.
    values : numpy.ndarray
        ``(n, 1 + n_axes)``: collective thrust, then torque per axis (plant sign convention),
        in the cascade's autopilot's normalised units.
    shots : tuple of float
        Commanded shot times [s] it is played at.
    """

    rate_hz: float
    lead: int
    values: np.ndarray
    shots: tuple[float, ...] = ()

    def at(self, t: float) -> np.ndarray:
        """The summed profile at time ``t`` [s] (zero-order hold, sample-exact)."""
        out = np.zeros(self.values.shape[1])
        for shot in self.shots:
            j = math.floor((t - shot) * self.rate_hz + 1e-6) + self.lead
            if 0 <= j < len(self.values):
                out += self.values[j]
        return out


class _Block:
    """Accumulates symbolic filter/integrator states of one axis."""

    def __init__(self, axis: str):
        self.axis, self.names, self.syms, self.rhs = axis, [], [], []
        self.integrator: int | None = None
        self.limit = math.inf

    def state(self, name: str, unit: str) -> ca.SX:
        s = ca.SX.sym(f"{self.axis}_{name}")
        self.names.append(Signal(f"{self.axis}_{name}", unit, f"{self.axis} {name}"))
        self.syms.append(s)
        self.rhs.append(None)
        return s

    def set(self, s: ca.SX, rhs: ca.SX) -> None:
        self.rhs[[i for i, v in enumerate(self.syms) if v is s][0]] = rhs

    def lowpass2(self, u: ca.SX, hz: float, what: str) -> tuple[ca.SX, ca.SX]:
        """Butterworth :math:`\\omega_c^2/(s^2 + \\sqrt2\\omega_c s + \\omega_c^2)`: output
        and its derivative."""
        wc = 2 * math.pi * hz
        y, yd = self.state(f"{what}_lp", "rad/s"), self.state(f"{what}_lp_rate", "rad/s^2")
        self.set(y, yd)
        self.set(yd, wc ** 2 * (u - y) - math.sqrt(2) * wc * yd)
        return y, yd

    def lowpass1(self, u: ca.SX, hz: float, what: str, unit: str) -> tuple[ca.SX, ca.SX]:
        """:math:`\\omega_c/(s+\\omega_c)`: output and its derivative."""
        wc = 2 * math.pi * hz
        y = self.state(f"{what}_lp", unit)
        dy = wc * (u - y)
        self.set(y, dy)
        return y, dy


def _px4_axis(block: _Block, v: dict[str, float], names: dict[str, str], r: ca.SX, w: ca.SX,
              globals_: dict[str, float], yaw: bool) -> ca.SX:
    k = v[names["k"]]
    p, i, d, ff = (v[names[t]] for t in ("p", "i", "d", "ff"))
    gyro = globals_["IMU_GYRO_CUTOFF"]
    w_f = block.lowpass2(w, gyro, "gyro")[0] if gyro > 0 else w
    alpha = 0.0
    if d != 0.0:
        dgyro = globals_["IMU_DGYRO_CUTOFF"]
        if dgyro <= 0:
            raise ControllerError(f"{names['d']} > 0 with IMU_DGYRO_CUTOFF = 0: an unfiltered "
                                  "derivative has no continuous model here")
        alpha = block.lowpass2(w, dgyro, "dterm")[1]
    torque = k * p * (r - w_f) - k * d * alpha + ff * r
    if i != 0.0:
        z = block.state("integrator", "1")
        block.set(z, k * i * (r - w_f))
        block.integrator, block.limit = len(block.syms) - 1, v[names["imax"]]
        torque = torque + z
    cutoff = globals_.get("MC_YAW_TQ_CUTOFF", 0.0) if yaw else 0.0
    if cutoff > 0:
        torque = block.lowpass1(torque, cutoff, "torque", "1")[0]
    return torque


def _ap_axis(block: _Block, v: dict[str, float], names: dict[str, str], r: ca.SX, w: ca.SX,
             globals_: dict[str, float]) -> ca.SX:
    p, i, d, ff = (v[names[t]] for t in ("p", "i", "d", "ff"))
    gyro = globals_["INS_GYRO_FILTER"]
    w_f = block.lowpass2(w, gyro, "gyro")[0] if gyro > 0 else w
    fltt, flte, fltd = (v[names[t]] for t in ("fltt", "flte", "fltd"))
    r_f = block.lowpass1(r, fltt, "target", "rad/s")[0] if fltt > 0 else r
    raw = r_f - w_f
    err = block.lowpass1(raw, flte, "error", "rad/s")[0] if flte > 0 else raw
    torque = p * err + ff * r_f
    if d != 0.0:
        if fltd <= 0:
            raise ControllerError(f"{names['d']} > 0 with {names['fltd']} = 0: an unfiltered "
                                  "derivative has no continuous model here")
        torque = torque + d * block.lowpass1(err, fltd, "derivative", "rad/s")[1]
    if i != 0.0:
        z = block.state("integrator", "1")
        block.set(z, i * err)
        block.integrator, block.limit = len(block.syms) - 1, v[names["imax"]]
        torque = torque + z
    return torque


def _quaternion(phi: ca.SX, theta: ca.SX, psi: ca.SX) -> ca.SX:
    """Z-Y-X Euler angles as a unit quaternion (w, x, y, z), body to inertial."""
    c = [ca.cos(a / 2) for a in (phi, theta, psi)]
    s = [ca.sin(a / 2) for a in (phi, theta, psi)]
    return ca.vertcat(c[0] * c[1] * c[2] + s[0] * s[1] * s[2],
                      s[0] * c[1] * c[2] - c[0] * s[1] * s[2],
                      c[0] * s[1] * c[2] + s[0] * c[1] * s[2],
                      c[0] * c[1] * s[2] - s[0] * s[1] * c[2])


def _qmul(a: ca.SX, b: ca.SX) -> ca.SX:
    return ca.vertcat(a[0] * b[0] - a[1] * b[1] - a[2] * b[2] - a[3] * b[3],
                      a[0] * b[1] + a[1] * b[0] + a[2] * b[3] - a[3] * b[2],
                      a[0] * b[2] - a[1] * b[3] + a[2] * b[0] + a[3] * b[1],
                      a[0] * b[3] + a[1] * b[2] - a[2] * b[1] + a[3] * b[0])


def attitude_error(model: PlantModel, x: ca.SX, setpoint: Mapping[str, float]
                   ) -> tuple[ca.SX, ca.SX]:
    """Attitude error [rad] per axis and the measured body rates [rad/s] (module docstring)."""
    idx = model.state_index
    if model.name == "quad3d":
        q = _quaternion(*(x[idx(a)] for a in ("phi", "theta", "psi")))
        q_sp = _quaternion(*(ca.SX(setpoint[a]) for a in ("phi", "theta", "psi")))
        qe = _qmul(ca.vertcat(q[0], -q[1], -q[2], -q[3]), q_sp)
        return 2 * ca.sign(qe[0]) * qe[1:], ca.vertcat(*(x[idx(w)] for w in "pqr"))
    return (ca.vertcat(setpoint["theta"] - x[idx("theta")]),
            ca.vertcat(x[idx("theta_dot")]))


def _height(model: PlantModel) -> tuple[str, str]:
    return ("z", "z_dot") if model.name == "quad3d" else ("y", "y_dot")


def _attitude(model: PlantModel) -> tuple[str, ...]:
    """The vehicle's attitude states the cascade holds: not the aim, which on ``planar6dof``
    is the sprung launcher's ``phi``."""
    return ("phi", "theta", "psi") if model.name == "quad3d" else ("theta",)


class Cascade(Controller):
    """The cascade of :mod:`recoilctl.design.autopilot.cascade` (module docstring), sampled at
    the rate
    loop's ``rate_hz``; with a :class:`FeedForward` it adds the profile to the normalised
    commands (``cascade-ff``)."""

    def __init__(self, *, kind: str, model: PlantModel, op: OperatingPoint, rate_hz: float,
                 settings: CascadeSettings, values: dict[str, float], frame: Airframe,
                 w: np.ndarray, law: ca.Function, parts: ca.Function,
                 blocks: list[_Block], discrete: dict[str, np.ndarray], divider: int,
                 setpoint: dict[str, float], saturate: bool, feedforward: FeedForward | None,
                 airframe_used: Mapping[str, float], extra: Mapping[str, Any]):
        internal = tuple(s for b in blocks for s in b.names)
        if divider > 1:
            internal += tuple(Signal(f"{a}_rate_sp_held", "rad/s", f"{a} rate set-point held "
                                     "between attitude-loop samples") for a in frame.axes)
        super().__init__(kind=kind, rate_hz=rate_hz, states=model.states,
                         controls=model.controls, internal_states=internal, law=law,
                         attitude_states=_attitude(model))
        self.model, self.operating_point, self.settings = model, op, settings
        self.values = MappingProxyType(dict(values))
        self.gains = MappingProxyType({**self.values, "kp_z": settings.kp_z,
                                       "kd_z": settings.kd_z})
        self.frame, self.wrench_matrix = frame, w
        self.setpoint = MappingProxyType(dict(setpoint))
        self.saturate, self.feedforward = saturate, feedforward
        self.divider = divider
        self._parts = Evaluator(parts)
        self._d = discrete
        self._n_filter = sum(len(b.names) for b in blocks)
        self._clamp = [(sum(len(bb.names) for bb in blocks[:i]) + b.integrator, b.limit)
                       for i, b in enumerate(blocks) if b.integrator is not None]
        self.airframe_used = MappingProxyType(dict(airframe_used))
        self._extra = dict(extra)

    def normalised(self, t: float, x: np.ndarray, z: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
        """Normalised command (thrust, torque per axis) and next internal state at sample
        ``t``, feed-forward included."""
        rate_sp, rates, thrust = self._parts(x)
        nf = self._n_filter
        zf = z[:nf]
        if self.divider > 1:
            k = int(round(t * self.rate_hz))
            rate_sp = rate_sp if k % self.divider == 0 else z[nf:]
        v = np.concatenate((rate_sp, rates))  # not np.r_, five times slower per sample
        torque = self._d["H"] @ zf + self._d["J"] @ v
        z_next = self._d["Phi"] @ zf + self._d["Gamma"] @ v
        for i, lim in self._clamp:
            z_next[i] = min(max(z_next[i], -lim), lim)
        n = np.concatenate(([thrust[0] / self.wrench_matrix[0, 0]], torque))
        if self.feedforward is not None:
            n = n + self.feedforward.at(t)
        z_out = np.concatenate((z_next, rate_sp)) if self.divider > 1 else z_next
        return n, z_out

    def command(self, n: np.ndarray) -> np.ndarray:
        """The plant's inputs for normalised commands ``n``."""
        return np.linalg.solve(self.frame.mixer, self.wrench_matrix @ n) \
            if self.frame.mixer.shape[0] == self.frame.mixer.shape[1] else \
            np.linalg.lstsq(self.frame.mixer, self.wrench_matrix @ n, rcond=None)[0]

    def step(self, t: float, x: np.ndarray, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Plant inputs and next internal state for the sample at ``t`` [s]."""
        n, z_next = self.normalised(t, x, z)
        u = self.command(n)
        if self.saturate:
            u = np.clip(u, self.model.u_min, self.model.u_max)
        return u, z_next

    def attitude_command(self, x: np.ndarray, z: np.ndarray) -> np.ndarray:
        """The attitude set-point [rad]."""
        return np.array([self.setpoint[a] for a in self.attitude_states])

    def torque_scales(self) -> dict[str, float]:
        """:math:`G_\\tau` per axis [N m per unit normalised torque]."""
        return {a: float(self.wrench_matrix[1 + i, 1 + i]) for i, a in enumerate(self.frame.axes)}

    def gain_table(self) -> GainTable:
        """The autopilot's parameters (named as the autopilot names them), the height loop, and
        in ``extra`` the autopilot, loop rates, airframe, wrench matrix and feed-forward."""
        rows = tuple(Gain(n, float(v), *parameter_unit(n)) for n, v in self.gains.items())
        extra = {"autopilot": self.settings.autopilot,
                 "attitude_rate_hz": self.rate_hz / self.divider,
                 "airframe": dict(self.airframe_used),
                 "wrench_matrix": self.wrench_matrix.tolist(),
                 "torque_scale_Nm": self.torque_scales(), "axes": list(self.frame.axes),
                 "setpoint": dict(self.setpoint), "saturate": self.saturate, **self._extra}
        if self.feedforward is not None:
            ff = self.feedforward
            extra["feedforward"] = {"rate_hz": ff.rate_hz, "lead_samples": ff.lead,
                                    "shots_s": list(ff.shots),
                                    "columns": ["thrust"] + list(self.frame.axes),
                                    "values": ff.values.tolist()}
        return GainTable(design=self.kind, rate_hz=self.rate_hz, gains=rows,
                         operating_point=self.operating_point.as_dict(), extra=extra)


def _discretise(f: np.ndarray, g: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    n, m = f.shape[0], g.shape[1]
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = f, g
    e = expm(big * dt)
    return e[:n, :n], e[:n, n:]


def cascade(model: PlantModel, op: OperatingPoint, *, settings: CascadeSettings,
            rate_hz: float, setpoint: Mapping[str, float] | None = None,
            saturate: bool = False, kind: str = "cascade",
            feedforward: FeedForward | None = None,
            extra: Mapping[str, Any] | None = None) -> Cascade:
    """Build the cascade on ``model`` about ``op`` (module docstring).

    Parameters
    ----------
    model : PlantModel
        ``planar3dof``, ``planar6dof`` or ``quad3d`` (with or without motor lag).
    op : OperatingPoint
        Trim; its attitude and height are the default set-point, its thrust :math:`T^*`.
    settings : CascadeSettings
        Autopilot, parameters, height loop, attitude rate, airframe.
    rate_hz : float
        Rate-loop rate [Hz].
    setpoint : Mapping[str, float], optional
        Attitude [rad] and height [m] set-points by state name.
    saturate : bool
        Clip the commands to the actuator bounds.
    kind : str
        Design name (``cascade``, ``cascade-ff``).
    feedforward : FeedForward, optional
        A profile to play on top.
    extra : Mapping, optional
        More for the gain table's ``extra`` (the mapping a design came from).

    Raises
    ------
    ControllerError
        For another plant, unknown or negative parameters, an attitude rate that does not
        divide the rate loop's, or a derivative without its filter.
    """
    if op.model != model.name:
        raise ControllerError(f"operating point is for {op.model}, not {model.name}")
    if not (isinstance(rate_hz, (int, float)) and math.isfinite(rate_hz) and rate_hz > 0):
        raise ControllerError(f"rate_hz must be a positive number (got {rate_hz!r})")
    frame = airframe(model)
    values = settings.full(frame.axes)
    att_rate = settings.attitude_rate_hz or rate_hz
    divider = rate_hz / att_rate
    if not (att_rate > 0 and abs(divider - round(divider)) < 1e-9 and round(divider) >= 1):
        raise ControllerError(f"attitude_rate_hz {att_rate:g} must be the rate loop's "
                              f"{rate_hz:g} Hz divided by a whole number")
    divider = int(round(divider))
    if settings.autopilot == "px4":
        rotors = rotors_from_parameters(settings.airframe, frame)
        w = wrench_matrix(frame, "px4", px4_rotors=rotors)
        used = frame.px4_parameters() | {k: float(v) for k, v in settings.airframe.items()}
    else:
        cls = int(settings.airframe.get("FRAME_CLASS", frame.ardupilot_frame[0]))
        typ = int(settings.airframe.get("FRAME_TYPE", frame.ardupilot_frame[1]))
        w = wrench_matrix(frame, "ardupilot", ardupilot_frame=(cls, typ))
        used = {"FRAME_CLASS": cls, "FRAME_TYPE": typ}
    if abs(np.linalg.det(w)) < 1e-12 * max(1.0, float(np.max(np.abs(w)))) ** len(w):
        raise ControllerError("the allocation cannot produce every axis's torque")

    index = model.state_index
    ref = {a: float(op.x[index(a)]) for a in _attitude(model)}
    h, h_dot = _height(model)
    ref[h] = float(op.x[index(h)])
    for k, v in (setpoint or {}).items():
        if k in ref:
            ref[k] = float(v)
    x = ca.SX.sym("x", model.nx)
    err, rates = attitude_error(model, x, ref)
    att_p = ca.DM([values[(px4_names(a) if settings.autopilot == "px4" else ap_names(a))
                          ["att_p"]] for a in frame.axes])
    rate_sp = att_p * err
    r_in = ca.SX.sym("r", len(frame.axes))
    w_in = ca.SX.sym("w", len(frame.axes))
    blocks, torques = [], []
    for i, axis in enumerate(frame.axes):
        block = _Block(axis)
        if settings.autopilot == "px4":
            torques.append(_px4_axis(block, values, px4_names(axis), r_in[i], w_in[i], values,
                                     axis == "yaw"))
        else:
            torques.append(_ap_axis(block, values, ap_names(axis), r_in[i], w_in[i], values))
        blocks.append(block)
    zf = ca.vertcat(*(s for b in blocks for s in b.syms)) if any(b.syms for b in blocks) \
        else ca.SX(0, 1)
    zf_dot = ca.vertcat(*(e for b in blocks for e in b.rhs)) if zf.numel() else ca.SX(0, 1)
    tau = ca.vertcat(*torques)
    v = ca.vertcat(r_in, w_in)
    jac = ca.Function("cascade_blocks", [zf, v], [ca.jacobian(zf_dot, zf), ca.jacobian(zf_dot, v),
                                                  ca.jacobian(tau, zf), ca.jacobian(tau, v)])
    f_m, g_m, h_m, j_m = (np.asarray(m, float).reshape(s) for m, s in zip(
        jac(np.zeros(zf.numel()), np.zeros(v.numel())),
        ((zf.numel(), zf.numel()), (zf.numel(), v.numel()), (len(frame.axes), zf.numel()),
         (len(frame.axes), v.numel()))))
    phi, gamma = _discretise(f_m, g_m, 1.0 / rate_hz)

    tilt = 1.0
    for a in ("phi", "theta"):
        if a in model.state_names():
            tilt = tilt * ca.cos(x[index(a)] - float(op.x[index(a)]))
    trim_thrust = float((frame.mixer @ np.asarray(op.u, float))[0])
    mass = trim_thrust / float(model.params.g)
    thrust = (trim_thrust - mass * (settings.kp_z * (x[index(h)] - ref[h])
                                    + settings.kd_z * x[index(h_dot)])) / tilt
    parts = ca.Function("cascade_parts", [x], [rate_sp, rates, thrust])

    z_all = ca.SX.sym("z", zf.numel() + (len(frame.axes) if divider > 1 else 0))
    zf_sym = z_all[:zf.numel()]
    blocks_rhs = ca.Function("rhs", [zf, v], [zf_dot, tau])
    zf_dot_x, tau_x = blocks_rhs(zf_sym, ca.vertcat(rate_sp, rates))
    n = ca.vertcat(thrust / w[0, 0], tau_x)
    u = ca.DM(np.linalg.solve(frame.mixer, w) if frame.mixer.shape[0] == frame.mixer.shape[1]
              else np.linalg.pinv(frame.mixer) @ w) @ n
    z_dot = ca.vertcat(zf_dot_x, ca.SX.zeros(z_all.numel() - zf.numel()))
    law = ca.Function(kind.replace("-", "_"), [x, z_all], [u, z_dot], ["x", "z"],
                      ["u", "z_dot"])
    return Cascade(kind=kind, model=model, op=op, rate_hz=float(rate_hz), settings=settings,
                   values=values, frame=frame, w=w, law=law, parts=parts, blocks=blocks,
                   discrete={"Phi": phi, "Gamma": gamma, "H": h_m, "J": j_m}, divider=divider,
                   setpoint=ref, saturate=saturate, feedforward=feedforward,
                   airframe_used=used, extra=extra or {})


def settings_of(table: GainTable) -> CascadeSettings:
    """The settings a cascade gain table records (its gains, height loop, rates, airframe)."""
    extra = table.extra
    values = {g.name: g.value for g in table.gains if g.name not in HEIGHT_GAINS}
    gains = table.values()
    att = extra.get("attitude_rate_hz")
    return CascadeSettings(autopilot=str(extra.get("autopilot", "px4")), values=values,
                           kp_z=float(gains.get("kp_z", 0.0)), kd_z=float(gains.get("kd_z", 0.0)),
                           attitude_rate_hz=None if att is None or att == table.rate_hz
                           else float(att), airframe=dict(extra.get("airframe", {})))


def feedforward_of(table: GainTable) -> FeedForward | None:
    """The feed-forward a cascade gain table records, if any."""
    ff = table.extra.get("feedforward")
    if not ff:
        return None
    return FeedForward(rate_hz=float(ff["rate_hz"]), lead=int(ff["lead_samples"]),
                       values=np.asarray(ff["values"], float),
                       shots=tuple(float(t) for t in ff["shots_s"]))

