"""TOML gain files: the document's keys, the gains as ``[[gains]]`` tables.

TOML has no null, so ``None`` values are left out of tables (replaced by ``{}`` inside arrays)
and their key paths listed in the top-level ``nulls`` array, from which :func:`from_toml`
restores them.
"""

from __future__ import annotations

import tomllib
from typing import Any, Mapping

from recoilctl.design.controller import Controller
from recoilctl.design.export.gain_document import (WORD, ExportedTable, document, from_document,
                                                   table_of)
from recoilctl.design.gains import ExportError, GainTable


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
    return key if WORD.fullmatch(key) else _toml_string(key)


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


def is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _toml_table(out: list[str], path: tuple[str, ...], table: dict[str, Any]) -> None:
    """Keys of ``table`` first, then its sub-tables and arrays of tables (TOML order rule)."""
    for k, v in table.items():
        if not isinstance(v, dict) and not is_table_array(v):
            out.append(f"{_toml_key(k)} = {_toml_value(v, multiline=True)}")
    for k, v in table.items():
        name = ".".join(_toml_key(p) for p in path + (k,))
        if isinstance(v, dict):
            out += ["", f"[{name}]"]
            _toml_table(out, path + (k,), v)
        elif is_table_array(v):
            for item in v:
                out += ["", f"[[{name}]]"]
                _toml_table(out, path + (k,), item)


def to_toml(design: Controller | GainTable, *, study_params: Mapping[str, Any]) -> str:
    """TOML text of a design's gain table (module docstring, TOML layout)."""
    doc = document(table_of(design), study_params)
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
    return from_document(doc, source)
