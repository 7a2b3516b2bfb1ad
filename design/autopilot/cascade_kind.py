"""The ``cascade`` kind: the autopilot's own cascade (attitude P, rate PID with feed-forward and
filters, normalised torque, the airframe's allocation) as a design, PX4 or ArduPilot.

Its gains are the autopilot's parameters under their own names (``MC_PITCH_P``,
``MC_PITCHRATE_P``, ..., or ``ATC_ANG_PIT_P``, ``ATC_RAT_PIT_P``, ...), missing ones at the
autopilot's defaults, and the height loop ``kp_z``, ``kd_z`` that stands in for its position
controller (:mod:`recoilctl.design.autopilot.cascade`). In the main job the kind proposes the
analogy-tuned PID mapped into PX4's cascade (``cascade``, when the tuning ran) and Bryson's LQR's
attitude block mapped into it (``cascade-lqr``) (:mod:`recoilctl.design.autopilot.mapping`).
"""

from __future__ import annotations

from typing import Any, Mapping

from recoilctl.design.autopilot.allocation import AUTOPILOTS, PLANTS
from recoilctl.design.autopilot.cascade import Cascade, cascade, feedforward_of
from recoilctl.design.autopilot.cascade_settings import (AXIS_STATES, CascadeSettings,
                                                         parameter_names, settings_of)
from recoilctl.design.autopilot.mapping import CascadeMapping, to_cascade, torque_attitude
from recoilctl.design.controller import ControllerError
from recoilctl.design.gains import GainTable
from recoilctl.design.kind import (CandidateBase, DesignFactory, DesignKind, DesignSpec, Option,
                                   OptionError, number)
from recoilctl.design.laws.lqr_kind import bryson
from recoilctl.design.laws.pid import planar_pid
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
                           airframe=spec.options.get("airframe", {}), **height)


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
           autopilot: str = "px4") -> tuple[CascadeMapping, dict[str, Any]]:
    """A design's gain table mapped into the cascade, and the ``mapping`` record."""
    result = to_cascade(torque_attitude(table, model, op), model, autopilot=autopilot)
    return result, {"mapping": {"from": source, "autopilot": autopilot, "exact": not
                                result.residual, "residual": result.residual}}


def baselines(base: CandidateBase) -> dict[str, tuple[CascadeSettings, dict[str, Any]]]:
    """The main job's cascades: the analogy-tuned PID (``cascade``, when tuned) and Bryson's
    LQR (``cascade-lqr``), mapped into PX4's cascade."""
    out = {}
    if base.tuned is not None and base.model.name != "quad3d":
        pid = planar_pid(base.model, base.op, gains=base.tuned, rate_hz=base.rate_hz)
        m, extra = mapped(pid.gain_table(), base.model, base.op, source="pid-tuned")
        out["cascade"] = (m.settings, extra)
    lqr = bryson(base.model, base.op, rate_hz=base.rate_hz)
    m, extra = mapped(lqr.gain_table(), base.model, base.op, source="lqr")
    out["cascade-lqr"] = (m.settings, extra)
    return out


def candidates(base: CandidateBase) -> dict[str, DesignFactory]:
    """The mapped cascades of :func:`baselines`."""
    out: dict[str, DesignFactory] = {}
    for name, (settings, extra) in baselines(base).items():
        out[name] = (lambda shots, jitter, s=settings, e=extra:
                     cascade(base.model, base.op, settings=s, rate_hz=base.rate_hz, extra=e))
    return out


KIND = DesignKind(
    name="cascade", summary="the autopilot's cascade (PX4 or ArduPilot): attitude P, rate PID "
    "with FF and filters, normalised torque, the airframe's allocation", build=build,
    rebuild=rebuild, gains=GAINS, options=OPTIONS, plants=PLANTS, candidates=candidates)
