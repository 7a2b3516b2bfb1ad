"""How a value from ``results.json`` reads in the report: one number format for tables, text
and figures, and the flattening of nested settings and polynomials into one cell each."""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

MISSING = "\u2014"
"""How a missing number (JSON null) is shown."""


def format_value(value: Any) -> str:
    """The one number format of the report and its figures.

    Floats keep three significant digits, without an exponent from 1e-3 to 1e4 (so 1455.1 shows
    as ``1455``) and with one outside it; integers and strings print as they are, booleans as
    ``yes``/``no``, None (JSON null) as an em dash.
    """
    if value is None:
        return MISSING
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if value == 0.0:
            return "0"
        if not math.isfinite(value):
            return str(value)
        magnitude = math.floor(math.log10(abs(value)))
        if -3 <= magnitude < 4:
            return f"{value:.{max(0, 2 - magnitude)}f}"
        return f"{value:.2e}"
    return str(value)


def cell(value: Any) -> str:
    """A scalar, list or dictionary as the text of one cell."""
    if isinstance(value, list):
        return "[" + ", ".join(cell(v) for v in value) + "]"
    if isinstance(value, Mapping):
        return "{" + ", ".join(f"{k}: {cell(v)}" for k, v in value.items()) + "}"
    return format_value(value)


def flatten(data: Any, prefix: str = "", *,
            leaf: Callable[[Any], Any] = cell) -> list[tuple[str, Any]]:
    """Nested dictionaries as ``(a.b.c, leaf(value))`` rows; lists stay in one leaf (by
    default a cell's text)."""
    if isinstance(data, Mapping) and data:
        out = []
        for key, value in data.items():
            out += flatten(value, f"{prefix}.{key}" if prefix else str(key), leaf=leaf)
        return out
    return [(prefix, leaf(data))]


def polynomial(coeffs: list[float], var: str = "s") -> str:
    """``0.459 s^3 + 22.9 s^2 - 291 s + 1455`` (highest power first)."""
    order = len(coeffs) - 1
    terms = []
    for i, c in enumerate(coeffs):
        if c == 0.0:
            continue
        power = order - i
        body = format_value(abs(float(c))) + ("" if power == 0 else
                                              f" {var}" if power == 1 else f" {var}^{power}")
        terms.append(("-" if c < 0 else "+", body))
    if not terms:
        return "0"
    first = ("-" if terms[0][0] == "-" else "") + terms[0][1]
    return " ".join([first] + [f"{s} {b}" for s, b in terms[1:]])
