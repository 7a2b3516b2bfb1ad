"""Gain-table exports for flight controllers: JSON, CSV, TOML and a C header, and readers.

Every file holds the gains (name, value, unit, what each multiplies), the sample rate, the
operating point, the design's ``extra`` data and the study's parameters (``study_params``:
plain data given by the caller, e.g. plant model name, its parameter values and the launcher),
so that a file traces back to what produced it. Matrix gains named ``K[row,col]`` are also
gathered into matrices with their row and column names (:func:`gain_matrices`).

Layouts (version :data:`FORMAT_VERSION`):

* JSON: one object ``{format, format_version, generator, design, rate_hz, study,
  operating_point, gains: [{name, value, unit, multiplies}], matrices: {K: {rows, cols,
  values}}, extra}``; floats as Python's shortest round-trip repr (non-finite as ``NaN``,
  ``Infinity``).
* TOML: the same keys; ``[[gains]]`` tables; TOML has no null, so ``None`` values are left out
  of tables (replaced by ``{}`` inside arrays) and their key paths listed in the top-level
  ``nulls`` array, from which :func:`from_toml` restores them.
* CSV: header lines ``# dotted.key = <JSON value>`` (``design``, ``rate_hz``,
  ``study.plant``, ``operating_point.x.theta``, ``extra.setpoint.x``, ...; a table whose keys are
  not all plain words stays one JSON value), then the row ``name,value,unit,multiplies`` and
  one row per gain.
* C header: include guard; ``#define`` lines for the rate and every dimension; ``static const``
  arrays for the trim and matrix gains (with row and column names), scalars for the other
  gains, and numeric ``extra`` data as scalars or arrays (other entries as comments). Names
  are sanitised C identifiers, all with a configurable prefix (macros upper-case).

Every write renders the complete text first, then writes it to a temporary file in the target
folder and moves it over the target with :func:`os.replace`, so a failure leaves the old file
(or none), never part of one.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import tempfile
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping, NamedTuple

import numpy as np

from recoilctl import __version__
from recoilctl.design.controller import Controller
from recoilctl.design.gains import Gain, GainTable
from recoilctl.design.lqr import state_feedback
from recoilctl.design.mpc import MPCWeights, mpc
from recoilctl.design.pd import quad_pd
from recoilctl.design.pid import PIDSettings, planar_pid
from recoilctl.linearize.linear_model import linearize
from recoilctl.ocp.model import PlantModel
from recoilctl.ocp.mount import recoil_input
from recoilctl.ocp.recoil import ANALYTIC_SHAPES, pulse
from recoilctl.ocp.trim import OperatingPoint

FORMAT = "recoilctl-gains"
FORMAT_VERSION = 1
CSV_COLUMNS = ("name", "value", "unit", "multiplies")
SUFFIXES = {"json": ".json", "csv": ".csv", "toml": ".toml", "h": ".h"}
OP_RTOL, OP_ATOL = 1e-9, 1e-12
"""Tolerance within which an operating point given to :func:`rebuild` must match the file's."""

_MATRIX_ENTRY = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\[([^,\[\]]+),([^,\[\]]+)\]")
_WORD = re.compile(r"[A-Za-z0-9_-]+")
_C_IDENTIFIER = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
_C_RESERVED = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if "
    "inline int long register restrict return short signed sizeof static struct switch typedef "
    "union unsigned void volatile while bool true false alignas alignof nullptr static_assert "
    "thread_local typeof constexpr INFINITY NAN".split())
_FLT_MAX = float(np.finfo(np.float32).max)
_FLT_TRUE_MIN = float(np.finfo(np.float32).smallest_subnormal)
_INT32 = 2 ** 31 - 1


class ExportError(ValueError):
    """A gain table cannot be exported or read back as asked."""


class ExportedTable(NamedTuple):
    """What a gain file holds: the gain table and the study parameters it was written with."""

    table: GainTable
    study_params: dict[str, Any]


@dataclass(frozen=True)
class GainMatrix:
    """The ``name[row,col]`` gains of a table as one matrix.

    Parameters
    ----------
    name : str
        Matrix name (``K``, ``K_fallback``).
    rows, cols : tuple of str
        Row names (controls) and column names (states, integrators), in table order.
    values : numpy.ndarray
        ``(len(rows), len(cols))`` entries, each in its gain's unit.
    units : tuple of tuple of str
        Unit of each entry.
    """

    name: str
    rows: tuple[str, ...]
    cols: tuple[str, ...]
    values: np.ndarray
    units: tuple[tuple[str, ...], ...]


