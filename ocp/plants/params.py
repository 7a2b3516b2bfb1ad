"""Parameter dataclasses: documented units, cited defaults, validation and flattening.

Every plant's parameters are a frozen dataclass whose fields are declared with :func:`param`, so
the unit, description and admissible range of each value live next to its default.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from recoilctl.ocp.plants.signals import Signal


class ParameterError(ValueError):
    """A parameter value is out of range; the message names the parameter and the bound."""


def param(default: Any, unit: str, description: str, *, minimum: float | None = None,
          strict: bool = True, maximum: float | None = None) -> Any:
    """Declare a parameter field.

    Parameters
    ----------
    default : float or tuple of float
        Default value, with its source cited in ``description``.
    unit : str
        SI unit of the value.
    description : str
        Meaning, frame and source of the default.
    minimum : float, optional
        Lower bound; ``strict`` makes it exclusive.
    strict : bool
        Whether ``minimum`` itself is excluded (default ``True``, e.g. a mass must be > 0).
    maximum : float, optional
        Inclusive upper bound.
    """
    meta = {"unit": unit, "description": description, "minimum": minimum, "strict": strict,
            "maximum": maximum}
    return dataclasses.field(default=default, metadata=meta)


def _components(value: Any) -> tuple[float, ...]:
    return tuple(value) if isinstance(value, tuple) else (value,)


def validate(params: Any) -> None:
    """Check every field of a parameter dataclass against its declared range.

    Raises
    ------
    ParameterError
        Naming the first offending field, e.g. ``"m: must be > 0 kg (got -1.0)"``.
    """
    for f in dataclasses.fields(params):
        meta = f.metadata
        for v in _components(getattr(params, f.name)):
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ParameterError(f"{f.name}: must be a number (got {v!r})")
            if not math.isfinite(v):
                raise ParameterError(f"{f.name}: must be finite (got {v!r})")
            lo = meta.get("minimum")
            if lo is not None and (v <= lo if meta["strict"] else v < lo):
                op = ">" if meta["strict"] else ">="
                raise ParameterError(f"{f.name}: must be {op} {lo:g} {meta['unit']} (got {v!r})")
            hi = meta.get("maximum")
            if hi is not None and v > hi:
                raise ParameterError(f"{f.name}: must be <= {hi:g} {meta['unit']} (got {v!r})")


def flatten(params: Any) -> tuple[tuple[Signal, ...], np.ndarray]:
    """Flatten a parameter dataclass into named scalars and a numeric vector.

    Tuple-valued fields become one scalar per component, suffixed ``_x``, ``_y``, ``_z``.

    Returns
    -------
    signals : tuple of Signal
        One per scalar, in field order.
    values : numpy.ndarray
        The values, same order.
    """
    signals: list[Signal] = []
    values: list[float] = []
    for f in dataclasses.fields(params):
        value = getattr(params, f.name)
        comps = _components(value)
        suffixes = ("_x", "_y", "_z") if isinstance(value, tuple) else ("",)
        for suffix, v in zip(suffixes, comps):
            signals.append(Signal(f.name + suffix, f.metadata["unit"], f.metadata["description"]))
            values.append(float(v))
    return tuple(signals), np.asarray(values, dtype=float)


def describe(params_type: type) -> list[dict[str, Any]]:
    """Return name, default, unit and description of every field of ``params_type``."""
    return [{"name": f.name, "default": f.default, "unit": f.metadata["unit"],
             "description": f.metadata["description"]} for f in dataclasses.fields(params_type)]
