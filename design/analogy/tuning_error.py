"""What the analogy tuning raises when its steps give no usable gains."""

from __future__ import annotations


class TuningError(ValueError):
    """The analogy gives no usable gains (too few stable points, or non-positive gains)."""
