"""The autopilots' documented parameter ranges, and the check every exported value passes.

The ranges are the parameter metadata of the versions read (PX4-Autopilot
``mc_att_control_params.yaml`` @ 29b5fbefb1a9, ``mc_rate_control_params.yaml`` @ 0227117ffe33,
``imu_gyro_parameters.yaml`` @ 00623da7b49e, ``control_allocator/module.yaml`` (``CA_ROTORn_CT``
0..100, positions -100..100 m, ``KM`` -1..1); ArduPilot ``AC_AttitudeControl_Multi.cpp``
@ 0074fbc97028 (``ATC_RAT_*``), ``AC_AttitudeControl.cpp`` (``ATC_ANG_*_P`` 3..12),
``AP_InertialSensor`` (``INS_GYRO_FILTER`` 0..256 Hz), ``FRAME_CLASS``/``FRAME_TYPE`` as
integers). A bound the metadata leaves open is ``None``.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from typing import Mapping

from recoilctl.design.gains import ExportError

REAL32, INT32 = 9, 6
"""``MAV_PARAM_TYPE`` codes QGroundControl writes."""


class ParameterRangeError(ExportError):
    """A parameter is outside its documented range (the message names it)."""


def _px4_ranges() -> dict[str, tuple[float | None, float | None, int]]:
    out: dict[str, tuple[float | None, float | None, int]] = {
        "MC_ROLL_P": (0.0, 12.0, REAL32), "MC_PITCH_P": (0.0, 12.0, REAL32),
        "MC_YAW_P": (0.0, 5.0, REAL32),
        "MC_ROLLRATE_P": (0.01, 0.5, REAL32), "MC_PITCHRATE_P": (0.01, 0.6, REAL32),
        "MC_YAWRATE_P": (0.0, 0.6, REAL32),
        "MC_ROLLRATE_D": (0.0, 0.01, REAL32), "MC_PITCHRATE_D": (0.0, None, REAL32),
        "MC_YAWRATE_D": (0.0, None, REAL32),
        "IMU_GYRO_CUTOFF": (0.0, 1000.0, REAL32), "IMU_DGYRO_CUTOFF": (0.0, 1000.0, REAL32),
        "MC_YAW_TQ_CUTOFF": (0.0, 10.0, REAL32), "CA_ROTOR_COUNT": (0, 12, INT32)}
    for axis in ("ROLL", "PITCH", "YAW"):
        out[f"MC_{axis}RATE_I"] = (0.0, None, REAL32)
        out[f"MC_{axis}RATE_FF"] = (0.0, None, REAL32)
        out[f"MC_{axis}RATE_K"] = (0.01, 5.0, REAL32)
    for lim in ("MC_RR_INT_LIM", "MC_PR_INT_LIM", "MC_YR_INT_LIM"):
        out[lim] = (0.0, None, REAL32)
    return out


def _ap_ranges() -> dict[str, tuple[float | None, float | None, int]]:
    out: dict[str, tuple[float | None, float | None, int]] = {
        "INS_GYRO_FILTER": (0.0, 256.0, REAL32), "FRAME_CLASS": (0, 17, INT32),
        "FRAME_TYPE": (0, 19, INT32)}
    for a in ("RLL", "PIT", "YAW"):
        out[f"ATC_ANG_{a}_P"] = (3.0, 12.0, REAL32)
        yaw = a == "YAW"
        out |= {f"ATC_RAT_{a}_P": ((0.10, 2.50) if yaw else (0.01, 0.50)) + (REAL32,),
                f"ATC_RAT_{a}_I": ((0.010, 1.0) if yaw else (0.01, 2.0)) + (REAL32,),
                f"ATC_RAT_{a}_D": ((0.0, 0.02) if yaw else (0.0, 0.05)) + (REAL32,),
                f"ATC_RAT_{a}_FF": (0.0, 0.5, REAL32), f"ATC_RAT_{a}_IMAX": (0.0, 1.0, REAL32),
                f"ATC_RAT_{a}_FLTT": ((1.0, 50.0) if yaw else (5.0, 100.0)) + (REAL32,),
                f"ATC_RAT_{a}_FLTE": ((0.0, 20.0) if yaw else (0.0, 100.0)) + (REAL32,),
                f"ATC_RAT_{a}_FLTD": ((5.0, 50.0) if yaw else (5.0, 100.0)) + (REAL32,)}
    return out


PX4_RANGES = _px4_ranges()
AP_RANGES = _ap_ranges()
RANGES = PX4_RANGES | AP_RANGES
"""Every parameter's documented ``(min, max, MAV_PARAM_TYPE)``; ``CA_ROTORn_*`` by pattern."""
ROTOR = re.compile(r"CA_ROTOR(\d+)_(PX|PY|PZ|KM|CT)")
ROTOR_RANGES = {"PX": (-100.0, 100.0), "PY": (-100.0, 100.0), "PZ": (-100.0, 100.0),
                "KM": (-1.0, 1.0), "CT": (0.0, 100.0)}
NAME = re.compile(r"[A-Z][A-Z0-9_]{0,15}")
"""A MAVLink parameter name: at most 16 characters."""


def parameter_range(name: str, autopilot: str) -> tuple[float | None, float | None, int]:
    """The documented ``(min, max, type)`` of ``name`` for ``autopilot``.

    Raises
    ------
    ExportError
        For a parameter the project does not know for that autopilot.
    """
    table = PX4_RANGES if autopilot == "px4" else AP_RANGES
    if name in table:
        return table[name]
    rotor = ROTOR.fullmatch(name)
    if autopilot == "px4" and rotor and int(rotor.group(1)) < 12:
        return ROTOR_RANGES[rotor.group(2)] + (REAL32,)
    raise ExportError(f"{name}: not a {autopilot} parameter the cascade sets")


def check_ranges(values: Mapping[str, float], autopilot: str) -> None:
    """Raise :class:`ParameterRangeError` naming the first parameter outside its range, or
    not a finite number, or a non-integer where the type is INT32."""
    for name, value in values.items():
        lo, hi, kind = parameter_range(name, autopilot)
        if not isinstance(value, (int, float)) or isinstance(value, bool) \
                or not math.isfinite(value):
            raise ParameterRangeError(f"{name}: must be a finite number (got {value!r})")
        if kind == INT32 and value != int(value):
            raise ParameterRangeError(f"{name}: must be an integer (got {value!r})")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            span = f"{'-inf' if lo is None else f'{lo:g}'} .. {'inf' if hi is None else f'{hi:g}'}"
            raise ParameterRangeError(f"{name} = {value:.6g} is outside the documented {autopilot} "
                                      f"range {span}")


def format_number(value: float, kind: int) -> str:
    """A parameter's value as a file writes it: an integer for ``INT32``, else the shortest
    decimal that reads back as the same double."""
    return str(int(value)) if kind == INT32 else repr(float(value))


def parse_number(text: str, where: str) -> float:
    """A parameter file's value field as a finite number.

    Raises
    ------
    ExportError
        Naming ``where`` (file and line), for text that is not a finite number.
    """
    try:
        value = float(text)
    except ValueError:
        raise ExportError(f"{where}: value {text!r} is not a number") from None
    if not math.isfinite(value):
        raise ExportError(f"{where}: value {text!r} is not finite")
    return value


@dataclass(frozen=True)
class ParameterFile:
    """What a parameter file holds: the values by name, and for QGC its ids and types."""

    autopilot: str
    values: dict[str, float]
    types: dict[str, int]


