"""A cascade's settings as each autopilot names them: the PX4 and ArduPilot parameters of every
axis's attitude P and rate PID, their filters, their defaults, units and meanings, and the
settings a cascade gain table records."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Mapping

import numpy as np

from recoilctl.design.controller import ControllerError
from recoilctl.design.gains import GainTable

AXIS_STATES = {"roll": ("phi", "p"), "pitch": ("theta", "q"), "yaw": ("psi", "r")}
PX4_AXIS = {"roll": ("MC_ROLL_P", "MC_ROLLRATE_", "MC_RR_INT_LIM"),
            "pitch": ("MC_PITCH_P", "MC_PITCHRATE_", "MC_PR_INT_LIM"),
            "yaw": ("MC_YAW_P", "MC_YAWRATE_", "MC_YR_INT_LIM")}
AP_AXIS = {"roll": "RLL", "pitch": "PIT", "yaw": "YAW"}
HEIGHT_GAINS = {"kp_z": "1/s^2", "kd_z": "1/s"}


def px4_names(axis: str) -> dict[str, str]:
    """PX4's parameter of each term of ``axis``: att_p, p, i, d, ff, k, imax, rate_max."""
    att, rate, lim = PX4_AXIS[axis]
    return {"att_p": att, "p": rate + "P", "i": rate + "I", "d": rate + "D", "ff": rate + "FF",
            "k": rate + "K", "imax": lim, "rate_max": rate + "MAX"}


def ap_names(axis: str) -> dict[str, str]:
    """ArduPilot's parameter of each term of ``axis``: att_p, p, i, d, ff, imax, fltt, flte,
    fltd, d_ff, pdmx, acc_max."""
    a = AP_AXIS[axis]
    return {"att_p": f"ATC_ANG_{a}_P", "p": f"ATC_RAT_{a}_P", "i": f"ATC_RAT_{a}_I",
            "d": f"ATC_RAT_{a}_D", "ff": f"ATC_RAT_{a}_FF", "imax": f"ATC_RAT_{a}_IMAX",
            "fltt": f"ATC_RAT_{a}_FLTT", "flte": f"ATC_RAT_{a}_FLTE",
            "fltd": f"ATC_RAT_{a}_FLTD", "d_ff": f"ATC_RAT_{a}_D_FF",
            "pdmx": f"ATC_RAT_{a}_PDMX", "acc_max": f"ATC_ACC_{a[0]}_MAX"}


PX4_DEFAULTS: dict[str, float] = {
    "MC_ROLL_P": 4.0, "MC_PITCH_P": 4.0, "MC_YAW_P": 2.8,
    **{px4_names(a)["p"]: v for a, v in (("roll", 0.15), ("pitch", 0.15), ("yaw", 0.2))},
    **{px4_names(a)["i"]: v for a, v in (("roll", 0.2), ("pitch", 0.2), ("yaw", 0.1))},
    **{px4_names(a)["d"]: v for a, v in (("roll", 0.003), ("pitch", 0.003), ("yaw", 0.0))},
    **{px4_names(a)[t]: v for a in PX4_AXIS for t, v in (("ff", 0.0), ("k", 1.0),
                                                         ("imax", 0.3))},
    **{px4_names(a)["rate_max"]: v for a, v in (("roll", 220.0), ("pitch", 220.0),
                                                 ("yaw", 200.0))},
    "MC_YAW_WEIGHT": 0.4,
    "IMU_GYRO_CUTOFF": 40.0, "IMU_DGYRO_CUTOFF": 20.0, "MC_YAW_TQ_CUTOFF": 2.0}
"""PX4's defaults (mc_att_control_params.yaml @ 29b5fbefb1a9: the attitude P, ``MC_*RATE_MAX``
[deg/s], ``MC_YAW_WEIGHT``; mc_rate_control_params.yaml @ 0227117ffe33,
imu_gyro_parameters.yaml @ 00623da7b49e)."""
IMU_RATE_HZ = 2000.0
"""The gyro's sample rate a PX4 cascade assumes unless told [Hz]: not a PX4 parameter (the
sensor's output data rate); the rate loop's rate times the whole number nearest this."""
AP_DEFAULTS: dict[str, float] = {
    **{ap_names(a)["att_p"]: 4.5 for a in AP_AXIS},
    **{ap_names(a)[t]: v for a in ("roll", "pitch") for t, v in (
        ("p", 0.135), ("i", 0.135), ("d", 0.0036), ("ff", 0.0), ("imax", 0.5), ("fltt", 20.0),
        ("flte", 0.0), ("fltd", 20.0))},
    **{ap_names("yaw")[t]: v for t, v in (
        ("p", 0.18), ("i", 0.018), ("d", 0.0), ("ff", 0.0), ("imax", 0.5), ("fltt", 20.0),
        ("flte", 2.5), ("fltd", 20.0))},
    **{ap_names(a)[t]: 0.0 for a in AP_AXIS for t in ("d_ff", "pdmx")},
    **{ap_names(a)["acc_max"]: v for a, v in (("roll", 1100.0), ("pitch", 1100.0),
                                              ("yaw", 270.0))},
    "INS_GYRO_FILTER": 20.0}
