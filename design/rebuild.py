"""Rebuild the controller an exported gain table describes, without redesigning it.

The table's operating point is checked against the plant (or against a given trim) and the
table's kind rebuilds the law from what it exported (:attr:`DesignKind.rebuild`).
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from recoilctl.design.controller import Controller, ControllerError
from recoilctl.design.gains import ExportError, GainTable
from recoilctl.design.registry import UnknownKindError, kind
from recoilctl.ocp.plants.model import PlantModel
from recoilctl.ocp.plants.signals import Signal
from recoilctl.ocp.plants.trim import OperatingPoint

OP_RTOL, OP_ATOL = 1e-9, 1e-12
"""Tolerance within which an operating point given to :func:`rebuild` must match the table's."""


def _values(entries: Any, signals: tuple[Signal, ...], what: str) -> np.ndarray:
    wanted = [s.name for s in signals]
    if not isinstance(entries, dict) or list(entries) != wanted:
        raise ExportError(f"operating point {what}: expected {', '.join(wanted)} (got "
                          f"{', '.join(entries) if isinstance(entries, dict) else entries!r})")
    return np.array([float(entries[n]) for n in wanted])


def table_operating_point(table: GainTable, model: PlantModel, op: OperatingPoint | None = None
                          ) -> OperatingPoint:
    """The table's trim as an :class:`OperatingPoint` of ``model``, or ``op`` checked to match."""
    stored = table.operating_point
    if stored.get("model") != model.name:
        raise ExportError(f"the gain table is for {stored.get('model')!r}, not {model.name}")
    x = _values(stored.get("x"), model.states, "x")
    u = _values(stored.get("u"), model.controls, "u")
    if op is None:
        return OperatingPoint(model=model.name, states=model.states, controls=model.controls,
                              x=x, u=u, residual=float(stored.get("residual", 0.0)))
    if op.model != model.name or not (
            np.allclose(op.x, x, rtol=OP_RTOL, atol=OP_ATOL)
            and np.allclose(op.u, u, rtol=OP_RTOL, atol=OP_ATOL)):
        raise ExportError("the operating point differs from the gain table's (largest "
                          f"difference {float(np.max(np.abs(np.r_[op.x - x, op.u - u]))):.3g})")
    return op


def rebuild(table: GainTable, model: PlantModel, op: OperatingPoint | None = None, *,
            study_params: Mapping[str, Any] | None = None) -> Controller:
    """The controller ``table`` describes, by its kind's :attr:`~DesignKind.rebuild`.

    Parameters
    ----------
    table : GainTable
        A gain table, e.g. from :func:`recoilctl.design.export.read_json`.
    model : PlantModel
        The plant the table was designed for.
    op : OperatingPoint, optional
        Trim point; default the table's own. When given it must match the table's within
        :data:`OP_RTOL`, :data:`OP_ATOL`.
    study_params : Mapping, optional
        What the file recorded of its study (an ``mpc`` table needs its launcher).

    Raises
    ------
    ExportError
        For another plant, a mismatching operating point, a kind that is unknown or cannot be
        rebuilt from its table, or a table its kind rejects (the kind's reason).
    """
    op = table_operating_point(table, model, op)
    try:
        rebuilder = kind(table.kind).rebuild
    except UnknownKindError as err:
        raise ExportError(f"cannot rebuild the gain table: {err}") from None
    if rebuilder is None:
        raise ExportError(f"cannot rebuild a {table.kind!r} design from its gain table; "
                          "design it again from the study")
    try:
        return rebuilder(table, model, op, study_params)
    except ControllerError as err:
        raise ExportError(str(err)) from None
