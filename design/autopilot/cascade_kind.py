"""The ``cascade`` kind: the autopilot's own cascade (attitude P, rate PID with feed-forward and
filters, normalised torque, the airframe's allocation) as a design, PX4 or ArduPilot.

Its gains are the autopilot's parameters under their own names (``MC_PITCH_P``,
``MC_PITCHRATE_P``, ..., or ``ATC_ANG_PIT_P``, ``ATC_RAT_PIT_P``, ...), missing ones at the
autopilot's defaults, and the height loop ``kp_z``, ``kd_z`` that stands in for its position
controller (:mod:`recoilctl.design.autopilot.cascade`). In the main job the kind proposes the
analogy-tuned PID mapped into PX4's cascade (``cascade``, when the tuning ran) and Bryson's LQR's
attitude block mapped into it (``cascade-lqr``) (:mod:`recoilctl.design.autopilot.mapping`).

A mapping whose cascade is not stable at trim (its sampled closed loop on the linearised plant
has a pole on or outside the unit circle, :mod:`recoilctl.design.autopilot.sampled_loop`, or
its continuous closed loop one in the right half-plane, :mod:`recoilctl.design.stability`) is
not the baseline: the cascade's attitude P and rate P and D are then designed on its own
structure for the LQR cost of its sampled loop
(:mod:`recoilctl.design.autopilot.structured_gains`). The gain table's ``extra["mapping"]``
says which (``gains_found``: ``"mapped from <source>"`` or ``"structured LQR on the
cascade"``), and for a structured design the mapped cascade's spectral radius and poles, the
search's start, cost and optimum, and as ``residual`` what of the source design the chosen gains
do not hold.
"""

from __future__ import annotations

from functools import cache
from typing import Any, Mapping

from recoilctl.design.autopilot.allocation import AUTOPILOTS, PLANTS, airframe
from recoilctl.design.autopilot.cascade import Cascade, cascade, feedforward_of
from recoilctl.design.autopilot.cascade_settings import (AXIS_STATES, CascadeSettings,
                                                         parameter_names, settings_of)
from recoilctl.design.autopilot.mapping import (achieved_laws, to_cascade, torque_attitude,
                                                unmatched)
from recoilctl.design.autopilot.sampled_loop import held_plant, sampled_loop
from recoilctl.design.autopilot.structured_gains import structured_lqr
from recoilctl.design.controller import ControllerError
from recoilctl.design.gains import GainTable
from recoilctl.design.kind import (CandidateBase, DesignFactory, DesignKind, DesignSpec, Option,
                                   OptionError, number)
from recoilctl.design.laws.lqr_kind import bryson
from recoilctl.design.laws.pd import quad_pd
from recoilctl.design.laws.pd_kind import PD_TUNED, tunable, tuned_baselines
from recoilctl.design.laws.pid import planar_pid
from recoilctl.design.stability import UnstableError, require_stable
from recoilctl.linearize.linear_model import linearize
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint

AXES = tuple(AXIS_STATES)
GAINS = tuple(dict.fromkeys(parameter_names("px4", AXES) + parameter_names("ardupilot", AXES)
                            + ("kp_z", "kd_z")))
DEFAULT_HEIGHT = {"kp_z": 4.0, "kd_z": 4.0}
"""Height loop when a study gives none [1/s^2], [1/s]: critically damped at 2 rad/s."""


def parse_autopilot(value: Any) -> str:
    """``"px4"`` or ``"ardupilot"``."""
    if value not in AUTOPILOTS:
        raise OptionError(f"must be one of {', '.join(AUTOPILOTS)} (got {value!r})")
    return value


def parse_airframe(value: Any) -> dict[str, float]:
    """A table of airframe parameters (``CA_ROTORn_*``, ``CA_ROTOR_COUNT``, ``FRAME_CLASS``,
    ``FRAME_TYPE``) by name."""
    if not isinstance(value, dict):
        raise OptionError(f"must be a table of parameter = value (got {value!r})")
    out = {}
    for k, v in value.items():
        if not (k.startswith("CA_ROTOR") or k in ("FRAME_CLASS", "FRAME_TYPE")):
            raise OptionError("not an airframe parameter (CA_ROTOR*, FRAME_CLASS, FRAME_TYPE)",
                              f".{k}")
        out[k] = number(v, f".{k}")
    return out


