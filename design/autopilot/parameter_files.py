"""Gains a flight controller can load: any design as PX4 and ArduPilot parameter files (and a
cascade-ff design's feed-forward profile as CSV and a C array), and a parameter file read back
into a ``cascade`` design.

A ``cascade``/``cascade-ff`` design of an autopilot exports its own parameters unchanged; every
other design with an attitude block (pid, pd, lqr, place, and a cascade of the other autopilot)
is mapped into the autopilot's cascade first (:mod:`recoilctl.design.autopilot.mapping`), and
what the mapping could not match is recorded. The files hold only what the design sets: the
attitude and rate-loop parameters, their filters, the rate loop's rate (:data:`LOOP_RATE`)
and the airframe the normalisation assumes (PX4 ``CA_ROTOR*``, ArduPilot
``FRAME_CLASS``/``FRAME_TYPE``). Every value is checked
against the autopilot's ranges (:mod:`recoilctl.design.autopilot.ranges`): one outside a
limit the firmware enforces is refused, one outside the ground station's documented display
range is written (or read) as it is, with one warning line naming it, the value and the range.

Run-folder layout (part of :mod:`recoilctl.job.run_folder`'s contract, written by
:mod:`recoilctl.job.autopilot_verbs`): ``autopilot/<design>.px4.params``,
``autopilot/<design>.ardupilot.param``, for a profile
``autopilot/<design>.<autopilot>.ff.csv`` and ``.ff.h``, and ``autopilot/index.json`` saying
per design and autopilot what was written, the mapping's residual and the range warnings, or
why nothing was (a firmware limit, a design without an attitude block).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from recoilctl.base.io import read_text
from recoilctl.base.version import __version__
from recoilctl.design.autopilot.allocation import AUTOPILOTS, airframe, wrench_matrix
from recoilctl.design.autopilot.ardupilot_attitude import ACCEL_NAMES
from recoilctl.design.autopilot.ardupilot_params import from_ardupilot, to_ardupilot
from recoilctl.design.autopilot.cascade import cascade, feedforward_of
from recoilctl.design.autopilot.cascade_settings import (CascadeSettings, parameter_names,
                                                         settings_of)
from recoilctl.design.autopilot.cascade_kind import DEFAULT_HEIGHT, mapped
from recoilctl.design.autopilot.feedforward import (in_autopilot_units, profile_c_array,
                                                    profile_csv)
from recoilctl.design.autopilot.px4_params import from_qgc, to_qgc
from recoilctl.design.autopilot.ranges import (ParameterFile, check_firmware_limits,
                                               range_warnings)
from recoilctl.design.controller import ControllerError
from recoilctl.design.gains import ExportError, GainTable
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint

SUFFIX = {"px4": ".px4.params", "ardupilot": ".ardupilot.param"}


@dataclass(frozen=True)
class AutopilotExport:
    """One design as one autopilot's files.

    Parameters
    ----------
    autopilot : str
        ``"px4"`` or ``"ardupilot"``.
    values : dict
        The parameters written, in file order.
    files : dict
        File name (``<design>.px4.params``, ...) to its text.
    exact : bool
        Whether the cascade is the design itself (no mapping residual).
    residual : dict
        What the mapping could not match (empty when exact).
    warnings : tuple of str
        One line per value outside its documented display range (written as designed).
    """

    autopilot: str
    values: dict[str, float]
    files: dict[str, str]
    exact: bool
    residual: dict[str, Any] = field(default_factory=dict)
    warnings: tuple[str, ...] = ()


def cascade_settings(table: GainTable, model: PlantModel, op: OperatingPoint, autopilot: str
                     ) -> tuple[CascadeSettings, dict[str, Any]]:
    """The cascade of ``autopilot`` a design's table becomes, and the mapping residual: the
    design's own where it is a cascade of ``autopilot``, else the mapping into it, or where
    that is not stable the gains designed on the cascade's structure
    (:func:`recoilctl.design.autopilot.cascade_kind.mapped`)."""
    own = table.kind in ("cascade", "cascade-ff") and \
        table.extra.get("autopilot") == autopilot
    if own:
        residual = (table.extra.get("mapping") or {}).get("residual") or {}
        return settings_of(table), residual
    settings, extra = mapped(table, model, op, source=table.kind, rate_hz=table.rate_hz,
                             autopilot=autopilot)
    return settings, extra["mapping"]["residual"]


LOOP_RATE = {"px4": "IMU_GYRO_RATEMAX", "ardupilot": "SCHED_LOOP_RATE"}
"""The parameter that sets each autopilot's rate-loop rate [Hz]: PX4's gyro publication rate,
on which the rate controller runs (``imu_gyro_parameters.yaml`` @ 00623da7b49e, default 400);
ArduPilot's main loop (``AP_Scheduler``, Copter's default 400)."""


def file_values(settings: CascadeSettings, model: PlantModel, rate_hz: float
                ) -> dict[str, float]:
    """Every parameter a cascade at ``rate_hz`` [Hz] sets, its loop rate (:data:`LOOP_RATE`)
    and airframe included, in file order."""
    frame = airframe(model)
    values = settings.full(frame.axes) | {LOOP_RATE[settings.autopilot]: round(rate_hz)}
    if settings.autopilot == "px4":
        return values | frame.px4_parameters() | dict(settings.airframe)
    return values | {"FRAME_CLASS": frame.ardupilot_frame[0],
                     "FRAME_TYPE": frame.ardupilot_frame[1]} | dict(settings.airframe)


def export_design(name: str, table: GainTable, model: PlantModel, op: OperatingPoint,
                  autopilot: str) -> AutopilotExport:
    """``table`` as ``autopilot``'s parameter file (and profile files for a cascade-ff).

    Raises
    ------
    ExportError
        A :class:`~recoilctl.design.autopilot.ranges.ParameterRangeError` naming a parameter
        outside a limit the firmware enforces, or a design with no attitude block.
    """
    try:
        settings, residual = cascade_settings(table, model, op, autopilot)
    except ControllerError as err:
        raise ExportError(str(err)) from None
    values = file_values(settings, model, table.rate_hz)
    check_firmware_limits(values, autopilot)
    warnings = range_warnings(values, autopilot)
    header = "\n".join([f"{name}: {table.kind} design as the {autopilot} cascade, plant "
                        f"{model.name}, rate loop {table.rate_hz:g} Hz",
                        f"written by recoilctl {__version__}"]
                       + (["mapped with a residual: see autopilot/index.json or recoilctl "
                           "export --json"] if residual else [])
                       + [f"warning: {w}" for w in warnings])
    text = to_qgc(values, header=header) if autopilot == "px4" else \
        to_ardupilot(values, header=header)
    files = {f"{name}{SUFFIX[autopilot]}": text}
    ff = feedforward_of(table)
    if ff is not None:
        base = cascade(model, op, settings=settings_of(table), rate_hz=table.rate_hz)
        target = wrench_matrix(base.frame, autopilot)
        values_ff = in_autopilot_units(ff, base, target)
        kw = dict(rate_hz=ff.rate_hz, lead=ff.lead, axes=base.frame.axes, autopilot=autopilot)
        files[f"{name}.{autopilot}.ff.csv"] = profile_csv(values_ff, **kw)
        files[f"{name}.{autopilot}.ff.h"] = profile_c_array(values_ff, name=f"{name}_{autopilot}",
                                                            **kw)
    return AutopilotExport(autopilot, values, files, not residual, residual, warnings)


def run_folder_files(designs: dict[str, GainTable], model: PlantModel, op: OperatingPoint
                     ) -> tuple[dict[str, str], dict[str, Any]]:
    """Every design's files for both autopilots, and the index (module docstring)."""
    files: dict[str, str] = {}
    index: dict[str, Any] = {}
    for name, table in designs.items():
        entry = {}
        for autopilot in AUTOPILOTS:
            try:
                out = export_design(name, table, model, op, autopilot)
            except ExportError as err:
                entry[autopilot] = {"error": str(err)}
                continue
            files.update(out.files)
            entry[autopilot] = {"files": list(out.files), "exact": out.exact,
                                "residual": out.residual, "warnings": list(out.warnings)}
        index[name] = entry
    files["index.json"] = json.dumps(index, indent=1, allow_nan=False, default=float)
    return files, index


