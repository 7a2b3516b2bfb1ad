"""JSON gain files: the document of :mod:`~recoilctl.design.export.gain_document` as one object.

Floats are written as Python's shortest round-trip repr (non-finite as ``NaN``,
``Infinity``).
"""

from __future__ import annotations

import json
from typing import Any, Mapping

from recoilctl.design.controller import Controller
from recoilctl.design.export.gain_document import ExportedTable, document, from_document, table_of
from recoilctl.design.gains import ExportError, GainTable


def to_json(design: Controller | GainTable, *, study_params: Mapping[str, Any]) -> str:
    """JSON text of a design's gain table (module docstring, JSON layout)."""
    return json.dumps(document(table_of(design), study_params), indent=2) + "\n"


def from_json(text: str, *, source: str = "<json>") -> ExportedTable:
    """Gain table and study parameters from JSON text written by :func:`to_json`."""
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as err:
        raise ExportError(f"{source}: invalid JSON ({err})") from None
    return from_document(doc, source)
