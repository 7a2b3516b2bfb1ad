"""CSV gain files: the document's scalars as header lines, then one row per gain.

Header lines are ``# dotted.key = <JSON value>`` (``design``, ``rate_hz``, ``study.plant``,
``operating_point.x.theta``, ``extra.setpoint.x``, ...; a table whose keys are not all plain
words stays one JSON value), then the row ``name,value,unit,multiplies`` and one row per gain.
"""

from __future__ import annotations

import csv
import io
import json
from typing import Any, Mapping

from recoilctl.design.controller import Controller
from recoilctl.design.export.gain_document import (ExportedTable, document, flatten, from_document,
                                                   table_of)
from recoilctl.design.gains import ExportError, GainTable

CSV_COLUMNS = ("name", "value", "unit", "multiplies")


def to_csv(design: Controller | GainTable, *, study_params: Mapping[str, Any]) -> str:
    """CSV text of a design's gain table (module docstring, CSV layout)."""
    doc = document(table_of(design), study_params)
    pairs: list[tuple[str, Any]] = []
    for key in ("format", "format_version", "generator", "design", "rate_hz", "study",
                "operating_point", "extra"):
        flatten(key, doc[key], pairs)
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
    return from_document(doc, source)