OPTIONS = (
    Option("autopilot", "1", "whose cascade: \"px4\" (default) or \"ardupilot\"",
           parse_autopilot),
    Option("attitude_rate_hz", "Hz", "attitude-loop rate, the rate loop's (rate_hz) divided by "
           "a whole number (default: rate_hz)", lambda v: number(v, minimum=1e-9)),
    Option("airframe", "1", "airframe parameters the autopilot mixes for (CA_ROTORn_PX/PY/KM/CT, "
           "CA_ROTOR_COUNT; FRAME_CLASS, FRAME_TYPE); default the plant's own geometry",
           parse_airframe),
    Option("imu_rate_hz", "Hz", "the gyro's sample rate the firmware filters at, a whole "
           "multiple of rate_hz (default: rate_hz times the whole number nearest 2000 Hz)",
           lambda v: number(v, minimum=1e-9)),
)


def settings_from(spec: DesignSpec) -> CascadeSettings:
    """The cascade settings of a study's ``[controller]``."""
    autopilot = spec.options.get("autopilot", "px4")
    own = set(parameter_names(autopilot, AXES))
    foreign = sorted(set(spec.gains) - own - {"kp_z", "kd_z"})
    if foreign:
        raise ControllerError(f"gains {', '.join(foreign)} are not {autopilot} parameters "
                              f"(controller.autopilot = {autopilot!r})")
    height = {k: float(spec.gains.get(k, v)) for k, v in DEFAULT_HEIGHT.items()}
    return CascadeSettings(autopilot=autopilot,
                           values={k: v for k, v in spec.gains.items() if k in own},
                           attitude_rate_hz=spec.options.get("attitude_rate_hz"),
                           airframe=spec.options.get("airframe", {}),
                           imu_rate_hz=spec.options.get("imu_rate_hz"), **height)


def build(spec: DesignSpec) -> Cascade:
    """The cascade of ``spec``."""
    return cascade(spec.model, spec.op, settings=settings_from(spec), rate_hz=spec.rate_hz,
                   setpoint=spec.setpoint, saturate=spec.saturate)


def rebuild(table: GainTable, model: PlantModel, op: OperatingPoint,
            study_params: Mapping[str, Any] | None) -> Cascade:
    """The cascade the table's parameters, airframe, rates and feed-forward describe."""
    extra = table.extra
    return cascade(model, op, settings=settings_of(table), rate_hz=table.rate_hz,
                   setpoint=extra.get("setpoint"), saturate=bool(extra.get("saturate", False)),
                   kind=table.kind, feedforward=feedforward_of(table),
                   extra={k: extra[k] for k in ("mapping", "feedforward_source") if k in extra})