def read_parameters(path: str | Path, autopilot: str) -> ParameterFile:
    """A parameter file of ``autopilot`` read strictly (PX4: QGroundControl's ``.params``;
    ArduPilot: ``.param``, :mod:`~recoilctl.design.autopilot.ardupilot_params`).

    Raises
    ------
    ExportError
        For a file that cannot be read or is malformed (naming the line).
    """
    try:
        text = read_text(path)
    except (OSError, UnicodeDecodeError) as err:
        raise ExportError(f"{path}: cannot read the parameter file ({err})") from None
    return from_qgc(text, source=str(path)) if autopilot == "px4" else \
        from_ardupilot(text, source=str(path))


def loop_rate_check(values: dict[str, float], autopilot: str, rate_hz: float
                    ) -> dict[str, Any] | None:
    """A vehicle file's rate-loop rate (:data:`LOOP_RATE`) against the cascade's ``rate_hz``
    [Hz]: ``parameter``, ``file_value``, ``design_value`` [Hz], ``agrees`` and a ``line``
    saying so; ``None`` for a file without it."""
    name = LOOP_RATE[autopilot]
    if name not in values:
        return None
    value = float(values[name])
    agrees = abs(value - rate_hz) < 1e-9 * rate_hz
    line = (f"{name} = {value:g} Hz, the cascade's rate loop" if agrees else
            f"{name} = {value:g} Hz in the file, but the cascade runs its rate loop at "
            f"{rate_hz:g} Hz (the study's controller.rate_hz): the vehicle's filters and "
            "integrators step at another rate")
    return {"parameter": name, "file_value": value, "design_value": rate_hz,
            "agrees": agrees, "line": line}


