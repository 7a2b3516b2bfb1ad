"""The ``pd`` kind: the thesis's quadcopter PD attitude law, Eq. (2.61)-(2.64)."""

from __future__ import annotations

from typing import Any, Mapping

from recoilctl.design.laws.pd_c import generate as codegen
from recoilctl.design.controller import Controller
from recoilctl.design.gains import GainTable
from recoilctl.design.kind import DesignKind, DesignSpec
from recoilctl.design.laws.pd import GAIN_NAMES, quad_pd
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint


def build(spec: DesignSpec) -> Controller:
    """The quadcopter PD of ``spec``."""
    return quad_pd(spec.model, spec.op, gains=spec.gains, rate_hz=spec.rate_hz,
                   setpoint=spec.setpoint, saturate=spec.saturate)


def rebuild(table: GainTable, model: PlantModel, op: OperatingPoint,
            study_params: Mapping[str, Any] | None) -> Controller:
    """The law from the table's gains, setpoint and saturation flag."""
    return quad_pd(model, op, gains=table.values(), rate_hz=table.rate_hz,
                   setpoint=table.extra.get("setpoint"),
                   saturate=bool(table.extra.get("saturate", False)))


KIND = DesignKind(name="pd", summary="the thesis's quadcopter PD attitude law "
                  "(Eq. 2.61-2.64) with a height PD", build=build, rebuild=rebuild,
                  gains=GAIN_NAMES, plants=("quad3d",), codegen=codegen)
