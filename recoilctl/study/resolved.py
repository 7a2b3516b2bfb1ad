"""A study as resolved (every default filled in), as plain JSON-ready data: a run's
``study.json``."""

from __future__ import annotations

import dataclasses
from typing import Any, Mapping

from recoilctl.study.schema import Study


def study_as_dict(study: Study) -> dict[str, Any]:
    """The study as resolved (every default filled in), as plain JSON-ready data."""
    def plain(value: Any) -> Any:
        if dataclasses.is_dataclass(value) and not isinstance(value, type):
            return {f.name: plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
        if isinstance(value, Mapping):
            return {str(k): plain(v) for k, v in value.items()}
        if isinstance(value, (tuple, list)):
            return [plain(v) for v in value]
        if isinstance(value, complex):
            return [value.real, value.imag]
        return value

    out = plain(study)
    if study.launcher is None:
        return out
    out["launcher"]["pulse"] = {"shape": study.launcher.pulse.shape,
                                "impulse": study.launcher.pulse.impulse,
                                "duration": study.launcher.pulse.duration,
                                "times": list(study.launcher.pulse.times),
                                "forces": list(study.launcher.pulse.forces)}
    return out
