"""C header gain files: the gain table as ``static const`` data.

Include guard; ``#define`` lines for the rate and every dimension; ``static const`` arrays for
the trim and matrix gains (with row and column names), scalars for the other gains, and
numeric ``extra`` data as scalars or arrays (other entries as comments). Names are sanitised C
identifiers, all with a configurable prefix (macros upper-case).
"""

from __future__ import annotations

import json
import math
import re
from typing import Any, Mapping

import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.design.export.gain_document import document, flatten, table_of
from recoilctl.design.export.toml_format import is_table_array
from recoilctl.design.gains import MATRIX_ENTRY, ExportError, GainTable, gain_matrices

_C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_C_RESERVED = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while bool true false alignas alignof nullptr static_assert "
    "thread_local typeof constexpr INFINITY NAN".split())
_FLT_MAX = float(np.finfo(np.float32).max)
_FLT_TRUE_MIN = float(np.finfo(np.float32).smallest_subnormal)
_INT32 = 2 ** 31 - 1


def c_identifier(name: str) -> str:
    """``name`` as a C identifier: other characters become ``_``, a leading digit gets
    ``g_``, a keyword gets a trailing ``_``."""
    ident = re.sub(r"[^A-Za-z0-9_]", "_", name) or "g_"
    if ident[0].isdigit():
        ident = "g_" + ident
    return ident + "_" if ident in _C_RESERVED else ident


def _c_comment(text: str) -> str:
    return text.replace("/*", "/ *").replace("*/", "* /")


def _plain(values: list[Any], ctype: str) -> bool:
    """Whether :meth:`_CWriter.number` writes every one of ``values`` as its ``repr``: finite,
    within the type's range, and (single precision) none that rounds to zero."""
    a = np.abs(np.asarray(values, dtype=float))
    limit = _FLT_MAX if ctype == "float" else math.inf
    return bool(np.all(a <= limit) and not (ctype == "float"
                                             and np.any((a > 0) & (a < _FLT_TRUE_MIN / 2))))


class _CWriter:
    """Accumulates header lines; every emitted name is checked to be unique."""

    def __init__(self, prefix: str, ctype: str):
        self.prefix, self.ctype = prefix, ctype
        self.lines: list[str] = []
        self.names: set[str] = set()
        self.needs_math = False

    def name(self, base: str, *, macro: bool = False) -> str:
        full = self.prefix + c_identifier(base)
        full = full.upper() if macro else full
        if full in self.names:
            raise ExportError(f"C header: two entries are both named {full}; rename one")
        self.names.add(full)
        return full

    def number(self, value: float | int, ctype: str) -> str:
        if ctype == "int":
            return str(int(value))
        v = float(value)
        suffix = "f" if ctype == "float" else ""
        limit = _FLT_MAX if ctype == "float" else math.inf
        if math.isnan(v):
            self.needs_math = True
            return "NAN"
        if abs(v) > limit or math.isinf(v):
            self.needs_math = True
            return "-INFINITY" if v < 0 else "INFINITY"
        if ctype == "float" and 0 < abs(v) < _FLT_TRUE_MIN / 2:
            return ("-" if v < 0 else "") + "0.0f"
        return repr(v) + suffix

    def array(self, values: Any, ctype: str, depth: int = 1) -> str:
        if not isinstance(values, list):
            return self.number(values, ctype)
        if values and isinstance(values[0], list):
            pad = "    " * depth
            inner = ",\n".join(pad + self.array(v, ctype, depth + 1) for v in values)
            return "{\n" + inner + "\n" + "    " * (depth - 1) + "}"
        if ctype != "int" and values and _plain(values, ctype):  # every literal its repr
            # json writes each finite float as its repr, in one C loop
            joined = json.dumps([float(v) for v in values])[1:-1]
            return "{" + (joined.replace(", ", "f, ") + "f" if ctype == "float" else joined) + "}"
        return "{" + ", ".join(self.number(v, ctype) for v in values) + "}"

    def dims(self, base: str, shape: tuple[int, ...]) -> list[str]:
        labels = {1: ("LEN",), 2: ("ROWS", "COLS")}.get(
            len(shape), tuple(f"DIM{i}" for i in range(len(shape))))
        macros = [self.name(f"{base}_{label}", macro=True) for label in labels]
        self.lines += [f"#define {m} {n}" for m, n in zip(macros, shape)]
        return macros

    def declare(self, base: str, value: Any, ctype: str, comment: str = "") -> None:
        if comment:
            self.lines.append(f"/* {_c_comment(comment)} */")
        shape = _shape(value)
        ident = self.name(base)
        if not shape:
            self.lines.append(f"static const {ctype} {ident} = {self.number(value, ctype)};")
            return
        bounds = "".join(f"[{m}]" for m in self.dims(base, shape))
        self.lines.append(f"static const {ctype} {ident}{bounds} = "
                          f"{self.array(value, ctype)};")


def _shape(value: Any) -> tuple[int, ...] | None:
    """Shape of a rectangular nested list of numbers (``()`` for a number), else None."""
    if isinstance(value, bool):
        return None
    if isinstance(value, (int, float)):
        return ()
    if not isinstance(value, list) or not value:
        return None
    shapes = {_shape(v) for v in value}
    if len(shapes) != 1 or None in shapes:
        return None
    return (len(value),) + shapes.pop()


