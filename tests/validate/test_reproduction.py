"""The REPRODUCTION page: its chapter 3 numbers are the thesis's, and the committed page is what
the README's command produces today."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from recoilctl.cli import REPRODUCE_COMMAND, reproduction_page
from recoilctl.study import load_study
from recoilctl.validate.reproduction import FIG314_PRINTED, fig314

PAGE = Path(__file__).resolve().parents[2] / "validate" / "REPRODUCTION.md"


def test_fig314_is_reproduced_to_the_printed_digits():
    fig = fig314()
    np.testing.assert_allclose(fig["full"]["den"], FIG314_PRINTED["den"], rtol=6e-4)
    np.testing.assert_allclose(fig["full"]["num"], FIG314_PRINTED["num"], atol=1e-9)
    assert fig["remainder"] < 1e-9
    assert fig["tau_x_relative_degree"] == 4
    assert len(fig["minimal"]["den"]) == 5


def test_committed_page_is_what_the_readme_command_generates():
    readme = (PAGE.parents[1] / "README.md").read_text()
    assert REPRODUCE_COMMAND in readme
    assert reproduction_page(load_study()) == PAGE.read_text()
