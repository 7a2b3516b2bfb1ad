"""The autopilots' parameter ranges: the ground station's documented display ranges, which a
value may leave (it is kept, with one warning line), and the few limits the firmware itself
enforces, which a value may not (it is refused, naming the parameter and the limit).

**Display ranges** are the parameter metadata of the versions read (PX4-Autopilot
``mc_att_control_params.yaml`` @ 29b5fbefb1a9, ``mc_rate_control_params.yaml`` @ 0227117ffe33,
``imu_gyro_parameters.yaml`` @ 00623da7b49e (``IMU_GYRO_RATEMAX`` 100..2000 Hz, the rate
loop's rate), ``control_allocator/module.yaml`` @ 00f285ea45e2
(``CA_ROTORn_CT`` 0..100, positions and axis components -100..100, ``KM`` -1..1),
``multicopter_position_control_params.yaml`` @ 3f37953fe9de (``MPC_THR_HOVER`` 0.1..0.8),
``mixer_module/motor_params.yaml`` @ 4f0eb72b32a9 (``THR_MDL_FAC`` 0..1); ArduPilot
``AC_AttitudeControl_Multi.cpp`` @ 0074fbc97028 (``ATC_RAT_*``), ``AC_AttitudeControl.cpp``
(``ATC_ANG_*_P`` 3..12; ``ATC_ACC_R/P/Y_MAX`` 0..1800, 0..1800, 0..720 deg/s^2, 4.6's
``ATC_ACCEL_*_MAX`` ranges in cdeg/s^2 over 100; ``AC_PID.cpp``'s ``PDMX`` and ``D_FF`` without
an upper bound), ``AP_InertialSensor`` (``INS_GYRO_FILTER`` 0..256 Hz),
``AP_MotorsMulticopter.cpp`` @ 024ede5ec79b (``MOT_THST_HOVER`` 0.2..0.8),
``AP_Motors_Thrust_Linearization.cpp`` @ 090d76a47a7f (``MOT_THST_EXPO`` -1..1),
``FRAME_CLASS``/``FRAME_TYPE`` as integers). A bound the metadata leaves open is ``None``.
Neither firmware stores them: a PX4 parameter is a name, a type and a default
(``src/lib/parameters/param.h`` @ 14c5661538bd, ``struct param_info_s``), an ArduPilot one a
name, an index, an offset and a default (``AP_GROUPINFO``; ``@Range`` is a comment for the
ground station), and QGroundControl's *Load from file* sets each raw value without checking it
(``ParameterManager::readParametersFromStream``). ArduPilot's AutoTune writes gains beyond them
and the vehicle flies them.

**Firmware limits** (:data:`FIRMWARE_LIMITS`) are where the firmware itself clamps or ignores
a value, so that a file outside them does not say what the vehicle flies:

- PX4 ``CA_ROTOR_COUNT`` 0..12: ``ActuatorEffectivenessRotors::updateParams`` takes
  ``min(NUM_ROTORS_MAX, count)`` with ``NUM_ROTORS_MAX`` 12
  (``src/modules/control_allocator/ActuatorEffectiveness/ActuatorEffectivenessRotors.cpp``
  @ 03815cac1b8f);
- PX4 ``MPC_THR_HOVER`` 0.1..0.9: ``PositionControl::setHoverThrust`` constrains it to
  ``HOVER_THRUST_MIN .. HOVER_THRUST_MAX`` (``src/modules/mc_pos_control/PositionControl/
  PositionControl.hpp`` @ 014866564299);
- PX4 ``THR_MDL_FAC`` 0..1: ``FunctionMotors::updateValues`` applies the thrust model only for
  ``0 < factor <= 1`` (``src/lib/mixer_module/functions/FunctionMotors.hpp`` @ 2a26f9a61f2d);
- ArduPilot ``MOT_THST_EXPO`` -1..1: ``constrain_float(curve_expo, -1.0, 1.0)`` wherever the
  thrust curve is applied (``libraries/AP_Motors/AP_Motors_Thrust_Linearization.cpp``
  @ 090d76a47a7f);
- ArduPilot ``SCHED_LOOP_RATE`` 50..2000 Hz: the scheduler's constructor clamps it ("only
  allow 50 to 2000 Hz", ``libraries/AP_Scheduler/AP_Scheduler.cpp``, read by search id without
  a commit; its display values 50..400 Hz, "values over 400 are considered highly
  experimental").

Every other parameter the project reads is stored as written, and in the sources read the
attitude and rate controllers take their gains and filter frequencies as stored. An ArduPilot
``FRAME_CLASS`` or ``FRAME_TYPE`` the motor library does not know leaves the motors
uninitialised and the vehicle refuses to arm: that is said when the layout is read
(:mod:`recoilctl.design.autopilot.vehicle_files`). Every value must also be a finite number,
and an integer where its type is INT32.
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
    """A parameter is outside what the firmware accepts (the message names it)."""


def _px4_ranges() -> dict[str, tuple[float | None, float | None, int]]:
    out: dict[str, tuple[float | None, float | None, int]] = {
        "MC_ROLL_P": (0.0, 12.0, REAL32), "MC_PITCH_P": (0.0, 12.0, REAL32),
        "MC_YAW_P": (0.0, 5.0, REAL32),
        "MC_ROLLRATE_P": (0.01, 0.5, REAL32), "MC_PITCHRATE_P": (0.01, 0.6, REAL32),
        "MC_YAWRATE_P": (0.0, 0.6, REAL32),
        "MC_ROLLRATE_D": (0.0, 0.01, REAL32), "MC_PITCHRATE_D": (0.0, None, REAL32),
        "MC_YAWRATE_D": (0.0, None, REAL32),
        "IMU_GYRO_CUTOFF": (0.0, 1000.0, REAL32), "IMU_DGYRO_CUTOFF": (0.0, 1000.0, REAL32),
        "MC_YAW_TQ_CUTOFF": (0.0, 10.0, REAL32), "MC_YAW_WEIGHT": (0.0, 1.0, REAL32),
        "MC_ROLLRATE_MAX": (0.0, 1800.0, REAL32), "MC_PITCHRATE_MAX": (0.0, 1800.0, REAL32),
        "MC_YAWRATE_MAX": (0.0, 1800.0, REAL32), "CA_ROTOR_COUNT": (0, 12, INT32),
        "MPC_THR_HOVER": (0.1, 0.8, REAL32), "THR_MDL_FAC": (0.0, 1.0, REAL32),
        "IMU_GYRO_RATEMAX": (100, 2000, INT32)}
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
        "FRAME_TYPE": (0, 19, INT32), "MOT_THST_HOVER": (0.2, 0.8, REAL32),
        "MOT_THST_EXPO": (-1.0, 1.0, REAL32), "SCHED_LOOP_RATE": (50, 400, INT32)}
    for a in ("RLL", "PIT", "YAW"):
        out[f"ATC_ANG_{a}_P"] = (3.0, 12.0, REAL32)
        yaw = a == "YAW"
        out |= {f"ATC_RAT_{a}_P": ((0.10, 2.50) if yaw else (0.01, 0.50)) + (REAL32,),
                f"ATC_RAT_{a}_I": ((0.010, 1.0) if yaw else (0.01, 2.0)) + (REAL32,),
                f"ATC_RAT_{a}_D": ((0.0, 0.02) if yaw else (0.0, 0.05)) + (REAL32,),
                f"ATC_RAT_{a}_FF": (0.0, 0.5, REAL32), f"ATC_RAT_{a}_IMAX": (0.0, 1.0, REAL32),
                f"ATC_RAT_{a}_FLTT": ((1.0, 50.0) if yaw else (5.0, 100.0)) + (REAL32,),
                f"ATC_RAT_{a}_FLTE": ((0.0, 20.0) if yaw else (0.0, 100.0)) + (REAL32,),
                f"ATC_RAT_{a}_FLTD": ((5.0, 50.0) if yaw else (5.0, 100.0)) + (REAL32,),
                f"ATC_RAT_{a}_D_FF": (0.0, None, REAL32), f"ATC_RAT_{a}_PDMX": (0.0, None, REAL32),
                f"ATC_ACC_{a[0]}_MAX": (0.0, 720.0 if yaw else 1800.0, REAL32)}
    return out


PX4_RANGES = _px4_ranges()
AP_RANGES = _ap_ranges()
RANGES = PX4_RANGES | AP_RANGES
"""Every parameter's documented ``(min, max, MAV_PARAM_TYPE)``; ``CA_ROTORn_*`` by pattern."""
ROTOR = re.compile(r"CA_ROTOR(\d+)_(PX|PY|PZ|AX|AY|AZ|KM|CT)")
ROTOR_RANGES = {"PX": (-100.0, 100.0), "PY": (-100.0, 100.0), "PZ": (-100.0, 100.0),
                "AX": (-100.0, 100.0), "AY": (-100.0, 100.0), "AZ": (-100.0, 100.0),
                "KM": (-1.0, 1.0), "CT": (0.0, 100.0)}
