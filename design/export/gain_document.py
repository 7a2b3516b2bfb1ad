"""The layout every gain file shares: the document a gain table and its study's parameters
become, and the checks a document read back must pass.

Every file holds the gains (name, value, unit, what each multiplies), the sample rate, the
operating point, the design's ``extra`` data and the study's parameters (``study_params``:
plain data given by the caller, e.g. plant model name, its parameter values and the launcher),
so that a file traces back to what produced it. Matrix gains named ``K[row,col]`` are also
gathered into matrices with their row and column names
(:func:`~recoilctl.design.gains.gain_matrices`). The document (version
:data:`FORMAT_VERSION`) is ``{format, format_version, generator, design, rate_hz, study,
operating_point, gains: [{name, value, unit, multiplies}], matrices: {K: {rows, cols,
values}}, extra}``.
"""

from __future__ import annotations

import re
from typing import Any, Mapping, NamedTuple

import numpy as np

from recoilctl.design.controller import Controller
from recoilctl.design.gains import ExportError, Gain, GainTable, gain_matrices
from recoilctl.base.version import __version__

FORMAT = "recoilctl-gains"
FORMAT_VERSION = 1
WORD = re.compile(r"[A-Za-z0-9_-]+")
"""A plain key: written bare in TOML and dotted in CSV headers."""


class ExportedTable(NamedTuple):
    """What a gain file holds: the gain table and the study parameters it was written with."""

    table: GainTable
    study_params: dict[str, Any]


def plain(value: Any, path: str) -> Any:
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
        return {k: plain(v, f"{path}.{k}") for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [plain(v, f"{path}[{i}]") for i, v in enumerate(value)]
    raise ExportError(f"{path}: {type(value).__name__} is not plain data (numbers, strings, "
                      "booleans, None, lists and tables)")


def document(table: GainTable, study_params: Mapping[str, Any]) -> dict[str, Any]:
    """The file contents as plain data, in the JSON layout (module docstring)."""
    if not isinstance(study_params, Mapping):
        raise ExportError(f"study_params must be a table (got {type(study_params).__name__})")
    matrices = {m.name: {"rows": list(m.rows), "cols": list(m.cols),
                         "values": m.values.tolist()} for m in gain_matrices(table).values()}
    return {"format": FORMAT, "format_version": FORMAT_VERSION,
            "generator": f"recoilctl {__version__}", "design": str(table.kind),
            "rate_hz": float(table.rate_hz), "study": plain(study_params, "study_params"),
            "operating_point": plain(table.operating_point, "operating_point"),
            "gains": [{"name": str(g.name), "value": float(g.value), "unit": str(g.unit),
                       "multiplies": str(g.multiplies)} for g in table.gains],
            "matrices": matrices, "extra": plain(table.extra, "extra")}


def from_document(doc: Any, source: str) -> ExportedTable:
    """Check a parsed document's layout and rebuild the gain table from it."""
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise ExportError(f"{source}: not a {FORMAT} file")
    if doc.get("format_version") != FORMAT_VERSION:
        raise ExportError(f"{source}: format_version {doc.get('format_version')!r} is not "
                          f"{FORMAT_VERSION}")
    try:
        gains = tuple(Gain(str(g["name"]), float(g["value"]), str(g["unit"]),
                           str(g["multiplies"])) for g in doc["gains"])
        table = GainTable(kind=str(doc["design"]), rate_hz=float(doc["rate_hz"]),
                          gains=gains, operating_point=dict(doc["operating_point"]),
                          extra=dict(doc["extra"]))
        study = dict(doc["study"])
    except (KeyError, TypeError, ValueError) as err:
        raise ExportError(f"{source}: malformed gain table ({type(err).__name__}: {err})"
                          ) from None
    return ExportedTable(table, study)


def table_of(design: Controller | GainTable) -> GainTable:
    return design if isinstance(design, GainTable) else design.gain_table()


def flatten(key: str, value: Any, out: list[tuple[str, Any]]) -> None:
    """Dotted ``key = value`` pairs; a table whose keys are not all plain words stays whole."""
    if isinstance(value, dict) and value and all(WORD.fullmatch(k) for k in value):
        for k, v in value.items():
            flatten(f"{key}.{k}", v, out)
    else:
        out.append((key, value))