"""ArduPilot Copter's defaults (AC_AttitudeControl_Multi.h @ 0074fbc97028: rate PIDs and their
filters; AC_ATTITUDE_CONTROL_ANGLE_P 4.5; AP_InertialSensor INS_GYRO_FILTER 20 Hz; AC_PID's
``D_FF`` and ``PDMX`` 0, off; Copter 4.7's ``ATC_ACC_R/P/Y_MAX`` [deg/s^2],
:mod:`~recoilctl.design.autopilot.ardupilot_attitude`)."""
DEFAULTS = {"px4": PX4_DEFAULTS, "ardupilot": AP_DEFAULTS}


def parameter_names(autopilot: str, axes: tuple[str, ...]) -> tuple[str, ...]:
    """The autopilot parameters a cascade on ``axes`` sets, in file order."""
    if autopilot == "px4":
        names = [n for a in axes for n in px4_names(a).values()]
        names += ["IMU_GYRO_CUTOFF", "IMU_DGYRO_CUTOFF"] + (["MC_YAW_TQ_CUTOFF",
                                                            "MC_YAW_WEIGHT"]
                                                           if "yaw" in axes else [])
        return tuple(names)
    if autopilot == "ardupilot":
        return tuple([n for a in axes for n in ap_names(a).values()] + ["INS_GYRO_FILTER"])
    raise ControllerError(f"autopilot must be px4 or ardupilot (got {autopilot!r})")


UNITS = {"att_p": "1/s", "p": "1/(rad/s)", "i": "1/rad", "d": "1/(rad/s^2)", "ff": "1/(rad/s)",
         "k": "1", "imax": "1", "fltt": "Hz", "flte": "Hz", "fltd": "Hz", "rate_max": "deg/s",
         "d_ff": "1/(rad/s^2)", "pdmx": "1", "acc_max": "deg/s^2"}
WHAT = {"att_p": "{a} angle error -> rate set-point",
        "p": "{a} rate error -> normalised torque", "i": "integral of the {a} rate error",
        "d": "{a} angular acceleration (PX4) / rate-error derivative (ArduPilot)",
        "ff": "{a} rate set-point -> normalised torque", "k": "{a} rate P, I, D together",
        "imax": "{a} integrator limit [normalised torque]",
        "fltt": "{a} rate target low-pass", "flte": "{a} rate error low-pass",
        "fltd": "{a} derivative low-pass", "rate_max": "{a} rate set-point limit",
        "d_ff": "{a} rate target derivative -> normalised torque",
        "pdmx": "{a} limit on P + D [normalised torque] (0: none)",
        "acc_max": "{a} acceleration limit of the square-root angle controller (0: linear)"}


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
    if name == "MC_YAW_WEIGHT":
        return "1", "yaw's share of the attitude error (tilt first)"
    return "Hz", {"IMU_GYRO_CUTOFF": "gyro low-pass (2nd order, at the IMU rate)",
                  "IMU_DGYRO_CUTOFF": "D-term low-pass (1st order, on the filtered rate's "
                                      "derivative)",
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
    imu_rate_hz : float or None
        PX4: the gyro's sample rate, a whole multiple of the rate loop's [Hz] (default: the
        rate loop's times the whole number nearest :data:`IMU_RATE_HZ`).
    """

    autopilot: str = "px4"
    values: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    kp_z: float = 0.0
    kd_z: float = 0.0
    attitude_rate_hz: float | None = None
    airframe: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))
    imu_rate_hz: float | None = None

    def imu_rate(self, rate_hz: float) -> float:
        """The gyro's sample rate [Hz] under a rate loop at ``rate_hz`` [Hz].

        Raises
        ------
        ControllerError
            For an ``imu_rate_hz`` that is not a whole multiple of ``rate_hz``.
        """
        if self.imu_rate_hz is None:
            return rate_hz * max(1, round(IMU_RATE_HZ / rate_hz))
        m = round(self.imu_rate_hz / rate_hz)
        if m < 1 or abs(m * rate_hz - self.imu_rate_hz) > 1e-9 * self.imu_rate_hz:
            raise ControllerError(f"imu_rate_hz: must be a whole multiple of rate_hz (got "
                                  f"{self.imu_rate_hz:g} Hz and {rate_hz:g} Hz)")
        return float(self.imu_rate_hz)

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
        if out.get("MC_YAW_WEIGHT", 0.0) > 1.0:
            raise ControllerError(f"MC_YAW_WEIGHT must be at most 1 (got {out['MC_YAW_WEIGHT']!r})")
        return out


def settings_of(table: GainTable) -> CascadeSettings:
    """The settings a cascade gain table records (its gains, height loop, rates, airframe)."""
    extra = table.extra
    values = {g.name: g.value for g in table.gains if g.name not in HEIGHT_GAINS}
    gains = table.values()
    att, imu = extra.get("attitude_rate_hz"), extra.get("imu_rate_hz")
    return CascadeSettings(autopilot=str(extra.get("autopilot", "px4")), values=values,
                           kp_z=float(gains.get("kp_z", 0.0)), kd_z=float(gains.get("kd_z", 0.0)),
                           attitude_rate_hz=None if att is None or att == table.rate_hz
                           else float(att), airframe=dict(extra.get("airframe", {})),
                           imu_rate_hz=None if imu is None else float(imu))
