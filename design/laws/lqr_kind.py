"""The ``lqr`` kind: the linear-quadratic regulator about trim (Bryson weights by default)."""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from recoilctl.design.laws.lqr_c import generate as codegen
from recoilctl.design.controller import Controller, ControllerError
from recoilctl.design.gains import GainTable
from recoilctl.design.kind import (CandidateBase, DesignFactory, DesignKind, DesignSpec, Option,
                                   OptionError, number, parse_flag, parse_names)
from recoilctl.design.laws.lqr import default_weights, lqr, state_feedback
from recoilctl.design.gains import gain_matrices
from recoilctl.linearize.linear_model import linearize
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.trim import OperatingPoint


def parse_weights(value: Any) -> dict[str, dict[str, float]]:
    """``{Q = {name = w}, R = {name = w}}``: diagonal weights by signal name, each >= 0."""
    if not isinstance(value, dict):
        raise OptionError(f"must be a table (got {type(value).__name__})")
    out = {}
    for matrix, entries in value.items():
        if matrix not in ("Q", "R"):
            raise OptionError("unknown key (expected one of Q, R)", f".{matrix}")
        if not isinstance(entries, dict):
            raise OptionError(f"must be a table (got {type(entries).__name__})", f".{matrix}")
        out[matrix] = {k: number(v, f".{matrix}.{k}", minimum=0.0) for k, v in entries.items()}
    return out


DISCRETE = Option("discrete", "1", "design on the zero-order-hold model at rate_hz (default "
                  "true), else continuous", parse_flag)
OPTIONS = (
    Option("weights", "1/unit^2", "diagonal weights {Q = {state = w}, R = {control = w}}; "
           "default Bryson's rule (attitude 1 deg, rate 10 deg/s, position 0.1 m, 2 N)",
           parse_weights),
    Option("integral", "1", "outputs to integrate (states int_<output>); default none",
           parse_names),
    DISCRETE,
)


def bryson(model: PlantModel, op: OperatingPoint, *, rate_hz: float) -> Controller:
    """LQR with Bryson's default weights (:func:`recoilctl.design.laws.lqr.default_weights`)."""
    q, r = default_weights(model)
    return lqr(model, op, Q=q, R=r, rate_hz=rate_hz)


def build(spec: DesignSpec) -> Controller:
    """The LQR of ``spec``: its weights over Bryson's, integrators, discrete or continuous."""
    q, r = default_weights(spec.model)
    weights = spec.options.get("weights", {})
    return lqr(spec.model, spec.op, Q=weights.get("Q", q), R=weights.get("R", r),
               rate_hz=spec.rate_hz, discrete=spec.options.get("discrete", True),
               integral=spec.options.get("integral"), saturate=spec.saturate)


def rebuild_state_feedback(table: GainTable, model: PlantModel, op: OperatingPoint,
                           study_params: Mapping[str, Any] | None) -> Controller:
    r"""The stored ``K`` as the sampled state feedback of :mod:`recoilctl.design.laws.lqr`,

    .. math:: u_k = u^* - K_x (x_k - x^*) - K_z z_k

    (columns: states, then the integrators ``int_<output>`` of ``extra["integral"]``),
    without solving a Riccati equation or placing poles.
    """
    extra = table.extra
    integral = tuple(extra.get("integral", ()))
    matrix = gain_matrices(table).get("K")
    rows = tuple(c.name for c in model.controls)
    cols = tuple(s.name for s in model.states) + tuple(f"int_{n}" for n in integral)
    if matrix is None or set(matrix.rows) != set(rows) or set(matrix.cols) != set(cols) \
            or len(matrix.cols) != len(cols):
        raise ControllerError(f"K must have rows {', '.join(rows)} and columns "
                              f"{', '.join(cols)}")
    gain = matrix.values[np.ix_([matrix.rows.index(r) for r in rows],
                                [matrix.cols.index(c) for c in cols])]
    return state_feedback(model, op, linearize(model, op), kind=table.kind, gain=gain,
                          integral=integral, rate_hz=table.rate_hz,
                          saturate=bool(extra.get("saturate", False)), extra=extra)


def candidates(base: CandidateBase) -> dict[str, DesignFactory]:
    """LQR with Bryson's weights."""
    return {"lqr": lambda shots, jitter: bryson(base.model, base.op, rate_hz=base.rate_hz)}


KIND = DesignKind(name="lqr", summary="linear-quadratic regulator about trim (discrete by "
                  "default, optional integral action)", build=build,
                  rebuild=rebuild_state_feedback, options=OPTIONS, candidates=candidates,
                  codegen=codegen)