NAME = re.compile(r"[A-Z][A-Z0-9_]{0,15}")
"""A MAVLink parameter name: at most 16 characters."""
FIRMWARE_LIMITS: dict[str, dict[str, tuple[float, float, str]]] = {
    "px4": {"CA_ROTOR_COUNT": (0, 12, "ActuatorEffectivenessRotors.cpp uses at most 12"),
            "MPC_THR_HOVER": (0.1, 0.9, "PositionControl::setHoverThrust constrains it"),
            "THR_MDL_FAC": (0.0, 1.0, "FunctionMotors applies it only within")},
    "ardupilot": {"MOT_THST_EXPO": (-1.0, 1.0, "AP_Motors constrains it"),
                  "SCHED_LOOP_RATE": (50, 2000, "AP_Scheduler constrains it")}}
"""Per autopilot, the parameters the firmware bounds: ``(min, max, what it does)`` (module
docstring for the sources)."""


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


def _known(name: str, autopilot: str) -> tuple[float | None, float | None, int] | None:
    try:
        return parameter_range(name, autopilot)
    except ExportError:
        return None


def _span(lo: float | None, hi: float | None) -> str:
    return f"{'-inf' if lo is None else f'{lo:g}'} .. {'inf' if hi is None else f'{hi:g}'}"


