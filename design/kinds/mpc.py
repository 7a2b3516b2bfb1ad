"""The ``mpc`` kind: the preview MPC that plans through the known recoil pulse.

In the main job the kind proposes the MPC with preview of the scenario's shots (``mpc``) and
the same MPC blind to them (``mpc-no-preview``), which isolates what the preview buys.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from recoilctl.design.controller import Controller, ControllerError
from recoilctl.design.gains import ExportError, GainTable, gain_matrices
from recoilctl.design.kind import (CandidateBase, DesignFactory, DesignKind, DesignSpec, Option,
                                   parse_count, parse_flag)
from recoilctl.design.mpc import MPCWeights, mpc
from recoilctl.ocp.model import PlantModel
from recoilctl.ocp.mount import recoil_input
from recoilctl.ocp.recoil import ANALYTIC_SHAPES, pulse
from recoilctl.ocp.trim import OperatingPoint

HORIZON = {"planar3dof": 60, "quad3d": 40}
"""Default horizon [samples] per plant: 0.24 s (planar) and 0.16 s (quad3d) at 250 Hz cover
the motor lag and the pre-spin."""
DEFAULT_HORIZON = 60

OPTIONS = (
    Option("horizon", "samples", "prediction horizon; default 60 samples (40 on quad3d)",
           parse_count),
    Option("preview", "1", "plan through the scenario's known shots (default true)",
           parse_flag),
)


def horizon_of(model: PlantModel) -> int:
    """The default horizon [samples] for ``model``."""
    return HORIZON.get(model.name, DEFAULT_HORIZON)


def build(spec: DesignSpec) -> Controller:
    """The preview MPC of ``spec``: its shots, pulse and jitter planned for."""
    preview = spec.options.get("preview", True)
    if preview and spec.shots and spec.pulse is None:
        raise ControllerError("the preview MPC plans through the launcher's pulse; the study "
                              "has no [launcher]")
    return mpc(spec.model, spec.op, rate_hz=spec.rate_hz,
               horizon=spec.options.get("horizon", horizon_of(spec.model)), shots=spec.shots,
               pulse=spec.pulse, recoil_input=spec.recoil_input, preview=preview,
               jitter=spec.jitter)


def rebuild(table: GainTable, model: PlantModel, op: OperatingPoint,
            study_params: Mapping[str, Any] | None) -> Controller:
    """The QPs rebuilt from the exported weights, horizon, bounds, shots, jitter and fallback
    gain, with the recoil pulse and mount of ``study_params["launcher"]`` (an analytic shape;
    the QP's matrices follow deterministically from these)."""
    launcher = (study_params or {}).get("launcher") or {}
    if launcher.get("shape") not in ANALYTIC_SHAPES:
        raise ExportError("an mpc table rebuilds with its study's analytic launcher pulse "
                          "(study_params['launcher'] with shape, impulse, duration)")
    kick = pulse(launcher["shape"], impulse=launcher["impulse"], duration=launcher["duration"])
    extra, w = table.extra, table.extra["weights"]
    weights = MPCWeights(Q=np.asarray(w["Q"]), R=np.asarray(w["R"]), rate=np.asarray(w["rate"]),
                         aim=w["aim"], aim_before=w["aim_before_s"], aim_after=w["aim_after_s"],
                         exit=w["exit"])
    return mpc(model, op, rate_hz=table.rate_hz, horizon=extra["horizon"],
               shots=tuple(extra["shots_s"]), pulse=kick,
               recoil_input=recoil_input(model, offset=launcher.get("offset") or 0.0),
               weights=weights, preview=extra["preview"], jitter=extra["jitter_s"],
               bounds=(np.asarray(extra["bounds"]["lower"]),
                       np.asarray(extra["bounds"]["upper"])),
               attitude_bound=extra["attitude_bound_rad"],
               fallback=gain_matrices(table)["K_fallback"].values,
               formulation=extra["formulation"])


def candidates(base: CandidateBase) -> dict[str, DesignFactory]:
    """The MPC with preview of the scenario's shots, and without."""
    def with_preview(shots: tuple[float, ...], jitter: float) -> Controller:
        return build(base.spec(shots, jitter))

    def blind(shots: tuple[float, ...], jitter: float) -> Controller:
        return build(base.spec(shots, 0.0, options={"preview": False}))
    return {"mpc": with_preview, "mpc-no-preview": blind}


KIND = DesignKind(name="mpc", summary="linear MPC with exact preview of the known recoil "
                  "pulses (condensed per-phase QPs, LQR fallback)", build=build,
                  rebuild=rebuild, options=OPTIONS, candidates=candidates)
