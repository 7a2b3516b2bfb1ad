"""The autopilot's cascade as a design: attitude P, rate PID with feed-forward and filters,
normalised torque, the airframe's allocation -- exactly what a PX4 or ArduPilot parameter set
(:mod:`recoilctl.design.autopilot.cascade_settings`) does, at the autopilot's loop rates.

Per axis (roll, pitch, yaw; the planar plants have pitch only), with the attitude error
:math:`e` [rad] and the measured body rate :math:`\\omega` [rad/s], the rate set-point
:math:`r` is held between attitude-loop samples and the rate loop turns :math:`r` and
:math:`\\omega` into the normalised torque :math:`\\tau_n`, each autopilot as it does:

- **PX4** as its firmware runs it (the reference,
  :mod:`recoilctl.design.autopilot.px4_firmware`): PX4's tilt-prioritised error with
  ``MC_YAW_WEIGHT``, the yaw gain over the weight and the ``MC_*RATE_MAX`` limits
  (:mod:`recoilctl.design.autopilot.px4_attitude_law`); the rate loop at the loop rate as the
  exact map of the gyro chain filtered at the IMU rate (``CascadeSettings.imu_rate``) with the
  gyro held over the loop sample, the current sample acting in the same tick, D on the
  filtered rate's derivative (:mod:`recoilctl.design.autopilot.px4_rate_map`); the
  integrator's factor :math:`1 - (\\epsilon / 400°/s)^2`, its clamp, and its freeze while the
  allocation leaves torque of the error's sign unallocated (commanded less flown, the flown
  torque the pseudo-inverse of the allocation's linear map applied to the motors' outputs).
- **ArduPilot** as its firmware runs it (the reference,
  :mod:`recoilctl.design.autopilot.ardupilot_firmware`): the thrust-vector attitude error with
  its heading remainder and yaw limit through the square-root controller (``ATC_ACC_*_MAX``;
  :mod:`recoilctl.design.autopilot.ardupilot_attitude_law`); the rate loop at the loop rate as
  the exact map of the ``INS_GYRO_FILTER`` biquad at the IMU rate with the gyro held over the
  loop sample and ``AC_PID``'s alpha filters, on the rate target the attitude controller left
  on the previous tick (:mod:`recoilctl.design.autopilot.ardupilot_rate_map`); the integrator
  clamped to ``IMAX`` and stopped while the allocation leaves torque on the axis unallocated
  (unless it shrinks), and ``PDMX`` on P + D.

The normalised torques and the collective thrust go through the autopilot's own allocation
and saturation handling to the motors, each motor's output times its rotor's full thrust, and
that thrust to the plant's inputs (:func:`recoilctl.design.autopilot.saturation.
allocation_function`: PX4's sequential desaturation with ``MC_AIRMODE`` 0, which keeps roll
and pitch at the cost of the collective thrust, only ever lowered, and of yaw; ArduPilot's
``output_armed_stabilizing``, which keeps roll and pitch and gives yaw only the room they leave,
then scales all three and moves the throttle). Unsaturated that is linear, the plant's wrench
:math:`W n` (:func:`recoilctl.design.autopilot.allocation.wrench_matrix`) through the plant's
exact mixer inverse, and linearisation about hover sees only that.
The collective thrust comes from a height PD that stands in for the position controller (PX4
``mc_pos_control``, ArduPilot ``AC_PosControl``), with tilt compensation, and is not exported:

.. math:: T = \\frac{T^* - m^* (k_{p,z} (h - h_{sp}) + k_{d,z} \\dot h)}{\\cos\\phi\\cos\\theta}

with :math:`m^* = T^*/g` the trim thrust over gravity.

What is left out. PX4: v1.18's attitude reference model (a constant set-point, as every
cascade flies, leaves it at rest), the gyro's variation between the loop's samples (the
firmware filters every IMU sample; here the sample read at the loop tick is held over the
IMU samples since the previous tick), and the allocator status's one-sample delay (the
firmware freezes on the status of the previous allocation, the cascade on its own sample's).
ArduPilot: the gyro's variation between samples (as PX4's), the input shaping and rate
feed-forward (``ATC_INPUT_TC``, ``ATC_RATE_FF_ENAB``: at rest at a constant set-point the
target has reached), the rate limits ``ATC_RATE_*_MAX`` (0 by default), the slew limiter
``SMAX`` (taken as not engaged), the feed-forward's scaling beyond a 30 deg thrust error, and
the mixer limit flags' one-sample delay (the cascade stops on this sample's allocation). Both:
notch filters and battery scaling.
``saturate`` clips the plant's inputs to their bounds, which the allocation's outputs already
keep.

The continuous law ``(x, z) -> (u, z_dot)`` (:attr:`Cascade.law`) is what linearisation sees.
Each autopilot's is the exact continuous equivalent of its discrete map at the loop rate (the
matrix logarithm, :func:`~recoilctl.design.autopilot.held_map.stack`), with the integrator
linear (PX4: factor 1, no clamp or freeze, exact for rate errors small against 400 deg/s;
ArduPilot: no clamp, stop or ``PDMX``) and PX4's rate limits as ``fmin``/``fmax``.
:meth:`Cascade.step` advances the filter and integrator states by the map, applies the
integrators' nonlinear update and holds the rate set-point between attitude-loop samples
(``attitude_rate_hz`` below the rate loop's).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, Mapping, Sequence

import casadi as ca
import numpy as np

from recoilctl.design.autopilot.allocation import (Airframe, airframe, rotors_from_parameters,
                                                   wrench_matrix)
from recoilctl.design.autopilot.cascade_settings import CascadeSettings, parameter_unit
from recoilctl.design.autopilot.px4_attitude_law import px4_rate_setpoint
from recoilctl.design.autopilot.px4_firmware import FLT_EPSILON, I_FACTOR_RATE
from recoilctl.design.autopilot.ardupilot_attitude_law import ardupilot_rate_setpoint
from recoilctl.design.autopilot.ardupilot_rate_map import ardupilot_rate_loop
from recoilctl.design.autopilot.held_map import RateMap
from recoilctl.design.autopilot.px4_rate_map import px4_rate_loop
from recoilctl.design.autopilot.saturation import allocation_function
from recoilctl.design.controller import Controller, ControllerError
from recoilctl.design.evaluator import Evaluator
from recoilctl.design.gains import Gain, GainTable
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.signals import Signal
from recoilctl.ocp.plants.trim import OperatingPoint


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


def _height(model: PlantModel) -> tuple[str, str]:
    return ("z", "z_dot") if model.spatial else ("y", "y_dot")


def _attitude(model: PlantModel) -> tuple[str, ...]:
    """The vehicle's attitude states the cascade holds: not the aim, which on ``planar6dof``
    is the sprung launcher's ``phi``."""
    return ("phi", "theta", "psi") if model.spatial else ("theta",)