def current_release(values: dict[str, float], own: set[str]
                    ) -> tuple[dict[str, float], set[str]]:
    """An ArduPilot file's values under Copter 4.7's names: a 4.6 file's acceleration limits
    ``ATC_ACCEL_R/P/Y_MAX`` [cdeg/s^2] as ``ATC_ACC_R/P/Y_MAX`` [deg/s^2], the conversion
    4.7 makes (:data:`~recoilctl.design.autopilot.ardupilot_attitude.ACCEL_NAMES`), where the
    file has not the new name already; and the old names so read."""
    (new, _, _), (old, to_deg, _) = ACCEL_NAMES["4.7"], ACCEL_NAMES["4.6"]
    out, renamed = dict(values), set()
    for axis in "RPY":
        if old.format(axis) in values and new.format(axis) in own \
                and new.format(axis) not in values:
            out[new.format(axis)] = values[old.format(axis)] * to_deg
            renamed.add(old.format(axis))
    return out, renamed


def import_parameters(parsed: ParameterFile, model: PlantModel, op: OperatingPoint, *,
                      rate_hz: float) -> tuple[Any, list[str]]:
    """A ``cascade`` design from a vehicle's parameters: the cascade's own (a Copter 4.6 file's
    acceleration limits under 4.7's names, :func:`current_release`), its airframe's; every
    other parameter (and another component's) but the loop rate (:func:`loop_rate_check`) is
    ignored and listed by name. A value
    outside a limit the firmware enforces refuses the file; one outside the documented display
    range is used as it is (:func:`~recoilctl.design.autopilot.ranges.range_warnings` says
    which). The height loop, which the files do not carry, is the ``cascade`` kind's default.

    Raises
    ------
    ExportError
        Naming the parameter outside a firmware limit, or why the cascade cannot be built on
        ``model``.
    """
    autopilot = parsed.autopilot
    frame = airframe(model)
    own = set(parameter_names(autopilot, frame.axes))
    frame_names = [n for n in parsed.values if (n.startswith("CA_ROTOR") if autopilot == "px4"
                                                else n in ("FRAME_CLASS", "FRAME_TYPE"))]
    check_firmware_limits(parsed.values, autopilot)
    values, renamed = (current_release(parsed.values, own) if autopilot == "ardupilot"
                       else (parsed.values, set()))
    used = {n: v for n, v in values.items() if n in own}
    ignored = sorted(set(parsed.values) - own - set(frame_names) - renamed
                     - {LOOP_RATE[autopilot]}) + list(parsed.other_components)
    settings = CascadeSettings(autopilot=autopilot, values=used, **DEFAULT_HEIGHT,
                               airframe={n: parsed.values[n] for n in frame_names})
    try:
        ctrl = cascade(model, op, settings=settings, rate_hz=rate_hz)
    except ControllerError as err:
        raise ExportError(f"{err}") from None
    return ctrl, ignored
