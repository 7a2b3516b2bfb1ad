"""The REPRODUCTION page: its chapter 3 numbers are the thesis's, and the committed page is what
the README's command produces today."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from recoilctl.benchmarks.reproduce import REPRODUCE_COMMAND, reproduction_page
from recoilctl.benchmarks.reproduction import FIG314_PRINTED, fig314
from recoilctl.study import load_study

ROOT = Path(__file__).resolve().parents[2]
PAGE = ROOT / "benchmarks" / "REPRODUCTION.md"


def test_fig314_is_reproduced_to_the_printed_digits():
    fig = fig314()
    np.testing.assert_allclose(fig["full"]["den"], FIG314_PRINTED["den"], rtol=6e-4)
    np.testing.assert_allclose(fig["full"]["num"], FIG314_PRINTED["num"], atol=1e-9)
    assert fig["remainder"] < 1e-9
    assert fig["tau_x_relative_degree"] == 4
    assert len(fig["minimal"]["den"]) == 5


def test_committed_page_is_what_the_readme_command_generates():
    assert REPRODUCE_COMMAND.endswith(str(PAGE.relative_to(ROOT)))
    assert REPRODUCE_COMMAND in (ROOT / "README.md").read_text()
    assert reproduction_page(load_study()) == PAGE.read_text()
