"""The ``pid`` kind: the thesis's planar PID (Table 5.6), its Fig. 5.6 presets and the tuned PID.

With ``preset`` (one of the thesis's Fig. 5.6 configurations) the gains given are the SI
reference's pitch PD; the other reference terms follow
:func:`~recoilctl.design.laws.presets.reference_gains` unless given, and the preset scales them
(:func:`~recoilctl.design.laws.presets.preset_gains`). In the main job the kind proposes the
analogy-tuned PID (``pid-tuned``) and the six configurations scaled from it.
"""

from __future__ import annotations

from typing import Any, Mapping

from recoilctl.design.laws.pid_c import generate as codegen
from recoilctl.design.controller import Controller, ControllerError
from recoilctl.design.gains import GainTable
from recoilctl.design.kind import CandidateBase, DesignFactory, DesignKind, DesignSpec
from recoilctl.design.laws.pid import GAIN_NAMES, PIDSettings, planar_pid
from recoilctl.design.laws.presets import PRESETS, preset_gains, reference_gains
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint

PLANTS = ("planar3dof", "planar6dof", "rig2d")
"""The two-rotor planar plants (controls ``F1``, ``F2``)."""


def pitch_inertia(model: PlantModel) -> float:
    """The pitch inertia [kg m^2] the presets' reference is built around."""
    params = model.params
    return float(getattr(params, "I", None) or getattr(params, "I1"))


def gains_of(spec: DesignSpec) -> dict[str, float]:
    """The gains the design runs with: the spec's, or its preset scaled from them."""
    if spec.preset is None:
        return dict(spec.gains)
    for term in ("kp_theta", "kd_theta"):
        if not spec.gains.get(term, 0.0) > 0.0:
            raise ControllerError(f"preset {spec.preset!r} scales a positive reference {term} "
                                  f"(give controller.gains.{term} > 0)")
    reference = reference_gains(spec.gains["kp_theta"], spec.gains["kd_theta"],
                                inertia=pitch_inertia(spec.model), g=spec.model.params.g)
    reference.update(spec.gains)
    return preset_gains(spec.preset, reference)


def build(spec: DesignSpec) -> Controller:
    """The planar PID of ``spec``."""
    return planar_pid(spec.model, spec.op, gains=gains_of(spec), rate_hz=spec.rate_hz,
                      setpoint=spec.setpoint,
                      settings=PIDSettings(saturate=spec.saturate, anti_windup=spec.anti_windup))


def rebuild(table: GainTable, model: PlantModel, op: OperatingPoint,
            study_params: Mapping[str, Any] | None) -> Controller:
    """The law from the table's gains, setpoint and settings."""
    extra = table.extra
    return planar_pid(model, op, gains=table.values(), rate_hz=table.rate_hz,
                      setpoint=extra.get("setpoint"),
                      settings=PIDSettings(saturate=bool(extra.get("saturate", False)),
                                           anti_windup=bool(extra.get("anti_windup", False))))


def candidates(base: CandidateBase) -> dict[str, DesignFactory]:
    """The analogy-tuned PID and the thesis's six configurations scaled from it."""
    if base.tuned is None:
        return {}
    tuned = dict(base.tuned)
    reference = reference_gains(tuned["kp_theta"], tuned["kd_theta"],
                                inertia=pitch_inertia(base.model), g=base.model.params.g)
    reference.update({k: v for k, v in tuned.items() if k.endswith("_y")})
    out: dict[str, DesignFactory] = {
        "pid-tuned": lambda shots, jitter: build(base.spec(shots, jitter, gains=tuned))}
    for name in PRESETS:
        gains = preset_gains(name, reference)
        out[name] = lambda shots, jitter, g=gains: build(base.spec(shots, jitter, gains=g))
    return out


KIND = DesignKind(
    name="pid", summary="the thesis's planar PID on theta, x and y (Table 5.6)",
    build=build, rebuild=rebuild, gains=GAIN_NAMES, presets=tuple(PRESETS), plants=PLANTS,
    candidates=candidates, codegen=codegen)