def mapped(table: GainTable, model: PlantModel, op: OperatingPoint, *, source: str,
           rate_hz: float, autopilot: str = "px4") -> tuple[CascadeSettings, dict[str, Any]]:
    """A design's gain table mapped into the cascade, or where that cascade is not stable the
    cascade's structured design (module docstring), and the ``mapping`` record.

    Parameters
    ----------
    table : GainTable
        The design to map.
    model, op : PlantModel, OperatingPoint
        Plant and trim.
    source : str
        The design's name in the record (``"lqr"``, ``"pid-tuned"``).
    rate_hz : float
        Rate-loop rate [Hz].
    autopilot : str
        ``"px4"`` or ``"ardupilot"``.
    """
    block = torque_attitude(table, model, op)
    plant = held_plant(model, op, rate_hz=rate_hz)
    try:
        result = to_cascade(block, model, autopilot=autopilot)
    except ControllerError as err:  # no cascade holds the law: designed from the defaults
        design = structured_lqr(model, op, CascadeSettings(autopilot=autopilot, values={},
                                                           **DEFAULT_HEIGHT),
                                rate_hz=rate_hz, plant=plant)
        return design.settings, {"mapping": {
            "from": source, "autopilot": autopilot, "exact": False,
            "residual": {"unmapped": str(err)},
            "gains_found": "structured LQR on the cascade, from the firmware's defaults (the "
                           f"design does not map: {err})", "structured": design.record()}}
    record = {"from": source, "autopilot": autopilot, "exact": not result.residual,
              "residual": result.residual}
    ctrl = cascade(model, op, settings=result.settings, rate_hz=rate_hz)
    loop = sampled_loop(ctrl, plant)
    try:
        require_stable(linearize(model, op, controller=ctrl))
        continuous = True
    except UnstableError:
        continuous = False
    if loop.spectral_radius() < 1.0 and continuous:
        return result.settings, {"mapping": record | {"gains_found": f"mapped from {source}"}}
    design = structured_lqr(model, op, result.settings, rate_hz=rate_hz, plant=plant)
    values = design.settings.full(airframe(model).axes)
    residual = unmatched(block, achieved_laws(values, model, autopilot=autopilot))
    if block.dropped:
        residual["dropped"] = dict(block.dropped)
    return design.settings, {"mapping": record | {
        "exact": False, "residual": residual, "gains_found": "structured LQR on the cascade",
        "mapped_cascade": {"spectral_radius": loop.spectral_radius(),
                           "unstable_poles_1_s": loop.unstable_poles(),
                           "continuous_loop_stable": continuous,
                           "residual": result.residual},
        "structured": design.record()}}


def baseline_names(base: CandidateBase) -> tuple[str, ...]:
    """The main job's cascades: the analogy-tuned PID's (``cascade``, on a planar plant when
    tuned; on a 3-D plant the analogy-tuned PD's) and Bryson's LQR's (``cascade-lqr``)."""
    tuned = tunable(base) if base.model.spatial else base.tuned is not None
    return (("cascade",) if tuned else ()) + ("cascade-lqr",)


def baseline(base: CandidateBase, name: str) -> tuple[CascadeSettings, dict[str, Any]]:
    """The settings and ``mapping`` record of the baseline ``name`` (:func:`baseline_names`),
    in PX4's cascade (:func:`mapped`)."""
    if name == "cascade" and base.model.spatial:
        gains, _ = tuned_baselines(base)[PD_TUNED]
        pd = quad_pd(base.model, base.op, gains=gains, rate_hz=base.rate_hz)
        return mapped(pd.gain_table(), base.model, base.op, source=PD_TUNED,
                      rate_hz=base.rate_hz)
    if name == "cascade":
        pid = planar_pid(base.model, base.op, gains=base.tuned, rate_hz=base.rate_hz)
        return mapped(pid.gain_table(), base.model, base.op, source="pid-tuned",
                      rate_hz=base.rate_hz)
    lqr = bryson(base.model, base.op, rate_hz=base.rate_hz)
    return mapped(lqr.gain_table(), base.model, base.op, source="lqr", rate_hz=base.rate_hz)


def candidates(base: CandidateBase) -> dict[str, DesignFactory]:
    """The cascades of :func:`baseline_names`, each designed when first built."""
    out: dict[str, DesignFactory] = {}
    for name in baseline_names(base):
        designed = cache(lambda n=name: baseline(base, n))
        out[name] = (lambda shots, jitter, d=designed:
                     cascade(base.model, base.op, settings=d()[0], rate_hz=base.rate_hz,
                             extra=d()[1]))
    return out


KIND = DesignKind(
    name="cascade", summary="the autopilot's cascade (PX4 or ArduPilot): attitude P, rate PID "
    "with FF and filters, normalised torque, the airframe's allocation", build=build,
    rebuild=rebuild, gains=GAINS, options=OPTIONS, plants=PLANTS, candidates=candidates)