def check_firmware_limits(values: Mapping[str, float], autopilot: str) -> None:
    """Raise :class:`ParameterRangeError` naming the first value the firmware would not fly
    as written: not a finite number, not an integer where the parameter is INT32, or outside a
    limit of :data:`FIRMWARE_LIMITS`. Parameters the project does not know pass."""
    limits = FIRMWARE_LIMITS[autopilot]
    for name, value in values.items():
        if not isinstance(value, (int, float)) or isinstance(value, bool) \
                or not math.isfinite(value):
            raise ParameterRangeError(f"{name}: must be a finite number (got {value!r})")
        known = _known(name, autopilot)
        if known is not None and known[2] == INT32 and value != int(value):
            raise ParameterRangeError(f"{name}: must be an integer (got {value!r})")
        if name in limits:
            lo, hi, how = limits[name]
            if not lo <= value <= hi:
                raise ParameterRangeError(f"{name} = {value:.6g} is outside {_span(lo, hi)}: "
                                          f"{how} (the {autopilot} firmware's limit)")


def range_warnings(values: Mapping[str, float], autopilot: str) -> tuple[str, ...]:
    """One line per known parameter outside its documented display range, naming the
    parameter, the value and the range (the value is kept: module docstring)."""
    out = []
    for name, value in values.items():
        known = _known(name, autopilot)
        if known is None:
            continue
        lo, hi, _ = known
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            out.append(f"{name} = {value:.6g} is outside the documented {autopilot} display "
                       f"range {_span(lo, hi)} (kept: the firmware does not enforce it)")
    return tuple(out)


def check_ranges(values: Mapping[str, float], autopilot: str) -> None:
    """Raise :class:`ParameterRangeError` naming the first parameter outside the firmware's
    limits (:func:`check_firmware_limits`) or outside its documented display range, or not a
    parameter the project knows: the strict check that a file holds only documented values."""
    check_firmware_limits(values, autopilot)
    for name, value in values.items():
        lo, hi, _ = parameter_range(name, autopilot)
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise ParameterRangeError(f"{name} = {value:.6g} is outside the documented "
                                      f"{autopilot} range {_span(lo, hi)}")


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
    """What a parameter file holds: the autopilot's values by name, for QGC their types, and
    the lines of other components (``NAME (component N)``) that were not read as the
    autopilot's."""

    autopilot: str
    values: dict[str, float]
    types: dict[str, int]
    other_components: tuple[str, ...] = ()
