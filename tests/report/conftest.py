"""Shared fixture of the report tests: a small results file (three designs, one failed)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

DATA = Path(__file__).parents[1] / "validate" / "data" / "results_small.json"


@pytest.fixture(scope="module")
def results() -> dict:
    return json.loads(DATA.read_text())
