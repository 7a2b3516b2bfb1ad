"""What changed between two runs: designs added or removed, and every changed figure."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from recoilctl.study import StudyError


def load_metrics(run_dir: str | Path) -> dict[str, Any]:
    """A run folder's ``metrics.json``.

    Raises
    ------
    StudyError
        Naming the file when it cannot be read.
    """
    path = Path(run_dir) / "metrics.json"
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise StudyError(f"{path}: cannot read the run's metrics ({err})") from None


VOLATILE = ("controller",)
"""Entries that differ from run to run without the design changing (solver wall times)."""


def _flat(entry: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """A design's entry with its tables' values under dotted keys (``burst.max_tilt_deg``),
    without :data:`VOLATILE` entries."""
    out: dict[str, Any] = {}
    for key, value in entry.items():
        if key in VOLATILE:
            continue
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[prefix + key] = value
    return out


def compare_runs(a: dict[str, Any], b: dict[str, Any]) -> dict[str, Any]:
    """``{"added", "removed", "changed"}`` between two runs' metrics (``a`` -> ``b``).

    Keys inside a design's tables read dotted (``requirements.meets``). A number that changed
    reads ``{"a", "b", "change"}``; another value ``{"a", "b"}``.
    """
    da, db = a["designs"], b["designs"]
    changed = {}
    for name in sorted(set(da) & set(db)):
        fa, fb = _flat(da[name]), _flat(db[name])
        diffs = {}
        for key in sorted(set(fa) | set(fb)):
            va, vb = fa.get(key), fb.get(key)
            if isinstance(va, (int, float)) and isinstance(vb, (int, float)) \
                    and not isinstance(va, bool) and not isinstance(vb, bool):
                if va != vb:
                    diffs[key] = {"a": va, "b": vb, "change": vb - va}
            elif va != vb:
                diffs[key] = {"a": va, "b": vb}
        if diffs:
            changed[name] = diffs
    return {"added": sorted(set(db) - set(da)), "removed": sorted(set(da) - set(db)),
            "changed": changed}