class Cascade(Controller):
    """The cascade of :mod:`recoilctl.design.autopilot.cascade` (module docstring), sampled at
    the rate loop's ``rate_hz``; with a :class:`FeedForward` it adds the profile to the
    normalised commands (``cascade-ff``). :attr:`allocation` is the CasADi function from a
    normalised command to the plant's inputs and the motors' outputs
    (:func:`~recoilctl.design.autopilot.saturation.allocation_function`)."""

    def __init__(self, *, kind: str, model: PlantModel, op: OperatingPoint, rate_hz: float,
                 settings: CascadeSettings, values: dict[str, float], frame: Airframe,
                 w: np.ndarray, allocation: ca.Function, law: ca.Function,
                 parts: ca.Function, blocks: Sequence[RateMap],
                 discrete: dict[str, np.ndarray], divider: int,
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
        self.frame, self.wrench_matrix, self.allocation = frame, w, allocation
        self._allocate = Evaluator(allocation)
        self.setpoint = MappingProxyType(dict(setpoint))
        self.saturate, self.feedforward = saturate, feedforward
        self.divider = divider
        self._parts = Evaluator(parts)
        self._d = discrete
        self._n_filter = sum(len(b.names) for b in blocks)
        self._clamp = [(sum(len(bb.names) for bb in blocks[:i]) + b.integrator, b.limit, i)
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
        n = np.concatenate(([thrust[0] / self.wrench_matrix[0, 0]], torque))
        if self.feedforward is not None:
            n = n + self.feedforward.at(t)
        if self.settings.autopilot == "px4":
            self._px4_integrators(z, zf, v, n, z_next)
        else:
            self._ardupilot_integrators(zf, v, n, z_next)
        z_out = np.concatenate((z_next, rate_sp)) if self.divider > 1 else z_next
        return n, z_out

    def _px4_integrators(self, z: np.ndarray, zf: np.ndarray, v: np.ndarray, n: np.ndarray,
                         z_next: np.ndarray) -> None:
        """PX4's integrator update (:mod:`~recoilctl.design.autopilot.px4_rate_map`, the
        reference's Eq. (5)) in place of the linear one: the factor, the clamp and the freeze
        on the allocation's unallocated torque, commanded less flown."""
        if not self._clamp:
            return
        error = self._d["E"] @ zf + self._d["Ev"] @ v
        unallocated = self.unallocated(n)
        for i, lim, axis in self._clamp:
            e = error[axis]
            if unallocated[axis] > FLT_EPSILON:
                e = min(e, 0.0)
            elif unallocated[axis] < -FLT_EPSILON:
                e = max(e, 0.0)
            factor = max(0.0, 1.0 - (e / I_FACTOR_RATE) ** 2)
            z_next[i] = min(max(z[i] + factor * self._d["ki_dt"][axis] * e, -lim), lim)

    def _ardupilot_integrators(self, zf: np.ndarray, v: np.ndarray, n: np.ndarray,
                               z_next: np.ndarray) -> None:
        """ArduPilot's nonlinear terms in place of the linear ones
        (:mod:`~recoilctl.design.autopilot.ardupilot_rate_map`; ``AC_PID`` steps 2-3 of
        :mod:`~recoilctl.design.autopilot.ardupilot_pid`): the integrator held while the mixer
        saturates the axis (here: the allocation leaves part of this sample's command on the
        axis unallocated) unless it shrinks, and clamped to ``IMAX``; then ``PDMX`` on P + D.
        ``n`` (the torque columns) and ``z_next`` are corrected in place."""
        d = self._d
        error = d["E"] @ zf + d["Ev"] @ v
        unallocated = self.unallocated(n) if self._clamp else ()
        for i, lim, axis in self._clamp:
            e, held_i, linear = error[axis], zf[i], z_next[i]
            shrinking = (held_i >= FLT_EPSILON and e <= -FLT_EPSILON) or \
                (held_i <= -FLT_EPSILON and e >= FLT_EPSILON)
            new = held_i if abs(unallocated[axis]) > FLT_EPSILON and not shrinking else \
                min(max(linear, -lim), lim)
            n[1 + axis] += new - linear
            z_next[i] = new
        if not np.isfinite(d["pd_limit"]).any():
            return
        pd = d["PD"] @ zf + d["PDv"] @ v
        over = np.abs(pd) - d["pd_limit"]
        for axis in np.flatnonzero(over > 0.0):
            n[1 + axis] -= np.sign(pd[axis]) * over[axis]

    def unallocated(self, n: np.ndarray) -> np.ndarray:
        """The torque per axis [1] the allocation leaves unallocated of the normalised command
        ``n``, commanded less flown (the motors' outputs of :attr:`allocation` through the
        pseudo-inverse of its linear map): PX4's allocator status and ArduPilot's mixer limit
        flags, which the integrators stop on."""
        motors = np.asarray(self._allocate(n)[1], float).ravel()
        return n[1:] - self._d["flown"] @ motors

    def command(self, n: np.ndarray) -> np.ndarray:
        """The plant's inputs for normalised commands ``n`` through the autopilot's allocation
        and saturation handling (:attr:`allocation`)."""
        return self._allocate(n)[0]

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
        return GainTable(kind=self.kind, rate_hz=self.rate_hz, gains=rows,
                         operating_point=self.operating_point.as_dict(), extra=extra)


def _flown(allocation: ca.Function, frame: Airframe, thrust: float) -> np.ndarray:
    """The normalised torque the motors' outputs fly: the pseudo-inverse of the allocation's
    linear map from the normalised command to the outputs, at hover thrust ``thrust``, its
    torque rows (``n_axes x n_motors``)."""
    n = ca.SX.sym("n", 1 + len(frame.axes))
    jac = ca.Function("allocation_jacobian", [n], [ca.jacobian(allocation(n)[1], n)])
    m = np.asarray(jac(np.r_[thrust, np.zeros(len(frame.axes))]), float)
    return np.linalg.pinv(m)[1:]


def cascade(model: PlantModel, op: OperatingPoint, *, settings: CascadeSettings,
            rate_hz: float, setpoint: Mapping[str, float] | None = None,
            saturate: bool = False, kind: str = "cascade",
            feedforward: FeedForward | None = None,
            extra: Mapping[str, Any] | None = None) -> Cascade:
    """Build the cascade on ``model`` about ``op`` (module docstring).

    Parameters
    ----------
    model : PlantModel
        ``planar3dof``, ``planar6dof``, ``quad3d`` or ``multirotor`` (with or without motor lag).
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
        allocation = allocation_function(frame, "px4", px4_rotors=rotors)
        used = frame.px4_parameters() | {k: float(v) for k, v in settings.airframe.items()}
    else:
        cls = int(settings.airframe.get("FRAME_CLASS", frame.ardupilot_frame[0]))
        typ = int(settings.airframe.get("FRAME_TYPE", frame.ardupilot_frame[1]))
        w = wrench_matrix(frame, "ardupilot", ardupilot_frame=(cls, typ))
        allocation = allocation_function(frame, "ardupilot", ardupilot_frame=(cls, typ))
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
    imu_rate = settings.imu_rate(rate_hz)
    if settings.autopilot == "px4":
        rate_sp, rates = px4_rate_setpoint(model, x, ref, values, frame.axes)
        blocks, discrete = px4_rate_loop(values, frame.axes, imu_rate, float(rate_hz))
    else:
        rate_sp, rates = ardupilot_rate_setpoint(model, x, ref, values, frame.axes,
                                                 divider / float(rate_hz))
        blocks, discrete = ardupilot_rate_loop(values, frame.axes, imu_rate, float(rate_hz))
    zf = ca.SX.sym("zf", discrete["Phi"].shape[0])
    v = ca.SX.sym("v", 2 * len(frame.axes))
    zf_dot = ca.DM(discrete["F"]) @ zf + ca.DM(discrete["G"]) @ v
    tau = ca.DM(discrete["H"]) @ zf + ca.DM(discrete["J"]) @ v
    discrete["flown"] = _flown(allocation, frame, float(
        (frame.mixer @ np.asarray(op.u, float))[0]) / w[0, 0])
    extra = {**(extra or {}), "imu_rate_hz": imu_rate}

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
    u = allocation(ca.vertcat(thrust / w[0, 0], tau_x))[0]
    z_dot = ca.vertcat(zf_dot_x, ca.SX.zeros(z_all.numel() - zf.numel()))
    law = ca.Function(kind.replace("-", "_"), [x, z_all], [u, z_dot], ["x", "z"],
                      ["u", "z_dot"])
    return Cascade(kind=kind, model=model, op=op, rate_hz=float(rate_hz), settings=settings,
                   values=values, frame=frame, w=w, allocation=allocation, law=law,
                   parts=parts, blocks=blocks, discrete=discrete, divider=divider,
                   setpoint=ref, saturate=saturate, feedforward=feedforward,
                   airframe_used=used, extra=extra or {})


def feedforward_of(table: GainTable) -> FeedForward | None:
    """The feed-forward a cascade gain table records, if any."""
    ff = table.extra.get("feedforward")
    if not ff:
        return None
    return FeedForward(rate_hz=float(ff["rate_hz"]), lead=int(ff["lead_samples"]),
                       values=np.asarray(ff["values"], float),
                       shots=tuple(float(t) for t in ff["shots_s"]))