def _leaves(value: Any) -> list[Any]:
    return [x for v in value for x in _leaves(v)] if isinstance(value, list) else [value]


def _c_extra(w: _CWriter, base: str, value: Any) -> None:
    """Numeric design data as C scalars/arrays, the rest as comments (module docstring)."""
    if isinstance(value, dict):
        for k, v in value.items():
            _c_extra(w, f"{base}_{k}" if base else k, v)
        return
    if is_table_array(value):
        for i, v in enumerate(value):
            _c_extra(w, f"{base}_{i}", v)
        return
    if isinstance(value, bool):
        w.declare(base, int(value), "int", f"{base}: {'true' if value else 'false'}")
        return
    shape = _shape(value)
    if shape is None:
        w.lines.append(f"/* {_c_comment(base)} = {_c_comment(json.dumps(value))} */")
        return
    ints = all(isinstance(v, int) and abs(v) <= _INT32 for v in _leaves(value))
    w.declare(base, value, "int" if ints else w.ctype)


def to_header(design: Controller | GainTable, *, study_params: Mapping[str, Any],
              name: str = "gains", prefix: str = "", ctype: str = "float") -> str:
    """C header with the gain table as ``static const`` data (module docstring).

    Parameters
    ----------
    design : Controller or GainTable
        The design.
    study_params : Mapping
        Study parameters, written as a comment.
    name : str
        Header name, for the include guard ``RECOILCTL_<PREFIX><NAME>_H``.
    prefix : str
        Prefix of every identifier (macros upper-cased), ``""`` or a C identifier.
    ctype : str
        ``"float"`` (default; literals carry the ``f`` suffix) or ``"double"``.

    Raises
    ------
    ExportError
        For a bad prefix or type, or two entries whose C names coincide.
    """
    if prefix and not _C_IDENTIFIER.fullmatch(prefix):
        raise ExportError(f"prefix must be empty or a C identifier (got {prefix!r})")
    if ctype not in ("float", "double"):
        raise ExportError(f"ctype must be \"float\" or \"double\" (got {ctype!r})")
    table = table_of(design)
    doc = document(table, study_params)
    w = _CWriter(prefix, ctype)
    guard = f"RECOILCTL_{c_identifier(prefix + name).upper()}_H"
    w.names.add(guard)
    w.lines += [f"#define {w.name('RATE_HZ', macro=True)} {w.number(table.rate_hz, ctype)}"]

    op = doc["operating_point"]
    for vector, label in (("x", "trim state"), ("u", "trim command")):
        entries = op.get(vector) if isinstance(op, dict) else None
        if isinstance(entries, dict) and entries and _shape(list(entries.values())):
            size = w.name(f"N{vector}", macro=True)
            w.lines += ["", f"/* {label}: {_c_comment(', '.join(entries))} */",
                        f"#define {size} {len(entries)}",
                        f"static const {ctype} {w.name(f'{vector}_trim')}[{size}] = "
                        f"{w.array(list(entries.values()), ctype)};"]

    matrices = gain_matrices(table)
    for m in matrices.values():
        w.lines += ["", f"/* {_c_comment(m.name)}: rows: {_c_comment(', '.join(m.rows))}; "
                        f"cols: {_c_comment(', '.join(m.cols))} */"]
        w.lines += [f"/* units of row {_c_comment(r)}: {_c_comment(', '.join(u))} */"
                    for r, u in zip(m.rows, m.units)]
        rows_m, cols_m = w.dims(m.name, m.values.shape)
        body = ",\n".join(f"    /* {_c_comment(r)} */ {w.array(v, ctype)}"
                          for r, v in zip(m.rows, m.values.tolist()))
        w.lines.append(f"static const {ctype} {w.name(m.name)}[{rows_m}][{cols_m}] = {{\n"
                       f"{body}\n}};")
    scalars = [g for g in table.gains if not MATRIX_ENTRY.fullmatch(g.name)]
    if scalars:
        w.lines.append("")
    for g in scalars:
        w.declare(g.name, float(g.value), ctype, f"{g.name} [{g.unit}]: {g.multiplies}")
    if doc["extra"]:
        w.lines += ["", "/* design data */"]
        _c_extra(w, "", doc["extra"])

    study: list[tuple[str, Any]] = []
    flatten("study", doc["study"], study)
    head = [f"/* Gain table of a {_c_comment(json.dumps(table.kind))} design at "
            f"{table.rate_hz!r} Hz, written by {doc['generator']}.",
            *(f" * {_c_comment(k)} = {_c_comment(json.dumps(v))}" for k, v in study),
            f" * operating point: {_c_comment(json.dumps(op.get('model')))}, residual "
            f"{_c_comment(json.dumps(op.get('residual')))}",
            " */", f"#ifndef {guard}", f"#define {guard}", ""]
    if w.needs_math:
        head += ["#include <math.h>", ""]
    return "\n".join(head + w.lines + ["", f"#endif /* {guard} */", ""])