def gain_matrices(table: GainTable) -> dict[str, GainMatrix]:
    """Gather the gains named ``name[row,col]`` into matrices, rows and columns in table order.

    Raises
    ------
    ExportError
        When a matrix misses an entry or has one twice.
    """
    entries: dict[str, dict[tuple[str, str], Gain]] = {}
    for g in table.gains:
        match = _MATRIX_ENTRY.fullmatch(g.name)
        if match:
            name, row, col = match.groups()
            if (row, col) in entries.setdefault(name, {}):
                raise ExportError(f"gain {g.name} appears twice")
            entries[name][(row, col)] = g
    out = {}
    for name, cells in entries.items():
        rows = tuple(dict.fromkeys(r for r, _ in cells))
        cols = tuple(dict.fromkeys(c for _, c in cells))
        missing = [f"{name}[{r},{c}]" for r in rows for c in cols if (r, c) not in cells]
        if missing:
            raise ExportError(f"matrix gain {name} is incomplete: no {', '.join(missing)}")
        out[name] = GainMatrix(
            name=name, rows=rows, cols=cols,
            values=np.array([[cells[r, c].value for c in cols] for r in rows], dtype=float),
            units=tuple(tuple(cells[r, c].unit for c in cols) for r in rows))
    return out


def _plain(value: Any, path: str) -> Any:
    """``value`` as JSON-like plain data (tuples and arrays as lists, numpy scalars unboxed)."""
    if value is None or isinstance(value, (bool, str)):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, Mapping):
        bad = [k for k in value if not isinstance(k, str)]
        if bad:
            raise ExportError(f"{path}: keys must be strings (got {bad[0]!r})")
        return {k: _plain(v, f"{path}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [_plain(v, f"{path}[{i}]") for i, v in enumerate(value)]
    raise ExportError(f"{path}: {type(value).__name__} is not plain data (numbers, strings, "
                      "booleans, None, lists and tables)")


def _document(table: GainTable, study_params: Mapping[str, Any]) -> dict[str, Any]:
    """The file contents as plain data, in the JSON layout (module docstring)."""
    if not isinstance(study_params, Mapping):
        raise ExportError(f"study_params must be a table (got {type(study_params).__name__})")
    matrices = {m.name: {"rows": list(m.rows), "cols": list(m.cols),
                         "values": m.values.tolist()} for m in gain_matrices(table).values()}
    return {"format": FORMAT, "format_version": FORMAT_VERSION,
            "generator": f"recoilctl {__version__}", "design": str(table.design),
            "rate_hz": float(table.rate_hz), "study": _plain(study_params, "study_params"),
            "operating_point": _plain(table.operating_point, "operating_point"),
            "gains": [{"name": str(g.name), "value": float(g.value), "unit": str(g.unit),
                       "multiplies": str(g.multiplies)} for g in table.gains],
            "matrices": matrices, "extra": _plain(table.extra, "extra")}


def _from_document(doc: Any, source: str) -> ExportedTable:
    """Check a parsed document's layout and rebuild the gain table from it."""
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ExportError(f"{source}: not a {FORMAT} file")
    if doc.get("format_version") != FORMAT_VERSION:
        raise ExportError(f"{source}: format_version {doc.get('format_version')!r} is not "
                          f"{FORMAT_VERSION}")
    try:
        gains = tuple(Gain(str(g["name"]), float(g["value"]), str(g["unit"]),
                           str(g["multiplies"])) for g in doc["gains"])
        table = GainTable(design=str(doc["design"]), rate_hz=float(doc["rate_hz"]),
                          gains=gains, operating_point=dict(doc["operating_point"]),
                          extra=dict(doc["extra"]))
        study = dict(doc["study"])
    except (KeyError, TypeError, ValueError) as err:
        raise ExportError(f"{source}: malformed gain table ({type(err).__name__}: {err})"
                          ) from None
    return ExportedTable(table, study)


def _table_of(design: Controller | GainTable) -> GainTable:
    return design if isinstance(design, GainTable) else design.gain_table()


# --- JSON --------------------------------------------------------------------------------

def to_json(design: Controller | GainTable, *, study_params: Mapping[str, Any]) -> str:
    """JSON text of a design's gain table (module docstring, JSON layout)."""
    return json.dumps(_document(_table_of(design), study_params), indent=2) + "\n"


def from_json(text: str, *, source: str = "<json>") -> ExportedTable:
    """Gain table and study parameters from JSON text written by :func:`to_json`."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise ExportError(f"{source}: invalid JSON ({err})") from None
    return _from_document(doc, source)


# --- CSV ---------------------------------------------------------------------------------

def _flatten(key: str, value: Any, out: list[tuple[str, Any]]) -> None:
    """Dotted ``key = value`` pairs; a table whose keys are not all plain words stays whole."""
    if isinstance(value, dict) and value and all(_WORD.fullmatch(k) for k in value):
        for k, v in value.items():
            _flatten(f"{key}.{k}", v, out)
    else:
        out.append((key, value))


def to_csv(design: Controller | GainTable, *, study_params: Mapping[str, Any]) -> str:
    """CSV text of a design's gain table (module docstring, CSV layout)."""
    doc = _document(_table_of(design), study_params)
    pairs: list[tuple[str, Any]] = []
    for key in ("format", "format_version", "generator", "design", "rate_hz", "study",
                "operating_point", "extra"):
        _flatten(key, doc[key], pairs)
    buffer = io.StringIO()
    buffer.write("# recoilctl gain table: header keys with JSON values, then one row per gain\n")
    for key, value in pairs:
        buffer.write(f"# {key} = {json.dumps(value)}\n")
    csv.writer(buffer, lineterminator="\n").writerow(CSV_COLUMNS)
    for g in doc["gains"]:
        row = (g["name"], repr(g["value"]), g["unit"], g["multiplies"])
        # The minimal quoting only quotes line terminator characters, and a bare \r would end
        # the row for a reader, so such a row is quoted throughout.
        quoting = csv.QUOTE_ALL if any("\r" in field for field in row) else csv.QUOTE_MINIMAL
        csv.writer(buffer, lineterminator="\n", quoting=quoting).writerow(row)
    return buffer.getvalue()


def from_csv(text: str, *, source: str = "<csv>") -> ExportedTable:
    """Gain table and study parameters from CSV text written by :func:`to_csv`."""
    lines = text.split("\n")
    header = 0
    doc: dict[str, Any] = {}
    while header < len(lines) and lines[header].startswith("#"):
        key, sep, value = lines[header][1:].strip().partition(" = ")
        header += 1
        if not sep:
            continue
        try:
            parsed = json.loads(value)
        except json.JSONDecodeError as err:
            raise ExportError(f"{source}: line {header}: invalid JSON value ({err})") from None
        node = doc
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ExportError(f"{source}: line {header}: {key} conflicts with a value")
        node[leaf] = parsed
    rows = list(csv.reader(io.StringIO("\n".join(lines[header:]))))
    if not rows or tuple(rows[0]) != CSV_COLUMNS:
        raise ExportError(f"{source}: expected the column row {','.join(CSV_COLUMNS)} after "
                          "the header")
    if any(len(r) != len(CSV_COLUMNS) for r in rows[1:]):
        raise ExportError(f"{source}: every gain row needs {len(CSV_COLUMNS)} columns")
    doc["gains"] = [dict(zip(CSV_COLUMNS, r)) for r in rows[1:]]
    doc.setdefault("study", {})
    doc.setdefault("extra", {})
    return _from_document(doc, source)


# --- TOML --------------------------------------------------------------------------------

def _strip_nulls(value: Any, path: list[str | int], nulls: list[list[str | int]]) -> Any:
    """``value`` without ``None`` (left out of tables, ``{}`` in arrays); paths in ``nulls``."""
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if v is None:
                nulls.append(path + [k])
            else:
                out[k] = _strip_nulls(v, path + [k], nulls)
        return out
    if isinstance(value, list):
        out_list = []
        for i, v in enumerate(value):
            if v is None:
                nulls.append(path + [i])
                out_list.append({})
            else:
                out_list.append(_strip_nulls(v, path + [i], nulls))
        return out_list
    return value


def _toml_string(text: str) -> str:
    escapes = {'"': '\\"', "\\": "\\\\", "\b": "\\b", "\t": "\\t", "\n": "\\n", "\f": "\\f",
               "\r": "\\r"}
    return '"' + "".join(
        escapes.get(ch) or (f"\\u{ord(ch):04X}" if ord(ch) < 0x20 or ord(ch) == 0x7F else ch)
        for ch in text) + '"'


def _toml_key(key: str) -> str:
    return key if _WORD.fullmatch(key) else _toml_string(key)


def _toml_value(value: Any, *, multiline: bool = False) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)  # inf, -inf, nan and every finite repr are TOML floats
    if isinstance(value, str):
        return _toml_string(value)
    if isinstance(value, dict):
        # Inline tables must stay on one line (TOML 1.0), so nothing inside them breaks lines.
        return "{" + ", ".join(f"{_toml_key(k)} = {_toml_value(v)}"
                               for k, v in value.items()) + "}"
    items = [_toml_value(v) for v in value]
    if multiline and any(isinstance(v, list) for v in value):
        return "[\n" + "".join(f"    {item},\n" for item in items) + "]"
    return "[" + ", ".join(items) + "]"


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _toml_table(out: list[str], path: tuple[str, ...], table: dict[str, Any]) -> None:
    """Keys of ``table`` first, then its sub-tables and arrays of tables (TOML order rule)."""
    for k, v in table.items():
        if not isinstance(v, dict) and not _is_table_array(v):
            out.append(f"{_toml_key(k)} = {_toml_value(v, multiline=True)}")
    for k, v in table.items():
        name = ".".join(_toml_key(p) for p in path + (k,))
        if isinstance(v, dict):
            out += ["", f"[{name}]"]
            _toml_table(out, path + (k,), v)
        elif _is_table_array(v):
            for item in v:
                out += ["", f"[[{name}]]"]
                _toml_table(out, path + (k,), item)


def to_toml(design: Controller | GainTable, *, study_params: Mapping[str, Any]) -> str:
    """TOML text of a design's gain table (module docstring, TOML layout)."""
    doc = _document(_table_of(design), study_params)
    nulls: list[list[str | int]] = []
    body = _strip_nulls(doc, [], nulls)
    ordered = {k: body[k] for k in ("format", "format_version", "generator", "design",
                                    "rate_hz")}
    ordered["nulls"] = nulls
    ordered.update((k, body[k]) for k in ("study", "operating_point", "gains", "matrices",
                                          "extra"))
    out = ["# recoilctl gain table"]
    _toml_table(out, (), ordered)
    return "\n".join(out) + "\n"


def from_toml(text: str, *, source: str = "<toml>") -> ExportedTable:
    """Gain table and study parameters from TOML text written by :func:`to_toml`."""
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ExportError(f"{source}: invalid TOML ({err})") from None
    for path in doc.pop("nulls", []):
        node: Any = doc
        try:
            for part in path[:-1]:
                node = node[part]
            node[path[-1]] = None
        except (KeyError, IndexError, TypeError):
            raise ExportError(f"{source}: nulls entry {path!r} names no value") from None
    doc.setdefault("study", {})
    doc.setdefault("extra", {})
    doc.setdefault("gains", [])
    return _from_document(doc, source)


# --- C header ----------------------------------------------------------------------------

def c_identifier(name: str) -> str:
    """``name`` as a C identifier: other characters become ``_``, a leading digit gets
    ``g_``, a keyword gets a trailing ``_``."""
    ident = re.sub(r"[^A-Za-z0-9_]", "_", name) or "g_"
    if ident[0].isdigit():
        ident = "g_" + ident
    return ident + "_" if ident in _C_RESERVED else ident


def _c_comment(text: str) -> str:
    return text.replace("/*", "/ *").replace("*/", "* /")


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
    if _is_table_array(value):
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
    table = _table_of(design)
    doc = _document(table, study_params)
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
    scalars = [g for g in table.gains if not _MATRIX_ENTRY.fullmatch(g.name)]
    if scalars:
        w.lines.append("")
    for g in scalars:
        w.declare(g.name, float(g.value), ctype, f"{g.name} [{g.unit}]: {g.multiplies}")
    if doc["extra"]:
        w.lines += ["", "/* design data */"]
        _c_extra(w, "", doc["extra"])

    study: list[tuple[str, Any]] = []
    _flatten("study", doc["study"], study)
    head = [f"/* Gain table of a {_c_comment(json.dumps(table.design))} design at "
            f"{table.rate_hz!r} Hz, written by {doc['generator']}.",
            *(f" * {_c_comment(k)} = {_c_comment(json.dumps(v))}" for k, v in study),
            f" * operating point: {_c_comment(json.dumps(op.get('model')))}, residual "
            f"{_c_comment(json.dumps(op.get('residual')))}",
            " */", f"#ifndef {guard}", f"#define {guard}", ""]
    if w.needs_math:
        head += ["#include <math.h>", ""]
    return "\n".join(head + w.lines + ["", f"#endif /* {guard} */", ""])


# --- files -------------------------------------------------------------------------------

def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` (text as UTF-8) to ``path`` through a temporary file in the same folder.

    The folder is created if needed. The temporary file is flushed to disk and then moved over
    ``path`` with :func:`os.replace`; on any failure it is removed and ``path`` is left as it
    was. Every writer of the project (exports, run records, reports) goes through this.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = path.stat().st_mode & 0o777 if path.exists() else 0o644
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    raw = data.encode("utf-8") if isinstance(data, str) else data
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(raw)
            handle.flush()
            os.fsync(handle.fileno())
        os.chmod(tmp, mode)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def write_json(design: Controller | GainTable, path: str | Path, *,
               study_params: Mapping[str, Any]) -> Path:
    """Write :func:`to_json` atomically to ``path``."""
    return write_atomic(path, to_json(design, study_params=study_params))


def write_csv(design: Controller | GainTable, path: str | Path, *,
              study_params: Mapping[str, Any]) -> Path:
    """Write :func:`to_csv` atomically to ``path``."""
    return write_atomic(path, to_csv(design, study_params=study_params))


def write_toml(design: Controller | GainTable, path: str | Path, *,
               study_params: Mapping[str, Any]) -> Path:
    """Write :func:`to_toml` atomically to ``path``."""
    return write_atomic(path, to_toml(design, study_params=study_params))


def write_header(design: Controller | GainTable, path: str | Path, *,
                 study_params: Mapping[str, Any], prefix: str = "", ctype: str = "float"
                 ) -> Path:
    """Write :func:`to_header` atomically to ``path`` (include guard from its file name)."""
    path = Path(path)
    return write_atomic(path, to_header(design, study_params=study_params, name=path.stem,
                                        prefix=prefix, ctype=ctype))


def export_all(controller: Controller | GainTable, directory: str | Path, *, name: str,
               study_params: Mapping[str, Any], prefix: str = "", ctype: str = "float"
               ) -> dict[str, Path]:
    """Write ``name.json``, ``name.csv``, ``name.toml`` and ``name.h`` into ``directory``.

    All four texts are rendered before any file is written, so a design that cannot be
    exported writes nothing; each file is then written atomically (:func:`write_atomic`).

    Parameters
    ----------
    controller : Controller or GainTable
        The design (its :meth:`~recoilctl.design.controller.Controller.gain_table`).
    directory : str or pathlib.Path
        Output folder, created if missing.
    name : str
        File stem (letters, digits, ``_ . + -``).
    study_params : Mapping
        The study's parameters as plain data (plant model name, parameter values, launcher).
    prefix, ctype : str
        C identifier prefix and element type of the header (:func:`to_header`).

    Returns
    -------
    dict
        Path of each file by format: ``"json"``, ``"csv"``, ``"toml"``, ``"h"``.
    """
    if not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.+-]*", name):
        raise ExportError(f"name must be a plain file stem (got {name!r})")
    table = _table_of(controller)
    texts = {"json": to_json(table, study_params=study_params),
             "csv": to_csv(table, study_params=study_params),
             "toml": to_toml(table, study_params=study_params),
             "h": to_header(table, study_params=study_params, name=name, prefix=prefix,
                            ctype=ctype)}
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    return {fmt: write_atomic(directory / f"{name}{SUFFIXES[fmt]}", text)
            for fmt, text in texts.items()}


def _read(path: str | Path) -> str:
    with open(path, encoding="utf-8", newline="") as handle:
        return handle.read()


def read_json(path: str | Path) -> ExportedTable:
    """Gain table and study parameters of a file written by :func:`write_json`."""
    return from_json(_read(path), source=str(path))


def read_csv(path: str | Path) -> ExportedTable:
    """Gain table and study parameters of a file written by :func:`write_csv`."""
    return from_csv(_read(path), source=str(path))


def read_toml(path: str | Path) -> ExportedTable:
    """Gain table and study parameters of a file written by :func:`write_toml`."""
    return from_toml(_read(path), source=str(path))


# --- rebuilding a controller -------------------------------------------------------------

def _values(entries: Any, signals: tuple, what: str) -> np.ndarray:
    wanted = [s.name for s in signals]
    if not isinstance(entries, dict) or list(entries) != wanted:
        raise ExportError(f"operating point {what}: expected {', '.join(wanted)} (got "
                          f"{', '.join(entries) if isinstance(entries, dict) else entries!r})")
    return np.array([float(entries[n]) for n in wanted])


def _operating_point(table: GainTable, model: PlantModel, op: OperatingPoint | None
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


def _rebuild_mpc(table: GainTable, model: PlantModel, op: OperatingPoint,
                 study_params: Mapping[str, Any] | None) -> Controller:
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


def rebuild(table: GainTable, model: PlantModel, op: OperatingPoint | None = None, *,
            study_params: Mapping[str, Any] | None = None) -> Controller:
    """The controller a gain table describes, without redesigning it.

    ``pid`` and ``pd`` rebuild the law from the gains, setpoint and settings in ``extra``;
    ``lqr`` and ``place`` wrap the stored matrix ``K`` (columns: states, then integrators
    ``int_<output>`` of ``extra["integral"]``) in the sampled state feedback

    .. math:: u_k = u^* - K_x (x_k - x^*) - K_z z_k

    of :mod:`recoilctl.design.lqr`, without solving the Riccati equation or placing poles.
    ``mpc`` rebuilds its QP from the exported weights, horizon, bounds, shot times, jitter and
    fallback gain, with the recoil pulse and mount of ``study_params["launcher"]`` (an
    analytic pulse shape; the QP's matrices follow deterministically from these).

    Parameters
    ----------
    table : GainTable
        A gain table, e.g. from :func:`read_json`.
    model : PlantModel
        The plant the table was designed for.
    op : OperatingPoint, optional
        Trim point; default the table's own. When given it must match the table's within
        :data:`OP_RTOL`, :data:`OP_ATOL`.

    Raises
    ------
    ExportError
        For another plant, a mismatching operating point, a ``K`` whose rows or columns are
        not the model's, or an ``mpc`` table without its study's analytic launcher pulse.
    """
    op = _operating_point(table, model, op)
    extra = table.extra
    if table.design == "pid":
        return planar_pid(model, op, gains=table.values(), rate_hz=table.rate_hz,
                          setpoint=extra.get("setpoint"),
                          settings=PIDSettings(saturate=bool(extra.get("saturate", False)),
                                               anti_windup=bool(extra.get("anti_windup",
                                                                          False))))
    if table.design == "mpc":
        return _rebuild_mpc(table, model, op, study_params)
    if table.design == "pd":
        return quad_pd(model, op, gains=table.values(), rate_hz=table.rate_hz,
                       setpoint=extra.get("setpoint"),
                       saturate=bool(extra.get("saturate", False)))
    if table.design in ("lqr", "place"):
        integral = tuple(extra.get("integral", ()))
        matrix = gain_matrices(table).get("K")
        rows = tuple(c.name for c in model.controls)
        cols = tuple(s.name for s in model.states) + tuple(f"int_{n}" for n in integral)
        if matrix is None or set(matrix.rows) != set(rows) or set(matrix.cols) != set(cols) \
                or len(matrix.cols) != len(cols):
            raise ExportError(f"K must have rows {', '.join(rows)} and columns "
                              f"{', '.join(cols)}")
        gain = matrix.values[np.ix_([matrix.rows.index(r) for r in rows],
                                    [matrix.cols.index(c) for c in cols])]
        return state_feedback(model, op, linearize(model, op), kind=table.design, gain=gain,
                              integral=integral, rate_hz=table.rate_hz,
                              saturate=bool(extra.get("saturate", False)), extra=extra)
    raise ExportError(f"cannot rebuild a {table.design!r} design from its gain table (pid, "
                      "pd, lqr and place can); design it again from the study")
